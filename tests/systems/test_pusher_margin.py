"""The band inside the domain edge that the pushing policy's admissible actions keep clear of
(``ttdp.systems.pusher_slider.task.clear_of_edge``)."""

import pytest
import torch

import ttdp.systems.pusher_slider as ps
from ttdp.systems.pusher_slider.initial_states import sample_initial_states
from ttdp.systems.pusher_slider.task import DOMAIN_MARGIN, clear_of_edge, exits, make_problem

F64 = torch.float64
XT = ps.PAPER.x_touch


def _s(*rows):
    return torch.tensor(rows, dtype=F64)


def test_band_rule_by_hand():
    p, m = ps.PAPER, 0.02
    s = _s([0.0, 0.0, 0, XT, 0, 0], [0.47, 0.0, 0, XT, 0, 0], [0.49, 0.0, 0, XT, 0, 0],
           [0.49, 0.0, 0, XT, 0, 0], [0.49, 0.3, 0, XT, 0, 0], [0.49, -0.49, 0, XT, 0, 0],
           [0.499, 0.0, 0, XT, 0, 0])
    nxt = _s([0.0025, 0.0, 0, XT, 0, 0],  # deep inside: allowed
             [0.4825, 0.0, 0, XT, 0, 0],  # steps into the band: refused
             [0.4875, 0.0, 0, XT, 0, 0],  # in the band, moves inward: allowed
             [0.49, 0.0, 0, XT, 0, 0],  # in the band, stays: allowed
             [0.4925, 0.3, 0, XT, 0, 0],  # in the band, deeper: refused
             [0.4875, -0.4925, 0, XT, 0, 0],  # inward on x, deeper on y: refused
             [0.5005, 0.0, 0, XT, 0, 0])  # leaves the domain: refused
    want = [True, False, True, True, False, False, False]
    assert clear_of_edge(s, nxt, p, m).tolist() == want
    # no band: exactly the domain test
    assert clear_of_edge(s, nxt, p, 0.0).tolist() == (~exits(nxt, p)).tolist()


def test_band_rule_against_a_reference_on_random_steps():
    g = torch.Generator().manual_seed(3)
    p, m = ps.PAPER, 0.02
    s = (torch.rand(4000, 2, generator=g, dtype=F64) - 0.5) * 1.0
    nxt = s + (torch.rand(4000, 2, generator=g, dtype=F64) - 0.5) * 0.02
    pad = torch.zeros(4000, 4, dtype=F64)
    got = clear_of_edge(torch.cat([s, pad], 1), torch.cat([nxt, pad], 1), p, m)
    # reference, per row in plain Python: distance below the band edge on each axis
    ref = []
    for a, b in zip(s.tolist(), nxt.tolist(), strict=True):
        d0 = [max(0.0, abs(v) - (0.5 - m)) for v in a]
        d1 = [max(0.0, abs(v) - (0.5 - m)) for v in b]
        inside = all(abs(v) <= 0.5 for v in b)
        ref.append(inside and (max(d1) == 0.0 or all(x <= y for x, y in zip(d1, d0, strict=True))))
    assert got.tolist() == ref
    assert 0 < sum(ref) < len(ref)


def test_problem_admissible_keeps_the_band_and_never_traps_a_start():
    prob = make_problem(ps.TINY_GRID, ps.PAPER)
    assert prob.keep.keywords["margin"] == DOMAIN_MARGIN > 0
    plain = make_problem(ps.TINY_GRID, ps.PAPER, margin=0.0)
    # the band changes no value function: same fingerprint, so old runs still load
    assert prob.fingerprint == plain.fingerprint
    s = _s([0.479, 0.0, 0.0, XT, 0.0, 0.0], [0.499, 0.2, 0.0, XT, 0.0, 0.0])
    push = _s([0.1, 0.0, 0.0], [0.1, 0.0, 0.0])  # face 0 pushes along +x by 2.5 mm
    assert plain.admissible(s, push).tolist() == [True, False]
    assert prob.admissible(s, push).tolist() == [False, False]
    # every start has an admissible action: a pusher moving away leaves the block in place
    g = torch.Generator().manual_seed(0)
    x = sample_initial_states(500, "full", generator=g)
    back = torch.zeros(500, 3, dtype=F64)
    back[:, 0], back[:, 2] = -0.05, x[:, 5]
    assert bool(prob.admissible(x, back).all())
    # another TT order keeps the band
    assert prob.with_order((1, 0, 2, 3, 4, 5)).admissible(s, push).tolist() == [False, False]


@pytest.mark.parametrize("bad", [-0.01, 0.5, float("nan"), True, "1"])
def test_bad_margin_is_refused(bad):
    with pytest.raises(ValueError, match="margin"):
        make_problem(ps.TINY_GRID, ps.PAPER, margin=bad)
