cmake_minimum_required(VERSION 3.25)
project(efase VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(EFASE_TESTS "Build the test suites" ON)
option(EFASE_BENCHMARKS "Build the benchmarks under tests/bench" ON)
option(EFASE_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(EFASE_ASAN "Build with AddressSanitizer" OFF)
option(EFASE_UBSAN "Build with UndefinedBehaviorSanitizer" OFF)
option(EFASE_TSAN "Build with ThreadSanitizer" OFF)
set(EFASE_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder of real files written by other tools (shared/data)")

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(EfaseHelpers)
efase_set_warnings_and_sanitizers()
if(EFASE_FUZZ)
  # Coverage instrumentation and sanitizers for every library the fuzzers link.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

include_directories("${PROJECT_SOURCE_DIR}")

if(EFASE_TESTS OR EFASE_FUZZ)
  enable_testing()
endif()
if(EFASE_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(base)
add_subdirectory(devices)
add_subdirectory(sim)
add_subdirectory(ingest)
add_subdirectory(database)
if(NOT EFASE_FUZZ)
  add_subdirectory(app)  # the fuzz build holds the libraries and fuzzers only
endif()
add_subdirectory(tests)
