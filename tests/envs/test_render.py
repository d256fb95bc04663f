"""Rendering: the env's frames (`octobench.envs.render`) and `render_episode` (the commands
`octobench envs` and `octobench render`: tests/cli/test_render.py)."""

import numpy as np
import pytest
from PIL import Image

import octobench
from octobench.envs.render import Renderer
from octobench.studies import episode_render as render_command
from octobench.studies.episode_render import render_episode

FRAME_SHAPE = (320, 800, 3)  # 10 x 4 in at 80 dpi


def _crawl_first_arm(env) -> dict[str, int]:
    return {a: int(i == 0) for i, a in enumerate(env.agents)}


@pytest.mark.parametrize("env_id", ["octobench/forage-1arm-v0", "octobench/forage-2arm-v0",
                                    "octobench/forage-4arm-v0"])
def test_frames_have_a_fixed_shape_and_change_with_the_state(env_id):
    env = octobench.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == FRAME_SHAPE and first.dtype == np.uint8
    assert np.array_equal(env.render(), first)  # same state, same frame
    env.step(_crawl_first_arm(env))  # the head moves by Delta_r
    after = env.render()
    assert after.shape == FRAME_SHAPE and after.dtype == np.uint8
    assert (after != first).any()
    env.close()


def test_cached_background_draws_the_same_frame_as_a_fresh_renderer():
    env = octobench.make("octobench/forage-1arm-v0", render_mode="rgb_array")  # moving window
    env.reset(seed=3)
    env.render()
    for action in (1, 0, 1, 1, 0):
        env.step({"arm_0": action})
        frame = env.render()
    assert np.array_equal(frame, Renderer(env.batch).draw(0))


def test_more_than_four_arms_add_a_row():
    env = octobench.make("octobench/forage-4arm-v0", render_mode="rgb_array",
                         arm_directions_deg=(0.0, 60.0, 120.0, 180.0, 240.0, 300.0))
    env.reset(seed=0)
    assert env.render().shape == (640, 800, 3)


def test_a_bad_row_is_rejected():
    env = octobench.make("octobench/forage-1arm-v0", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(IndexError, match=r"row = 1 is invalid"):
        Renderer(env.batch).draw(1)


def test_human_mode_runs_headless(monkeypatch):
    import matplotlib

    monkeypatch.setenv("MPLBACKEND", "Agg")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = octobench.make("octobench/forage-2arm-v0", render_mode="human")
    env.reset(seed=0)  # renders
    env.step({a: 0 for a in env.agents})  # renders
    assert env.render() is None
    assert plt.fignum_exists("octobench")
    env.close()
    assert not plt.fignum_exists("octobench")


def test_render_episode_writes_a_gif_with_one_frame_per_step(tmp_path):
    out = tmp_path / "sub" / "episode.gif"
    summary = render_episode("octobench/forage-4arm-v0", "greedy", episode_seed=0, out=out,
                             max_steps=3, progress=False)
    assert summary["steps"] == 3 and summary["frames"] == 4 and summary["path"] == str(out)
    assert 0 <= summary["food_collected"] <= summary["food_total"] == 40
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == summary["steps"] + 1
        assert gif.size == FRAME_SHAPE[1::-1]
    assert [p.name for p in out.parent.iterdir()] == ["episode.gif"]  # no temp file left


def test_render_episode_random_on_the_end_to_end_id(tmp_path):
    summary = render_episode("octobench/forage-1arm-e2e-v0", "random", episode_seed=1,
                             out=tmp_path / "e2e.gif", max_steps=2, progress=False)
    assert summary["frames"] == 3
    with pytest.raises(ValueError, match=r"'greedy' is not defined .* use policy 'random'"):
        render_episode("octobench/forage-1arm-e2e-v0", "greedy", episode_seed=1, out=tmp_path / "g.gif",
                       progress=False)


@pytest.mark.skipif(render_command._ffmpeg_available(), reason="ffmpeg is installed")
def test_mp4_without_ffmpeg_names_ffmpeg_and_suggests_gif(tmp_path):
    with pytest.raises(ValueError, match=r"ffmpeg.*\.gif"):
        render_episode("octobench/forage-1arm-v0", "random", 0, tmp_path / "a.mp4", max_steps=1)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("policy", "name", "error", "match"), [
    ("sarsa", "a.gif", KeyError, r"sarsa"),
    ("random", "a.png", ValueError, r"suffix '.png': expected one of \('.gif', '.mp4'\)"),
])
def test_bad_policy_or_suffix_raises(tmp_path, policy, name, error, match):
    with pytest.raises(error, match=match):
        render_episode("octobench/forage-1arm-v0", policy, 0, tmp_path / name)
    assert not list(tmp_path.iterdir())
