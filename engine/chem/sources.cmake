list(APPEND CORRODE_ENGINE_SOURCES
  chem/chemistry.h chem/chemistry.cpp
  chem/corrosion.h chem/corrosion.cpp
  chem/acid_sources.h chem/acid_sources.cpp
  chem/film_rows.h
)
