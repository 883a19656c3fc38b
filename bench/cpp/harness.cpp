// locoqp's C++ benchmark harness: locoqp and C++ peer solvers in one process, on the same recorded QP
// sequence, tick after tick, each warm-started from its own previous tick where its API allows.
//
//   lqbench --qps SEQ.bin --out RESULTS.bin [--repeats 3] [--chunk 50] [--ticks N] [--solvers a,b]
//           [--proxqp-eps 1e-8] [--qpoases-tol 1e-9] [--daqp-tol 1e-9] [--cvxpygen-eps 1e-7] [--rows two|one]
//
// Rows (--rows, default two): a QP whose inequality rows are pairs of exact negations, P = [C 0; -C 0] (the
// controller's torque limits, recorded one-sided), goes as two-sided rows lo <= C z <= hi to the peers whose
// API takes them (locoqp's solveTwoSided, with C over its nonzero columns only; DAQP, ProxQP and qpOASES
// with C's full rows); eiquadprog and cvxpygen's generated solver get P z <= f. --rows one: every peer
// gets P z <= f. The conversion happens in prepare() (not timed); the problem is the same.
//
// Protocol (a noisy shared machine): the solvers are interleaved by chunks of --chunk consecutive ticks
// in an order that rotates from chunk to chunk and from repeat to repeat; each repeat starts every
// solver cold (reset). A tick's time is that of solve() only (see peer.hpp), steady clock. The output
// holds every tick's time of every repeat, whether the solver reported success, and the last repeat's
// point; bench/bench_cpp.py checks every point with one KKT rule (locoqp.bench.kkt) and makes the tables.
//
// Output LQPRES01 (little-endian): char[8] magic, int64 T, int64 repeats, int64 solvers; per solver:
// int32 name length, name bytes, float64 time_s[repeats*T] (repeat-major), int8 reported_ok[T],
// float64 z (n_t values per tick t; NaN where the solver returned no point).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "peer.hpp"

namespace {

using namespace lqbench;

struct Options {
  std::string qps, out;
  int repeats = 3, chunk = 50;
  long ticks = -1;
  std::set<std::string> solvers;  // empty: all
  double proxqp_eps = 1e-8, qpoases_tol = 1e-9, daqp_tol = 1e-9, cvxpygen_eps = 1e-7;
  bool two_sided = true;
};

[[noreturn]] void usage(const std::string& why) {
  std::cerr << "lqbench: " << why << "\n";
  std::exit(2);
}

double positive(const std::string& flag, const char* text) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !(v > 0) || !std::isfinite(v))
    usage(flag + ": expected a positive number, got '" + text + "'");
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) usage(a + ": missing value");
    const char* v = argv[++i];
    if (a == "--qps") o.qps = v;
    else if (a == "--out") o.out = v;
    else if (a == "--repeats") o.repeats = static_cast<int>(positive(a, v));
    else if (a == "--chunk") o.chunk = static_cast<int>(positive(a, v));
    else if (a == "--ticks") o.ticks = static_cast<long>(positive(a, v));
    else if (a == "--proxqp-eps") o.proxqp_eps = positive(a, v);
    else if (a == "--qpoases-tol") o.qpoases_tol = positive(a, v);
    else if (a == "--daqp-tol") o.daqp_tol = positive(a, v);
    else if (a == "--cvxpygen-eps") o.cvxpygen_eps = positive(a, v);
    else if (a == "--rows") {
      const std::string r = v;
      if (r != "two" && r != "one") usage("--rows: expected 'two' or 'one', got '" + r + "'");
      o.two_sided = r == "two";
    }
    else if (a == "--solvers") {
      std::stringstream ss(v);
      for (std::string s; std::getline(ss, s, ',');)
        if (!s.empty()) o.solvers.insert(s);
    } else usage("unknown option " + a);
  }
  if (o.qps.empty() || o.out.empty()) usage("--qps SEQ.bin and --out RESULTS.bin are required");
  return o;
}

/// The peer's family name (its name up to the first space, lower case), as --solvers selects it.
std::string family(const std::string& name) {
  std::string s = name.substr(0, name.find(' '));
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse(argc, argv);
  g_two_sided_rows = opt.two_sided;
  std::vector<Qp> qps;
  try {
    qps = readQpSequence(opt.qps);
  } catch (const std::exception& e) {
    usage(e.what());
  }
  if (opt.ticks > 0 && static_cast<std::size_t>(opt.ticks) < qps.size()) qps.resize(opt.ticks);
  const long T = static_cast<long>(qps.size());

  PeerList all;
  addLocoqpPeers(all);
  addProxqpPeer(all, opt.proxqp_eps);
  addQpoasesPeer(all, opt.qpoases_tol);
  addEiquadprogPeers(all);
  addDaqpPeers(all, opt.daqp_tol);
  addCvxpygenPeer(all, opt.cvxpygen_eps);
  PeerList peers;
  for (auto& p : all)
    if (opt.solvers.empty() || opt.solvers.count(family(p->name()))) peers.push_back(std::move(p));
  if (peers.empty()) usage("--solvers: no solver selected");
  const std::size_t S = peers.size();

  std::vector<std::vector<double>> times(S, std::vector<double>(static_cast<std::size_t>(opt.repeats * T)));
  std::vector<std::vector<std::int8_t>> ok(S, std::vector<std::int8_t>(T));
  std::vector<std::vector<Eigen::VectorXd>> zs(S, std::vector<Eigen::VectorXd>(T));
  double sink = 0.0;
  using Clock = std::chrono::steady_clock;
  for (int r = 0; r < opt.repeats; ++r) {
    for (auto& p : peers) p->reset();
    for (long c0 = 0, ci = 0; c0 < T; c0 += opt.chunk, ++ci) {
      for (std::size_t k = 0; k < S; ++k) {
        const std::size_t s = (k + ci + r) % S;
        Peer& p = *peers[s];
        for (long t = c0; t < std::min(T, c0 + opt.chunk); ++t) {
          p.prepare(qps[t]);
          bool success = false;
          const auto t0 = Clock::now();
          try {
            success = p.solve();
          } catch (const std::exception&) {
            success = false;  // a thrown error is a failed tick of that solver
          }
          const auto t1 = Clock::now();
          times[s][r * T + t] = std::chrono::duration<double>(t1 - t0).count();
          if (r == opt.repeats - 1) {
            ok[s][t] = success;
            zs[s][t] = success ? Eigen::VectorXd(p.z()) : Eigen::VectorXd::Constant(qps[t].n(), NAN);
            sink += success ? p.z().sum() : 0.0;
          }
        }
      }
    }
    std::cerr << "repeat " << r + 1 << "/" << opt.repeats << " done\n";
  }

  std::ofstream out(opt.out, std::ios::binary);
  if (!out) usage("--out: cannot write " + opt.out);
  const std::int64_t header[3] = {T, opt.repeats, static_cast<std::int64_t>(S)};
  out.write("LQPRES01", 8);
  out.write(reinterpret_cast<const char*>(header), sizeof(header));
  for (std::size_t s = 0; s < S; ++s) {
    const std::string name = peers[s]->name();
    const std::int32_t len = static_cast<std::int32_t>(name.size());
    out.write(reinterpret_cast<const char*>(&len), sizeof(len));
    out.write(name.data(), len);
    out.write(reinterpret_cast<const char*>(times[s].data()), sizeof(double) * times[s].size());
    out.write(reinterpret_cast<const char*>(ok[s].data()), T);
    for (long t = 0; t < T; ++t)
      out.write(reinterpret_cast<const char*>(zs[s][t].data()), sizeof(double) * zs[s][t].size());
  }
  std::cerr << "wrote " << opt.out << " (" << S << " solvers, " << T << " ticks; checksum " << sink << ")\n";
  return out ? 0 : 1;
}
