"""The API contract of issue 3, line by line: names, types and meanings."""

from __future__ import annotations

import ast
import math
import pathlib
import pydoc

import numpy as np
import pytest

import tether

# Values cross the boundary as f32; a float that is not a f32 comes back rounded.
F32 = 1e-6


def test_world_takes_keyword_only_options_and_exposes_them() -> None:
    w = tether.World(gravity=(0.0, -3.0, 0.5), dt=0.01, iterations=7, substeps=3)
    assert w.gravity == (0.0, -3.0, 0.5)
    assert w.dt == pytest.approx(0.01, rel=F32)
    cfg = w.config
    assert cfg["iterations"] == 7
    assert cfg["substeps"] == 3
    assert cfg["gravity"] == (0.0, -3.0, 0.5)
    with pytest.raises(TypeError):
        tether.World((0.0, -9.81, 0.0))  # type: ignore[misc]


def test_world_defaults() -> None:
    w = tether.World()
    assert w.gravity == pytest.approx((0.0, -9.81, 0.0), rel=F32)
    assert w.dt == pytest.approx(1 / 60, rel=F32)
    assert w.time == 0.0
    assert w.bodies() == []
    assert w.positions().shape == (0, 3)
    assert w.rotations().shape == (0, 4)
    assert w.velocities().shape == (0, 3)
    assert w.contacts() == []


def test_every_config_key_is_a_documented_keyword_only_world_option() -> None:
    defaults = tether.World().config
    doc = tether.World.__doc__ or ""
    for key in [*defaults, "dt"]:
        assert f"\n    {key} " in doc, f"World's docstring does not describe {key}"
    for key, value in defaults.items():
        assert tether.World(**{key: value}).config == defaults, key
    with pytest.raises(TypeError):
        tether.World(None)  # type: ignore[misc]
    with pytest.raises(TypeError):
        tether.World(gravityy=(0, 0, 0))  # type: ignore[call-arg]
    assert tether.World(dt=0.25).config == defaults


def test_config_round_trips_through_the_constructor() -> None:
    changed: dict[str, object] = {}
    for key, value in tether.World().config.items():
        if isinstance(value, bool):
            changed[key] = not value
        elif isinstance(value, int):
            changed[key] = value + 1
        elif isinstance(value, float):
            changed[key] = value * 1.5
        else:
            changed[key] = tuple(2 * x for x in value)
    config = tether.World(**changed).config  # type: ignore[arg-type]
    assert config.keys() == changed.keys()
    for key, value in changed.items():
        assert config[key] == (pytest.approx(value, rel=F32) if isinstance(value, (float, tuple)) else value), key


def test_add_plane_is_a_fixed_body_at_normal_times_offset() -> None:
    w = tether.World()
    g = w.add_plane(normal=(0, 2, 0), offset=1.5)
    assert isinstance(g, tether.Body)
    assert g.fixed
    assert g.kind == "fixed"
    assert g.shape == "plane"
    assert g.position == (0.0, 1.5, 0.0)  # the normal is normalised first
    assert math.isinf(g.mass)
    g2 = w.add_plane(normal=(3, 4, 0), offset=-2.0)
    assert g2.position == pytest.approx((-1.2, -1.6, 0.0), rel=F32)


def test_add_sphere_box_capsule_return_bodies_with_the_given_state() -> None:
    w = tether.World()
    s = w.add_sphere(radius=0.5, position=(0, 2, 0), mass=1.0)
    b = w.add_box(half_extents=(0.5, 0.5, 0.5), position=(2, 1, 0), rotation=(0, 0, 0, 1), mass=2.0)
    c = w.add_capsule(radius=0.2, half_height=0.5, position=(0, 3, 0))
    assert (s.shape, b.shape, c.shape) == ("sphere", "box", "capsule")
    assert s.position == (0.0, 2.0, 0.0)
    assert b.position == (2.0, 1.0, 0.0)
    assert c.position == (0.0, 3.0, 0.0)
    assert s.mass == 1.0
    assert b.mass == 2.0
    assert s.rotation == (0.0, 0.0, 0.0, 1.0)
    assert s.velocity == (0.0, 0.0, 0.0)
    assert s.angular_velocity == (0.0, 0.0, 0.0)
    assert not s.fixed and s.kind == "dynamic"
    for body in (s, b, c):
        assert isinstance(body.position, tuple) and all(isinstance(x, float) for x in body.position)


def test_every_add_takes_the_common_keywords() -> None:
    w = tether.World()
    common = dict(
        position=(1, 2, 3),
        rotation=(0, 0, math.sin(0.25), math.cos(0.25)),
        velocity=(0.5, 0, 0),
        angular_velocity=(0, 0, 1),
        density=500.0,
        friction=0.3,
        restitution=0.2,
    )
    bodies = [
        w.add_sphere(radius=0.5, **common),  # type: ignore[arg-type]
        w.add_box(half_extents=(0.5, 0.25, 0.5), **common),  # type: ignore[arg-type]
        w.add_capsule(radius=0.2, half_height=0.4, **common),  # type: ignore[arg-type]
    ]
    for body in bodies:
        assert body.position == (1.0, 2.0, 3.0)
        assert body.rotation == pytest.approx(common["rotation"], abs=F32)
        assert body.velocity == (0.5, 0.0, 0.0)
        assert body.angular_velocity == (0.0, 0.0, 1.0)
        assert body.friction == pytest.approx(0.3, rel=F32)
        assert body.restitution == pytest.approx(0.2, rel=F32)
    with pytest.raises(TypeError):
        w.add_sphere(0.5, (0, 1, 0))  # type: ignore[misc]
    fixed = w.add_box(half_extents=(1, 1, 1), fixed=True)
    assert fixed.fixed and math.isinf(fixed.mass)


def test_mass_from_density_follows_the_volume() -> None:
    w = tether.World()
    r, hh, rho = 0.5, 0.4, 800.0
    s = w.add_sphere(radius=r, density=rho)
    b = w.add_box(half_extents=(0.5, 0.25, 1.0), density=rho)
    c = w.add_capsule(radius=r, half_height=hh, density=rho)
    d = w.add_sphere(radius=r)  # default density: water
    assert s.mass == pytest.approx(rho * 4 / 3 * math.pi * r**3, rel=1e-5)
    assert b.mass == pytest.approx(rho * 8 * 0.5 * 0.25 * 1.0, rel=1e-5)
    assert c.mass == pytest.approx(rho * (math.pi * r**2 * 2 * hh + 4 / 3 * math.pi * r**3), rel=1e-5)
    assert d.mass == pytest.approx(1000.0 * 4 / 3 * math.pi * r**3, rel=1e-5)


def test_rotation_is_x_y_z_w_and_normalised() -> None:
    w = tether.World(gravity=(0, 0, 0))
    b = w.add_box(half_extents=(1, 1, 1), rotation=(0, 0, 0, 2))
    assert b.rotation == (0.0, 0.0, 0.0, 1.0)
    # A quarter turn about z: (x, y, z, w) = (0, 0, sin 45°, cos 45°).
    h = math.sqrt(0.5)
    b.rotation = (0, 0, 1, 1)
    assert b.rotation == pytest.approx((0, 0, h, h), abs=F32)


def test_body_state_is_read_write_as_tuples() -> None:
    w = tether.World(gravity=(0, 0, 0))
    s = w.add_sphere(radius=0.5)
    s.position = (1, 2, 3)
    s.velocity = [0.25, 0, 0]
    s.angular_velocity = np.array([0.0, 1.0, 0.0])
    s.rotation = (0, 1, 0, 0)
    assert s.position == (1.0, 2.0, 3.0)
    assert s.velocity == (0.25, 0.0, 0.0)
    assert s.angular_velocity == (0.0, 1.0, 0.0)
    assert s.rotation == (0.0, 1.0, 0.0, 0.0)
    w.step(dt=0.5)
    # No gravity, no contact: it coasts in a straight line.
    assert s.position == pytest.approx((1.125, 2.0, 3.0), abs=F32)
    with pytest.raises(AttributeError):
        s.mass = 3.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        s.id = 3  # type: ignore[misc]


def test_ids_are_unique_in_add_order_and_bodies_compare_by_identity() -> None:
    w = tether.World()
    bodies = [w.add_sphere(radius=0.1, position=(i, 1, 0)) for i in range(4)]
    ids = [b.id for b in bodies]
    assert ids == sorted(ids) and len(set(ids)) == 4
    assert w.bodies() == bodies
    assert hash(w.bodies()[2]) == hash(bodies[2])
    assert bodies[0] != bodies[1]
    assert bodies[0] != "a body" and bodies[0] != bodies[0].id
    w.remove_body(bodies[1])
    late = w.add_sphere(radius=0.1)
    assert late.id not in ids  # never reused
    other = tether.World()
    assert other.add_sphere(radius=0.1) != bodies[0]  # same id, another World
    assert bodies[0].world is w


def test_state_arrays_are_numpy_in_add_order() -> None:
    w = tether.World(gravity=(0, 0, 0))
    for i in range(5):
        w.add_sphere(radius=0.1, position=(i, 2 * i, 0), velocity=(0, 0, i))
    pos, rot, vel = w.positions(), w.rotations(), w.velocities()
    assert isinstance(pos, np.ndarray) and pos.dtype == np.float64 and pos.shape == (5, 3)
    assert rot.shape == (5, 4) and vel.shape == (5, 3)
    np.testing.assert_array_equal(pos[:, 0], np.arange(5))
    np.testing.assert_array_equal(pos[:, 1], 2 * np.arange(5))
    np.testing.assert_array_equal(rot, np.tile([0, 0, 0, 1.0], (5, 1)))
    np.testing.assert_array_equal(vel[:, 2], np.arange(5))
    w.remove_body(w.bodies()[1])
    np.testing.assert_array_equal(w.positions()[:, 0], [0, 2, 3, 4])
    # The arrays agree with the per-body tuples, bit for bit.
    for row, body in zip(w.positions(), w.bodies()):
        assert tuple(row) == body.position


def test_step_advances_time_by_dt_and_steps() -> None:
    w = tether.World(dt=0.02)
    w.step()
    assert w.time == pytest.approx(0.02, rel=F32)
    w.step(steps=4)
    assert w.time == pytest.approx(0.1, rel=F32)
    w.step(dt=0.01, steps=100)
    assert w.time == pytest.approx(1.1, rel=F32)
    w.step(steps=0)
    assert w.time == pytest.approx(1.1, rel=F32)
    w.dt = 0.05
    w.step()
    assert w.time == pytest.approx(1.15, rel=F32)
    assert w.dt == pytest.approx(0.05, rel=F32)


def test_contacts_report_bodies_point_normal_and_depth() -> None:
    w = tether.World(gravity=(0, 0, 0))
    a = w.add_sphere(radius=0.5, position=(0, 0, 0))
    b = w.add_sphere(radius=0.5, position=(0.9, 0, 0))
    w.add_sphere(radius=0.5, position=(5, 0, 0))  # touches nothing
    assert w.contacts() == []  # nothing computed before the first step
    w.step()
    contacts = w.contacts()
    assert len(contacts) == 1
    c = contacts[0]
    assert isinstance(c, tether.Contact)
    assert {c.body_a, c.body_b} == {a, b}
    # The contact describes the bodies as the step found them, before it moved them.
    start = {a: np.array([0.0, 0.0, 0.0]), b: np.array([0.9, 0.0, 0.0])}
    pa, pb = start[c.body_a], start[c.body_b]
    n = np.array(c.normal)
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-6)
    # Unit normal from a to b: along the line of centres.
    assert n @ (pb - pa) / np.linalg.norm(pb - pa) == pytest.approx(1.0, abs=1e-5)
    # The overlap was 0.1 m when the step found the contact.
    assert c.depth == pytest.approx(0.1, abs=1e-4)
    # The point lies on a's surface.
    assert np.linalg.norm(np.array(c.point) - pa) == pytest.approx(0.5, abs=2e-3)
    assert c.impulse >= 0.0


def test_contact_with_a_plane_points_away_from_it() -> None:
    w = tether.World()
    g = w.add_plane(normal=(0, 1, 0))
    s = w.add_sphere(radius=0.5, position=(0, 0.45, 0))
    w.step()
    (c,) = w.contacts()
    sign = 1.0 if c.body_a == g else -1.0
    assert {c.body_a, c.body_b} == {g, s}
    assert c.normal == pytest.approx((0.0, sign, 0.0), abs=1e-5)
    assert c.depth == pytest.approx(0.05, abs=1e-4)


def test_remove_body_and_constraint() -> None:
    w = tether.World()
    g = w.add_plane(normal=(0, 1, 0))
    s = w.add_sphere(radius=0.5, position=(0, 2, 0), mass=1.0)
    b = w.add_box(half_extents=(0.5, 0.5, 0.5), position=(2, 1, 0))
    j = w.add_distance_constraint(g, s, anchor_a=(0, 5, 0), anchor_b=(0, 0, 0))
    assert w.constraints() == [j]
    assert j.body_a == g and j.body_b == s
    assert j.length == pytest.approx(3.0, rel=F32)
    w.remove_body(b)
    assert w.bodies() == [g, s]
    assert w.positions().shape == (2, 3)
    w.remove_constraint(j)
    assert w.constraints() == []
    w.step()
    # Removing a body also removes the constraints attached to it.
    j2 = w.add_distance_constraint(g, s, anchor_a=(0, 5, 0))
    w.remove_body(s)
    assert w.constraints() == []
    with pytest.raises(ValueError, match="constraint"):
        j2.violation


def test_distance_constraint_length_and_local_anchors() -> None:
    w = tether.World(gravity=(0, 0, 0))
    a = w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0, 0, 0), rotation=(0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)))
    b = w.add_sphere(radius=0.1, position=(0, 3, 0))
    # a's local +x anchor is at world +y after a quarter turn about z: (0, 1, 0).
    j = w.add_distance_constraint(a, b, anchor_a=(1, 0, 0), anchor_b=(0, 0, 0))
    assert j.length == pytest.approx(2.0, abs=1e-5)
    assert j.violation == pytest.approx(0.0, abs=1e-5)
    k = w.add_distance_constraint(None, b, anchor_a=(0, 7, 0), length=1.5)
    assert k.body_a is None and k.length == 1.5
    assert k.violation == pytest.approx(2.5, abs=1e-5)
    ball = w.add_ball_constraint(a, b, anchor_a=(0, 3, 0))
    assert ball.kind == "ball" and j.kind == "distance"
    assert ball.violation == pytest.approx(math.hypot(3, 3), abs=1e-5)


def test_reprs_say_what_they_are() -> None:
    w = tether.World()
    g = w.add_plane(normal=(0, 1, 0))
    s = w.add_sphere(radius=0.5, position=(0, 0.45, 0))
    j = w.add_distance_constraint(None, s, anchor_a=(0, 3, 0))
    w.step()
    assert repr(w).startswith("World(") and "bodies=2" in repr(w) and "constraints=1" in repr(w)
    assert repr(s).startswith("Body(") and "sphere" in repr(s) and f"id={s.id}" in repr(s)
    assert "fixed" in repr(g) and "plane" in repr(g)
    assert repr(w.contacts()[0]).startswith("Contact(") and "depth=" in repr(w.contacts()[0])
    assert repr(j).startswith("Constraint(") and "distance" in repr(j)
    w.remove_body(s)
    assert "removed" in repr(s)


PUBLIC_CLASSES = [tether.World, tether.Body, tether.Constraint, tether.Contact, tether.RayHit, tether.Event]


@pytest.mark.parametrize("cls", PUBLIC_CLASSES, ids=lambda c: c.__name__)
def test_every_public_method_and_property_is_documented(cls: type) -> None:
    assert cls.__doc__ and len(cls.__doc__) > 40
    for name, member in vars(cls).items():
        if name.startswith("_") and name not in ("__init__", "__new__"):
            continue
        doc = getattr(member, "__doc__", None)
        assert doc and doc.strip(), f"{cls.__name__}.{name} has no docstring"


def test_help_shows_documented_methods() -> None:
    text = pydoc.render_doc(tether.World, renderer=pydoc.plaintext)
    for name in ("add_sphere", "add_plane", "add_distance_constraint", "step", "positions", "snapshot", "restore"):
        assert f"{name}(" in text
    assert "keyword-only" in text
    # Signatures show the real defaults where they are simple.
    assert "step(self, /, *, dt=None, steps=1)" in text
    assert "offset=0.0" in text


def _stub_members() -> dict[str, set[str]]:
    """Names each class of the installed stub file declares."""
    stub = pathlib.Path(tether.__file__).with_name("_tether.pyi")
    out: dict[str, set[str]] = {}
    for node in ast.parse(stub.read_text()).body:
        if isinstance(node, ast.ClassDef):
            names = {item.name for item in node.body if isinstance(item, ast.FunctionDef)}
            names |= {
                item.target.id
                for item in node.body
                if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
            }
            out[node.name] = names
    return out


@pytest.mark.parametrize("cls", PUBLIC_CLASSES, ids=lambda c: c.__name__)
def test_stubs_list_exactly_the_public_members(cls: type) -> None:
    stub = _stub_members()[cls.__name__]
    runtime = {name for name in vars(cls) if not name.startswith("_")}
    assert {n for n in stub if not n.startswith("_")} == runtime


def test_package_metadata() -> None:
    assert isinstance(tether.__version__, str) and tether.__version__.count(".") == 2
    assert set(tether.__all__) >= {"World", "Body", "Constraint", "Contact"}
    assert (pathlib.Path(tether.__file__).parent / "py.typed").exists()
