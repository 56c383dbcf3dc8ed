//! `World.add_mesh` and `World.add_heightfield`: static geometry (fixed or
//! kinematic bodies) from numpy arrays. The arrays' shapes and dtypes are
//! checked here; their values (finite, in range, no degenerate triangle) by
//! the core, whose errors name the argument.

use crate::convert::{opt_real, opt_vec3, quat, value_error, vec3};
use crate::objects::PyBody;
use crate::world::PyWorld;
use numpy::PyReadonlyArrayDyn;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tether::{BodyDesc, Shape, Vec3};

/// The core's names for what the Python methods call otherwise.
const RENAMES: &[(&str, &str)] = &[("linear_velocity", "velocity"), ("rows", "heights"), ("cols", "heights")];

/// `numpy.asarray(obj, **kwargs)`, refusing strings, with errors naming the
/// argument and the shape expected.
fn as_array<'py>(obj: &Bound<'py, PyAny>, argument: &str, expected: &str, dtype: Option<&str>) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(PyTypeError::new_err(format!("{argument}: expected an array of shape {expected}, got a string")));
    }
    let kwargs = PyDict::new(py);
    if let Some(d) = dtype {
        kwargs.set_item("dtype", d)?;
    }
    py.import("numpy")?.call_method("asarray", (obj,), Some(&kwargs)).map_err(|e| {
        let why = e.value(py).to_string();
        if e.is_instance_of::<PyTypeError>(py) {
            PyTypeError::new_err(format!("{argument}: expected an array of numbers of shape {expected}: {why}"))
        } else {
            value_error(argument, format!("expected an array of numbers of shape {expected}: {why}"))
        }
    })
}

fn shown(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// Checks an array is 2-D with `width` columns (when given) and returns its
/// (rows, columns). An empty sequence counts as zero rows.
fn rows_of(array: &Bound<'_, PyAny>, argument: &str, width: Option<usize>, expected: &str) -> PyResult<(usize, usize)> {
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    if shape.iter().product::<usize>() == 0 && shape.len() <= 2 && width.is_some() {
        return Ok((0, width.unwrap_or(0)));
    }
    match shape[..] {
        [rows, cols] if width.is_none_or(|w| w == cols) => Ok((rows, cols)),
        _ => Err(value_error(argument, format!("expected shape {expected}, got shape {}", shown(&shape)))),
    }
}

/// Reads an (N, 3) array of real numbers as points.
fn points(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<Vec<Vec3>> {
    let array = as_array(obj, argument, "(N, 3)", Some("float64"))?;
    let (rows, _) = rows_of(&array, argument, Some(3), "(N, 3)")?;
    if rows == 0 {
        return Ok(Vec::new());
    }
    let array: PyReadonlyArrayDyn<'_, f64> = array.extract()?;
    let flat: Vec<f64> = array.as_array().iter().copied().collect();
    Ok(flat.chunks_exact(3).map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)).collect())
}

/// Reads an (M, 3) array of integers as triangles of vertex indices. A
/// float array is refused (as `range` refuses a float), a negative or too
/// large index names its row.
fn triangles(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<Vec<[u32; 3]>> {
    let array = as_array(obj, argument, "(M, 3)", None)?;
    let (rows, _) = rows_of(&array, argument, Some(3), "(M, 3)")?;
    if rows == 0 {
        return Ok(Vec::new());
    }
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    let values: Vec<i128> = match kind.as_str() {
        "i" => {
            let a: PyReadonlyArrayDyn<'_, i64> = array.call_method1("astype", ("int64",))?.extract()?;
            a.as_array().iter().map(|&i| i128::from(i)).collect()
        }
        "u" => {
            let a: PyReadonlyArrayDyn<'_, u64> = array.call_method1("astype", ("uint64",))?.extract()?;
            a.as_array().iter().map(|&i| i128::from(i)).collect()
        }
        _ => {
            let dtype = array.getattr("dtype")?.str()?.to_string();
            return Err(PyTypeError::new_err(format!("{argument}: expected integer vertex indices, got dtype {dtype}")));
        }
    };
    values
        .chunks_exact(3)
        .enumerate()
        .map(|(k, t)| {
            let index = |i: i128| {
                u32::try_from(i).map_err(|_| {
                    value_error(&format!("{argument}[{k}]"), format!("vertex index {i} is not in [0, {}]", u32::MAX))
                })
            };
            Ok([index(t[0])?, index(t[1])?, index(t[2])?])
        })
        .collect()
}

/// Reads a (rows, cols) array of real numbers, row after row.
fn grid(obj: &Bound<'_, PyAny>, argument: &str) -> PyResult<(usize, usize, Vec<f32>)> {
    let array = as_array(obj, argument, "(rows, cols)", Some("float64"))?;
    let (rows, cols) = rows_of(&array, argument, None, "(rows, cols)")?;
    let array: PyReadonlyArrayDyn<'_, f64> = array.extract()?;
    Ok((rows, cols, array.as_array().iter().map(|&h| h as f32).collect()))
}

/// The options `add_mesh` and `add_heightfield` share.
struct StaticOptions<'py> {
    position: Option<Bound<'py, PyAny>>,
    rotation: Option<Bound<'py, PyAny>>,
    velocity: Option<Bound<'py, PyAny>>,
    angular_velocity: Option<Bound<'py, PyAny>>,
    kinematic: bool,
    friction: Option<Bound<'py, PyAny>>,
    restitution: Option<Bound<'py, PyAny>>,
    groups: i64,
    mask: i64,
    sensor: bool,
}

impl StaticOptions<'_> {
    fn desc(self, shape: Shape) -> PyResult<BodyDesc> {
        let mut desc = if self.kinematic { BodyDesc::kinematic(shape) } else { BodyDesc::fixed(shape) };
        if let Some(p) = opt_vec3(self.position.as_ref(), "position")? {
            desc.position = p;
        }
        if let Some(q) = self.rotation.as_ref().filter(|q| !q.is_none()) {
            desc.rotation = quat(q, "rotation")?;
        }
        if let Some(v) = opt_vec3(self.velocity.as_ref(), "velocity")? {
            desc.linear_velocity = v;
        }
        if let Some(w) = opt_vec3(self.angular_velocity.as_ref(), "angular_velocity")? {
            desc.angular_velocity = w;
        }
        if let Some(f) = opt_real(self.friction.as_ref(), "friction")? {
            desc.friction = f as f32;
        }
        if let Some(e) = opt_real(self.restitution.as_ref(), "restitution")? {
            desc.restitution = e as f32;
        }
        let groups = crate::bodies::bit_set(self.groups, "groups")?;
        let mask = crate::bodies::bit_set(self.mask, "mask")?;
        Ok(desc.filter(groups, mask).sensor(self.sensor))
    }
}

#[pymethods]
impl PyWorld {
    /// Adds a triangle mesh, static geometry such as a level, a ramp or a
    /// bowl: vertices is an (N, 3) array of points in the body frame,
    /// triangles an (M, 3) array of integer indices into it. Returns its
    /// Body, fixed, or kinematic with kinematic=True (a mesh has no volume,
    /// so it cannot be dynamic).
    ///
    /// Contacts are found triangle by triangle against spheres, boxes,
    /// capsules and convex hulls; a body rolling or sliding across the edge
    /// between two triangles gets no bump from it (vertices with equal
    /// coordinates count as one, so a triangle soup is smoothed too, as long
    /// as neighbouring triangles are wound the same way). The front of a
    /// triangle is the side its vertices run counter-clockwise from.
    /// two_sided=True collides with both sides of each triangle;
    /// two_sided=False only with the front (bodies pass through from behind).
    ///
    /// Keyword-only options: position (x, y, z) and rotation (x, y, z, w)
    /// of the body origin, kinematic=False, velocity (m/s) and
    /// angular_velocity (rad/s, world frame) for a kinematic mesh, friction
    /// (default 0.6), restitution (0 to 1, default 0), groups and mask
    /// (collision bits, as for add_sphere), sensor=False.
    ///
    /// Raises ValueError naming `vertices` (a coordinate not finite or
    /// beyond ±1e5 m, none given), `triangles` (an index out of range, a
    /// degenerate triangle: repeated or collinear vertices, none given) or
    /// the option at fault; TypeError for non-integer triangles. Nothing is
    /// added then.
    #[pyo3(signature = (
        vertices, triangles, *, position = None, rotation = None, velocity = None, angular_velocity = None,
        kinematic = false, friction = None, restitution = None, two_sided = true,
        groups = 0xFFFF_FFFF, mask = 0xFFFF_FFFF, sensor = false,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn add_mesh<'py>(
        slf: &Bound<'py, Self>,
        vertices: Bound<'py, PyAny>,
        triangles: Bound<'py, PyAny>,
        position: Option<Bound<'py, PyAny>>,
        rotation: Option<Bound<'py, PyAny>>,
        velocity: Option<Bound<'py, PyAny>>,
        angular_velocity: Option<Bound<'py, PyAny>>,
        kinematic: bool,
        friction: Option<Bound<'py, PyAny>>,
        restitution: Option<Bound<'py, PyAny>>,
        two_sided: bool,
        groups: i64,
        mask: i64,
        sensor: bool,
    ) -> PyResult<PyBody> {
        let vertices = points(&vertices, "vertices")?;
        let triangles = self::triangles(&triangles, "triangles")?;
        let options =
            StaticOptions { position, rotation, velocity, angular_velocity, kinematic, friction, restitution, groups, mask, sensor };
        let desc = options.desc(Shape::TriMesh { vertices, triangles, two_sided })?;
        PyWorld::add_body_named(slf, desc, RENAMES)
    }

    /// Adds a heightfield, terrain over a grid in the body's x–z plane facing
    /// +y: heights is a (rows, cols) array (at least 2 × 2) and scale is
    /// (sx, sy, sz). Grid point [i, j] is at x = (j / (cols − 1) − ½)·sx,
    /// z = (i / (rows − 1) − ½)·sz, y = heights[i, j]·sy in the body frame:
    /// the grid spans sx by sz metres centred on the body origin, and cell
    /// (i, j) is split into two triangles along the diagonal from [i + 1, j]
    /// to [i, j + 1]. Returns its Body, fixed, or kinematic with
    /// kinematic=True.
    ///
    /// Bodies rolling across cell edges get no bumps from them; bodies below
    /// the surface get no contact from it (it is one-sided).
    ///
    /// Keyword-only options as for add_mesh: position, rotation, kinematic,
    /// velocity, angular_velocity, friction, restitution, groups, mask,
    /// sensor.
    ///
    /// Raises ValueError naming `heights` (not 2-D, fewer than 2 rows or
    /// columns, a height not finite or beyond ±1e5 m once scaled), `scale`
    /// (a component not in [1e-4, 1e5]) or the option at fault. Nothing is
    /// added then.
    #[pyo3(signature = (
        heights, scale, *, position = None, rotation = None, velocity = None, angular_velocity = None,
        kinematic = false, friction = None, restitution = None,
        groups = 0xFFFF_FFFF, mask = 0xFFFF_FFFF, sensor = false,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn add_heightfield<'py>(
        slf: &Bound<'py, Self>,
        heights: Bound<'py, PyAny>,
        scale: Bound<'py, PyAny>,
        position: Option<Bound<'py, PyAny>>,
        rotation: Option<Bound<'py, PyAny>>,
        velocity: Option<Bound<'py, PyAny>>,
        angular_velocity: Option<Bound<'py, PyAny>>,
        kinematic: bool,
        friction: Option<Bound<'py, PyAny>>,
        restitution: Option<Bound<'py, PyAny>>,
        groups: i64,
        mask: i64,
        sensor: bool,
    ) -> PyResult<PyBody> {
        let (rows, cols, heights) = grid(&heights, "heights")?;
        let scale = vec3(&scale, "scale")?;
        let options =
            StaticOptions { position, rotation, velocity, angular_velocity, kinematic, friction, restitution, groups, mask, sensor };
        let desc = options.desc(Shape::HeightField { heights, rows, cols, scale })?;
        PyWorld::add_body_named(slf, desc, RENAMES)
    }
}
