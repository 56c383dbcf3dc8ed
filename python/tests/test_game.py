"""The game-facing API (issue 9), asserted against physics: forces and
impulses, scene queries, collision filters, sensors, events, sleeping,
kinematic targets, and their persistence; bad input refused by name."""

from __future__ import annotations

import copy
import math
import pickle
from typing import Any, Callable

import numpy as np
import pytest

import tether

DT = 1 / 60
F32 = 1e-6


def space() -> tether.World:
    return tether.World(gravity=(0, 0, 0))


def close(a: Any, b: Any, tol: float = 1e-5) -> bool:
    return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=tol, atol=tol))


# --- forces and impulses -------------------------------------------------------------------


def test_an_impulse_gives_j_over_m_and_the_spin_of_its_lever_arm() -> None:
    w = space()
    # A 2 kg unit cube: I = m (1 + 1) / 12 = 1/3 about every axis.
    c = w.add_box(half_extents=(0.5, 0.5, 0.5), mass=2.0)
    c.apply_impulse((3.0, -1.0, 4.0))
    assert close(c.velocity, (1.5, -0.5, 2.0))
    assert c.angular_velocity == (0.0, 0.0, 0.0)
    # J = (0, 0, 1) at the +x face: r × J = (0, -0.5, 0), Δω = 3 (0, -0.5, 0).
    c.apply_impulse((0.0, 0.0, 1.0), point=(0.5, 0.0, 0.0))
    assert close(c.velocity, (1.5, -0.5, 2.5))
    assert close(c.angular_velocity, (0.0, -1.5, 0.0))
    c.apply_angular_impulse((1.0, 0.0, 0.0))
    assert close(c.angular_velocity, (3.0, -1.5, 0.0))


def test_a_force_integrates_to_f_t_over_m_and_is_cleared_after_each_step() -> None:
    w = space()
    b = w.add_sphere(radius=0.5, mass=4.0)
    for _ in range(60):
        b.apply_force((8.0, 0.0, -2.0))
        w.step()
    assert close(b.velocity, (8.0 / 4.0, 0.0, -2.0 / 4.0), 1e-5)
    w.step(steps=10)
    assert close(b.velocity, (2.0, 0.0, -0.5), 1e-5), "no force: the velocity stays"
    # A torque: ω = τ t / I with I = 2/5 m r² = 0.4.
    b.apply_torque((0.0, 0.4, 0.0))
    w.step(dt=0.25)
    assert close(b.angular_velocity, (0.0, 0.25, 0.0), 1e-5)


def test_apply_forces_pushes_many_bodies_at_once() -> None:
    w = space()
    bodies = [w.add_sphere(radius=0.2, position=(i, 0, 0), mass=1.0 + i) for i in range(5)]
    forces = np.array([[1.0 + i, 0.0, 0.0] for i in range(5)])
    w.apply_forces(bodies, forces)
    w.step(dt=0.5)
    for i, b in enumerate(bodies):
        assert close(b.velocity, ((1.0 + i) * 0.5 / (1.0 + i), 0.0, 0.0))
    # The same body twice gets both forces.
    w.apply_forces([bodies[0], bodies[0]], [[1, 0, 0], [1, 0, 0]])
    w.step(dt=0.5)
    assert close(bodies[0].velocity, (1.5, 0.0, 0.0))


def test_forces_on_fixed_and_kinematic_bodies_and_bad_values_are_refused() -> None:
    w = space()
    fixed = w.add_box(half_extents=(1, 1, 1), fixed=True)
    kinematic = w.add_sphere(radius=0.5, kinematic=True, position=(5, 0, 0))
    b = w.add_sphere(radius=0.5, position=(-5, 0, 0))
    blob = w.snapshot()
    for body in (fixed, kinematic):
        for call in (lambda: body.apply_force((1, 0, 0)), lambda: body.apply_impulse((1, 0, 0)),
                     lambda: body.apply_torque((1, 0, 0)), lambda: body.apply_angular_impulse((1, 0, 0))):
            with pytest.raises(ValueError):
                call()
    with pytest.raises(ValueError, match="fixed"):
        fixed.apply_force((1, 0, 0))
    for bad in ((math.nan, 0, 0), (math.inf, 0, 0), (1e30, 0, 0)):
        with pytest.raises(ValueError, match="force"):
            b.apply_force(bad)
        with pytest.raises(ValueError, match="point"):
            b.apply_impulse((1, 0, 0), point=(bad[0], 0, 0))
    with pytest.raises(ValueError, match="impulse"):
        b.apply_impulse((1e9, 0, 0))  # 1e9 N·s on a 524 kg ball: beyond the 1e5 m/s limit
    with pytest.raises(ValueError, match="force"):
        b.apply_force((1, 2))
    with pytest.raises(ValueError, match=r"bodies\[1\]"):
        w.apply_forces([b, fixed], [[1, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match=r"forces\[0\]"):
        w.apply_forces([b], [[math.nan, 0, 0]])
    with pytest.raises(ValueError, match="forces"):
        w.apply_forces([b], [[1, 0, 0], [1, 0, 0]])
    assert w.snapshot() == blob, "the refusals changed nothing"


# --- scene queries -------------------------------------------------------------------------


def test_a_ray_hits_the_nearest_surface_at_the_right_distance_and_normal() -> None:
    w = space()
    far = w.add_sphere(radius=1.0, position=(10, 0, 0), fixed=True)
    near = w.add_box(half_extents=(0.5, 2, 2), position=(5, 0, 0), fixed=True)
    hit = w.cast_ray((0, 0, 0), (2, 0, 0))
    assert isinstance(hit, tether.RayHit)
    assert hit.body == near
    assert hit.distance == pytest.approx(4.5, abs=1e-5)
    assert close(hit.normal, (-1, 0, 0)) and close(hit.point, (4.5, 0, 0))
    assert w.cast_ray((0, 0, 0), (1, 0, 0), exclude=near).body == far  # type: ignore[union-attr]
    assert w.cast_ray((0, 0, 0), (1, 0, 0), exclude=[near]).distance == pytest.approx(9.0, abs=1e-5)  # type: ignore[union-attr]
    assert w.cast_ray((0, 0, 0), (1, 0, 0), max_distance=4.0) is None
    assert w.cast_ray((0, 0, 0), (-1, 0, 0)) is None
    # Against a tilted plane: height / cos.
    g = w.add_plane(normal=(0, 1, 1), offset=-3.0)
    n = np.array([0, 1, 1]) / math.sqrt(2)
    d = np.array([0.0, -1.0, 0.0])
    hit = w.cast_ray((0, 0, 0), d)
    assert hit is not None and hit.body == g
    assert hit.distance == pytest.approx(3.0 / abs(n @ d), rel=1e-5)
    assert close(hit.normal, n)


def test_masks_choose_what_a_query_sees() -> None:
    w = space()
    a = w.add_sphere(radius=0.5, position=(3, 0, 0), fixed=True, groups=0b01)
    b = w.add_sphere(radius=0.5, position=(6, 0, 0), fixed=True, groups=0b10)
    assert w.cast_ray((0, 0, 0), (1, 0, 0)).body == a  # type: ignore[union-attr]
    assert w.cast_ray((0, 0, 0), (1, 0, 0), mask=0b10).body == b  # type: ignore[union-attr]
    assert w.cast_ray((0, 0, 0), (1, 0, 0), mask=0b100) is None
    assert a.groups == 0b01 and a.mask == 0xFFFFFFFF


def test_cast_rays_matches_cast_ray_and_returns_numpy_arrays() -> None:
    w = space()
    rng = np.random.default_rng(4)
    bodies = [w.add_sphere(radius=0.5 + rng.random(), position=tuple(rng.uniform(-10, 10, 3)), fixed=True) for _ in range(60)]
    origins = rng.uniform(-15, 15, (500, 3))
    dirs = rng.normal(size=(500, 3))
    distances, ids, normals = w.cast_rays(origins, dirs, max_distance=30.0)
    assert distances.shape == (500,) and distances.dtype == np.float64
    assert ids.shape == (500,) and ids.dtype == np.int64
    assert normals.shape == (500, 3) and normals.dtype == np.float64
    by_id = {b.id: b for b in bodies}
    hits = 0
    for i in range(500):
        one = w.cast_ray(tuple(origins[i]), tuple(dirs[i]), max_distance=30.0)
        if one is None:
            assert math.isinf(distances[i]) and ids[i] == -1 and not normals[i].any()
        else:
            hits += 1
            assert by_id[int(ids[i])] == one.body
            assert distances[i] == one.distance and tuple(normals[i]) == one.normal
    assert hits > 50
    empty = w.cast_rays(np.zeros((0, 3)), np.zeros((0, 3)))
    assert [a.shape for a in empty] == [(0,), (0,), (0, 3)]


def test_a_sphere_cast_stops_where_the_sphere_first_touches() -> None:
    w = space()
    ball = w.add_sphere(radius=1.0, position=(10, 0, 0), fixed=True)
    hit = w.cast_sphere((0, 0, 0), 0.5, (1, 0, 0))
    assert hit is not None and hit.body == ball
    assert hit.distance == pytest.approx(8.5, abs=1e-3)
    assert close(hit.normal, (-1, 0, 0), 1e-3) and close(hit.point, (9, 0, 0), 1e-3)
    # Offset 1.2 from the line: touches when the centres are 1.5 apart.
    hit = w.cast_sphere((0, 1.2, 0), 0.5, (1, 0, 0))
    assert hit is not None and hit.distance == pytest.approx(10 - math.sqrt(1.5**2 - 1.2**2), abs=1e-3)
    assert w.cast_ray((0, 1.2, 0), (1, 0, 0)) is None


def test_overlap_queries_list_bodies_in_add_order() -> None:
    w = space()
    ground = w.add_plane(normal=(0, 1, 0))
    a = w.add_box(half_extents=(1, 0.5, 1), position=(0, 0.5, 0), fixed=True)
    b = w.add_sphere(radius=1.0, position=(1.5, 0.5, 0), fixed=True)
    assert w.bodies_at((0.8, 0.4, 0)) == [a, b]
    assert w.bodies_at((0.2, -0.1, 0)) == [ground]
    assert w.bodies_in_box((-5, 0.2, -5), (5, 5, 5)) == [a, b]
    assert w.bodies_in_box((-5, -1, -5), (5, 5, 5)) == [ground, a, b]


def test_queries_follow_bodies_as_they_move_come_and_go() -> None:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    ball = w.add_sphere(radius=0.5, position=(0, 10, 0))
    assert w.cast_ray((0, 20, 0), (0, -1, 0)).body == ball  # type: ignore[union-attr]
    w.step(steps=240)
    hit = w.cast_ray((0, 20, 0), (0, -1, 0))
    assert hit is not None and hit.body == ball and hit.distance == pytest.approx(19.0, abs=0.01)
    ball.position = (5, 0.5, 0)
    assert w.cast_ray((0, 20, 0), (0, -1, 0)).body != ball  # type: ignore[union-attr]
    box = w.add_box(half_extents=(1, 1, 1), position=(0, 5, 0), fixed=True)
    assert w.cast_ray((0, 20, 0), (0, -1, 0)).body == box  # type: ignore[union-attr]
    w.remove_body(box)
    assert w.cast_ray((0, 20, 0), (0, -1, 0)).distance == pytest.approx(20.0, abs=1e-4)  # type: ignore[union-attr]


def test_bad_queries_are_refused_by_name() -> None:
    w, other = space(), space()
    b = w.add_sphere(radius=1.0, fixed=True)
    foreign = other.add_sphere(radius=1.0)
    for d in ((0, 0, 0), (math.nan, 0, 0), (math.inf, 0, 0)):
        with pytest.raises(ValueError, match="direction"):
            w.cast_ray((5, 0, 0), d)
        with pytest.raises(ValueError, match="direction"):
            w.cast_sphere((5, 0, 0), 0.5, d)
    with pytest.raises(ValueError, match="max_distance"):
        w.cast_ray((5, 0, 0), (1, 0, 0), max_distance=-1.0)
    with pytest.raises(ValueError, match="mask"):
        w.cast_ray((5, 0, 0), (1, 0, 0), mask=-1)
    with pytest.raises(ValueError, match="exclude"):
        w.cast_ray((5, 0, 0), (1, 0, 0), exclude=foreign)
    with pytest.raises(ValueError, match="radius"):
        w.cast_sphere((5, 0, 0), 0.0, (1, 0, 0))
    with pytest.raises(ValueError, match=r"directions\[1\]"):
        w.cast_rays([[0, 0, 0], [0, 0, 0]], [[1, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="directions"):
        w.cast_rays([[0, 0, 0]], [[1, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match="origins"):
        w.cast_rays([[0, 0]], [[1, 0, 0]])
    with pytest.raises(ValueError, match="hi"):
        w.bodies_in_box((1, 1, 1), (0, 0, 0))
    with pytest.raises(ValueError, match="point"):
        w.bodies_at((math.nan, 0, 0))
    assert b.sleeping is False


# --- filters, sensors, events --------------------------------------------------------------


def test_masked_pairs_never_touch() -> None:
    w = tether.World()
    floor = w.add_plane(normal=(0, 1, 0))
    player = w.add_sphere(radius=0.5, position=(0, 0.5, 0), groups=1, mask=~2 & 0xFFFFFFFF)
    debris = w.add_box(half_extents=(0.2, 0.2, 0.2), position=(0, 3, 0), groups=2)
    seen = []
    for _ in range(120):
        w.step()
        seen += [(e.body_a, e.body_b) for e in w.events()]
        assert not any({c.body_a, c.body_b} == {player, debris} for c in w.contacts())
    assert (player, debris) not in seen and (debris, player) not in seen
    assert debris.position[1] == pytest.approx(0.2, abs=0.01), "it fell through the player onto the floor"
    # Writable: the debris now refuses the floor too, and falls through it.
    debris.mask = 0
    w.step(steps=30)
    assert debris.position[1] < -0.5
    assert any(e.kind == "end" and {e.body_a, e.body_b} == {floor, debris} for e in w.events())
    with pytest.raises(ValueError, match="mask"):
        debris.mask = 1 << 32
    with pytest.raises(ValueError, match="groups"):
        w.add_sphere(radius=0.5, groups=-1)


def test_begin_and_end_fire_once_each_in_order() -> None:
    w = tether.World()
    floor = w.add_plane(normal=(0, 1, 0))
    ball = w.add_sphere(radius=0.5, position=(0, 3, 0), mass=1.0)
    events: list[tuple[int, tether.Event]] = []
    for i in range(90):
        w.step()
        events += [(i, e) for e in w.events()]
    assert len(events) == 1
    e = events[0][1]
    assert isinstance(e, tether.Event)
    assert (e.kind, e.body_a, e.body_b, e.sensor) == ("begin", floor, ball, False)
    assert e.impulse == pytest.approx(math.sqrt(2 * 9.81 * 2.5), rel=0.3), "about m v at impact"
    ball.velocity = (0, 5, 0)
    w.step(steps=10)
    kinds = [(e.kind, e.body_a, e.body_b) for e in w.events()]
    assert kinds == [("end", floor, ball)], "one end, across the steps of one step() call"


def test_contact_impulse_is_the_step_total() -> None:
    # A resting 1 kg ball: m g dt = 0.164 N·s over the step (0.041 per substep before).
    w = tether.World(sleeping=False)
    w.add_plane(normal=(0, 1, 0))
    w.add_sphere(radius=0.5, position=(0, 0.5, 0), mass=1.0)
    w.step(steps=60)
    total = sum(c.impulse for c in w.contacts())
    assert total == pytest.approx(9.81 * DT, rel=0.01)


def test_a_sensor_never_pushes_and_reports_overlaps() -> None:
    def fall(with_sensor: bool) -> tuple[list[tuple[float, float, float]], list[tuple[str, bool, float]], tether.World]:
        w = tether.World()
        if with_sensor:
            trigger = w.add_box(half_extents=(2, 0.5, 2), position=(0, 3, 0), fixed=True, sensor=True)
            assert trigger.sensor
        ball = w.add_sphere(radius=0.5, position=(0, 8, 0), mass=1.0)
        path, events = [], []
        for _ in range(90):
            w.step()
            path.append(ball.position)
            events += [(e.kind, e.sensor, e.impulse) for e in w.events()]
        return path, events, w
    free, none, _ = fall(False)
    path, events, w = fall(True)
    assert path == free, "the sensor never pushed"
    assert none == [] and events == [("begin", True, 0.0), ("end", True, 0.0)]
    assert w.contacts() == []


def test_a_kinematic_trigger_sees_what_it_sweeps_and_overlaps_are_listed() -> None:
    w = tether.World(gravity=(0, 0, 0))
    target = w.add_sphere(radius=0.5, position=(0, 0, 0), fixed=True)
    trigger = w.add_box(half_extents=(0.3, 0.3, 0.3), position=(-3, 0, 0), kinematic=True, sensor=True, velocity=(3, 0, 0))
    w.step(steps=50)  # 2.5 m on: the box's centre is 0.5 m from the sphere's
    assert w.sensor_overlaps() == [(trigger, target)]
    w.remove_body(target)
    w.step()
    e = w.events()
    assert len(e) == 1 and e[0].kind == "end" and e[0].body_b.id == target.id
    assert "removed" in repr(e[0].body_b)


# --- sleeping ------------------------------------------------------------------------------


def stack(n: int = 4, **options: Any) -> tuple[tether.World, list[tether.Body]]:
    w = tether.World(**options)
    w.add_plane(normal=(0, 1, 0))
    return w, [w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0, 0.5 + i, 0), mass=1.0) for i in range(n)]


def settle(w: tether.World, bodies: list[tether.Body], limit: int = 600) -> int:
    for i in range(limit):
        w.step()
        if all(b.sleeping for b in bodies):
            return i
    raise AssertionError("did not fall asleep")


def test_a_settled_stack_falls_asleep_and_wakes_when_hit() -> None:
    w, boxes = stack()
    assert tether.World().config["sleeping"] is True, "sleeping is the default"
    settle(w, boxes)
    assert w.stats()["awake_bodies"] == len(boxes)  # the step in which they fell asleep ran them
    before = w.positions().copy()
    w.step(steps=60)
    assert w.stats()["awake_bodies"] == 0 and w.stats()["sleeping_bodies"] == 4
    assert (w.positions() == before).all(), "asleep: not moved by a bit"
    brick = w.add_box(half_extents=(0.25, 0.25, 0.25), position=(-3, 3.5, 0), velocity=(8, 1, 0), mass=2.0)
    for _ in range(30):
        w.step()
        if not boxes[0].sleeping:
            break
    assert not any(b.sleeping for b in boxes), "the whole stack woke"
    assert w.stats()["islands_woken"] == 1
    settle(w, [*boxes, brick], 1200)


def test_wake_sleep_and_what_wakes_a_body() -> None:
    w, boxes = stack(3)
    settle(w, boxes)
    boxes[0].apply_force((0, 0, 0))
    assert boxes[0].sleeping, "a zero force wakes nothing"
    boxes[2].apply_impulse((0.1, 0, 0))
    assert not any(b.sleeping for b in boxes)
    boxes[1].sleep()
    assert all(b.sleeping for b in boxes)
    boxes[1].wake()
    assert not any(b.sleeping for b in boxes)
    boxes[0].sleep()
    boxes[0].velocity = (0, 0, 0)
    assert not boxes[2].sleeping
    floor = w.bodies()[0]
    with pytest.raises(ValueError):
        floor.sleep()
    boxes[0].sleep()
    w.remove_body(floor)
    assert not any(b.sleeping for b in boxes), "removing what they rest on wakes them"
    w2 = tether.World(sleeping=False)
    b = w2.add_sphere(radius=0.5)
    w2.step(steps=120)
    assert not b.sleeping


# --- kinematic targets ---------------------------------------------------------------------


def test_set_next_pose_moves_a_kinematic_body_there_pushing_what_it_meets() -> None:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0), friction=0.2)
    paddle = w.add_box(half_extents=(0.1, 0.5, 1.0), position=(-1, 0.5, 0), kinematic=True)
    crate = w.add_box(half_extents=(0.4, 0.4, 0.4), position=(0, 0.4, 0), friction=0.2)
    for i in range(1, 61):
        x = -1.0 + 2.0 * DT * i
        paddle.set_next_pose((x, 0.5, 0))
        w.step()
        assert paddle.position == pytest.approx((x, 0.5, 0), abs=F32)
    assert paddle.velocity == (0.0, 0.0, 0.0), "at rest once there"
    assert crate.position[0] > 1.45
    paddle.set_next_pose((0, 2, 0), rotation=(0, 0, math.sin(0.25), math.cos(0.25)))
    w.step()
    assert close(paddle.rotation, (0, 0, math.sin(0.25), math.cos(0.25)))
    with pytest.raises(ValueError, match="position"):
        crate.set_next_pose((0, 0, 0))
    with pytest.raises(ValueError, match="rotation"):
        paddle.set_next_pose((0, 0, 0), rotation=(0, 0, 0, 0))


# --- persistence ---------------------------------------------------------------------------


def rich_world() -> tuple[tether.World, dict[str, tether.Body]]:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0), groups=1)
    b = {
        "resting": w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0, 0.5, 0)),
        "filtered": w.add_sphere(radius=0.3, position=(3, 2, 0), groups=4, mask=~8 & 0xFFFFFFFF),
        "sensor": w.add_box(half_extents=(1, 1, 1), position=(-4, 1, 0), fixed=True, sensor=True),
        "pushed": w.add_sphere(radius=0.4, position=(-4, 4, 0)),
        "kinematic": w.add_sphere(radius=0.4, position=(6, 1, 0), kinematic=True),
    }
    w.step(steps=90)
    b["pushed"].apply_force((3.0, 0.0, 1.0), point=(-4, 4.2, 0))
    b["kinematic"].set_next_pose((6.2, 1, 0))
    return w, b


@pytest.mark.parametrize("copier", [
    lambda w: tether.World.restore(w.snapshot()),
    lambda w: pickle.loads(pickle.dumps(w)),
    copy.deepcopy,
], ids=["restore", "pickle", "deepcopy"])
def test_snapshots_carry_forces_sleep_filters_sensors_and_targets(copier: Callable[[tether.World], tether.World]) -> None:
    w, bodies = rich_world()
    assert bodies["resting"].sleeping
    c = copier(w)
    assert c.snapshot() == w.snapshot()
    cb = {k: next(x for x in c.bodies() if x.id == v.id) for k, v in bodies.items()}
    assert cb["resting"].sleeping and cb["sensor"].sensor
    assert (cb["filtered"].groups, cb["filtered"].mask) == (4, ~8 & 0xFFFFFFFF)
    for _ in range(60):
        w.step()
        c.step()
        assert (w.positions() == c.positions()).all() and (w.velocities() == c.velocities()).all()
        assert [(e.kind, e.body_a.id, e.body_b.id, e.sensor, e.impulse) for e in w.events()] == \
            [(e.kind, e.body_a.id, e.body_b.id, e.sensor, e.impulse) for e in c.events()]
    assert c.snapshot() == w.snapshot()


def test_a_removal_pending_in_a_snapshot_still_ends_its_pairs() -> None:
    w, bodies = rich_world()
    w.step(steps=30)
    w.remove_body(bodies["pushed"])
    c = pickle.loads(pickle.dumps(w))
    w.step()
    c.step()
    ours = [(e.kind, e.body_a.id, e.body_b.id) for e in w.events()]
    theirs = [(e.kind, e.body_a.id, e.body_b.id) for e in c.events()]
    assert ours == theirs and any(k == "end" and bodies["pushed"].id in (a, b) for k, a, b in ours)


def test_events_and_ray_hits_have_reprs_and_stats_name_the_new_stages() -> None:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    w.add_sphere(radius=0.5, position=(0, 0.6, 0))
    w.step(steps=15)  # it falls 0.1 m in 0.14 s
    e = w.events()[0]
    assert repr(e).startswith("Event(begin")
    assert repr(w.cast_ray((0, 5, 0), (0, -1, 0))).startswith("RayHit(")
    s = w.stats()
    for key in ("awake_bodies", "sleeping_bodies", "islands_woken", "islands_slept", "solved_manifolds", "sensor_pairs", "overlaps", "events"):
        assert key in s, key
    for key in ("sensors", "events", "sleep"):
        assert key in s["times"]
