//! `World.add_sphere`, `add_box`, `add_capsule`, `add_convex_hull`: the
//! methods that add a body with a shape and the 16 keyword-only options every
//! one of them shares.
//!
//! The options are listed once, in the `add_body_methods!` invocation below:
//! the macro writes them into each method's pyo3 signature, its parameter
//! list, its docstring and the [`BodyOptions`] struct. (pyo3 has no way to
//! gather several keywords into one struct argument; `**options` would hide
//! the names from `help()`, `inspect.signature` and editors.)

use crate::convert::{floats, opt_real, opt_vec3, quat, real, value_error, vec3};
use crate::objects::PyBody;
use crate::world::PyWorld;
use pyo3::prelude::*;
use tether::{BodyDesc, CollisionFilter, Shape, Vec3};

/// A 32-bit collision bit set given as a Python integer.
pub(crate) fn bit_set(v: i64, argument: &str) -> PyResult<u32> {
    u32::try_from(v).map_err(|_| value_error(argument, format!("must be an integer in [0, 0xFFFFFFFF], got {v}")))
}

macro_rules! add_body_methods {
    (
        options $options:tt
        $(
            $(#[doc = $doc:literal])*
            fn $name:ident($($arg:ident),*) -> $shape:block
        )*
    ) => {
        add_body_methods!(@struct $options);
        $(add_body_methods!(@method $options [$(#[doc = $doc])*] $name($($arg),*) $shape);)*
    };
    (@struct { $($kw:ident: $ty:ty = $default:tt),* $(,)? }) => {
        /// The body options every `add_*` takes, keyword-only.
        pub(crate) struct BodyOptions<'py> {
            $(pub(crate) $kw: $ty,)*
        }
    };
    (@method { $($kw:ident: $ty:ty = $default:tt),* $(,)? } [$($doc:tt)*] $name:ident($($arg:ident),*) $shape:block) => {
        #[pymethods]
        impl PyWorld {
            $($doc)*
            #[doc = ""]
            #[doc = "Keyword-only options, shared by every add_* but add_plane: position"]
            #[doc = "(x, y, z) and rotation (x, y, z, w) of the body origin, velocity (m/s)"]
            #[doc = "and angular_velocity (rad/s, world frame), mass (kg) or density"]
            #[doc = "(kg/m³, default 1000) but not both, fixed=False (never moves),"]
            #[doc = "kinematic=False (moves only at its set velocity), friction (default"]
            #[doc = "0.6), restitution (0 to 1, default 0), linear_damping and"]
            #[doc = "angular_damping (1/s, default 0), gravity_scale (default 1), groups"]
            #[doc = "and mask (the collision bits it belongs to and collides with, default"]
            #[doc = "0xFFFFFFFF: two bodies touch only when a.groups & b.mask and"]
            #[doc = "b.groups & a.mask are both non-zero), sensor=False (never pushes or"]
            #[doc = "is pushed; reports overlaps as events). The rotation is normalised."]
            #[doc = "Raises ValueError naming the argument."]
            #[pyo3(signature = ($($arg,)* *, $($kw = $default),*))]
            #[allow(clippy::too_many_arguments)]
            fn $name<'py>(
                slf: &Bound<'py, Self>,
                $($arg: Bound<'py, PyAny>,)*
                $($kw: $ty,)*
            ) -> PyResult<PyBody> {
                // The shape's own arguments are read first, as Python reads
                // positional arguments before keywords.
                let shape: PyResult<Shape> = (|| $shape)();
                let options = BodyOptions { $($kw,)* };
                PyWorld::add_body(slf, shape.and_then(|shape| options.desc(shape)))
            }
        }
    };
}

add_body_methods! {
    options {
        position: Option<Bound<'py, PyAny>> = None,
        rotation: Option<Bound<'py, PyAny>> = None,
        velocity: Option<Bound<'py, PyAny>> = None,
        angular_velocity: Option<Bound<'py, PyAny>> = None,
        mass: Option<Bound<'py, PyAny>> = None,
        density: Option<Bound<'py, PyAny>> = None,
        fixed: bool = false,
        kinematic: bool = false,
        friction: Option<Bound<'py, PyAny>> = None,
        restitution: Option<Bound<'py, PyAny>> = None,
        linear_damping: Option<Bound<'py, PyAny>> = None,
        angular_damping: Option<Bound<'py, PyAny>> = None,
        gravity_scale: Option<Bound<'py, PyAny>> = None,
        groups: i64 = 0xFFFF_FFFF,
        mask: i64 = 0xFFFF_FFFF,
        sensor: bool = false,
    }

    /// Adds a sphere of the given radius (m). Returns its Body.
    fn add_sphere(radius) -> {
        Ok(Shape::Sphere { radius: real(&radius, "radius")? as f32 })
    }

    /// Adds a box with the given half side lengths (x, y, z) in m. Returns its
    /// Body.
    fn add_box(half_extents) -> {
        Ok(Shape::Cuboid { half_extents: vec3(&half_extents, "half_extents")? })
    }

    /// Adds a capsule: a cylinder of half length half_height along the body's
    /// local y axis, capped by hemispheres of the given radius (m). Returns
    /// its Body.
    fn add_capsule(radius, half_height) -> {
        let radius = real(&radius, "radius")? as f32;
        let half_height = real(&half_height, "half_height")? as f32;
        Ok(Shape::Capsule { radius, half_height })
    }

    /// Adds the convex hull of points ((N, 3) sequence or array, body frame,
    /// at least four not in one plane). Returns its Body.
    fn add_convex_hull(points) -> {
        let n = points
            .len()
            .map_err(|_| pyo3::exceptions::PyTypeError::new_err("points: expected a sequence of (x, y, z) points"))?;
        let mut pts = Vec::with_capacity(n);
        for i in 0..n {
            let [x, y, z] = floats::<3>(&points.get_item(i)?, &format!("points[{i}]"))?;
            pts.push(Vec3::new(x as f32, y as f32, z as f32));
        }
        Ok(Shape::ConvexHull { points: pts })
    }
}

impl BodyOptions<'_> {
    /// The core description of a body with this shape and these options.
    fn desc(self, shape: Shape) -> PyResult<BodyDesc> {
        if self.fixed && self.kinematic {
            return Err(value_error("kinematic", "a body cannot be both fixed and kinematic"));
        }
        let mut desc = if self.fixed {
            BodyDesc::fixed(shape)
        } else if self.kinematic {
            BodyDesc::kinematic(shape)
        } else {
            BodyDesc::dynamic(shape)
        };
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
        let real = |v: &Option<Bound<'_, PyAny>>, name: &str| opt_real(v.as_ref(), name);
        match (real(&self.mass, "mass")?, real(&self.density, "density")?) {
            (Some(_), Some(_)) => return Err(value_error("density", "give mass or density, not both")),
            (Some(m), None) => desc.mass = tether::MassSpec::Mass(m as f32),
            (None, Some(d)) => desc.mass = tether::MassSpec::Density(d as f32),
            (None, None) => {}
        }
        for (field, value, name) in [
            (&mut desc.friction, &self.friction, "friction"),
            (&mut desc.restitution, &self.restitution, "restitution"),
            (&mut desc.linear_damping, &self.linear_damping, "linear_damping"),
            (&mut desc.angular_damping, &self.angular_damping, "angular_damping"),
            (&mut desc.gravity_scale, &self.gravity_scale, "gravity_scale"),
        ] {
            if let Some(v) = real(value, name)? {
                *field = v as f32;
            }
        }
        desc.filter = CollisionFilter::new(bit_set(self.groups, "groups")?, bit_set(self.mask, "mask")?);
        desc.sensor = self.sensor;
        Ok(desc)
    }
}
