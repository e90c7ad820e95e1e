"""Test-wide settings: one torch thread (the suite is many small kernels; intra-op threads only add
synchronisation overhead on a 2-core CI machine)."""

import torch

torch.set_num_threads(1)
