list(APPEND CORRODE_ENGINE_TESTS
  engine/chem/chem_test_util.h
  engine/chem/chemistry_test.cpp
  engine/chem/corrosion_test.cpp
  engine/chem/convergence_test.cpp
  engine/chem/normal_shift_test.cpp
  engine/chem/wall_cut_shape_test.cpp
  engine/chem/film_rows_test.cpp
)
