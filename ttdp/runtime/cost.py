"""The cost model behind ``PolicyRuntime(method="auto")``: exact enumeration or TTGO.

Predicted seconds of one call on one CPU thread, from the TT's shape alone, with constants
fitted to ``benchmarks/bench_policy.py`` on the 2-core x86-64 machine of
``benchmarks/RESULTS.md`` (``## Policy runtime``, which prints the predictions beside the
measurements, for the ``quick`` policy and the paper-size one):

- exact, one state: ``T1 + B / BW`` with ``B`` the bytes the one-state path reads (the
  interpolated slices of the state cores and the action-side matrix or its factored form):
  memory-bound once the matrix leaves the cache (8 MB in float64 on the paper's grid);
- exact, a batch of ``N``: ``N * itemsize * MACs / RATE`` (GEMMs, plus slices read from memory
  on long axes);
- TTGO (:func:`ttdp.optim.argmax`, beam of ``k``): ``T_TTGO + k * MACs_a / RATE_TTGO`` for one
  state (its fixed cost is operator dispatch), ``N * (T_TTGO_STATE + k * MACs_a / RATE_GEMM)``
  for a batch, ``MACs_a`` the action-side products of one beam step.

- exact, one state, pruned (:mod:`ttdp.runtime._prune`): for the action side,
  ``T_PRUNE + B_b / BW_STREAM + (B_k + B_c) / BW_GATHER``, ``B_b`` the bytes of the
  block bounds, ``B_k`` those of the kept blocks' rows, ``B_c`` those of the ``C`` candidates'
  columns (counted on sample states; bounds and screening scores are float32), against
  ``B_a / BW_FULL`` for the full product (``B_a`` the bytes of the action-side matrix or its
  factored form; ``BW_FULL_L2`` when they fit :data:`L2_BYTES`), fitted to the one-state
  path's action side measured alone on the paper grid (ranks 20-102, smooth and random TTs,
  both dtypes, a new state per call); the one-state path prunes when that is predicted at
  most :data:`PRUNE_WIN` times the full product.

- exact, a batch, pruned (:meth:`ttdp.runtime._prune.Pruner.best_many`): per state
  ``G (2k + 1)`` multiply-adds of the block bounds plus :data:`GATHER_PER_MAC` times the
  elements it gathers (the top block's columns, the kept blocks' bound rows, the candidates'
  columns), against the ``r P`` multiply-adds of the full product; the batch path prunes when
  that is at most :data:`PRUNE_WIN` of it (:func:`batch_prune_wins`).

``auto`` takes exact enumeration when its action-side matrix fits (``r_s * P <=``
:data:`~ttdp.runtime.runtime.EXACT_LIMIT`) and it is predicted no slower than TTGO for one state,
the control loop's call; exactness is not traded for batch speed (TTGO was optimal on 85-99.8 %
of random states, see the benchmark). Imports nothing but the standard library.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["predict", "choose", "predict_pruned", "predict_full_action", "PRUNE_WIN",
           "batch_prune_wins", "batch_max_kept", "GATHER_PER_MAC"]

T1 = 20e-6  # s: fixed cost of the one-state path (validation, lookups, NumPy calls)
BW = 2.8e10  # bytes/s: streaming a matrix larger than L2 (measured GEMV, 8 MB float64)
RATE = 6e10  # itemsize x multiply-adds / s of the batch path, slice traffic included
T_TTGO = 1.0e-3  # s: fixed cost of one TTGO call
T_TTGO_STATE = 20e-6  # s: per state in a TTGO batch
RATE_TTGO_ONE, RATE_GEMM = 8e9, 4e10  # multiply-adds / s
T_PRUNE = 14e-6  # s: fixed cost of the pruned search (about 25 small NumPy calls)
# bytes/s: its contiguous reads, its gathered rows (the candidates' gathers included)
BW_STREAM, BW_GATHER = 3e10, 5.8e9
# bytes/s: the one-state path's full product (dense or factored), from memory / from L2
BW_FULL, BW_FULL_L2 = 1.8e10, 3.5e10
L2_BYTES = 2**20  # half the per-core L2 of the benchmark machine (the state side shares it)
# prune when predicted at most this share of the full product (the pruned search's time
# varies more from state to state)
PRUNE_WIN = 0.9
# the batch path's pruned search: one gathered element costs about this many multiply-adds of
# the full product's GEMM (fitted on the paper grid, float64 and float32: the paper preset's
# policy, 5 blocks kept, 3.8 ms against 13 ms per 1,000 states; a rank-102 one, 46 kept,
# 88 ms against 50 ms)
GATHER_PER_MAC = 40.0


def _action_macs(ranks: Sequence[int], shape: Sequence[int], ns: int) -> int:
    """Multiply-adds of one pass over the action cores (``r n r'`` each)."""
    return sum(ranks[j] * shape[j] * ranks[j + 1] for j in range(ns, len(shape)))


def predict(ranks: Sequence[int], shape: Sequence[int], ns: int, *, single_elements: int,
            batch_macs: int, itemsize: int = 8, beam: int = 10) -> dict[str, float]:
    """Predicted seconds per call.

    Args:
        ranks: TT ranks ``(1, r_1, ..., 1)``; shape: TT mode sizes (state axes, then actions).
        ns: number of state axes.
        single_elements: elements the one-state path reads per call.
        batch_macs: multiply-adds per state of the batch path.
        itemsize: 8 (float64) or 4 (float32).
        beam: TTGO's beam width ``k``.

    Returns:
        ``{"exact_1", "exact_1000", "ttgo_1", "ttgo_1000"}`` seconds.
    """
    a = beam * _action_macs(ranks, shape, ns)
    return {
        "exact_1": T1 + itemsize * single_elements / BW,
        "exact_1000": 1000 * itemsize * batch_macs / RATE,
        "ttgo_1": T_TTGO + a / RATE_TTGO_ONE,
        "ttgo_1000": 1000 * (T_TTGO_STATE + a / RATE_GEMM),
    }


def choose(pred: dict[str, float], matrix_elements: int, limit: int) -> tuple[str, str]:
    """``(method, reason)`` from :func:`predict`'s output and the action-side matrix size."""
    if matrix_elements > limit:
        return "ttgo", (f"the action-side matrix would hold {matrix_elements:,} elements "
                        f"(> {limit:,})")
    if pred["exact_1"] <= pred["ttgo_1"]:
        return "exact", (f"exact enumeration predicted {1e6 * pred['exact_1']:.0f} us per state "
                         f"vs TTGO {1e6 * pred['ttgo_1']:.0f} us")
    return "ttgo", (f"TTGO predicted {1e6 * pred['ttgo_1']:.0f} us per state vs exact "
                    f"{1e6 * pred['exact_1']:.0f} us")



def predict_pruned(n_blocks: int, block: int, k: int, r: int, kept_blocks: float,
                   candidates: float, itemsize: int) -> float:
    """Predicted seconds of the pruned action side of one state.

    Args:
        n_blocks, block: number of action blocks and actions per block.
        k, r: basis rank and state-vector length.
        kept_blocks, candidates: blocks kept and actions scored exactly (means).
        itemsize: 8 or 4, the call's dtype (bounds and screening scores are float32 in both;
            float64 re-scores only the near-best, not counted).
    """
    # the bound tables and the candidates' screening scores are float32 (Pruner.best)
    stream = 4 * n_blocks * (2 * k + 1) + 8 * k * r
    gather = 4 * kept_blocks * block * (k + 1) + 4 * r * (block + candidates)
    return T_PRUNE + stream / BW_STREAM + gather / BW_GATHER


def predict_full_action(elements: int, itemsize: int) -> float:
    """Predicted seconds of the one-state path's full action side reading ``elements``."""
    b = itemsize * elements
    return b / (BW_FULL_L2 if b <= L2_BYTES else BW_FULL)


def batch_prune_wins(n_blocks: int, block: int, k: int, r: int, kept_blocks: float,
                     candidates: float, n_actions: int) -> tuple[bool, str]:
    """Whether the batch path's pruned search is predicted faster than its full product, and
    why (counts per state: means on sample states, as :func:`predict_pruned`)."""
    gathered = block * r + kept_blocks * block * (k + 1) + candidates * r
    pruned = n_blocks * (2 * k + 1) + GATHER_PER_MAC * gathered
    full = r * n_actions
    why = (f"pruned batch predicted {pruned / full:.2f} of the full product "
           f"({kept_blocks:.1f} blocks kept, {candidates:.0f} candidates per state)")
    return pruned <= PRUNE_WIN * full, why


def batch_max_kept(block: int, k: int, r: int, n_actions: int, cand_per_block: float) -> int:
    """Most kept blocks for which one state's pruned search is predicted cheaper than its row
    of the full product (``cand_per_block``: candidates per kept block on the sample states);
    beyond it the batch path scores the state with the full product."""
    per_block = GATHER_PER_MAC * (block * (k + 1) + cand_per_block * r)
    return max(1, int((r * n_actions - GATHER_PER_MAC * block * r) // per_block))
