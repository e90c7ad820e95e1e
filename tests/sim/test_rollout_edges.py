"""Edge cases of the disturbance scenario in :func:`ttdp.sim.rollout` (issue 15, item 10):
a trigger at the last step, a disturbance that lands inside the tolerance, one that throws the
block out of the domain; and the bound on episode lengths."""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.sim import DisturbanceScenario, rollout
from ttdp.systems.pusher_slider import PAPER
from ttdp.systems.pusher_slider.rollout import MAX_EPISODE_SECONDS, episode_steps

DT = PAPER.dt


def _still(x: torch.Tensor) -> torch.Tensor:
    """Zero pusher velocity on the current face: the block never moves."""
    z = torch.zeros(x.shape[0], dtype=x.dtype)
    return torch.stack([z, z, x[:, 5]], dim=1)


def _push(x: torch.Tensor) -> torch.Tensor:
    """Push face 0 straight on at 5 cm/s."""
    z = torch.zeros(x.shape[0], dtype=x.dtype)
    return torch.stack([z + 0.05, z, z], dim=1)


def _start(x: float, y: float, px: float = -0.08) -> torch.Tensor:
    return torch.tensor([[x, y, 0.0, px, 0.0, 0.0]], dtype=torch.float64)


def _at_step(k: int, **kw) -> DisturbanceScenario:
    # trigger_fraction 0: the half-distance rule never fires, so the fallback step k decides.
    return DisturbanceScenario(trigger_fraction=0.0, fallback_time=k * DT, **kw)


def test_fallback_at_the_last_step_does_not_disturb_the_final_state():
    x0 = _start(0.2, 0.1)
    res = rollout(_still, x0, PAPER, 10, disturbance=_at_step(10, q_dist=(0.1, 0.0, 0.0)))
    assert int(res.disturbed_step[0]) == -1
    assert torch.equal(res.final_states, x0)


def test_half_distance_first_reached_at_the_last_step_is_not_a_trigger():
    x0 = _start(-0.2, 0.0, px=-0.065)  # pusher touching face 0: pushing moves the block
    free = rollout(_push, x0, PAPER, 200, record=True)
    r = torch.linalg.vector_norm(free.states[:, 0, :2], dim=1)
    assert float(r[-1]) < 0.99 * float(r[0])  # the push moves the block toward the target
    # A fraction between the distances of steps h-1 and h makes h the first trigger step.
    h = 150
    frac = float((r[h] + r[h - 1]) / 2 / r[0])
    assert float(r[h]) <= frac * float(r[0]) < float(r[h - 1])
    scen = DisturbanceScenario(q_dist=(0.05, 0.0, 0.0), trigger_fraction=frac,
                               fallback_time=1000.0)
    at_end = rollout(_push, x0, PAPER, h, record=True, disturbance=scen)
    assert int(at_end.disturbed_step[0]) == -1
    assert torch.equal(at_end.final_states, free.states[h])
    # One step longer, the same rule fires at h, mid-run.
    longer = rollout(_push, x0, PAPER, h + 1, disturbance=scen)
    assert int(longer.disturbed_step[0]) == h


def test_disturbance_into_the_tolerance_counts_from_its_own_step():
    x0 = _start(0.2, 0.1)  # outside the tolerance, and the block stays put
    scen = _at_step(5, q_dist=(0.0, 0.0, 0.0), absolute=True)
    res = rollout(_still, x0, PAPER, 12, record=True, disturbance=scen)
    assert int(res.disturbed_step[0]) == 5
    assert torch.equal(res.states[5, 0, :3], torch.zeros(3, dtype=torch.float64))
    assert int(res.entry_step[0]) == 5  # s_5 is the first state inside, and it stays inside
    assert math.isclose(float(res.metrics.entry_time[0]), 5 * DT)


def test_disturbance_out_of_the_domain_exits_at_its_own_step():
    x0 = _start(0.2, 0.1)
    scen = _at_step(5, q_dist=(5.0, 0.0, 0.0), absolute=True)
    res = rollout(_still, x0, PAPER, 12, record=True, disturbance=scen)
    assert int(res.disturbed_step[0]) == 5
    assert bool(res.left_domain[0]) and int(res.exit_step[0]) == 5
    assert float(res.final_states[0, 0]) == 5.0  # the first state outside, not one step on
    assert torch.equal(res.states[6:, 0], res.states[5:6, 0].expand(7, 6))  # frozen there


def test_disturbance_while_outside_the_tolerance_keeps_entry_after_it():
    x0 = _start(0.01, 0.0)  # inside the tolerance (and not at the origin: no trigger at 0)
    scen = _at_step(4, q_dist=(0.2, 0.1, 0.0), absolute=True)
    res = rollout(_still, x0, PAPER, 10, disturbance=scen)
    assert int(res.disturbed_step[0]) == 4 and int(res.entry_step[0]) == -1


@pytest.mark.parametrize("seconds", [math.inf, -1.0, 0.0, math.nan, 1e12,
                                     MAX_EPISODE_SECONDS * 1.01])
def test_episode_steps_rejects_unusable_lengths(seconds):
    with pytest.raises(ValueError, match="argument 'seconds'"):
        episode_steps(PAPER, seconds)


def test_episode_steps_at_the_bound():
    assert episode_steps(PAPER, MAX_EPISODE_SECONDS) == round(MAX_EPISODE_SECONDS / DT)
