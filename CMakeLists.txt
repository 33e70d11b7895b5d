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
  # libFuzzer's coverage in everything the harnesses link, on top of the sanitizers. The same
  # objects link into the ordinary tests too (the sanitizer runtime stubs the coverage hooks), so
  # `scripts/test.sh --sanitize` builds the engine once for its tests and the fuzzers.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

set(CORRODE_WARNINGS -Wall -Wextra -Wshadow=local -Wno-missing-field-initializers)

find_package(Threads REQUIRED)
find_package(glm REQUIRED)

# Folders that programs find from any working directory.
set(CORRODE_SHADER_DIR "${CMAKE_CURRENT_SOURCE_DIR}/shaders")
set(CORRODE_ASSET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/assets")

add_subdirectory(engine)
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
