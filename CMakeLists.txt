# bleedsim: blood running out of a wound and down a skin surface (SPH, Ueda et al.).
cmake_minimum_required(VERSION 3.25)
project(bleedsim VERSION 0.1.0 LANGUAGES CXX)

option(BLEEDSIM_BUILD_SERVER "Build bleedsim-server (Boost.Beast)" ON)
option(BLEEDSIM_BUILD_VIEWER "Install the browser viewer's npm packages" ON)
option(BLEEDSIM_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(BLEEDSIM_BUILD_TESTS "Build the tests and register them with CTest" ON)
option(BLEEDSIM_WERROR "Treat compiler warnings as errors" OFF)
option(BLEEDSIM_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Warnings for the project's own targets only (not for the generated protobuf code).
add_library(bleedsim_warnings INTERFACE)
target_compile_options(bleedsim_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wnon-virtual-dtor -Wconversion -Wno-sign-conversion
  $<$<BOOL:${BLEEDSIM_WERROR}>:-Werror>)
if(BLEEDSIM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(TBB REQUIRED)
find_package(assimp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(OpenVDBLib REQUIRED)

set(BLEEDSIM_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")

if(BLEEDSIM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

add_subdirectory(engine)
add_subdirectory(proto)
add_subdirectory(client_cli)
if(BLEEDSIM_BUILD_SERVER)
  add_subdirectory(server)
endif()
if(BLEEDSIM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(BLEEDSIM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
