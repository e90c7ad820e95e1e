"""The one-state path (ttdp/runtime/_single.py): its leading-axes table (on a discrete and a
continuous axis, on a periodic and a continuous one) and the plain first-axis lookup give the
actions of an independent dense reference; states on grid nodes (zero weights), tensor, NumPy
and list input of both dtypes, and refused input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from rt_helpers import PROJECTION, grids, project_torch, random_states, reference_actions, solution

from ttdp.runtime import PolicyRuntime
from ttdp.runtime import _single as single


def _runtime(monkeypatch, budget: int, seed: int = 5) -> tuple:
    monkeypatch.setattr(single, "LEFT_BUDGET", budget)
    sol = solution(seed=seed)
    return sol, PolicyRuntime.from_solution(sol, projection=PROJECTION)


@pytest.mark.parametrize("budget, n_left", [(0, 1), (2**23, 2)])
def test_leading_table_and_plain_lookup_match_the_reference(monkeypatch, budget, n_left):
    sol, rt = _runtime(monkeypatch, budget)
    sp = rt._single_path(torch.float64)
    assert sp.n_left == n_left
    x = random_states(1500, seed=21)
    ref = reference_actions(sol, x, project_torch)
    got = np.stack([rt.act(s.numpy()) for s in x])
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(rt.act(x).numpy(), ref)  # the batch path agrees


def test_states_on_grid_nodes(monkeypatch):
    """Zero interpolation weights on every axis (the table's corners coincide)."""
    sol, rt = _runtime(monkeypatch, 2**23, seed=6)
    sg, _ = grids()
    g = torch.Generator().manual_seed(3)
    cols = [torch.tensor(a.nodes, dtype=torch.float64)[torch.randint(a.n, (400,), generator=g)]
            for a in sg.axes]
    x = project_torch(torch.stack(cols, 1))
    ref = reference_actions(sol, x)
    got = np.stack([rt.act(s.numpy()) for s in x])
    np.testing.assert_array_equal(got, ref)


def test_input_forms_and_dtypes(monkeypatch):
    _, rt = _runtime(monkeypatch, 2**23)
    x = random_states(50, seed=4)
    want = rt.act(x).numpy()
    for i, s in enumerate(x):
        t = rt.act(s)
        assert isinstance(t, torch.Tensor) and t.dtype == torch.float64
        np.testing.assert_array_equal(t.numpy(), want[i])
        np.testing.assert_array_equal(rt.act(s.tolist()), want[i])
        f = rt.act(s.float())
        assert f.dtype == torch.float32
        assert rt.act(s.float().numpy()).dtype == np.float32
    with pytest.raises(ValueError, match="argument 'state'"):
        rt.act(x[0, :3].numpy())
    for bad in (float("nan"), float("inf")):
        s = x[0].clone()
        s[3] = bad
        with pytest.raises(ValueError, match="finite"):
            rt.act(s)
        with pytest.raises(ValueError, match="finite"):
            rt.act(s.numpy())
    s = x[0].clone()
    s[2] = 0.5  # the discrete axis: not one of its values
    with pytest.raises(ValueError, match="column 2"):
        rt.act(s.numpy())
    big = x[0].clone()
    big[0], big[3] = 1e308, 1e308  # finite, though their sum overflows
    np.testing.assert_array_equal(rt.act(big.numpy()), rt.act(big[None]).numpy()[0])
