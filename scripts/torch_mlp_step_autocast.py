"""The training step of ../shared/reference/torch_mlp_step.py under PyTorch's CPU autocast to
bfloat16: the mixed-precision reference that `modskill bench --torch PYTHON` sets beside
modskill's bf16 products.

Also times the [4096, 256] x [256, 256] product alone in f32 and bf16, to set PyTorch's own
kernels (oneDNN / MKL) beside modskill's.

Same network (45 -> 256 -> 256 -> 128 -> 12, ELU), MSE loss, backward, one Adam step (lr 1e-3),
2 threads, median over 25 steps after 5 warm-up steps; the forward pass and the loss run inside
torch.autocast("cpu", dtype=torch.bfloat16), which computes the linear layers in bf16 and keeps
the weights and Adam in f32.

Run:  .venv-torch/bin/python scripts/torch_mlp_step_autocast.py 4096
"""
import os
import statistics
import sys
import time

import torch
import torch.nn as nn

FWD_FLOPS = 2 * (45 * 256 + 256 * 256 + 256 * 128 + 128 * 12)
WARMUP, STEPS = 5, 25
torch.set_num_threads(int(os.environ.get("THREADS", "2")))
torch.manual_seed(0)


def timed(fn, n):
    out = []
    for i in range(WARMUP + n):
        t = time.perf_counter()
        fn()
        if i >= WARMUP:
            out.append((time.perf_counter() - t) * 1e3)
    return statistics.median(out)


print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, activation ELU, autocast bfloat16")
for b in [int(a) for a in sys.argv[1:]] or [4096]:
    model = nn.Sequential(nn.Linear(45, 256), nn.ELU(), nn.Linear(256, 256), nn.ELU(),
                          nn.Linear(256, 128), nn.ELU(), nn.Linear(128, 12))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    x, y = torch.rand(b, 45) * 2 - 1, torch.rand(b, 12) * 2 - 1

    def train_step():
        opt.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            loss = nn.functional.mse_loss(model(x).float(), y)
        loss.backward()
        opt.step()
        loss.item()

    ms = timed(train_step, STEPS)
    print(f"train B={b:6d}  {ms:8.3f} ms  {3 * FWD_FLOPS * b / (ms * 1e-3) / 1e9:6.1f} GFLOP/s")

# The largest product alone, in each precision (oneDNN / MKL's kernels), beside modskill's matmul column.
a, w = torch.randn(4096, 256), torch.randn(256, 256)
for dtype in (torch.float32, torch.bfloat16):
    x, y = a.to(dtype), w.to(dtype)
    ms = timed(lambda: x @ y, STEPS)
    print(f"matmul 4096x256x256 {str(dtype):15s} {ms:8.3f} ms  {2 * 4096 * 256 * 256 / (ms * 1e-3) / 1e9:6.1f} GFLOP/s")
