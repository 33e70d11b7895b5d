# fluid part: solver (files listed here)
list(APPEND CORRODE_ENGINE_SOURCES fluid/fluid.h fluid/fluid.cpp fluid/fluid_scenes.h
     fluid/fluid_scenes.cpp)
