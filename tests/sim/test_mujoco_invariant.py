"""MuJoCo as f through the plane's symmetry (ttdp.sim.mujoco_invariant): the memoised step
against MuJoCo run at the pose itself, the memo, the table file and the training driver."""

import math
from dataclasses import replace

import pytest
import torch

pytest.importorskip("mujoco")

from ttdp.sim.mujoco_invariant import (  # noqa: E402
    CanonicalTable,
    InvariantMujocoStep,
    canonical_keys,
    grid_keys,
    table_fingerprint,
)
from ttdp.sim.mujoco_model import DEFAULT_CONFIG  # noqa: E402
from ttdp.sim.mujoco_step import MujocoStep  # noqa: E402
from ttdp.systems.pusher_slider import PAPER  # noqa: E402
from ttdp.systems.pusher_slider.grids import QUICK_GRID, TINY_GRID  # noqa: E402


def _states(n, seed, theta):
    """Grid-node pusher coordinates and actions (pusher touching), block anywhere."""
    gen = torch.Generator().manual_seed(seed)
    s = QUICK_GRID.state.values(QUICK_GRID.state.random_indices(n, gen))
    a = QUICK_GRID.action.values(QUICK_GRID.action.random_indices(n, gen))
    s[:, 3] = PAPER.x_touch
    s[:, :2] = torch.rand(n, 2, generator=gen, dtype=torch.float64) - 0.5
    if theta == "any":
        s[:, 2] = (torch.rand(n, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi
    else:
        s[:, 2] = theta
    return s, a


def _gap(x, y):
    """(N,) largest difference of two next-state batches (angle wrapped)."""
    d = (x - y).abs()
    d[:, 2] = (torch.remainder(x[:, 2] - y[:, 2] + math.pi, 2 * math.pi) - math.pi).abs()
    return d.max(dim=1).values


def test_canonical_pose_is_mujoco_itself():
    # at the canonical pose the memoised step is MujocoStep, bit for bit
    s, a = _states(200, 0, 0.0)
    s[:, :2] = 0.0
    assert torch.equal(InvariantMujocoStep(PAPER)(s, a), MujocoStep(PAPER)(s, a))


def test_translation_matches_direct_mujoco():
    s, a = _states(300, 1, 0.0)
    direct = MujocoStep(PAPER)(s, a)
    gap = _gap(InvariantMujocoStep(PAPER)(s, a), direct)
    moved = torch.hypot(direct[:, 0] - s[:, 0], direct[:, 1] - s[:, 1]) > 1e-4
    assert int(moved.sum()) > 100  # the physics ran: these are contact steps
    # round-off in the contact solver: almost all steps agree to 1e-9, none by more than 0.1 mm
    assert float((gap > 1e-9).float().mean()) < 0.05
    assert float(gap.max()) < 1e-4


def test_rotation_matches_direct_mujoco_up_to_the_line_contact():
    # the pusher cylinder touches a face along a line; MuJoCo picks one point on it, which
    # jumps between the rims by round-off, so a rotated copy can take another path (measured in
    # benchmarks/bench_mujoco_invariance.py). Most steps still agree to round-off.
    s, a = _states(300, 2, "any")
    memo, direct = InvariantMujocoStep(PAPER)(s, a), MujocoStep(PAPER)(s, a)
    gap = _gap(memo, direct)
    assert float((gap <= 1e-9).float().mean()) > 0.75
    lengths = (memo - direct)[:, [0, 1, 3, 4]].abs()
    assert float(lengths.max()) < 5e-3  # [m]; a control step moves the block ~1 mm
    assert float(gap.max()) < 0.05  # [rad]


def test_free_motion_is_exact():
    s, a = _states(200, 3, "any")
    s[:, 3] = PAPER.p_x_min  # far behind the face: no contact within one step
    a[:, 0] = 0.0
    a[:, 2] = s[:, 5]
    gap = _gap(InvariantMujocoStep(PAPER)(s, a), MujocoStep(PAPER)(s, a))
    assert float(gap.max()) < 1e-12


def test_memo_runs_each_key_once_and_serves_repeats():
    s, a = _states(50, 4, "any")
    step = InvariantMujocoStep(PAPER)
    # the same canonical keys at other poses, and duplicates within the batch
    s2 = s.clone()
    s2[:, :3] = torch.rand(50, 3, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    batch_s, batch_a = torch.cat([s, s2, s]), torch.cat([a, a, a])
    out = step(batch_s, batch_a)
    keys = {tuple(k) for k in canonical_keys(s, a).tolist()}
    assert step.stats.misses == len(keys) == len(step.table)
    assert torch.equal(out[:50], out[100:])
    again = step(s2, a)
    assert step.stats.misses == len(keys)  # all hits
    assert torch.equal(again, out[50:100])
    assert step.stats.hit_rate == pytest.approx(1 - len(keys) / 200)


def test_off_grid_query_is_a_miss_computed_in_mujoco():
    step = InvariantMujocoStep(PAPER)
    s, a = _states(20, 6, 0.0)
    s[:, :2] = 0.0
    s[:, 4] += 1.234e-4  # off the p_y nodes
    out = step(s, a)
    assert step.stats.misses == len(step.table) > 0
    assert torch.equal(out, MujocoStep(PAPER)(s, a))


def test_table_file_round_trip_and_fingerprint(tmp_path):
    step = InvariantMujocoStep(PAPER)
    keys = grid_keys(TINY_GRID)
    assert keys.shape == (4 * 5 * 4 * 5 * 5 * 4, 6)
    sub = keys[::97]
    assert step.fill(sub, block=30, path=tmp_path / "t.pt") == sub.shape[0]
    assert step.fill(sub) == 0  # nothing left to run
    fp = table_fingerprint(PAPER, DEFAULT_CONFIG)
    back = CanonicalTable.load(tmp_path / "t.pt", fp)
    hit, vals = back.lookup(sub)
    assert hit.all()
    _, ref = step.table.lookup(sub)
    assert (vals == ref).all()
    with pytest.raises(ValueError, match="another model"):
        CanonicalTable.load(tmp_path / "t.pt", table_fingerprint(replace(PAPER, mu_p=0.2),
                                                                 DEFAULT_CONFIG))
    with pytest.raises(ValueError, match="another model"):
        InvariantMujocoStep(replace(PAPER, mu_p=0.2), table=back)
    (tmp_path / "bad.pt").write_bytes(b"not a table")
    with pytest.raises(ValueError, match="not a MuJoCo transition table"):
        CanonicalTable.load(tmp_path / "bad.pt", fp)


def test_bad_input_is_refused():
    step = InvariantMujocoStep(PAPER)
    s, a = _states(3, 7, 0.0)
    with pytest.raises(ValueError, match="'actions'"):
        step(s, a[:2])
    s[0, 0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        step(s, a)


def test_training_driver_writes_a_run_that_ttdp_reads(tmp_path):
    from ttdp.mujoco_train import train_mujoco_forward
    from ttdp.runs import RunError, load_policy

    run = tmp_path / "run"
    rep = train_mujoco_forward(run, "tiny", executor="inprocess", max_iterations=1)
    assert rep["table"]["size"] == rep["table"]["grid_keys"] == 4 * 5 * 4 * 5 * 5 * 4
    # every backup asked for grid nodes only: the filled table served them all
    assert rep["training"]["misses"] == 0 and rep["training"]["queries"] > 0
    assert rep["training"]["iterations"] == 1
    policy, _ = load_policy(run)  # the solution passes the run's problem check
    s, _ = _states(4, 8, 0.0)
    assert policy(s).shape == (4, 3)
    with pytest.raises(RunError, match="already holds a run"):
        train_mujoco_forward(run, "tiny", executor="inprocess", max_iterations=1)
    again = train_mujoco_forward(run, "tiny", executor="inprocess", max_iterations=1,
                                 force=True)
    assert again["table"]["loaded"] == again["table"]["size"]  # reused from the file
    assert again["table"]["run"] == 0
