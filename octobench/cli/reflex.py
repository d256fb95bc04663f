"""``octobench reflex replay``: the paper's reflex experiment, open loop (octobench.studies.reach_replay)."""

from __future__ import annotations

import argparse
from pathlib import Path

from octobench.cli.common import add_env, add_policies, add_policy, add_seed, message, print_result


def _replay(args: argparse.Namespace) -> None:
    from octobench.studies.reach_replay import reflex_replay

    try:
        result = reflex_replay(episodes=args.episodes, radius_range=tuple(args.radius),
                               seed=args.sample_seed, out=Path(args.out), policy=args.policy,
                               physics_env=args.physics, clear_rest=not args.on_rest)
    except (KeyError, ValueError, FileNotFoundError) as exc:
        raise SystemExit(message(exc)) from None
    print_result(result, args.json)


def _losses(args: argparse.Namespace) -> None:
    from octobench.bench.report.tables import markdown_table
    from octobench.files import atomic_write_text
    from octobench.studies import food_loss

    try:
        table = food_loss.food_losses(args.env, args.policies, episodes=args.episodes)
    except (KeyError, ValueError, FileNotFoundError) as exc:
        raise SystemExit(message(exc)) from None
    out = Path(args.out)
    atomic_write_text(out, table.to_csv(index=False))
    print(markdown_table(table.drop(columns=["env_id", "commit"])))
    print(f"table: {out}")


def add_parsers(commands: argparse._SubParsersAction) -> None:
    group = commands.add_parser("reflex", help="the sensory reflex's experiments (docs/model.md 6)")
    subs = group.add_subparsers(dest="reflex_command", required=True)
    sub = subs.add_parser("replay", help="recorded reach-all batches of PPO replayed in dynamic "
                          "physics with one cylinder each, without and with the reflex")
    sub.add_argument("--radius", nargs=2, type=float, default=[0.025, 0.05],
                     metavar=("LO", "HI"),
                     help="cylinder radius range (L0; default 0.025 0.05, the authors' range)")
    sub.add_argument("--episodes", type=int, default=50,
                     help="episodes recorded, seeds 0..N-1 (default 50)")
    add_seed(sub, "sample", note=" (the obstacle placement)")
    add_policy(sub, default="ppo-decentral", note=" whose episodes are replayed (a trained "
               "baseline: its training seed 0)")
    sub.add_argument("--physics", default="octobench/forage-4arm-obstacles-reflex-v2",
                     help="the id whose dynamic physics and reflex settings are used (default: "
                          "v2's, the contact-side muscle at its maximum, as v1's; the v0 id has "
                          "the first reflex, increase 0.5 at 0.5 s)")
    sub.add_argument("--on-rest", action="store_true",
                     help="keep cylinders drawn across the straight resting arm (the authors' "
                          "draw as is; the arm starts inside them and diverges); by default "
                          "they are redrawn")
    sub.add_argument("--out", default="results/reflex-replay", help="folder of the figures")
    sub.add_argument("--json", action="store_true", help="print one JSON object")
    sub.set_defaults(handler=_replay)

    sub = subs.add_parser("losses", help="where the food goes among obstacles: each unit on the "
                          "same seeds with the obstacles' effects taken away one at a time")
    add_env(sub, default="octobench/forage-4arm-obstacles-v2", note=" with obstacles")
    add_policies(sub, default=["greedy", "ppo-central", "ppo-decentral"], note=" (trained ones: their "
                 "training seed 0)")
    sub.add_argument("--episodes", type=int, default=100, help="episode seeds 0..N-1 (default 100)")
    sub.add_argument("--out", required=True, help="CSV file of the table (written atomically)")
    sub.set_defaults(handler=_losses)
