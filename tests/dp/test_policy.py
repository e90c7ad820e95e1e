"""Policy: argmax of the advantage TT for single states and batches; dtype/device follow the
inputs; loading from a solution file; agreement with brute force over the action grid."""

from __future__ import annotations

import pytest
import torch
from dp_helpers import tiny_solutions

from ttdp.dp import Policy
from ttdp.tt import Grid


def all_actions(grid: Grid) -> torch.Tensor:
    idx = torch.cartesian_prod(*[torch.arange(n) for n in grid.shape]).reshape(-1, grid.d)
    return grid.values(idx)


@pytest.mark.parametrize("name", ["pendulum", "hybrid_toy"])
def test_policy_is_near_brute_force_argmax(name):
    """At random states, A(s, pi(s)) is within 1e-6 (relative to the spread of A(s, .)) of
    the best A(s, a) over every action node."""
    prob, _, sol, _ = tiny_solutions(name)
    pol = Policy(sol)
    g = torch.Generator().manual_seed(0)
    lo = torch.tensor([a.lo for a in prob.state_grid.axes], dtype=torch.float64)
    hi = torch.tensor([a.hi for a in prob.state_grid.axes], dtype=torch.float64)
    s = lo + (hi - lo) * torch.rand(64, prob.n_state, generator=g, dtype=torch.float64)
    act = pol.act(s)
    acts = all_actions(prob.action_grid)
    n, k = s.shape[0], acts.shape[0]
    q = pol.advantage(s.repeat_interleave(k, 0), acts.repeat(n, 1)).view(n, k)
    got = pol.advantage(s, act)
    spread = (q.max(1).values - q.min(1).values).clamp(min=1e-12)
    assert bool(((q.max(1).values - got) / spread <= 1e-6).all())


def test_single_state_and_batch_agree():
    _, _, sol, _ = tiny_solutions("hybrid_toy")
    pol = Policy(sol)
    s = torch.tensor([[0.3, -0.7], [-0.9, 0.2], [0.0, 0.0]], dtype=torch.float64)
    batch = pol.act(s)
    assert batch.shape == (3, 2)
    for i in range(3):
        one = pol.act(s[i])
        assert one.shape == (2,) and torch.equal(one, batch[i])
    assert set(batch[:, 0].tolist()) <= {0.0, 1.0, 2.0, 3.0}


def test_dtype_follows_input_and_file_round_trip(tmp_path):
    _, _, sol, _ = tiny_solutions("pendulum")
    sol.save(tmp_path / "p.ttdp")
    pol = Policy.load(tmp_path / "p.ttdp")
    s = torch.tensor([[3.0, 0.5], [0.1, -1.0]], dtype=torch.float64)
    a64 = pol.act(s)
    a32 = pol.act(s.float())
    assert a32.dtype == torch.float32 and a64.dtype == torch.float64
    u_max = sol.action_grid.axes[0].hi
    assert torch.allclose(a32.double(), a64, atol=1e-4 * u_max)
    assert torch.equal(a64, Policy(sol).act(s))


def test_bad_states():
    _, _, sol, _ = tiny_solutions("pendulum")
    pol = Policy(sol)
    with pytest.raises(ValueError, match="states"):
        pol.act(torch.zeros(4, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="non-finite"):
        pol.act(torch.tensor([[float("nan"), 0.0]], dtype=torch.float64))
    with pytest.raises(TypeError, match="solution"):
        Policy("file.ttdp")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_device_follows_input():
    _, _, sol, _ = tiny_solutions("pendulum")
    s = torch.tensor([[3.0, 0.5]], dtype=torch.float64, device="cuda")
    assert Policy(sol).act(s).device.type == "cuda"


def test_admissible_restricts_the_policy_to_the_best_allowed_action():
    # A constraint that forbids every action node whose first coordinate is above the middle
    # of its axis (a stand-in for "the step leaves the domain"): where TTGO's choice breaks it,
    # the policy must return the best allowed node, as a brute-force search finds it.
    prob, _, sol, _ = tiny_solutions("hybrid_toy")
    ax = prob.action_grid.axes[0]
    mid = 0.5 * (ax.lo + ax.hi)
    calls = []

    def admissible(states, actions):
        calls.append(states.shape[0])
        return actions[:, 0] <= mid

    free, pol = Policy(sol), Policy(sol, admissible=admissible, max_batch=500)
    g = torch.Generator().manual_seed(1)
    lo = torch.tensor([a.lo for a in prob.state_grid.axes], dtype=torch.float64)
    hi = torch.tensor([a.hi for a in prob.state_grid.axes], dtype=torch.float64)
    s = lo + (hi - lo) * torch.rand(200, prob.n_state, generator=g, dtype=torch.float64)
    got, unconstrained = pol.act(s), free.act(s)
    assert bool((got[:, 0] <= mid).all())
    fine = unconstrained[:, 0] <= mid
    assert bool(fine.any()) and bool((~fine).any())  # both cases are exercised
    torch.testing.assert_close(got[fine], unconstrained[fine])
    acts = all_actions(prob.action_grid)
    n, k = int((~fine).sum()), acts.shape[0]
    q = free.advantage(s[~fine].repeat_interleave(k, 0), acts.repeat(n, 1)).view(n, k)
    q[:, acts[:, 0] > mid] = -float("inf")
    torch.testing.assert_close(got[~fine], acts[q.argmax(1)])


def test_admissible_must_be_callable():
    _, _, sol, _ = tiny_solutions("hybrid_toy")
    with pytest.raises(TypeError, match="admissible"):
        Policy(sol, admissible=3)


def test_constraint_enforce_refuses_mismatched_shapes():
    from ttdp.dp.constraint import enforce

    def allow(s, a):
        return torch.ones(s.shape[0], dtype=torch.bool)

    acts, table = torch.zeros(3, 2), torch.zeros(5, 2)
    with pytest.raises(ValueError, match="'acts', 'table'"):
        enforce(allow, torch.zeros(3, 4), acts, lambda r: None, torch.zeros(5, 3))
    with pytest.raises(ValueError, match="'states'"):
        enforce(allow, torch.zeros(2, 4), acts, lambda r: None, table)


def test_constraint_enforce_chunks_give_the_same_actions():
    # Chunked by max_pairs or all at once, and with fewer candidates than nodes admissible
    # (the fallback over every node): the same best admissible node per row.
    from ttdp.dp.constraint import CANDIDATES, enforce

    g = torch.Generator().manual_seed(3)
    p = 2 * CANDIDATES + 7
    table = torch.rand(p, 2, generator=g)
    vals = torch.rand(40, p, generator=g)
    states = torch.rand(40, 1, generator=g)

    def admissible(s, a):  # rows with s < 0.3 allow only the worst-scoring half of the nodes
        return (a[:, 0] < 0.5) | (s[:, 0] >= 0.3)

    acts = table[vals.argmax(1)]
    a1 = enforce(admissible, states, acts, lambda r: vals[r], table)
    a2 = enforce(admissible, states, acts, lambda r: vals[r], table, max_pairs=3 * p)
    torch.testing.assert_close(a1, a2)
    want = vals.masked_fill(~admissible(states.repeat_interleave(p, 0), table.repeat(40, 1))
                            .view(40, p), -float("inf")).argmax(1)
    torch.testing.assert_close(a1, table[want])
