"""octobench.bench: CLI-level commands: speed, validation, demos, (later) the benchmark runner."""
