"""octobench.bench.core: the protocol and what runs it: the runner, its executors (local, Ray),
the results store, the metrics declared once, the baseline protocol and plugin registry
(:mod:`octobench.bench.core.baselines`, public API) and outside policies (``module:factory``)."""
