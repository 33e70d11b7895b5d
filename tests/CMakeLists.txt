find_package(GTest REQUIRED)
include(GoogleTest)

# Engine unit tests: one executable; each engine folder lists its tests in
# tests/engine/<folder>/sources.cmake (CORRODE_ENGINE_TESTS).
set(CORRODE_ENGINE_TESTS "")
include(engine/core/sources.cmake)
include(engine/grid/sources.cmake)
include(engine/levelset/sources.cmake)
include(engine/model/sources.cmake)
include(engine/body/sources.cmake)
include(engine/rigid/sources.cmake)
include(engine/chem/sources.cmake)
include(engine/scene/sources.cmake)
include(engine/shoot/sources.cmake)
include(engine/mesh/sources.cmake)
include(engine/fluid/sources.cmake)
include(engine/erosion/sources.cmake)
list(APPEND CORRODE_ENGINE_TESTS engine/world_test.cpp engine/world_sources_test.cpp
     engine/world_pieces_test.cpp engine/pillars_scene_test.cpp engine/wall_scene_test.cpp
     engine/world_erosion_test.cpp
     engine/world_bubbles_test.cpp engine/world_liquid_chem_test.cpp engine/world_coupling_test.cpp)
list(APPEND CORRODE_ENGINE_TESTS engine/world_stages_test.cpp)  # issue 22
list(APPEND CORRODE_ENGINE_TESTS engine/world_fluid_samples_test.cpp)  # issue 25
add_executable(corrode_engine_tests ${CORRODE_ENGINE_TESTS})
target_compile_options(corrode_engine_tests PRIVATE ${CORRODE_WARNINGS})
# The tests' own code (set-up, loops over results, printing) at -O1 in Release: the engine they
# call is the library's, built with the configuration's flags; -O1 (after CMake's -O3, so it wins)
# compiles these 60-odd files in about half the time (the sanitizer build uses -O1 throughout).
target_compile_options(corrode_engine_tests PRIVATE $<$<CONFIG:Release>:-O1>)
target_include_directories(corrode_engine_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# GoogleTest and the standard headers nearly every test file includes, parsed once: about a third
# of a test file's compile time was parsing them (gcc 12, -O1: 4.4 -> 3.7 s for world_pieces_test).
target_precompile_headers(corrode_engine_tests PRIVATE
    <gtest/gtest.h> <algorithm> <chrono> <cmath> <cstdio> <cstring> <filesystem> <fstream>
    <functional> <map> <memory> <random> <string> <vector>)
target_link_libraries(corrode_engine_tests PRIVATE corrode_engine GTest::gtest_main)
gtest_discover_tests(corrode_engine_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

if(CORRODE_BUILD_APP)
  add_subdirectory(render)
  add_subdirectory(app)
endif()

# The libFuzzer harnesses' seed corpora, replayed without libFuzzer (tests/fuzz, issue 28).
if(NOT CORRODE_FUZZ)
  include(fuzz/seeds.cmake)
endif()
