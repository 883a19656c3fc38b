#include "locoqp/control/walking_plan_table.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace locoqp {

namespace {

// Minimum jerk s, s', s'' and the bump b, b', b'' (locoqp.planning.swing: the same polynomials).
double S0(double x) { return x * x * x * (10.0 + x * (-15.0 + 6.0 * x)); }
double S1(double x) { return 30.0 * x * x * (1.0 - x) * (1.0 - x); }
double S2(double x) { return 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x); }
double B0(double x) {
  const double y = x * (1.0 - x);
  return 64.0 * y * y * y;
}
double B1(double x) {
  const double y = x * (1.0 - x);
  return 192.0 * y * y * (1.0 - 2.0 * x);
}
double B2(double x) {
  const double y = x * (1.0 - x);
  return 384.0 * y * (1.0 - 2.0 * x) * (1.0 - 2.0 * x) - 384.0 * y * y;
}
double clamp01(double x) { return std::min(1.0, std::max(0.0, x)); }

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("WalkingPlanTable: " + what); }

void checkTable(const char* name, const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols) {
  if (m.rows() != rows || m.cols() != cols) {
    std::ostringstream msg;
    msg << name << " must be " << rows << " x " << cols << ", got " << m.rows() << " x " << m.cols();
    fail(msg.str());
  }
  if (!m.allFinite()) fail(std::string(name) + " has a non-finite entry");
}

Eigen::Matrix3d rowMajor3(const Eigen::MatrixXd& m, Eigen::Index row, Eigen::Index col) {
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = m(row, col + 3 * i + j);
  return R;
}

Eigen::Vector3d vec3(const Eigen::MatrixXd& m, Eigen::Index row, Eigen::Index col) {
  return Eigen::Vector3d(m(row, col), m(row, col + 1), m(row, col + 2));
}

void checkShape(const char* name, const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols) {
  if (m.rows() != rows || m.cols() != cols) {
    std::ostringstream msg;
    msg << name << " must be " << rows << " x " << cols << ", got " << m.rows() << " x " << m.cols();
    fail(msg.str());
  }
}

}  // namespace

std::shared_ptr<WalkingPlanTable> WalkingPlanTable::fromPacked(
    double t_start_s, double dt_s, const Eigen::MatrixXd& q_table, const Eigen::MatrixXd& v_table,
    const Eigen::MatrixXd& a_table, const Eigen::MatrixXd& dq_table, const Eigen::MatrixXd& steps,
    const Eigen::MatrixXd& swings, const Eigen::MatrixXd& stance_left, const Eigen::MatrixXd& stance_right,
    const Eigen::MatrixXd& toe_offs, std::shared_ptr<const ZmpPlan> zmp_plan, double com_z0_m,
    const Eigen::MatrixXd& com_blends, const Eigen::VectorXd& support_t_s, const Eigen::VectorXd& support_z_m) {
  const Eigen::Index n = steps.rows();
  checkShape("steps", steps, n, 3);
  checkShape("swings", swings, n, 45);
  checkShape("stance_left", stance_left, n + 1, 12);
  checkShape("stance_right", stance_right, n + 1, 12);
  checkShape("toe_offs", toe_offs, toe_offs.rows(), 3);
  checkShape("com_blends", com_blends, com_blends.rows(), 3);
  std::vector<PlannedStep> st(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    PlannedStep& s = st[static_cast<std::size_t>(i)];
    s.side = static_cast<int>(steps(i, 0));
    if (s.side != steps(i, 0)) fail("steps[:, 0] (side) must be 0 or 1");
    s.t_liftoff_s = steps(i, 1);
    s.t_touchdown_s = steps(i, 2);
    SwingTrajectoryTable& w = s.swing;
    w.t0_s = swings(i, 0);
    w.duration_s = swings(i, 1);
    w.p0_W = vec3(swings, i, 2);
    w.dp_W = vec3(swings, i, 5);
    w.R0_WF = rowMajor3(swings, i, 8);
    w.R0K = rowMajor3(swings, i, 17);
    w.R0KK = rowMajor3(swings, i, 26);
    w.w_rel = vec3(swings, i, 35);
    w.w_W = vec3(swings, i, 38);
    w.angle_rad = swings(i, 41);
    w.apex_height_m = swings(i, 42);
    w.lead_a = swings(i, 43);
    w.lead_b = swings(i, 44);
  }
  std::array<std::vector<PlannedFootPose>, 2> poses;
  const Eigen::MatrixXd* stance[2] = {&stance_left, &stance_right};
  for (int side = 0; side < 2; ++side)
    for (Eigen::Index k = 0; k <= n; ++k)
      poses[side].push_back(PlannedFootPose{vec3(*stance[side], k, 0), rowMajor3(*stance[side], k, 3)});
  std::vector<ToeOffWindow> toes;
  for (Eigen::Index i = 0; i < toe_offs.rows(); ++i)
    toes.push_back(ToeOffWindow{static_cast<int>(toe_offs(i, 0)), toe_offs(i, 1), toe_offs(i, 2)});
  std::vector<ComHeightBlend> blends;
  for (Eigen::Index i = 0; i < com_blends.rows(); ++i)
    blends.push_back(ComHeightBlend{com_blends(i, 0), com_blends(i, 1), com_blends(i, 2)});
  return std::make_shared<WalkingPlanTable>(
      t_start_s, dt_s, q_table, v_table, a_table, dq_table, std::move(st), std::move(poses), std::move(toes),
      std::move(zmp_plan), com_z0_m, std::move(blends),
      std::vector<double>(support_t_s.data(), support_t_s.data() + support_t_s.size()),
      std::vector<double>(support_z_m.data(), support_z_m.data() + support_z_m.size()));
}

void SwingTrajectoryTable::sample(double t_s, SwingFootReference& out) const {
  const double tau = clamp01((t_s - t0_s) / duration_s);
  const bool inside = 0.0 < tau && tau < 1.0;
  const double s = S0(tau);
  const double span = 1.0 - lead_a - lead_b;
  const double u = clamp01((tau - lead_a) / span);
  const double k = 1.0 / (span * duration_s);
  const double g = S0(u), g1 = S1(u) * k, g2 = S2(u) * k * k;
  out.p_WS = p0_W + g * dp_W;
  out.p_WS.z() = p0_W.z() + s * dp_W.z() + apex_height_m * B0(tau);
  const double gth = g * angle_rad;
  if (gth < 1e-9) {
    const Eigen::Vector3d w = g * w_rel;
    Eigen::Matrix3d K;
    K << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
    out.R_WF = R0_WF + R0_WF * K;
  } else {
    out.R_WF = R0_WF + (std::sin(gth) / angle_rad) * R0K + ((1.0 - std::cos(gth)) / (angle_rad * angle_rad)) * R0KK;
  }
  if (!inside) {
    out.v_WS.setZero();
    out.a_WS.setZero();
    out.w_WF.setZero();
    out.dw_WF.setZero();
    return;
  }
  const double T = duration_s;
  out.v_WS = g1 * dp_W;
  out.a_WS = g2 * dp_W;
  out.v_WS.z() = S1(tau) / T * dp_W.z() + apex_height_m * B1(tau) / T;
  out.a_WS.z() = S2(tau) / (T * T) * dp_W.z() + apex_height_m * B2(tau) / (T * T);
  out.w_WF = g1 * w_W;
  out.dw_WF = g2 * w_W;
}

WalkingPlanTable::WalkingPlanTable(double t_start_s, double dt_s, const Eigen::MatrixXd& q_table,
                                   const Eigen::MatrixXd& v_table, const Eigen::MatrixXd& a_table,
                                   const Eigen::MatrixXd& dq_table, std::vector<PlannedStep> steps,
                                   std::array<std::vector<PlannedFootPose>, 2> stance_poses,
                                   std::vector<ToeOffWindow> toe_offs, std::shared_ptr<const ZmpPlan> zmp_plan,
                                   double com_z0_m, std::vector<ComHeightBlend> com_blends,
                                   std::vector<double> support_t_s, std::vector<double> support_z_m)
    : t_start_s_(t_start_s), dt_s_(dt_s), steps_(std::move(steps)), stance_(std::move(stance_poses)),
      toe_offs_(std::move(toe_offs)), zmp_plan_(std::move(zmp_plan)), com_z0_m_(com_z0_m),
      com_blends_(std::move(com_blends)), support_t_s_(std::move(support_t_s)), support_z_m_(std::move(support_z_m)) {
  if (!std::isfinite(t_start_s)) fail("t_start_s must be finite");
  if (!(std::isfinite(dt_s) && dt_s > 0.0)) fail("dt_s must be finite and > 0");
  const Eigen::Index N = q_table.rows(), nq = q_table.cols(), nv = v_table.cols();
  if (N < 1) fail("q_table must have at least one row (grid point)");
  checkTable("q_table", q_table, N, nq);
  checkTable("v_table", v_table, N, nv);
  checkTable("a_table", a_table, N, nv);
  checkTable("dq_table", dq_table, N - 1, nv);
  q_ = q_table.transpose();
  v_ = v_table.transpose();
  a_ = a_table.transpose();
  dq_ = dq_table.transpose();
  for (std::size_t i = 0; i < steps_.size(); ++i) {
    const PlannedStep& s = steps_[i];
    const std::string at = "steps[" + std::to_string(i) + "]";
    if (s.side != 0 && s.side != 1) fail(at + ".side must be 0 (left) or 1 (right)");
    if (!(std::isfinite(s.t_liftoff_s) && std::isfinite(s.t_touchdown_s) && s.t_liftoff_s < s.t_touchdown_s))
      fail(at + ": expected finite t_liftoff_s < t_touchdown_s");
    if (i > 0 && s.t_liftoff_s < steps_[i - 1].t_touchdown_s)
      fail(at + " lifts off before the previous step touches down (steps must be ordered and not overlap)");
    const SwingTrajectoryTable& w = s.swing;
    if (!(w.duration_s > 0.0 && std::isfinite(w.duration_s) && w.lead_a >= 0.0 && w.lead_b >= 0.0 &&
          w.lead_a + w.lead_b < 1.0 && std::isfinite(w.apex_height_m) && std::isfinite(w.angle_rad) &&
          w.p0_W.allFinite() && w.dp_W.allFinite() && w.R0_WF.allFinite() && w.R0K.allFinite() &&
          w.R0KK.allFinite() && w.w_rel.allFinite() && w.w_W.allFinite()))
      fail(at + ".swing has a non-finite or out-of-range field");
    liftoff_s_.push_back(s.t_liftoff_s);
    touchdown_s_.push_back(s.t_touchdown_s);
  }
  for (int side = 0; side < 2; ++side) {
    if (stance_[side].size() != steps_.size() + 1)
      fail("stance_poses[" + std::to_string(side) + "] must have num_steps + 1 entries");
    for (const PlannedFootPose& p : stance_[side])
      if (!p.p_WS.allFinite() || !p.R_WF.allFinite()) fail("stance_poses has a non-finite entry");
  }
  for (std::size_t i = 0; i < toe_offs_.size(); ++i) {
    const ToeOffWindow& w = toe_offs_[i];
    if ((w.side != 0 && w.side != 1) || !(w.t_begin_s < w.t_end_s) || (i > 0 && w.t_begin_s < toe_offs_[i - 1].t_begin_s))
      fail("toe_offs[" + std::to_string(i) + "]: expected side 0 or 1, t_begin_s < t_end_s, in time order");
  }
  if (!zmp_plan_) fail("zmp_plan is empty");
  if (!std::isfinite(com_z0_m_)) fail("com_z0_m must be finite");
  for (const ComHeightBlend& b : com_blends_)
    if (!(std::isfinite(b.dz_m) && b.t_from_s < b.t_to_s)) fail("com_blends: expected t_from_s < t_to_s, finite dz_m");
  if (support_t_s_.empty() || support_t_s_.size() != support_z_m_.size())
    fail("support_t_s and support_z_m must have the same number (>= 1) of entries");
}

int WalkingPlanTable::stepInFlight(double t_s) const {
  const auto it = std::upper_bound(liftoff_s_.begin(), liftoff_s_.end(), t_s);
  const int i = static_cast<int>(it - liftoff_s_.begin()) - 1;
  return (i >= 0 && t_s < touchdown_s_[i]) ? i : -1;
}

const PlannedFootPose& WalkingPlanTable::footPose(int side, double t_s) const {
  const auto n = std::upper_bound(touchdown_s_.begin(), touchdown_s_.end(), t_s) - touchdown_s_.begin();
  return stance_[side][n];
}

int WalkingPlanTable::toeOffSide(double t_s) const {
  for (const ToeOffWindow& w : toe_offs_) {
    if (w.t_begin_s <= t_s && t_s < w.t_end_s) return w.side;
    if (w.t_begin_s > t_s) return -1;
  }
  return -1;
}

void WalkingPlanTable::samplePosture(const RobotDynamics& dyn, double t_s, Eigen::Ref<Eigen::VectorXd> q_des,
                                     Eigen::Ref<Eigen::VectorXd> v_des, Eigen::Ref<Eigen::VectorXd> a_des,
                                     Eigen::Ref<Eigen::VectorXd> dx) const {
  const int N = numGridPoints();
  const double x = (t_s - t_start_s_) / dt_s_;
  if (x <= 0.0 || N == 1 || static_cast<long>(x) >= N - 1) {
    const int i = (x <= 0.0 || N == 1) ? 0 : N - 1;
    q_des = q_.col(i);
    v_des = v_.col(i);
    a_des = a_.col(i);
    return;
  }
  const int i = static_cast<int>(x);
  const double s = x - i, h = dt_s_;
  const double h10 = s * s * s - 2 * s * s + s, h01 = -2 * s * s * s + 3 * s * s, h11 = s * s * s - s * s;
  dx = (h * h10) * v_.col(i) + h01 * dq_.col(i) + (h * h11) * v_.col(i + 1);
  dyn.integrate(q_.col(i), dx, q_des);
  v_des = (1 - s) * v_.col(i) + s * v_.col(i + 1);
  a_des = (1 - s) * a_.col(i) + s * a_.col(i + 1);
}

double WalkingPlanTable::comHeight(double t_s) const {
  double z = com_z0_m_;
  for (const ComHeightBlend& b : com_blends_) {
    if (t_s <= b.t_from_s) continue;
    if (t_s >= b.t_to_s) {
      z += b.dz_m;
      continue;
    }
    z += b.dz_m * S0((t_s - b.t_from_s) / (b.t_to_s - b.t_from_s));
  }
  return z;
}

double WalkingPlanTable::supportHeight(double t_s) const {
  const std::vector<double>& T = support_t_s_;
  if (t_s <= T.front()) return support_z_m_.front();
  if (t_s >= T.back()) return support_z_m_.back();
  const std::size_t j = static_cast<std::size_t>(std::upper_bound(T.begin(), T.end(), t_s) - T.begin());
  const double a = T[j - 1], b = T[j];
  const double w = (b > a) ? (t_s - a) / (b - a) : 1.0;
  return support_z_m_[j - 1] + w * (support_z_m_[j] - support_z_m_[j - 1]);
}

}  // namespace locoqp
