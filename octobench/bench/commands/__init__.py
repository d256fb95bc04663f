"""octobench.bench.commands: the operations the CLI calls, one module per command group: runs
(``bench``, ``eval``), ``train``, ``sweep``, a run's summary (``table``, ``plot``), the
leaderboards (``leaderboard update|compare``) and ``check``. Each returns what it printed."""
