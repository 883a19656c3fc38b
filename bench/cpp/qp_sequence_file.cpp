#include "qp_sequence_file.hpp"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace lqbench {
namespace {

struct Reader {
  std::ifstream in;
  std::string path;
  template <class T>
  T get() {
    T v;
    read(&v, sizeof(T));
    return v;
  }
  void read(void* dst, std::size_t bytes) {
    in.read(static_cast<char*>(dst), static_cast<std::streamsize>(bytes));
    if (!in) throw std::runtime_error(path + ": file ends early (expected an LQPSEQ01 sequence)");
  }
  void doubles(double* dst, Eigen::Index count) { read(dst, sizeof(double) * static_cast<std::size_t>(count)); }
  Eigen::MatrixXd rowMajor(int rows, int cols) {
    RowMatrix m(rows, cols);
    doubles(m.data(), m.size());
    return m;
  }
};

}  // namespace

std::vector<Qp> readQpSequence(const std::string& path) {
  Reader r{std::ifstream(path, std::ios::binary), path};
  if (!r.in) throw std::runtime_error(path + ": cannot open");
  char magic[8];
  r.read(magic, 8);
  if (std::memcmp(magic, "LQPSEQ01", 8) != 0) throw std::runtime_error(path + ": not an LQPSEQ01 file");
  const auto count = r.get<std::int64_t>();
  std::vector<Qp> qps(static_cast<std::size_t>(count));
  for (Qp& q : qps) {
    const int n = r.get<std::int32_t>(), n_eq = r.get<std::int32_t>(), n_ineq = r.get<std::int32_t>();
    const int num_blocks = r.get<std::int32_t>();
    std::vector<std::int32_t> spec(3 * static_cast<std::size_t>(num_blocks));
    r.read(spec.data(), sizeof(std::int32_t) * spec.size());
    for (int i = 0; i < num_blocks; ++i) {
      const int kind = spec[3 * i], size = spec[3 * i + 1], rank = spec[3 * i + 2];
      if (kind == 0) {
        q.W.addDenseBlock(size);
        q.W.setDense(i, r.rowMajor(size, size));
      } else if (kind == 1) {
        q.W.addDiagonalBlock(size);
        Eigen::VectorXd d(size);
        r.doubles(d.data(), size);
        q.W.setDiagonal(i, d);
      } else if (kind == 2) {
        q.W.addLowRankPlusDiagonalBlock(size, rank);
        Eigen::VectorXd d(size);
        r.doubles(d.data(), size);
        const Eigen::MatrixXd U = r.rowMajor(rank, size), Q = r.rowMajor(rank, rank);
        q.W.setLowRank(i, d, U, Q);
      } else {
        throw std::runtime_error(path + ": unknown Hessian block kind " + std::to_string(kind));
      }
    }
    if (q.W.size() != n) throw std::runtime_error(path + ": Hessian size differs from n");
    q.g.resize(n);
    r.doubles(q.g.data(), n);
    q.A = r.rowMajor(n_eq, n);
    q.b.resize(n_eq);
    r.doubles(q.b.data(), n_eq);
    q.P = r.rowMajor(n_ineq, n);
    q.f.resize(n_ineq);
    r.doubles(q.f.data(), n_ineq);
    q.lb.resize(n);
    r.doubles(q.lb.data(), n);
    q.ub.resize(n);
    r.doubles(q.ub.data(), n);
    detectTwoSidedRows(q);
  }
  return qps;
}

void detectTwoSidedRows(Qp& q) {
  const Eigen::Index h = q.P.rows() / 2;
  q.two_sided = false;
  if (h == 0 || q.P.rows() != 2 * h || !(q.P.bottomRows(h) == -q.P.topRows(h))) return;
  Eigen::Index cols = 0;
  for (Eigen::Index j = 0; j < q.P.cols(); ++j)
    if ((q.P.col(j).array() != 0.0).any()) cols = j + 1;
  q.C = q.P.topLeftCorner(h, cols);
  q.hi = q.f.head(h);
  q.lo = -q.f.tail(h);
  q.two_sided = true;
}

}  // namespace lqbench
