"""octobench.validation: where the physics and the controller are checked, in one place.

- :mod:`~octobench.validation.sim_studies`: the simulator's numerical studies (explicit stability
  limit, dt convergence, settling to the static map), shared by the tests and the report.
- :mod:`~octobench.validation.elastica_reference`: the same arm built in PyElastica 1.0.0, the
  reference of the cross-checks and of ``octobench speed sim`` (needs ``pip install
  pyelastica==1.0.0``; a test dependency, never the engine).
- :mod:`~octobench.validation.sim_report`: ``octobench speed sim``, ``validate sim`` and
  ``demo sim``.
- :mod:`~octobench.validation.controller` (its problems and metrics in
  :mod:`~octobench.validation.controller_problems`, the methods' runs and timings in
  :mod:`~octobench.validation.controller_timing`, the figures in
  :mod:`~octobench.validation.controller_plots`): NN-ES against iterative ES and L-BFGS-B
  (``octobench control eval``, docs/model.md 3.4).
- :mod:`~octobench.validation.reflex_demo`: one arm reaching past an obstacle without and with
  the sensory reflex (``octobench render reflex-demo``, docs/model.md 6).

It sits beside ``octobench.envs`` in the layers: it uses ``sim`` and ``control`` only.
"""
