# The test suite's SDFormat checker: libsdformat (Debian libsdformat-dev) loads a world or model file
# and prints its errors and the models, links and joints it read (tests/test_sdf_libsdformat.py).
cmake_minimum_required(VERSION 3.16)
project(exsce_sdf_check LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# sdformat9 ... sdformat14: the newest installed one (bookworm ships sdformat12)
foreach(version 14 13 12 11 10 9)
  find_package(sdformat${version} QUIET)
  if(sdformat${version}_FOUND)
    set(SDFORMAT_TARGET sdformat${version}::sdformat${version})
    break()
  endif()
endforeach()
if(NOT SDFORMAT_TARGET)
  message(FATAL_ERROR "libsdformat not found (apt-get install libsdformat-dev)")
endif()

add_executable(sdf_check sdf_check.cc)
target_link_libraries(sdf_check PRIVATE ${SDFORMAT_TARGET})
target_compile_options(sdf_check PRIVATE -Wall -Wextra)
