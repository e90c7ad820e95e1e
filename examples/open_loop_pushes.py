"""Hand-written open-loop pushes of the pusher-slider, drawn as a trajectory figure and a GIF.

Usage: ``python examples/open_loop_pushes.py [--out DIR] [--max-frames N]`` (default ``out/``).
Writes ``open_loop_pushes.png`` (five episodes) and ``open_loop_face_switch.gif`` (the face-switch
episode). Each episode is a list of (duration [s], v_n [m/s], v_t [m/s], face) segments.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch

from ttdp.systems.pusher_slider import PAPER, step
from ttdp.viz import animate_episode, plot_trajectories

P = PAPER
X_TOUCH = P.x_touch

# (label, initial state [s_x, s_y, s_theta, p_x, p_y, face], segments)
EPISODES = [
    ("straight centre push", [-0.40, 0.35, 0.0, -0.08, 0.0, 0], [(3.0, 0.1, 0.0, 0)]),
    (
        "off-centre push (p_y = +2 cm): turns clockwise",
        [-0.40, 0.05, 0.0, X_TOUCH, 0.02, 0],
        [(3.0, 0.1, 0.0, 0)],
    ),
    (
        "beyond the stick threshold (p_y = -5 cm): slides to the centre",
        [-0.40, -0.25, 0.0, X_TOUCH, -0.05, 0],
        [(3.0, 0.1, 0.0, 0)],
    ),
    (
        "face switches 1 -> 0 -> 3",
        [0.05, -0.45, math.pi / 6, -0.07, 0.0, 1],
        [(2.0, 0.1, 0.0, 1), (1.5, 0.1, 0.0, 0), (1.5, 0.1, 0.0, 3)],
    ),
    (
        "tangential push inside the cone (v_t = 0.3 v_n)",
        [0.42, 0.05, math.pi, X_TOUCH, 0.0, 0],
        [(3.0, 0.1, 0.03, 0)],
    ),
]


def run_episode(x0: list[float], segments: list[tuple[float, float, float, int]]) -> torch.Tensor:
    """Integrate one open-loop episode; returns ``(T+1, 6)`` states."""
    x = torch.tensor([x0], dtype=torch.float64)
    out = [x]
    for duration, v_n, v_t, face in segments:
        u = torch.tensor([[v_n, v_t, float(face)]], dtype=torch.float64)
        for _ in range(int(round(duration / P.dt))):
            x = step(x, u, P)
            out.append(x)
    return torch.cat(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--max-frames", type=int, default=150, help="GIF frame cap")
    args = parser.parse_args(argv)
    trajs = [run_episode(x0, seg) for _, x0, seg in EPISODES]
    labels = [name for name, _, _ in EPISODES]
    png = args.out / "open_loop_pushes.png"
    plot_trajectories(
        trajs,
        P,
        every=20,
        labels=labels,
        path=png,
        title="Open-loop pushes (outlines every 0.5 s; black edge = face 0)",
    )
    gif = animate_episode(
        trajs[3],
        P,
        args.out / "open_loop_face_switch.gif",
        title="face switches",
        max_frames=args.max_frames,
    )
    print(f"wrote {png} and {gif}")


if __name__ == "__main__":
    main()
