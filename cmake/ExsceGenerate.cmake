# exsce_generate(): generate exsce solvers from robot model files inside your own CMake project.
#
#   include(path/to/exsce/cmake/ExsceGenerate.cmake)
#   # or, with exsce installed by pip (no checkout):
#   execute_process(COMMAND exsce-gen cmake-module OUTPUT_VARIABLE exsce_module OUTPUT_STRIP_TRAILING_WHITESPACE)
#   include(${exsce_module})
#   exsce_generate(<name>
#     [MODELS <file>...]            # JSON-LD model files (none and no URDF: the embedded Gen3)
#     [URDF <file>]                 # or one URDF file
#     [SOLVER rne|fpk|gravity]      # solver the generated print main runs (default rne);
#                                   # the library always contains all built-in solvers
#     [OUTPUT_DIR <dir>]            # default ${CMAKE_CURRENT_BINARY_DIR}/<name>-generated
#     [GENERATOR <command>...]      # default: the exsce-gen program found on PATH
#     [ARGS <arg>...])              # extra exsce-gen arguments
#   target_link_libraries(my_firmware PRIVATE <name>)
#
# The generator runs when CMake configures; the model files are registered as configure
# dependencies, so editing one of them makes the next build re-run CMake and regenerate the
# solver. <name> is an INTERFACE target that links the generated static library
# (exsce::<prefix>_solvers) and carries its include directory (header <prefix>_solvers.h).
include_guard(GLOBAL)

function(exsce_generate name)
  cmake_parse_arguments(EXG "" "URDF;SOLVER;OUTPUT_DIR" "MODELS;GENERATOR;ARGS" ${ARGN})
  if(EXG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "exsce_generate(${name}): unknown arguments ${EXG_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT EXG_SOLVER)
    set(EXG_SOLVER rne)
  endif()
  if(NOT EXG_OUTPUT_DIR)
    set(EXG_OUTPUT_DIR "${CMAKE_CURRENT_BINARY_DIR}/${name}-generated")
  endif()
  if(NOT EXG_GENERATOR)
    find_program(EXSCE_GEN_EXECUTABLE exsce-gen REQUIRED)
    set(EXG_GENERATOR "${EXSCE_GEN_EXECUTABLE}")
  endif()
  set(inputs "")
  foreach(f IN LISTS EXG_MODELS EXG_URDF)
    get_filename_component(abs "${f}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
    list(APPEND inputs "${abs}")
  endforeach()
  set(cmd ${EXG_GENERATOR} --target print --solver ${EXG_SOLVER} -o "${EXG_OUTPUT_DIR}" ${EXG_ARGS})
  if(EXG_URDF)
    get_filename_component(urdf "${EXG_URDF}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
    list(APPEND cmd --urdf "${urdf}")
  endif()
  foreach(f IN LISTS EXG_MODELS)
    get_filename_component(abs "${f}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
    list(APPEND cmd "${abs}")
  endforeach()
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${inputs})
  message(STATUS "exsce_generate(${name}): ${EXG_SOLVER} solver into ${EXG_OUTPUT_DIR}")
  execute_process(COMMAND ${cmd} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "exsce_generate(${name}): generation failed (${rc}):\n${out}${err}")
  endif()
  set_property(GLOBAL PROPERTY EXSCE_LAST_LIBRARY "")
  add_subdirectory("${EXG_OUTPUT_DIR}" "${CMAKE_CURRENT_BINARY_DIR}/${name}-build")
  get_property(lib GLOBAL PROPERTY EXSCE_LAST_LIBRARY)
  if(NOT lib)
    message(FATAL_ERROR "exsce_generate(${name}): ${EXG_OUTPUT_DIR} does not define an exsce solver library")
  endif()
  add_library(${name} INTERFACE)
  target_link_libraries(${name} INTERFACE ${lib})
endfunction()
