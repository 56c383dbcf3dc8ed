//! The boundary between Python values and tether's: argument parsing with
//! errors that name the Python argument, and the mapping of core errors to
//! Python exceptions.
//!
//! Shapes and types are checked here (a tuple of the wrong length, a string
//! where a number belongs); value domains (finite, positive, non-zero) are left
//! to the core, which checks every input and names the offending field. The
//! core's field names differ from the Python keywords in a few places, so each
//! call site passes its renames to [`core_err`].

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use tether::{Error, Quat, Vec3};

/// A Python 3-tuple of floats.
pub type Tuple3 = (f64, f64, f64);
/// A Python 4-tuple of floats.
pub type Tuple4 = (f64, f64, f64, f64);

/// `ValueError("<argument>: <reason>")`.
pub fn value_error(argument: &str, reason: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{argument}: {reason}"))
}

/// Reads a sequence of exactly `N` real numbers (a tuple, list or numpy array).
pub fn floats<const N: usize>(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<[f64; N]> {
    if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(PyTypeError::new_err(format!("{argument}: expected a sequence of {N} numbers, got a string")));
    }
    let len = obj.len().map_err(|_| {
        PyTypeError::new_err(format!("{argument}: expected a sequence of {N} numbers, got {}", type_name(obj)))
    })?;
    if len != N {
        return Err(value_error(argument, format!("expected {N} numbers, got {len}")));
    }
    let mut out = [0.0; N];
    for (i, slot) in out.iter_mut().enumerate() {
        let item = obj.get_item(i)?;
        *slot = item.extract::<f64>().map_err(|_| {
            PyTypeError::new_err(format!("{argument}[{i}]: expected a number, got {}", type_name(&item)))
        })?;
    }
    Ok(out)
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an object".into())
}

/// A real-number argument. pyo3's own conversion error names the argument
/// only in an exception note (lost before Python 3.11), so scalars are read
/// here, with the name in the message.
pub fn real(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<f64> {
    obj.extract::<f64>()
        .map_err(|_| PyTypeError::new_err(format!("{argument}: expected a number, got {}", type_name(obj))))
}

/// An optional real-number argument (`None` gives `None`).
pub fn opt_real(obj: Option<&Bound<'_, PyAny>>, argument: &str) -> PyResult<Option<f64>> {
    obj.filter(|o| !o.is_none()).map(|o| real(o, argument)).transpose()
}

/// An integer argument (a float is refused, as Python's `range` does).
pub fn integer(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<i64> {
    if obj.is_instance_of::<pyo3::types::PyFloat>() {
        return Err(PyTypeError::new_err(format!("{argument}: expected an integer, got float")));
    }
    obj.extract::<i64>().map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) {
            value_error(argument, "integer out of range")
        } else {
            PyTypeError::new_err(format!("{argument}: expected an integer, got {}", type_name(obj)))
        }
    })
}

/// A 3-vector argument.
pub fn vec3(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<Vec3> {
    let [x, y, z] = floats::<3>(obj, argument)?;
    Ok(Vec3::new(x as f32, y as f32, z as f32))
}

/// An optional 3-vector argument (`None` gives `None`).
pub fn opt_vec3(obj: Option<&Bound<'_, PyAny>>, argument: &str) -> PyResult<Option<Vec3>> {
    obj.filter(|o| !o.is_none()).map(|o| vec3(o, argument)).transpose()
}

/// A quaternion argument in (x, y, z, w) order, as scipy and pybullet use.
///
/// It is normalised here, in f64, before narrowing to f32: a quaternion like
/// (0, 0, 3e38, 3e38) is a fine rotation, but its f32 length overflows and
/// the core would normalise it to zero. Zero and non-finite ones pass through
/// unchanged for the core to refuse.
pub fn quat(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<Quat> {
    let q = floats::<4>(obj, argument)?;
    let [x, y, z, w] = normalised(q).unwrap_or(q);
    Ok(Quat::from_xyzw(x as f32, y as f32, z as f32, w as f32))
}

/// `v / |v|` computed in f64, or `None` when `v` is zero or not finite.
pub fn normalised<const N: usize>(v: [f64; N]) -> Option<[f64; N]> {
    // Scale by the largest component first so the squares cannot overflow.
    if !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    let scale = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if scale == 0.0 {
        return None;
    }
    let len = v.iter().map(|x| (x / scale).powi(2)).sum::<f64>().sqrt() * scale;
    Some(v.map(|x| x / len))
}

/// A non-negative integer that fits `u32` (iteration and step counts).
pub fn count(value: i64, argument: &str) -> PyResult<u32> {
    u32::try_from(value)
        .map_err(|_| value_error(argument, format!("must be an integer in [0, {}], got {value}", u32::MAX)))
}

/// Converts a vector to a Python tuple.
pub fn tuple3(v: Vec3) -> Tuple3 {
    (f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// Converts a quaternion to a Python (x, y, z, w) tuple.
pub fn tuple4(q: Quat) -> Tuple4 {
    (f64::from(q.x), f64::from(q.y), f64::from(q.z), f64::from(q.w))
}

/// Maps a core error to a Python exception. `renames` translates the core's
/// argument names into the Python keywords of the calling method.
///
/// Every core error is the caller's fault (the core refuses input and changes
/// nothing), so each becomes a `ValueError`.
pub fn core_err(err: Error, renames: &[(&str, &str)]) -> PyErr {
    match err {
        Error::InvalidArgument { argument, reason } => {
            let name = renames.iter().find(|(core, _)| *core == argument).map_or(argument, |(_, py)| *py);
            value_error(name, reason)
        }
        Error::StaleBody(_) => PyValueError::new_err("body: it was removed from this World"),
        Error::StaleJoint(_) => PyValueError::new_err("constraint: it was removed from this World"),
        Error::BadSnapshot(why) => value_error("blob", format!("not a tether snapshot: {why}")),
        // `Error` may gain variants; they are still refusals of input.
        #[allow(unreachable_patterns)]
        other => PyValueError::new_err(other.to_string()),
    }
}

/// Renames for the fields of a body description.
pub const BODY_RENAMES: &[(&str, &str)] = &[("linear_velocity", "velocity"), ("kind", "fixed")];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_argument_is_renamed_to_the_python_keyword() {
        Python::attach(|py| {
            let err = core_err(
                Error::InvalidArgument { argument: "linear_velocity", reason: "must be finite".into() },
                BODY_RENAMES,
            );
            assert!(err.is_instance_of::<PyValueError>(py));
            assert_eq!(err.value(py).to_string(), "velocity: must be finite");
            let err =
                core_err(Error::InvalidArgument { argument: "radius", reason: "must be > 0".into() }, BODY_RENAMES);
            assert_eq!(err.value(py).to_string(), "radius: must be > 0");
        });
    }

    #[test]
    fn sequences_of_the_wrong_length_or_type_name_the_argument() {
        Python::attach(|py| {
            let short = py.eval(c"(1.0, 2.0)", None, None).unwrap();
            let err = vec3(&short, "position").unwrap_err();
            assert!(err.is_instance_of::<PyValueError>(py));
            assert_eq!(err.value(py).to_string(), "position: expected 3 numbers, got 2");

            let text = py.eval(c"'abc'", None, None).unwrap();
            let err = vec3(&text, "position").unwrap_err();
            assert!(err.is_instance_of::<PyTypeError>(py));
            assert!(err.value(py).to_string().starts_with("position:"));

            let mixed = py.eval(c"[1.0, 'x', 3.0]", None, None).unwrap();
            let err = vec3(&mixed, "velocity").unwrap_err();
            assert!(err.value(py).to_string().starts_with("velocity[1]:"));

            let list = py.eval(c"[1, 2.5, -3]", None, None).unwrap();
            assert_eq!(vec3(&list, "position").unwrap(), Vec3::new(1.0, 2.5, -3.0));
            let q = py.eval(c"(0.0, 0.0, 1.0, 0.0)", None, None).unwrap();
            assert_eq!(quat(&q, "rotation").unwrap(), Quat::from_xyzw(0.0, 0.0, 1.0, 0.0));
            // Its f32 length would overflow; normalised in f64 it is a quarter turn.
            let big = py.eval(c"(0.0, 0.0, 3e38, 3e38)", None, None).unwrap();
            let h = std::f32::consts::FRAC_1_SQRT_2;
            assert_eq!(quat(&big, "rotation").unwrap(), Quat::from_xyzw(0.0, 0.0, h, h));
            let zero = py.eval(c"(0, 0, 0, 0)", None, None).unwrap();
            assert_eq!(quat(&zero, "rotation").unwrap(), Quat::from_xyzw(0.0, 0.0, 0.0, 0.0));
        });
    }

    #[test]
    fn normalising_in_f64_neither_overflows_nor_underflows() {
        for v in [[3e300, 4e300], [3e-300, 4e-300], [3.0, 4.0]] {
            let [x, y] = normalised(v).unwrap();
            assert!((x - 0.6).abs() < 1e-15 && (y - 0.8).abs() < 1e-15, "{v:?} gave ({x}, {y})");
        }
        assert_eq!(normalised([0.0, 0.0, 0.0]), None);
        assert_eq!(normalised([f64::NAN, 1.0]), None);
        assert_eq!(normalised([f64::INFINITY, 1.0]), None);
    }

    #[test]
    fn counts_refuse_negative_and_oversized_values() {
        Python::attach(|py| {
            assert_eq!(count(7, "steps").unwrap(), 7);
            let err = count(-1, "steps").unwrap_err();
            assert!(err.value(py).to_string().starts_with("steps:"));
            assert!(count(i64::from(u32::MAX) + 1, "iterations").is_err());
        });
    }
}
