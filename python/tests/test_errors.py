"""Bad input: every refusal is a ValueError or TypeError naming the argument,
and a refused call changes nothing."""

from __future__ import annotations

import math
import random
from typing import Any, Callable

import numpy as np
import pytest

import tether

NAN, INF = float("nan"), float("inf")


def scene() -> tuple[tether.World, tether.Body, tether.Body]:
    w = tether.World()
    g = w.add_plane(normal=(0, 1, 0))
    s = w.add_sphere(radius=0.5, position=(0, 2, 0), velocity=(1, 0, 0), mass=1.0)
    w.add_distance_constraint(None, s, anchor_a=(0, 4, 0))
    w.step()
    return w, g, s


def state(w: tether.World) -> tuple[Any, ...]:
    """Everything a refused call must leave as it was."""
    return (
        w.time,
        w.dt,
        [b.id for b in w.bodies()],
        [c.id for c in w.constraints()],
        w.positions().tobytes(),
        w.rotations().tobytes(),
        w.velocities().tobytes(),
        w.config,
    )


def refused(w: tether.World, call: Callable[[], object], exc: type[Exception], argument: str) -> None:
    before = state(w)
    with pytest.raises(exc) as info:
        call()
    message = str(info.value)
    assert argument in message, f"{message!r} does not name {argument!r}"
    assert state(w) == before, "a refused call changed the world"


BAD_NUMBERS = [NAN, INF, -INF]
SQUARE = [(0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0)]

ADD_CASES: list[tuple[str, dict[str, Any], str]] = [
    # (method, keyword arguments, the argument the message must name)
    *[("add_sphere", {"radius": r}, "radius") for r in (0.0, -1.0, *BAD_NUMBERS)],
    *[("add_box", {"half_extents": h}, "half_extents") for h in ((1, 0, 1), (1, -1, 1), (1, NAN, 1), (1, 1, INF))],
    *[("add_capsule", {"radius": r, "half_height": 0.5}, "radius") for r in (0.0, -0.2, NAN)],
    *[("add_capsule", {"radius": 0.2, "half_height": h}, "half_height") for h in (0.0, -0.5, INF)],
    *[("add_sphere", {"radius": 0.5, "position": p}, "position") for p in ((0, 0), (0, 0, 0, 0), (NAN, 0, 0), (0, INF, 0), [])],
    *[("add_sphere", {"radius": 0.5, "rotation": q}, "rotation") for q in ((0, 0, 0), (0, 0, 0, 0), (NAN, 0, 0, 1))],
    *[("add_sphere", {"radius": 0.5, "velocity": v}, "velocity") for v in ((1, 2), (NAN, 0, 0))],
    *[("add_sphere", {"radius": 0.5, "angular_velocity": v}, "angular_velocity") for v in ((1, 2, 3, 4), (0, 0, -INF))],
    *[("add_sphere", {"radius": 0.5, "mass": m}, "mass") for m in (0.0, -1.0, *BAD_NUMBERS)],
    *[("add_box", {"half_extents": (1, 1, 1), "density": d}, "density") for d in (0.0, -5.0, NAN)],
    ("add_sphere", {"radius": 0.5, "mass": 1.0, "density": 1.0}, "density"),
    *[("add_sphere", {"radius": 0.5, "friction": f}, "friction") for f in (-0.1, NAN)],
    *[("add_sphere", {"radius": 0.5, "restitution": e}, "restitution") for e in (-0.1, 1.5, NAN)],
    ("add_sphere", {"radius": 0.5, "fixed": True, "velocity": (1, 0, 0)}, "velocity"),
    ("add_sphere", {"radius": 0.5, "fixed": True, "kinematic": True}, "kinematic"),
    ("add_sphere", {"radius": 0.5, "linear_damping": -1.0}, "linear_damping"),
    ("add_sphere", {"radius": 0.5, "gravity_scale": NAN}, "gravity_scale"),
    *[("add_plane", {"normal": n}, "normal") for n in ((0, 0, 0), (NAN, 1, 0), (0, 1))],
    *[("add_plane", {"normal": (0, 1, 0), "offset": o}, "offset") for o in BAD_NUMBERS],
    # Static geometry: out-of-range indices, degenerate triangles, non-finite values, bad shapes.
    *[("add_mesh", {"vertices": SQUARE, "triangles": t}, "triangles") for t in ([(0, 1, 4)], [(0, 1, -1)], [(0, 1, 1)], [(0, 2, 2)], [], [(0, 1)])],
    ("add_mesh", {"vertices": [(0, 0, 0), (1, 0, 0), (2, 0, 0)], "triangles": [(0, 1, 2)]}, "triangles"),
    *[("add_mesh", {"vertices": v, "triangles": [(0, 1, 2)]}, "vertices") for v in ([(0, 0, 0), (1, 0, 0), (0, 0, NAN)], [(0, 0, 0), (INF, 0, 0), (0, 0, 1)], [(0, 0), (1, 0), (0, 1)])],
    ("add_mesh", {"vertices": SQUARE, "triangles": [(0, 1, 2)], "velocity": (1, 0, 0)}, "velocity"),
    ("add_mesh", {"vertices": SQUARE, "triangles": [(0, 1, 2)], "friction": -1.0}, "friction"),
    *[("add_heightfield", {"heights": h, "scale": (1, 1, 1)}, "heights") for h in (np.zeros(4), np.zeros((1, 4)), np.zeros((4, 1)), [[0, NAN], [0, 0]], [[0, 1], [INF, 0]], np.zeros((2, 2, 2)))],
    *[("add_heightfield", {"heights": np.zeros((2, 2)), "scale": s}, "scale") for s in ((1, 0, 1), (-1, 1, 1), (1, 1, NAN), (1, 1))],
    ("add_heightfield", {"heights": np.zeros((2, 2)), "scale": (1, 1, 1), "rotation": (0, 0, 0, 0)}, "rotation"),
    # Text where numbers belong: numpy cannot convert it (a ValueError, as set_positions gives).
    ("add_mesh", {"vertices": [("a", 0, 0)], "triangles": [(0, 1, 2)]}, "vertices"),
    ("add_heightfield", {"heights": [["x", 0], [0, 0]], "scale": (1, 1, 1)}, "heights"),
]


@pytest.mark.parametrize(("method", "kwargs", "argument"), ADD_CASES, ids=lambda v: repr(v)[:40])
def test_bad_body_input_is_a_value_error_naming_the_argument(method: str, kwargs: dict[str, Any], argument: str) -> None:
    w, _, _ = scene()
    refused(w, lambda: getattr(w, method)(**kwargs), ValueError, argument)


TYPE_CASES: list[tuple[str, dict[str, Any], str]] = [
    ("add_sphere", {"radius": 0.5, "position": "abc"}, "position"),
    ("add_sphere", {"radius": 0.5, "position": 3.0}, "position"),
    ("add_sphere", {"radius": 0.5, "velocity": (1, "x", 0)}, "velocity"),
    ("add_sphere", {"radius": "big"}, "radius"),
    ("add_box", {"half_extents": None}, "half_extents"),
    ("add_mesh", {"vertices": SQUARE, "triangles": [(0, 1.0, 2)]}, "triangles"),
    ("add_mesh", {"vertices": SQUARE, "triangles": "abc"}, "triangles"),
]


@pytest.mark.parametrize(("method", "kwargs", "argument"), TYPE_CASES, ids=lambda v: repr(v)[:40])
def test_wrong_types_are_type_errors_naming_the_argument(method: str, kwargs: dict[str, Any], argument: str) -> None:
    w, _, _ = scene()
    refused(w, lambda: getattr(w, method)(**kwargs), TypeError, argument)


def test_options_are_keyword_only() -> None:
    w = tether.World()
    for call in (
        lambda: w.add_sphere(0.5, (0, 1, 0)),  # type: ignore[misc]
        lambda: w.add_box((1, 1, 1), (0, 1, 0)),  # type: ignore[misc]
        lambda: w.step(0.01, 3),  # type: ignore[misc]
        lambda: tether.World((0, -9.81, 0)),  # type: ignore[misc]
    ):
        with pytest.raises(TypeError):
            call()
    assert w.bodies() == []


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"dt": NAN}, "dt"),
        ({"dt": INF}, "dt"),
        ({"gravity": (0, -9.81)}, "gravity"),
        ({"gravity": (0, NAN, 0)}, "gravity"),
        ({"iterations": -1}, "iterations"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 2**40}, "substeps"),
        ({"contact_hertz": -1.0}, "contact_hertz"),
        ({"joint_damping_ratio": NAN}, "joint_damping_ratio"),
    ],
)
def test_bad_world_options(kwargs: dict[str, Any], argument: str) -> None:
    with pytest.raises(ValueError, match=argument):
        tether.World(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [({"dt": 0.0}, "dt"), ({"dt": -1.0}, "dt"), ({"dt": NAN}, "dt"), ({"dt": INF}, "dt"), ({"steps": -1}, "steps")],
)
def test_bad_step_arguments(kwargs: dict[str, Any], argument: str) -> None:
    w, _, _ = scene()
    refused(w, lambda: w.step(**kwargs), ValueError, argument)


def test_bad_dt_assignment() -> None:
    w, _, _ = scene()
    for dt in (0.0, -1.0, NAN, INF):

        def assign(dt: float = dt) -> None:
            w.dt = dt

        refused(w, assign, ValueError, "dt")


@pytest.mark.parametrize(
    ("prop", "value", "exc"),
    [
        ("position", (NAN, 0, 0), ValueError),
        ("position", (1, 2), ValueError),
        ("position", "xyz", TypeError),
        ("rotation", (0, 0, 0, 0), ValueError),
        ("rotation", (0, 0, 1), ValueError),
        ("velocity", (INF, 0, 0), ValueError),
        ("angular_velocity", (0, NAN, 0), ValueError),
    ],
)
def test_bad_body_assignment(prop: str, value: Any, exc: type[Exception]) -> None:
    w, _, s = scene()
    refused(w, lambda: setattr(s, prop, value), exc, prop)


def test_a_fixed_body_cannot_be_given_a_velocity() -> None:
    w, g, _ = scene()
    refused(w, lambda: setattr(g, "velocity", (0, 1, 0)), ValueError, "velocity")
    refused(w, lambda: setattr(g, "angular_velocity", (0, 1, 0)), ValueError, "angular_velocity")


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"anchor_a": (0, 5, 0), "length": 0.0}, "length"),
        ({"anchor_a": (0, 5, 0), "length": -1.0}, "length"),
        ({"anchor_a": (0, 5, 0), "length": NAN}, "length"),
        ({"anchor_a": (0, 5)}, "anchor_a"),
        ({"anchor_a": (0, 5, 0), "anchor_b": (NAN, 0, 0)}, "anchor_b"),
        ({"anchor_a": (0, 5, 0), "hertz": -2.0}, "hertz"),
        ({"anchor_a": (0, 5, 0), "hertz": 2.0, "damping_ratio": -1.0}, "damping_ratio"),
    ],
)
def test_bad_constraint_input(kwargs: dict[str, Any], argument: str) -> None:
    w, _, s = scene()
    refused(w, lambda: w.add_distance_constraint(None, s, **kwargs), ValueError, argument)


def test_coinciding_anchors_need_a_length() -> None:
    w, g, s = scene()
    # The world point at the body's origin: the current distance is 0.
    refused(w, lambda: w.add_distance_constraint(None, s, anchor_a=s.position), ValueError, "length")
    # Body-local anchors that meet in the world.
    x, y, z = s.position
    refused(w, lambda: w.add_distance_constraint(g, s, anchor_a=(x + 1, y, z), anchor_b=(1, 0, 0)), ValueError, "length")
    assert w.add_distance_constraint(None, s, anchor_a=s.position, length=1.0).length == 1.0


def test_a_constraint_needs_two_different_bodies() -> None:
    w, _, s = scene()
    refused(w, lambda: w.add_distance_constraint(s, s, anchor_b=(1, 0, 0)), ValueError, "b:")


def test_removed_bodies_and_constraints_are_refused() -> None:
    w, g, s = scene()
    extra = w.add_sphere(radius=0.2, position=(3, 1, 0))
    j = w.add_distance_constraint(g, extra, anchor_a=(3, 4, 0))
    w.remove_constraint(j)
    refused(w, lambda: w.remove_constraint(j), ValueError, "removed")
    refused(w, lambda: j.violation, ValueError, "removed")
    w.remove_body(extra)
    for call in (
        lambda: w.remove_body(extra),
        lambda: extra.position,
        lambda: setattr(extra, "velocity", (0, 0, 0)),
        lambda: extra.mass,
        lambda: w.add_distance_constraint(g, extra, anchor_a=(0, 4, 0)),
        lambda: w.add_distance_constraint(extra, s, anchor_a=(0, 4, 0)),
    ):
        refused(w, call, ValueError, "removed")


def test_bodies_of_another_world_are_refused() -> None:
    w, g, s = scene()
    other = tether.World()
    foreign = other.add_sphere(radius=0.5, position=(0, 3, 0))
    foreign_j = other.add_distance_constraint(None, foreign, anchor_a=(1, 5, 0))
    for call in (
        lambda: w.remove_body(foreign),
        lambda: w.remove_constraint(foreign_j),
        lambda: w.add_distance_constraint(g, foreign, anchor_a=(0, 5, 0)),
        lambda: w.add_distance_constraint(foreign, s, anchor_a=(0, 5, 0)),
        lambda: w.add_ball_constraint(g, foreign),
    ):
        refused(w, call, ValueError, "another World")
    # The foreign body still works in its own world: it starts to swing.
    other.step()
    assert foreign.position[0] > 0.0


def test_a_restored_world_does_not_accept_the_old_bodies() -> None:
    w, g, s = scene()
    copy = tether.World.restore(w.snapshot())
    refused(copy, lambda: copy.remove_body(s), ValueError, "another World")
    # ... but its own bodies, in the same order with the same ids.
    assert [b.id for b in copy.bodies()] == [g.id, s.id]
    copy.remove_body(copy.bodies()[1])


def test_bad_snapshots_are_value_errors() -> None:
    w, _, _ = scene()
    blob = w.snapshot()
    for bad in (b"", b"not a snapshot", blob[: len(blob) // 2], blob[:-1], b"\x00" * 64):
        with pytest.raises(ValueError, match="blob"):
            tether.World.restore(bad)
    with pytest.raises(TypeError):
        tether.World.restore("text")  # type: ignore[arg-type]
    before = state(w)
    with pytest.raises(ValueError):
        w.__setstate__(blob[:10])
    assert state(w) == before


def test_extreme_finite_inputs_never_panic() -> None:
    """Random finite but extreme inputs: each call either works or raises
    ValueError/TypeError; stepping never raises a Rust panic (which pyo3 would
    turn into pyo3_runtime.PanicException, a BaseException)."""
    rng = random.Random(1234)
    values = [0.0, -0.0, 1e-30, -1e-30, 1e30, -1e30, 3.4e38, -3.4e38, 1e300, 5e-324, 1.0, -1.0]
    for _trial in range(40):
        try:
            w = tether.World(gravity=(0, rng.choice(values), 0), dt=rng.choice([1e-6, 1 / 60, 1.0, 1e4]))
        except ValueError:  # 1e300 is not a finite f32
            w = tether.World()
        try:
            w.add_plane(normal=(rng.choice(values), 1, 0), offset=rng.choice(values))
        except ValueError:
            pass
        bodies = []
        for _ in range(6):
            def vec() -> tuple[float, float, float]:
                return (rng.choice(values), rng.choice(values), rng.choice(values))

            kind = rng.choice(["add_sphere", "add_box", "add_capsule"])
            size: dict[str, Any] = {
                "add_sphere": {"radius": abs(rng.choice(values)) or 0.5},
                "add_box": {"half_extents": tuple(abs(x) or 0.5 for x in vec())},
                "add_capsule": {"radius": abs(rng.choice(values)) or 0.5, "half_height": abs(rng.choice(values)) or 0.5},
            }[kind]
            try:
                bodies.append(
                    getattr(w, kind)(
                        **size,
                        position=vec(),
                        velocity=vec(),
                        angular_velocity=vec(),
                        rotation=(*vec(), rng.choice(values)),
                        mass=abs(rng.choice(values)) or 1.0,
                    )
                )
            except ValueError:
                pass
        if len(bodies) >= 2:
            try:
                w.add_distance_constraint(bodies[0], bodies[1], anchor_a=(1, 0, 0))
            except ValueError:
                pass
        try:
            w.step(steps=5)
        except ValueError:
            pass
        w.positions(), w.velocities(), w.contacts()
        for b in w.bodies():
            assert len(b.position) == 3


def test_nan_state_cannot_be_smuggled_through_numpy() -> None:
    w, _, s = scene()
    refused(w, lambda: setattr(s, "position", np.array([0.0, np.nan, 0.0])), ValueError, "position")
    refused(w, lambda: w.add_sphere(radius=np.float64("nan")), ValueError, "radius")
    assert math.isfinite(s.position[1])


def test_a_huge_but_finite_quaternion_is_a_rotation() -> None:
    # |q|² overflows f32 here; the binding normalises in f64 first.
    w = tether.World()
    b = w.add_box(half_extents=(1, 1, 1), rotation=(0, 0, 3e38, 3e38))
    h = math.sqrt(0.5)
    assert b.rotation == pytest.approx((0, 0, h, h), abs=1e-6)
    b.rotation = (1e300, 0, 0, 1e300)
    assert b.rotation == pytest.approx((h, 0, 0, h), abs=1e-6)
    w.step()
    assert np.isfinite(w.positions()).all() and np.isfinite(w.rotations()).all()
    assert w.add_plane(normal=(3e38, 0, 0)).geometry == {"normal": (1.0, 0.0, 0.0)}


# Inputs beyond the core's limits (tether.limits in Rust) are refused before
# they can overflow f32 arithmetic; earlier versions panicked in parry's EPA on
# a 1e30-long box and turned a 3e38-offset plane into a NaN state.


def test_extreme_geometry_is_refused() -> None:
    w = tether.World()
    w.add_capsule(radius=0.5, half_height=0.3, position=(100, 100, 1))
    before = w.snapshot()
    with pytest.raises(ValueError, match="half_extents"):
        w.add_box(half_extents=(1, 0.5, 1e30), position=(1, 100, 0), rotation=(1, 100, 2, 2))
    assert w.snapshot() == before
    w.step()
    assert np.isfinite(w.positions()).all()


def test_far_away_inputs_are_refused() -> None:
    w = tether.World(substeps=1)
    with pytest.raises(ValueError, match="offset"):
        w.add_plane(normal=(0.5, 1, -1), offset=3e38)
    with pytest.raises(ValueError, match="position"):
        w.add_sphere(radius=0.5, position=(0, 2, 1e30), velocity=(2, -1, 0), mass=100.0)
    w.add_sphere(radius=0.5, position=(0, 2, 0), velocity=(2, -1, 0), mass=100.0)
    with pytest.raises(ValueError, match="dt"):
        w.step(dt=100.0, steps=2)
    assert np.isfinite(w.positions()).all()
    tether.World.restore(w.snapshot())


def test_removing_bodies_that_touched_then_stepping() -> None:
    w = tether.World()
    plane = w.add_plane(normal=(0, 1, 0))
    boxes = [w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0.9 * i, 0.5, 0)) for i in range(2)]
    w.step(steps=2)
    w.remove_body(plane)
    w.remove_body(boxes[0])
    before = boxes[1].velocity[1]
    w.step()
    # Nothing touches the remaining box: only gravity changes its velocity.
    assert boxes[1].velocity[1] - before == pytest.approx(-9.81 * w.dt, rel=1e-4)
