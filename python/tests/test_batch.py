"""Batch state (issue 11): set_positions, set_rotations, set_velocities,
set_angular_velocities, get_state and set_state."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
import pytest

import tether

NAN, INF = float("nan"), float("inf")


def scene() -> tuple[tether.World, list[tether.Body]]:
    w = tether.World()
    ground = w.add_plane(normal=(0, 1, 0))
    balls = [w.add_sphere(radius=0.25, position=(i, 1 + i, 0), mass=1.0) for i in range(3)]
    post = w.add_box(half_extents=(0.1, 1, 0.1), position=(-2, 1, 0), fixed=True)
    lift = w.add_box(half_extents=(0.5, 0.1, 0.5), position=(3, 0.5, 0), kinematic=True, velocity=(0, 0.1, 0))
    w.add_distance_constraint(None, balls[2], anchor_a=(2, 5, 0))
    w.step(steps=3)
    return w, [ground, *balls, post, lift]


def everything(w: tether.World) -> bytes:
    return w.snapshot()


def refused(w: tether.World, call: Callable[[], object], argument: str, exc: type[Exception] = ValueError) -> None:
    before = everything(w)
    with pytest.raises(exc) as info:
        call()
    assert argument in str(info.value), f"{info.value!s} does not name {argument}"
    assert everything(w) == before, "a refused call changed the World"


def test_setters_write_every_body_in_bodies_order() -> None:
    w, bodies = scene()
    n = len(bodies)
    pos = w.positions()
    pos[1:4] += [0.5, 2.0, -1.0]
    pos[5] = (3, 2, 1)  # the kinematic lift may be placed anywhere
    w.set_positions(pos)
    np.testing.assert_array_equal(w.positions(), pos)
    half = math.sqrt(0.5)
    rot = w.rotations()
    rot[1] = (0, 0, 2 * half, 2 * half)  # normalised
    w.set_rotations(rot)
    assert bodies[1].rotation == pytest.approx((0, 0, half, half), abs=1e-7)
    vel = np.zeros((n, 3))
    vel[1:4, 0] = [1, 2, 3]
    w.set_velocities(vel)
    np.testing.assert_array_equal(w.velocities(), vel)
    ang = np.zeros((n, 3))
    ang[2] = (0, 5, 0)
    w.set_angular_velocities(ang.tolist())  # nested lists work too
    assert bodies[2].angular_velocity == (0.0, 5.0, 0.0)
    assert w.positions()[1] == pytest.approx(pos[1])  # rotating about the origin kept it


def test_a_subset_is_written_in_the_order_given() -> None:
    w, bodies = scene()
    before = w.positions()
    b1, b3 = bodies[1], bodies[3]
    w.set_positions(np.array([[9.0, 9, 9], [7, 7, 7]]), bodies=[b3, b1])
    assert b3.position == (9.0, 9.0, 9.0) and b1.position == (7.0, 7.0, 7.0)
    np.testing.assert_array_equal(w.positions()[[0, 2, 4, 5]], before[[0, 2, 4, 5]])
    w.set_velocities([[0, 1, 0]], bodies=(bodies[2],))
    assert bodies[2].velocity == (0.0, 1.0, 0.0)
    w.set_positions(np.zeros((0, 3)), bodies=[])


def test_fixed_rows_must_repeat_their_current_values() -> None:
    w, bodies = scene()
    w.set_positions(w.positions())  # unchanged fixed rows are fine
    w.set_rotations(w.rotations())
    w.set_velocities(w.velocities())
    moved = w.positions()
    moved[4, 0] += 1e-3  # the fixed post
    refused(w, lambda: w.set_positions(moved), "positions[4]")
    spun = w.velocities()
    spun[0] = (0, 1, 0)  # the plane
    refused(w, lambda: w.set_velocities(spun), "velocities[0]")
    turned = w.rotations()
    turned[4] = (0, 1, 0, 0)
    refused(w, lambda: w.set_rotations(turned), "rotations[4]")


BAD: list[tuple[str, Any, str]] = [
    ("set_positions", np.zeros((5, 3)), "positions"),
    ("set_positions", np.zeros((6, 4)), "positions"),
    ("set_positions", np.zeros(18), "positions"),
    ("set_positions", "not an array", "positions"),
    ("set_positions", [[0, 0, 0]] * 5 + [[0, 0]], "positions"),
    ("set_positions", None, "positions"),
    ("set_rotations", np.zeros((6, 3)), "rotations"),
    ("set_velocities", [[1, 2, 3]], "velocities"),
    ("set_angular_velocities", np.zeros((6, 3, 1)), "angular_velocities"),
]


@pytest.mark.parametrize(("method", "value", "argument"), BAD, ids=lambda v: repr(v)[:30])
def test_a_wrong_shape_is_refused_naming_the_argument(method: str, value: Any, argument: str) -> None:
    w, _ = scene()
    before = everything(w)
    with pytest.raises((ValueError, TypeError)) as info:
        getattr(w, method)(value)
    assert str(info.value).startswith(argument)
    assert everything(w) == before


@pytest.mark.parametrize("bad", [NAN, INF, -INF, 1e30])
def test_a_bad_value_in_any_row_changes_nothing(bad: float) -> None:
    w, _ = scene()
    for method, current, width in [
        ("set_positions", w.positions(), 3),
        ("set_rotations", w.rotations(), 4),
        ("set_velocities", w.velocities(), 3),
        ("set_angular_velocities", w.angular_velocities(), 3),
    ]:
        rows = current.copy()
        rows[1:4] += 0.01  # valid changes before and after the bad row
        rows[2, width - 1] = bad
        if method == "set_rotations" and bad == 1e30:
            continue  # a huge quaternion is a fine rotation once normalised
        argument = method.removeprefix("set_") + "[2]"
        refused(w, lambda: getattr(w, method)(rows), argument)
    zero = w.rotations()
    zero[3] = 0
    refused(w, lambda: w.set_rotations(zero), "rotations[3]")


def test_bodies_must_be_live_bodies_of_this_world_listed_once() -> None:
    w, bodies = scene()
    other = tether.World().add_sphere(radius=1)
    refused(w, lambda: w.set_positions([[0, 1, 0]], bodies=[other]), "bodies[0]")
    refused(w, lambda: w.set_positions([[0, 1, 0], [0, 2, 0]], bodies=[bodies[1], bodies[1]]), "bodies[1]")
    refused(w, lambda: w.set_positions([[0, 1, 0]], bodies=[3]), "bodies[0]", TypeError)
    refused(w, lambda: w.set_positions([[0, 1, 0]] * 2, bodies=[bodies[1]]), "positions")
    w.remove_body(bodies[3])
    refused(w, lambda: w.set_positions([[0, 1, 0]], bodies=[bodies[3]]), "bodies[0]")


def test_get_state_is_the_four_arrays_flat_and_set_state_restores_it() -> None:
    w, bodies = scene()
    n = len(bodies)
    s = w.get_state()
    assert s.dtype == np.float64 and s.shape == (13 * n,)
    blocks = np.split(s, np.cumsum([3 * n, 4 * n, 3 * n]))
    for block, array in zip(blocks, [w.positions(), w.rotations(), w.velocities(), w.angular_velocities()]):
        np.testing.assert_array_equal(block, array.ravel())
    w.step(steps=30)
    assert not np.array_equal(w.get_state(), s)
    w.set_state(s)
    np.testing.assert_array_equal(w.get_state(), s)
    w.set_state(list(s))


def test_set_state_refusals_name_the_entry() -> None:
    w, bodies = scene()
    s = w.get_state()
    n = len(bodies)
    refused(w, lambda: w.set_state(s[:-1]), "state")
    refused(w, lambda: w.set_state(s.reshape(n, 13)), "state")
    bad = s.copy()
    bad[3 * 2 + 1] = NAN  # body 2's position, y
    refused(w, lambda: w.set_state(bad), "state[6]")
    bad = s.copy()
    bad[3 * n + 4 * 4] += 0.5  # the fixed post's rotation
    refused(w, lambda: w.set_state(bad), f"state[{3 * n + 16}]")


def test_reset_by_set_state_then_step_matches_the_first_run() -> None:
    # No contacts: the only state is what get_state holds, so a reset repeats exactly.
    w = tether.World(gravity=(0, -9.81, 0))
    w.add_sphere(radius=0.2, position=(0, 5, 0), velocity=(1, 0, 0), angular_velocity=(0, 2, 0))
    w.add_box(half_extents=(0.2, 0.3, 0.4), position=(3, 5, 0), angular_velocity=(1, 2, 3))
    start = w.get_state()
    w.step(steps=20)
    first = w.get_state()
    w.set_state(start)
    w.step(steps=20)
    np.testing.assert_array_equal(w.get_state(), first)
