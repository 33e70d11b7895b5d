# fluid part: surface (files listed here)
list(APPEND CORRODE_ENGINE_SOURCES fluid/liquid_surface.h fluid/liquid_surface.cpp)
