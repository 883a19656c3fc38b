#include "locoqp/control/hold_posture.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>

namespace locoqp {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d K;
  K << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return K;
}

// e and J of the feet and COM rows at the state of ws (file comment)
void taskRows(const RobotDynamics& ws, const std::array<Eigen::Vector3d, 2>& p_FS,
              const std::array<PlannedFootPose, 2>& soles, const Eigen::Vector2d& com_xy_W, Eigen::VectorXd& e,
              Eigen::MatrixXd& J) {
  for (int side = 0; side < 2; ++side) {
    const Eigen::Matrix3d& R = ws.contact_body_rotation(side);
    const Eigen::Vector3d r_W = R * p_FS[static_cast<std::size_t>(side)];
    const auto& J_F = ws.contact_body_jacobian(side);
    const PlannedFootPose& target = soles[static_cast<std::size_t>(side)];
    e.segment<3>(6 * side) = target.p_WS - (ws.contact_body_position(side) + r_W);
    const Eigen::AngleAxisd err(target.R_WF * R.transpose());
    e.segment<3>(6 * side + 3) = err.angle() * err.axis();
    J.middleRows<3>(6 * side) = J_F.topRows<3>() - skew(r_W) * J_F.bottomRows<3>();
    J.middleRows<3>(6 * side + 3) = J_F.bottomRows<3>();
  }
  e.tail<2>() = com_xy_W - ws.com_position().head<2>();
  J.bottomRows<2>() = ws.com_jacobian().topRows<2>();
}

}  // namespace

HoldPostureFit fitHoldPosture(RobotDynamics& ws, const std::array<Eigen::Vector3d, 2>& p_FS,
                              const std::array<PlannedFootPose, 2>& soles, const Eigen::Vector2d& com_xy_W,
                              const Eigen::VectorXd& q_ref, Eigen::VectorXd& q_out,
                              const HoldPostureSettings& settings) {
  const RobotModel& model = ws.model();
  const int nq = model.nq(), nv = model.nv();
  const Eigen::VectorXd v0 = Eigen::VectorXd::Zero(nv);
  Eigen::VectorXd e(14), d(nv), dq(nv), q = q_ref, q_next(nq);
  Eigen::MatrixXd J(14, nv);
  const double lambda2 = settings.damping * settings.damping;
  HoldPostureFit fit;
  for (;;) {
    ws.update(q, v0);
    taskRows(ws, p_FS, soles, com_xy_W, e, J);
    fit.residual = e.norm();
    if (fit.residual <= settings.tolerance_m || fit.iterations >= settings.max_iterations) break;
    ws.difference(q, q_ref, d);
    Eigen::MatrixXd A = J.transpose() * J;
    A.diagonal().array() += lambda2;
    dq = A.ldlt().solve(J.transpose() * e + lambda2 * d);
    ws.integrate(q, dq, q_next);
    // the joints (after the free flyer's 7 entries) within their position limits
    q_next.tail(nq - 7) = q_next.tail(nq - 7)
                              .cwiseMax(model.lower_position_limit().tail(nq - 7))
                              .cwiseMin(model.upper_position_limit().tail(nq - 7));
    q = q_next;
    ++fit.iterations;
  }
  q_out = q;
  return fit;
}

}  // namespace locoqp
