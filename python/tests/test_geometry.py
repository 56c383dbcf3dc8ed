"""Static geometry from Python: World.add_mesh and World.add_heightfield.
Balls roll across triangle seams without a vertical velocity jump and rest
on terrain at the height its data gives, bodies settle on meshes as on
planes, kinematic meshes move, and meshes go through pickle and deepcopy."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import tether


def grid(n: int, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat (n × n)-cell square in the x-z plane at y = 0, two triangles a
    cell, wound counter-clockwise seen from above."""
    half = n * cell / 2
    ij = np.array([(i, j) for i in range(n + 1) for j in range(n + 1)], dtype=float)
    vertices = np.column_stack([ij[:, 0] * cell - half, np.zeros(len(ij)), ij[:, 1] * cell - half])
    at = lambda i, j: i * (n + 1) + j  # noqa: E731
    triangles = []
    for i in range(n):
        for j in range(n):
            triangles += [(at(i, j), at(i, j + 1), at(i + 1, j + 1)), (at(i, j), at(i + 1, j + 1), at(i + 1, j))]
    return vertices, np.array(triangles)


def test_add_mesh_and_add_heightfield_make_fixed_or_kinematic_bodies() -> None:
    w = tether.World()
    v, t = grid(2, 1.0)
    mesh = w.add_mesh(v, t, position=(1, 2, 3), friction=0.3, restitution=0.1)
    assert (mesh.kind, mesh.shape, mesh.fixed, mesh.mass) == ("fixed", "mesh", True, math.inf)
    assert mesh.position == (1, 2, 3) and mesh.friction == pytest.approx(0.3) and mesh.restitution == pytest.approx(0.1)
    g = mesh.geometry
    np.testing.assert_array_equal(g["vertices"], v)
    np.testing.assert_array_equal(g["triangles"], t)
    assert g["triangles"].dtype == np.int64 and g["two_sided"] is True
    assert "mesh of 9 vertices and 8 triangles" in repr(mesh)
    heights = np.arange(12, dtype=float).reshape(3, 4)
    field = w.add_heightfield(heights, (8, 0.5, 4), kinematic=True, velocity=(1, 0, 0), rotation=(0, 0.2, 0, 1))
    assert (field.kind, field.shape, field.fixed) == ("kinematic", "heightfield", False)
    np.testing.assert_array_equal(field.geometry["heights"], heights)
    assert field.geometry["scale"] == (8, 0.5, 4)
    # Lists work as arrays do; indices of any integer dtype.
    w.add_mesh([(0, 0, 0), (0, 0, 1), (1, 0, 0)], np.array([[0, 1, 2]], dtype=np.uint16), two_sided=False)
    assert w.bodies()[-1].geometry["two_sided"] is False
    # (Kinematic bodies move only in a World with a dynamic body: a core rule.)
    w.add_sphere(radius=0.1, position=(0, 50, 0))
    w.step(steps=3)
    assert field.position[0] == pytest.approx(3 * w.dt, rel=1e-5)


def test_a_mesh_or_heightfield_cannot_be_dynamic_and_takes_no_mass() -> None:
    w = tether.World()
    v, t = grid(1, 1.0)
    for call in (lambda: w.add_mesh(v, t, mass=1.0), lambda: w.add_mesh(v, t, fixed=True), lambda: w.add_heightfield(np.zeros((2, 2)), (1, 1, 1), density=1.0)):
        with pytest.raises(TypeError):
            call()  # type: ignore[call-arg]
    assert w.bodies() == []


def roll(w: tether.World, r: float, direction: tuple[float, float, float], speed: float) -> tuple[float, float]:
    """Rests a ball on flat ground (top at y = 0) for a second, rolls it
    without slipping for a second; the largest |vertical velocity| and
    |height change| while rolling."""
    d = np.asarray(direction) / np.linalg.norm(direction)
    ball = w.add_sphere(radius=r, position=tuple(-4 * d + (0.013, r, 0.027)))
    w.step(steps=60)
    rest = ball.position[1]
    v = d * speed
    ball.velocity = tuple(v)
    ball.angular_velocity = tuple(np.cross((0, 1, 0), v) / r)
    vy = dy = 0.0
    for _ in range(60):
        w.step()
        vy = max(vy, abs(ball.velocity[1]))
        dy = max(dy, abs(ball.position[1] - rest))
    return vy, dy


@pytest.mark.parametrize("direction", [(1, 0, 0), (1, 0, 1), (1, 0, 0.3)])
@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_a_ball_rolls_across_mesh_seams_without_a_vertical_velocity_jump(direction: tuple[float, float, float], speed: float) -> None:
    # 1 m cells: the ball crosses a triangle edge every few steps. With the
    # edges unsmoothed it jumped at up to 0.47 m/s at 2 m/s (tests/geometry.rs).
    for ground in ("mesh", "heightfield"):
        # Sleeping off: the settled ball would sleep before sinking its slop,
        # and the rest height is measured to 0.1 mm.
        w = tether.World(sleeping=False)
        if ground == "mesh":
            w.add_mesh(*grid(8, 1.0))
        else:
            w.add_heightfield(np.zeros((9, 9)), (8, 1, 8))
        vy, dy = roll(w, 0.25, direction, speed)
        assert vy < 1e-4, f"{ground}: vertical velocity up to {vy} m/s"
        assert dy < 1e-4, f"{ground}: height changed by up to {dy} m"


def test_a_ball_rests_on_a_heightfield_at_the_height_of_its_data() -> None:
    # Bumpy terrain with a plateau at heights[i, j] * sy = 3 * 0.5 = 1.5 m
    # around x = -2, z = 1 (grid point [i, j] at x = (j/(cols-1) - 1/2) sx).
    rows, cols, sx, sy, sz = 21, 31, 15.0, 0.5, 10.0
    x = (np.arange(cols) / (cols - 1) - 0.5) * sx
    z = (np.arange(rows) / (rows - 1) - 0.5) * sz
    xx, zz = np.meshgrid(x, z)
    heights = 2 + np.sin(xx) * np.cos(zz)
    heights[(abs(xx + 2) <= 1.5) & (abs(zz - 1) <= 1.5)] = 3.0
    plane = tether.World()
    plane.add_plane(normal=(0, 1, 0))
    r = 0.4
    reference = plane.add_sphere(radius=r, position=(0, r, 0))
    plane.step(steps=180)
    sink = r - reference.position[1]  # the contact slop, about 1 mm
    w = tether.World()
    origin = np.array([5.0, -1.0, 2.0])
    w.add_heightfield(heights, (sx, sy, sz), position=tuple(origin))
    ball = w.add_sphere(radius=r, position=tuple(origin + (-2.2, 1.5 + r + 0.02, 0.8)))
    w.step(steps=180)
    expected = origin[1] + 3.0 * sy + r
    assert np.linalg.norm(ball.velocity) < 1e-3
    assert ball.position[1] == pytest.approx(expected - sink, abs=1e-4)


@pytest.mark.parametrize("shape", ["box", "capsule", "convex_hull", "sphere"])
def test_bodies_settle_on_a_mesh_at_the_height_they_rest_on_a_plane(shape: str) -> None:
    def drop(ground: str) -> tether.Body:
        w = tether.World()
        if ground == "plane":
            w.add_plane(normal=(0, 1, 0))
        else:
            w.add_mesh(*grid(10, 0.5))
        tilt = (0.05, 0.0, 0.05, 1.0)
        if shape == "box":
            b = w.add_box(half_extents=(0.3, 0.2, 0.25), position=(0.1, 0.25, 0.2), rotation=tilt)
        elif shape == "capsule":
            b = w.add_capsule(radius=0.2, half_height=0.3, position=(0.1, 0.25, 0.2), rotation=(0, 0, 0.7071, 0.7071))
        elif shape == "convex_hull":
            b = w.add_convex_hull([(0, 0.6, 0), (0.5, -0.3, 0.4), (-0.5, -0.3, 0.4), (0, -0.3, -0.5)], position=(0.1, 0.35, 0.2), rotation=tilt)
        else:
            b = w.add_sphere(radius=0.3, position=(0.1, 0.35, 0.2))
        w.step(steps=240)
        return b

    on_plane, on_mesh = drop("plane"), drop("mesh")
    assert np.linalg.norm(on_mesh.velocity) < 5e-3
    np.testing.assert_allclose(on_mesh.position, on_plane.position, atol=0.01)
    assert on_mesh.position[1] == pytest.approx(on_plane.position[1], abs=2e-3)


def test_a_kinematic_mesh_carries_a_box() -> None:
    w = tether.World()
    platform = w.add_mesh(*grid(4, 1.0), kinematic=True)
    box = w.add_box(half_extents=(0.25, 0.25, 0.25), position=(0.3, 0.26, 0.2))
    w.step(steps=30)
    platform.velocity = (0.5, 0, 0)
    w.step(steps=120)
    assert box.velocity[0] == pytest.approx(0.5, abs=1e-3)


def test_worlds_with_meshes_pickle_and_deepcopy_and_continue_bit_for_bit() -> None:
    w = tether.World()
    w.add_mesh(*grid(6, 1.0))
    w.add_heightfield(np.random.default_rng(3).uniform(0, 0.3, size=(7, 9)), (8, 1, 6), position=(10, 0, 0))
    for k in range(6):
        w.add_sphere(radius=0.2, position=(0.3 * k - 1, 0.5 + 0.3 * k, 0.1))
        w.add_box(half_extents=(0.2, 0.15, 0.1), position=(10 + 0.4 * k - 1, 1.0 + 0.3 * k, 0.2))
    w.step(steps=40)
    for other in (pickle.loads(pickle.dumps(w)), copy.deepcopy(w), tether.World.restore(w.snapshot())):
        assert [b.shape for b in other.bodies()] == [b.shape for b in w.bodies()]
        np.testing.assert_array_equal(other.bodies()[1].geometry["heights"], w.bodies()[1].geometry["heights"])
        a, b = copy.deepcopy(w), other
        a.step(steps=30)
        b.step(steps=30)
        assert a.get_state().tobytes() == b.get_state().tobytes()
