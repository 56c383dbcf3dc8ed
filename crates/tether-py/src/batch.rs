//! Batch state: `World.set_positions`, `set_rotations`, `set_velocities`,
//! `set_angular_velocities` write numpy arrays (N, 3) or (N, 4) in one call,
//! and `get_state` / `set_state` read and write one flat vector, for resets
//! in reinforcement learning and parameter sweeps.
//!
//! Every row is checked before any is written, so a refused call changes
//! nothing. Values are checked by the core's own rules: each row is first
//! written to a probe, a one-body World of its own (see [`Probe`]), which
//! refuses exactly what the real World would refuse.

use crate::convert::value_error;
use crate::objects::PyBody;
use crate::world::PyWorld;
use numpy::{PyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::HashMap;
use tether::{BodyDesc, BodyHandle, BodyKind, BodyState, Quat, Shape, Vec3, WorldConfig};

/// One per-body quantity that can be written in bulk.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Field {
    Position,
    Rotation,
    Velocity,
    AngularVelocity,
}

impl Field {
    /// The order of the blocks of `get_state`.
    const ALL: [Field; 4] = [Field::Position, Field::Rotation, Field::Velocity, Field::AngularVelocity];

    /// Numbers per body.
    fn width(self) -> usize {
        if self == Field::Rotation {
            4
        } else {
            3
        }
    }

    /// The Python argument of the setter, named in its errors.
    fn argument(self) -> &'static str {
        match self {
            Field::Position => "positions",
            Field::Rotation => "rotations",
            Field::Velocity => "velocities",
            Field::AngularVelocity => "angular_velocities",
        }
    }

    /// The body's current value (rotations as x, y, z, w).
    fn current(self, s: &BodyState) -> [f32; 4] {
        let v3 = |v: Vec3| [v.x, v.y, v.z, 0.0];
        match self {
            Field::Position => v3(s.position),
            Field::Rotation => s.rotation.to_array(),
            Field::Velocity => v3(s.linear_velocity),
            Field::AngularVelocity => v3(s.angular_velocity),
        }
    }
}

/// A checked value, ready for the core setter.
#[derive(Clone, Copy)]
enum Value {
    Vector(Vec3),
    Rotation(Quat),
}

/// Writes a value with the core setter of its field.
fn write(world: &mut tether::World, h: BodyHandle, field: Field, value: Value) -> Result<(), tether::Error> {
    match (field, value) {
        (Field::Position, Value::Vector(p)) => world.set_position(h, p),
        (Field::Rotation, Value::Rotation(q)) => world.set_rotation(h, q),
        (Field::Velocity, Value::Vector(v)) => world.set_linear_velocity(h, v),
        (Field::AngularVelocity, Value::Vector(w)) => world.set_angular_velocity(h, w),
        _ => unreachable!("values are made for their field"),
    }
}

/// A World of one dynamic body that every row is written to first: what the
/// probe accepts, the real World accepts (the core's setters check values
/// alone, and the probe's body is dynamic, as every body written to is:
/// fixed bodies' rows are compared, not written).
struct Probe {
    world: tether::World,
    body: BodyHandle,
}

impl Probe {
    fn new() -> Probe {
        let mut world = tether::World::new(WorldConfig::default()).expect("the default settings are valid");
        let body = world.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 1.0 })).expect("a unit sphere is valid");
        Probe { world, body }
    }

    fn check(&mut self, field: Field, value: Value) -> Result<(), String> {
        write(&mut self.world, self.body, field, value).map_err(|e| match e {
            tether::Error::InvalidArgument { reason, .. } => reason,
            other => other.to_string(),
        })
    }
}

/// A write that passed every check.
struct Write {
    handle: BodyHandle,
    field: Field,
    value: Value,
}

/// Reads `obj` as a float64 array of `shape` (numpy's conversion, so lists,
/// tuples and arrays of any real dtype are taken). Returns it row-major.
pub(crate) fn read_array(obj: &Bound<'_, PyAny>, argument: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let py = obj.py();
    let shown = |s: &[usize]| match s {
        [n] => format!("({n},)"),
        _ => format!("({})", s.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    };
    if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(PyTypeError::new_err(format!("{argument}: expected an array of shape {}, got a string", shown(shape))));
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let array = py.import("numpy")?.call_method("asarray", (obj,), Some(&kwargs)).map_err(|e| {
        let why = e.value(py).to_string();
        if e.is_instance_of::<PyTypeError>(py) {
            PyTypeError::new_err(format!("{argument}: expected an array of numbers of shape {}: {why}", shown(shape)))
        } else {
            value_error(argument, format!("expected an array of numbers of shape {}: {why}", shown(shape)))
        }
    })?;
    let array: PyReadonlyArrayDyn<'_, f64> = array.extract()?;
    let got = array.shape();
    let empty_ok = got.iter().product::<usize>() == 0 && shape.iter().product::<usize>() == 0;
    if got != shape && !empty_ok {
        return Err(value_error(argument, format!("expected shape {}, got shape {}", shown(shape), shown(got))));
    }
    Ok(array.as_array().iter().copied().collect())
}

fn shown_row(row: &[f64]) -> String {
    format!("({})", row.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", "))
}

impl PyWorld {
    /// The bodies a setter writes: all of them in `bodies()` order, or the
    /// given subset (each checked to be a live Body of this World, once).
    fn targets(&self, bodies: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<BodyHandle>> {
        let Some(bodies) = bodies.filter(|b| !b.is_none()) else {
            return Ok(self.core.body_handles().collect());
        };
        let items = bodies
            .try_iter()
            .map_err(|_| PyTypeError::new_err("bodies: expected a sequence of Body"))?
            .collect::<PyResult<Vec<_>>>()?;
        let mut handles: Vec<BodyHandle> = Vec::with_capacity(items.len());
        let mut seen: HashMap<BodyHandle, usize> = HashMap::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let body = item.cast::<PyBody>().map_err(|_| {
                let ty = item.get_type().name().map(|n| n.to_string()).unwrap_or_default();
                PyTypeError::new_err(format!("bodies[{i}]: expected a Body, got {ty}"))
            })?;
            let h = self.live_body(body.get()).map_err(|e| {
                let why = e.value(item.py()).to_string();
                PyValueError::new_err(format!("bodies[{i}]: {}", why.strip_prefix("body: ").unwrap_or(&why)))
            })?;
            if let Some(j) = seen.insert(h, i) {
                return Err(value_error(&format!("bodies[{i}]"), format!("Body {} is also bodies[{j}]", body.get().id)));
            }
            handles.push(h);
        }
        Ok(handles)
    }

    /// Checks the rows of one field for `handles` and returns the writes they
    /// make. `rows` is row-major, `field.width()` numbers per body; `name(i)`
    /// names row i in errors.
    fn check_rows(
        &self,
        probe: &mut Probe,
        field: Field,
        handles: &[BodyHandle],
        rows: &[f64],
        name: &dyn Fn(usize) -> String,
    ) -> PyResult<Vec<Write>> {
        let width = field.width();
        let mut writes = Vec::with_capacity(handles.len());
        for (i, (&handle, row)) in handles.iter().zip(rows.chunks_exact(width)).enumerate() {
            if let Some(bad) = row.iter().find(|x| !x.is_finite()) {
                return Err(value_error(&name(i), format!("must be finite, got {bad} in {}", shown_row(row))));
            }
            let state = self.core.body(handle).map_err(|e| crate::convert::core_err(e, &[]))?;
            let narrow: Vec<f32> = row.iter().map(|&x| x as f32).collect();
            let current = field.current(&state);
            if state.kind == BodyKind::Fixed {
                // A fixed body never moves: its row may only repeat what it is.
                if narrow[..] != current[..width] {
                    let now: Vec<f64> = current[..width].iter().map(|&x| f64::from(x)).collect();
                    return Err(value_error(
                        &name(i),
                        format!(
                            "Body {} is fixed: its row must equal its current value {}, got {}",
                            self.body_ids[&handle],
                            shown_row(&now),
                            shown_row(row)
                        ),
                    ));
                }
                continue;
            }
            let value = if field == Field::Rotation {
                // Normalised in f64 before narrowing, as the Body.rotation setter does.
                let q = [row[0], row[1], row[2], row[3]];
                let [x, y, z, w] = crate::convert::normalised(q).unwrap_or(q);
                Value::Rotation(Quat::from_xyzw(x as f32, y as f32, z as f32, w as f32))
            } else {
                Value::Vector(Vec3::new(narrow[0], narrow[1], narrow[2]))
            };
            probe.check(field, value).map_err(|why| value_error(&name(i), why))?;
            writes.push(Write { handle, field, value });
        }
        Ok(writes)
    }

    /// Writes checked values. The probe accepted each, so the core accepts
    /// each; should it not, the error is still raised (never a panic).
    fn apply(&mut self, writes: &[Write]) -> PyResult<()> {
        for w in writes {
            write(&mut self.core, w.handle, w.field, w.value).map_err(|e| crate::convert::core_err(e, &[]))?;
        }
        Ok(())
    }

    fn set_field(&mut self, field: Field, values: &Bound<'_, PyAny>, bodies: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let handles = self.targets(bodies)?;
        let argument = field.argument();
        let rows = read_array(values, argument, &[handles.len(), field.width()])?;
        let writes = self.check_rows(&mut Probe::new(), field, &handles, &rows, &|i| format!("{argument}[{i}]"))?;
        self.apply(&writes)
    }
}

#[pymethods]
impl PyWorld {
    /// Sets the positions of the body origins from an (N, 3) array (any
    /// sequence of rows of numbers), in bodies() order, or in the order of
    /// `bodies` (a sequence of this World's Body) when given. A teleport:
    /// velocities are kept. Rows of fixed bodies must equal their current
    /// values (they never move).
    ///
    /// Raises ValueError naming `positions` (or `positions[i]`, `bodies[i]`)
    /// for a wrong shape, a non-finite or out-of-range value, a changed
    /// fixed body, or a Body of another World; a refused call changes nothing.
    #[pyo3(signature = (positions, *, bodies = None))]
    fn set_positions(&mut self, positions: Bound<'_, PyAny>, bodies: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        self.set_field(Field::Position, &positions, bodies.as_ref())
    }

    /// Sets the orientations from an (N, 4) array of quaternions (x, y, z, w),
    /// each normalised, in bodies() order or the order of `bodies`. Rows of
    /// fixed bodies must equal their current values. Raises ValueError naming
    /// `rotations[i]` for a zero or non-finite quaternion; a refused call
    /// changes nothing.
    #[pyo3(signature = (rotations, *, bodies = None))]
    fn set_rotations(&mut self, rotations: Bound<'_, PyAny>, bodies: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        self.set_field(Field::Rotation, &rotations, bodies.as_ref())
    }

    /// Sets the linear velocities (m/s) from an (N, 3) array, in bodies()
    /// order or the order of `bodies`. Rows of fixed bodies must be zero.
    /// Raises ValueError naming `velocities[i]` for a non-finite or too large
    /// speed; a refused call changes nothing.
    #[pyo3(signature = (velocities, *, bodies = None))]
    fn set_velocities(&mut self, velocities: Bound<'_, PyAny>, bodies: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        self.set_field(Field::Velocity, &velocities, bodies.as_ref())
    }

    /// Sets the angular velocities (rad/s, world frame) from an (N, 3) array,
    /// in bodies() order or the order of `bodies`. Rows of fixed bodies must
    /// be zero. Raises ValueError naming `angular_velocities[i]`; a refused
    /// call changes nothing.
    #[pyo3(signature = (angular_velocities, *, bodies = None))]
    fn set_angular_velocities(
        &mut self,
        angular_velocities: Bound<'_, PyAny>,
        bodies: Option<Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        self.set_field(Field::AngularVelocity, &angular_velocities, bodies.as_ref())
    }

    /// The state of every body as one flat float64 array of 13·N numbers, in
    /// blocks: positions (N·3), rotations (N·4, x y z w), velocities (N·3),
    /// angular velocities (N·3), each in bodies() order. set_state() writes
    /// it back.
    ///
    /// Meant for resets (reinforcement learning, sweeps): it holds no contact
    /// cache or time, so stepping after set_state() is close to, but not bit
    /// for bit, stepping from when the state was read; snapshot() and
    /// World.restore() are the exact save.
    fn get_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let states: Vec<BodyState> =
            self.core.body_handles().map(|h| self.core.body(h).expect("listed bodies exist")).collect();
        let mut out = Vec::with_capacity(13 * states.len());
        for field in Field::ALL {
            for s in &states {
                out.extend(field.current(s)[..field.width()].iter().map(|&x| f64::from(x)));
            }
        }
        PyArray1::from_vec(py, out)
    }

    /// Writes a get_state() array back: 13·N numbers (any 1-D sequence) in
    /// the blocks get_state() describes. Rotations are written before
    /// positions, so each body ends at the given position and rotation.
    /// Entries of fixed bodies must equal their current values.
    ///
    /// Raises ValueError naming `state` (or `state[k]`, the first number of
    /// the offending body's entry) for a wrong length, a non-finite or
    /// out-of-range value or a changed fixed body; a refused call changes
    /// nothing.
    fn set_state(&mut self, state: Bound<'_, PyAny>) -> PyResult<()> {
        let handles: Vec<BodyHandle> = self.core.body_handles().collect();
        let n = handles.len();
        let flat = read_array(&state, "state", &[13 * n])?;
        let mut probe = Probe::new();
        let mut writes = Vec::with_capacity(4 * n);
        let mut start = 0;
        for field in Field::ALL {
            let width = field.width();
            let block = &flat[start..start + width * n];
            let name = |i: usize| format!("state[{}]", start + width * i);
            writes.push(self.check_rows(&mut probe, field, &handles, block, &name)?);
            start += width * n;
        }
        // Rotations first: set_rotation keeps the origin, set_position then
        // places it.
        for i in [1, 0, 2, 3] {
            self.apply(&writes[i])?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probe_refuses_what_the_core_refuses() {
        let mut p = Probe::new();
        assert!(p.check(Field::Position, Value::Vector(Vec3::splat(1.0))).is_ok());
        let far = Value::Vector(Vec3::new(2.0 * tether::limits::MAX_COORDINATE, 0.0, 0.0));
        assert!(p.check(Field::Position, far).unwrap_err().contains("within"));
        assert!(p.check(Field::Velocity, Value::Vector(Vec3::new(f32::NAN, 0.0, 0.0))).is_err());
        let fast = Value::Vector(Vec3::new(0.0, 2.0 * tether::limits::MAX_SPEED, 0.0));
        assert!(p.check(Field::AngularVelocity, fast).is_err());
        assert!(p.check(Field::Rotation, Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0))).is_err());
        assert!(p.check(Field::Rotation, Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 1.0))).is_ok());
    }

    #[test]
    fn state_blocks_are_thirteen_numbers_per_body() {
        assert_eq!(Field::ALL.iter().map(|f| f.width()).sum::<usize>(), 13);
        assert_eq!(Field::ALL[0], Field::Position);
    }
}
