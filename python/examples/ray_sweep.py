"""Sweep friction × restitution on a pile of boxes, fanned out as Ray tasks.

Each (friction, restitution) pair is one World, built here and sent to a Ray
task by pickle (a World pickles as its snapshot, so the task continues it
bit for bit); the task steps it and returns metrics. The script writes
sweep.csv (one row per pair) and sweep.png (heat maps of how far the pile
spread and how long it took to settle).

    pip install "tether-physics[ray]"
    python python/examples/ray_sweep.py                        # local: ray.init(num_cpus=2)
    python python/examples/ray_sweep.py --address auto         # a running cluster (`ray start --head`)
    python python/examples/ray_sweep.py --address ray://head:10001 --frictions 0,0.1,0.2,0.4,0.8 --restitutions 0,0.3,0.6,0.9

On a cluster, every node needs tether-physics installed (or pass
`runtime_env={"pip": ["tether-physics"]}` to ray.init).
"""

from __future__ import annotations

import argparse
import csv
import math
import pathlib
import time
from typing import Any, Optional

import numpy as np

import tether

FIELDS = ["friction", "restitution", "spread_m", "settle_time_s", "max_rebound_speed_m_s", "max_penetration_m"]


def pile(friction: float, restitution: float, *, bodies: int = 24, seed: int = 0) -> tether.World:
    """Boxes dropped in four loose columns onto a plane, every surface with this friction and restitution."""
    rng = np.random.default_rng(seed)
    w = tether.World(dt=1 / 60)
    w.add_plane(normal=(0, 1, 0), friction=friction, restitution=restitution)
    for i in range(bodies):
        x, z = 0.3 * (1 if i % 2 else -1), 0.3 * (1 if i % 4 >= 2 else -1)
        position = (x + rng.uniform(-0.1, 0.1), 0.4 + 0.75 * (i // 4), z + rng.uniform(-0.1, 0.1))
        rotation = tuple(rng.normal(size=4))
        w.add_box(half_extents=(0.2, 0.2, 0.2), position=position, rotation=rotation, friction=friction, restitution=restitution)
    return w


def simulate(world: tether.World, seconds: float) -> dict[str, float]:
    """Steps the pile for `seconds` and measures it: how far the boxes spread from
    their starting centre (RMS, m), when the kinetic energy last exceeded 1% of its
    peak (s; the full duration means still moving), the fastest upward speed
    (m/s) and the deepest contact (m)."""
    steps = max(1, round(seconds / world.dt))
    start = world.positions()[1:]
    centre = start[:, [0, 2]].mean(axis=0)
    energy, rebound, penetration = [], 0.0, 0.0
    for _ in range(steps):
        world.step()
        v = world.velocities()[1:]
        energy.append(0.5 * float((v**2).sum()))
        rebound = max(rebound, float(v[:, 1].max()))
        penetration = max(penetration, max([0.0, *(c.depth for c in world.contacts())]))
    end = world.positions()[1:]
    spread = float(np.sqrt(((end[:, [0, 2]] - centre) ** 2).sum(axis=1).mean()))
    still = [i for i, e in enumerate(energy) if e > 0.01 * max(energy)]
    settle = (still[-1] + 1) * world.dt if still else 0.0
    return {"spread_m": spread, "settle_time_s": settle, "max_rebound_speed_m_s": rebound, "max_penetration_m": penetration}


def sweep(frictions: list[float], restitutions: list[float], *, seconds: float, bodies: int) -> list[dict[str, float]]:
    """Runs every pair as a Ray task (ray.init must have been called) and returns one row per pair."""
    import ray

    remote = ray.remote(simulate)
    pairs = [(f, e) for e in restitutions for f in frictions]
    futures = [remote.remote(pile(f, e, bodies=bodies), seconds) for f, e in pairs]
    return [{"friction": f, "restitution": e, **metrics} for (f, e), metrics in zip(pairs, ray.get(futures))]


def write_csv(rows: list[dict[str, float]], path: pathlib.Path) -> None:
    with path.open("w", newline="") as f:
        out = csv.DictWriter(f, fieldnames=FIELDS)
        out.writeheader()
        out.writerows({k: repr(float(row[k])) for k in FIELDS} for row in rows)


def write_heatmap(rows: list[dict[str, float]], frictions: list[float], restitutions: list[float], path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, label in [(axes[0], "spread_m", "spread of the pile (m)"), (axes[1], "settle_time_s", "time to settle (s)")]:
        grid = np.array([[next(r[key] for r in rows if r["friction"] == f and r["restitution"] == e) for f in frictions] for e in restitutions])
        image = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(frictions)), [f"{f:g}" for f in frictions])
        ax.set_yticks(range(len(restitutions)), [f"{e:g}" for e in restitutions])
        ax.set_xlabel("friction")
        ax.set_ylabel("restitution")
        ax.set_title(label)
        for (i, j), value in np.ndenumerate(grid):
            ax.text(j, i, f"{value:.2f}", ha="center", va="center", color="white" if value < grid.mean() else "black", fontsize=8)
        fig.colorbar(image, ax=ax)
    fig.suptitle(f"tether {tether.__version__}: {len(rows)} piles, one Ray task each")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def numbers(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def main(argv: Optional[list[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--address", default=None, help="a Ray cluster (ray.init(address=...)); default: local, 2 CPUs")
    ap.add_argument("--num-cpus", type=int, default=2, help="CPUs of the local Ray (without --address)")
    ap.add_argument("--frictions", type=numbers, default=numbers("0,0.1,0.25,0.5,1"))
    ap.add_argument("--restitutions", type=numbers, default=numbers("0,0.25,0.5,0.75"))
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated time per pile")
    ap.add_argument("--bodies", type=int, default=24, help="boxes per pile")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("."), help="folder for sweep.csv and sweep.png")
    args = ap.parse_args(argv)

    import ray

    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if args.address:
        ray.init(address=args.address, **kwargs)
    else:
        ray.init(num_cpus=args.num_cpus, **kwargs)
    try:
        start = time.perf_counter()
        rows = sweep(args.frictions, args.restitutions, seconds=args.seconds, bodies=args.bodies)
        took = time.perf_counter() - start
    finally:
        ray.shutdown()
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "sweep.csv")
    write_heatmap(rows, args.frictions, args.restitutions, args.out / "sweep.png")
    print(f"{len(rows)} piles of {args.bodies} boxes, {args.seconds:g} s each, in {took:.1f} s")
    print(f"wrote {args.out / 'sweep.csv'} and {args.out / 'sweep.png'}")
    if not math.isfinite(sum(r["spread_m"] for r in rows)):
        raise SystemExit("a pile blew up")


if __name__ == "__main__":
    main()
