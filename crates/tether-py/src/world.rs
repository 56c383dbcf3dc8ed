//! `tether.World`: owns a core [`tether::World`] plus the little the binding
//! adds (the default `dt`, Python ids in add order, which bodies each
//! constraint joins) and an identity that Body and Constraint objects carry so
//! a foreign or stale one is refused.

use crate::convert::{
    self, core_err, floats, integer, opt_real, opt_vec3, real, tuple3, value_error, vec3, BODY_RENAMES,
};
use crate::objects::{PyBody, PyConstraint, PyContact};
use crate::snapshot::{self, ConstraintIds, Header};
use numpy::ndarray::Array2;
use numpy::PyArray2;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyTuple};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use tether::{
    BallJointDesc, BodyDesc, BodyHandle, BodyKind, DistanceJointDesc, FixedJointDesc, HingeJointDesc, JointHandle, Motor,
    Shape, SliderJointDesc, Softness, Vec3, WorldConfig,
};

/// Every World (and every state a World takes through `__setstate__`) gets a
/// fresh identity, so Body objects of another world are told apart.
static NEXT_UID: AtomicU64 = AtomicU64::new(1);

fn fresh_uid() -> u64 {
    NEXT_UID.fetch_add(1, Ordering::Relaxed)
}

const JOINT_RENAMES: &[(&str, &str)] =
    &[("local_anchor_a", "anchor_a"), ("local_anchor_b", "anchor_b"), ("body_a", "a"), ("body_b", "b")];
/// A hinge's motor force is a torque.
pub(crate) const HINGE_RENAMES: &[(&str, &str)] = &[
    ("local_anchor_a", "anchor_a"),
    ("local_anchor_b", "anchor_b"),
    ("body_a", "a"),
    ("body_b", "b"),
    ("motor_max_force", "motor_max_torque"),
];

/// `(lower, upper)` from a pair of floats.
pub(crate) fn opt_range(obj: Option<&Bound<'_, PyAny>>, argument: &str) -> PyResult<Option<(f32, f32)>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => {
            let [lo, hi] = floats::<2>(o, argument)?;
            Ok(Some((lo as f32, hi as f32)))
        }
    }
}

/// The keyword arguments of a motor, as a [`Motor`]: `velocity` alone is a
/// velocity motor (rigid unless `damping` is given), `target` a servo
/// (rigid unless `stiffness` is given; then a spring of that stiffness and
/// `damping`, default 0, pulling also toward `velocity`, default 0).
pub(crate) fn motor_from(
    velocity: Option<f64>,
    target: Option<f64>,
    max_force: f64,
    stiffness: Option<f64>,
    damping: Option<f64>,
    max_name: &str,
) -> PyResult<Option<Motor>> {
    let f = |x: f64| x as f32;
    let motor = match (velocity, target) {
        (None, None) => {
            for (given, name) in [(stiffness.is_some(), "motor_stiffness"), (damping.is_some(), "motor_damping")] {
                if given {
                    return Err(value_error(name, "needs motor_target or motor_velocity"));
                }
            }
            if max_force != f64::INFINITY {
                return Err(value_error(max_name, "needs motor_target or motor_velocity"));
            }
            return Ok(None);
        }
        (Some(v), None) => {
            if stiffness.is_some() {
                return Err(value_error("motor_stiffness", "needs motor_target: a spring pulls toward a target"));
            }
            Motor { damping: damping.map_or(f32::INFINITY, f), ..Motor::velocity(f(v)) }
        }
        (v, Some(x)) => match stiffness {
            None => Motor { target_velocity: f(v.unwrap_or(0.0)), ..Motor::position(f(x)) },
            Some(k) => Motor { target_velocity: f(v.unwrap_or(0.0)), ..Motor::position(f(x)).spring(f(k), f(damping.unwrap_or(0.0))) },
        },
    };
    Ok(Some(motor.max_force(f(max_force))))
}

/// What the binding remembers of a constraint.
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointRecord {
    pub(crate) id: u64,
    pub(crate) body_a: Option<BodyHandle>,
    pub(crate) body_b: BodyHandle,
}

/// A physics world: bodies, constraints and the step that moves them.
///
/// Every option is keyword-only and maps to the core's `WorldConfig`; an
/// option left out (or None) keeps the core default. `tether.World().config`
/// shows the defaults in force.
///
///     gravity                 (x, y, z) acceleration, m/s² (default (0, -9.81, 0))
///     dt                      default step length, s (default 1/60; a World setting)
///     substeps                substeps per step
///     iterations              solver passes with bias per substep
///     relax_iterations        passes without bias per substep
///     contact_hertz           contact stiffness, Hz
///     contact_damping_ratio   contact damping ratio
///     joint_hertz             rigid-constraint stiffness, Hz
///     joint_damping_ratio     rigid-constraint damping ratio
///     max_contact_push_speed  fastest push-out of overlap, m/s
///     restitution_threshold   no bounce below this approach speed, m/s
///     linear_slop             overlap allowed before it is corrected, m
///     contact_margin          distance of speculative contacts, m
///     warm_starting           start from the last step's impulses
///     max_linear_speed        speed limit of dynamic bodies, m/s
///     direct_joints           solve tree-shaped joint islands exactly
///     sleeping                let islands at rest fall asleep (default True)
///     sleep_speed             speed below which a body rests, m/s
///     sleep_time              rest time before an island sleeps, s
///
/// Example:
///
///     w = tether.World(gravity=(0.0, -9.81, 0.0), dt=1/120)
///     ground = w.add_plane(normal=(0, 1, 0), offset=0.0)
///     ball = w.add_sphere(radius=0.5, position=(0, 2, 0), mass=1.0)
///     w.step(steps=240)
///     print(ball.position)
///
/// Beside bodies and constraints: forces and impulses (Body.apply_force,
/// apply_impulse, World.apply_forces), scene queries (cast_ray, cast_rays,
/// cast_sphere, bodies_at, bodies_in_box), collision filters and sensors
/// (groups, mask, sensor on every add_*), events() of the last step, and
/// sleeping (on by default; Body.sleeping, wake(), sleep()).
///
/// Bad input raises ValueError (or TypeError for a wrong type) naming the
/// argument, and leaves the World unchanged. A World pickles and deep-copies
/// through `snapshot()`.
#[pyclass(name = "World", module = "tether")]
pub struct PyWorld {
    pub(crate) core: tether::World,
    pub(crate) dt: f32,
    pub(crate) uid: u64,
    pub(crate) body_ids: HashMap<BodyHandle, u64>,
    pub(crate) next_body_id: u64,
    /// Every constraint's record, by handle (the core keeps their order).
    pub(crate) joints: HashMap<JointHandle, JointRecord>,
    pub(crate) next_joint_id: u64,
    /// The quarantine events of every step of the last `step()` call.
    pub(crate) quarantined: Vec<tether::Quarantine>,
    /// The contact and sensor events of every step of the last `step()` call.
    pub(crate) events: Vec<EventRecord>,
    /// Python ids of bodies removed since the last step, whose end events
    /// the next step reports, by handle (index, generation).
    pub(crate) removed_ids: HashMap<(u32, u32), u64>,
}

/// An event with the Python ids of its bodies (a removed body's id is
/// gone from `body_ids` by the time its end event is read).
#[derive(Clone, Copy, Debug)]
pub(crate) struct EventRecord {
    pub(crate) kind: tether::ContactEventKind,
    pub(crate) body_a: (BodyHandle, u64),
    pub(crate) body_b: (BodyHandle, u64),
    pub(crate) sensor: bool,
    pub(crate) impulse: f32,
}

/// What a `step()` call (or `step_many`) works on: the core and the logs it
/// keeps of each step, borrowed apart from the rest of the World so it can
/// run with the GIL released.
pub(crate) struct Stepper<'a> {
    pub(crate) core: &'a mut tether::World,
    pub(crate) quarantined: &'a mut Vec<tether::Quarantine>,
    pub(crate) events: &'a mut Vec<EventRecord>,
    pub(crate) body_ids: &'a HashMap<BodyHandle, u64>,
    pub(crate) removed_ids: &'a mut HashMap<(u32, u32), u64>,
}

impl Stepper<'_> {
    /// Steps `steps` times, keeping every step's quarantines and events;
    /// on a refusal returns how many steps were taken.
    pub(crate) fn run(&mut self, dt: f32, steps: u32) -> Result<(), (u32, tether::Error)> {
        self.quarantined.clear();
        self.events.clear();
        for done in 0..steps {
            self.core.step(dt).map_err(|e| (done, e))?;
            self.quarantined.extend_from_slice(self.core.quarantined());
            for e in self.core.events() {
                let id = |h: BodyHandle| {
                    let removed = self.removed_ids.get(&(h.index(), h.generation()));
                    (h, self.body_ids.get(&h).or(removed).copied().unwrap_or(u64::MAX))
                };
                self.events.push(EventRecord {
                    kind: e.kind,
                    body_a: id(e.body_a),
                    body_b: id(e.body_b),
                    sensor: e.sensor,
                    impulse: e.impulse,
                });
            }
            // The removals' end events are reported by now.
            self.removed_ids.clear();
        }
        Ok(())
    }
}

impl PyWorld {
    fn from_core(core: tether::World, dt: f32) -> PyWorld {
        PyWorld {
            core,
            dt,
            uid: fresh_uid(),
            body_ids: HashMap::new(),
            next_body_id: 0,
            joints: HashMap::new(),
            next_joint_id: 0,
            quarantined: Vec::new(),
            events: Vec::new(),
            removed_ids: HashMap::new(),
        }
    }

    /// The parts a step works on.
    pub(crate) fn stepper(&mut self) -> Stepper<'_> {
        Stepper {
            core: &mut self.core,
            quarantined: &mut self.quarantined,
            events: &mut self.events,
            body_ids: &self.body_ids,
            removed_ids: &mut self.removed_ids,
        }
    }

    /// Checks a Body belongs to this World and is still in it.
    pub(crate) fn live_body(&self, body: &PyBody) -> PyResult<BodyHandle> {
        if body.uid != self.uid {
            return Err(PyValueError::new_err(format!(
                "body: Body {} belongs to another World (or to this World before it was restored)",
                body.id
            )));
        }
        if !self.core.contains_body(body.handle) {
            return Err(PyValueError::new_err(format!("body: Body {} was removed from this World", body.id)));
        }
        Ok(body.handle)
    }

    /// Checks a Constraint belongs to this World and is still in it.
    pub(crate) fn live_joint(&self, c: &PyConstraint) -> PyResult<JointHandle> {
        if c.uid != self.uid {
            return Err(PyValueError::new_err(format!(
                "constraint: Constraint {} belongs to another World (or to this World before it was restored)",
                c.id
            )));
        }
        if !self.core.contains_joint(c.handle) {
            return Err(PyValueError::new_err(format!(
                "constraint: Constraint {} was removed from this World (or one of its bodies was)",
                c.id
            )));
        }
        Ok(c.handle)
    }

    fn body_object(slf: &Bound<'_, Self>, w: &PyWorld, handle: BodyHandle) -> PyBody {
        PyBody { world: slf.clone().unbind(), uid: w.uid, handle, id: w.body_ids[&handle] }
    }

    pub(crate) fn add_body(slf: &Bound<'_, Self>, desc: PyResult<BodyDesc>) -> PyResult<PyBody> {
        PyWorld::add_body_named(slf, desc?, BODY_RENAMES)
    }

    /// Adds a body; `renames` maps the core's argument names in errors to
    /// the calling method's.
    pub(crate) fn add_body_named(slf: &Bound<'_, Self>, desc: BodyDesc, renames: &[(&str, &str)]) -> PyResult<PyBody> {
        let mut w = slf.try_borrow_mut()?;
        let handle = w.core.add_body(&desc).map_err(|e| core_err(e, renames))?;
        let id = w.next_body_id;
        w.next_body_id += 1;
        w.body_ids.insert(handle, id);
        Ok(PyWorld::body_object(slf, &w, handle))
    }

    fn constraint_object(slf: &Bound<'_, Self>, w: &PyWorld, handle: JointHandle, record: JointRecord) -> PyConstraint {
        PyConstraint { world: slf.clone().unbind(), uid: w.uid, handle, id: record.id }
    }

    fn add_joint(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        make: impl FnOnce(Option<BodyHandle>, BodyHandle) -> PyResult<tether::JointDesc>,
    ) -> PyResult<PyConstraint> {
        PyWorld::add_joint_renamed(slf, a, b, JOINT_RENAMES, make)
    }

    /// [`PyWorld::add_joint`] with the core's argument names mapped by
    /// `renames` (besides the anchors' and bodies').
    fn add_joint_renamed(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        renames: &[(&str, &str)],
        make: impl FnOnce(Option<BodyHandle>, BodyHandle) -> PyResult<tether::JointDesc>,
    ) -> PyResult<PyConstraint> {
        let mut w = slf.try_borrow_mut()?;
        let ha = a.map(|a| w.live_body(&a)).transpose()?;
        let hb = w.live_body(&b)?;
        let desc = make(ha, hb)?;
        let all: Vec<(&str, &str)> = JOINT_RENAMES.iter().chain(renames).copied().collect();
        let handle = w.core.add_joint(desc).map_err(|e| core_err(e, &all))?;
        let record = JointRecord { id: w.next_joint_id, body_a: ha, body_b: hb };
        w.next_joint_id += 1;
        w.joints.insert(handle, record);
        Ok(PyWorld::constraint_object(slf, &w, handle, record))
    }

    pub(crate) fn record(&self, handle: JointHandle) -> Option<&JointRecord> {
        self.joints.get(&handle)
    }

    fn header(&self) -> Header {
        let id = |h: BodyHandle| self.body_ids[&h];
        Header {
            dt: self.dt,
            next_body_id: self.next_body_id,
            next_constraint_id: self.next_joint_id,
            bodies: self.core.body_handles().map(id).collect(),
            constraints: self
                .core
                .joint_handles()
                .map(|h| {
                    let r = self.record(h).expect("every core joint has a record");
                    ConstraintIds { id: r.id, body_a: r.body_a.map(id), body_b: id(r.body_b) }
                })
                .collect(),
            removed: {
                let mut removed: Vec<(u32, u32, u64)> = self.removed_ids.iter().map(|(&(i, g), &id)| (i, g, id)).collect();
                removed.sort_unstable();
                removed
            },
        }
    }

    fn to_blob(&self) -> Vec<u8> {
        snapshot::encode(&self.header(), &self.core.snapshot())
    }

    fn from_blob(blob: &[u8]) -> PyResult<PyWorld> {
        let bad = |why: String| value_error("blob", format!("not a tether snapshot: {why}"));
        let (header, core_bytes) = snapshot::decode(blob).map_err(bad)?;
        let core = tether::World::restore(core_bytes).map_err(|e| core_err(e, &[]))?;
        let handles: Vec<BodyHandle> = core.body_handles().collect();
        if handles.len() != header.bodies.len() || core.joint_count() != header.constraints.len() {
            return Err(bad("its header does not match its bodies and constraints".into()));
        }
        let mut w = PyWorld::from_core(core, header.dt);
        w.next_body_id = header.next_body_id;
        w.next_joint_id = header.next_constraint_id;
        let mut by_id = HashMap::new();
        for (&h, &id) in handles.iter().zip(&header.bodies) {
            w.body_ids.insert(h, id);
            by_id.insert(id, h);
        }
        let joint_handles: Vec<JointHandle> = w.core.joint_handles().collect();
        for (h, c) in joint_handles.into_iter().zip(&header.constraints) {
            let body_a = c.body_a.map(|a| by_id[&a]);
            let body_b = by_id[&c.body_b];
            w.joints.insert(h, JointRecord { id: c.id, body_a, body_b });
        }
        for &(index, generation, id) in &header.removed {
            if w.core.body_handles().any(|h| (h.index(), h.generation()) == (index, generation)) {
                return Err(bad("its header names a live body as removed".into()));
            }
            w.removed_ids.insert((index, generation), id);
        }
        Ok(w)
    }

    fn array<const N: usize>(&self, py: Python<'_>, f: impl Fn(&tether::BodyState) -> [f32; N]) -> Py<PyArray2<f64>> {
        let n = self.core.body_count();
        let mut data = Vec::with_capacity(n * N);
        for h in self.core.body_handles() {
            let state = self.core.body(h).expect("listed bodies exist");
            data.extend(f(&state).iter().map(|&x| f64::from(x)));
        }
        let array = Array2::from_shape_vec((n, N), data).expect("n rows of N");
        PyArray2::from_owned_array(py, array).unbind()
    }
}

pub(crate) fn check_dt(dt: f64) -> PyResult<f32> {
    let dt32 = dt as f32;
    if dt.is_finite() && dt32.is_finite() && dt32 > 0.0 {
        Ok(dt32)
    } else {
        Err(value_error("dt", format!("must be a finite number > 0, got {dt}")))
    }
}

pub(crate) fn shape_kind(shape: &Shape) -> &'static str {
    match shape {
        Shape::Sphere { .. } => "sphere",
        Shape::Cuboid { .. } => "box",
        Shape::Plane { .. } => "plane",
        Shape::Capsule { .. } => "capsule",
        Shape::ConvexHull { .. } => "convex_hull",
        Shape::TriMesh { .. } => "mesh",
        Shape::HeightField { .. } => "heightfield",
    }
}

pub(crate) fn describe_shape(shape: &Shape) -> String {
    match shape {
        Shape::Sphere { radius } => format!("sphere radius={radius}"),
        Shape::Cuboid { half_extents: h } => format!("box half_extents=({}, {}, {})", h.x, h.y, h.z),
        Shape::Plane { normal: n } => format!("plane normal=({}, {}, {})", n.x, n.y, n.z),
        Shape::Capsule { radius, half_height } => format!("capsule radius={radius} half_height={half_height}"),
        Shape::ConvexHull { points } => format!("convex_hull of {} points", points.len()),
        Shape::TriMesh { vertices, triangles, two_sided } => format!(
            "mesh of {} vertices and {} triangles ({})",
            vertices.len(),
            triangles.len(),
            if *two_sided { "two-sided" } else { "one-sided" }
        ),
        Shape::HeightField { rows, cols, scale: s, .. } => {
            format!("heightfield {rows} × {cols} scale=({}, {}, {})", s.x, s.y, s.z)
        }
    }
}

pub(crate) fn kind_name(kind: BodyKind) -> &'static str {
    match kind {
        BodyKind::Dynamic => "dynamic",
        BodyKind::Fixed => "fixed",
        BodyKind::Kinematic => "kinematic",
    }
}

#[pymethods]
impl PyWorld {
    #[new]
    #[pyo3(signature = (
        *,
        gravity = None,
        dt = None,
        substeps = None,
        iterations = None,
        relax_iterations = None,
        contact_hertz = None,
        contact_damping_ratio = None,
        joint_hertz = None,
        joint_damping_ratio = None,
        max_contact_push_speed = None,
        restitution_threshold = None,
        linear_slop = None,
        contact_margin = None,
        warm_starting = None,
        max_linear_speed = None,
        direct_joints = None,
        sleeping = None,
        sleep_speed = None,
        sleep_time = None,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        gravity: Option<Bound<'_, PyAny>>,
        dt: Option<Bound<'_, PyAny>>,
        substeps: Option<Bound<'_, PyAny>>,
        iterations: Option<Bound<'_, PyAny>>,
        relax_iterations: Option<Bound<'_, PyAny>>,
        contact_hertz: Option<Bound<'_, PyAny>>,
        contact_damping_ratio: Option<Bound<'_, PyAny>>,
        joint_hertz: Option<Bound<'_, PyAny>>,
        joint_damping_ratio: Option<Bound<'_, PyAny>>,
        max_contact_push_speed: Option<Bound<'_, PyAny>>,
        restitution_threshold: Option<Bound<'_, PyAny>>,
        linear_slop: Option<Bound<'_, PyAny>>,
        contact_margin: Option<Bound<'_, PyAny>>,
        warm_starting: Option<bool>,
        max_linear_speed: Option<Bound<'_, PyAny>>,
        direct_joints: Option<bool>,
        sleeping: Option<bool>,
        sleep_speed: Option<Bound<'_, PyAny>>,
        sleep_time: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut c = WorldConfig::default();
        if let Some(g) = opt_vec3(gravity.as_ref(), "gravity")? {
            c.gravity = g;
        }
        for (field, value, name) in [
            (&mut c.substeps, substeps, "substeps"),
            (&mut c.iterations, iterations, "iterations"),
            (&mut c.relax_iterations, relax_iterations, "relax_iterations"),
        ] {
            if let Some(v) = value.filter(|v| !v.is_none()) {
                *field = convert::count(integer(&v, name)?, name)?;
            }
        }
        for (field, value, name) in [
            (&mut c.contact_hertz, contact_hertz, "contact_hertz"),
            (&mut c.contact_damping_ratio, contact_damping_ratio, "contact_damping_ratio"),
            (&mut c.joint_hertz, joint_hertz, "joint_hertz"),
            (&mut c.joint_damping_ratio, joint_damping_ratio, "joint_damping_ratio"),
            (&mut c.max_contact_push_speed, max_contact_push_speed, "max_contact_push_speed"),
            (&mut c.restitution_threshold, restitution_threshold, "restitution_threshold"),
            (&mut c.linear_slop, linear_slop, "linear_slop"),
            (&mut c.contact_margin, contact_margin, "contact_margin"),
            (&mut c.max_linear_speed, max_linear_speed, "max_linear_speed"),
            (&mut c.sleep_speed, sleep_speed, "sleep_speed"),
            (&mut c.sleep_time, sleep_time, "sleep_time"),
        ] {
            if let Some(v) = opt_real(value.as_ref(), name)? {
                *field = v as f32;
            }
        }
        for (field, value) in
            [(&mut c.warm_starting, warm_starting), (&mut c.direct_joints, direct_joints), (&mut c.sleeping, sleeping)]
        {
            if let Some(v) = value {
                *field = v;
            }
        }
        let dt = check_dt(opt_real(dt.as_ref(), "dt")?.unwrap_or(1.0 / 60.0))?;
        let core = tether::World::new(c).map_err(|e| core_err(e, &[]))?;
        Ok(PyWorld::from_core(core, dt))
    }

    /// Simulated time so far, in seconds.
    #[getter]
    fn time(&self) -> f64 {
        self.core.time()
    }

    /// Whether each step measures the time of its stages into
    /// stats()["times"] (off by default: the clock reads cost about a sixth
    /// of a one-pendulum step; "total" is measured either way). Assignable
    /// (a bool); it changes no result and is not saved in snapshots.
    #[getter]
    fn get_profiling(&self) -> bool {
        self.core.profiling()
    }

    #[setter]
    fn set_profiling(&mut self, on: Bound<'_, PyAny>) -> PyResult<()> {
        let on = on.cast::<PyBool>().map_err(|_| PyTypeError::new_err("profiling must be a bool"))?;
        self.core.set_profiling(on.is_true());
        Ok(())
    }

    /// The default step length in seconds, used by `step()` when no dt is
    /// given. Assignable; must be finite and > 0.
    #[getter]
    fn get_dt(&self) -> f64 {
        f64::from(self.dt)
    }

    #[setter]
    fn set_dt(&mut self, dt: Bound<'_, PyAny>) -> PyResult<()> {
        self.dt = check_dt(real(&dt, "dt")?)?;
        Ok(())
    }

    /// Gravitational acceleration (x, y, z) in m/s². Assignable.
    #[getter]
    fn get_gravity(&self) -> convert::Tuple3 {
        tuple3(self.core.config().gravity)
    }

    #[setter]
    fn set_gravity(&mut self, gravity: Bound<'_, PyAny>) -> PyResult<()> {
        let mut config = *self.core.config();
        config.gravity = vec3(&gravity, "gravity")?;
        self.core.set_config(config).map_err(|e| core_err(e, &[]))
    }

    /// The solver settings in force, as a dict of the World keyword options
    /// (except dt). `World(**w.config)` makes a World with the same settings.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.core.config();
        let d = PyDict::new(py);
        d.set_item("gravity", tuple3(c.gravity))?;
        d.set_item("substeps", c.substeps)?;
        d.set_item("iterations", c.iterations)?;
        d.set_item("relax_iterations", c.relax_iterations)?;
        d.set_item("contact_hertz", f64::from(c.contact_hertz))?;
        d.set_item("contact_damping_ratio", f64::from(c.contact_damping_ratio))?;
        d.set_item("joint_hertz", f64::from(c.joint_hertz))?;
        d.set_item("joint_damping_ratio", f64::from(c.joint_damping_ratio))?;
        d.set_item("max_contact_push_speed", f64::from(c.max_contact_push_speed))?;
        d.set_item("restitution_threshold", f64::from(c.restitution_threshold))?;
        d.set_item("linear_slop", f64::from(c.linear_slop))?;
        d.set_item("contact_margin", f64::from(c.contact_margin))?;
        d.set_item("warm_starting", c.warm_starting)?;
        d.set_item("max_linear_speed", f64::from(c.max_linear_speed))?;
        d.set_item("direct_joints", c.direct_joints)?;
        d.set_item("sleeping", c.sleeping)?;
        d.set_item("sleep_speed", f64::from(c.sleep_speed))?;
        d.set_item("sleep_time", f64::from(c.sleep_time))?;
        Ok(d)
    }

    /// Adds a fixed half-space: everything on the -normal side of the plane
    /// through normal*offset (normal is normalised first, so the plane is
    /// {x : n·x = offset} for the unit n). Returns its Body.
    ///
    /// Keyword-only: friction, restitution, groups and mask (collision bits,
    /// as for add_sphere), sensor=False (a plane sensor reports what crosses
    /// it, a kill zone, say).
    ///
    /// Raises ValueError naming `normal` for a zero or non-finite normal and
    /// `offset` for a non-finite offset.
    #[pyo3(
        signature = (normal, offset = None, *, friction = None, restitution = None, groups = 0xFFFF_FFFF, mask = 0xFFFF_FFFF, sensor = false),
        text_signature = "($self, normal, offset=0.0, *, friction=None, restitution=None, groups=4294967295, mask=4294967295, sensor=False)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn add_plane(
        slf: &Bound<'_, Self>,
        normal: Bound<'_, PyAny>,
        offset: Option<Bound<'_, PyAny>>,
        friction: Option<Bound<'_, PyAny>>,
        restitution: Option<Bound<'_, PyAny>>,
        groups: i64,
        mask: i64,
        sensor: bool,
    ) -> PyResult<PyBody> {
        let raw = floats::<3>(&normal, "normal")?;
        let [x, y, z] = convert::normalised(raw).ok_or_else(|| {
            value_error(
                "normal",
                format!("must be a finite non-zero direction, got ({}, {}, {})", raw[0], raw[1], raw[2]),
            )
        })?;
        let offset = opt_real(offset.as_ref(), "offset")?.unwrap_or(0.0);
        let limit = f64::from(tether::limits::MAX_COORDINATE);
        if !(offset.is_finite() && offset.abs() <= limit) {
            return Err(value_error("offset", format!("must be finite and within ±{limit:e} m, got {offset}")));
        }
        // The unit normal and the point on the plane, computed in f64.
        let n = Vec3::new(x as f32, y as f32, z as f32);
        let origin = Vec3::new((x * offset) as f32, (y * offset) as f32, (z * offset) as f32);
        let mut desc = BodyDesc::fixed(Shape::Plane { normal: n }).position(origin);
        if let Some(f) = opt_real(friction.as_ref(), "friction")? {
            desc.friction = f as f32;
        }
        if let Some(e) = opt_real(restitution.as_ref(), "restitution")? {
            desc.restitution = e as f32;
        }
        let filter = tether::CollisionFilter::new(
            crate::bodies::bit_set(groups, "groups")?,
            crate::bodies::bit_set(mask, "mask")?,
        );
        PyWorld::add_body(slf, Ok(desc.sensor(sensor).filter(filter.groups, filter.mask)))
    }

    /// Keeps the distance between anchor_a on body a and anchor_b on body b
    /// (each in its body's local frame) at length; length=None keeps the
    /// current distance. a=None anchors to the world: anchor_a is then a world
    /// point. a may be a fixed body. Returns a Constraint.
    ///
    /// Keyword-only: hertz makes it a spring of that natural frequency (with
    /// damping_ratio, default 0); collide_connected=False stops a and b from
    /// colliding with each other.
    ///
    /// Raises ValueError naming `length` when length=None and the anchors
    /// coincide (the current distance is 0), or a non-positive length.
    #[pyo3(signature = (
        a, b, anchor_a = None, anchor_b = None, length = None, *,
        hertz = None, damping_ratio = None, collide_connected = false,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn add_distance_constraint(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        anchor_a: Option<Bound<'_, PyAny>>,
        anchor_b: Option<Bound<'_, PyAny>>,
        length: Option<Bound<'_, PyAny>>,
        hertz: Option<Bound<'_, PyAny>>,
        damping_ratio: Option<Bound<'_, PyAny>>,
        collide_connected: bool,
    ) -> PyResult<PyConstraint> {
        let la = opt_vec3(anchor_a.as_ref(), "anchor_a")?.unwrap_or(Vec3::ZERO);
        let lb = opt_vec3(anchor_b.as_ref(), "anchor_b")?.unwrap_or(Vec3::ZERO);
        let length = opt_real(length.as_ref(), "length")?;
        let hertz = opt_real(hertz.as_ref(), "hertz")?;
        let damping_ratio = opt_real(damping_ratio.as_ref(), "damping_ratio")?;
        let softness = match (hertz, damping_ratio) {
            (Some(hz), zeta) => Softness::Spring { hertz: hz as f32, damping_ratio: zeta.unwrap_or(0.0) as f32 },
            (None, Some(_)) => {
                return Err(value_error("damping_ratio", "needs hertz: only a spring has a damping ratio"))
            }
            (None, None) => Softness::Rigid,
        };
        PyWorld::add_joint(slf, a, b, |ha, hb| {
            let mut d = DistanceJointDesc::new(ha, hb, la, lb);
            d.length = length.map(|l| l as f32);
            d.softness = softness;
            d.collide_connected = collide_connected;
            Ok(d.into())
        })
    }

    /// Makes anchor_a on body a and anchor_b on body b (local frames) coincide,
    /// leaving rotation free: a ball-and-socket joint. a=None pins to the world
    /// point anchor_a. Returns a Constraint.
    ///
    /// For ragdoll shoulders and hips, cone_limit (rad, in (0, pi]) keeps
    /// the angle between the two bodies' copies of a twist axis within a
    /// cone, and twist_limits=(lo, hi) (rad) keeps b's turn about that axis
    /// relative to a in range. The axis is axis_b in b's frame, by default
    /// from the anchor toward b's centre of mass as the bodies are now (a
    /// limb hanging from its joint); the joint starts with no swing or twist.
    #[pyo3(signature = (
        a, b, anchor_a = None, anchor_b = None, *, cone_limit = None, twist_limits = None, axis_b = None,
        collide_connected = false,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn add_ball_constraint(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        anchor_a: Option<Bound<'_, PyAny>>,
        anchor_b: Option<Bound<'_, PyAny>>,
        cone_limit: Option<Bound<'_, PyAny>>,
        twist_limits: Option<Bound<'_, PyAny>>,
        axis_b: Option<Bound<'_, PyAny>>,
        collide_connected: bool,
    ) -> PyResult<PyConstraint> {
        let la = opt_vec3(anchor_a.as_ref(), "anchor_a")?.unwrap_or(Vec3::ZERO);
        let lb = opt_vec3(anchor_b.as_ref(), "anchor_b")?.unwrap_or(Vec3::ZERO);
        let cone = opt_real(cone_limit.as_ref(), "cone_limit")?.map(|c| c as f32);
        let twist = opt_range(twist_limits.as_ref(), "twist_limits")?;
        let axis = opt_vec3(axis_b.as_ref(), "axis_b")?;
        PyWorld::add_joint_renamed(slf, a, b, &[("axis", "axis_b")], |ha, hb| {
            let mut d = BallJointDesc::new(ha, hb, la, lb);
            d.swing_limit = cone;
            d.twist_limits = twist;
            d.local_axis_b = axis;
            d.collide_connected = collide_connected;
            Ok(d.into())
        })
    }

    /// A revolute joint: anchor_a on a and anchor_b on b (local frames)
    /// coincide and axis_a (in a) stays aligned with axis_b (in b), leaving
    /// one turn about the axis (a door, a knee, a wheel). a=None hinges on
    /// the world (anchor_a and axis_a in world coordinates).
    ///
    /// limits=(lo, hi) keeps the angle, in rad within [-pi, pi] and measured
    /// from the pose at which the joint is added, inside the range. A motor
    /// drives the angle: motor_velocity alone drives the angular velocity
    /// (rad/s); motor_target holds an angle, rigidly, or as a spring of
    /// motor_stiffness (N m/rad) and motor_damping (N m s/rad); the torque
    /// is at most motor_max_torque (N m). Solved exactly with the rest of
    /// its tree. Returns a Constraint; raises ValueError naming a bad
    /// argument (a zero axis, lo > hi, a motor with nothing to drive).
    #[pyo3(signature = (
        a, b, anchor_a, anchor_b, axis_a, axis_b, *, limits = None, motor_velocity = None, motor_target = None,
        motor_max_torque = None, motor_stiffness = None, motor_damping = None, collide_connected = false,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn add_hinge_constraint(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        anchor_a: Bound<'_, PyAny>,
        anchor_b: Bound<'_, PyAny>,
        axis_a: Bound<'_, PyAny>,
        axis_b: Bound<'_, PyAny>,
        limits: Option<Bound<'_, PyAny>>,
        motor_velocity: Option<Bound<'_, PyAny>>,
        motor_target: Option<Bound<'_, PyAny>>,
        motor_max_torque: Option<Bound<'_, PyAny>>,
        motor_stiffness: Option<Bound<'_, PyAny>>,
        motor_damping: Option<Bound<'_, PyAny>>,
        collide_connected: bool,
    ) -> PyResult<PyConstraint> {
        let la = vec3(&anchor_a, "anchor_a")?;
        let lb = vec3(&anchor_b, "anchor_b")?;
        let xa = vec3(&axis_a, "axis_a")?;
        let xb = vec3(&axis_b, "axis_b")?;
        let limits = opt_range(limits.as_ref(), "limits")?;
        let motor = motor_from(
            opt_real(motor_velocity.as_ref(), "motor_velocity")?,
            opt_real(motor_target.as_ref(), "motor_target")?,
            opt_real(motor_max_torque.as_ref(), "motor_max_torque")?.unwrap_or(f64::INFINITY),
            opt_real(motor_stiffness.as_ref(), "motor_stiffness")?,
            opt_real(motor_damping.as_ref(), "motor_damping")?,
            "motor_max_torque",
        )?;
        PyWorld::add_joint_renamed(slf, a, b, HINGE_RENAMES, |ha, hb| {
            let mut d = HingeJointDesc::new(ha, hb, la, lb, xa, xb);
            d.limits = limits;
            d.motor = motor;
            d.collide_connected = collide_connected;
            Ok(d.into())
        })
    }

    /// A prismatic joint: b keeps its orientation relative to a and
    /// anchor_b stays on the line through anchor_a along axis_a (in a's
    /// frame), leaving one translation (a piston, a drawer, a lift).
    /// a=None slides along a line of the world. The translation is
    /// axis . (anchor_b - anchor_a) in metres; limits=(lo, hi) keeps it in
    /// range, and the motor drives it as for a hinge, in m/s, m, N/m,
    /// N s/m and N (motor_max_force). Returns a Constraint.
    #[pyo3(signature = (
        a, b, anchor_a, anchor_b, axis_a, *, limits = None, motor_velocity = None, motor_target = None,
        motor_max_force = None, motor_stiffness = None, motor_damping = None, collide_connected = false,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn add_slider_constraint(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        anchor_a: Bound<'_, PyAny>,
        anchor_b: Bound<'_, PyAny>,
        axis_a: Bound<'_, PyAny>,
        limits: Option<Bound<'_, PyAny>>,
        motor_velocity: Option<Bound<'_, PyAny>>,
        motor_target: Option<Bound<'_, PyAny>>,
        motor_max_force: Option<Bound<'_, PyAny>>,
        motor_stiffness: Option<Bound<'_, PyAny>>,
        motor_damping: Option<Bound<'_, PyAny>>,
        collide_connected: bool,
    ) -> PyResult<PyConstraint> {
        let la = vec3(&anchor_a, "anchor_a")?;
        let lb = vec3(&anchor_b, "anchor_b")?;
        let xa = vec3(&axis_a, "axis_a")?;
        let limits = opt_range(limits.as_ref(), "limits")?;
        let motor = motor_from(
            opt_real(motor_velocity.as_ref(), "motor_velocity")?,
            opt_real(motor_target.as_ref(), "motor_target")?,
            opt_real(motor_max_force.as_ref(), "motor_max_force")?.unwrap_or(f64::INFINITY),
            opt_real(motor_stiffness.as_ref(), "motor_stiffness")?,
            opt_real(motor_damping.as_ref(), "motor_damping")?,
            "motor_max_force",
        )?;
        PyWorld::add_joint(slf, a, b, |ha, hb| {
            let mut d = SliderJointDesc::new(ha, hb, la, lb, xa);
            d.limits = limits;
            d.motor = motor;
            d.collide_connected = collide_connected;
            Ok(d.into())
        })
    }

    /// A weld: all six degrees of freedom locked. anchor_a and anchor_b
    /// coincide, and the frames rotation_a (in a) and rotation_b (in b),
    /// quaternions (x, y, z, w), keep one orientation; rotation_a=None is
    /// the identity and rotation_b=None keeps the bodies' relative
    /// orientation at the moment of the call. Returns a Constraint.
    #[pyo3(signature = (a, b, anchor_a, anchor_b, *, rotation_a = None, rotation_b = None, collide_connected = false))]
    #[allow(clippy::too_many_arguments)]
    fn add_fixed_constraint(
        slf: &Bound<'_, Self>,
        a: Option<PyRef<'_, PyBody>>,
        b: PyRef<'_, PyBody>,
        anchor_a: Bound<'_, PyAny>,
        anchor_b: Bound<'_, PyAny>,
        rotation_a: Option<Bound<'_, PyAny>>,
        rotation_b: Option<Bound<'_, PyAny>>,
        collide_connected: bool,
    ) -> PyResult<PyConstraint> {
        let la = vec3(&anchor_a, "anchor_a")?;
        let lb = vec3(&anchor_b, "anchor_b")?;
        let opt_quat = |o: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<Option<tether::Quat>> {
            match o {
                Some(q) if !q.is_none() => Ok(Some(convert::quat(q, name)?)),
                _ => Ok(None),
            }
        };
        let ra = opt_quat(rotation_a.as_ref(), "rotation_a")?;
        let rb = opt_quat(rotation_b.as_ref(), "rotation_b")?;
        PyWorld::add_joint(slf, a, b, |ha, hb| {
            let mut d = FixedJointDesc::new(ha, hb, la, lb);
            d.local_rotation_a = ra;
            d.local_rotation_b = rb;
            d.collide_connected = collide_connected;
            Ok(d.into())
        })
    }

    /// Removes a body and every constraint attached to it. Raises ValueError
    /// for a Body of another World or one already removed.
    fn remove_body(&mut self, body: PyRef<'_, PyBody>) -> PyResult<()> {
        let h = self.live_body(&body)?;
        // The core removes the body's constraints with it: drop their
        // records too (a lookup each, not a scan of every constraint).
        let attached: Vec<JointHandle> = self.core.body_joints(h).map_err(|e| core_err(e, &[]))?.collect();
        self.core.remove_body(h).map_err(|e| core_err(e, &[]))?;
        // Kept until the next step has reported the body's end events.
        if let Some(id) = self.body_ids.remove(&h) {
            self.removed_ids.insert((h.index(), h.generation()), id);
        }
        for j in attached {
            self.joints.remove(&j);
        }
        Ok(())
    }

    /// Removes a constraint. Raises ValueError for a Constraint of another
    /// World or one already removed.
    fn remove_constraint(&mut self, constraint: PyRef<'_, PyConstraint>) -> PyResult<()> {
        let h = self.live_joint(&constraint)?;
        self.core.remove_joint(h).map_err(|e| core_err(e, &[]))?;
        self.joints.remove(&h);
        Ok(())
    }

    /// Advances the world by `steps` steps of `dt` seconds (default: the
    /// World's dt). All steps run in Rust with the GIL released; other Python
    /// threads run meanwhile, but one touching this World gets RuntimeError
    /// until step returns. steps=0 does nothing. An island a step leaves
    /// non-finite or beyond tether's limits is put back (see quarantined()).
    /// Forces applied before the call act in its first step and are then
    /// cleared; the begin and end events of all its steps are in events().
    #[pyo3(signature = (*, dt = None, steps = None), text_signature = "($self, *, dt=None, steps=1)")]
    fn step(&mut self, py: Python<'_>, dt: Option<Bound<'_, PyAny>>, steps: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let dt = match opt_real(dt.as_ref(), "dt")? {
            Some(dt) => check_dt(dt)?,
            None => self.dt,
        };
        let steps = match steps.filter(|s| !s.is_none()) {
            Some(s) => convert::count(integer(&s, "steps")?, "steps")?,
            None => 1,
        };
        let mut stepper = self.stepper();
        let result = py.detach(move || stepper.run(dt, steps));
        result.map_err(|(done, e)| PyValueError::new_err(format!("step {done} of {steps} refused: {e}")))
    }

    /// The bodies, in the order they were added (the rows of positions()).
    fn bodies(slf: &Bound<'_, Self>) -> PyResult<Vec<PyBody>> {
        let w = slf.try_borrow()?;
        Ok(w.core.body_handles().map(|h| PyWorld::body_object(slf, &w, h)).collect())
    }

    /// The constraints, in the order they were added.
    fn constraints(slf: &Bound<'_, Self>) -> PyResult<Vec<PyConstraint>> {
        let w = slf.try_borrow()?;
        Ok(w.core.joint_handles().map(|h| PyWorld::constraint_object(slf, &w, h, w.joints[&h])).collect())
    }

    /// Positions of all bodies as a float64 numpy array of shape (N, 3), in
    /// the order they were added.
    fn positions(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.array(py, |s| s.position.to_array())
    }

    /// Rotations of all bodies as quaternions (x, y, z, w): a float64 numpy
    /// array of shape (N, 4), in the order they were added.
    fn rotations(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.array(py, |s| s.rotation.to_array())
    }

    /// Linear velocities of all bodies, float64 numpy array (N, 3), in the
    /// order they were added.
    fn velocities(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.array(py, |s| s.linear_velocity.to_array())
    }

    /// Angular velocities (rad/s, world frame) of all bodies, float64 numpy
    /// array (N, 3), in the order they were added.
    fn angular_velocities(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.array(py, |s| s.angular_velocity.to_array())
    }

    /// The contact points found by the last step (before it moved the bodies),
    /// as a list of Contact. Empty before the first step.
    fn contacts(slf: &Bound<'_, Self>) -> PyResult<Vec<PyContact>> {
        let py = slf.py();
        let w = slf.try_borrow()?;
        let mut cache: HashMap<BodyHandle, Py<PyBody>> = HashMap::new();
        let mut body = |h: BodyHandle| -> PyResult<Py<PyBody>> {
            if let Some(b) = cache.get(&h) {
                return Ok(b.clone_ref(py));
            }
            let b = Py::new(py, PyWorld::body_object(slf, &w, h))?;
            cache.insert(h, b.clone_ref(py));
            Ok(b)
        };
        let mut out = Vec::new();
        for c in w.core.contacts() {
            out.push(PyContact {
                body_a: body(c.body_a)?,
                body_b: body(c.body_b)?,
                point: tuple3(c.point),
                normal: tuple3(c.normal),
                depth: f64::from(c.depth),
                impulse: f64::from(c.normal_impulse),
            });
        }
        Ok(out)
    }

    /// Counts and timings of the last step, as a dict: bodies,
    /// dynamic_bodies, awake_bodies (dynamic bodies the step integrated and
    /// solved), sleeping_bodies (asleep after it), islands_woken and
    /// islands_slept (sleeping islands woken during the step, and islands
    /// that fell asleep at its end), pairs_tested (0 when nothing could move
    /// and the collision stages were skipped), pairs, manifolds, contacts,
    /// solved_manifolds (those of awake bodies), sensor_pairs (tested for
    /// overlap), overlaps (sensor overlaps after the step), events (in all
    /// steps of the last step() call, as events() lists), constraints,
    /// substeps (taken; more than configured while jointed bodies spin
    /// fast), joint_factorizations and joint_newton_steps (the direct joint
    /// solver's work: factorisations of its joint-space matrix, reused while
    /// a jointed tree is at rest, and Newton steps of its position
    /// projection), the step's own error figures (max_penetration in m,
    /// max_joint_violation in m, max_joint_violation_relative to the joint's
    /// size, max_velocity_residual in m/s: the largest velocity error an
    /// iterative row had before the last pass), quarantined (bodies put back
    /// by the quarantine in all steps of the last step() call; see
    /// quarantined()), and times (seconds per stage: broad_phase,
    /// narrow_phase, prepare, integrate, warm_start, solve, relax,
    /// restitution, store, sensors, events, sleep, and total; all but total
    /// are 0 unless the world's profiling is on).
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.core.stats();
        let d = PyDict::new(py);
        d.set_item("bodies", s.bodies)?;
        d.set_item("dynamic_bodies", s.dynamic_bodies)?;
        d.set_item("awake_bodies", s.awake_bodies)?;
        d.set_item("sleeping_bodies", s.sleeping_bodies)?;
        d.set_item("islands_woken", s.islands_woken)?;
        d.set_item("islands_slept", s.islands_slept)?;
        d.set_item("solved_manifolds", s.solved_manifolds)?;
        d.set_item("sensor_pairs", s.sensor_pairs)?;
        d.set_item("overlaps", s.overlaps)?;
        d.set_item("events", self.events.len())?;
        d.set_item("pairs_tested", s.pairs_tested)?;
        d.set_item("pairs", s.pairs)?;
        d.set_item("manifolds", s.manifolds)?;
        d.set_item("contacts", s.contacts)?;
        d.set_item("constraints", s.joints)?;
        // The step's own error figures (see tether::StepErrors).
        let e = &s.errors;
        d.set_item("max_penetration", e.max_penetration)?;
        d.set_item("max_joint_violation", e.max_joint_violation)?;
        d.set_item("max_joint_violation_relative", e.max_joint_violation_relative)?;
        d.set_item("max_velocity_residual", e.max_velocity_residual)?;
        d.set_item("substeps", s.substeps)?;
        d.set_item("joint_factorizations", s.joint_factorizations)?;
        d.set_item("joint_newton_steps", s.joint_newton_steps)?;
        d.set_item("quarantined", self.quarantined.iter().map(|q| q.bodies.len()).sum::<usize>())?;
        let t = &s.times;
        let times = PyDict::new(py);
        for (name, value) in [
            ("broad_phase", t.broad_phase),
            ("narrow_phase", t.narrow_phase),
            ("prepare", t.prepare),
            ("integrate", t.integrate),
            ("warm_start", t.warm_start),
            ("solve", t.solve),
            ("relax", t.relax),
            ("restitution", t.restitution),
            ("store", t.store),
            ("sensors", t.sensors),
            ("events", t.events),
            ("sleep", t.sleep),
            ("total", t.total),
        ] {
            times.set_item(name, value.as_secs_f64())?;
        }
        d.set_item("times", times)?;
        Ok(d)
    }

    /// The islands the steps of the last step() call put back: a step that
    /// leaves a body non-finite or beyond tether's limits (a solver blow-up)
    /// returns every body linked to it by contacts and constraints to its
    /// pose at that step's start, at rest; other bodies keep the step's
    /// result. One dict per island: reason ("non_finite",
    /// "position_out_of_range", "speed_out_of_range" or
    /// "impulse_out_of_range"), cause (the Body found out of bounds) and
    /// bodies (every Body of the island). Empty when nothing went wrong.
    fn quarantined<'py>(slf: &Bound<'py, Self>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let py = slf.py();
        let w = slf.try_borrow()?;
        let object = |h: BodyHandle| -> PyResult<Option<PyBody>> {
            Ok(w.body_ids.contains_key(&h).then(|| PyWorld::body_object(slf, &w, h)))
        };
        let mut out = Vec::new();
        for q in &w.quarantined {
            let d = PyDict::new(py);
            let reason = match q.reason {
                tether::QuarantineReason::NonFinite => "non_finite",
                tether::QuarantineReason::PositionOutOfRange => "position_out_of_range",
                tether::QuarantineReason::SpeedOutOfRange => "speed_out_of_range",
                tether::QuarantineReason::ImpulseOutOfRange => "impulse_out_of_range",
            };
            d.set_item("reason", reason)?;
            d.set_item("cause", object(q.cause)?)?;
            let bodies: Vec<PyBody> = q.bodies.iter().filter_map(|&h| object(h).transpose()).collect::<PyResult<_>>()?;
            d.set_item("bodies", bodies)?;
            out.push(d);
        }
        Ok(out)
    }

    /// The whole state as bytes: bodies, constraints, settings, dt, time,
    /// ids, and the contact cache used for warm starting. World.restore(blob)
    /// gives a World that steps on bit for bit like this one.
    fn snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.to_blob())
    }

    /// A new World from snapshot() bytes; its bodies() and constraints() have
    /// the ids they had. Raises ValueError naming `blob` for bytes that are
    /// not a snapshot.
    #[staticmethod]
    fn restore(blob: &[u8]) -> PyResult<Self> {
        PyWorld::from_blob(blob)
    }

    /// Pickle support: the snapshot bytes.
    fn __getstate__<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        self.snapshot(py)
    }

    /// Pickle support: replaces this World's state by a snapshot's. Bodies
    /// and constraints obtained before no longer belong to it.
    fn __setstate__(&mut self, state: &[u8]) -> PyResult<()> {
        *self = PyWorld::from_blob(state)?;
        Ok(())
    }

    /// Pickle and copy.deepcopy support: World() then __setstate__(snapshot).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let state = slf.try_borrow()?.snapshot(py);
        PyTuple::new(py, [slf.get_type().into_any(), PyTuple::empty(py).into_any(), state.into_any()])
    }

    fn __repr__(&self) -> String {
        let g = self.core.config().gravity;
        format!(
            "World(bodies={}, constraints={}, time={}, dt={}, gravity=({}, {}, {}))",
            self.core.body_count(),
            self.core.joint_count(),
            self.core.time(),
            self.dt,
            g.x,
            g.y,
            g.z
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_world_survives_its_own_snapshot_format() {
        Python::attach(|_py| {
            let mut w = PyWorld::from_core(tether::World::new(WorldConfig::default()).unwrap(), 0.01);
            let ball = w.core.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 })).unwrap();
            w.body_ids.insert(ball, 0);
            w.next_body_id = 1;
            let j = w.core.add_joint(DistanceJointDesc::new(None, ball, Vec3::new(0.0, 3.0, 0.0), Vec3::ZERO)).unwrap();
            w.joints.insert(j, JointRecord { id: 0, body_a: None, body_b: ball });
            w.next_joint_id = 1;
            w.core.step(0.01).unwrap();
            let blob = w.to_blob();
            let r = PyWorld::from_blob(&blob).unwrap();
            assert_eq!(r.dt, 0.01);
            assert_eq!(r.to_blob(), blob);
            assert_ne!(r.uid, w.uid);
            assert!(PyWorld::from_blob(&blob[..blob.len() - 3]).is_err());
        });
    }
}
