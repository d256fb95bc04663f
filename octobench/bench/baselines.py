"""The public API of the baseline protocol and registry: what a baseline (octobench's own in
``baselines/``, or a package of your own) imports to declare itself (README "Put your algorithm on
the board"). The names are those of :mod:`octobench.bench.core.baselines`, where the protocol and
the registry are implemented and documented; octobench's own modules import that module.
"""

from octobench.bench.core.baselines import (
    ENTRY_POINT_GROUP,
    EQUAL_BUDGET_IDS,
    NAME,
    REGISTRY,
    BaselineRegistry,
    BaselineSpec,
    PluginError,
    Policy,
    Trainer,
    TrainResult,
    act_on_dict,
    baseline,
    compatible,
    env_name,
    installed_entry_points,
    register,
    registered,
    snapshot_iterations,
    train_command,
)

__all__ = ["ENTRY_POINT_GROUP", "EQUAL_BUDGET_IDS", "NAME", "REGISTRY", "BaselineRegistry",
           "BaselineSpec", "PluginError", "Policy", "TrainResult", "Trainer",
           "act_on_dict", "baseline", "compatible", "env_name", "installed_entry_points", "register",
           "registered", "snapshot_iterations", "train_command"]
