#include "locoqp/planning/com_height_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace locoqp {

ComHeightTrajectory::ComHeightTrajectory(double height_m) : constant_height_m_(height_m) {
  if (!(std::isfinite(height_m) && height_m > 0.0))
    throw std::invalid_argument("com_height: expected a finite height > 0 (m), got " + std::to_string(height_m));
}

ComHeightTrajectory::ComHeightTrajectory(const std::vector<double>& t, const std::vector<double>& z,
                                         const std::vector<double>& zd, const std::vector<double>& zdd) {
  const std::size_t n = t.size();
  if (n < 2) throw std::invalid_argument("height_times: expected at least 2 knots");
  if (z.size() != n) throw std::invalid_argument("height: expected one value per height knot");
  if (zd.size() != n) throw std::invalid_argument("height_dot: expected one value per height knot");
  if (zdd.size() != n) throw std::invalid_argument("height_ddot: expected one value per height knot");
  for (std::size_t k = 0; k < n; ++k) {
    if (!std::isfinite(t[k])) throw std::invalid_argument("height_times: values must be finite");
    if (k > 0 && !(t[k] > t[k - 1])) throw std::invalid_argument("height_times: must be strictly increasing");
    if (!(std::isfinite(z[k]) && z[k] > 0.0))
      throw std::invalid_argument("height: values must be finite and > 0 (m), got " + std::to_string(z[k]));
    if (!std::isfinite(zd[k])) throw std::invalid_argument("height_dot: values must be finite");
    if (!std::isfinite(zdd[k])) throw std::invalid_argument("height_ddot: values must be finite");
  }
  times_s_ = t;
  coeffs_.resize(n - 1);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double T = t[k + 1] - t[k];
    // Quintic Hermite in s in [0, 1], derivatives scaled by T.
    const double p0 = z[k], v0 = zd[k] * T, a0 = zdd[k] * T * T;
    const double p1 = z[k + 1], v1 = zd[k + 1] * T, a1 = zdd[k + 1] * T * T;
    Eigen::Matrix<double, 6, 1> c;
    c(0) = p0;
    c(1) = v0;
    c(2) = 0.5 * a0;
    c(3) = 10.0 * (p1 - p0) - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    c(4) = -15.0 * (p1 - p0) + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    c(5) = 6.0 * (p1 - p0) - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1;
    coeffs_[k] = c;
  }
}

void ComHeightTrajectory::evaluate(double t_s, double& z_m, double& zd_mps, double& zdd_mps2) const {
  if (times_s_.empty()) {
    z_m = constant_height_m_;
    zd_mps = 0.0;
    zdd_mps2 = 0.0;
    return;
  }
  const std::size_t n = times_s_.size();
  std::size_t k;
  double s;
  if (t_s <= times_s_.front()) {
    k = 0;
    s = 0.0;
  } else if (t_s >= times_s_.back()) {
    k = n - 2;
    s = 1.0;
  } else {
    k = static_cast<std::size_t>(std::upper_bound(times_s_.begin(), times_s_.end(), t_s) - times_s_.begin()) - 1;
    s = (t_s - times_s_[k]) / (times_s_[k + 1] - times_s_[k]);
  }
  const auto& c = coeffs_[k];
  const double T = times_s_[k + 1] - times_s_[k];
  z_m = c(0) + s * (c(1) + s * (c(2) + s * (c(3) + s * (c(4) + s * c(5)))));
  const double dz = c(1) + s * (2.0 * c(2) + s * (3.0 * c(3) + s * (4.0 * c(4) + s * 5.0 * c(5))));
  const double ddz = 2.0 * c(2) + s * (6.0 * c(3) + s * (12.0 * c(4) + s * 20.0 * c(5)));
  const bool outside = t_s < times_s_.front() || t_s > times_s_.back();
  zd_mps = outside ? 0.0 : dz / T;
  zdd_mps2 = outside ? 0.0 : ddz / (T * T);
}

double ComHeightTrajectory::startTime() const {
  return times_s_.empty() ? -std::numeric_limits<double>::infinity() : times_s_.front();
}

double ComHeightTrajectory::endTime() const {
  return times_s_.empty() ? std::numeric_limits<double>::infinity() : times_s_.back();
}

void ComHeightTrajectory::bounds(double& min_height_m, double& min_height_ddot_mps2) const {
  if (times_s_.empty()) {
    min_height_m = constant_height_m_;
    min_height_ddot_mps2 = 0.0;
    return;
  }
  min_height_m = std::numeric_limits<double>::infinity();
  min_height_ddot_mps2 = std::numeric_limits<double>::infinity();
  constexpr int kSamples = 64;
  for (std::size_t k = 0; k + 1 < times_s_.size(); ++k) {
    const double T = times_s_[k + 1] - times_s_[k];
    for (int i = 0; i <= kSamples; ++i) {
      double z, zd, zdd;
      evaluate(times_s_[k] + T * i / kSamples, z, zd, zdd);
      min_height_m = std::min(min_height_m, z);
      min_height_ddot_mps2 = std::min(min_height_ddot_mps2, zdd);
    }
  }
}

}  // namespace locoqp
