"""octobench.bench.report: what the records say: statistics, aggregates across env ids,
oracle-normalised scores, tables, plots and leaderboards, as functions of long-format tables."""
