"""octobench.bench: the benchmark, in three layers (docs/layout.md): :mod:`~octobench.bench.core`
(the protocol, the runner and its executors, the results store, metrics, the baseline plugin
registry and outside policies), :mod:`~octobench.bench.report` (statistics, aggregates,
normalised scores, tables, plots, leaderboards) and :mod:`~octobench.bench.commands` (the
operations the CLI calls, one module per command group)."""
