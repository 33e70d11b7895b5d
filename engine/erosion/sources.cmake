# Erosion and sedimentation (paper 5.1-5.2): shear stress, erosion rate, settling, the speed
# sources at a solid's interface cells, the measured surface step, the critical shear map.
list(APPEND CORRODE_ENGINE_SOURCES
  erosion/erosion.h erosion/erosion.cpp
  erosion/surface_speed.h erosion/surface_speed.cpp
  erosion/surface_move.h erosion/surface_move.cpp
  erosion/critical_shear.h erosion/critical_shear.cpp
  erosion/trilinear4.h
)
