#!/usr/bin/env python3
"""The predictor's per-sample update in numpy, timed beside the Rust one in the same run.

The formulas are `GoalPredictor::observe`'s (shared/core/src/predict.rs) on a reach already under
way: the hand-to-goal distances, the time spent away from each goal, the log-posterior
`log_prior - beta * (path + |p - g| - |p0 - g| + kappa * away)`, and its normalisation
(exp of the log-posterior less its maximum, over the sum). The goals and the hand path are drawn
the same way as the divan bench's (uniform in the same boxes), with numpy's generator.

Run from the repository's root, with a Python that has numpy:

    python3 -m venv /tmp/np && /tmp/np/bin/pip install numpy
    /tmp/np/bin/python shared/core/benches/numpy_predictor.py

It runs `cargo bench -p hrc-core --bench core -- predictor_update baseline_` first (unless
--numpy-only), then times numpy, and prints one markdown table: median per update, both sides,
and the ratio. The two are timed within a minute of each other on the same machine.
"""
import argparse
import re
import subprocess
import sys
import timeit

import numpy as np

SIZES = [4, 64, 1024]
BETA, KAPPA, AT_GOAL, MAX_GAP = 25.0, 1.0, 0.05, 0.1


class Predictor:
    def __init__(self, n, rng):
        self.g = np.column_stack(
            [rng.uniform(0.4, 0.8, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.35, -0.25, n)]
        )
        self.log_prior = np.full(n, -np.log(n))
        p0 = np.array([1.0, 0.0, -0.25])
        self.start = np.linalg.norm(self.g - p0, axis=1)
        self.away = np.zeros(n)
        self.path = 0.0
        self.last = p0
        self.t = 0.0

    def observe(self, t, p):
        self.path += np.linalg.norm(p - self.last)
        dt = min(t - self.t, MAX_GAP)
        d = np.sqrt(((self.g - p) ** 2).sum(axis=1))
        self.away += np.where(d > AT_GOAL, dt, 0.0)
        lp = self.log_prior - BETA * (self.path + d - self.start + KAPPA * self.away)
        e = np.exp(lp - lp.max())
        self.last, self.t = p, t
        return e / e.sum()


def numpy_us(n, rng):
    pred = Predictor(n, rng)
    k = np.arange(256)
    path = np.column_stack([1.0 - 0.0015 * k, 0.001 * k, np.full(256, -0.25)])
    path += rng.normal(0.0, 0.004, path.shape)
    state = {"k": 0}

    def step():
        state["k"] += 1
        i = state["k"]
        pred.observe(i / 30.0, path[i % 256])

    number = 2000
    runs = timeit.repeat(step, number=number, repeat=7)
    return sorted(runs)[len(runs) // 2] / number * 1e6


UNITS = {"ns": 1e-3, "µs": 1.0, "ms": 1e3, "s": 1e6}


def rust_us():
    """Median µs per call of each bench `name/n` that divan printed."""
    out = subprocess.run(
        ["cargo", "bench", "-q", "-p", "hrc-core", "--bench", "core", "--",
         "predictor_update", "baseline_"],
        check=True, capture_output=True, text=True,
    ).stdout
    medians, group = {}, None
    for line in out.splitlines():
        m = re.match(r"^[├╰]─ (\w+)", line)
        if m:
            group = m.group(1)
            continue
        m = re.match(r"^[│ ]\s+[├╰]─ (\d+)\s+(.*)$", line)
        if m and group:
            cells = [c.strip() for c in m.group(2).split("│")]
            value, unit = cells[2].split()
            medians[(group, int(m.group(1)))] = float(value) * UNITS[unit]
    return medians


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--numpy-only", action="store_true", help="time numpy alone")
    args = ap.parse_args()
    rust = {} if args.numpy_only else rust_us()
    rng = np.random.default_rng(7)
    print(f"numpy {np.__version__}, Python {sys.version.split()[0]}")
    print()
    print("| goals | Rust predictor | vectorised distance+exp baseline | Rust / baseline | numpy | numpy / Rust |")
    print("|---|---|---|---|---|---|")
    for n in SIZES:
        npy = numpy_us(n, rng)
        r = rust.get(("predictor_update", n))
        b = rust.get(("baseline_vectorised_distances_and_exp", n))
        fmt = lambda v: "—" if v is None else (f"{v * 1e3:.0f} ns" if v < 1 else f"{v:.2f} µs")
        ratio = lambda a, c: "—" if a is None or c is None else f"{a / c:.2f}×"
        print(f"| {n} | {fmt(r)} | {fmt(b)} | {ratio(r, b)} | {npy:.1f} µs | {ratio(npy, r)} |")


if __name__ == "__main__":
    main()
