include(engine/fluid/pressure.cmake)
include(engine/fluid/surface.cmake)
include(engine/fluid/solver.cmake)
list(APPEND CORRODE_ENGINE_TESTS engine/fluid/bubbles_test.cpp)
