#!/usr/bin/env python3
"""Python overhead of TipTiltEnv.step against the C++ step, and VectorEnv throughput, beside hcipy's per-step time.

    PYTHONPATH=build/python python3 benchmarks/python_env_bench.py [--quick]

Times are CPU time of the one thread that runs everything (time.thread_time, CLOCK_THREAD_CPUTIME_ID), so that the
other jobs of a shared machine do not inflate them; each is the minimum over repeats of the mean over a batch. The
C++ step is TipTiltEnvironment::step timed in C++ in the same process (aorl._aorl.time_steps); the Python step is
``env.step(action)`` from a Python loop with a preallocated action; the overhead is their difference. VectorEnv
throughput counts environment steps per CPU second of ``venv.step(actions)`` calls (zero actions, float64).
"""

import argparse
import csv
import os
import pathlib
import time

import numpy as np

import aorl
from aorl import _aorl

ROOT = pathlib.Path(__file__).resolve().parents[1]
HCIPY = ROOT.parent / "shared" / "reference" / "hcipy" / "timing_openblas_1thread.csv"


def best_mean(run, batch, repeats):
    """Minimum over `repeats` of the mean seconds per call of `run(batch)`."""
    best = float("inf")
    for _ in range(repeats):
        start = time.thread_time()
        run(batch)
        best = min(best, (time.thread_time() - start) / batch)
    return best


def python_step(scenario, batch, repeats):
    env = aorl.TipTiltEnv(scenario, seed=1)
    env.reset()
    action = np.zeros(2)
    step = env.step

    def run(n):
        for _ in range(n):
            if step(action)[3]:
                env.reset()
    return best_mean(run, batch, repeats)


def cpp_step(scenario, batch, repeats):
    return min(_aorl.time_steps(scenario._handle, batch, 1) for _ in range(repeats))


def vector_rate(scenario, n, steps, repeats):
    venv = aorl.VectorEnv(scenario, n, seed=1)
    venv.reset()
    actions = np.zeros((n, 2))
    step = venv.step

    def run(k):
        for _ in range(k):
            step(actions)
    return n / best_mean(run, steps, repeats)


def hcipy_step():
    """hcipy's tilt + propagate + COG at the default optics (N=64, q=2, num_airy=16), seconds, or None."""
    if not HCIPY.is_file():
        return None
    with open(HCIPY) as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]
    for r in rows:
        if (r["N"], r["q"], r["num_airy"]) == ("64", "2", "16"):
            return float(r["t_tilt_prop_cog_s"])
    return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = parser.parse_args()
    repeats = 3 if args.quick else 5
    scale = 0.1 if args.quick else 1.0
    print(f"aorl Python module, one thread, CPU time, load average {os.getloadavg()[0]:.1f}")

    sensors = {"optics": aorl.Scenario("vibrations"),
               "linear": aorl.Scenario("vibrations").set("sensor.model", "linear")}
    print("\nTipTiltEnv.step (vibrations preset), microseconds per step:")
    print("| sensor | C++ step | Python env.step | overhead |")
    print("| --- | --- | --- | --- |")
    for name, scenario in sensors.items():
        batch = int((10000 if name == "optics" else 200000) * scale)
        cpp = cpp_step(scenario, batch, repeats)
        py = python_step(scenario, batch, repeats)
        print(f"| {name} | {cpp * 1e6:.2f} | {py * 1e6:.2f} | {(py - cpp) * 1e6:.2f} |")

    print("\nVectorEnv.step throughput (vibrations preset), environment steps per second:")
    print("| sensor | N = 1 | N = 16 | N = 256 |")
    print("| --- | --- | --- | --- |")
    for name, scenario in sensors.items():
        rates = []
        for n in (1, 16, 256):
            total = (10240 if name == "optics" else 1024000) * scale  # env steps per repeat
            rates.append(vector_rate(scenario, n, max(1, int(total / n)), repeats))
        print(f"| {name} | " + " | ".join(f"{r:,.0f}" for r in rates) + " |")

    h = hcipy_step()
    if h is not None:
        print(f"\nhcipy 0.7.0 tilt + propagate + COG, N=64 q=2 num_airy=16 (OpenBLAS 1 thread): {h * 1e6:.0f} us per "
              f"step = {1 / h:,.0f} steps/s ({HCIPY.relative_to(ROOT.parent)})")


if __name__ == "__main__":
    main()
