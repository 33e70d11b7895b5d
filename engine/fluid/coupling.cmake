# fluid part: two-way rigid coupling (files listed here)
list(APPEND CORRODE_ENGINE_SOURCES fluid/rigid_coupling.h fluid/rigid_coupling.cpp)
