list(APPEND CORRODE_ENGINE_TESTS
  engine/body/measures_test.cpp
  engine/body/components_test.cpp
)
