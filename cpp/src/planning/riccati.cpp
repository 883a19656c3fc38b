#include "locoqp/planning/riccati.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <cmath>
#include <stdexcept>
#include <string>

namespace locoqp {

Eigen::Matrix4d expm4(const Eigen::Matrix4d& M) {
  // Diagonal Pade (6,6): c_k = (2m-k)! m! / ((2m)! k! (m-k)!), m = 6.
  constexpr double c0 = 1.0, c1 = 0.5, c2 = 5.0 / 44.0, c3 = 1.0 / 66.0, c4 = 1.0 / 792.0,
                   c5 = 1.0 / 15840.0, c6 = 1.0 / 665280.0;
  const double norm1 = M.cwiseAbs().colwise().sum().maxCoeff();
  int s = 0;
  if (norm1 > 0.5) s = static_cast<int>(std::ceil(std::log2(norm1 / 0.5)));
  const Eigen::Matrix4d X = M * std::ldexp(1.0, -s);
  const Eigen::Matrix4d X2 = X * X;
  const Eigen::Matrix4d X4 = X2 * X2;
  const Eigen::Matrix4d X6 = X4 * X2;
  const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
  const Eigen::Matrix4d U = X * (c1 * I + c3 * X2 + c5 * X4);
  const Eigen::Matrix4d V = c0 * I + c2 * X2 + c4 * X4 + c6 * X6;
  Eigen::Matrix4d E = (V - U).partialPivLu().solve(V + U);
  for (int i = 0; i < s; ++i) E = (E * E).eval();
  return E;
}

Eigen::Matrix4d solveContinuousLyapunov4(const Eigen::Matrix4d& A, const Eigen::Matrix4d& W) {
  using Mat16 = Eigen::Matrix<double, 16, 16>;
  Mat16 L = Mat16::Zero();
  // vec is column-major: vec(A X) = (I (x) A) vec X, vec(X A') = (A (x) I) vec X.
  for (int j = 0; j < 4; ++j) {
    L.block<4, 4>(4 * j, 4 * j) += A;
    for (int i = 0; i < 4; ++i) L.block<4, 4>(4 * i, 4 * j).diagonal().array() += A(i, j);
  }
  Eigen::FullPivLU<Mat16> lu(L);
  if (lu.rank() < 16)
    throw std::invalid_argument("solveContinuousLyapunov4: A has eigenvalues summing to zero (singular equation)");
  Eigen::Matrix<double, 16, 1> w = Eigen::Map<const Eigen::Matrix<double, 16, 1>>(W.data());
  Eigen::Matrix<double, 16, 1> x = lu.solve(w);
  return Eigen::Map<const Eigen::Matrix4d>(x.data());
}

namespace {

double careResidual(const Eigen::Matrix4d& A, const Eigen::Matrix<double, 4, 2>& B, const Eigen::Matrix4d& Q,
                    const Eigen::Matrix2d& R, const Eigen::Matrix<double, 4, 2>& N, const Eigen::Matrix4d& S) {
  const Eigen::Matrix<double, 4, 2> SBN = S * B + N;
  const Eigen::Matrix4d res = A.transpose() * S + S * A - SBN * R.ldlt().solve(SBN.transpose()) + Q;
  return res.cwiseAbs().maxCoeff();
}

}  // namespace

Eigen::Matrix4d solveContinuousAre4(const Eigen::Matrix4d& A, const Eigen::Matrix<double, 4, 2>& B,
                                    const Eigen::Matrix4d& Q, const Eigen::Matrix2d& R,
                                    const Eigen::Matrix<double, 4, 2>& N) {
  Eigen::LLT<Eigen::Matrix2d> Rllt(0.5 * (R + R.transpose()));
  if (Rllt.info() != Eigen::Success)
    throw std::invalid_argument("solveContinuousAre4: R (the effective input weight) must be positive definite");
  // Remove the cross term: u = v - R^-1 N' x.
  const Eigen::Matrix4d Ac = A - B * Rllt.solve(N.transpose());
  const Eigen::Matrix4d Qc = Q - N * Rllt.solve(N.transpose());
  const Eigen::Matrix4d G = B * Rllt.solve(B.transpose());
  using Mat8 = Eigen::Matrix<double, 8, 8>;
  Mat8 Z;
  Z << Ac, -G, -Qc, -Ac.transpose();
  // Sign function by the scaled Newton iteration Z <- (Z / c + c Z^-1) / 2, c = |det Z|^(1/8).
  bool converged = false;
  for (int it = 0; it < 100; ++it) {
    Eigen::PartialPivLU<Mat8> lu(Z);
    const double det = std::abs(lu.determinant());
    if (!(det > 0.0) || !std::isfinite(det))
      throw std::runtime_error("solveContinuousAre4: Hamiltonian is singular (no stabilizing solution)");
    const double c = std::pow(det, 1.0 / 8.0);
    const Mat8 Znext = 0.5 * (Z / c + c * lu.inverse());
    const double change = (Znext - Z).cwiseAbs().colwise().sum().maxCoeff();
    const double size = Znext.cwiseAbs().colwise().sum().maxCoeff();
    Z = Znext;
    if (change <= 1e-12 * size) {
      converged = true;
      break;
    }
  }
  if (!converged) throw std::runtime_error("solveContinuousAre4: sign-function iteration did not converge");
  // Stable invariant subspace [I; S]: W [I; S] = -[I; S]  =>  [W12; W22 + I] S = -[W11 + I; W21].
  Eigen::Matrix<double, 8, 4> lhs, rhs;
  lhs << Z.topRightCorner<4, 4>(), Z.bottomRightCorner<4, 4>() + Eigen::Matrix4d::Identity();
  rhs << Z.topLeftCorner<4, 4>() + Eigen::Matrix4d::Identity(), Z.bottomLeftCorner<4, 4>();
  Eigen::Matrix4d S = -(lhs.colPivHouseholderQr().solve(rhs));
  S = 0.5 * (S + S.transpose()).eval();
  // Newton-Kleinman refinement: K = R^-1 (B'S + N'), (A - BK)' S + S (A - BK) + Q - N K - K'N' + K'RK = 0.
  for (int it = 0; it < 2; ++it) {
    const Eigen::Matrix<double, 2, 4> K = Rllt.solve(B.transpose() * S + N.transpose());
    const Eigen::Matrix4d Ak = A - B * K;
    const Eigen::Matrix4d W = Q - N * K - K.transpose() * N.transpose() + K.transpose() * R * K;
    Eigen::Matrix4d Snew = solveContinuousLyapunov4(Ak.transpose(), -W);
    Snew = 0.5 * (Snew + Snew.transpose()).eval();
    if (!Snew.allFinite()) break;
    S = Snew;
  }
  const Eigen::Matrix<double, 2, 4> K = Rllt.solve(B.transpose() * S + N.transpose());
  const Eigen::Matrix4d Acl = A - B * K;
  const double max_real = Eigen::EigenSolver<Eigen::Matrix4d>(Acl, false).eigenvalues().real().maxCoeff();
  const double scale = 1.0 + S.cwiseAbs().maxCoeff() * (1.0 + A.cwiseAbs().maxCoeff()) + Q.cwiseAbs().maxCoeff();
  const double residual = careResidual(A, B, Q, R, N, S);
  if (!S.allFinite() || !(max_real < 0.0) || !(residual <= 1e-8 * scale))
    throw std::runtime_error("solveContinuousAre4: no stabilizing solution found (residual " +
                             std::to_string(residual) + ", closed-loop max real eigenvalue " +
                             std::to_string(max_real) + ")");
  return S;
}

}  // namespace locoqp
