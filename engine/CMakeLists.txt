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
list(APPEND CORRODE_ENGINE_SOURCES world.h world.cpp world_sources.cpp world_state.cpp world_fluid.cpp world_erosion.cpp)
list(APPEND CORRODE_ENGINE_SOURCES world_liquid_chem.cpp)

add_library(corrode_engine STATIC ${CORRODE_ENGINE_SOURCES})
target_include_directories(corrode_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(corrode_engine PRIVATE ${CORRODE_WARNINGS})
target_compile_definitions(corrode_engine PUBLIC GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL
                           CORRODE_ASSET_DIR="${CORRODE_ASSET_DIR}")
target_link_libraries(corrode_engine PUBLIC glm::glm Threads::Threads)
