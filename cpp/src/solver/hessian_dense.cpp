// Dense blocks of W: their split into uncoupled parts (HessianFactor::splitDense), the Cholesky factor of
// the free sub-block and its O(|F|^2) updates when a variable is fixed or freed, and the solves with it.

#include <cmath>
#include <string>

#include "hessian_factor.hpp"
#include "small_kernels.hpp"

namespace locoqp::detail {

using Kind = BlockDiagonalHessian::BlockKind;

void HessianFactor::splitDense(const double* Wd, int off, int size, int src, int* nb, double** lptr, int** iptr) {
  const int ld = size;
  int start = 0, end = 0;
  int diag_start = -1;  // first variable of a run of uncoupled variables not yet emitted
  auto emitDiagonal = [&](int upto) {
    if (diag_start < 0 || upto <= diag_start) return;
    const int ib = (*nb)++;
    Block& b = blocks_[ib];
    b.kind = Kind::Diagonal;
    b.src = src;
    b.off = off + diag_start;
    b.size = upto - diag_start;
    b.rank = 0;
    double* d = tmp2_.data();
    for (int jl = 0; jl < b.size; ++jl) d[jl] = Wd[(diag_start + jl) * (ld + 1)];
    for (int j = b.off; j < b.off + b.size; ++j) block_of_[j] = ib;
    const int bad = updateDiagonalOutOfLine(b.off, b.size, d);
    if (bad >= 0)
      throwBadBlock(src, "(dense) is not positive definite (or not finite): diagonal entry " +
                             std::to_string(diag_start + bad) + " is " + sci(d[bad]));
    checkRelativeDiagonal(src, b.size, d);
    diag_start = -1;
  };
  for (int c = 0; c < size; ++c) {
    // the last nonzero below the diagonal of column c, looked for only beyond the reach so far
    const double* col = Wd + static_cast<Eigen::Index>(c) * ld;
    int r = size - 1;
    while (r > end && col[r] == 0.0) --r;
    if (r > end) end = r;
    if (c < end) continue;
    // the block [start, c] is closed
    if (c == start) {
      if (diag_start < 0) diag_start = start;
    } else {
      emitDiagonal(start);
      const int ib = (*nb)++;
      Block& b = blocks_[ib];
      b.kind = Kind::Dense;
      b.src = src;
      b.off = off + start;
      b.size = c - start + 1;
      b.rank = 0;
      b.Wd = Wd + static_cast<Eigen::Index>(start) * (ld + 1);
      b.ldw = ld;
      b.Ld = *lptr;
      *lptr += static_cast<Eigen::Index>(b.size) * b.size;
      b.free_idx = *iptr;
      *iptr += b.size;
      b.nfree = 0;  // factored by setFree
      for (int j = b.off; j < b.off + b.size; ++j) block_of_[j] = ib;
    }
    start = c + 1;
    end = c + 1;
  }
  emitDiagonal(size);
}

void HessianFactor::refactorDense(Block& b) const {
  int nf = 0;
  for (int jl = 0; jl < b.size; ++jl)
    if (free_[b.off + jl]) b.free_idx[nf++] = jl;
  b.nfree = nf;
  const int ld = b.size, ldw = b.ldw;
  // W[F, F]'s lower triangle into the factor's storage, then a left-looking Cholesky factorization
  // (each column updated by the previous ones as contiguous axpys)
  for (int c = 0; c < nf; ++c) {
    const double* wc = b.Wd + static_cast<Eigen::Index>(b.free_idx[c]) * ldw;
    double* lc = b.Ld + static_cast<Eigen::Index>(c) * ld;
    for (int r = c; r < nf; ++r) lc[r] = wc[b.free_idx[r]];  // (free_idx ascending: row >= column)
  }
  for (int c = 0; c < nf; ++c) {
    double* lc = b.Ld + static_cast<Eigen::Index>(c) * ld;
    for (int i = 0; i < c; ++i) {
      const double* li = b.Ld + static_cast<Eigen::Index>(i) * ld;
      const double a = li[c];
      for (int r = c; r < nf; ++r) lc[r] -= li[r] * a;
    }
    const double s = lc[c];
    if (!(s > 0.0) || !std::isfinite(s))
      throwBadBlock(b.src, "(dense) is not positive definite (or not finite): Cholesky pivot " + std::to_string(c) +
                               " is " + std::to_string(s));
    if (!(s > pd_floor_))
      throwBadBlock(b.src, "(dense) is not positive definite relative to its size: Cholesky pivot " + std::to_string(c) +
                               " is " + sci(s) + ", at or below " + sci(kPdRelativeTolerance) + " * max_j W_jj = " +
                               sci(pd_floor_) + " (W is singular to working precision)");
    const double lcc = std::sqrt(s), inv = 1.0 / lcc;
    lc[c] = lcc;
    for (int r = c + 1; r < nf; ++r) lc[r] *= inv;
  }
  b.dirty = false;
}

void HessianFactor::denseFix(Block& b, int jl) {
  const int nf = b.nfree, ld = b.size;
  int p = 0;
  while (p < nf && b.free_idx[p] != jl) ++p;
  if (p == nf) return;  // (not free)
  double* L = b.Ld;
  // L22 L22' + l l' with l = L[p+1:, p] (Golub and Van Loan, 4th ed., 6.5.4), in place
  double* x = tmp_.data();
  for (int r = p + 1; r < nf; ++r) x[r] = L[r + static_cast<Eigen::Index>(p) * ld];
  for (int k = p + 1; k < nf; ++k) {
    double* lk = L + static_cast<Eigen::Index>(k) * ld;
    const double lkk = lk[k], xk = x[k];
    const double rr = std::hypot(lkk, xk);
    const double c = rr / lkk, s = xk / lkk;
    lk[k] = rr;
    for (int i = k + 1; i < nf; ++i) {
      lk[i] = (lk[i] + s * x[i]) / c;
      x[i] = c * x[i] - s * lk[i];
    }
  }
  // delete row and column p
  for (int c = 0; c < p; ++c) {
    double* lc = L + static_cast<Eigen::Index>(c) * ld;
    for (int r = p; r < nf - 1; ++r) lc[r] = lc[r + 1];
  }
  for (int c = p; c < nf - 1; ++c) {
    double* lc = L + static_cast<Eigen::Index>(c) * ld;
    const double* ln = L + static_cast<Eigen::Index>(c + 1) * ld;
    for (int r = c; r < nf - 1; ++r) lc[r] = ln[r + 1];
  }
  for (int q = p; q < nf - 1; ++q) b.free_idx[q] = b.free_idx[q + 1];
  b.nfree = nf - 1;
}

void HessianFactor::denseUnfix(Block& b, int jl) {
  const int nf = b.nfree, ld = b.size, ldw = b.ldw;
  for (int q = 0; q < nf; ++q)
    if (b.free_idx[q] == jl) return;  // (already free)
  double* L = b.Ld;
  // bordering: the new last row l = L^-1 W[F, j], pivot W_jj - l'l
  double* l = tmp_.data();
  for (int q = 0; q < nf; ++q) {
    const int i = b.free_idx[q];
    l[q] = i > jl ? b.Wd[i + static_cast<Eigen::Index>(jl) * ldw] : b.Wd[jl + static_cast<Eigen::Index>(i) * ldw];
  }
  double ll = 0.0;
  for (int c = 0; c < nf; ++c) {
    const double* lc = L + static_cast<Eigen::Index>(c) * ld;
    const double v = l[c] / lc[c];
    l[c] = v;
    ll += v * v;
    for (int r = c + 1; r < nf; ++r) l[r] -= lc[r] * v;
  }
  const double piv = b.Wd[jl + static_cast<Eigen::Index>(jl) * ldw] - ll;
  if (!(piv > pd_floor_) || !std::isfinite(piv)) {
    refactorDense(b);  // decides (and names the block if W is not positive definite)
    return;
  }
  for (int c = 0; c < nf; ++c) L[nf + static_cast<Eigen::Index>(c) * ld] = l[c];
  L[nf + static_cast<Eigen::Index>(nf) * ld] = std::sqrt(piv);
  b.free_idx[nf] = jl;
  b.nfree = nf + 1;
}

LOCOQP_HOT
void HessianFactor::denseSolve(const Block& b, double* t) const {
  const int nf = b.nfree, ld = b.size;
  for (int c = 0; c < nf; ++c) {  // forward L
    const double* lc = b.Ld + static_cast<Eigen::Index>(c) * ld;
    const double v = t[c] / lc[c];
    t[c] = v;
    for (int r = c + 1; r < nf; ++r) t[r] -= lc[r] * v;
  }
  for (int c = nf - 1; c >= 0; --c) {  // backward L'
    const double* lc = b.Ld + static_cast<Eigen::Index>(c) * ld;
    double v = t[c];
    for (int r = c + 1; r < nf; ++r) v -= lc[r] * t[r];
    t[c] = v / lc[c];
  }
}

}  // namespace locoqp::detail
