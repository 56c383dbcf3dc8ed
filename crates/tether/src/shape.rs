//! tether's shape description and its bridge to parry. parry types stay in
//! this module and in `collide`; the rest of the crate speaks glam.

use crate::math::limits::{MAX_SIZE, MIN_SIZE};
use crate::math::{finite_vec, size, unit_vec};
use crate::{Error, Quat, Vec3};
use parry3d::bounding_volume::Aabb;
use parry3d::math::Pose;
use parry3d::shape::SharedShape;

/// The geometry of a body, in the body's local frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A ball of the given radius centred on the body origin.
    Sphere {
        /// Radius in metres, > 0.
        radius: f32,
    },
    /// A box centred on the body origin.
    Cuboid {
        /// Half the side lengths along the local x, y and z axes, each > 0.
        half_extents: Vec3,
    },
    /// A half-space bounded by the plane through the body origin with this
    /// outward normal: everything on the `-normal` side is solid. Only fixed
    /// bodies may carry a plane. A plane `N·x = D` is a body at `N·D`.
    Plane {
        /// Outward normal in the body frame; normalised when the body is added.
        normal: Vec3,
    },
    /// Two hemispheres joined by a cylinder, its axis along local y.
    Capsule {
        /// Radius in metres, > 0.
        radius: f32,
        /// Half the length of the cylindrical part, > 0.
        half_height: f32,
    },
    /// The convex hull of a point cloud (at least four points not all in one
    /// plane).
    ConvexHull {
        /// Points in the body frame.
        points: Vec<Vec3>,
    },
}

/// A shape checked and converted for collision detection.
#[derive(Clone)]
pub(crate) struct Collider {
    pub(crate) shape: SharedShape,
    /// The radius of a sphere bounding the shape around the body origin
    /// (infinite for a plane), used to bound how fast its points move.
    pub(crate) bounding_radius: f32,
}

impl Shape {
    /// Validates the shape and returns it in canonical form (unit plane
    /// normal) with its collider.
    pub(crate) fn checked(&self) -> Result<(Shape, Collider), Error> {
        let (shape, parry) = match self {
            Shape::Sphere { radius } => {
                let r = size("radius", *radius)?;
                (self.clone(), SharedShape::ball(r))
            }
            Shape::Cuboid { half_extents } => {
                let h = finite_vec("half_extents", *half_extents)?;
                for c in h.to_array() {
                    size("half_extents", c)?;
                }
                (self.clone(), SharedShape::cuboid(h.x, h.y, h.z))
            }
            Shape::Plane { normal } => {
                // A normal that is already unit is kept bit for bit: dividing
                // it by its f32 length again can move it by an ulp, and a
                // restored snapshot (which rebuilds the shape from the stored
                // normal) then stepped differently (found by tests/fuzz.rs).
                let n = if normal.is_finite() && (normal.length_squared() - 1.0).abs() <= 4.0 * f32::EPSILON {
                    *normal
                } else {
                    unit_vec("normal", *normal)?
                };
                (Shape::Plane { normal: n }, SharedShape::halfspace(n))
            }
            Shape::Capsule { radius, half_height } => {
                let r = size("radius", *radius)?;
                let hh = size("half_height", *half_height)?;
                (self.clone(), SharedShape::capsule_y(hh, r))
            }
            Shape::ConvexHull { points } => {
                if points.iter().any(|p| !p.is_finite() || p.abs().max_element() > MAX_SIZE) {
                    return Err(Error::invalid("points", format!("every point must be finite and within ±{MAX_SIZE:e} m")));
                }
                let flat = || Error::invalid("points", "need at least four points not all in one plane");
                if points.len() < 4 {
                    return Err(flat());
                }
                let hull = SharedShape::convex_hull(points).ok_or_else(flat)?;
                // parry builds a hull of coplanar points too, whose volume is
                // round-off (2.4e-12 m³ for a 0.1 m triangle, found by
                // tests/fuzz.rs; the body turned NaN on its first contact).
                // A real solid has a volume of at least a millionth of its
                // bounding box's (a 1 m x 1 m x 1 mm plate has 3.5e-4).
                let volume = hull.mass_properties(1.0).mass();
                let extent = hull.compute_local_aabb().extents();
                if extent.max_element() < MIN_SIZE {
                    return Err(Error::invalid("points", format!("the hull is smaller than {MIN_SIZE:e} m")));
                }
                if !(volume.is_finite() && volume > 1e-6 * extent.length().powi(3)) {
                    return Err(flat());
                }
                (self.clone(), hull)
            }
        };
        let bounding_radius = match &shape {
            Shape::Plane { .. } => f32::INFINITY,
            _ => {
                let local = parry.compute_local_aabb();
                local.mins.abs().max(local.maxs.abs()).length()
            }
        };
        Ok((shape, Collider { shape: parry, bounding_radius }))
    }

    /// Whether this is a plane (an unbounded half-space).
    pub fn is_plane(&self) -> bool {
        matches!(self, Shape::Plane { .. })
    }
}

impl Collider {
    /// The world bounding box of the shape at the given pose.
    pub(crate) fn aabb(&self, position: Vec3, rotation: Quat) -> Aabb {
        self.shape.compute_aabb(&Pose::from_parts(position, rotation))
    }
}
