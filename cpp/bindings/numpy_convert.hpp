#pragma once
// numpy -> Eigen conversions shared by the solver's extension modules (locoqp._solver and the test-only
// locoqp._solver_testing): copies into reusable column-major buffers, errors naming the argument.

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <Eigen/Core>

#include <cstdint>
#include <stdexcept>
#include <string>

namespace locoqp::bindings {

using Arr = nanobind::ndarray<const double, nanobind::device::cpu>;

inline void copyVector(const Arr& a, const char* name, Eigen::VectorXd& out) {
  if (a.ndim() != 1) throw std::invalid_argument(std::string(name) + " must be a 1-D array, got " + std::to_string(a.ndim()) + "-D");
  const Eigen::Index k = static_cast<Eigen::Index>(a.shape(0));
  if (out.size() != k) out.resize(k);
  const double* d = a.data();
  const int64_t s = a.stride(0);
  for (Eigen::Index i = 0; i < k; ++i) out[i] = d[i * s];
}

inline void copyMatrix(const Arr& a, const char* name, Eigen::MatrixXd& out) {
  if (a.ndim() != 2) throw std::invalid_argument(std::string(name) + " must be a 2-D array, got " + std::to_string(a.ndim()) + "-D");
  const Eigen::Index r = static_cast<Eigen::Index>(a.shape(0)), c = static_cast<Eigen::Index>(a.shape(1));
  if (out.rows() != r || out.cols() != c) out.resize(r, c);
  const double* d = a.data();
  const int64_t s0 = a.stride(0), s1 = a.stride(1);
  if (s1 == 1 && s0 == c) {
    // C order (numpy's default) into column-major: four rows at a time, each read as a contiguous
    // stream, each column's four entries written together
    Eigen::Index i = 0;
    double* o = out.data();
    for (; i + 4 <= r; i += 4) {
      const double* r0 = d + i * c;
      const double* r1 = r0 + c;
      const double* r2 = r1 + c;
      const double* r3 = r2 + c;
      for (Eigen::Index j = 0; j < c; ++j) {
        double* col = o + j * r + i;
        col[0] = r0[j];
        col[1] = r1[j];
        col[2] = r2[j];
        col[3] = r3[j];
      }
    }
    for (; i < r; ++i)
      for (Eigen::Index j = 0; j < c; ++j) o[j * r + i] = d[i * c + j];
    return;
  }
  for (Eigen::Index j = 0; j < c; ++j)
    for (Eigen::Index i = 0; i < r; ++i) out(i, j) = d[i * s0 + j * s1];
}

}  // namespace locoqp::bindings
