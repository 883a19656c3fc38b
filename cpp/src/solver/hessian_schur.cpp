// The Schur complement S = R_F W_FF^-1 R_F' of the working rows, block by block (HessianFactor::formSchur):
// diagonal blocks by their row support (or on S's diagonal only when each column has one nonzero),
// diag(d) + V'V blocks by one signed syrk of packed columns, dense blocks through their Cholesky factor.

#include <cstring>

#include "hessian_factor.hpp"
#include "profile.hpp"
#include "small_kernels.hpp"

namespace locoqp::detail {

using Kind = BlockDiagonalHessian::BlockKind;

namespace {
typedef double v4 __attribute__((vector_size(32)));
typedef long long v4l __attribute__((vector_size(32)));
}  // namespace

// X = R(:, free) D^-1/2 (nf columns) and Z = X coef' (k columns, right after X), both by blocks of
// four rows with the Z block in registers (K: the rank at compile time, or an upper bound with k).
// coef(c, cz) = d_j^-1/2 V(cz, j) for the free column c = j (V: the block's, from its first variable off).
// Each Z entry is a chain of nf dependent FMAs: for small K, NB = 4 row blocks at a time keep
// 4 K independent chains in flight (the same sums in the same order).
template <int K, int NB>
__attribute__((always_inline)) inline void HessianFactor::packRows(int r0, int nf, const double* R, Eigen::Index ldR,
                                                                   const double* V, int off, double* Xp,
                                                                   Eigen::Index ldX, int k) const {
  typedef double v4 __attribute__((vector_size(32)));
  double* Z = Xp + nf * ldX;
  v4 acc[NB][K];
  for (int q = 0; q < NB; ++q)
    for (int cz = 0; cz < K; ++cz) acc[q][cz] = v4{0, 0, 0, 0};
  for (int c = 0; c < nf; ++c) {
    const int j = free_cols_[c];
    const double sc = sqrt_inv_d_[j];
    const double* vj = V + (j - off) * k;
    double cf[K];
    for (int cz = 0; cz < K; ++cz) cf[cz] = cz < k ? sc * vj[cz] : 0.0;
    for (int q = 0; q < NB; ++q) {
      v4 v;
      std::memcpy(&v, R + j * ldR + r0 + 4 * q, sizeof(v));
      v *= sc;
      std::memcpy(Xp + c * ldX + r0 + 4 * q, &v, sizeof(v));
      for (int cz = 0; cz < K; ++cz)
        if (cz < k) acc[q][cz] += v * cf[cz];
    }
  }
  for (int q = 0; q < NB; ++q)
    for (int cz = 0; cz < k; ++cz) std::memcpy(Z + cz * ldX + r0 + 4 * q, &acc[q][cz], sizeof(v4));
}

template <int K>
__attribute__((always_inline)) inline void HessianFactor::packLowRank(int m4, int nf, const double* R, Eigen::Index ldR,
                                                                      const double* V, int off, double* Xp,
                                                                      Eigen::Index ldX, int k) const {
  if (k < 0) k = K;
  int r0 = 0;
  if (K <= 2)
    for (; r0 + 16 <= m4; r0 += 16) packRows<K, 4>(r0, nf, R, ldR, V, off, Xp, ldX, k);
  for (; r0 < m4; r0 += 4) packRows<K, 1>(r0, nf, R, ldR, V, off, Xp, ldX, k);
}

LOCOQP_HOT
void HessianFactor::formSchur(int m, const double* R, Eigen::Index ldR, double* S, int ldS) {
  if (m == 0) return;
  // S's lower triangle is zeroed before the first contribution that adds to it, unless that is a
  // low-rank block's syrk, which covers the whole triangle and sets it
  bool s_set = false;
  auto zeroS = [&]() {
    if (s_set) return;
    for (int c = 0; c < m; ++c)
      for (int r = c; r < m; ++r) S[r + c * ldS] = 0.0;
    s_set = true;
  };
  const int m4 = (m + 3) & ~3;  // rows padded for the kernels
  const Eigen::Index ldX = X_.rows();
  double* scale = tmp2_.data();  // per free column: 1 / d_j
  LOCOQP_PROF_START
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    int nf = 0;
    if (b.kind == Kind::Dense) {
      for (int c = 0; c < b.nfree; ++c) free_cols_[nf++] = b.off + b.free_idx[c];
    } else {
      for (int j = b.off; j < b.off + b.size; ++j) {  // branch-free compaction
        scale[nf] = inv_d_[j];
        free_cols_[nf] = j;
        nf += free_[j];
      }
    }
    if (nf == 0) continue;
    LOCOQP_PROF(10)
    switch (b.kind) {
      case Kind::Diagonal: {
        zeroS();
        // (1) per column, in one pass: its number of nonzeros and the sum of their rows, as one sum
        // of 2^32 + r over the nonzero rows r (one accumulator, one reduction; the row of the
        // nonzero when there is one); stop at the first column with two or more (a block whose
        // variables each appear in several rows: usually at the first column)
        bool multi = false;
        int* nz_row = col_nnz_.data();  // per free column: its nonzero's row, or -1
        constexpr long long kOne = 1LL << 32;
        const v4l four = {4, 4, 4, 4}, code0 = {kOne, kOne + 1, kOne + 2, kOne + 3};
        int c = 0;
        for (; c + 2 <= nf; c += 2) {  // two columns at a time (one row code for both)
          const double* x = R + free_cols_[c] * ldR;
          const double* y = R + free_cols_[c + 1] * ldR;
          v4l ax = {0, 0, 0, 0}, ay = ax, code = code0;
          for (int r = 0; r < m4; r += 4) {
            v4 u, v;
            std::memcpy(&u, x + r, sizeof(u));
            std::memcpy(&v, y + r, sizeof(v));
            ax += (u != 0.0) & code;  // (u != 0: all ones where nonzero)
            ay += (v != 0.0) & code;
            code += four;
          }
          const long long sx = (ax[0] + ax[1]) + (ax[2] + ax[3]);
          const long long sy = (ay[0] + ay[1]) + (ay[2] + ay[3]);
          if ((sx >> 32) > 1 || (sy >> 32) > 1) {
            multi = true;
            break;
          }
          nz_row[c] = (sx >> 32) == 1 ? static_cast<int>(sx - kOne) : -1;
          nz_row[c + 1] = (sy >> 32) == 1 ? static_cast<int>(sy - kOne) : -1;
        }
        if (!multi && c < nf) {
          const double* x = R + free_cols_[c] * ldR;
          v4l ax = {0, 0, 0, 0}, code = code0;
          for (int r = 0; r < m4; r += 4) {
            v4 u;
            std::memcpy(&u, x + r, sizeof(u));
            ax += (u != 0.0) & code;
            code += four;
          }
          const long long sx = (ax[0] + ax[1]) + (ax[2] + ax[3]);
          if ((sx >> 32) > 1) multi = true;
          else nz_row[c] = (sx >> 32) == 1 ? static_cast<int>(sx - kOne) : -1;
        }
        LOCOQP_PROF(11)
        if (!multi) {  // (e.g. slack variables, one row each) one nonzero per column: on the diagonal of S only
          for (int c = 0; c < nf; ++c) {
            const int r = nz_row[c];
            if (r < 0) continue;
            const double x = R[free_cols_[c] * ldR + r];
            S[r + r * ldS] += x * x * scale[c];
          }
          LOCOQP_PROF(13)
          continue;
        }
        // (2) the row support (a block's variables often appear in few rows): rows with a nonzero in a
        // column of the block, by blocks of four rows held in a register
        // column by column over 32 rows at a time (eight mask registers)
        long long* supm = reinterpret_cast<long long*>(Xc_.data());  // m4 scratch (overwritten below)
        for (int r0 = 0; r0 < m4; r0 += 32) {
          const int nq = std::min(8, (m4 - r0) / 4);
          v4l acc[8];
          for (int q = 0; q < 8; ++q) acc[q] = v4l{0, 0, 0, 0};
          for (int c = 0; c < nf; ++c) {
            const double* x = R + free_cols_[c] * ldR + r0;
            for (int q = 0; q < 8; ++q)
              if (q < nq) {
                v4 v;
                std::memcpy(&v, x + 4 * q, sizeof(v));
                acc[q] |= v != 0.0;
              }
          }
          for (int q = 0; q < nq; ++q) std::memcpy(supm + r0 + 4 * q, &acc[q], sizeof(v4l));
        }
        LOCOQP_PROF(11)
        int ns = 0;
        for (int r = 0; r < m; ++r) {  // branch-free compaction
          sup_idx_[ns] = r;
          ns += supm[r] != 0;
        }
        if (ns == 0) continue;
        // supported rows that are a run (e.g. the contact forces: the floating-base rows 0..5 only): the
        // syrk reads R's rows in place, on the run's diagonal block of S, with no gather into Xc and no
        // scatter from T (each entry of S gets the same sum, rounded the same way, as through T)
        if (2 * ns > m) {  // most rows: no compaction
          syrkColumnsScaledLowerAdd(m, nf, R, ldR, free_cols_.data(), scale, S, ldS);
          LOCOQP_PROF(13)
          continue;
        }
        const int r_lo = sup_idx_[0], span = sup_idx_[ns - 1] - r_lo + 1;
        if (span == ns) {  // a run of rows: the compaction's sums, from R in place
          syrkColumnsRootScaledLowerAdd(ns, nf, R + r_lo, ldR, free_cols_.data(), sqrt_inv_d_.data(),
                                        S + r_lo + static_cast<Eigen::Index>(r_lo) * ldS, ldS);
          LOCOQP_PROF(13)
          continue;
        }
        // compact the supported rows, scaled by d^-1/2
        const int ns4 = (ns + 3) & ~3;
        const Eigen::Index ldc = Xc_.rows();
        for (int c = 0; c < nf; ++c) {
          const double* x = R + free_cols_[c] * ldR;
          const double sc = sqrt_inv_d_[free_cols_[c]];
          double* y = Xc_.data() + c * ldc;
          for (int r = 0; r < ns; ++r) y[r] = x[sup_idx_[r]] * sc;
          for (int r = ns; r < ns4; ++r) y[r] = 0.0;
        }
        LOCOQP_PROF(12)
        double* T = T_.data();
        const Eigen::Index ldt = T_.rows();
        for (int c = 0; c < ns; ++c)
          for (int r = c; r < ns; ++r) T[r + c * ldt] = 0.0;
        syrkLowerAdd(ns, nf, Xc_.data(), ldc, 1.0, T, ldt);
        for (int c = 0; c < ns; ++c)
          for (int r = c; r < ns; ++r) S[sup_idx_[r] + sup_idx_[c] * ldS] += T[r + c * ldt];
        LOCOQP_PROF(13)
        break;
      }
      case Kind::LowRankPlusDiagonal: {
        // S += X X' - Z Z' with X = R_F D_F^-1/2 (packed), Z = Y LM^-T, Y = R_F D^-1 V_F' = X (V_F D_F^-1/2)'.
        // Z is stored as the last k columns of the same packed matrix: one syrk for both terms.
        const int k = b.rank;
        const int m8 = (m + 7) & ~7;
        const Eigen::Index ldXp = m8;  // packed tight (fewer cache lines than ld = X_.rows())
        double* Xp = X_.data();
        double* Z = Xp + nf * ldXp;
        // X and Y = X coef' in one pass over R (coef = (V_F D_F^-1/2)'), by blocks of four rows (the Y
        // block in registers); rows m..m4 of R are zero padding, rows m4..m8 of X and Y are zeroed
        if (k == 2) packLowRank<2>(m4, nf, R, ldR, b.V, b.off, Xp, ldXp);  // rank 2 (the low-rank term of the cost in Kuindersma et al. 2014)
        else if (k == 1) packLowRank<1>(m4, nf, R, ldR, b.V, b.off, Xp, ldXp);
        else packLowRank<kMaxLowRank>(m4, nf, R, ldR, b.V, b.off, Xp, ldXp, k);
        if (m8 > m4)
          for (int c = 0; c < nf + k; ++c)
            for (int r = m4; r < m8; ++r) Xp[r + c * ldXp] = 0.0;
        for (int cz = 0; cz < k; ++cz) {  // rows of Z: solve LM w = y
          double* zc = Z + cz * ldXp;
          for (int i = 0; i < cz; ++i) {
            const double l = b.LM(cz, i);
            const double* zi = Z + i * ldXp;
            for (int r = 0; r < m; ++r) zc[r] -= l * zi[r];
          }
          const double inv = 1.0 / b.LM(cz, cz);
          for (int r = 0; r < m; ++r) zc[r] *= inv;
        }
        LOCOQP_PROF(12)
        if (s_set) syrkPackedSignedLowerAdd(m, nf, k, Xp, ldXp, S, ldS);
        else syrkPackedSignedLowerSet(m, nf, k, Xp, ldXp, S, ldS);
        s_set = true;
        LOCOQP_PROF(13)
        break;
      }
      case Kind::Dense: {
        zeroS();
        // X = R_bF L^-T (column-oriented forward substitution applied to all rows at once)
        double* Xd = X_.data();
        for (int c = 0; c < nf; ++c) {
          const double* src = R + free_cols_[c] * ldR;
          double* x = Xd + c * ldX;
          for (int r = 0; r < m4; ++r) x[r] = src[r];
        }
        for (int c = 0; c < nf; ++c) {
          const double inv = 1.0 / b.Ld[c + c * b.size];
          double* xc = Xd + c * ldX;
          for (int r = 0; r < m; ++r) xc[r] *= inv;
          for (int i = c + 1; i < nf; ++i) {
            const double lic = b.Ld[i + c * b.size];
            if (lic == 0.0) continue;
            double* xi = Xd + i * ldX;
            for (int r = 0; r < m; ++r) xi[r] -= lic * xc[r];
          }
        }
        syrkLowerAdd(m, nf, Xd, ldX, 1.0, S, ldS);
        LOCOQP_PROF(13)
        break;
      }
    }
  }
  zeroS();  // (no contribution at all)
}


}  // namespace locoqp::detail
