"""stats() reports each step's own error figures."""

import math

import pytest

import tether


def test_stats_report_the_steps_errors() -> None:
    w = tether.World(gravity=(0.0, -9.81, 0.0), dt=1 / 60)
    w.add_plane(normal=(0, 1, 0), offset=0.0)
    w.add_box(half_extents=(0.5, 0.5, 0.5), position=(3, 0.5, 0), mass=1.0)
    pivot = w.add_sphere(radius=0.05, position=(0, 4, 0), fixed=True)
    bob = w.add_sphere(radius=0.2, position=(1.5, 4, 0), mass=2.0)
    rope = w.add_distance_constraint(pivot, bob, anchor_a=(0, 0, 0), anchor_b=(0, 0, 0))
    w.step(steps=60)
    s = w.stats()
    for key in ("max_penetration", "max_joint_violation", "max_joint_violation_relative", "max_velocity_residual"):
        assert math.isfinite(s[key]) and s[key] >= 0.0, key
    assert s["substeps"] >= 4
    # The swinging rope is a tree: the direct solver factors it again after
    # each substep moves the bob (the step's start keeps the last one where
    # it still fits), and projects it by Newton steps.
    assert s["joint_factorizations"] >= s["substeps"]
    assert s["joint_newton_steps"] >= 1
    # The resting box overlaps the plane by about the slop, not more.
    assert s["max_penetration"] < 5e-3
    # The rope's violation as the step reports it matches the constraint's own.
    assert abs(s["max_joint_violation"] - rope.violation) < 1e-5
    assert abs(s["max_joint_violation_relative"] - s["max_joint_violation"] / 1.5) < 1e-5


def test_profiling_times_the_stages_and_changes_nothing() -> None:
    def build() -> tether.World:
        w = tether.World()
        w.add_plane(normal=(0, 1, 0))
        for i in range(4):
            w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0.3 * i, 0.5 + 1.1 * i, 0))
        return w

    quiet, profiled = build(), build()
    assert quiet.profiling is False
    profiled.profiling = True
    assert profiled.profiling is True
    quiet.step(steps=20)
    profiled.step(steps=20)
    q, p = quiet.stats()["times"], profiled.stats()["times"]
    assert q["total"] > 0 and all(v == 0 for k, v in q.items() if k != "total")
    assert p["narrow_phase"] > 0 and p["relax"] > 0 and p["integrate"] > 0
    assert [b.position for b in quiet.bodies()] == [b.position for b in profiled.bodies()]
    with pytest.raises(TypeError, match="profiling"):
        profiled.profiling = 1  # type: ignore[assignment]
    assert profiled.profiling is True
