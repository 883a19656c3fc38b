#pragma once
/// @file
/// Small dense kernels for the solver's hot loops (sizes ~10-100), written with GCC/Clang vector
/// extensions (4-wide double vectors: SSE2 pairs by default, AVX2/FMA in the x86-64-v3 clone) without
/// Eigen's packing overhead at these sizes.

/// Marks a hot function to be compiled twice, for x86-64-v3 (AVX2, FMA) and for the baseline, the
/// version being picked at load time (GCC function multiversioning; elsewhere a no-op).
#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__) && !defined(__clang__)
#define LOCOQP_HOT __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define LOCOQP_HOT
#endif

namespace locoqp::detail {

/// S(lower) += alpha X X', X m x k col-major (ldx), S m x m col-major (lds). X must be readable for
/// rows [0, round_up(m, 4)) (padding rows zero). Register tiles of 8 (last: 4) rows x 4 columns.
/// On x86-64 Linux builds an AVX2/FMA clone is selected at load time when the CPU has it.
void syrkLowerAdd(int m, int k, const double* X, long ldx, double alpha, double* S, long lds);

/// S(lower) += R(:, cols) diag(scale) R(:, cols)', R col-major (ldr), rows readable up to
/// round_up(m, 4) (padding zero). k = number of columns. Only S's lower m x m triangle is changed
/// (tiles are stored by masked vector adds; S's storage outside is rewritten unchanged).
void syrkColumnsScaledLowerAdd(int m, int k, const double* R, long ldr, const int* cols, const double* scale, double* S,
                               long lds);

/// S(lower) += (R(:, cols) diag(root_scale(cols))) (R(:, cols) diag(root_scale(cols)))': the same sums, in
/// the same order and roundings, as syrkLowerAdd of the scaled columns added into S (root_scale indexed
/// by R's column; the rest as syrkColumnsScaledLowerAdd).
void syrkColumnsRootScaledLowerAdd(int m, int k, const double* R, long ldr, const int* cols, const double* root_scale,
                                   double* S, long lds);

/// S(lower) += X_+ X_+' - X_- X_-' with X = [X_+ X_-] packed col-major (ldx), X_+ the first kpos
/// columns, X_- the next kneg. Rows of X must be readable up to round_up(m, 8) (padding zero; not
/// written to S). Register tiles of 8 rows x 4 columns (a last 4-row one), no gathers or scaling in
/// the inner loop.
void syrkPackedSignedLowerAdd(int m, int kpos, int kneg, const double* X, long ldx, double* S, long lds);
/// The same with S(lower) = X_+ X_+' - X_- X_-' (S's lower m x m triangle need not be initialised;
/// the rest of its storage keeps its values).
void syrkPackedSignedLowerSet(int m, int kpos, int kneg, const double* X, long ldx, double* S, long lds);

/// In-place left-looking Cholesky of the m x m symmetric matrix whose lower triangle is in L (ld),
/// rejecting every column whose pivot is <= tol * (its diagonal entry), i.e. every row linearly
/// dependent on the kept rows before it: kept[j] = false. The factor of the kept rows is then
/// compacted into the leading mk x mk block. Returns mk.
int choleskyRejecting(int m, double* L, long ld, double tol, bool* kept);

/// True if every x[i] (i < n) is finite: |x| <= DBL_MAX (false for NaN), four at a time, no branches.
bool allFinite(const double* x, long n);

/// y = A x (A m x n col-major, lda)
void gemvN(int m, int n, const double* A, long lda, const double* x, double* y);
/// y += A' x (A m x n col-major, lda; y has n entries)
void gemvTAdd(int m, int n, const double* A, long lda, const double* x, double* y);

}  // namespace locoqp::detail
