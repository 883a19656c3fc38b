# locoqp C++ core. Three static libraries, one per stage of the pipeline, each with its own Python
# extension module:
#   locoqp_solver   (Eigen, ProxQP fallback)  -> locoqp._solver (and the test-only locoqp._solver_testing)
#   locoqp_planning (Eigen)                   -> locoqp._planning
#   locoqp_control  (Pinocchio, solver, planning) -> locoqp._control
# Pinocchio headers are included by locoqp_control's sources only: they compile slowly.
# A stage is built once it has sources and its module file (so that stages can be developed one by one).
cmake_minimum_required(VERSION 3.18)
project(locoqp LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

# The C++ dependencies come from wheels (cmeel prefix inside site-packages), never from the system.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE LOCOQP_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
  ERROR_QUIET RESULT_VARIABLE _cmeel_rc)
if(NOT _cmeel_rc EQUAL 0 OR NOT EXISTS "${LOCOQP_CMEEL_PREFIX}")
  message(FATAL_ERROR "locoqp: could not find the cmeel prefix (pip install pin cmeel-eigen cmeel-urdfdom-headers proxsuite)")
endif()
list(PREPEND CMAKE_PREFIX_PATH "${LOCOQP_CMEEL_PREFIX}")
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)

# MuJoCo's headers and libmujoco.so.* from the mujoco wheel, the same library that `import mujoco` loads (its
# soname carries the version, so a module built against another MuJoCo does not load, and the scenario loop
# runs in Python instead). LOCOQP_MUJOCO_LIB: that library, empty when the wheel is missing;
# LOCOQP_MUJOCO_INCLUDE: its headers (the mirror's copy under scikit-build-core, see below).
execute_process(COMMAND "${Python_EXECUTABLE}" -c "import mujoco, os; print(os.path.dirname(mujoco.__file__))"
                OUTPUT_VARIABLE LOCOQP_MUJOCO_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET
                RESULT_VARIABLE _mj_rc)
file(GLOB _mj_libs "${LOCOQP_MUJOCO_DIR}/libmujoco.so.*")
set(LOCOQP_MUJOCO_LIB "")
set(LOCOQP_MUJOCO_INCLUDE "")
if(_mj_rc EQUAL 0 AND _mj_libs AND EXISTS "${LOCOQP_MUJOCO_DIR}/include/mujoco/mujoco.h")
  list(GET _mj_libs 0 LOCOQP_MUJOCO_LIB)
  set(LOCOQP_MUJOCO_INCLUDE "${LOCOQP_MUJOCO_DIR}/include")
endif()

# pip builds each install in a new isolated environment: a new temporary folder whose files are all newly
# written, and scikit-build-core then deletes the build folder's CMakeFiles/ (the object files). Compiled
# against that environment directly, the second `pip install` (e.g. ".[test]" after ".") would recompile
# everything: objects gone, new include paths, newer headers. So under scikit-build-core the dependencies'
# headers (the cmeel prefix's include/, the nanobind package, whose sources are compiled too, and the mujoco
# wheel's include/) are mirrored into the build folder, keyed on the names and versions of the wheels in the build environment
# (cmake/mirror_build_deps.py), and every compile line names the mirror. The libraries are linked from
# where they are: a relink is cheap.
if(DEFINED SKBUILD AND NOT CMAKE_VERSION VERSION_LESS 3.21)
  set(_locoqp_mirror_default ON)
else()
  set(_locoqp_mirror_default OFF)
endif()
option(LOCOQP_MIRROR_BUILD_DEPS "Compile against a mirror of the build dependencies' headers in the build folder"
       ${_locoqp_mirror_default})
set(LOCOQP_DEPS_INCLUDE "${LOCOQP_CMEEL_PREFIX}/include")
if(LOCOQP_MIRROR_BUILD_DEPS)
  get_filename_component(_cmeel_site "${LOCOQP_CMEEL_PREFIX}" DIRECTORY)
  get_filename_component(_nb_package "${nanobind_ROOT}" DIRECTORY)
  get_filename_component(_nb_site "${_nb_package}" DIRECTORY)
  file(GLOB _dists RELATIVE "${_cmeel_site}" "${_cmeel_site}/*.dist-info")
  file(GLOB _nb_dists RELATIVE "${_nb_site}" "${_nb_site}/nanobind-*.dist-info")
  list(APPEND _dists ${_nb_dists})
  set(_mirror_sources "include=${LOCOQP_CMEEL_PREFIX}/include" "nanobind=${_nb_package}")
  if(LOCOQP_MUJOCO_INCLUDE)
    get_filename_component(_mj_site "${LOCOQP_MUJOCO_DIR}" DIRECTORY)
    file(GLOB _mj_dists RELATIVE "${_mj_site}" "${_mj_site}/mujoco-*.dist-info")
    list(APPEND _dists ${_mj_dists})
    list(APPEND _mirror_sources "mujoco-include=${LOCOQP_MUJOCO_INCLUDE}")
  endif()
  list(REMOVE_DUPLICATES _dists)
  list(SORT _dists)
  string(REPLACE ";" "," _mirror_key "${_dists}")
  set(LOCOQP_DEPS_MIRROR "${CMAKE_BINARY_DIR}/deps")
  execute_process(
    COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/mirror_build_deps.py" "${_mirror_key}"
            "${LOCOQP_DEPS_MIRROR}" ${_mirror_sources}
    RESULT_VARIABLE _mirror_rc)
  if(NOT _mirror_rc EQUAL 0)
    message(FATAL_ERROR "locoqp: could not mirror the build dependencies' headers into ${LOCOQP_DEPS_MIRROR}")
  endif()
  set(LOCOQP_DEPS_INCLUDE "${LOCOQP_DEPS_MIRROR}/include")
  set(nanobind_ROOT "${LOCOQP_DEPS_MIRROR}/nanobind/cmake")
  if(LOCOQP_MUJOCO_INCLUDE)
    set(LOCOQP_MUJOCO_INCLUDE "${LOCOQP_DEPS_MIRROR}/mujoco-include")
  endif()
  # scikit-build-core deletes CMakeFiles/ (the object files) in every new isolated environment: the
  # objects of the last build are kept in a stash beside it and put back here (cmake/object_stash.py).
  set(LOCOQP_OBJECT_STASH "${CMAKE_BINARY_DIR}/object-stash")
  execute_process(
    COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/object_stash.py" restore
            "${CMAKE_BINARY_DIR}/CMakeFiles" "${LOCOQP_OBJECT_STASH}"
    RESULT_VARIABLE _restore_rc)
  if(NOT _restore_rc EQUAL 0)
    message(WARNING "locoqp: could not restore the object files of the last build (everything is compiled)")
  endif()
endif()

find_package(nanobind CONFIG REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# Developers: -DLOCOQP_DEV_OUTPUT_DIR=<repo>/python/locoqp puts the modules beside the Python sources,
# so that PYTHONPATH=python runs the tests against a plain cmake build.
set(LOCOQP_DEV_OUTPUT_DIR "" CACHE PATH "Where to write the extension modules in a development build")

# Instruction-set level of locoqp's own targets: empty (the default, and the wheel's) is the portable
# x86-64 baseline; e.g. -DLOCOQP_MARCH=x86-64-v3 (AVX2, FMA) or native adds -march=<value>. A module
# built with it stops with "illegal instruction" on a CPU without that level: never for a wheel.
set(LOCOQP_MARCH "" CACHE STRING "-march=<value> for locoqp's targets (empty: portable baseline)")
if(LOCOQP_MARCH)
  add_compile_options("-march=${LOCOQP_MARCH}")
endif()

set(LOCOQP_WARNINGS -Wall -Wextra -Wno-unused-parameter)

function(locoqp_add_module name)
  nanobind_add_module(${name} NB_STATIC ${ARGN})
  target_compile_options(${name} PRIVATE ${LOCOQP_WARNINGS})
  if(LOCOQP_DEV_OUTPUT_DIR)
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${LOCOQP_DEV_OUTPUT_DIR}")
  endif()
  # Installed in site-packages/locoqp/: the wheels' shared libraries are in site-packages/cmeel.prefix/lib.
  set_target_properties(${name} PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
  install(TARGETS ${name} LIBRARY DESTINATION locoqp)
endfunction()

# ---- solver ---------------------------------------------------------------------------------------
file(GLOB LOCOQP_SOLVER_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/solver/*.cpp")
if(LOCOQP_SOLVER_SOURCES AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings/solver_module.cpp")
  # ProxQP's dense solver is header-only: its headers come from the proxsuite wheel. Its CMake package
  # would also demand cereal (serialization), which the fallback does not use.
  if(NOT EXISTS "${LOCOQP_CMEEL_PREFIX}/include/proxsuite/proxqp/dense/dense.hpp")
    message(FATAL_ERROR "locoqp: ProxQP headers not found under ${LOCOQP_CMEEL_PREFIX}/include (pip install proxsuite)")
  endif()
  add_library(locoqp_solver STATIC ${LOCOQP_SOLVER_SOURCES})
  target_include_directories(locoqp_solver PUBLIC "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>")
  target_link_libraries(locoqp_solver PUBLIC Eigen3::Eigen)
  target_include_directories(locoqp_solver SYSTEM PRIVATE "${LOCOQP_DEPS_INCLUDE}")
  # -Wno-psabi: the 4-wide vector helpers are always inlined (no call passes a vector across the ABI)
  target_compile_options(locoqp_solver PRIVATE ${LOCOQP_WARNINGS} -Wno-psabi)
  locoqp_add_module(_solver cpp/bindings/solver_module.cpp)
  target_link_libraries(_solver PRIVATE locoqp_solver)
  # Test-only hooks (allocation counter, C++ timing loop): a module of their own, installed with the
  # package but never imported by it (the tests and bench/ use it).
  locoqp_add_module(_solver_testing cpp/testing/solver_testing_module.cpp)
  target_include_directories(_solver_testing PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings")
  target_link_libraries(_solver_testing PRIVATE locoqp_solver)
endif()

# ---- planning -------------------------------------------------------------------------------------
file(GLOB LOCOQP_PLANNING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/planning/*.cpp")
if(LOCOQP_PLANNING_SOURCES AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings/planning_module.cpp")
  add_library(locoqp_planning STATIC ${LOCOQP_PLANNING_SOURCES})
  target_include_directories(locoqp_planning PUBLIC "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>")
  target_link_libraries(locoqp_planning PUBLIC Eigen3::Eigen)
  target_compile_options(locoqp_planning PRIVATE ${LOCOQP_WARNINGS})
  locoqp_add_module(_planning cpp/bindings/planning_module.cpp)
  target_link_libraries(_planning PRIVATE locoqp_planning)
endif()

# ---- control --------------------------------------------------------------------------------------
file(GLOB LOCOQP_CONTROL_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/control/*.cpp")
if(LOCOQP_CONTROL_SOURCES AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings/control_module.cpp")
  find_package(pinocchio REQUIRED)
  add_library(locoqp_control STATIC ${LOCOQP_CONTROL_SOURCES})
  target_include_directories(locoqp_control PUBLIC "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>")
  target_link_libraries(locoqp_control PUBLIC locoqp_solver locoqp_planning Eigen3::Eigen PRIVATE pinocchio::pinocchio)
  target_compile_options(locoqp_control PRIVATE ${LOCOQP_WARNINGS})
  # Pinocchio's target brings -fopenmp; with it Eigen would run large matrix products on an OpenMP team, a
  # thread hand-off on the control tick (and libgomp in every link line). The tick stays on the caller's thread.
  target_compile_definitions(locoqp_control PRIVATE EIGEN_DONT_PARALLELIZE)
  locoqp_add_module(_control cpp/bindings/control_module.cpp cpp/bindings/walking_bindings.cpp)
  target_link_libraries(_control PRIVATE locoqp_control)
  # Test and benchmark hooks (allocation tracing, failure injection): a module of their own, which no shipped
  # module imports (tests/ and bench/ do).
  locoqp_add_module(_control_testing cpp/testing/control_testing_module.cpp)
  target_link_libraries(_control_testing PRIVATE locoqp_control)

  # The scenario loop's walking ticks against MuJoCo in C++ (locoqp._mujoco_loop), with MuJoCo from the
  # mujoco wheel (LOCOQP_MUJOCO_LIB, found at the top of this file).
  if(LOCOQP_MUJOCO_LIB)
    locoqp_add_module(_mujoco_loop cpp/bindings/mujoco_loop_module.cpp)
    target_include_directories(_mujoco_loop SYSTEM PRIVATE "${LOCOQP_MUJOCO_INCLUDE}")
    target_link_libraries(_mujoco_loop PRIVATE locoqp_control "${LOCOQP_MUJOCO_LIB}")
    # installed: site-packages/locoqp/ beside site-packages/mujoco/ (the wheel's libmujoco)
    set_target_properties(_mujoco_loop PROPERTIES BUILD_RPATH "${LOCOQP_CMEEL_PREFIX}/lib;${LOCOQP_MUJOCO_DIR}"
                          INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib;$ORIGIN/../mujoco")
  else()
    message(STATUS "locoqp: _mujoco_loop not built (needs the mujoco wheel's headers and libmujoco.so.*): "
                   "the scenario loop runs in Python")
  endif()

  # ---- C++ API for integrators: headers, static libraries and a CMake package under <prefix>/locoqp/cpp
  # (in a wheel: site-packages/locoqp/cpp). find_package(locoqp CONFIG) then target locoqp::locoqp_control.
  option(LOCOQP_INSTALL_CPP_API "Install the C++ headers, libraries and CMake package config" ON)
  if(LOCOQP_INSTALL_CPP_API)
    set(_cpp_dest locoqp/cpp)
    foreach(_lib locoqp_solver locoqp_planning locoqp_control)
      target_include_directories(${_lib} INTERFACE "$<INSTALL_INTERFACE:${_cpp_dest}/include>")
    endforeach()
    install(TARGETS locoqp_solver locoqp_planning locoqp_control EXPORT locoqpTargets
            ARCHIVE DESTINATION ${_cpp_dest}/lib)
    install(DIRECTORY cpp/include/locoqp DESTINATION ${_cpp_dest}/include FILES_MATCHING PATTERN "*.hpp")
    install(EXPORT locoqpTargets NAMESPACE locoqp:: DESTINATION ${_cpp_dest}/lib/cmake/locoqp)
    install(FILES cmake/locoqpConfig.cmake DESTINATION ${_cpp_dest}/lib/cmake/locoqp)
  endif()

  # ---- the C++ example: the walking loop with no Python (cpp/examples/README.md)
  option(LOCOQP_BUILD_EXAMPLES "Build the C++ example programs" OFF)
  if(LOCOQP_BUILD_EXAMPLES)
    add_executable(walk_replay cpp/examples/walk_replay.cpp)
    target_link_libraries(walk_replay PRIVATE locoqp_control)
    target_compile_options(walk_replay PRIVATE ${LOCOQP_WARNINGS})
    set_target_properties(walk_replay PROPERTIES BUILD_RPATH "${LOCOQP_CMEEL_PREFIX}/lib")
    # walk_mujoco: the closed loop against MuJoCo's C API from the mujoco wheel (headers and libmujoco.so.*)
    if(LOCOQP_MUJOCO_LIB)
      add_executable(walk_mujoco cpp/examples/walk_mujoco.cpp)
      target_include_directories(walk_mujoco SYSTEM PRIVATE "${LOCOQP_MUJOCO_INCLUDE}")
      target_link_libraries(walk_mujoco PRIVATE locoqp_control "${LOCOQP_MUJOCO_LIB}")
      target_compile_options(walk_mujoco PRIVATE ${LOCOQP_WARNINGS})
      set_target_properties(walk_mujoco PROPERTIES BUILD_RPATH "${LOCOQP_CMEEL_PREFIX}/lib;${LOCOQP_MUJOCO_DIR}")
    else()
      message(STATUS "locoqp: walk_mujoco not built (needs the mujoco wheel's headers and libmujoco.so.*)")
    endif()
  endif()
endif()

# ---- the object files into the stash after each build (see LOCOQP_MIRROR_BUILD_DEPS above) ---------
if(LOCOQP_MIRROR_BUILD_DEPS)
  add_custom_target(locoqp_object_stash ALL
    COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/object_stash.py" stash
            "${CMAKE_BINARY_DIR}/CMakeFiles" "${LOCOQP_OBJECT_STASH}"
    VERBATIM)
  foreach(_module _solver _planning _control)
    if(TARGET ${_module})
      add_dependencies(locoqp_object_stash ${_module})
    endif()
  endforeach()
endif()

# ---- the imported targets' headers from the mirror (see LOCOQP_MIRROR_BUILD_DEPS above) -------------
# Eigen's, Pinocchio's, Boost's, coal's ... CMake packages name include folders under a cmeel prefix (the
# current build environment's, or a cached one of an earlier environment): all now name the mirror.
if(LOCOQP_MIRROR_BUILD_DEPS)
  get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _imported)
    foreach(_prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
      get_target_property(_dirs ${_target} ${_prop})
      if(_dirs)
        string(REGEX REPLACE "[^;]*/cmeel\\.prefix/include" "${LOCOQP_DEPS_INCLUDE}" _dirs "${_dirs}")
        set_target_properties(${_target} PROPERTIES ${_prop} "${_dirs}")
      endif()
    endforeach()
  endforeach()
endif()
