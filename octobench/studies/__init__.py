"""octobench.studies: measurements that drive the benchmark, between the CLI and
:mod:`octobench.bench` (docs/layout.md): throughput (:mod:`~octobench.studies.speed`), the reflex
experiment on a trained policy's reaches (:mod:`~octobench.studies.reach_replay`), the food-loss
ablation among obstacles (:mod:`~octobench.studies.food_loss`), the oracle references
(:mod:`~octobench.studies.oracle_build`) and an episode rendered to a file
(:mod:`~octobench.studies.episode_render`)."""
