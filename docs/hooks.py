"""The docs site's generated pages, as an mkdocs hook (``hooks:`` in mkdocs.yml).

Decision: the pages that restate facts the code owns are generated at build time, not committed:
one page per registered env id (from ``octobench.envs.REGISTRY``: spaces, episode length,
reward, physics, the full config, the env docstring's sections and its Version History), one
page per committed leaderboard (rendered from ``leaderboards/*.csv``, which ``octobench
leaderboard update`` writes) and the id table of docs/environments.md. A committed copy would
drift from the registry; a hook regenerates every build, and ``mkdocs build --strict`` fails on
a link to a page that is gone. The same functions give the README's env table, which
tests/test_docs.py compares with the README, so the front page cannot drift either.

The hook also publishes the repository files the hand-written pages link as ``../<path>`` (the
leaderboard figures, the reflex GIF): GitHub resolves such a link from docs/, and the site gets
the file under ``repo/<path>`` with the link rewritten.
"""

from __future__ import annotations

import csv
import functools
import inspect
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LEADERBOARDS = ROOT / "leaderboards"
MARKER_ENV_TABLE = "<!-- generated: env table -->"
MARKER_LEADERBOARDS = "<!-- generated: leaderboard list -->"
#: The README's env table columns (tests/test_docs.py checks the README against it).
README_COLUMNS = ("id", "arms", "observation", "action", "episode length", "reward", "physics")
_REPO_LINK = re.compile(r"\]\(\.\./((?:leaderboards|results)/[^)#\s]+\.(?:png|gif|svg|csv|json))\)")


def slug(env_id: str) -> str:
    """``octobench/forage-4arm-v0`` -> ``forage-4arm-v0``."""
    return env_id.rpartition("/")[2]


def _space(space: object) -> str:
    n = getattr(space, "n", None)
    if n is not None:
        return f"Discrete({n})"
    return f"Box({', '.join(map(str, space.shape))},) {space.dtype}"


@functools.cache
def env_facts() -> tuple[dict, ...]:
    """One dict per registered id, in registry order: what the tables and pages show."""
    import octobench.envs

    facts = []
    for env_id, spec in octobench.envs.REGISTRY.items():
        env = octobench.envs.make(env_id)
        config = env.config
        agent = env.possible_agents[0]
        reward = f"γ food − energy − Φ (γ = {config.gamma:g}, Φ = {config.phi:g})"
        facts.append({
            "id": env_id, "spec": spec, "config": config, "control": spec.control,
            "arms": len(env.possible_agents), "agents": list(env.possible_agents),
            "directions": config.arm_directions_deg,
            "observation": _space(env.observation_space(agent)), "action": _space(env.action_space(agent)),
            "state": _space(env.state_space), "max_steps": config.max_steps, "reward": reward,
            "physics": config.physics,
        })
        env.close()
    return tuple(facts)


def _physics_cell(f: dict) -> str:
    c = f["config"]
    text = f["physics"]
    if c.n_obstacles:
        text += f", {c.n_obstacles} obstacles ({c.obstacle_layout})"
    if c.reflex:
        text += ", reflex"
    if f["control"] != "hierarchical":
        text += ", end-to-end"
    return text


def readme_env_rows() -> list[str]:
    """The README's env table (header, rule and one row per registered id that is not legacy)."""
    import octobench.envs

    rows = ["| " + " | ".join(README_COLUMNS) + " |", "|" + "---|" * len(README_COLUMNS)]
    for f in env_facts():
        if octobench.envs.spec(f["id"]).superseded_by:
            continue
        cells = (f"`{f['id']}`", str(f["arms"]), f["observation"], f["action"],
                 f"{f['max_steps']} steps", f["reward"], _physics_cell(f))
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def _arena(c) -> str:
    if c.arena is None:
        return "unbounded"
    return "polygon " + ", ".join(f"({x:g}, {z:g})" for x, z in c.arena) + " L0"


def _food(c) -> str:
    where = (f"in the arm's plane, up to {c.band_length:g} L0 ahead" if c.food_layout == "band"
             else "on distinct grid points of the arena")
    return f"{c.n_food}, {where}"


def _arena_short(c) -> str:
    if c.arena is None:
        return "unbounded"
    xs, zs = [x for x, _ in c.arena], [z for _, z in c.arena]
    return f"{len(c.arena)} vertices in {max(xs) - min(xs):g} x {max(zs) - min(zs):g} L0"


def env_table() -> str:
    """docs/environments.md's table: every id with a link to its page."""
    head = "| id | arms | food | arena | F | observation | action | episode length | physics |"
    rows = [head, "|" + "---|" * 9]
    for f in env_facts():
        c = f["config"]
        rows.append(f"| [`{f['id']}`](envs/{slug(f['id'])}.md) | {f['arms']} | {c.n_food} | "
                    f"{_arena_short(c)} | {c.observed_food} | "
                    f"{f['observation']} | {f['action']} | {f['max_steps']} | {_physics_cell(f)} |")
    return "\n".join(rows)


def _docstring_sections() -> dict[str, str]:
    from octobench.envs.parallel import OctopusParallelEnv

    doc = inspect.cleandoc(OctopusParallelEnv.__doc__ or "")
    parts = re.split(r"^## (.+)$", doc, flags=re.M)
    return {parts[i].strip(): parts[i + 1].strip() for i in range(1, len(parts) - 1, 2)}


@functools.cache
def _sections() -> dict[str, str]:
    """Section number -> ``file.md#anchor``, from docs/README.md's index."""
    index = (ROOT / "docs" / "README.md").read_text()
    return dict(re.findall(r"^\| ([\d.]+) \| \w+\.md \| \[[^\]]*\]\(([^)]+)\) \|$", index, flags=re.M))


def _markdown(text: str, prefix: str = "") -> str:
    """A docstring's reST-ish markup as Markdown, its docs references as links."""
    text = re.sub(r":(?:class|func|meth|mod|data):`~?([^`]+)`", r"`\1`", text)
    text = text.replace("``", "`")
    # d_i and E_c are names, not emphasis (outside code spans).
    text = "`".join(part if i % 2 else re.sub(r"(?<=\w)_(?=\w)", r"\\_", part)
                    for i, part in enumerate(text.split("`")))
    # The site cites only what it holds: a docstring's pointer to a tracker thread is dropped.
    text = re.sub(r" \(issues? \d+[^)]*\)", "", text)

    def link(match: re.Match) -> str:
        page, number = match.group(1), match.group(2)
        target = _sections().get(number or "", f"{page}.md")
        if not target.startswith(f"{page}.md"):
            target = f"{page}.md"
        return f"[{page}.md{' ' + number if number else ''}]({prefix}{target})"

    return re.sub(r"docs/(model|protocol|experiments)\.md(?: (\d+(?:\.\d+)?))?", link, text)


def _leaderboard_csv(env_id: str) -> Path | None:
    path = LEADERBOARDS / f"{env_id.replace('/', '__')}.csv"
    return path if path.exists() else None


def _picture(f: dict) -> str | None:
    """A committed figure of the id, if one exists (repository path)."""
    c = f["config"]
    box = LEADERBOARDS / f"{slug(f['id'])}-box.png"
    if box.exists():
        return f"leaderboards/{box.name}"
    if c.reflex:
        return "leaderboards/reflex-demo.gif"
    if c.n_obstacles:
        return "leaderboards/obstacles-food.png"
    return None


def env_page(f: dict) -> str:
    spec, c = f["spec"], f["config"]
    sections = _docstring_sections()
    lines = [f"# {f['id']}", "", _markdown(spec.description, "../") + ".", ""]
    picture = _picture(f)
    if picture:
        lines += [f"![{slug(f['id'])}](../repo/{picture})", ""]
    directions = ", ".join(f"{d:g}" for d in f["directions"])
    board = _leaderboard_csv(f["id"])
    facts = [
        ("agents", f"{f['arms']}: `{f['agents'][0]}` ... `{f['agents'][-1]}`" if f["arms"] > 1
         else f"1: `{f['agents'][0]}`"),
        ("arm directions (degrees)", directions),
        ("control", f["control"]),
        ("observation space (per arm)", f"`{f['observation']}`"),
        ("action space (per arm)", f"`{f['action']}`"),
        ("state space (`state()`)", f"`{f['state']}`"),
        ("episode length", f"{f['max_steps']} steps (truncation); termination when all food is collected"),
        ("reward (team, per step)", f"{f['reward']}, crawl cost {c.crawl_energy:g}; split per arm "
                                    "([protocol.md 5.4](../protocol.md#54-reward-and-its-per-arm-split))"),
        ("physics", f"{c.physics} ([protocol.md 5.6](../protocol.md#56-physics-modes))"),
        ("food", _food(c)), ("arena", _arena(c)), ("observed items F", str(c.observed_food)),
        ("obstacles", "none" if not c.n_obstacles else
         f"{c.n_obstacles} ({c.obstacle_layout}; {', '.join(c.obstacle_shapes)}; size "
         f"{c.obstacle_size[0]:g}-{c.obstacle_size[1]:g} L0; footprints "
         f"{'block' if c.footprints_block_crawls else 'do not block'} crawls) "
         "([obstacles and the reflex](../obstacles-and-reflex.md))"),
        ("sensory reflex", "off" if not c.reflex else
         f"on (increase {c.reflex_increase:g}, muscle time {c.reflex_muscle_time:g} s)"),
        ("checkpoints evaluated here", f"`{spec.checkpoint_env}`"),
        ("leaderboard", f"[{slug(f['id'])}](../leaderboards/{slug(f['id'])}.md)" if board
         else "none committed"),
    ]
    lines += ["| property | value |", "|---|---|", *[f"| {k} | {v} |" for k, v in facts], ""]
    lines += ["## Make it", "", "```python", "import octobench", "",
              f'env = octobench.make("{f["id"]}")  # a pettingzoo.ParallelEnv',
              "obs, infos = env.reset(seed=0)",
              f'batch = octobench.make_batch("{f["id"]}", num_envs=64)  # the batched core',
              *([f'torchrl_env = octobench.make_torchrl("{f["id"]}", num_envs=64)  # a torchrl env']
                if f["control"] == "hierarchical" else []),
              "```", ""]
    for name in ("Description", "Action Space", "Observation Space", "Rewards", "Starting State",
                 "Episode End"):
        if name in sections:
            lines += [f"## {name}", "", _markdown(sections[name], "../"), ""]
        if name == "Observation Space":
            lines += [f"This id: F = {c.observed_food}, I = {f['arms']}, so `{f['observation']}`"
                      if f["control"] == "hierarchical" else
                      f"This id is end-to-end: `{f['observation']}`, the hierarchical observation "
                      "followed by the 3K = 33 standardised basis coefficients of the arm's current "
                      "activation (`octobench.envs.e2e`).", ""]
    import dataclasses

    lines += ["## Config", "",
              "`ForagingConfig` of this id (`octobench.envs.spec(id).config()`); "
              "**bold**: set by the id over its scenario's defaults. Any field can be overridden: "
              "`octobench.make(id, field=value)`.", "",
              "| field | value |", "|---|---|"]
    for field in dataclasses.fields(c):
        if field.name == "arm" and c.arm == type(c.arm)():
            value = "`ArmConfig()` defaults ([model.md 1.1](../model.md#11-parameters))"
        else:
            value = f"`{getattr(c, field.name)!r}`"
        name = f"**{field.name}**" if field.name in spec.config_overrides else field.name
        lines.append(f"| {name} | {value} |")
    lines += ["", "## Version History", "", _markdown(sections.get("Version History", ""), "../")]
    if spec.history:
        lines += [f"- `{f['id']}`: " + spec.history.replace("](", "](../")]
    return "\n".join(lines) + "\n"


def _number(value: str) -> str:
    if value in ("", None):
        return "-"
    try:
        x = float(value)
    except ValueError:
        return value
    return f"{x:.4g}"


#: Column labels of the rendered leaderboards (a metric not named here shows its own name).
LABELS = {"food_collected_pct": "food %", "food_vs_oracle_pct": "food vs oracle %",
          "net_energy": "net energy", "net_energy_normalised": "net energy normalised",
          "steps_per_food": "steps per food", "crawl_steps_per_food": "crawl steps per food",
          "muscle_energy": "muscle energy"}
PROVENANCE = ("run_id", "commit", "episode_seeds")


def leaderboard_page(path: Path) -> str:
    """One leaderboard CSV as a page: median [IQR] and IQM [95% CI] of every metric."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    columns = list(rows[0]) if rows else []
    metrics = [c[: -len("_median")] for c in columns if c.endswith("_median")]
    env_id = rows[0]["env_id"] if rows else path.stem.replace("__", "/")
    shared = {k: rows[0][k] for k in PROVENANCE if k in columns and len({r[k] for r in rows}) == 1}
    head = ["rank", "policy", "checkpoints", "episodes"]
    for m in metrics:
        head.append(f"{LABELS.get(m, m)}, median [IQR]")
        if f"{m}_iqm" in columns:
            head.append(f"{LABELS.get(m, m)}, IQM [95% CI]")
    head += [k for k in PROVENANCE if k in columns and k not in shared]
    provenance = "; ".join(f"{k.replace('_', ' ')} `{v}`" for k, v in shared.items())
    out = ["---", "hide:", "  - navigation", "  - toc", "---", "",
           f"# Leaderboard: {env_id}", "",
           f"Rendered from the committed `leaderboards/{path.name}` (written by `octobench leaderboard "
           "update`; the committed `.md` beside it is the same table). Median [q25, q75] over all "
           "evaluation episodes; IQM [95% stratified-bootstrap CI] over training seeds. "
           "Normalised scores: [protocol.md 8.1](../protocol.md#81-oracle-bounds-and-normalised-scores). "
           f"The env: [{slug(env_id)}](../envs/{slug(env_id)}.md)."
           + (f" Every row: {provenance}." if provenance else ""), "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for rank, row in enumerate(rows, 1):
        cells = [str(rank), row["policy"], row["checkpoints"], row["episodes"]]
        for m in metrics:
            cells.append(f"{_number(row[m + '_median'])} [{_number(row[m + '_q25'])}, "
                         f"{_number(row[m + '_q75'])}]")
            if f"{m}_iqm" in columns:
                cells.append("-" if not row[m + "_iqm"] else
                             f"{_number(row[m + '_iqm'])} [{_number(row[m + '_ci_low'])}, "
                             f"{_number(row[m + '_ci_high'])}]")
        cells += [row[k] for k in PROVENANCE if k in columns and k not in shared]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def leaderboard_csvs() -> list[Path]:
    return sorted(LEADERBOARDS.glob("*.csv"))


def leaderboard_list() -> str:
    return "\n".join(f"- [{p.stem.replace('__', '/')}](leaderboards/{p.stem.partition('__')[2]}.md)"
                     for p in leaderboard_csvs())


# --- mkdocs events -------------------------------------------------------------------------------

def on_config(config, **kwargs):
    """Add the generated pages to the nav."""
    import octobench.envs

    nav = config.get("nav")
    if nav is not None:
        nav.append({"Env ids": [{slug(i): f"envs/{slug(i)}.md"} for i in octobench.envs.REGISTRY]})
        boards = [p.stem.partition("__")[2] for p in leaderboard_csvs()]
        nav.append({"Leaderboards": [{name: f"leaderboards/{name}.md"} for name in boards]})
    return config


def on_files(files, config, **kwargs):
    from mkdocs.structure.files import File

    for f in env_facts():
        files.append(File.generated(config, f"envs/{slug(f['id'])}.md", content=env_page(f)))
        picture = _picture(f)
        if picture and files.get_file_from_path(f"repo/{picture}") is None:
            files.append(File.generated(config, f"repo/{picture}", abs_src_path=str(ROOT / picture)))
    for path in leaderboard_csvs():
        files.append(File.generated(config, f"leaderboards/{path.stem.partition('__')[2]}.md",
                                    content=leaderboard_page(path)))
    docs_dir = Path(config["docs_dir"])
    for page in docs_dir.glob("*.md"):
        for target in _REPO_LINK.findall(page.read_text()):
            if (ROOT / target).exists() and files.get_file_from_path(f"repo/{target}") is None:
                files.append(File.generated(config, f"repo/{target}", abs_src_path=str(ROOT / target)))
    return files


def on_page_markdown(markdown, page, **kwargs):
    markdown = markdown.replace(MARKER_ENV_TABLE, env_table())
    markdown = markdown.replace(MARKER_LEADERBOARDS, leaderboard_list())
    if "/" not in page.file.src_uri:  # a page at the top of docs/: ../X is the repository's X
        markdown = _REPO_LINK.sub(lambda m: f"](repo/{m.group(1)})", markdown)
    return markdown
