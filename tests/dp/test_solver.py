"""The TT solver against dense value iteration on the same grids, stop reasons, errors.

Tolerances (tiny presets): relative L2 error of the TT value function against converged dense
value iteration on the grid below 3%; closed-loop success of the TT policy from 200 seeded
random starts at least the dense policy's minus 5 points.
"""

from __future__ import annotations

import math

import pytest
import torch
from dp_helpers import success_rates, tiny_solutions

from ttdp.dp import (
    NonFiniteError,
    Policy,
    Problem,
    SolverConfig,
    SolveStop,
    solve,
)
from ttdp.systems import pendulum

REL_L2_MAX = 0.03
SUCCESS_SLACK = 0.05


@pytest.mark.parametrize("name", ["pendulum", "point_mass", "hybrid_toy"])
def test_value_matches_dense(name):
    prob, pr, sol, dense = tiny_solutions(name)
    v = sol.values_on_grid()
    err = float((v - dense.values).norm() / dense.values.norm())
    assert err < REL_L2_MAX, f"{name}: relative L2 error {err:.4f}"
    assert sol.stop_reason is SolveStop.CONVERGED


@pytest.mark.parametrize("name", ["pendulum", "point_mass", "hybrid_toy"])
def test_policy_success_close_to_dense(name):
    tt_rate, dense_rate = success_rates(name)
    msg = f"{name}: TT {tt_rate:.3f}, dense {dense_rate:.3f}"
    assert tt_rate >= dense_rate - SUCCESS_SLACK, msg
    assert dense_rate > 0.5  # the reference itself must solve the task


def test_history_records_every_phase():
    _, _, sol, _ = tiny_solutions("pendulum")
    assert len(sol.history) == sol.iterations
    for rec in sol.history:
        assert set(rec.evaluations) >= {"policy", "value", "advantage"}
        assert rec.evaluations["value"] > 0 and rec.evaluations["advantage"] > 0
        assert rec.evaluations["policy"] > 0
        assert rec.ranks_v[0] == rec.ranks_v[-1] == 1
        phases = sum(rec.seconds[p] for p in ("policy", "value", "advantage"))
        assert rec.total_seconds >= 0.99 * phases
    assert sol.history[0].delta == float("inf")
    assert sol.history[-1].delta <= sol.config.delta_max


def small_pendulum(**kw):
    return pendulum.make_problem("tiny", n_theta=12, n_omega=11, n_torque=5, **kw)


SMALL = SolverConfig(
    value=dict(eps=1e-4, max_rank=12), advantage=dict(eps=1e-4, max_rank=12), n_v=2,
    max_iterations=3, delta_max=0.0,
)


def test_stops_at_max_iterations_and_on_callback():
    prob = small_pendulum()
    sol = solve(prob, SMALL)
    assert sol.stop_reason is SolveStop.MAX_ITERATIONS and sol.iterations == 3
    seen = []
    sol = solve(prob, SMALL, callback=lambda r: seen.append(r.iteration) or r.iteration == 2)
    assert sol.stop_reason is SolveStop.CALLBACK and sol.iterations == 2 and seen == [1, 2]


def test_variable_order_changes_ranks_not_values():
    prob = small_pendulum()
    a = solve(prob, SMALL)
    b = solve(prob.with_order(state_order=(1, 0)), SMALL)
    va, vb = a.values_on_grid(), b.values_on_grid()
    assert b.V.grid.names == ("omega", "theta")
    assert float((va - vb).norm() / va.norm()) < 1e-3
    # The policy takes and returns natural-order states and actions either way.
    g = torch.Generator().manual_seed(1)
    s = torch.stack([torch.rand(50, generator=g) * 6 - 3, torch.rand(50, generator=g) * 8 - 4], 1)
    s = s.double()
    u = (torch.rand(50, 1, generator=g, dtype=torch.float64) * 2 - 1) * 5
    qa, qb = Policy(a).advantage(s, u), Policy(b).advantage(s, u)
    assert float((qa - qb).norm() / qa.norm()) < 1e-2
    assert torch.allclose(a.value(s), b.value(s), rtol=1e-2, atol=1e-2)


def test_reward_scaling_dt_scales_value():
    prob = small_pendulum()
    a = solve(prob, SMALL)
    b = solve(prob, SMALL.replace(reward_scaling="dt"))
    va, vb = a.values_on_grid(), b.values_on_grid()
    assert float((vb - prob.dt * va).norm() / vb.norm()) < 1e-3


def test_nan_reward_during_solve_is_named():
    base = small_pendulum()

    def reward(s, a):
        r = base.reward(s, a)
        return torch.where((s[:, 1] > 7.0) & (a[:, 0] > 4.0), torch.nan, r)

    prob = Problem("nan_pendulum", base.state_grid, base.action_grid, base.step, reward,
                   base.gamma, base.dt, base.project, validate=False)
    with pytest.raises(NonFiniteError, match="reward is nan"):
        solve(prob, SMALL)


def test_bad_arguments():
    prob = small_pendulum()
    with pytest.raises(TypeError, match="config"):
        solve(prob, {"eps_v": 1e-3})
    with pytest.raises(TypeError, match="problem"):
        solve("pendulum", SMALL)
    with pytest.raises(ValueError, match="initial_v"):
        solve(prob, SMALL, initial_v=tiny_solutions("hybrid_toy")[2].V)
    with pytest.raises(ValueError, match="alpha"):
        SolverConfig(alpha=0.0)
    with pytest.raises(ValueError, match="reward_scaling"):
        SolverConfig(reward_scaling="dx")


def test_alpha_blending_converges_to_same_value():
    prob = small_pendulum()
    cfg = SMALL.replace(max_iterations=40, delta_max=1e-6)
    a = solve(prob, cfg)
    b = solve(prob, cfg.replace(alpha=0.7))
    va, vb = a.values_on_grid(), b.values_on_grid()
    assert float((va - vb).norm() / va.norm()) < 1e-2


def test_float32_run_matches_float64():
    prob = small_pendulum()
    a = solve(prob, SMALL)
    b = solve(prob, SMALL.replace(dtype=torch.float32))
    assert b.V.dtype == torch.float32 and b.A.dtype == torch.float32
    va, vb = a.values_on_grid(), b.values_on_grid().double()
    assert float((va - vb).norm() / va.norm()) < 1e-3


def test_initial_tts_restart_near_the_fixed_point():
    """Started from a converged (V, A), one iteration barely changes V."""
    prob = small_pendulum()
    cfg = SMALL.replace(max_iterations=40, delta_max=1e-5)
    done = solve(prob, cfg)
    again = solve(prob, cfg.replace(max_iterations=1), initial_v=done.V, initial_a=done.A)
    assert again.history[0].delta < 1e-3
    with pytest.raises(ValueError, match="initial_a"):
        solve(prob, cfg, initial_a=done.V)


def test_warns_when_a_rank_cap_keeps_the_cross_inaccurate():
    import warnings

    from ttdp.dp import CrossAccuracyWarning

    prob = small_pendulum()
    with warnings.catch_warnings():
        warnings.simplefilter("error", CrossAccuracyWarning)
        solve(prob, SMALL)  # full-rank caps on a 12 x 11 grid: accurate, no warning
    capped = SMALL.replace(value=dict(max_rank=1), advantage=dict(max_rank=1))
    with pytest.warns(CrossAccuracyWarning) as got:
        sol = solve(prob, capped)
    msgs = [str(w.message) for w in got if w.category is CrossAccuracyWarning]
    assert 1 <= len(msgs) <= 2  # at most once per phase
    assert all("rank cap binds" in m and ".max_rank" in m and "stop reason max_rank" in m
               for m in msgs)
    errs = [(r.cross_error_v, r.cross_error_a) for r in sol.history]
    assert any(max(e) > 10 * 1e-4 for e in errs)


def test_skipped_value_update_does_not_read_as_convergence():
    # With a loose eps_v the value cross finds its warm start within eps of the Bellman target
    # and returns it unchanged, so ||V^k - V^{k-1}|| is exactly 0: delta must then be the change
    # the cross measured, and the run must not stop as converged on a 0.
    prob = small_pendulum()
    cfg = SolverConfig(
        value=dict(eps=0.2, max_rank=8, max_sweeps=2),
        advantage=dict(eps=1e-2, max_rank=8, max_sweeps=2), n_v=1, delta_max=1e-9, max_iterations=6,
    )
    sol = solve(prob, cfg)
    deltas = [r.delta for r in sol.history[1:]]
    skipped = [r for r in sol.history[1:] if r.sweeps_v == 0]
    assert skipped, "the set-up must produce a skipped value update"
    assert all(d > 0.0 for d in deltas), deltas
    assert sol.stop_reason is SolveStop.MAX_ITERATIONS


def test_slice_test_setting_reaches_the_crosses(monkeypatch):
    # Each part's slice_factor reaches its crosses; without the slice test the value still
    # matches the run with it (the pendulum has no thin slice the global test could miss).
    import ttdp.tt.warm as warm_mod

    seen = []
    real = warm_mod.cross

    def spy(fn, grid, config, **kw):
        seen.append(config.slice_factor)
        return real(fn, grid, config, **kw)

    monkeypatch.setattr(warm_mod, "cross", spy)
    prob = small_pendulum()
    cfg = SMALL.replace(max_iterations=8)
    a = solve(prob, cfg)
    assert set(seen) == {4.0}
    seen.clear()
    b = solve(prob, cfg.replace(value={"slice_factor": None}, advantage={"slice_factor": None}))
    assert seen and set(seen) == {None}
    va, vb = a.values_on_grid(), b.values_on_grid()
    assert float((va - vb).norm() / va.norm()) < 1e-2
    with pytest.raises(ValueError, match="slice_factor"):
        SolverConfig(value={"slice_factor": -1.0})
    # the flat name of the files written while it was a solver field reads into both parts
    flat = SolverConfig.from_dict({"slice_factor": None})
    assert flat.value.slice_factor is None and flat.advantage.slice_factor is None


def test_lookahead_over_all_actions_is_the_bellman_optimality_backup():
    """With every action a candidate, one iteration gives V^1 = max_a R + gamma V^0(f(s, a))
    whatever A^0 says; without lookahead a wrong A^0 gives a different V^1."""
    from ttdp.optim import TTGOConfig
    from ttdp.systems import point_mass
    from ttdp.tt import eval_points, rand

    prob = point_mass.make_problem("tiny")
    _, _, done, _ = tiny_solutions("point_mass")
    v0 = done.V
    a0 = rand(prob.tt_joint_grid, 3, generator=torch.Generator().manual_seed(5),
              grid=prob.tt_joint_grid)  # an advantage that knows nothing
    n_act = math.prod(prob.action_grid.shape)
    cfg = done.config.replace(
        max_iterations=1, n_v=1, value={"eps": 1e-6, "max_rank": 64},
        ttgo=TTGOConfig(k=n_act, tail=1),
    )
    # Reference on every state node: brute force over every action node (no TT search).
    gs, ga = prob.state_grid, prob.action_grid
    s = gs.values(torch.cartesian_prod(*[torch.arange(n) for n in gs.shape]))
    a = ga.values(torch.cartesian_prod(*[torch.arange(n) for n in ga.shape]))
    ss, aa = s.repeat_interleave(a.shape[0], 0), a.repeat(s.shape[0], 1)
    base, s1 = prob.backup_terms(ss, aa, cfg.reward_scaling.factor(prob.dt))
    q = base + prob.gamma * eval_points(v0, prob.states_to_tt(s1), out_of_range="clamp")
    ref = q.reshape(s.shape[0], a.shape[0]).amax(dim=1).reshape(gs.shape)

    def rel(sol):
        return float((sol.values_on_grid() - ref).norm() / ref.norm())

    look = solve(prob, cfg.replace(lookahead=n_act), initial_v=v0, initial_a=a0)
    plain = solve(prob, cfg, initial_v=v0, initial_a=a0)
    assert rel(look) < 1e-4, rel(look)
    assert rel(plain) > 1e-2, rel(plain)
    with pytest.raises(ValueError, match="lookahead"):
        SolverConfig(lookahead=0)


def test_value_smoothing_filters_the_value_cross_result():
    """The first iteration (V^0 = 0, A^0 = R in both runs): the value cross sees the same
    target, so the smoothed run's V^1 is the plain run's V^1 with the three-point filter
    applied along the named axis (written out here with shifts of the dense values)."""
    from ttdp.systems import point_mass

    prob = point_mass.make_problem("tiny")
    _, _, done, _ = tiny_solutions("point_mass")
    cfg = done.config.replace(max_iterations=1, n_v=1)
    plain = solve(prob, cfg)
    smoothed = solve(prob, cfg.replace(value_smoothing=("y",)))
    v = plain.values_on_grid()
    ref = v.clone()
    ref[:, 1:-1] = 0.5 * v[:, 1:-1] + 0.25 * (v[:, :-2] + v[:, 2:])
    torch.testing.assert_close(smoothed.values_on_grid(), ref, rtol=1e-10, atol=1e-12)
    assert not torch.allclose(ref, v)
    assert smoothed.config.value_smoothing == ("y",)
    with pytest.raises(ValueError, match="'z' is not a state axis"):
        solve(prob, cfg.replace(value_smoothing=("z",)))
    from ttdp.systems.pusher_slider.presets import get_train_preset

    tiny = get_train_preset("tiny")
    with pytest.raises(ValueError, match="'face' must be continuous"):
        solve(tiny.problem(), tiny.solver.replace(value_smoothing=("face",)))
    twice = solve(prob, cfg.replace(value_smoothing=("y", "y")))
    ref2 = ref.clone()
    ref2[:, 1:-1] = 0.5 * ref[:, 1:-1] + 0.25 * (ref[:, :-2] + ref[:, 2:])
    torch.testing.assert_close(twice.values_on_grid(), ref2, rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="value_smoothing"):
        SolverConfig(value_smoothing="y")


def test_stop_on_inaccurate_keeps_the_iterate_before_a_failed_cross():
    """An advantage cross held at rank 2 cannot reach eps 1e-6: with stop_on_inaccurate the
    solve stops before accepting that iteration and returns the previous iterate (here the
    initial V^0 = 0 and A^0 = the reward's cross); without it, it warns and goes on."""
    from ttdp.dp import SolveStop
    from ttdp.dp.solver import CrossAccuracyWarning
    from ttdp.systems import point_mass
    from ttdp.tt.ops import full

    prob = point_mass.make_problem("tiny")
    _, _, done, _ = tiny_solutions("point_mass")
    cfg = done.config.replace(max_iterations=3, advantage={"eps": 1e-6, "max_rank": 2})
    with pytest.warns(CrossAccuracyWarning, match="stopping with iteration 0"):
        guarded = solve(prob, cfg.replace(stop_on_inaccurate=2.0))
    assert guarded.stop_reason == SolveStop.INACCURATE
    assert guarded.iterations == 0 and guarded.history == []
    assert float(full(guarded.V).abs().max()) == 0.0
    a0 = solve(prob, cfg.replace(max_iterations=0)).A
    torch.testing.assert_close(full(guarded.A), full(a0))
    with pytest.warns(CrossAccuracyWarning):
        plain = solve(prob, cfg)
    assert plain.iterations == 3 and plain.stop_reason == SolveStop.MAX_ITERATIONS
    for bad in (True, 0.5, float("nan")):
        with pytest.raises(ValueError, match="stop_on_inaccurate"):
            SolverConfig(stop_on_inaccurate=bad)
