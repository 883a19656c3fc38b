"""Benchmark tooling (not needed by the controller): the scale-free KKT check every benchmark table
uses (:mod:`~locoqp.bench.kkt`), the Python solver table with its peer adapters
(:mod:`~locoqp.bench.solvers`, :mod:`~locoqp.bench.peers`), and the exporter and result reader of the
C++ harness in ``bench/cpp`` (:mod:`~locoqp.bench.export`, :mod:`~locoqp.bench.harness_results`)."""
