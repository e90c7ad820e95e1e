"""Run the ttdp.optim tests single-threaded.

These tests make many small torch calls. On the shared 2-core machine, with other jobs
running, two OpenMP threads per op wait on each other and the same tests ran up to 100x
slower (measured: one argmax of 60 states, 72 ms with 2 threads vs 1 ms with 1).
"""

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
