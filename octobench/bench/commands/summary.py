"""``octobench table``, ``table --aggregate`` and ``plot``: a run's tables, its aggregates across
env ids and its figures, read from its directory (``--results DIR``,
:func:`~octobench.bench.core.results.find_run`). Each returns what it printed, so the tests read
the same text a user sees; ``bench`` and ``sweep`` print the same tables (:func:`format_tables`)
and write the same plots (:func:`write_plots`).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

import octobench.envs
from octobench.bench.core.baselines import registered
from octobench.bench.core.metrics import OBSTACLE_METRIC_NAMES
from octobench.bench.core.results import RESULTS, EpisodeStore, find_run, read_manifest
from octobench.bench.report import plots, tables
from octobench.bench.report.aggregate import (
    format_aggregate,
    improvement_table,
    iqm_table,
    performance_profile,
)
from octobench.bench.report.normalised import add_normalised, normalisation_note
from octobench.files import atomic_path, atomic_write_text


def format_tables(df: pd.DataFrame) -> str:
    """Per env id: the episode table (median [IQR]) and, for trained policies, the seed table;
    with the oracle-normalised scores where the id has a reference
    (:mod:`~octobench.bench.report.normalised`)."""
    df = add_normalised(df)
    summary = tables.episode_summary(df)
    seeds = tables.seed_summary(df)
    out = []
    for env_id in sorted(df["env_id"].unique()):
        out.append(f"\n## {env_id}\n")
        out.append(f"normalised by: {normalisation_note([str(env_id)])}\n")
        out.append(tables.format_table(summary, env_id))
        if summary[summary["env_id"] == env_id]["metric"].isin(OBSTACLE_METRIC_NAMES).any():
            out.append("\narm-obstacle encounters per episode (motor steps that touched an "
                       "obstacle, and those that still captured their target):\n")
            out.append(tables.format_table(summary, env_id, OBSTACLE_METRIC_NAMES))
            out.append("\ntotal over all episodes:\n")
            out.append(tables.markdown_table(tables.obstacle_totals(df, env_id)))
        rows = seeds[seeds["env_id"] == env_id] if len(seeds) else seeds
        if len(rows):
            rows = rows[rows["metric"].isin(tables.SEED_TABLE_METRICS)]
            out.append("\nover training seeds (mean and IQM of per-seed means, 95% bootstrap CI):\n")
            out.append(tables.markdown_table(rows.round(3)))
    return "\n".join(out)


def write_plots(df: pd.DataFrame, directory: Path, curves: pd.DataFrame | None = None) -> list[Path]:
    """Box plots per env id, the obstacle experiment's, and the learning curves: ``curves`` (long format,
    :func:`learning_curve_frame`'s columns), by default the shipped checkpoints' of the run's
    trained policies."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for env_id in sorted(df["env_id"].unique()):
        fig = plots.box_plots(df, env_id)
        path = directory / f"{env_id.split('/', 1)[-1]}-box.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        written.append(path)
    if df.loc[df["env_id"].isin(octobench.envs.figure_labels()), "env_id"].nunique() >= 2:
        path = directory / "obstacles-food.png"
        plots.obstacle_boxes(df).savefig(path, dpi=110, bbox_inches="tight")
        written.append(path)
    if curves is None:
        curves = learning_curve_frame(sorted(df["policy"].unique()), sorted(df["env_id"].unique()))
    if len(curves):
        fig = plots.learning_curves(curves)
        path = directory / "learning-curves.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        written.append(path)
    return written


#: Learning curves are averaged over bins of this many PPO iterations before plotting, so every
#: seed has a value at every plotted step (the logs have one where an episode ended) and the
#: bootstrap band is computed at 50 points, not thousands (67 s -> about 1 s for 21 runs).
CURVE_BIN = 10


def learning_curve_frame(policies: list[str], env_ids: list[str]) -> pd.DataFrame:
    """The shipped checkpoints' learning curves (``seed_<s>.curves.csv``) of the trained
    baselines among ``policies``, in long format (:func:`binned_curves`)."""
    trained = {name: spec for name, spec in registered().items() if spec.trains}
    frames = [binned_curves(path, policy, env_id, int(path.name.split("_")[1].split(".")[0]))
              for policy in policies if policy in trained for env_id in env_ids
              for path in sorted(trained[policy].checkpoint_dir(env_id).glob("seed_*.curves.csv"))]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def binned_curves(path: Path, policy: str, env_id: str, train_seed: int) -> pd.DataFrame:
    """One training run's learning curves (a ``curves.csv``): the team metrics, averaged over
    bins of :data:`CURVE_BIN` iterations, labelled with the policy, env id and seed."""
    frame = pd.read_csv(path)
    # team metrics only: rsl-rl's mean_reward is per row, so per arm for decentral
    frame = frame[frame["metric"].isin(["food_collected_pct", "net_energy"])]
    frame["step"] = (frame["step"] // CURVE_BIN) * CURVE_BIN
    frame = frame.groupby(["step", "metric"], as_index=False)["value"].mean()
    frame["policy"], frame["env_id"], frame["train_seed"] = policy, env_id, train_seed
    return frame


def table(run_id: str, root: Path = RESULTS) -> str:
    return format_tables(EpisodeStore(find_run(run_id, root)).frame())


def plot(run_id: str, root: Path = RESULTS) -> str:
    """The plots of a run; a sweep's learning curves are its own trainings'."""
    run_dir = find_run(run_id, root)
    manifest = read_manifest(run_dir)
    curves = training_curves(manifest["trainings"], run_dir) if manifest.get("kind") == "sweep" \
        else None
    return "\n".join(str(p) for p in write_plots(EpisodeStore(run_dir).frame(), run_dir / "plots",
                                                  curves))


def training_curves(trainings: list[dict], run_dir: Path) -> pd.DataFrame:
    """The learning curves of a sweep's trainings (its manifest's ``trainings``, directories
    relative to ``run_dir``), each labelled with the policy name its records carry."""
    paths = [run_dir / t["directory"] / "curves.csv" for t in trainings]
    frames = [binned_curves(path, t["name"], t["env_id"], t["seed"])
              for t, path in zip(trainings, paths, strict=True) if path.is_file()]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def aggregate_report(run_id: str, root: Path | None = None, n_boot: int = 2000, seed: int = 0) -> str:
    """``octobench table --aggregate RUN``: the aggregates of a run's normalised scores.

    Reads the run's long table as :func:`table` does, adds the normalised rows
    (``normalised.add_normalised``), writes ``aggregate.csv`` (:func:`iqm_table`),
    ``probability-of-improvement.csv`` (:func:`improvement_table`) and ``performance-profile.png``
    into the run directory atomically, and returns :func:`format_aggregate`'s text and the paths.

    Args:
        run_id: results/<run_id>, or a run directory.
        root: where runs live (None: ``octobench.bench.core.results.RESULTS``).
        n_boot, seed: of every bootstrap.
    """
    run_dir = find_run(run_id, RESULTS if root is None else root)
    df = add_normalised(EpisodeStore(run_dir).frame())
    iqm = iqm_table(df, n_boot=n_boot, seed=seed)
    poi = improvement_table(df, n_boot=n_boot, seed=seed)
    profile = performance_profile(df, n_boot=n_boot, seed=seed)
    written = [atomic_write_text(run_dir / "aggregate.csv", iqm.to_csv(index=False)),
               atomic_write_text(run_dir / "probability-of-improvement.csv", poi.to_csv(index=False))]
    with atomic_path(run_dir / "performance-profile.png") as tmp:
        plots.performance_profiles(profile).savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    written.append(run_dir / "performance-profile.png")
    return "\n".join([f"run {run_id}: aggregates over env ids\n", format_aggregate(iqm, poi),
                      "", *(f"wrote {p}" for p in written)])


def tuning_cells(run_id: str, root: Path | None = None) -> pd.DataFrame:
    """The cells of a tuning sweep (docs/protocol.md 7.2): per env id and policy of its records
    (``policy`` with its ``[settings]`` label), ``baseline`` (without it), ``settings`` (the
    label), ``net_energy`` and ``food_collected_pct`` (means over its episodes and training
    seeds) and ``chosen``: the best mean net energy of its baseline and id (the boards' ranking
    metric); best first."""
    df = EpisodeStore(find_run(run_id, RESULTS if root is None else root)).frame()
    means = (df[df["metric"].isin(["net_energy", "food_collected_pct"])]
             .pivot_table(index=["env_id", "policy"], columns="metric", values="value",
                          aggfunc="mean").reset_index())
    means["baseline"] = means["policy"].str.replace(r"\[.*\]$", "", regex=True)
    means["settings"] = means["policy"].str.extract(r"\[(.*)\]$", expand=False).fillna("")
    means = means.sort_values(["env_id", "baseline", "net_energy"], ascending=[True, True, False],
                              kind="stable", ignore_index=True)
    means["chosen"] = ~means.duplicated(["env_id", "baseline"])
    return means


def tuning_report(run_id: str, root: Path | None = None) -> str:
    """``octobench table --tuning RUN``: the equal tuning protocol's choice (docs/protocol.md 7.2),
    every cell of :func:`tuning_cells`, per baseline and id."""
    out = [f"run {run_id}: mean over episodes and training seeds; the chosen setting first"]
    for (env_id, name), group in tuning_cells(run_id, root).groupby(["env_id", "baseline"],
                                                                    sort=True):
        frame = pd.DataFrame({"settings": group["settings"],
                              "net_energy": group["net_energy"].map(lambda v: f"{v:.2f}"),
                              "food_collected_pct": group["food_collected_pct"].map(
                                  lambda v: f"{v:.1f}")})
        out += [f"\n## {name} on {env_id}: chose {group['settings'].iloc[0] or '(no settings)'}\n",
                tables.markdown_table(frame)]
    return "\n".join(out)
