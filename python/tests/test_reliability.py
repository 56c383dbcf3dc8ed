"""Reliability: quarantine reporting, corrupt snapshots, a World shared by
threads, and a soak of many steps and add/remove cycles.

The soak is marked `long`. It runs at a tenth of its size by default
(CI); the full run, 10**6 steps and 10**5 add/remove cycles, is:

    TETHER_SOAK_SCALE=1 python -m pytest -m long python/tests -s
"""

import os
import sys
import threading
import time
from typing import Callable

import numpy as np
import pytest

import tether


def rss_bytes() -> int:
    """Resident set size now (Linux), or the peak elsewhere."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak if sys.platform == "darwin" else peak * 1024


def scene() -> tuple[tether.World, list[tether.Body]]:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    balls = [w.add_sphere(radius=0.3, position=(0.7 * i, 0.3 + 0.7 * i, 0)) for i in range(4)]
    box = w.add_box(half_extents=(0.4, 0.2, 0.3), position=(-2, 1, 0))
    pivot = w.add_sphere(radius=0.05, position=(3, 3, 0), fixed=True)
    bob = w.add_sphere(radius=0.2, position=(4, 3, 0))
    w.add_distance_constraint(pivot, bob)
    return w, balls + [box, bob]


def test_healthy_steps_report_no_quarantine() -> None:
    w, _ = scene()
    w.step(steps=30)
    assert w.stats()["quarantined"] == 0
    assert w.quarantined() == []


def test_a_blow_up_is_quarantined_not_nan() -> None:
    # A 2 mm tetrahedron of density 3.9 spinning at 6.9 rad/s: the solver's
    # gyroscopic solve underflowed on it (found by the Rust fuzz test). The
    # quarantine puts it back, at rest; a healthy ball elsewhere moves on.
    w = tether.World()
    points = [(0, 0, 0.001727259), (0, 0, 0), (0, -0.0018426982, 0), (0.0023849881, 0, 0)]
    hull = w.add_convex_hull(points, density=3.8554716, angular_velocity=(0, 0, 6.8617206))
    ball = w.add_sphere(radius=0.5, position=(10, 5, 0))
    w.step()
    assert np.isfinite(w.positions()).all() and np.isfinite(w.velocities()).all()
    assert ball.position[1] < 5.0
    events = w.quarantined()
    if events:  # until the solver handles it (an ignored Rust test tracks that)
        assert events == [{"reason": "non_finite", "cause": hull, "bodies": [hull]}]
        assert w.stats()["quarantined"] == 1
        assert hull.velocity == (0.0, 0.0, 0.0) and hull.angular_velocity == (0.0, 0.0, 0.0)
        assert hull.position == (0.0, 0.0, 0.0)
    tether.World.restore(w.snapshot())


def test_every_single_byte_change_of_a_snapshot_is_refused() -> None:
    w, _ = scene()
    w.step(steps=20)
    blob = w.snapshot()
    tether.World.restore(blob)
    accepted = []
    for at in range(len(blob)):
        bad = bytearray(blob)
        bad[at] ^= 0x5A
        try:
            tether.World.restore(bytes(bad))
            accepted.append(at)
        except ValueError as e:
            assert "blob" in str(e)
    assert accepted == []


def test_a_future_snapshot_version_is_refused_clearly() -> None:
    w, _ = scene()
    blob = bytearray(w.snapshot())
    blob[8:12] = (99).to_bytes(4, "little")
    with pytest.raises(ValueError, match="newer tether"):
        tether.World.restore(bytes(blob))


def test_add_and_remove_after_restore() -> None:
    w, bodies = scene()
    w.step(steps=10)
    w.remove_body(bodies[1])
    r = tether.World.restore(w.snapshot())
    for world in (w, r):
        a = world.add_sphere(radius=0.2, position=(0, 4, 1))
        world.remove_body(world.bodies()[2])
        world.add_ball_constraint(None, a, anchor_a=(0, 5, 1))
        world.step(steps=10)
    assert [b.id for b in w.bodies()] == [b.id for b in r.bodies()]
    assert np.array_equal(w.positions(), r.positions())
    assert len(r.constraints()) == 2


def test_a_world_used_from_two_threads_raises_and_never_corrupts() -> None:
    w, bodies = scene()
    twin, twin_bodies = scene()
    steps = 4000
    stepper = threading.Thread(target=lambda: w.step(steps=steps))
    Call = Callable[[tether.World, list[tether.Body]], object]
    calls: dict[str, Call] = {
        "add": lambda world, _: world.add_sphere(radius=0.1, position=(0, 9, 0)),
        "positions": lambda world, _: world.positions(),
        "step": lambda world, _: world.step(),
        "snapshot": lambda world, _: world.snapshot(),
        "read": lambda _, bs: bs[0].position,
        "set": lambda _, bs: setattr(bs[1], "velocity", (0, 5, 0)),
        "remove": lambda world, bs: world.remove_body(bs[2]) if len(world.bodies()) == len(bs) else None,
    }
    refused = 0
    went_through: list[str] = []
    stepper.start()
    deadline = time.monotonic() + 60
    while stepper.is_alive() and time.monotonic() < deadline:
        for name, call in calls.items():
            try:
                call(w, bodies)
                went_through.append(name)  # only once the other thread is done
            except RuntimeError as e:
                assert "borrow" in str(e) or "busy" in str(e), e
                refused += 1
    stepper.join()
    assert refused > 0
    # Nothing refused got in: the world equals a twin that did the same
    # steps and whatever went through after the other thread finished.
    twin.step(steps=steps)
    for name in went_through:
        calls[name](twin, twin_bodies)
    assert [b.id for b in w.bodies()] == [b.id for b in twin.bodies()]
    assert np.array_equal(w.positions(), twin.positions())
    assert np.array_equal(w.velocities(), twin.velocities())


@pytest.mark.long
def test_soak_many_steps_and_add_remove_cycles_do_not_grow_memory() -> None:
    scale = float(os.environ.get("TETHER_SOAK_SCALE", "0.1"))
    steps = int(1_000_000 * scale)
    cycles = int(100_000 * scale)
    w, bodies = scene()
    # Warm up: buffers reach their working size.
    w.step(steps=200)
    for _ in range(200):
        w.remove_body(w.add_sphere(radius=0.1, position=(20, 1, 0)))
    start = rss_bytes()
    t0 = time.monotonic()
    done = 0
    chunk = 1000
    cycle = 0
    while done < steps or cycle < cycles:
        if done < steps:
            n = min(chunk, steps - done)
            w.step(steps=n)
            done += n
        # Interleave add/remove cycles: bodies, constraints, a snapshot now and then.
        for _ in range(min(max(cycles // max(steps // chunk, 1), 1), cycles - cycle)):
            b = w.add_box(half_extents=(0.1, 0.1, 0.1), position=(20 + (cycle % 7), 1, 0))
            c = w.add_ball_constraint(None, b, anchor_a=(20 + (cycle % 7), 2, 0))
            if cycle % 3 == 0:
                w.remove_constraint(c)
            w.remove_body(b)
            cycle += 1
        if done % 100_000 == 0:
            w = tether.World.restore(w.snapshot())
    grown = rss_bytes() - start
    elapsed = time.monotonic() - t0
    print(f"soak: {done} steps, {cycle} add/remove cycles in {elapsed:.1f} s, RSS grew {grown / 1e6:.2f} MB")
    assert np.isfinite(w.positions()).all()
    assert len(w.bodies()) == len(bodies) + 2
    assert grown <= 5_000_000, f"RSS grew {grown / 1e6:.2f} MB"
