# cvxpygen's generated solver (bench/cvxpygen_codegen.py) as a static library lq_cvxpygen. The generated
# CMakeLists hands its source and include lists (cpg_src, cpg_include) to this scope.
add_subdirectory("${LQBENCH_CVXPYGEN_DIR}/c" cvxpygen_generated EXCLUDE_FROM_ALL)
add_library(lq_cvxpygen STATIC ${cpg_src})
target_include_directories(lq_cvxpygen PUBLIC ${cpg_include})
target_compile_options(lq_cvxpygen PRIVATE -O3 -w)
target_link_libraries(lq_cvxpygen PUBLIC m)
