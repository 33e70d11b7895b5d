# fluid part: pressure (multigrid-preconditioned CG, MIC(0) and Jacobi options)
list(APPEND CORRODE_ENGINE_SOURCES fluid/pressure.h fluid/pressure.cpp fluid/pressure_tank.h
     fluid/pressure_tank.cpp)
