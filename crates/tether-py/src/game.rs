//! The game-facing part of `tether.World`: forces on many bodies at once,
//! scene queries (`cast_ray`, `cast_rays`, `cast_sphere`, `bodies_at`,
//! `bodies_in_box`) and the events of the last `step()` call; with the
//! `RayHit` and `Event` classes they return. Every check and computation is
//! the core's; this module converts arguments and results.

use crate::batch::read_array;
use crate::convert::{core_err, floats, real, tuple3, value_error, vec3, Tuple3};
use crate::objects::PyBody;
use crate::world::PyWorld;
use numpy::ndarray::{Array1, Array2};
use numpy::{PyArray1, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::collections::HashMap;
use tether::{BodyHandle, BodyKind, ContactEventKind, QueryFilter, Vec3};

/// What a ray or a moving sphere hit first: body (Body), point (x, y, z) on
/// its surface, normal (x, y, z), the body's outward unit normal there, and
/// distance, how far the ray (or the sphere's centre) travelled, m.
#[pyclass(name = "RayHit", module = "tether", frozen)]
pub struct PyRayHit {
    body: Py<PyBody>,
    point: Tuple3,
    normal: Tuple3,
    distance: f64,
}

#[pymethods]
impl PyRayHit {
    /// The Body hit.
    #[getter]
    fn body(&self, py: Python<'_>) -> Py<PyBody> {
        self.body.clone_ref(py)
    }

    /// The point hit (x, y, z), world frame, on the body's surface.
    #[getter]
    fn point(&self) -> Tuple3 {
        self.point
    }

    /// The body's outward unit normal at the point; against the ray for a ray
    /// that starts inside the body.
    #[getter]
    fn normal(&self) -> Tuple3 {
        self.normal
    }

    /// How far along the (normalised) direction the hit is, m.
    #[getter]
    fn distance(&self) -> f64 {
        self.distance
    }

    fn __repr__(&self) -> String {
        let f = |v: Tuple3| format!("({}, {}, {})", v.0 as f32, v.1 as f32, v.2 as f32);
        format!(
            "RayHit(body={}, distance={}, point={}, normal={})",
            self.body.get().id,
            self.distance as f32,
            f(self.point),
            f(self.normal)
        )
    }
}

/// A change of touching in the last step() call: kind ("begin" when two
/// shapes start touching or start overlapping a sensor, "end" when they part
/// or one is removed), body_a and body_b (Body; for a sensor pair body_a is
/// the sensor), sensor (whether a sensor is involved) and impulse (for a
/// contact that begins, the largest normal impulse one of its points applied
/// over that step, N·s; 0 for sensors and ends).
#[pyclass(name = "Event", module = "tether", frozen)]
pub struct PyEvent {
    kind: &'static str,
    body_a: Py<PyBody>,
    body_b: Py<PyBody>,
    sensor: bool,
    impulse: f64,
}

#[pymethods]
impl PyEvent {
    /// "begin" or "end".
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }

    /// The first Body (the sensor, for a sensor pair).
    #[getter]
    fn body_a(&self, py: Python<'_>) -> Py<PyBody> {
        self.body_a.clone_ref(py)
    }

    /// The second Body.
    #[getter]
    fn body_b(&self, py: Python<'_>) -> Py<PyBody> {
        self.body_b.clone_ref(py)
    }

    /// Whether a sensor is involved (an overlap, not a contact).
    #[getter]
    fn sensor(&self) -> bool {
        self.sensor
    }

    /// The largest normal impulse of the pair's points over the step it
    /// began in, N·s; 0 for sensors and for "end".
    #[getter]
    fn impulse(&self) -> f64 {
        self.impulse
    }

    fn __repr__(&self) -> String {
        format!(
            "Event({}, body_a={}, body_b={}, sensor={}, impulse={})",
            self.kind,
            self.body_a.get().id,
            self.body_b.get().id,
            if self.sensor { "True" } else { "False" },
            self.impulse as f32
        )
    }
}

/// The `exclude` argument: None, a Body, or a sequence of Body, each a live
/// Body of this World.
fn excluded(w: &PyWorld, exclude: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<BodyHandle>> {
    let Some(obj) = exclude.filter(|o| !o.is_none()) else { return Ok(Vec::new()) };
    let named = |e: PyErr, at: String| {
        let why = e.value(obj.py()).to_string();
        PyValueError::new_err(format!("{at}: {}", why.strip_prefix("body: ").unwrap_or(&why)))
    };
    if let Ok(body) = obj.cast::<PyBody>() {
        return Ok(vec![w.live_body(body.get()).map_err(|e| named(e, "exclude".into()))?]);
    }
    let items = obj
        .try_iter()
        .map_err(|_| PyTypeError::new_err("exclude: expected a Body, a sequence of Body, or None"))?
        .collect::<PyResult<Vec<_>>>()?;
    items
        .iter()
        .enumerate()
        .map(|(i, item)| {
            let body = item.cast::<PyBody>().map_err(|_| PyTypeError::new_err(format!("exclude[{i}]: expected a Body")))?;
            w.live_body(body.get()).map_err(|e| named(e, format!("exclude[{i}]")))
        })
        .collect()
}

/// A collision mask argument.
fn mask(m: i64) -> PyResult<u32> {
    crate::bodies::bit_set(m, "mask")
}

/// A `max_distance` argument: a number >= 0, inf for no limit.
fn max_distance(d: f64) -> PyResult<f32> {
    if d.is_nan() || d < 0.0 {
        return Err(value_error("max_distance", format!("must be >= 0 (inf for no limit), got {d}")));
    }
    Ok(d as f32)
}

/// Reads an (N, 3) array of rows (any sequence of rows or array), N free.
fn rows3(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<Vec<Vec3>> {
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let array = py
        .import("numpy")?
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|e| value_error(argument, format!("expected an (N, 3) array of numbers: {}", e.value(py))))?;
    let array: PyReadonlyArrayDyn<'_, f64> = array.extract()?;
    let shape = array.shape().to_vec();
    let n = match shape[..] {
        [n, 3] => n,
        [0] => 0,
        _ => return Err(value_error(argument, format!("expected shape (N, 3), got {shape:?}"))),
    };
    let flat = read_array(obj, argument, &[n, 3])?;
    Ok(flat.chunks_exact(3).map(|r| Vec3::new(r[0] as f32, r[1] as f32, r[2] as f32)).collect())
}

impl PyWorld {
    fn body_py(slf: &Bound<'_, Self>, w: &PyWorld, h: BodyHandle, cache: &mut HashMap<BodyHandle, Py<PyBody>>) -> PyResult<Py<PyBody>> {
        if let Some(b) = cache.get(&h) {
            return Ok(b.clone_ref(slf.py()));
        }
        let id = w.body_ids.get(&h).copied().unwrap_or(u64::MAX);
        let b = Py::new(slf.py(), PyBody { world: slf.clone().unbind(), uid: w.uid, handle: h, id })?;
        cache.insert(h, b.clone_ref(slf.py()));
        Ok(b)
    }

    fn hit(slf: &Bound<'_, Self>, w: &PyWorld, hit: Option<tether::RayHit>) -> PyResult<Option<PyRayHit>> {
        hit.map(|h| {
            Ok(PyRayHit {
                body: PyWorld::body_py(slf, w, h.body, &mut HashMap::new())?,
                point: tuple3(h.point),
                normal: tuple3(h.normal),
                distance: f64::from(h.distance),
            })
        })
        .transpose()
    }
}

#[pymethods]
impl PyWorld {
    /// Applies forces to many bodies for the next step at once: forces is an
    /// (N, 3) array (N, world frame) and bodies a sequence of N Body, each
    /// force at its body's centre of mass (a body listed twice gets both).
    ///
    /// Raises ValueError naming `bodies[i]` for a fixed or kinematic body or
    /// a Body of another World, and `forces` (or `forces[i]`) for a wrong
    /// shape, a non-finite row or a total beyond tether's limit; every row is
    /// checked first, and a refused call changes nothing.
    fn apply_forces(&mut self, bodies: Bound<'_, PyAny>, forces: Bound<'_, PyAny>) -> PyResult<()> {
        let items = bodies
            .try_iter()
            .map_err(|_| PyTypeError::new_err("bodies: expected a sequence of Body"))?
            .collect::<PyResult<Vec<_>>>()?;
        let mut handles = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let body = item.cast::<PyBody>().map_err(|_| PyTypeError::new_err(format!("bodies[{i}]: expected a Body")))?;
            let h = self.live_body(body.get()).map_err(|e| {
                let why = e.value(item.py()).to_string();
                PyValueError::new_err(format!("bodies[{i}]: {}", why.strip_prefix("body: ").unwrap_or(&why)))
            })?;
            let kind = self.core.body(h).map_err(|e| core_err(e, &[]))?.kind;
            if kind != BodyKind::Dynamic {
                return Err(value_error(&format!("bodies[{i}]"), format!("Body {} is {}: forces move dynamic bodies only", body.get().id, crate::world::kind_name(kind))));
            }
            handles.push(h);
        }
        let rows = read_array(&forces, "forces", &[handles.len(), 3])?;
        let limit = f64::from(tether::limits::MAX_FORCE);
        // Each body's total (what it carries already plus this call's rows),
        // in f64, checked before anything is applied.
        let mut totals: HashMap<BodyHandle, [f64; 3]> = HashMap::new();
        let mut applied = Vec::with_capacity(handles.len());
        for (i, (&h, row)) in handles.iter().zip(rows.chunks_exact(3)).enumerate() {
            if !row.iter().all(|x| x.is_finite()) {
                return Err(value_error(&format!("forces[{i}]"), format!("must be finite, got ({}, {}, {})", row[0], row[1], row[2])));
            }
            let f = Vec3::new(row[0] as f32, row[1] as f32, row[2] as f32);
            let (current, torque) = self.core.applied_force(h).map_err(|e| core_err(e, &[]))?;
            let t = totals.entry(h).or_insert([f64::from(current.x), f64::from(current.y), f64::from(current.z)]);
            for k in 0..3 {
                t[k] += f64::from(f[k]);
            }
            let norm = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
            if norm.is_nan() || norm > limit || !f.is_finite() || !torque.is_finite() {
                return Err(value_error(&format!("forces[{i}]"), format!("the body's total force this step would exceed {limit:e} N")));
            }
            applied.push((h, f));
        }
        for (h, f) in applied {
            self.core.apply_force(h, f, None).map_err(|e| core_err(e, &[]))?;
        }
        Ok(())
    }

    /// The first body a ray from origin (x, y, z) along direction (any
    /// non-zero length; distances are in metres along it) hits within
    /// max_distance, as a RayHit, or None. mask selects the bodies seen (those
    /// whose groups meet it); exclude is a Body or a sequence of Body not to
    /// hit. Shapes are solid: a ray starting inside a body hits it at
    /// distance 0. Sensors are seen (leave them out with mask). Answered from
    /// a bounding-volume tree: O(log N) for N bodies.
    ///
    /// Raises ValueError naming `direction` for a zero or non-finite
    /// direction, `origin` for a bad origin, `max_distance` for a negative or
    /// NaN one, `mask` for a mask outside [0, 0xFFFFFFFF] and `exclude` for a
    /// Body of another World.
    #[pyo3(signature = (origin, direction, *, max_distance = f64::INFINITY, mask = 0xFFFF_FFFF, exclude = None),
           text_signature = "($self, origin, direction, *, max_distance=math.inf, mask=4294967295, exclude=None)")]
    fn cast_ray(
        slf: &Bound<'_, Self>,
        origin: Bound<'_, PyAny>,
        direction: Bound<'_, PyAny>,
        max_distance: f64,
        mask: i64,
        exclude: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Option<PyRayHit>> {
        let o = vec3(&origin, "origin")?;
        let d = vec3(&direction, "direction")?;
        let limit = self::max_distance(max_distance)?;
        let m = self::mask(mask)?;
        let w = slf.try_borrow()?;
        let ex = excluded(&w, exclude.as_ref())?;
        let filter = QueryFilter { mask: m, exclude: &ex, exclude_sensors: false };
        let hit = w.core.cast_ray(o, d, limit, &filter).map_err(|e| core_err(e, &[]))?;
        PyWorld::hit(slf, &w, hit)
    }

    /// Casts a batch of rays in Rust (lidar-like sensing): origins and
    /// directions are (N, 3) arrays. Returns (distances, body_ids, normals):
    /// float64 (N,) with inf for a miss, int64 (N,) Body ids with -1 for a
    /// miss, and float64 (N, 3) unit normals (zero for a miss). The GIL is
    /// released while the rays are cast. max_distance and mask as cast_ray.
    ///
    /// Raises ValueError naming `origins` or `directions` (or the row,
    /// `directions[i]`) for a wrong shape, a zero or non-finite direction, a
    /// bad origin or a length mismatch; every row is checked first.
    #[pyo3(signature = (origins, directions, *, max_distance = f64::INFINITY, mask = 0xFFFF_FFFF),
           text_signature = "($self, origins, directions, *, max_distance=math.inf, mask=4294967295)")]
    fn cast_rays<'py>(
        &self,
        py: Python<'py>,
        origins: Bound<'py, PyAny>,
        directions: Bound<'py, PyAny>,
        max_distance: f64,
        mask: i64,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let o = rows3(&origins, "origins")?;
        let d = rows3(&directions, "directions")?;
        if o.len() != d.len() {
            return Err(value_error("directions", format!("{} directions for {} origins: one each", d.len(), o.len())));
        }
        for (i, v) in d.iter().enumerate() {
            if !(v.is_finite() && v.length() > 1e-6) {
                return Err(value_error(&format!("directions[{i}]"), format!("must be a finite non-zero direction, got {v}")));
            }
        }
        let limit = self::max_distance(max_distance)?;
        let m = self::mask(mask)?;
        let filter = QueryFilter { mask: m, exclude: &[], exclude_sensors: false };
        let core = &self.core;
        let mut hits = Vec::new();
        py.detach(|| core.cast_rays(&o, &d, limit, &filter, &mut hits)).map_err(|e| core_err(e, &[]))?;
        let n = hits.len();
        let mut distances = Vec::with_capacity(n);
        let mut ids = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(3 * n);
        for h in &hits {
            match h {
                Some(h) => {
                    distances.push(f64::from(h.distance));
                    ids.push(self.body_ids.get(&h.body).map_or(-1, |&id| id as i64));
                    normals.extend(h.normal.to_array().iter().map(|&x| f64::from(x)));
                }
                None => {
                    distances.push(f64::INFINITY);
                    ids.push(-1);
                    normals.extend([0.0; 3]);
                }
            }
        }
        let distances = PyArray1::from_owned_array(py, Array1::from_vec(distances));
        let ids = PyArray1::from_owned_array(py, Array1::from_vec(ids));
        let normals = PyArray2::from_owned_array(py, Array2::from_shape_vec((n, 3), normals).expect("n rows of 3"));
        PyTuple::new(py, [distances.into_any(), ids.into_any(), normals.into_any()])
    }

    /// The first body a sphere of radius moving from origin along direction
    /// touches within max_distance of travel, as a RayHit (point: where it
    /// touches; distance: how far the centre travelled), or None. A sphere
    /// overlapping a body where it starts hits it at distance 0. mask and
    /// exclude as cast_ray.
    ///
    /// Raises ValueError naming `radius` for a radius outside tether's size
    /// limits, and the other arguments as cast_ray does.
    #[pyo3(signature = (origin, radius, direction, *, max_distance = f64::INFINITY, mask = 0xFFFF_FFFF, exclude = None),
           text_signature = "($self, origin, radius, direction, *, max_distance=math.inf, mask=4294967295, exclude=None)")]
    #[allow(clippy::too_many_arguments)]
    fn cast_sphere(
        slf: &Bound<'_, Self>,
        origin: Bound<'_, PyAny>,
        radius: Bound<'_, PyAny>,
        direction: Bound<'_, PyAny>,
        max_distance: f64,
        mask: i64,
        exclude: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Option<PyRayHit>> {
        let o = vec3(&origin, "origin")?;
        let r = real(&radius, "radius")? as f32;
        let d = vec3(&direction, "direction")?;
        let limit = self::max_distance(max_distance)?;
        let m = self::mask(mask)?;
        let w = slf.try_borrow()?;
        let ex = excluded(&w, exclude.as_ref())?;
        let filter = QueryFilter { mask: m, exclude: &ex, exclude_sensors: false };
        let hit = w.core.cast_sphere(o, r, d, limit, &filter).map_err(|e| core_err(e, &[]))?;
        PyWorld::hit(slf, &w, hit)
    }

    /// The bodies whose shapes contain point (x, y, z) (the surface counts),
    /// as a list of Body in the order they were added. Sensors included.
    ///
    /// Raises ValueError naming `point` for a non-finite or out-of-range point.
    fn bodies_at(slf: &Bound<'_, Self>, point: Bound<'_, PyAny>) -> PyResult<Vec<Py<PyBody>>> {
        let p = vec3(&point, "point")?;
        let w = slf.try_borrow()?;
        let found = w.core.bodies_at(p, &QueryFilter::default()).map_err(|e| core_err(e, &[]))?;
        let mut cache = HashMap::new();
        found.into_iter().map(|h| PyWorld::body_py(slf, &w, h, &mut cache)).collect()
    }

    /// The bodies whose bounding boxes overlap the axis-aligned box from lo
    /// to hi (x, y, z each; a plane's solid side counts), as a list of Body
    /// in the order they were added. Bounding boxes are conservative: a body
    /// listed may not touch the box itself.
    ///
    /// Raises ValueError naming `lo` or `hi` for non-finite corners and `hi`
    /// when it is below lo on an axis.
    fn bodies_in_box(slf: &Bound<'_, Self>, lo: Bound<'_, PyAny>, hi: Bound<'_, PyAny>) -> PyResult<Vec<Py<PyBody>>> {
        let [lx, ly, lz] = floats::<3>(&lo, "lo")?;
        let [hx, hy, hz] = floats::<3>(&hi, "hi")?;
        let lo = Vec3::new(lx as f32, ly as f32, lz as f32);
        let hi = Vec3::new(hx as f32, hy as f32, hz as f32);
        let w = slf.try_borrow()?;
        let found = w.core.bodies_in_box(lo, hi, &QueryFilter::default()).map_err(|e| core_err(e, &[]))?;
        let mut cache = HashMap::new();
        found.into_iter().map(|h| PyWorld::body_py(slf, &w, h, &mut cache)).collect()
    }

    /// The Events of the last step() call, across all its steps, in order:
    /// step by step, and within a step by body pair (the end events of
    /// bodies removed before it first). Each pair's events alternate, begin
    /// first. Empty before the first step and after restore().
    fn events(slf: &Bound<'_, Self>) -> PyResult<Vec<PyEvent>> {
        let w = slf.try_borrow()?;
        let mut cache: HashMap<BodyHandle, Py<PyBody>> = HashMap::new();
        let mut body = |(h, id): (BodyHandle, u64)| -> PyResult<Py<PyBody>> {
            if let Some(b) = cache.get(&h) {
                return Ok(b.clone_ref(slf.py()));
            }
            let b = Py::new(slf.py(), PyBody { world: slf.clone().unbind(), uid: w.uid, handle: h, id })?;
            cache.insert(h, b.clone_ref(slf.py()));
            Ok(b)
        };
        let mut out = Vec::with_capacity(w.events.len());
        for e in &w.events {
            out.push(PyEvent {
                kind: match e.kind {
                    ContactEventKind::Begin => "begin",
                    ContactEventKind::End => "end",
                },
                body_a: body(e.body_a)?,
                body_b: body(e.body_b)?,
                sensor: e.sensor,
                impulse: f64::from(e.impulse),
            });
        }
        Ok(out)
    }

    /// The pairs with a sensor in them that overlap now, as a list of
    /// (sensor, Body) tuples in a fixed order (by body pair).
    fn sensor_overlaps(slf: &Bound<'_, Self>) -> PyResult<Vec<(Py<PyBody>, Py<PyBody>)>> {
        let w = slf.try_borrow()?;
        let mut cache = HashMap::new();
        w.core
            .sensor_overlaps()
            .into_iter()
            .map(|(a, b)| Ok((PyWorld::body_py(slf, &w, a, &mut cache)?, PyWorld::body_py(slf, &w, b, &mut cache)?)))
            .collect()
    }
}
