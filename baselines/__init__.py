"""octobench baselines (docs/protocol.md 7), written against octobench's public API only."""
