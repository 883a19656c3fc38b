#pragma once
/// @file
/// Developer profiling of the solver's phases (off by default): build with -DLOCOQP_SOLVER_PROFILE to
/// accumulate TSC cycles per phase i into locoqp_prof[i] (defined in qp_solver.cpp).
///   LOCOQP_PROF_START   at the start of a timed function
///   LOCOQP_PROF(i)      adds the cycles since the last mark to phase i (i < 16; 26..31: inside a
///                       Goldfarb-Idnani step)
///   LOCOQP_COUNT(i)     counts an event in locoqp_prof[i] (16 <= i < 26)

#ifdef LOCOQP_SOLVER_PROFILE
#include <x86intrin.h>
extern "C" unsigned long long locoqp_prof[32];
#define LOCOQP_PROF_START unsigned long long prof_t_ = __rdtsc();
#define LOCOQP_PROF(i)                       \
  {                                          \
    const unsigned long long n_ = __rdtsc(); \
    locoqp_prof[i] += n_ - prof_t_;          \
    prof_t_ = n_;                            \
  }
#define LOCOQP_COUNT(i) (++locoqp_prof[i]);
#else
#define LOCOQP_PROF_START
#define LOCOQP_PROF(i)
#define LOCOQP_COUNT(i)
#endif

// Developer trace of the active-set decisions (off by default): build with -DLOCOQP_SOLVER_TRACE to
// print one line per event to stderr while the global locoqp_trace is nonzero.
#ifdef LOCOQP_SOLVER_TRACE
#include <cstdio>
extern "C" int locoqp_trace;
#define LOCOQP_TRACE(...) \
  if (locoqp_trace) std::fprintf(stderr, __VA_ARGS__);
#else
#define LOCOQP_TRACE(...)
#endif
