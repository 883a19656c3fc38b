# locoqp's C++ API: find_package(locoqp CONFIG REQUIRED) gives locoqp::locoqp_control (the walking and
# whole-body controllers), locoqp::locoqp_planning and locoqp::locoqp_solver (static libraries).
# Its dependencies come from the same wheels as locoqp's: put site-packages/cmeel.prefix on CMAKE_PREFIX_PATH
# (python -m cmeel cmake prints it). See docs/realtime.md.
include(CMakeFindDependencyMacro)
find_dependency(Eigen3 3.4 NO_MODULE)
find_dependency(pinocchio)
include("${CMAKE_CURRENT_LIST_DIR}/locoqpTargets.cmake")
