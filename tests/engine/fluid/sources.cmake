include(engine/fluid/pressure.cmake)
include(engine/fluid/surface.cmake)
include(engine/fluid/solver.cmake)
