#pragma once
/// @file
/// Cholesky factor S = L L' of the Schur complement S = R W_FF^-1 R' of the working set, with the
/// updates the active-set method needs (Golub and Van Loan, Matrix Computations, 4th ed., 6.5.4):
/// append a row (bordering), delete a row (shift + rank-one update of the trailing factor) and
/// rank-one updates / downdates (a bound fixes or frees a variable). Storage is preallocated to a
/// capacity; no method allocates.

#include <Eigen/Core>

namespace locoqp::detail {

class SchurFactor {
 public:
  void reserve(int m_max);
  int size() const { return m_; }
  void clear() { m_ = 0; }

  /// Factorizes the m x m symmetric matrix whose lower triangle is in S (col-major, leading dim ld)
  /// row by row; a row whose pivot is <= tol * S_kk (dependent on the rows kept before it) is
  /// rejected: kept[k] = false. Returns the number of kept rows; L holds their factor.
  int factorizeRejectingDependent(const double* S, int ld, int m, double tol, bool* kept);
  /// Storage of the factor (leading dimension ld()): the caller may write S's lower triangle there
  /// and call factorizeInPlace (same rejection rule).
  double* data() { return L_.data(); }
  int ld() const { return static_cast<int>(L_.rows()); }
  int factorizeInPlace(int m, double tol, bool* kept);

  /// Borders the factor with a new last row: l = L^-1 c (precomputed by forward()), pivot^2 = pivot_sq.
  void append(const double* l, double pivot_sq);
  /// Deletes row/column k.
  void remove(int k);
  /// L L' + v v' (v overwritten).
  void update(double* v);
  /// L L' - v v' (v overwritten). Returns false (factor unchanged) if the result is not positive definite
  /// with margin: some new pivot^2 <= tol * old pivot^2.
  bool downdate(double* v, double tol, double* scratch);

  /// x <- L^-1 x
  void forward(double* x) const;
  /// x <- L^-T x
  void backward(double* x) const;
  /// x <- S^-1 x
  void solve(double* x) const {
    forward(x);
    backward(x);
  }
  double& operator()(int i, int j) { return L_(i, j); }
  double operator()(int i, int j) const { return L_(i, j); }
  double minPivot() const;
  double maxPivot() const;

 private:
  Eigen::MatrixXd L_;  // m_max x m_max, lower triangle used
  Eigen::VectorXd xs_;  // m_max scratch (downdate)
  int m_ = 0;
};

}  // namespace locoqp::detail
