"""Optional integrations with outside libraries: each one module that imports its
library lazily and, when it is missing, raises an ImportError naming the extra that installs it.

- :mod:`octobench.integrations.benchmarl`: BenchMARL's algorithms (MAPPO, IPPO, QMIX) on the
  hierarchical ids (``pip install 'octobench[benchmarl]'``); its task classes are in
  :mod:`~octobench.integrations.benchmarl_task`, the exported actor, curves and shipping in
  :mod:`~octobench.integrations.benchmarl_export`.
- :mod:`octobench.integrations.torchrl`: the batched core of a hierarchical id as a torchrl env
  (``pip install 'octobench[interop]'``), ``octobench.make_torchrl`` at the top level
  (docs/libraries.md).
"""
