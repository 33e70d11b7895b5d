cmake_minimum_required(VERSION 3.20)
project(Corrode VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CORRODE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CORRODE_BUILD_APP "Build the app and renderer (needs GLFW, ImGui, EGL)" ON)
option(CORRODE_BUILD_TESTS "Build the tests" ON)
option(CORRODE_BUILD_BENCH "Build the benchmarks (needs Google Benchmark, OpenVDB)" ON)
option(CORRODE_FUZZ "Build the libFuzzer harnesses in tests/fuzz (needs clang; see scripts/fuzz.sh)" OFF)

if(CORRODE_SANITIZE OR CORRODE_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(CORRODE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CORRODE_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14)")
  endif()
  # The harnesses link the sanitized engine that the engine tests link too, so `scripts/test.sh
  # --sanitize` builds it once for both. libFuzzer's coverage (-fsanitize=fuzzer-no-link, below:
  # the sanitizer runtime stubs its hooks where libFuzzer is not linked) goes only into the
  # readers the harnesses drive: its comparison hooks made the solvers' hot loops in the tests
  # several times slower.
endif()

set(CORRODE_WARNINGS -Wall -Wextra -Wshadow=local -Wno-missing-field-initializers)
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")  # the sanitizer build: clang has no -Wshadow=local
  set(CORRODE_WARNINGS -Wall -Wextra -Wno-missing-field-initializers)
endif()

find_package(Threads REQUIRED)
find_package(glm REQUIRED)

# Folders that programs find from any working directory.
set(CORRODE_SHADER_DIR "${CMAKE_CURRENT_SOURCE_DIR}/shaders")
set(CORRODE_ASSET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/assets")

add_subdirectory(engine)
if(CORRODE_FUZZ)
  set(CORRODE_FUZZ_COVERED engine/scene/scene_json.cpp engine/scene/checkpoint.cpp engine/model/obj_import.cpp
      engine/model/build.cpp engine/shoot/replay.cpp)
  list(TRANSFORM CORRODE_FUZZ_COVERED PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  set_property(SOURCE ${CORRODE_FUZZ_COVERED} DIRECTORY engine APPEND PROPERTY COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
endif()
if(CORRODE_BUILD_APP)
  add_subdirectory(app)
endif()
if(CORRODE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CORRODE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(CORRODE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
