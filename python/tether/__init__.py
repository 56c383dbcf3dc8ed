"""tether: a 3D rigid-body physics engine written in Rust.

    import tether
    w = tether.World(gravity=(0.0, -9.81, 0.0))
    w.add_plane(normal=(0, 1, 0), offset=0.0)
    ball = w.add_sphere(radius=0.5, position=(0, 2, 0), mass=1.0)
    w.step(steps=120)
    print(ball.position, w.positions())

See help(tether.World) for the whole API (bodies, constraints, forces,
scene queries, events, sleeping), help(tether.Body) for what a body takes
(forces, impulses, collision filters, kinematic targets), help(tether.step_many)
for stepping many Worlds in parallel. Submodules, imported on first use:
tether.viz (record a simulation, replay it in a browser, plot it) and
tether.envs (Gymnasium environments; needs the `gym` extra).
"""

from typing import TYPE_CHECKING

from ._tether import Body, Constraint, Contact, Event, RayHit, World, __version__, step_many

__all__ = ["Body", "Constraint", "Contact", "Event", "RayHit", "World", "__version__", "step_many"]


if not TYPE_CHECKING:  # type checkers see the submodules themselves

    def __getattr__(name: str) -> object:
        # tether.viz and tether.envs load on first use, so `import tether`
        # stays light and needs no optional package.
        if name in ("viz", "envs"):
            import importlib

            return importlib.import_module(f".{name}", __name__)
        raise AttributeError(f"module 'tether' has no attribute {name!r}")
