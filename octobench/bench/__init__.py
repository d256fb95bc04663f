"""octobench.bench: the benchmark core: the runner, metrics, statistics, tables, plots, results,
leaderboards, ``octobench check``, the baseline protocol and registry, and outside policies."""
