//! `tether.Body`, `tether.Constraint` and `tether.Contact`: small views that
//! name something inside a World. A Body or Constraint holds its World and the
//! World's identity at creation, so every access first checks that it still
//! belongs to that World and is still in it.

use crate::convert::{core_err, integer, opt_vec3, quat, tuple3, tuple4, vec3, Tuple3, Tuple4, BODY_RENAMES};
use crate::world::{describe_shape, kind_name, shape_kind, PyWorld};
use numpy::ndarray::Array2;
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tether::{BodyHandle, BodyKind, BodyState, CollisionFilter, JointHandle, JointType, Shape};

/// A body of a World, returned by World.add_*. Its state is read and written
/// through properties (tuples of floats); a Body of a removed body, or of
/// another World, raises ValueError when used. Bodies compare equal when they
/// name the same body of the same World.
#[pyclass(name = "Body", module = "tether", frozen)]
pub struct PyBody {
    pub(crate) world: Py<PyWorld>,
    pub(crate) uid: u64,
    pub(crate) handle: BodyHandle,
    pub(crate) id: u64,
}

/// The error for touching a World while another thread steps it (step holds
/// it mutably with the GIL released).
fn busy<E>(_: E) -> PyErr {
    pyo3::exceptions::PyRuntimeError::new_err("World is busy: another thread is inside World.step")
}

impl PyBody {
    /// Runs `f` on the live body's World and handle.
    fn with<R>(&self, py: Python<'_>, f: impl FnOnce(&PyWorld, BodyHandle) -> PyResult<R>) -> PyResult<R> {
        let w = self.world.bind(py).try_borrow().map_err(busy)?;
        let h = w.live_body(self)?;
        f(&w, h)
    }

    fn with_mut<R>(&self, py: Python<'_>, f: impl FnOnce(&mut PyWorld, BodyHandle) -> PyResult<R>) -> PyResult<R> {
        let mut w = self.world.bind(py).try_borrow_mut().map_err(busy)?;
        let h = w.live_body(self)?;
        f(&mut w, h)
    }

    fn state(&self, py: Python<'_>) -> PyResult<BodyState> {
        self.with(py, |w, h| w.core.body(h).map_err(|e| core_err(e, &[])))
    }
}

#[pymethods]
impl PyBody {
    /// Position of the body origin (x, y, z) in metres. Assignable (a
    /// teleport: velocities are kept).
    #[getter]
    fn get_position(&self, py: Python<'_>) -> PyResult<Tuple3> {
        Ok(tuple3(self.state(py)?.position))
    }

    #[setter]
    fn set_position(&self, py: Python<'_>, value: Bound<'_, PyAny>) -> PyResult<()> {
        let p = vec3(&value, "position")?;
        self.with_mut(py, |w, h| w.core.set_position(h, p).map_err(|e| core_err(e, &[])))
    }

    /// Orientation as a unit quaternion (x, y, z, w). Assignable; a
    /// non-unit quaternion is normalised.
    #[getter]
    fn get_rotation(&self, py: Python<'_>) -> PyResult<Tuple4> {
        Ok(tuple4(self.state(py)?.rotation))
    }

    #[setter]
    fn set_rotation(&self, py: Python<'_>, value: Bound<'_, PyAny>) -> PyResult<()> {
        let q = quat(&value, "rotation")?;
        self.with_mut(py, |w, h| w.core.set_rotation(h, q).map_err(|e| core_err(e, &[])))
    }

    /// Linear velocity of the centre of mass (x, y, z) in m/s. Assignable,
    /// except on fixed bodies.
    #[getter]
    fn get_velocity(&self, py: Python<'_>) -> PyResult<Tuple3> {
        Ok(tuple3(self.state(py)?.linear_velocity))
    }

    #[setter]
    fn set_velocity(&self, py: Python<'_>, value: Bound<'_, PyAny>) -> PyResult<()> {
        let v = vec3(&value, "velocity")?;
        self.with_mut(py, |w, h| w.core.set_linear_velocity(h, v).map_err(|e| core_err(e, BODY_RENAMES)))
    }

    /// Angular velocity (x, y, z) in rad/s, world frame. Assignable, except
    /// on fixed bodies.
    #[getter]
    fn get_angular_velocity(&self, py: Python<'_>) -> PyResult<Tuple3> {
        Ok(tuple3(self.state(py)?.angular_velocity))
    }

    #[setter]
    fn set_angular_velocity(&self, py: Python<'_>, value: Bound<'_, PyAny>) -> PyResult<()> {
        let v = vec3(&value, "angular_velocity")?;
        self.with_mut(py, |w, h| w.core.set_angular_velocity(h, v).map_err(|e| core_err(e, BODY_RENAMES)))
    }

    /// Mass in kg; inf for fixed and kinematic bodies.
    #[getter]
    fn mass(&self, py: Python<'_>) -> PyResult<f64> {
        Ok(f64::from(self.state(py)?.mass))
    }

    /// The body's id: unique in its World, in add order, never reused (kept
    /// by snapshots).
    #[getter]
    fn id(&self) -> u64 {
        self.id
    }

    /// True for a fixed body (one that never moves).
    #[getter]
    fn fixed(&self, py: Python<'_>) -> PyResult<bool> {
        Ok(self.state(py)?.kind == BodyKind::Fixed)
    }

    /// "dynamic", "fixed" or "kinematic".
    #[getter]
    fn kind(&self, py: Python<'_>) -> PyResult<&'static str> {
        Ok(kind_name(self.state(py)?.kind))
    }

    /// "sphere", "box", "capsule", "plane", "convex_hull", "mesh" or
    /// "heightfield".
    #[getter]
    fn shape(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with(py, |w, h| Ok(shape_kind(w.core.shape(h).map_err(|e| core_err(e, &[]))?)))
    }

    /// The shape's dimensions as a dict: radius (sphere), half_extents (box),
    /// radius and half_height (capsule), normal (plane), points (convex
    /// hull); vertices (float64 array (N, 3)), triangles (int64 array
    /// (M, 3)) and two_sided (mesh); heights (float64 array (rows, cols))
    /// and scale (heightfield). Arrays are copies.
    #[getter]
    fn geometry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.with(py, |w, h| {
            let shape = w.core.shape(h).map_err(|e| core_err(e, &[]))?;
            let d = PyDict::new(py);
            match shape {
                Shape::Sphere { radius } => d.set_item("radius", f64::from(*radius))?,
                Shape::Cuboid { half_extents } => d.set_item("half_extents", tuple3(*half_extents))?,
                Shape::Plane { normal } => d.set_item("normal", tuple3(*normal))?,
                Shape::Capsule { radius, half_height } => {
                    d.set_item("radius", f64::from(*radius))?;
                    d.set_item("half_height", f64::from(*half_height))?;
                }
                Shape::ConvexHull { points } => {
                    d.set_item("points", points.iter().map(|&p| tuple3(p)).collect::<Vec<_>>())?
                }
                Shape::TriMesh { vertices, triangles, two_sided } => {
                    let v: Vec<f64> = vertices.iter().flat_map(|p| p.to_array()).map(f64::from).collect();
                    let t: Vec<i64> = triangles.iter().flatten().map(|&i| i64::from(i)).collect();
                    let v = Array2::from_shape_vec((vertices.len(), 3), v).expect("N rows of 3");
                    let t = Array2::from_shape_vec((triangles.len(), 3), t).expect("M rows of 3");
                    d.set_item("vertices", PyArray2::from_owned_array(py, v))?;
                    d.set_item("triangles", PyArray2::from_owned_array(py, t))?;
                    d.set_item("two_sided", *two_sided)?;
                }
                Shape::HeightField { heights, rows, cols, scale } => {
                    let grid = heights.iter().map(|&x| f64::from(x)).collect();
                    let grid = Array2::from_shape_vec((*rows, *cols), grid).expect("rows × cols heights");
                    d.set_item("heights", PyArray2::from_owned_array(py, grid))?;
                    d.set_item("scale", tuple3(*scale))?;
                }
            }
            Ok(d)
        })
    }

    /// Coulomb friction coefficient.
    #[getter]
    fn friction(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w, h| Ok(f64::from(w.core.material(h).map_err(|e| core_err(e, &[]))?.0)))
    }

    /// Coefficient of restitution.
    #[getter]
    fn restitution(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w, h| Ok(f64::from(w.core.material(h).map_err(|e| core_err(e, &[]))?.1)))
    }

    /// The World this body was created in.
    #[getter]
    fn world(&self, py: Python<'_>) -> Py<PyWorld> {
        self.world.clone_ref(py)
    }

    /// Applies a force (x, y, z) in N, world frame, for the next step only:
    /// it accumulates with other forces until World.step, which clears it.
    /// point is a world point (x, y, z) where it acts (default: the centre
    /// of mass); off the centre it also turns the body. Wakes a sleeping
    /// body (a non-zero force keeps it awake).
    ///
    /// Raises ValueError naming `force` for a fixed or kinematic body, a
    /// non-finite force or a total beyond tether's limit, and `point` for a
    /// non-finite point; nothing changes then.
    #[pyo3(signature = (force, *, point = None))]
    fn apply_force(&self, py: Python<'_>, force: Bound<'_, PyAny>, point: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let f = vec3(&force, "force")?;
        let p = opt_vec3(point.as_ref(), "point")?;
        self.with_mut(py, |w, h| w.core.apply_force(h, f, p).map_err(|e| core_err(e, &[])))
    }

    /// Applies a torque (x, y, z) in N·m, world frame, for the next step
    /// only (accumulated, then cleared by World.step). Wakes a sleeping body.
    ///
    /// Raises ValueError naming `torque` for a fixed or kinematic body or a
    /// non-finite torque.
    fn apply_torque(&self, py: Python<'_>, torque: Bound<'_, PyAny>) -> PyResult<()> {
        let t = vec3(&torque, "torque")?;
        self.with_mut(py, |w, h| w.core.apply_torque(h, t).map_err(|e| core_err(e, &[])))
    }

    /// Applies an impulse (x, y, z) in N·s, world frame, at once: the
    /// velocity changes by impulse/mass, and, at a world point off the centre
    /// of mass, the angular velocity by I⁻¹ (r × impulse). Wakes a sleeping
    /// body.
    ///
    /// Raises ValueError naming `impulse` for a fixed or kinematic body, a
    /// non-finite impulse or one that would exceed tether's speed limit, and
    /// `point` for a non-finite point; nothing changes then.
    #[pyo3(signature = (impulse, *, point = None))]
    fn apply_impulse(&self, py: Python<'_>, impulse: Bound<'_, PyAny>, point: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let j = vec3(&impulse, "impulse")?;
        let p = opt_vec3(point.as_ref(), "point")?;
        self.with_mut(py, |w, h| w.core.apply_impulse(h, j, p).map_err(|e| core_err(e, &[])))
    }

    /// Applies an angular impulse (x, y, z) in N·m·s, world frame, at once:
    /// the angular velocity changes by I⁻¹ impulse. Wakes a sleeping body.
    ///
    /// Raises ValueError naming `impulse` as apply_impulse does.
    fn apply_angular_impulse(&self, py: Python<'_>, impulse: Bound<'_, PyAny>) -> PyResult<()> {
        let j = vec3(&impulse, "impulse")?;
        self.with_mut(py, |w, h| w.core.apply_angular_impulse(h, j).map_err(|e| core_err(e, &[])))
    }

    /// The collision groups (bits) the body belongs to. Assignable (an
    /// integer in [0, 2³²)): two bodies touch only when a.groups & b.mask
    /// and b.groups & a.mask are both non-zero. Assigning wakes the body and
    /// what it touches.
    #[getter]
    fn get_groups(&self, py: Python<'_>) -> PyResult<u32> {
        self.with(py, |w, h| Ok(w.core.collision_filter(h).map_err(|e| core_err(e, &[]))?.groups))
    }

    #[setter]
    fn set_groups(&self, py: Python<'_>, value: Bound<'_, PyAny>) -> PyResult<()> {
        let groups = bits(&value, "groups")?;
        self.with_mut(py, |w, h| {
            let f = w.core.collision_filter(h).map_err(|e| core_err(e, &[]))?;
            w.core.set_collision_filter(h, CollisionFilter { groups, ..f }).map_err(|e| core_err(e, &[]))
        })
    }

    /// The collision groups (bits) the body collides with. Assignable, as
    /// groups is.
    #[getter]
    fn get_mask(&self, py: Python<'_>) -> PyResult<u32> {
        self.with(py, |w, h| Ok(w.core.collision_filter(h).map_err(|e| core_err(e, &[]))?.mask))
    }

    #[setter]
    fn set_mask(&self, py: Python<'_>, value: Bound<'_, PyAny>) -> PyResult<()> {
        let mask = bits(&value, "mask")?;
        self.with_mut(py, |w, h| {
            let f = w.core.collision_filter(h).map_err(|e| core_err(e, &[]))?;
            w.core.set_collision_filter(h, CollisionFilter { mask, ..f }).map_err(|e| core_err(e, &[]))
        })
    }

    /// True for a sensor: a body that never pushes or is pushed and reports
    /// what it overlaps as events (sensor=True). Assignable; its contacts or
    /// overlaps end at the next step.
    #[getter]
    fn get_sensor(&self, py: Python<'_>) -> PyResult<bool> {
        self.with(py, |w, h| w.core.is_sensor(h).map_err(|e| core_err(e, &[])))
    }

    #[setter]
    fn set_sensor(&self, py: Python<'_>, value: bool) -> PyResult<()> {
        self.with_mut(py, |w, h| w.core.set_sensor(h, value).map_err(|e| core_err(e, &[])))
    }

    /// True while the body sleeps: its island (bodies linked by contacts and
    /// constraints) rested long enough and is neither integrated nor solved
    /// until something wakes it. Always False for fixed and kinematic bodies.
    #[getter]
    fn sleeping(&self, py: Python<'_>) -> PyResult<bool> {
        self.with(py, |w, h| w.core.is_sleeping(h).map_err(|e| core_err(e, &[])))
    }

    /// Wakes the body's island (nothing for an awake, fixed or kinematic body).
    fn wake(&self, py: Python<'_>) -> PyResult<()> {
        self.with_mut(py, |w, h| w.core.wake(h).map_err(|e| core_err(e, &[])))
    }

    /// Puts the body's island to sleep now (velocities zeroed), whatever its
    /// speed; it sleeps until something wakes it. Raises ValueError for a
    /// fixed or kinematic body.
    fn sleep(&self, py: Python<'_>) -> PyResult<()> {
        self.with_mut(py, |w, h| w.core.sleep(h).map_err(|e| core_err(e, &[])))
    }

    /// For a kinematic body: the pose (position of the origin, and rotation
    /// (x, y, z, w), default the current one) it must reach at the end of the
    /// next step. That step moves it there at the implied linear and angular
    /// velocity, pushing what it meets, and leaves it there at rest; call it
    /// every step to drive the body along a path. A target too far for the
    /// speed limit is reached by a teleport.
    ///
    /// Raises ValueError naming `position` for a dynamic or fixed body or a
    /// bad position, `rotation` for a zero or non-finite quaternion.
    #[pyo3(signature = (position, rotation = None))]
    fn set_next_pose(&self, py: Python<'_>, position: Bound<'_, PyAny>, rotation: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let p = vec3(&position, "position")?;
        let q = rotation.filter(|r| !r.is_none()).map(|r| quat(&r, "rotation")).transpose()?;
        self.with_mut(py, |w, h| w.core.set_next_pose(h, p, q).map_err(|e| core_err(e, &[])))
    }

    fn __eq__(&self, other: PyRef<'_, PyBody>) -> bool {
        self.uid == other.uid && self.handle == other.handle
    }

    fn __hash__(&self) -> u64 {
        self.uid.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (u64::from(self.handle.index()) << 32 | u64::from(self.handle.generation()))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let described = self.with(py, |w, h| {
            let s = w.core.body(h).map_err(|e| core_err(e, &[]))?;
            let shape = w.core.shape(h).map_err(|e| core_err(e, &[]))?;
            let p = s.position;
            Ok(format!("{}, {}, position=({}, {}, {})", describe_shape(shape), kind_name(s.kind), p.x, p.y, p.z))
        });
        match described {
            Ok(text) => format!("Body(id={}, {text})", self.id),
            Err(_) => format!("Body(id={}, removed or of another World)", self.id),
        }
    }
}

/// A 32-bit collision bit set (groups, mask): an integer in [0, 2³²).
fn bits(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<u32> {
    crate::bodies::bit_set(integer(obj, argument)?, argument)
}

/// A constraint between two bodies (or a body and the world), returned by
/// World.add_distance_constraint and World.add_ball_constraint.
#[pyclass(name = "Constraint", module = "tether", frozen)]
pub struct PyConstraint {
    pub(crate) world: Py<PyWorld>,
    pub(crate) uid: u64,
    pub(crate) handle: JointHandle,
    pub(crate) id: u64,
}

impl PyConstraint {
    fn with<R>(&self, py: Python<'_>, f: impl FnOnce(&PyWorld, JointHandle) -> PyResult<R>) -> PyResult<R> {
        let w = self.world.bind(py).try_borrow().map_err(busy)?;
        let h = w.live_joint(self)?;
        f(&w, h)
    }

    fn with_mut<R>(&self, py: Python<'_>, f: impl FnOnce(&mut PyWorld, JointHandle) -> PyResult<R>) -> PyResult<R> {
        let mut w = self.world.bind(py).try_borrow_mut().map_err(busy)?;
        let h = w.live_joint(self)?;
        f(&mut w, h)
    }

    /// The free coordinate and its rate, when the joint is of `kind`.
    fn position(&self, py: Python<'_>, kind: JointType) -> PyResult<Option<(f64, f64)>> {
        self.with(py, |w, h| {
            if w.core.joint_type(h).map_err(|e| core_err(e, &[]))? != kind {
                return Ok(None);
            }
            let p = w.core.joint_position(h).map_err(|e| core_err(e, &[]))?;
            Ok(p.map(|(x, v)| (f64::from(x), f64::from(v))))
        })
    }

    fn body(
        &self,
        py: Python<'_>,
        which: impl Fn(&crate::world::JointRecord) -> Option<BodyHandle>,
    ) -> PyResult<Option<PyBody>> {
        self.with(py, |w, h| {
            let record = w.record(h).expect("live joints have records");
            Ok(which(record).map(|b| PyBody {
                world: self.world.clone_ref(py),
                uid: w.uid,
                handle: b,
                id: w.body_ids[&b],
            }))
        })
    }
}

#[pymethods]
impl PyConstraint {
    /// The constraint's id: unique in its World, in add order, never reused.
    #[getter]
    fn id(&self) -> u64 {
        self.id
    }

    /// "distance", "ball", "hinge", "slider" or "fixed".
    #[getter]
    fn kind(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with(py, |w, h| Ok(w.core.joint_type(h).map_err(|e| core_err(e, &[]))?.name()))
    }

    /// A hinge's angle in rad, in (-pi, pi], of b relative to a about the
    /// axis, 0 at the pose where it was added; None for other kinds.
    #[getter]
    fn angle(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        Ok(self.position(py, JointType::Hinge)?.map(|p| p.0))
    }

    /// A hinge's angular velocity about its axis, rad/s (b relative to a);
    /// None for other kinds.
    #[getter]
    fn angular_velocity(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        Ok(self.position(py, JointType::Hinge)?.map(|p| p.1))
    }

    /// A slider's translation in metres, axis . (anchor_b - anchor_a);
    /// None for other kinds.
    #[getter]
    fn translation(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        Ok(self.position(py, JointType::Slider)?.map(|p| p.0))
    }

    /// A slider's velocity along its axis, m/s; None for other kinds.
    #[getter]
    fn velocity(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        Ok(self.position(py, JointType::Slider)?.map(|p| p.1))
    }

    /// The size of the linear impulse (N s) the constraint exerted over the
    /// last step call's last step; divide by dt for the force (to break a
    /// joint pulled too hard, say).
    #[getter]
    fn impulse(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w, h| Ok(f64::from(w.core.joint_impulse(h).map_err(|e| core_err(e, &[]))?.0.length())))
    }

    /// The size of the angular impulse (N m s) of the constraint's
    /// rotational rows (axis alignment, limits, motor) over the last step;
    /// divide by dt for the torque. 0 for distance and plain ball joints.
    #[getter]
    fn angular_impulse(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w, h| Ok(f64::from(w.core.joint_impulse(h).map_err(|e| core_err(e, &[]))?.1.length())))
    }

    /// How far the rotation is from satisfied, in rad: a hinge's axis
    /// misalignment, a slider's or weld's relative turn, how far past an
    /// angle limit. 0 for distance and unlimited ball joints.
    #[getter]
    fn angular_violation(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w, h| Ok(f64::from(w.core.joint_angular_violation(h).map_err(|e| core_err(e, &[]))?)))
    }

    /// Sets, changes or (with no arguments) removes the motor of a hinge or
    /// slider, from the next step on; the arguments mean what they do in
    /// add_hinge_constraint (max_force, default no limit, is the torque
    /// limit for a hinge).
    /// Raises ValueError for other kinds or a bad motor, changing nothing.
    #[pyo3(signature = (*, velocity = None, target = None, max_force = None, stiffness = None, damping = None))]
    fn set_motor(
        &self,
        py: Python<'_>,
        velocity: Option<f64>,
        target: Option<f64>,
        max_force: Option<f64>,
        stiffness: Option<f64>,
        damping: Option<f64>,
    ) -> PyResult<()> {
        let max_force = max_force.unwrap_or(f64::INFINITY);
        let motor = crate::world::motor_from(velocity, target, max_force, stiffness, damping, "max_force")?;
        let renames: &[(&str, &str)] = &[
            ("motor_velocity", "velocity"),
            ("motor_target", "target"),
            ("motor_max_force", "max_force"),
            ("motor_stiffness", "stiffness"),
            ("motor_damping", "damping"),
        ];
        self.with_mut(py, |w, h| w.core.set_joint_motor(h, motor).map_err(|e| core_err(e, renames)))
    }

    /// The first Body, or None when anchored to the world.
    #[getter]
    fn body_a(&self, py: Python<'_>) -> PyResult<Option<PyBody>> {
        self.body(py, |r| r.body_a)
    }

    /// The second Body.
    #[getter]
    fn body_b(&self, py: Python<'_>) -> PyResult<PyBody> {
        Ok(self.body(py, |r| Some(r.body_b))?.expect("body b always exists"))
    }

    /// Rest length in metres of a distance constraint; None for a ball joint.
    #[getter]
    fn length(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        self.with(py, |w, h| Ok(w.core.joint_length(h).map_err(|e| core_err(e, &[]))?.map(f64::from)))
    }

    /// The two anchors in world coordinates, ((x, y, z), (x, y, z)).
    #[getter]
    fn anchors(&self, py: Python<'_>) -> PyResult<(Tuple3, Tuple3)> {
        self.with(py, |w, h| {
            let (a, b) = w.core.joint_anchors(h).map_err(|e| core_err(e, &[]))?;
            Ok((tuple3(a), tuple3(b)))
        })
    }

    /// How far from satisfied, in metres: |distance - length| for a distance
    /// constraint, the anchors' separation for a ball, hinge or weld, the
    /// anchor's distance from the axis (and past a limit) for a slider.
    /// Angular errors are angular_violation.
    #[getter]
    fn violation(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w, h| Ok(f64::from(w.core.joint_violation(h).map_err(|e| core_err(e, &[]))?)))
    }

    /// The World this constraint was created in.
    #[getter]
    fn world(&self, py: Python<'_>) -> Py<PyWorld> {
        self.world.clone_ref(py)
    }

    fn __eq__(&self, other: PyRef<'_, PyConstraint>) -> bool {
        self.uid == other.uid && self.handle == other.handle
    }

    fn __hash__(&self) -> u64 {
        self.uid.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (u64::from(self.handle.index()) << 32 | u64::from(self.handle.generation()))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let described = self.with(py, |w, h| {
            let r = w.record(h).expect("live joints have records");
            let a = r.body_a.map_or("world".to_string(), |a| format!("Body {}", w.body_ids[&a]));
            let b = w.body_ids[&r.body_b];
            let kind = w.core.joint_type(h).map_err(|e| core_err(e, &[]))?.name();
            Ok(match w.core.joint_length(h).map_err(|e| core_err(e, &[]))? {
                Some(l) => format!("distance, {a} to Body {b}, length={l}"),
                None => format!("{kind}, {a} to Body {b}"),
            })
        });
        match described {
            Ok(text) => format!("Constraint(id={}, {text})", self.id),
            Err(_) => format!("Constraint(id={}, removed or of another World)", self.id),
        }
    }
}

/// A contact point found by the last step: body_a and body_b (Body), point
/// (x, y, z) on body_a's surface, normal (unit, from body_a to body_b), depth
/// in metres (> 0 when overlapping, slightly negative for a point within the
/// contact margin), and impulse: the normal impulse the point applied over
/// the whole step (every substep), N·s; a resting body of mass m carries
/// m·g·dt over its points.
#[pyclass(name = "Contact", module = "tether", frozen)]
pub struct PyContact {
    pub(crate) body_a: Py<PyBody>,
    pub(crate) body_b: Py<PyBody>,
    pub(crate) point: Tuple3,
    pub(crate) normal: Tuple3,
    pub(crate) depth: f64,
    pub(crate) impulse: f64,
}

#[pymethods]
impl PyContact {
    /// The first Body; the normal points away from it.
    #[getter]
    fn body_a(&self, py: Python<'_>) -> Py<PyBody> {
        self.body_a.clone_ref(py)
    }

    /// The second Body.
    #[getter]
    fn body_b(&self, py: Python<'_>) -> Py<PyBody> {
        self.body_b.clone_ref(py)
    }

    /// Contact point (x, y, z) on body_a's surface, world frame.
    #[getter]
    fn point(&self) -> Tuple3 {
        self.point
    }

    /// Unit normal (x, y, z) from body_a to body_b.
    #[getter]
    fn normal(&self) -> Tuple3 {
        self.normal
    }

    /// Penetration depth in metres: > 0 when overlapping.
    #[getter]
    fn depth(&self) -> f64 {
        self.depth
    }

    /// Normal impulse this point applied over the whole step, N·s.
    #[getter]
    fn impulse(&self) -> f64 {
        self.impulse
    }

    fn __repr__(&self) -> String {
        // The values are f32s widened to f64: print them as the f32s they are.
        let f = |v: Tuple3| format!("({}, {}, {})", v.0 as f32, v.1 as f32, v.2 as f32);
        format!(
            "Contact(body_a={}, body_b={}, point={}, normal={}, depth={})",
            self.body_a.get().id,
            self.body_b.get().id,
            f(self.point),
            f(self.normal),
            self.depth as f32
        )
    }
}
