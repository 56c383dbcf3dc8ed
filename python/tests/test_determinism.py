"""Determinism, snapshots, pickle and deepcopy: bit-identical continuation."""

from __future__ import annotations

import copy
import hashlib
import math
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import tether


def build() -> tether.World:
    """A scene that exercises every kind of state: a box stack resting on a
    plane (contacts with warm-started impulses), a rolling capsule, spheres,
    a pendulum and a spring, a kinematic body."""
    w = tether.World(dt=1 / 60)
    w.add_plane(normal=(0, 1, 0), friction=0.8)
    for i in range(5):
        w.add_box(half_extents=(0.5, 0.25, 0.5), position=(0.02 * i, 0.25 + 0.5 * i, 0), density=400.0)
    w.add_capsule(radius=0.2, half_height=0.4, position=(3, 0.5, 0), velocity=(0, 0, 1), angular_velocity=(2, 0, 0))
    for i in range(6):
        w.add_sphere(radius=0.3, position=(-3 + 0.1 * i, 0.5 + 0.7 * i, 0.05 * i), restitution=0.3)
    pivot = w.add_sphere(radius=0.1, position=(0, 6, 3), fixed=True)
    bob = w.add_sphere(radius=0.2, position=(1.5, 6, 3), mass=2.0)
    w.add_distance_constraint(pivot, bob)
    w.add_distance_constraint(None, w.add_box(half_extents=(0.2, 0.2, 0.2), position=(5, 4, 0)), anchor_a=(5, 6, 0), hertz=2.0, damping_ratio=0.1)
    w.add_sphere(radius=0.3, position=(0, 1, -3), kinematic=True, velocity=(0.5, 0, 0))
    return w


def state_bytes(w: tether.World) -> bytes:
    return b"".join(a.tobytes() for a in (w.positions(), w.rotations(), w.velocities(), w.angular_velocities()))


def test_the_scene_has_resting_contacts_and_moves() -> None:
    """The continuation tests below mean something only if the scene has
    contacts whose warm-start impulses carry over, and motion."""
    w = build()
    before = w.positions()
    w.step(steps=60)
    assert len(w.contacts()) >= 8
    assert any(c.impulse > 0 for c in w.contacts())
    assert np.abs(w.positions() - before).max() > 0.5


def test_two_runs_are_bit_identical() -> None:
    a, b = build(), build()
    for _ in range(120):
        a.step()
        b.step()
        assert state_bytes(a) == state_bytes(b)


SCRIPT = textwrap.dedent(
    """
    import hashlib, sys
    sys.path.insert(0, {here!r})
    from test_determinism import build, state_bytes
    w = build()
    w.step(steps=150)
    print(hashlib.sha256(state_bytes(w)).hexdigest())
    """
)


def test_separate_processes_are_bit_identical() -> None:
    here = str(__import__("pathlib").Path(__file__).parent)
    runs = [
        subprocess.run([sys.executable, "-c", SCRIPT.format(here=here)], capture_output=True, text=True, check=True).stdout.strip()
        for _ in range(2)
    ]
    w = build()
    w.step(steps=150)
    assert runs[0] == runs[1] == hashlib.sha256(state_bytes(w)).hexdigest()


def continues_identically(original: tether.World, copy_: tether.World, steps: int = 90) -> None:
    assert state_bytes(copy_) == state_bytes(original)
    for k in range(steps):
        original.step()
        copy_.step()
        assert state_bytes(copy_) == state_bytes(original), f"diverged at step {k + 1} after the copy"
        assert copy_.time == original.time


@pytest.mark.parametrize("k", [0, 1, 30])
def test_a_restored_snapshot_steps_on_bit_for_bit(k: int) -> None:
    w = build()
    w.step(steps=k)
    restored = tether.World.restore(w.snapshot())
    continues_identically(w, restored)


def test_snapshot_is_bytes_and_restoring_it_loses_nothing() -> None:
    w = build()
    w.dt = 1 / 90
    w.step(steps=20)
    w.remove_body(w.bodies()[3])
    blob = w.snapshot()
    assert isinstance(blob, bytes)
    r = tether.World.restore(blob)
    assert r.snapshot() == blob
    assert r.dt == w.dt and r.time == w.time and r.config == w.config
    assert [b.id for b in r.bodies()] == [b.id for b in w.bodies()]
    assert [b.kind for b in r.bodies()] == [b.kind for b in w.bodies()]
    assert [c.id for c in r.constraints()] == [c.id for c in w.constraints()]
    assert [(c.body_a and c.body_a.id, c.body_b.id) for c in r.constraints()] == [
        (c.body_a and c.body_a.id, c.body_b.id) for c in w.constraints()
    ]
    assert [(c.body_a.id, c.body_b.id, c.point, c.normal, c.depth) for c in r.contacts()] == [
        (c.body_a.id, c.body_b.id, c.point, c.normal, c.depth) for c in w.contacts()
    ]
    # New ids continue after the old ones in both.
    assert r.add_sphere(radius=0.1).id == w.add_sphere(radius=0.1).id


def test_pickle_round_trips_and_continues() -> None:
    w = build()
    w.step(steps=25)
    for protocol in range(2, pickle.HIGHEST_PROTOCOL + 1):
        clone = pickle.loads(pickle.dumps(w, protocol=protocol))
        assert isinstance(clone, tether.World)
        assert clone.snapshot() == w.snapshot()
    continues_identically(w, pickle.loads(pickle.dumps(w)))


def test_deepcopy_is_independent_and_continues() -> None:
    w = build()
    w.step(steps=25)
    clone = copy.deepcopy(w)
    assert clone is not w
    ball = clone.bodies()[-1]
    ball.position = (9, 9, 9)
    assert w.bodies()[-1].position != (9.0, 9.0, 9.0)
    clone2 = copy.deepcopy(w)
    continues_identically(w, clone2)
    # A World inside a container deep-copies too, and the copies stay apart.
    pair = copy.deepcopy({"a": w, "b": w})
    assert pair["a"] is pair["b"]
    assert pair["a"] is not w


def test_setstate_invalidates_the_old_bodies() -> None:
    w = build()
    old = w.bodies()[2]
    w.__setstate__(build().snapshot())
    with pytest.raises(ValueError, match="another World"):
        old.position
    assert w.bodies()[2].id == old.id


def test_a_restored_world_is_a_new_world() -> None:
    w = build()
    r = tether.World.restore(w.snapshot())
    assert r.bodies()[0] != w.bodies()[0]
    assert r.bodies()[0].world is r
    r.step(steps=10)
    assert r.time != w.time and math.isclose(r.time, 10 * r.dt, rel_tol=1e-6)
