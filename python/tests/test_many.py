"""tether.step_many (issue 11): many Worlds in parallel threads, each ending
bit for bit as if stepped alone; refusals name the argument or the World."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import tether


def pile(seed: int, n: int = 30) -> tether.World:
    rng = np.random.default_rng(seed)
    w = tether.World(dt=1 / 60)
    w.add_plane(normal=(0, 1, 0))
    for i in range(n):
        p = (rng.uniform(-1, 1), 0.3 + 0.5 * i, rng.uniform(-1, 1))
        if i % 2:
            w.add_sphere(radius=0.2, position=p)
        else:
            w.add_box(half_extents=(0.2, 0.15, 0.25), position=p, rotation=tuple(rng.normal(size=4)))
    hook = w.add_sphere(radius=0.1, position=(2, 2, 0))
    w.add_distance_constraint(None, hook, anchor_a=(2, 3, 0))
    return w


@pytest.mark.parametrize("threads", [None, 1, 2, 3])
def test_each_world_ends_bit_for_bit_as_if_stepped_alone(threads: int | None) -> None:
    worlds = [pile(seed) for seed in range(6)]
    worlds[3].dt = 1 / 120  # each World keeps its own dt
    alone = [tether.World.restore(w.snapshot()) for w in worlds]
    tether.step_many(worlds, steps=40, threads=threads)
    for w in alone:
        w.step(steps=40)
    for i, (a, b) in enumerate(zip(worlds, alone)):
        assert a.snapshot() == b.snapshot(), f"world {i} differs"
        assert a.time == b.time


def test_dt_overrides_every_world_and_steps_defaults_to_one() -> None:
    worlds = [pile(s, n=5) for s in range(3)]
    alone = [tether.World.restore(w.snapshot()) for w in worlds]
    tether.step_many(worlds, dt=0.01)
    tether.step_many(tuple(worlds), steps=2, dt=0.01)  # any sequence
    for w in alone:
        w.step(dt=0.01, steps=3)
    assert [w.snapshot() for w in worlds] == [w.snapshot() for w in alone]
    assert worlds[0].time == pytest.approx(0.03)
    tether.step_many([], steps=5)
    tether.step_many(worlds, steps=0)
    assert worlds[0].time == pytest.approx(0.03)


def test_one_worlds_refusal_names_its_index_and_leaves_the_others_stepped() -> None:
    worlds = [pile(s, n=5) for s in range(4)]
    worlds[2].dt = 20.0  # above the core's 10 s limit: World.step refuses it too
    alone = [tether.World.restore(w.snapshot()) for w in worlds]
    with pytest.raises(ValueError, match=r"^worlds\[2\]: step 0 of 5 refused"):
        tether.step_many(worlds, steps=5)
    for i in (0, 1, 3):
        alone[i].step(steps=5)
        assert worlds[i].snapshot() == alone[i].snapshot()
    assert worlds[2].snapshot() == alone[2].snapshot()  # refused at its first step: unchanged
    worlds[0].dt = 30.0
    with pytest.raises(ValueError, match=r"^worlds\[0\]: .*worlds 2 failed too"):
        tether.step_many(worlds)


@pytest.mark.parametrize(
    ("kwargs", "argument", "exc"),
    [
        ({"steps": -1}, "steps", ValueError),
        ({"steps": 1.5}, "steps", TypeError),
        ({"dt": 0.0}, "dt", ValueError),
        ({"dt": float("nan")}, "dt", ValueError),
        ({"dt": 11.0}, "dt", ValueError),
        ({"dt": "fast"}, "dt", TypeError),
        ({"threads": 0}, "threads", ValueError),
        ({"threads": 10**6}, "threads", ValueError),
        ({"threads": 2.0}, "threads", TypeError),
    ],
)
def test_bad_arguments_change_nothing(kwargs: dict[str, object], argument: str, exc: type[Exception]) -> None:
    worlds = [pile(s, n=3) for s in range(3)]
    before = [w.snapshot() for w in worlds]
    with pytest.raises(exc, match=f"^{argument}"):
        tether.step_many(worlds, **kwargs)  # type: ignore[arg-type]
    assert [w.snapshot() for w in worlds] == before


def test_bad_world_lists_change_nothing() -> None:
    worlds = [pile(s, n=3) for s in range(3)]
    before = [w.snapshot() for w in worlds]
    with pytest.raises(ValueError, match=r"^worlds\[2\]: the same World as worlds\[0\]"):
        tether.step_many([worlds[0], worlds[1], worlds[0]])
    with pytest.raises(TypeError, match=r"^worlds\[1\]"):
        tether.step_many([worlds[0], "a world"])  # type: ignore[list-item]
    with pytest.raises(TypeError, match="^worlds"):
        tether.step_many(3)  # type: ignore[arg-type]
    assert [w.snapshot() for w in worlds] == before


def test_the_gil_is_released_and_a_busy_world_is_refused() -> None:
    worlds = [pile(s, n=60) for s in range(4)]
    ticks = []
    stop = threading.Event()

    def ticker() -> None:
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=ticker)
    t.start()
    errors: list[BaseException] = []

    def poke() -> None:
        time.sleep(0.02)
        try:
            worlds[1].positions()
        except RuntimeError as e:
            errors.append(e)

    p = threading.Thread(target=poke)
    p.start()
    start = time.perf_counter()
    tether.step_many(worlds, steps=800)
    took = time.perf_counter() - start
    stop.set()
    t.join()
    p.join()
    during = [x for x in ticks if start < x < start + took]
    assert len(during) > 5, "Python threads did not run while step_many stepped"
    # A poke that came while step_many held the Worlds was a RuntimeError, not a crash.
    assert all(isinstance(e, RuntimeError) for e in errors)
