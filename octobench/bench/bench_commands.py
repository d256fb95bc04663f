"""The benchmark's commands: ``bench``, ``train``, ``eval``, ``table``, ``plot``,
``leaderboard update``, ``leaderboard compare`` and ``check`` (docs/protocol.md 7-8). Each
returns what it printed, so the tests read the same text a user sees.

New runs go to ``root/<run id>`` (``--results DIR``, by default ``./results`` in the working
directory; a run id is a name, :func:`~octobench.bench.results.check_run_id`). What the project
ships (the committed leaderboards, the oracle tables) is found through the package, from any
directory and for an editable install or a wheel
(:func:`~octobench.bench.leaderboard.committed_leaderboards`).

Outside policies (``module:factory``) get into a run directory through the runner's resumable
store like the baselines: ``octobench bench --policies module:factory ... --run-id RUN``, or
``octobench eval module:factory ID --run-id RUN`` (the same as ``bench --envs ID --policies
module:factory``); ``leaderboard compare RUN`` then sets their rows beside the committed ones.
"""

from __future__ import annotations

import datetime
import json
import os
from pathlib import Path

import pandas as pd

from octobench.bench import plots, tables
from octobench.bench.baselines import baseline, env_name, registered, train_command
from octobench.bench.executors import Executor
from octobench.bench.leaderboard import (
    committed_leaderboards,
    compare_rows,
    leaderboard_rows,
    update_leaderboard,
)
from octobench.bench.metrics import OBSTACLE_METRIC_NAMES, long_format
from octobench.bench.normalised import add_normalised, normalisation_note
from octobench.bench.results import (
    EpisodeStore,
    check_run_id,
    export_marl_eval,
    read_manifest,
)
from octobench.bench.runner import BenchConfig, eval_unit, evaluate, run_bench
from octobench.envs import EnvInfo
from octobench.files import atomic_write_bytes, atomic_write_text
from octobench.provenance import checkout_root

#: Where new runs go unless ``--results DIR`` says otherwise: ``results/`` in the working directory.
RESULTS = Path("results")


def _run_dir(run: str, root: Path = RESULTS) -> Path:
    """A run named ``run`` in ``root``, or, for a ``run`` with a path separator, that directory."""
    is_path = "/" in run or os.sep in run
    path = Path(run) if is_path else root / check_run_id(run, "RUN")
    if (path / "manifest.json").is_file():
        return path
    where = f"{path} holds no manifest.json" if is_path else \
        f"no {path / 'manifest.json'} (the results directory is {root}; --results DIR chooses another)"
    raise FileNotFoundError(f"no run {run!r}: {where}; run `octobench bench --run-id NAME` first")


def format_tables(df: pd.DataFrame) -> str:
    """Per env id: the episode table (median [IQR]) and, for trained policies, the seed table;
    with the oracle-normalised scores where the id has a reference (:mod:`~octobench.bench.normalised`)."""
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
    if df.loc[df["env_id"].isin(plots.OBSTACLE_CONDITIONS), "env_id"].nunique() >= 2:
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


class RunFailedError(RuntimeError):
    """Units of a run raised; the others are stored. ``text`` is the run's report (its tables and
    the failed units with their errors), printed before the command exits with status 1."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text


def bench(config: BenchConfig, run_id: str | None = None, resume: bool = False,
          root: Path = RESULTS, progress: bool = True, executor: Executor | None = None) -> str:
    """``octobench bench``: the run into ``root/run_id`` on ``executor`` (None: local), then its
    tables and plots. :class:`RunFailedError` when a unit raised."""
    run_id = check_run_id(run_id) if run_id is not None else \
        datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = root / run_id
    store, manifest, skipped = run_bench(config, run_dir, resume=resume, progress=progress,
                                         executor=executor)
    text = report(run_id, run_dir, store.frame(), manifest, skipped)
    if manifest["failed"]:
        raise RunFailedError(text)
    return text


def report(run_id: str, run_dir: Path, df: pd.DataFrame, manifest: dict, skipped: list[str],
           curves: pd.DataFrame | None = None) -> str:
    """What ``bench`` and ``sweep`` print: the tables, what was skipped, the plots written, and
    the units that failed with their errors (also in the manifest's ``failed``)."""
    failed = [f"FAILED: {f['unit']}: {f['error'].rstrip()}" for f in manifest["failed"]]
    if failed:
        failed.append(f"{len(manifest['failed'])} unit(s) failed; the others are stored. Fix the "
                      f"cause and rerun the same command with --run-id {run_id} --resume to "
                      f"compute only what is missing.")
    if df.empty:
        return "\n".join([f"run {run_id}: nothing to evaluate (no compatible policy and env, or no "
                           f"checkpoint)", *[f"skipped: {s}" for s in skipped], *failed])
    export_marl_eval(df, run_dir / "marl_eval.json")
    written = write_plots(df, run_dir / "plots", curves)
    episodes = len(df.drop_duplicates(["env_id", "policy", "train_seed", "episode_seed"]))
    lines = [f"run {run_id}: {episodes} episodes in "
             f"{manifest['wall_time_s']:.1f} s on {manifest['executor']} -> {run_dir}",
             format_tables(df)]
    lines += [f"skipped: {s}" for s in skipped]
    lines += [f"plot: {p}" for p in written]
    return "\n".join(lines + failed)


def table(run_id: str, root: Path = RESULTS) -> str:
    return format_tables(EpisodeStore(_run_dir(run_id, root)).frame())


def plot(run_id: str, root: Path = RESULTS) -> str:
    """The plots of a run; a sweep's learning curves are its own trainings'."""
    run_dir = _run_dir(run_id, root)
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


def leaderboard_update(run_id: str, root: Path = RESULTS, directory: Path | None = None) -> str:
    """Merge a run's rows into the leaderboards in ``directory``; None: the committed ones, which
    only a source checkout may rewrite (a wheel's copies are not the repository's files)."""
    if directory is None:
        if checkout_root() is None:
            raise ValueError(f"leaderboard update would rewrite the leaderboards installed with "
                             f"the package ({committed_leaderboards()}), not a checkout's; give "
                             f"the directory to write: --leaderboards DIR")
        directory = committed_leaderboards()
    run_dir = _run_dir(run_id, root)
    rows = leaderboard_rows(add_normalised(EpisodeStore(run_dir).frame()), read_manifest(run_dir))
    paths = update_leaderboard(directory, rows)
    return "\n".join(f"wrote {p} and {p.with_suffix('.md')}" for p in paths)


def leaderboard_compare(run_id: str, root: Path = RESULTS, directory: Path | None = None) -> str:
    """The outside rows of a run (policies that are not registered baselines) beside the rows of
    the leaderboards in ``directory`` (None: the committed ones), per env id: the same medians,
    IQMs and intervals."""
    directory = committed_leaderboards() if directory is None else directory
    run_dir = _run_dir(run_id, root)
    df = EpisodeStore(run_dir).frame()
    outside = sorted(set(df["policy"]) - set(registered()))
    if not outside:
        return (f"run {run_id} holds no outside policy (its policies: {sorted(set(df['policy']))}, "
                f"all registered baselines); put one in with `octobench eval module:factory ID "
                f"--run-id {run_id}` or `octobench bench --policies module:factory --run-id ...`")
    rows = leaderboard_rows(add_normalised(df[df["policy"].isin(outside)]), read_manifest(run_dir))
    return compare_rows(rows, directory, run_id)


def eval_policy(policy: str, env_id: str, checkpoint: str | None, episodes: int, seed: int,
                run_id: str | None = None, resume: bool = False, root: Path = RESULTS) -> str:
    """One policy (a registered baseline or ``module:factory``) on one env id; with ``run_id``
    its records go into ``root/run_id`` as ``bench --envs ID --policies POLICY`` would put them."""
    if resume and run_id is None:
        raise ValueError("eval --resume continues a run: give its --run-id")
    if run_id is not None:
        check_run_id(run_id)
    unit = eval_unit(policy, env_id, checkpoint, seed)
    if run_id is not None:
        config = BenchConfig(envs=(env_id,), policies=(policy,), episodes=episodes,
                             train_seeds=None if unit.train_seed < 0 else (unit.train_seed,),
                             checkpoints={f"{policy}|{env_id}|{unit.train_seed}": str(checkpoint)}
                             if checkpoint else {})
        return bench(config, run_id=run_id, resume=resume, root=root)
    records = evaluate(unit, BenchConfig(envs=(env_id,), policies=(policy,),
                                         episodes=episodes).episode_seeds)
    return format_tables(long_format(records))


def train_run(policy: str, env_id: str, seed: int, iterations: int | None, out: Path,
              overrides: dict | None = None, progress: bool = False) -> dict:
    """Train one trainable baseline (its spec's ``train``) into ``out``: the checkpoint, its
    ``curves.csv`` and, written last, ``train.json`` (statistics, the command that rebuilds it,
    the config, ``checkpoint``: the file's path inside ``out``). Returns what ``train.json``
    holds. ``octobench train`` and each training of ``octobench sweep`` run this same call, so
    they give the same weights."""
    spec = baseline(policy)
    if spec.train is None:
        trainable = sorted(name for name, s in registered().items() if s.train is not None)
        raise ValueError(f"{policy} does not train; baselines that train: {trainable}")
    if not spec.can_train_on(EnvInfo.of(env_id)):
        raise ValueError(f"{policy} does not train on {env_id}; see `octobench envs` and the "
                         f"baselines registry")
    extra = {"overrides": dict(overrides)} if overrides else {}
    result = spec.train(env_id=env_id, seed=seed, iterations=iterations, out_dir=out,
                        progress=progress, **extra)
    if result.curves is not None:
        atomic_write_text(out / "curves.csv", result.curves.to_csv(index=False))
    info = {**result.stats, "command": train_command(policy, env_id, seed, result.iterations,
                                                     overrides),
            "config": result.config, "env_steps": result.env_steps, "wall_s": result.wall_s,
            "checkpoint": str(Path(result.checkpoint).relative_to(out))}
    atomic_write_text(out / "train.json", json.dumps(info, indent=2) + "\n")
    return info


def ship(policy: str, env_id: str, seed: int, out: Path) -> Path:
    """Copy a training run of :func:`train_run` in ``out`` into the baseline's shipped
    checkpoints: ``seed_<s>.pt``, ``.json`` and ``.curves.csv``."""
    info = json.loads((out / "train.json").read_text())
    target = baseline(policy).checkpoint_path(env_id, seed)
    atomic_write_bytes(target, (out / info.pop("checkpoint")).read_bytes())
    atomic_write_text(target.with_suffix(".json"), json.dumps(info, indent=2) + "\n")
    if (out / "curves.csv").is_file():
        atomic_write_text(target.with_name(f"seed_{seed}.curves.csv"),
                          (out / "curves.csv").read_text())
    return target


def train(policy: str, env_id: str, seed: int, iterations: int | None, out: Path | None, ship_it: bool,
          progress: bool = True, overrides: dict | None = None) -> str:
    """``octobench train``: :func:`train_run` into ``out`` (default ``results/train/...``); with
    ``ship_it`` also :func:`ship`."""
    out = out or RESULTS / "train" / policy / env_name(env_id) / f"seed_{seed}"
    info = train_run(policy, env_id, seed, iterations, out, overrides, progress)
    lines = [f"trained {policy} on {env_id} seed {seed}: {info['env_steps']} env steps in "
             f"{info['wall_s']:.0f} s -> {out / info['checkpoint']}"]
    if ship_it:
        lines.append(f"shipped as {ship(policy, env_id, seed, out)}")
    return "\n".join(lines)
