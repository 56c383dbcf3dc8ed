# Type stubs for the extension module tether._tether (crates/tether-py).
# python/tests/test_api.py checks that each class here lists exactly the
# public members the module has.

import math
from typing import Any, Iterable, Literal, Optional, Sequence, TypedDict, Union, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Unpack

# A vector argument: any sequence of numbers, or a numpy array.
_Vec3 = Union[Sequence[float], npt.NDArray[Any]]
_Quat = Union[Sequence[float], npt.NDArray[Any]]
_Tuple3 = tuple[float, float, float]
_Tuple4 = tuple[float, float, float, float]
_Array = npt.NDArray[np.float64]
# Rows of numbers: an (N, 3) or (N, 4) array, or a sequence of rows.
_Rows = Union[Sequence[Sequence[float]], npt.NDArray[Any]]

__version__: str

class _BodyOptions(TypedDict, total=False):
    """The keyword-only options every add_* but add_plane takes."""

    position: Optional[_Vec3]
    rotation: Optional[_Quat]
    velocity: Optional[_Vec3]
    angular_velocity: Optional[_Vec3]
    mass: Optional[float]
    density: Optional[float]
    fixed: bool
    kinematic: bool
    friction: Optional[float]
    restitution: Optional[float]
    linear_damping: Optional[float]
    angular_damping: Optional[float]
    gravity_scale: Optional[float]
    groups: int
    mask: int
    sensor: bool

def step_many(
    worlds: Iterable[World], *, steps: int = 1, dt: Optional[float] = None, threads: Optional[int] = None
) -> None:
    """Steps independent Worlds in parallel threads, with the GIL released."""

@final
class World:
    """A physics world: bodies, constraints and the step that moves them."""

    def __init__(
        self,
        *,
        gravity: Optional[_Vec3] = None,
        dt: Optional[float] = None,
        substeps: Optional[int] = None,
        iterations: Optional[int] = None,
        relax_iterations: Optional[int] = None,
        contact_hertz: Optional[float] = None,
        contact_damping_ratio: Optional[float] = None,
        joint_hertz: Optional[float] = None,
        joint_damping_ratio: Optional[float] = None,
        max_contact_push_speed: Optional[float] = None,
        restitution_threshold: Optional[float] = None,
        linear_slop: Optional[float] = None,
        contact_margin: Optional[float] = None,
        warm_starting: Optional[bool] = None,
        max_linear_speed: Optional[float] = None,
        direct_joints: Optional[bool] = None,
        sleeping: Optional[bool] = None,
        sleep_speed: Optional[float] = None,
        sleep_time: Optional[float] = None,
    ) -> None: ...
    @property
    def time(self) -> float:
        """Simulated time so far, in seconds."""
    @property
    def profiling(self) -> bool:
        """Whether steps measure their stage times into stats()["times"] (off by default; "total" always)."""
    @profiling.setter
    def profiling(self, value: bool) -> None: ...
    @property
    def dt(self) -> float:
        """The default step length in seconds."""
    @dt.setter
    def dt(self, value: float) -> None: ...
    @property
    def gravity(self) -> _Tuple3:
        """Gravitational acceleration in m/s²."""
    @gravity.setter
    def gravity(self, value: _Vec3) -> None: ...
    @property
    def config(self) -> dict[str, Any]:
        """The solver settings in force, as World keyword options."""
    def add_plane(
        self,
        normal: _Vec3,
        offset: float = 0.0,
        *,
        friction: Optional[float] = None,
        restitution: Optional[float] = None,
        groups: int = 0xFFFFFFFF,
        mask: int = 0xFFFFFFFF,
        sensor: bool = False,
    ) -> Body:
        """Adds a fixed half-space bounded by the plane n·x = offset."""
    def add_sphere(self, radius: float, **options: Unpack[_BodyOptions]) -> Body:
        """Adds a sphere."""
    def add_box(self, half_extents: _Vec3, **options: Unpack[_BodyOptions]) -> Body:
        """Adds a box with the given half side lengths."""
    def add_capsule(self, radius: float, half_height: float, **options: Unpack[_BodyOptions]) -> Body:
        """Adds a capsule along the body's local y axis."""
    def add_convex_hull(
        self,
        points: Union[Sequence[_Vec3], npt.NDArray[Any]],
        **options: Unpack[_BodyOptions],
    ) -> Body:
        """Adds the convex hull of points."""
    def add_mesh(
        self,
        vertices: Union[Sequence[_Vec3], npt.NDArray[Any]],
        triangles: Union[Sequence[Sequence[int]], npt.NDArray[Any]],
        *,
        position: Optional[_Vec3] = None,
        rotation: Optional[_Quat] = None,
        velocity: Optional[_Vec3] = None,
        angular_velocity: Optional[_Vec3] = None,
        kinematic: bool = False,
        friction: Optional[float] = None,
        restitution: Optional[float] = None,
        two_sided: bool = True,
        groups: int = 0xFFFFFFFF,
        mask: int = 0xFFFFFFFF,
        sensor: bool = False,
    ) -> Body:
        """Adds a fixed (or kinematic) triangle mesh: vertices (N, 3), triangles (M, 3) indices."""
    def add_heightfield(
        self,
        heights: Union[Sequence[Sequence[float]], npt.NDArray[Any]],
        scale: _Vec3,
        *,
        position: Optional[_Vec3] = None,
        rotation: Optional[_Quat] = None,
        velocity: Optional[_Vec3] = None,
        angular_velocity: Optional[_Vec3] = None,
        kinematic: bool = False,
        friction: Optional[float] = None,
        restitution: Optional[float] = None,
        groups: int = 0xFFFFFFFF,
        mask: int = 0xFFFFFFFF,
        sensor: bool = False,
    ) -> Body:
        """Adds a fixed (or kinematic) heightfield: heights (rows, cols) over sx by sz metres, times sy."""
    def add_distance_constraint(
        self,
        a: Optional[Body],
        b: Body,
        anchor_a: Optional[_Vec3] = None,
        anchor_b: Optional[_Vec3] = None,
        length: Optional[float] = None,
        *,
        hertz: Optional[float] = None,
        damping_ratio: Optional[float] = None,
        collide_connected: bool = False,
    ) -> Constraint:
        """Keeps two anchors (body-local) at a distance."""
    def add_ball_constraint(
        self,
        a: Optional[Body],
        b: Body,
        anchor_a: Optional[_Vec3] = None,
        anchor_b: Optional[_Vec3] = None,
        *,
        cone_limit: Optional[float] = None,
        twist_limits: Optional[tuple[float, float]] = None,
        axis_b: Optional[_Vec3] = None,
        collide_connected: bool = False,
    ) -> Constraint:
        """Makes two anchors (body-local) coincide; optionally a swing cone and a twist range, rad."""
    def add_hinge_constraint(
        self,
        a: Optional[Body],
        b: Body,
        anchor_a: _Vec3,
        anchor_b: _Vec3,
        axis_a: _Vec3,
        axis_b: _Vec3,
        *,
        limits: Optional[tuple[float, float]] = None,
        motor_velocity: Optional[float] = None,
        motor_target: Optional[float] = None,
        motor_max_torque: Optional[float] = None,
        motor_stiffness: Optional[float] = None,
        motor_damping: Optional[float] = None,
        collide_connected: bool = False,
    ) -> Constraint:
        """A revolute joint about axis_a (in a) and axis_b (in b), with optional angle limits and motor."""
    def add_slider_constraint(
        self,
        a: Optional[Body],
        b: Body,
        anchor_a: _Vec3,
        anchor_b: _Vec3,
        axis_a: _Vec3,
        *,
        limits: Optional[tuple[float, float]] = None,
        motor_velocity: Optional[float] = None,
        motor_target: Optional[float] = None,
        motor_max_force: Optional[float] = None,
        motor_stiffness: Optional[float] = None,
        motor_damping: Optional[float] = None,
        collide_connected: bool = False,
    ) -> Constraint:
        """A prismatic joint along axis_a (in a), with optional translation limits and motor."""
    def add_fixed_constraint(
        self,
        a: Optional[Body],
        b: Body,
        anchor_a: _Vec3,
        anchor_b: _Vec3,
        *,
        rotation_a: Optional[_Quat] = None,
        rotation_b: Optional[_Quat] = None,
        collide_connected: bool = False,
    ) -> Constraint:
        """A weld: all six degrees of freedom locked."""
    def remove_body(self, body: Body) -> None:
        """Removes a body and the constraints attached to it."""
    def remove_constraint(self, constraint: Constraint) -> None:
        """Removes a constraint."""
    def step(self, *, dt: Optional[float] = None, steps: int = 1) -> None:
        """Advances the world by steps steps of dt, with the GIL released; an
        island a step blows up is put back (see quarantined())."""
    def bodies(self) -> list[Body]:
        """The bodies, in add order."""
    def constraints(self) -> list[Constraint]:
        """The constraints, in add order."""
    def positions(self) -> _Array:
        """Positions, float64 array (N, 3), in add order."""
    def rotations(self) -> _Array:
        """Rotations (x, y, z, w), float64 array (N, 4), in add order."""
    def velocities(self) -> _Array:
        """Linear velocities, float64 array (N, 3), in add order."""
    def angular_velocities(self) -> _Array:
        """Angular velocities, float64 array (N, 3), in add order."""
    def set_positions(self, positions: _Rows, *, bodies: Optional[Sequence[Body]] = None) -> None:
        """Sets positions from an (N, 3) array, in bodies() order or that of bodies."""
    def set_rotations(self, rotations: _Rows, *, bodies: Optional[Sequence[Body]] = None) -> None:
        """Sets rotations (x, y, z, w) from an (N, 4) array."""
    def set_velocities(self, velocities: _Rows, *, bodies: Optional[Sequence[Body]] = None) -> None:
        """Sets linear velocities from an (N, 3) array."""
    def set_angular_velocities(self, angular_velocities: _Rows, *, bodies: Optional[Sequence[Body]] = None) -> None:
        """Sets angular velocities from an (N, 3) array."""
    def get_state(self) -> _Array:
        """Positions, rotations, velocities, angular velocities: one flat array of 13·N."""
    def set_state(self, state: Union[Sequence[float], npt.NDArray[Any]]) -> None:
        """Writes a get_state() array back."""
    def contacts(self) -> list[Contact]:
        """Contact points of the last step."""
    def stats(self) -> dict[str, Any]:
        """Counts and timings of the last step (awake_bodies, sleeping_bodies,
        islands_woken, islands_slept, pairs_tested, solved_manifolds,
        sensor_pairs, overlaps, events, ...), the substeps it took, the direct
        joint solver's work (joint_factorizations, joint_newton_steps), its own
        error figures (max_penetration, max_joint_violation,
        max_joint_violation_relative, max_velocity_residual); "quarantined"
        counts the bodies the quarantine put back in the last step() call;
        "times" holds seconds per stage, all but "total" 0 unless profiling."""
    def apply_forces(self, bodies: Sequence[Body], forces: _Rows) -> None:
        """Applies an (N, 3) array of forces to N bodies for the next step."""
    def cast_ray(
        self,
        origin: _Vec3,
        direction: _Vec3,
        *,
        max_distance: float = math.inf,
        mask: int = 0xFFFFFFFF,
        exclude: Union[Body, Sequence[Body], None] = None,
    ) -> Optional[RayHit]:
        """The first body a ray hits, or None."""
    def cast_rays(
        self, origins: _Rows, directions: _Rows, *, max_distance: float = math.inf, mask: int = 0xFFFFFFFF
    ) -> tuple[_Array, npt.NDArray[np.int64], _Array]:
        """A batch of rays: (distances (N,), body_ids (N,), normals (N, 3))."""
    def cast_sphere(
        self,
        origin: _Vec3,
        radius: float,
        direction: _Vec3,
        *,
        max_distance: float = math.inf,
        mask: int = 0xFFFFFFFF,
        exclude: Union[Body, Sequence[Body], None] = None,
    ) -> Optional[RayHit]:
        """The first body a moving sphere touches, or None."""
    def bodies_at(self, point: _Vec3) -> list[Body]:
        """Bodies whose shapes contain the point, in add order."""
    def bodies_in_box(self, lo: _Vec3, hi: _Vec3) -> list[Body]:
        """Bodies whose bounding boxes overlap the box, in add order."""
    def events(self) -> list[Event]:
        """Begin and end events of the last step() call, in order."""
    def sensor_overlaps(self) -> list[tuple[Body, Body]]:
        """(sensor, Body) pairs overlapping now."""
    def quarantined(self) -> list[dict[str, Any]]:
        """Islands the last step() call put back because a step left a body
        non-finite or beyond tether's limits: dicts of reason (str), cause
        (Body) and bodies (list[Body])."""
    def snapshot(self) -> bytes:
        """The whole state as bytes."""
    @staticmethod
    def restore(blob: bytes) -> World:
        """A new World from snapshot() bytes."""
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...
    def __reduce__(self) -> tuple[type[World], tuple[()], bytes]: ...

@final
class Body:
    """A body of a World."""

    @property
    def position(self) -> _Tuple3:
        """Position of the body origin, m."""
    @position.setter
    def position(self, value: _Vec3) -> None: ...
    @property
    def rotation(self) -> _Tuple4:
        """Orientation quaternion (x, y, z, w)."""
    @rotation.setter
    def rotation(self, value: _Quat) -> None: ...
    @property
    def velocity(self) -> _Tuple3:
        """Linear velocity, m/s."""
    @velocity.setter
    def velocity(self, value: _Vec3) -> None: ...
    @property
    def angular_velocity(self) -> _Tuple3:
        """Angular velocity, rad/s, world frame."""
    @angular_velocity.setter
    def angular_velocity(self, value: _Vec3) -> None: ...
    @property
    def mass(self) -> float:
        """Mass in kg (inf if fixed or kinematic)."""
    @property
    def id(self) -> int:
        """Unique in its World, in add order."""
    @property
    def fixed(self) -> bool:
        """True for a body that never moves."""
    @property
    def kind(self) -> str:
        """"dynamic", "fixed" or "kinematic"."""
    @property
    def shape(self) -> str:
        """"sphere", "box", "capsule", "plane", "convex_hull", "mesh" or "heightfield"."""
    @property
    def geometry(self) -> dict[str, Any]:
        """The shape's dimensions."""
    @property
    def friction(self) -> float:
        """Friction coefficient."""
    @property
    def restitution(self) -> float:
        """Coefficient of restitution."""
    @property
    def world(self) -> World:
        """The World this body was created in."""
    @property
    def groups(self) -> int:
        """Collision groups (bits) the body belongs to."""
    @groups.setter
    def groups(self, value: int) -> None: ...
    @property
    def mask(self) -> int:
        """Collision groups (bits) the body collides with."""
    @mask.setter
    def mask(self, value: int) -> None: ...
    @property
    def sensor(self) -> bool:
        """True for a sensor (never pushes or is pushed; reports overlaps)."""
    @sensor.setter
    def sensor(self, value: bool) -> None: ...
    @property
    def sleeping(self) -> bool:
        """True while the body sleeps."""
    def apply_force(self, force: _Vec3, *, point: Optional[_Vec3] = None) -> None:
        """Adds a force (N, world frame) for the next step, at point (default the centre of mass)."""
    def apply_torque(self, torque: _Vec3) -> None:
        """Adds a torque (N·m, world frame) for the next step."""
    def apply_impulse(self, impulse: _Vec3, *, point: Optional[_Vec3] = None) -> None:
        """Changes the velocity at once by impulse/mass (and the spin by its lever arm)."""
    def apply_angular_impulse(self, impulse: _Vec3) -> None:
        """Changes the angular velocity at once by I⁻¹ impulse."""
    def wake(self) -> None:
        """Wakes the body's island."""
    def sleep(self) -> None:
        """Puts the body's island to sleep now."""
    def set_next_pose(self, position: _Vec3, rotation: Optional[_Quat] = None) -> None:
        """A kinematic body's pose at the end of the next step."""
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...

@final
class RayHit:
    """What a ray or a moving sphere hit first."""

    @property
    def body(self) -> Body:
        """The Body hit."""
    @property
    def point(self) -> _Tuple3:
        """The point hit, on the body's surface."""
    @property
    def normal(self) -> _Tuple3:
        """The body's outward unit normal there."""
    @property
    def distance(self) -> float:
        """How far along the direction, m."""

@final
class Event:
    """A pair of bodies that started or stopped touching."""

    @property
    def kind(self) -> Literal["begin", "end"]:
        """"begin" or "end"."""
    @property
    def body_a(self) -> Body:
        """The first Body (the sensor, for a sensor pair)."""
    @property
    def body_b(self) -> Body:
        """The second Body."""
    @property
    def sensor(self) -> bool:
        """Whether a sensor is involved."""
    @property
    def impulse(self) -> float:
        """Largest normal impulse over the step it began, N·s (0 for sensors and ends)."""

@final
class Constraint:
    """A constraint between two bodies, or a body and the world."""

    @property
    def id(self) -> int:
        """Unique in its World, in add order."""
    @property
    def kind(self) -> str:
        """"distance", "ball", "hinge", "slider" or "fixed"."""
    @property
    def angle(self) -> Optional[float]:
        """A hinge's angle, rad; None for other kinds."""
    @property
    def angular_velocity(self) -> Optional[float]:
        """A hinge's angular velocity, rad/s; None for other kinds."""
    @property
    def translation(self) -> Optional[float]:
        """A slider's translation, m; None for other kinds."""
    @property
    def velocity(self) -> Optional[float]:
        """A slider's velocity, m/s; None for other kinds."""
    @property
    def impulse(self) -> float:
        """Size of the linear impulse over the last step, N s."""
    @property
    def angular_impulse(self) -> float:
        """Size of the rotational rows' angular impulse over the last step, N m s."""
    @property
    def angular_violation(self) -> float:
        """How far the rotation is from satisfied, rad."""
    def set_motor(
        self,
        *,
        velocity: Optional[float] = None,
        target: Optional[float] = None,
        max_force: Optional[float] = None,
        stiffness: Optional[float] = None,
        damping: Optional[float] = None,
    ) -> None:
        """Sets, changes or removes a hinge's or slider's motor."""
    @property
    def body_a(self) -> Optional[Body]:
        """The first Body, or None for the world."""
    @property
    def body_b(self) -> Body:
        """The second Body."""
    @property
    def length(self) -> Optional[float]:
        """Rest length of a distance constraint, m."""
    @property
    def anchors(self) -> tuple[_Tuple3, _Tuple3]:
        """The anchors in world coordinates."""
    @property
    def violation(self) -> float:
        """How far from satisfied, m."""
    @property
    def world(self) -> World:
        """The World this constraint was created in."""
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...

@final
class Contact:
    """A contact point found by the last step."""

    @property
    def body_a(self) -> Body:
        """The first Body; the normal points away from it."""
    @property
    def body_b(self) -> Body:
        """The second Body."""
    @property
    def point(self) -> _Tuple3:
        """Contact point on body_a's surface."""
    @property
    def normal(self) -> _Tuple3:
        """Unit normal from body_a to body_b."""
    @property
    def depth(self) -> float:
        """Penetration depth, m (> 0 overlapping)."""
    @property
    def impulse(self) -> float:
        """Normal impulse applied over the whole step, N·s."""
