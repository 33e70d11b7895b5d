list(APPEND CORRODE_ENGINE_SOURCES
  levelset/level_set.h
  levelset/level_set_fill.h levelset/level_set_fill.cpp
  levelset/brick_kernels.h levelset/kernels.h levelset/kernels.cpp
  levelset/reinit.h levelset/reinit.cpp
  levelset/advect.h levelset/advect.cpp levelset/extend_speed.cpp
  levelset/diagnostics.h levelset/diagnostics.cpp
)
# The per-brick kernels are written to vectorize across a brick row. GCC only turns their float
# compares into vector selects without -ftrapping-math, and only vectorizes sqrt without
# -fmath-errno; the engine never enables FP traps nor reads errno, and results are unchanged.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(levelset/advect.cpp levelset/extend_speed.cpp levelset/reinit.cpp
                              PROPERTIES COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno")
endif()
