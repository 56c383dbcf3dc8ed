"""Hinges, sliders, welds and limited ball joints through the Python API:
each holds what it locks, keeps its limits, and its motor does what it
says. Tolerances are stated where they are asserted."""

from __future__ import annotations

import copy
import math
import pickle

import pytest

import tether

DT = 1 / 60


def hinged_rod(w: tether.World, **motor: object) -> tuple[tether.Body, tether.Constraint]:
    """A 1 m, 1 kg rod hinged at its left end to the world point (0, 2, 0), about z."""
    rod = w.add_box(half_extents=(0.5, 0.05, 0.05), position=(0.5, 2.0, 0.0), mass=1.0)
    c = w.add_hinge_constraint(None, rod, (0.0, 2.0, 0.0), (-0.5, 0.0, 0.0), (0, 0, 1), (0, 0, 1), **motor)  # type: ignore[arg-type]
    return rod, c


def test_a_hinge_keeps_its_axis_and_reports_its_angle() -> None:
    """Released horizontal, the rod swings in the hinge's plane for 10 s: axis
    within 1e-4 rad, anchor within 1e-4 m; angle is the rod's turn about z
    (1e-4 rad) and angular_velocity its spin."""
    w = tether.World(dt=DT)
    rod, c = hinged_rod(w)
    assert c.kind == "hinge" and c.translation is None and c.length is None
    for _ in range(600):
        w.step()
        assert c.violation < 1e-4 and c.angular_violation < 1e-4
        x, y, z = rod.position
        assert abs(z) < 1e-4
        assert c.angle == pytest.approx(math.atan2(y - 2.0, x), abs=1e-4)
        assert c.angular_velocity == pytest.approx(rod.angular_velocity[2], abs=1e-5)


def test_hinge_limits_hold_and_the_joint_carries_the_rod() -> None:
    """Limited to ±0.5 rad: the angle stays inside to 1e-3 rad and reaches the
    lower limit. At rest on the limit the hinge carries the rod's weight: its
    impulse per step is m g dt (1%)."""
    w = tether.World(dt=DT)
    rod, c = hinged_rod(w, limits=(-0.5, 0.5), motor_velocity=0.0, motor_max_torque=0.5)
    for _ in range(600):
        w.step()
        assert c.angle is not None and -0.5 - 1e-3 <= c.angle <= 0.5 + 1e-3
    assert c.angle == pytest.approx(-0.5, abs=1e-3)
    assert c.impulse == pytest.approx(9.81 * DT, rel=0.01)
    assert c.angular_impulse > 0


def test_motors_reach_their_speed_and_target() -> None:
    """A velocity motor spins a free wheel to 5 rad/s (0.1%); set_motor
    switches it to a servo that holds an arm at 0.6 rad against gravity
    (1e-3 rad); with no arguments it removes the motor."""
    w = tether.World(gravity=(0, 0, 0), dt=DT)
    wheel = w.add_sphere(radius=0.5, mass=2.0)
    c = w.add_hinge_constraint(None, wheel, (0, 0, 0), (0, 0, 0), (0, 0, 1), (0, 0, 1), motor_velocity=5.0)
    w.step(steps=60)
    assert c.angular_velocity == pytest.approx(5.0, rel=1e-3)
    w = tether.World(dt=DT)
    rod, c = hinged_rod(w)
    c.set_motor(target=0.6)
    w.step(steps=600)
    assert c.angle == pytest.approx(0.6, abs=1e-3)
    c.set_motor()
    w.step(steps=30)
    assert c.angle is not None and c.angle < 0.5  # falls once the motor is gone


def test_a_spring_motor_oscillates_at_its_frequency() -> None:
    """A wheel of inertia I on a spring motor (k, no damping) toward 1 rad,
    from 0, first peaks at pi sqrt(I/k) (3%), near 2 rad."""
    w = tether.World(gravity=(0, 0, 0), dt=DT)
    wheel = w.add_sphere(radius=0.5, mass=2.0)
    inertia, k = 0.4 * 2.0 * 0.25, 2.0
    c = w.add_hinge_constraint(
        None, wheel, (0, 0, 0), (0, 0, 0), (0, 0, 1), (0, 0, 1), motor_target=1.0, motor_stiffness=k
    )
    half_period = math.pi * math.sqrt(inertia / k)
    best = (0.0, 0.0)
    for n in range(1, int(1.5 * half_period / DT)):
        w.step()
        assert c.angle is not None
        if c.angle > best[1]:
            best = (n * DT, c.angle)
    assert best[0] == pytest.approx(half_period, rel=0.03)
    assert best[1] == pytest.approx(2.0, abs=0.05)


def test_a_weld_holds_a_thousand_times_its_weight() -> None:
    """A 1 kg beam welded to the world with a 1,000 kg block welded to its end:
    both welds within 1e-3 m and 1e-3 rad for 10 s."""
    w = tether.World(dt=DT)
    beam = w.add_box(half_extents=(0.5, 0.05, 0.05), position=(0.5, 2.0, 0.0), mass=1.0)
    load = w.add_box(half_extents=(0.1, 0.1, 0.1), position=(1.1, 2.0, 0.0), mass=1000.0)
    welds = [
        w.add_fixed_constraint(None, beam, (0, 2, 0), (-0.5, 0, 0)),
        w.add_fixed_constraint(beam, load, (0.5, 0, 0), (-0.1, 0, 0)),
    ]
    for _ in range(600):
        w.step()
        for c in welds:
            assert c.violation < 1e-3 and c.angular_violation < 1e-3
    assert welds[0].kind == "fixed"


def test_a_slider_moves_along_its_axis_between_its_limits() -> None:
    """A box on a vertical slider falls to its lower limit, -1 m, and rests
    there (1e-3 m), never leaving the axis (1e-4 m) or turning (1e-4 rad)."""
    w = tether.World(dt=DT)
    box = w.add_box(half_extents=(0.2, 0.2, 0.2), position=(0, 3, 0))
    c = w.add_slider_constraint(None, box, (0, 3, 0), (0, 0, 0), (0, 1, 0), limits=(-1.0, 1.0))
    for _ in range(300):
        w.step()
        assert c.translation is not None and c.translation >= -1.0 - 1e-3
        assert c.violation < 1e-4 and c.angular_violation < 1e-4
    assert c.translation == pytest.approx(-1.0, abs=1e-3)
    assert c.velocity == pytest.approx(0.0, abs=1e-2)
    assert c.angle is None


def test_a_limited_ball_joint_keeps_its_cone() -> None:
    """A limb hanging from a ball joint with a 0.4 rad cone, kicked sideways:
    its axis never leaves the cone by more than 1e-3 rad."""
    w = tether.World(dt=DT)
    limb = w.add_capsule(radius=0.08, half_height=0.3, position=(0, 1.6, 0), velocity=(3, 0, 1))
    c = w.add_ball_constraint(None, limb, (0, 2, 0), (0, 0.4, 0), cone_limit=0.4, twist_limits=(-0.3, 0.3))
    widest = 0.0
    for _ in range(600):
        w.step()
        qx, qy, qz, qw = limb.rotation
        # The limb's local -y axis in the world, against straight down.
        down_y = -(1 - 2 * (qx * qx + qz * qz))
        swing = math.acos(max(-1.0, min(1.0, -down_y)))
        widest = max(widest, swing)
        assert swing < 0.4 + 1e-3
    assert widest > 0.39 and c.violation < 1e-4


def test_joints_survive_pickle_and_deepcopy() -> None:
    """A world with every kind steps on identically after pickle and deepcopy."""
    w = tether.World(dt=DT)
    rod, _ = hinged_rod(w, limits=(-1.0, 1.0), motor_target=0.3, motor_stiffness=20.0, motor_damping=1.0, motor_max_torque=50.0)
    b = w.add_box(half_extents=(0.5, 0.05, 0.05), position=(1.5, 2.0, 0.0))
    w.add_slider_constraint(rod, b, (0.5, 0, 0), (-0.5, 0, 0), (1, 0, 0), limits=(-0.1, 0.1))
    c = w.add_box(half_extents=(0.5, 0.05, 0.05), position=(2.5, 2.0, 0.0))
    w.add_fixed_constraint(b, c, (0.5, 0, 0), (-0.5, 0, 0))
    w.step(steps=20)
    for other in (pickle.loads(pickle.dumps(w)), copy.deepcopy(w)):
        w2 = copy.deepcopy(w)
        w2.step(steps=30)
        other.step(steps=30)
        assert [x.position for x in other.bodies()] == [x.position for x in w2.bodies()]
        assert [k.kind for k in other.constraints()] == ["hinge", "slider", "fixed"]


def test_bad_joint_arguments_raise_naming_them() -> None:
    """Each bad argument raises ValueError naming it, and adds nothing."""
    w = tether.World()
    rod = w.add_box(half_extents=(0.5, 0.05, 0.05))
    hinge = lambda **kw: w.add_hinge_constraint(None, rod, (0, 0, 0), (0, 0, 0), kw.pop("axis", (0, 0, 1)), (0, 0, 1), **kw)
    cases = [
        ("axis_a", dict(axis=(0, 0, 0))),
        ("limits", dict(limits=(1.0, -1.0))),
        ("motor_max_torque", dict(motor_velocity=1.0, motor_max_torque=-1.0)),
        ("motor_max_torque", dict(motor_max_torque=5.0)),
        ("motor_stiffness", dict(motor_stiffness=5.0)),
        ("motor_stiffness", dict(motor_velocity=1.0, motor_stiffness=5.0)),
        ("motor_target", dict(motor_target=math.nan)),
    ]
    for name, kw in cases:
        with pytest.raises(ValueError, match=name):
            hinge(**kw)
    with pytest.raises(ValueError, match="cone_limit"):
        w.add_ball_constraint(None, rod, (0, 0, 0), (0, 0, 0), cone_limit=0.0)
    with pytest.raises(ValueError, match="twist_limits"):
        w.add_ball_constraint(None, rod, (0, 0, 0), (0, 0, 0), twist_limits=(0.5, 0.1))
    with pytest.raises(ValueError, match="motor_max_force"):
        w.add_slider_constraint(None, rod, (0, 0, 0), (0, 0, 0), (1, 0, 0), motor_velocity=1.0, motor_max_force=0.0)
    with pytest.raises(ValueError, match="rotation_a"):
        w.add_fixed_constraint(None, rod, (0, 0, 0), (0, 0, 0), rotation_a=(0, 0, 0, 0))
    assert w.constraints() == []
    weld = w.add_fixed_constraint(None, rod, (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="motor"):
        weld.set_motor(velocity=1.0)
