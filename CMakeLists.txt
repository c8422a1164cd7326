# exsce top-level CMake project: the C side that lives in this repository.
#
#   cmake -S . -B build && cmake --build build && ctest --test-dir build
#
# Builds the kinova_gen3 robot interface and its C unit tests, and (when the exsce-gen
# command is installed) generates the embedded Gen3's solvers with exsce_generate() and
# links them into examples/c/gen3_torques.c.
cmake_minimum_required(VERSION 3.16)
project(exsce LANGUAGES C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
enable_testing()

add_subdirectory(targets/kinova_gen3)

option(EXSCE_BUILD_EXAMPLES "Generate the embedded Gen3 solvers and build the C example" ON)
if(EXSCE_BUILD_EXAMPLES)
  find_program(EXSCE_GEN_EXECUTABLE exsce-gen)
  if(EXSCE_GEN_EXECUTABLE)
    include(cmake/ExsceGenerate.cmake)
    exsce_generate(gen3 SOLVER rne)
    add_executable(gen3_torques examples/c/gen3_torques.c)
    target_link_libraries(gen3_torques PRIVATE gen3 $<$<NOT:$<C_COMPILER_ID:MSVC>>:m>)
    # checks physical identities of the generated dynamics and fails when one does not hold
    add_test(NAME gen3_torques COMMAND gen3_torques)
  else()
    message(STATUS "exsce-gen not found: skipping the generated example (pip install -e . first)")
  endif()
endif()
