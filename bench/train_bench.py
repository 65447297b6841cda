"""Benchmarks: python -m bench.train_bench [--hidden 1024 512] [--repeats 20] [--train-iterations 5]

Prints, per hidden size, the numpy engine's latency to predict 25 and 100 frames from 50
(batch 1), the PyTorch CPU latency of the same weights in the same run, their ratio, and the
training iterations/s at the paper's batch size (128). Timings interleave the two engines and
report medians, because the machine is shared and noisy: compare ratios, not seconds.
"""
import argparse
import os
import statistics
import tempfile
import time

import numpy as np
import torch

from model.export import export
from model.losses import qt_l1_sign
from model.network import PVRED
from pvred_blender.core import skeletons
from pvred_blender.core.engine import Engine


def median_seconds(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def bench_inference(hidden, repeats, tmp):
    torch.manual_seed(0)
    D = len(skeletons.H36M.pose_columns)
    net = PVRED(D, hidden).eval()
    path = os.path.join(tmp, f"bench{hidden}.npz")
    export(net, path, skeletons.H36M, True, 50, 25, {"command": "bench"}, {"errors": {}})
    eng = Engine(path)
    obs = np.random.default_rng(0).normal(scale=0.3, size=(50, D)).astype(np.float32)
    obs_t = torch.from_numpy(obs[None])
    rows = []
    for n in (25, 100):
        def run_torch(n_future=n):  # bound now: each timing predicts this loop's n frames
            with torch.no_grad():
                net(obs_t, n_future)

        def run_numpy(n_future=n):
            return eng.predict(obs, n_future)
        run_torch(), run_numpy()  # warm up
        t_np, t_pt = [], []
        for _ in range(repeats):  # interleaved, so both see the same machine load
            t_np.append(median_seconds(run_numpy, 1))
            t_pt.append(median_seconds(run_torch, 1))
        a, b = statistics.median(t_np), statistics.median(t_pt)
        rows.append((hidden, n, a * 1e3, b * 1e3, a / b))
    return rows


class IndexedEncoder(PVRED):
    """The first version's encoder loop (projected[:, t]), for the before/after comparison."""

    @staticmethod
    def _encoder_steps(projected):
        return [projected[:, t] for t in range(projected.shape[1])]


def bench_training(hidden, iterations, cls=PVRED):
    torch.manual_seed(0)
    D = len(skeletons.H36M.pose_columns)
    net = cls(D, hidden).train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    batch = torch.randn(128, 75, D) * 0.3

    def step():
        loss = qt_l1_sign(net(batch[:, :50], 25), batch[:, 50:])
        opt.zero_grad()
        loss.backward()
        opt.step()
    step()
    sec = median_seconds(step, iterations)
    return 1.0 / sec, sec


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m bench.train_bench")
    p.add_argument("--hidden", type=int, nargs="+", default=[1024, 512])
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--train-iterations", type=int, default=5)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    p.add_argument("--before", action="store_true", help="also time the first version's encoder loop")
    a = p.parse_args(argv)
    if a.threads:
        torch.set_num_threads(a.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; numpy {np.__version__}")
    print(f"{'hidden':>6} {'frames':>6} {'numpy ms':>9} {'torch ms':>9} {'numpy/torch':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        for h in a.hidden:
            for hidden, n, t_np, t_pt, ratio in bench_inference(h, a.repeats, tmp):
                print(f"{hidden:>6} {n:>6} {t_np:9.2f} {t_pt:9.2f} {ratio:11.2f}")
    print("\ntraining, batch 128, 50 observed + 25 predicted, QT loss, Adam")
    print(f"{'hidden':>6} {'it/s':>7} {'s/it':>7}")
    for h in a.hidden:
        ips, sec = bench_training(h, a.train_iterations)
        line = f"{h:>6} {ips:7.2f} {sec:7.2f}"
        if a.before:
            ips0, sec0 = bench_training(h, a.train_iterations, IndexedEncoder)
            line += f"   before (indexed encoder loop): {ips0:.2f} it/s, {sec0:.2f} s/it, speed-up {sec0 / sec:.2f}x"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
