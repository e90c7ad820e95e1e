"""Pictures: block/pusher geometry, trajectory PNG, episode GIF, lazy matplotlib, the example."""

from __future__ import annotations

import math
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from ttdp.sim import CentrePushBaseline, initial_states, rollout
from ttdp.systems.pusher_slider import PAPER, pusher_world_position, step
from ttdp.viz import (
    animate_episode,
    block_outline,
    ffmpeg_available,
    plot_rollout,
    plot_trajectories,
    pusher_position,
    render_rgb,
)

ROOT = Path(__file__).resolve().parents[2]
XT = -0.065


def _episode(n=60, face=0, p_y=0.02):
    x = torch.tensor([[-0.3, 0.1, 0.2, -0.08, p_y, float(face)]], dtype=torch.float64)
    u = torch.tensor([[0.1, 0.0, float(face)]], dtype=torch.float64)
    out = [x]
    for t in range(n):
        if t == n // 2:
            u = torch.tensor([[0.1, 0.0, float((face + 1) % 4)]], dtype=torch.float64)
        x = step(x, u, PAPER)
        out.append(x)
    return torch.cat(out)


def test_geometry_of_drawing():
    s = np.array([0.1, -0.2, math.pi / 2, XT, 0.01, 1.0])
    pts = block_outline(s, PAPER)
    assert pts.shape == (5, 2)
    np.testing.assert_allclose(pts[0], pts[-1])
    np.testing.assert_allclose(pts[0], [0.1 + 0.06, -0.2 - 0.06], atol=1e-15)  # R(pi/2)(-a,-a)
    np.testing.assert_allclose(pts.mean(axis=0), [0.1 + 0.012, -0.2 - 0.012], atol=1e-15)
    st = torch.tensor(s[None])
    np.testing.assert_allclose(
        pusher_position(s, PAPER), pusher_world_position(st, PAPER)[0].numpy(), atol=1e-16
    )
    with pytest.raises(ValueError, match="state"):
        block_outline([0.0, 1.0], PAPER)


def _non_trivial_png(path: Path, min_size=(300, 300)):
    assert path.exists() and path.stat().st_size > 10_000
    img = np.asarray(Image.open(path).convert("RGB"))
    assert img.shape[0] >= min_size[0] and img.shape[1] >= min_size[1]
    assert img.std() > 10
    colours = {tuple(c) for c in img.reshape(-1, 3)[::97]}
    assert len(colours) > 20  # more than a couple of flat colours: something was drawn


def test_trajectory_png(tmp_path):
    eps = [_episode(), _episode(face=2, p_y=-0.01)]
    fig = plot_trajectories(eps, PAPER, every=10, labels=["a", "b"], path=tmp_path / "t.png")
    _non_trivial_png(tmp_path / "t.png")
    # one path line per episode, plus outlines; the face switch is marked (star markers)
    ax = fig.axes[0]
    stars = [ln for ln in ax.lines if ln.get_marker() == "*"]
    assert len(stars) == 2
    res = rollout(CentrePushBaseline(PAPER), initial_states("central", n=3), PAPER, n_steps=80)
    plot_rollout(res, PAPER, path=tmp_path / "r.png", every=20)
    _non_trivial_png(tmp_path / "r.png")
    with pytest.raises(ValueError, match="episodes"):
        plot_trajectories([np.zeros((4, 5))], PAPER)


def test_gif_animation(tmp_path):
    out = animate_episode(_episode(40), PAPER, tmp_path / "sub" / "e.gif", max_frames=8)
    assert out.exists() and out.stat().st_size > 5_000
    im = Image.open(out)
    assert im.n_frames == 8
    frames = []
    for k in (0, im.n_frames - 1):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB"), dtype=float))
    assert frames[0].std() > 10 and np.abs(frames[0] - frames[1]).mean() > 0.1  # it moves
    assert not list((tmp_path / "sub").glob(".*"))  # no temp files left behind
    with pytest.raises(ValueError, match="gif"):
        animate_episode(_episode(4), PAPER, tmp_path / "e.avi")


def test_mp4_needs_ffmpeg(tmp_path):
    if ffmpeg_available():
        out = animate_episode(_episode(8), PAPER, tmp_path / "e.mp4", max_frames=4)
        assert out.stat().st_size > 1000
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            animate_episode(_episode(8), PAPER, tmp_path / "e.mp4")


def test_render_rgb_array():
    img = render_rgb(_episode(2)[-1], PAPER, size=200)
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8 and img.std() > 5


def test_viz_imports_matplotlib_lazily():
    code = "import sys, ttdp.viz, ttdp.sim; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_example_script(tmp_path):
    mod = runpy.run_path(str(ROOT / "examples" / "open_loop_pushes.py"))
    mod["main"](["--out", str(tmp_path), "--max-frames", "6"])
    _non_trivial_png(tmp_path / "open_loop_pushes.png")
    gif = Image.open(tmp_path / "open_loop_face_switch.gif")
    assert gif.n_frames == 6


def test_success_map_png_and_binning(tmp_path):
    from ttdp.viz import OUTCOME_COLOURS, binned_rate, edge_distance, plot_success_maps

    x = initial_states("full", n=300)
    succ = (x[:, 2].abs() < 2.0) & (x[:, :2].abs().max(dim=1).values < 0.45)
    left = ~succ & (x[:, :2].abs().max(dim=1).values >= 0.45)
    fig = plot_success_maps([("policy A", x, succ, left), ("policy B", x[:100], succ[:100],
                             torch.zeros(100, dtype=torch.bool))], PAPER,
                            path=tmp_path / "m.png", title="maps")
    _non_trivial_png(tmp_path / "m.png", min_size=(600, 900))
    assert len(fig.axes) == 6
    # the position panel of A: one scatter per outcome present, in the outcome colours
    from matplotlib.colors import to_rgba

    offsets = [c.get_offsets().shape[0] for c in fig.axes[0].collections]
    assert sorted(offsets) == sorted(
        [int(succ.sum()), int((~succ & ~left).sum()), int(left.sum())]
    )
    faces = {tuple(np.round(c.get_facecolor()[0], 3)) for c in fig.axes[0].collections}
    assert faces == {tuple(np.round(to_rgba(c), 3)) for c in OUTCOME_COLOURS.values()}
    # binning against a direct count
    v = np.array([0.0, 0.1, 0.25, 0.5, 0.7, 1.0, 1.2])
    s = np.array([1, 0, 1, 1, 0, 1, 1], dtype=bool)
    rate, count = binned_rate(v, s, [0.0, 0.5, 1.0])
    assert count.tolist() == [3, 3]  # 1.2 is outside; 1.0 (last edge) is in the last bin
    np.testing.assert_allclose(rate, [2 / 3, 2 / 3])
    rate, count = binned_rate(v, s, [0.0, 0.05, 0.1, 2.0])
    assert count.tolist() == [1, 0, 6] and math.isnan(rate[1])
    d = edge_distance(np.array([[0.0, 0.0], [0.45, -0.1], [-0.2, -0.49], [0.6, 0.0]]), PAPER)
    np.testing.assert_allclose(d, [0.5, 0.05, 0.01, -0.1], atol=1e-15)
    with pytest.raises(ValueError, match="edges"):
        binned_rate(v, s, [1.0, 0.0])
    with pytest.raises(ValueError, match="rows"):
        plot_success_maps([("x", x, succ[:5], left)], PAPER)
