"""Physical truths through the Python API, each with a stated tolerance."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

import tether


@pytest.mark.parametrize("substeps", [1, 4])
def test_falling_sphere_matches_the_closed_form(substeps: int) -> None:
    """Semi-implicit Euler with substep h = dt/substeps, from rest:
        v_k = v_{k-1} + g h,   y_k = y_{k-1} + h v_k,
    so after n substeps (t = n h)
        v_n = g t,   y_n = y0 + g h² n(n+1)/2 = y0 + ½ g t² + ½ g h t.
    The scheme's error against the exact ½ g t² is exactly ½ g h t; the test
    checks that too, which pins both the integrator and the substep count.

    Tolerance 1e-3 m, from the f32 rounding of the core over the longest run
    (120 steps, y from 30 m to 10 m, |v| < 20 m/s, n = 480, h = 1/240 s):
    each velocity update rounds by at most ½ ulp(20) = 9.5e-7 m/s, an error
    the position integrates as at most h·n²/2·9.5e-7 = 4.6e-4 m; each of the
    120 position updates rounds by at most ½ ulp(30) = 9.5e-7 m, 1.1e-4 m in
    all; the rest (products, the per-step displacement) is below 1e-5 m. The
    worst case, 5.8e-4 m, is inside 1e-3 m, which is still 40 times finer than
    the ½ g h t = 0.04 m effect checked.
    """
    g, dt, y0 = 9.81, 1 / 60, 30.0
    w = tether.World(gravity=(0.0, -g, 0.0), dt=dt, substeps=substeps)
    s = w.add_sphere(radius=0.5, position=(0.0, y0, 0.0), mass=1.0)
    # The core's inputs, as the f32 values it computes with.
    g32, dt32 = float(np.float32(g)), float(np.float32(dt))
    h = dt32 / substeps
    done = 0
    for steps in (1, 10, 120):
        w.step(steps=steps - done)
        done = steps
        n = steps * substeps
        t = n * h
        assert w.time == pytest.approx(t, rel=1e-6)
        discrete = y0 - g32 * h * h * n * (n + 1) / 2
        closed_form = y0 - 0.5 * g32 * t * t
        y = s.position[1]
        assert y == pytest.approx(discrete, abs=1e-3)
        assert closed_form - y == pytest.approx(0.5 * g32 * h * t, abs=1e-3)
        # v_n = g t, with at most n·9.5e-7 m/s of rounding.
        assert s.velocity[1] == pytest.approx(-g32 * t, abs=5e-4)
        assert s.position[0] == 0.0 and s.position[2] == 0.0


def test_a_sphere_comes_to_rest_on_a_plane() -> None:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    s = w.add_sphere(radius=0.5, position=(0, 2, 0), mass=1.0)
    w.step(steps=180)
    # Resting on the plane (speculative contacts may leave it a few mm off).
    assert s.position[1] == pytest.approx(0.5, abs=5e-3)
    assert np.linalg.norm(s.velocity) < 1e-2


def test_a_tilted_plane_offset_puts_the_surface_where_asked() -> None:
    n = np.array([0.0, 3.0, 4.0]) / 5.0
    w = tether.World(gravity=tuple(-9.81 * n))  # gravity straight into the plane
    w.add_plane(normal=(0, 3, 4), offset=2.0)
    s = w.add_sphere(radius=0.25, position=tuple(n * 4.0), mass=1.0)
    w.step(steps=240)
    # The centre settles one radius above the plane n·x = 2.
    assert float(n @ np.array(s.position)) == pytest.approx(2.25, abs=5e-3)


def swing_pendulum(direct_joints: bool) -> tuple[float, float, float, list[float]]:
    """A point bob on a rigid 2 m rod released horizontally, swung for 10 s.
    Returns the worst constraint error, the largest energy gain and loss (as
    fractions of m g L) and the times the bob passed under the pivot."""
    g, L, m = 9.81, 2.0, 1.0
    w = tether.World(gravity=(0, -g, 0), direct_joints=direct_joints)
    pivot = np.array([0.0, 5.0, 0.0])
    bob = w.add_sphere(radius=0.1, position=(L, 5.0, 0.0), mass=m)
    rod = w.add_distance_constraint(None, bob, anchor_a=tuple(pivot))
    assert rod.length == pytest.approx(L, rel=1e-6)
    e0 = m * g * 5.0
    worst, gain, loss = 0.0, 0.0, 0.0
    crossings: list[float] = []
    prev_x = L
    for _ in range(600):
        w.step()
        p = np.array(bob.position)
        v = np.array(bob.velocity)
        measured = abs(float(np.linalg.norm(p - pivot)) - L)
        assert rod.violation == pytest.approx(measured, abs=1e-5)
        worst = max(worst, measured)
        de = (0.5 * m * float(v @ v) + m * g * p[1] - e0) / (m * g * L)
        gain, loss = max(gain, de), max(loss, -de)
        if (prev_x > 0) != (p[0] > 0):
            # Linear interpolation of the crossing time inside the step.
            frac = prev_x / (prev_x - p[0])
            crossings.append(w.time - w.dt * (1 - frac))
        prev_x = p[0]
    return worst / L, gain, loss, crossings


@pytest.mark.parametrize("direct_joints", [True, False], ids=["direct", "iterative"])
def test_pendulum_keeps_its_length(direct_joints: bool) -> None:
    """The issue's bound: the constraint error stays below 1e-3 of the length
    at every step of 10 s."""
    worst, gain, _, _ = swing_pendulum(direct_joints)
    assert worst < 1e-3
    # A passive joint cannot add energy beyond the scheme's O(h ω) wobble (below).
    assert gain < 0.02


@pytest.mark.parametrize(
    "direct_joints",
    [
        True,
        False,
    ],
    ids=["direct", "iterative"],
)
def test_pendulum_keeps_its_energy_and_period(direct_joints: bool) -> None:
    """Energy: semi-implicit Euler makes it oscillate by O(h ω) of m g L
    (h = 1/240 s, ω = √(g/L) = 2.2/s: 1 %), and a rigid passive joint should
    neither add nor remove more, so within 2 % either way over 10 s.
    Period: a 90° pendulum has T = 4 √(L/g) K(sin 45°), K = 1.8540747. The
    period falls 0.23 % per 1 % of energy lost (dK/dk = 1.20 at k = sin 45°),
    so 0.5 % for 2 %, plus the timing of the crossings (interpolated where the
    bob moves fastest, x nearly linear): 1 % in all."""
    _, gain, loss, crossings = swing_pendulum(direct_joints)
    assert gain < 0.02 and loss < 0.02, (gain, loss)
    period = 4 * math.sqrt(2.0 / 9.81) * 1.8540747
    assert len(crossings) >= 5
    assert 2 * float(np.mean(np.diff(crossings))) == pytest.approx(period, rel=0.01)
    assert crossings[0] == pytest.approx(period / 4, rel=0.01)


def test_a_spring_constraint_oscillates_at_its_frequency() -> None:
    """A 1 kg bob on a soft distance constraint (hertz=1, no damping), no
    gravity, stretched 0.1 m: a spring of period 1 s. The zero crossings of
    the stretch are timed within a step; 1 % allows the integrator's
    frequency shift (O((ω h)²) for ω = 2π, h = 1/240: 0.1 %) and the shift
    from the numerical damping of the soft (implicit) spring."""
    w = tether.World(gravity=(0, 0, 0))
    bob = w.add_sphere(radius=0.1, position=(1.1, 0, 0), mass=1.0)
    j = w.add_distance_constraint(None, bob, anchor_a=(0, 0, 0), length=1.0, hertz=1.0, damping_ratio=0.0)
    crossings: list[float] = []
    prev = 0.1
    for _ in range(240):
        w.step()
        stretch = bob.position[0] - 1.0
        if (prev > 0) != (stretch > 0):
            crossings.append(w.time - w.dt * (1 - prev / (prev - stretch)))
        prev = stretch
    assert len(crossings) >= 6
    assert 2 * float(np.mean(np.diff(crossings))) == pytest.approx(1.0, rel=0.01)
    assert j.length == 1.0


def test_restitution_sets_the_rebound_speed() -> None:
    """A ball dropped from 1 m above a plane hits it at v = √(2 g · 1 m) =
    4.43 m/s and should leave at e·v. The solver applies restitution to the
    approach speed it sees at the start of the contact step, short of v by at
    most g·dt, and gravity takes up to g·dt off the rebound within that step,
    so the first upward speed lies in [e(v − g dt) − g dt, e v]. With e = 0
    nothing bounces (at most the 0.05 m/s a push-out of overlap may leave)."""
    g, dt = 9.81, 1 / 60
    v = math.sqrt(2 * g * 1.0)
    for e in (0.0, 0.5, 0.8):
        w = tether.World(gravity=(0, -g, 0), dt=dt)
        w.add_plane(normal=(0, 1, 0), restitution=e)
        s = w.add_sphere(radius=0.2, position=(0, 1.2, 0), restitution=e, mass=1.0)
        rebound, hit = 0.0, False
        for _ in range(90):
            w.step()
            vy = s.velocity[1]
            hit |= vy < -1.0
            if hit:
                rebound = max(rebound, vy)
        if e == 0.0:
            assert rebound < 0.05
        else:
            assert e * (v - g * dt) - g * dt <= rebound <= e * v, (e, rebound)


def grid_of_spheres(n_side: int = 10, radius: float = 0.2) -> tether.World:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    for i in range(n_side):
        for j in range(n_side):
            for k in range(n_side):
                # A small per-layer shift keeps the columns from balancing exactly.
                w.add_sphere(radius=radius, position=(i * 0.5 + 0.01 * k, 0.5 + k * 0.5, j * 0.5), mass=1.0)
    return w


def test_a_thousand_bodies_step_a_hundred_times_in_one_call() -> None:
    w = grid_of_spheres()
    assert len(w.bodies()) == 1001
    start = time.perf_counter()
    w.step(steps=100)
    elapsed = time.perf_counter() - start
    print(f"1000 spheres, 100 steps: {elapsed:.3f} s ({elapsed * 10:.2f} ms/step)")
    assert w.time == pytest.approx(100 * w.dt, rel=1e-6)
    pos = w.positions()[1:]
    assert pos.shape == (1000, 3) and np.isfinite(pos).all()
    r = 0.2
    # Nothing fell through the plane and no pair sank deep into another.
    assert pos[:, 1].min() > r - 0.05
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert d.min() > 2 * r - 0.05
    # Everything fell: the lowest layer started at 0.5 and gravity pulled for 1.67 s.
    assert pos[:, 1].max() < 5.0
    assert len(w.contacts()) > 500


def test_step_with_steps_equals_repeated_single_steps() -> None:
    a, b = grid_of_spheres(4), grid_of_spheres(4)
    a.step(steps=50)
    for _ in range(50):
        b.step()
    assert a.positions().tobytes() == b.positions().tobytes()
    assert a.velocities().tobytes() == b.velocities().tobytes()
    assert a.time == b.time


def test_step_releases_the_gil() -> None:
    """A Python thread keeps running while step(steps=...) runs in Rust: it
    records timestamps strictly inside the call, which it could not do if the
    call held the GIL (the thread would be stopped for the whole call)."""
    w = grid_of_spheres(6)
    stamps: list[float] = []
    stop = threading.Event()

    def ticker() -> None:
        while not stop.is_set():
            stamps.append(time.perf_counter())
            time.sleep(0.001)

    thread = threading.Thread(target=ticker)
    thread.start()
    try:
        time.sleep(0.02)
        t0 = time.perf_counter()
        w.step(steps=1500)
        t1 = time.perf_counter()
    finally:
        stop.set()
        thread.join()
    assert t1 - t0 > 0.05, "the scene is too small to tell"
    inside = [s for s in stamps if t0 + 0.01 < s < t1 - 0.01]
    assert len(inside) >= 5


def test_other_threads_get_an_error_not_a_crash_while_a_world_steps() -> None:
    w = grid_of_spheres(6)
    body = w.bodies()[5]
    errors: list[BaseException] = []
    done = threading.Event()

    def poke() -> None:
        while not done.is_set():
            try:
                body.position
            except RuntimeError as e:  # the World is busy stepping
                errors.append(e)
            time.sleep(0.0005)

    thread = threading.Thread(target=poke)
    thread.start()
    try:
        w.step(steps=150)
    finally:
        done.set()
        thread.join()
    # The thread ran while the World stepped, and was told so each time.
    assert errors and all("busy" in str(e) for e in errors)
    assert np.isfinite(w.positions()).all()


def test_a_body_lifted_off_its_support_falls_freely() -> None:
    """A sphere resting on a plane, moved 100 m up: nothing touches it any
    more, so one step later it has fallen like any free body, v = g·dt."""
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    s = w.add_sphere(radius=0.5, position=(0, 0.5, 0), mass=1.0)
    w.step(steps=60)
    s.position = (0, 100, 0)
    s.velocity = (0, 0, 0)
    w.step()
    assert w.contacts() == []
    assert s.velocity[1] == pytest.approx(-9.81 * w.dt, rel=1e-5)
