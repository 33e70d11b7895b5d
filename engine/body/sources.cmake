list(APPEND CORRODE_ENGINE_SOURCES
  body/measures.h body/measures.cpp
  body/components.h body/components.cpp
)
