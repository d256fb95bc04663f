"""octobench baselines (SPEC 7), written against octobench's public API only."""
