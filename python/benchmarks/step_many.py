"""tether.step_many against a Python loop of World.step: 64 Worlds of 100
bodies each (a pile of boxes and spheres falling onto a plane), stepped for
one simulated second, both ways, with the runs interleaved so a busy machine
slows both alike.

    python python/benchmarks/step_many.py [--worlds 64] [--bodies 100] [--steps 60] [--repeats 7]

Prints the times, the speedup and the machine's load. Not a timed test: the
number belongs in the README, with the machine it was measured on.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

import tether


def pile(seed: int, bodies: int) -> tether.World:
    """A plane and `bodies - 1` boxes and spheres dropped onto it in a loose column grid."""
    rng = np.random.default_rng(seed)
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    side = 4
    for i in range(bodies - 1):
        x, z = (i % side) * 0.6 - 0.9, ((i // side) % side) * 0.6 - 0.9
        y = 0.3 + 0.5 * (i // (side * side)) + rng.uniform(0, 0.1)
        if i % 2:
            w.add_sphere(radius=0.2, position=(x, y, z))
        else:
            w.add_box(half_extents=(0.2, 0.15, 0.2), position=(x, y, z), rotation=tuple(rng.normal(size=4)))
    return w


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=64)
    ap.add_argument("--bodies", type=int, default=100)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()

    start = [pile(seed, args.bodies).snapshot() for seed in range(args.worlds)]
    loop_times, many_times = [], []
    load_before = os.getloadavg()[0]
    for _ in range(args.repeats):
        worlds = [tether.World.restore(b) for b in start]
        t = time.perf_counter()
        for w in worlds:
            w.step(steps=args.steps)
        loop_times.append(time.perf_counter() - t)
        looped = [w.snapshot() for w in worlds]

        worlds = [tether.World.restore(b) for b in start]
        t = time.perf_counter()
        tether.step_many(worlds, steps=args.steps, threads=args.threads)
        many_times.append(time.perf_counter() - t)
        assert [w.snapshot() for w in worlds] == looped, "step_many differs from stepping alone"
    load_after = os.getloadavg()[0]

    loop, many = statistics.median(loop_times), statistics.median(many_times)
    # Each run of step_many right after its loop run: their ratio cancels slow changes in load.
    paired = statistics.median(a / b for a, b in zip(loop_times, many_times))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print(f"{args.worlds} worlds x {args.bodies} bodies, {args.steps} steps each, median of {args.repeats} runs")
    print(f"  Python loop of w.step(): {loop * 1e3:8.1f} ms  (best {min(loop_times) * 1e3:.1f})")
    print(f"  tether.step_many:        {many * 1e3:8.1f} ms  (best {min(many_times) * 1e3:.1f})")
    print(f"  speedup {loop / many:.2f}x (median of paired runs {paired:.2f}x, best against best {min(loop_times) / min(many_times):.2f}x)")
    print(f"  on {cores} cores ({cpu}),")
    print(f"  load average {load_before:.2f} before, {load_after:.2f} after (above {cores}: other work shared the machine)")
    print("  every World ended bit for bit as when stepped alone")


if __name__ == "__main__":
    main()
