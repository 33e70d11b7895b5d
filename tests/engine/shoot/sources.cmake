list(APPEND CORRODE_ENGINE_TESTS engine/shoot/projectiles_test.cpp engine/shoot/aim_test.cpp)
