# The simulation engine: a static library that includes no OpenGL, GLFW or ImGui.
# Each folder lists its sources in its own sources.cmake (CORRODE_ENGINE_SOURCES).
set(CORRODE_ENGINE_SOURCES "")
include(core/sources.cmake)
include(grid/sources.cmake)
include(levelset/sources.cmake)
include(model/sources.cmake)
include(body/sources.cmake)
include(rigid/sources.cmake)
include(chem/sources.cmake)
include(shoot/sources.cmake)
include(mesh/sources.cmake)
include(scene/sources.cmake)
include(fluid/sources.cmake)
include(erosion/sources.cmake)
list(APPEND CORRODE_ENGINE_SOURCES world.h world.cpp world_sources.cpp world_state.cpp world_fluid.cpp world_erosion.cpp
     world_bubbles.cpp world_liquid_chem.cpp)

add_library(corrode_engine STATIC ${CORRODE_ENGINE_SOURCES})

# The test suite's own check (scripts/mutants.sh): CORRODE_MUTANT=<name> builds the engine with
# one deliberate fault, a compile definition on the one source file it changes (so every other
# object comes from the cache). name:file pairs; the fault sits behind CORRODE_MUTANT_<NAME>.
set(CORRODE_MUTANT "" CACHE STRING "build with one deliberate fault (scripts/mutants.sh); empty: none")
set(CORRODE_MUTANTS
    weno_upwind:levelset/advect.cpp
    reinit_skipped:levelset/reinit.cpp
    mass_correction_off:chem/corrosion.cpp
    heat_halved:chem/chemistry.cpp
    arrhenius_b_ignored:chem/chemistry.cpp
    ledger_term_dropped:world.cpp
    friction_off:rigid/rigid_solver.cpp
    projection_skipped:fluid/fluid.cpp)
set_property(GLOBAL PROPERTY CORRODE_MUTANT_NAMES "")
foreach(pair ${CORRODE_MUTANTS})
  string(REPLACE ":" ";" parts ${pair})
  list(GET parts 0 name)
  list(GET parts 1 file)
  set_property(GLOBAL APPEND PROPERTY CORRODE_MUTANT_NAMES ${name})
  if(CORRODE_MUTANT STREQUAL name)
    string(TOUPPER ${name} upper)
    set_source_files_properties(${file} PROPERTIES COMPILE_DEFINITIONS CORRODE_MUTANT_${upper})
    set(corrode_mutant_found ON)
    message(STATUS "Corrode: MUTANT build, fault '${name}' in ${file}")
  endif()
endforeach()
if(CORRODE_MUTANT AND NOT corrode_mutant_found)
  message(FATAL_ERROR "CORRODE_MUTANT='${CORRODE_MUTANT}' is not one of: ${CORRODE_MUTANTS}")
endif()
target_include_directories(corrode_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(corrode_engine PRIVATE ${CORRODE_WARNINGS})
target_compile_definitions(corrode_engine PUBLIC GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL
                           CORRODE_ASSET_DIR="${CORRODE_ASSET_DIR}")
target_link_libraries(corrode_engine PUBLIC glm::glm Threads::Threads)
