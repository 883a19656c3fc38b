# locoqp's C++ benchmark harness (issue 13, "one fair benchmark"): locoqp and C++ peer solvers in one
# process on the same recorded QP sequence. Built on its own, never by the Python package's build:
#
#   python bench/cpp/fetch_sources.py            # DAQP's C sources from its released package (sdist)
#   cmake -S bench/cpp -B build/bench-cpp -DCMAKE_BUILD_TYPE=Release -DPython_EXECUTABLE=$(which python)
#   cmake --build build/bench-cpp -j2            # -> build/bench-cpp/lqbench
#
# Every library compiles with the same flags (Release: -O3 -DNDEBUG), as locoqp's own build; no -march
# unless -DLOCOQP_MARCH=<level> (e.g. x86-64-v3), which then applies to everything compiled here (locoqp,
# DAQP, cvxpygen's code, and the peers' headers: ProxQP whole, qpOASES and eiquadprog wrappers; the
# qpOASES and eiquadprog libraries themselves are the wheels' prebuilt portable binaries). With x86-64-v3
# the eiquadprog rows crash (its prebuilt library and the AVX-compiled wrapper disagree on Eigen's
# alignment): run such a build with --solvers locoqp,daqp,proxqp,qpoases.
# Peers, all from wheels in the Python environment's cmeel prefix unless noted:
#   ProxQP (proxsuite, header-only), qpOASES (cmeel-qpoases), eiquadprog (eiquadprog), DAQP (C sources of
#   the daqp sdist, -DLQBENCH_DAQP_SOURCE_DIR=<sdist>/csrc), cvxpygen's generated OSQP solver
#   (-DLQBENCH_CVXPYGEN_DIR=<generated code dir>, see bench/cvxpygen_codegen.py; optional).
cmake_minimum_required(VERSION 3.18)
project(locoqp_bench_harness LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(LOCOQP_MARCH "" CACHE STRING "-march=<value> for every library compiled here (empty: portable baseline)")
if(LOCOQP_MARCH)
  add_compile_options("-march=${LOCOQP_MARCH}")
endif()
get_filename_component(LOCOQP_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)

# The cmeel prefix of the Python environment, found as the top-level CMakeLists finds it.
find_package(Python 3.10 COMPONENTS Interpreter REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake OUTPUT_VARIABLE CMEEL_PREFIX
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0 OR NOT EXISTS "${CMEEL_PREFIX}")
  message(FATAL_ERROR "lqbench: no cmeel prefix (pip install cmeel-eigen proxsuite cmeel-qpoases eiquadprog)")
endif()
list(PREPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
foreach(_h proxsuite/proxqp/dense/dense.hpp qpOASES.hpp eiquadprog/eiquadprog-fast.hpp)
  if(NOT EXISTS "${CMEEL_PREFIX}/include/${_h}")
    message(FATAL_ERROR "lqbench: ${_h} not found under ${CMEEL_PREFIX}/include (pip install cmeel-eigen proxsuite cmeel-qpoases eiquadprog, the bench-cpp extra)")
  endif()
endforeach()
find_library(QPOASES_LIB qpOASES PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
find_library(EIQUADPROG_LIB eiquadprog PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)

# locoqp's solver, from its sources (the same files the Python package builds into locoqp_solver).
file(GLOB LOCOQP_SOLVER_SOURCES CONFIGURE_DEPENDS "${LOCOQP_ROOT}/cpp/src/solver/*.cpp")
add_library(lq_solver STATIC ${LOCOQP_SOLVER_SOURCES})
target_include_directories(lq_solver PUBLIC "${LOCOQP_ROOT}/cpp/include")
target_include_directories(lq_solver SYSTEM PRIVATE "${CMEEL_PREFIX}/include")
target_link_libraries(lq_solver PUBLIC Eigen3::Eigen)
target_compile_options(lq_solver PRIVATE -Wno-psabi)

set(LQBENCH_DAQP_SOURCE_DIR "${LOCOQP_ROOT}/build/bench-deps/daqp/csrc" CACHE PATH "DAQP's csrc folder (from its sdist)")
set(LQBENCH_CVXPYGEN_DIR "" CACHE PATH "cvxpygen's generated code folder (empty: no cvxpygen row)")

set(LQBENCH_SOURCES harness.cpp common.cpp qp_sequence_file.cpp peers_locoqp.cpp peers_proxqp.cpp
    peers_qpoases.cpp peers_eiquadprog.cpp)
if(EXISTS "${LQBENCH_DAQP_SOURCE_DIR}/src/daqp.c")
  file(GLOB DAQP_SOURCES "${LQBENCH_DAQP_SOURCE_DIR}/src/*.c")
  add_library(lq_daqp STATIC ${DAQP_SOURCES})
  target_include_directories(lq_daqp PUBLIC "${LQBENCH_DAQP_SOURCE_DIR}/include")
  target_link_libraries(lq_daqp PUBLIC m)
  list(APPEND LQBENCH_SOURCES peers_daqp.cpp)
else()
  message(WARNING "lqbench: no DAQP sources at ${LQBENCH_DAQP_SOURCE_DIR} (python bench/cpp/fetch_sources.py): no DAQP rows")
  list(APPEND LQBENCH_SOURCES peers_absent_daqp.cpp)
endif()
if(LQBENCH_CVXPYGEN_DIR)
  include("${CMAKE_CURRENT_SOURCE_DIR}/cvxpygen.cmake")
  list(APPEND LQBENCH_SOURCES peers_cvxpygen.cpp)
else()
  list(APPEND LQBENCH_SOURCES peers_absent_cvxpygen.cpp)
endif()

add_executable(lqbench ${LQBENCH_SOURCES})
target_include_directories(lqbench SYSTEM PRIVATE "${CMEEL_PREFIX}/include")
target_link_libraries(lqbench PRIVATE lq_solver ${QPOASES_LIB} ${EIQUADPROG_LIB})
if(TARGET lq_daqp)
  target_link_libraries(lqbench PRIVATE lq_daqp)
endif()
if(TARGET lq_cvxpygen)
  target_link_libraries(lqbench PRIVATE lq_cvxpygen)
endif()
target_compile_options(lqbench PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-psabi)
set_target_properties(lqbench PROPERTIES BUILD_RPATH "${CMEEL_PREFIX}/lib")

# One-sided against two-sided rows of locoqp, side by side (rows_ab.cpp): build/bench-cpp/lqrows SEQ.bin [repeats]
add_executable(lqrows rows_ab.cpp qp_sequence_file.cpp)
target_link_libraries(lqrows PRIVATE lq_solver)
target_compile_options(lqrows PRIVATE -Wall -Wextra -Wno-psabi)

# locoqp with and without the warm-start recall per QP size, side by side (recall_ab.cpp):
# build/bench-cpp/lqrecall SEQ.bin [repeats]
add_executable(lqrecall recall_ab.cpp qp_sequence_file.cpp)
target_link_libraries(lqrecall PRIVATE lq_solver)
target_compile_options(lqrecall PRIVATE -Wall -Wextra -Wno-psabi)
