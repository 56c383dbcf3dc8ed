//! tether's shape description and its bridge to parry. parry types stay in
//! this module and in `collide`; the rest of the crate speaks glam.

use crate::math::limits::{MAX_SIZE, MIN_SIZE};
use crate::math::{finite_vec, size, unit_vec};
use crate::{Error, Quat, Vec3};
use parry3d::bounding_volume::Aabb;
use parry3d::math::Pose;
use parry3d::shape::{HeightFieldFlags, SharedShape, Triangle, TriMeshFlags, TrianglePseudoNormals};
use parry3d::utils::Array2;
use std::sync::Arc;

/// A triangle whose height over its longest edge is below this fraction of
/// that edge is refused as degenerate: its normal would be mostly round-off
/// (at 1e-5, an f32 vertex error of one part in 10⁷ of the edge tilts the
/// normal by at most 0.01 rad).
const MIN_TRIANGLE_ASPECT: f64 = 1e-5;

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
    /// A triangle mesh: static geometry such as a level, a bowl or a ramp.
    /// It has no volume, so only fixed and kinematic bodies may carry one.
    ///
    /// Contacts are computed triangle by triangle against every shape that
    /// has a volume (one manifold per triangle touched), with each contact
    /// normal kept inside the cone its triangle's edges allow (parry's
    /// pseudo-normals, from the triangles sharing each edge): a ball rolling
    /// across the edge between two triangles of a flat or convex surface
    /// gets no bump from it. Vertices with equal coordinates count as one,
    /// so a triangle soup whose triangles repeat their shared vertices gets
    /// this treatment too. Neighbouring triangles must be wound the same way
    /// (both counter-clockwise seen from the same side) for their common
    /// edge to be smoothed.
    ///
    /// ```
    /// use tether::{BodyDesc, Shape, Vec3, World, WorldConfig};
    /// // A 4 m square floor of two triangles, wound counter-clockwise seen from above.
    /// let floor = Shape::TriMesh {
    ///     vertices: vec![
    ///         Vec3::new(-2.0, 0.0, -2.0),
    ///         Vec3::new(-2.0, 0.0, 2.0),
    ///         Vec3::new(2.0, 0.0, 2.0),
    ///         Vec3::new(2.0, 0.0, -2.0),
    ///     ],
    ///     triangles: vec![[0, 1, 2], [0, 2, 3]],
    ///     two_sided: true,
    /// };
    /// let mut world = World::new(WorldConfig::default())?;
    /// world.add_body(&BodyDesc::fixed(floor))?;
    /// let ball = world.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.3, 1.0, 0.2)))?;
    /// for _ in 0..120 {
    ///     world.step(1.0 / 60.0)?;
    /// }
    /// assert!((world.body(ball)?.position.y - 0.5).abs() < 0.005);
    /// # Ok::<(), tether::Error>(())
    /// ```
    TriMesh {
        /// Vertex positions in the body frame, each coordinate finite and
        /// within ±[`limits::MAX_SIZE`](crate::limits::MAX_SIZE).
        vertices: Vec<Vec3>,
        /// Vertex indices of each triangle (at least one triangle); each
        /// index below `vertices.len()`, and no triangle degenerate (its
        /// three vertices distinct and not in one line). The front of a
        /// triangle is the side from which its vertices run
        /// counter-clockwise: the normal is `(v1 − v0) × (v2 − v0)`.
        triangles: Vec<[u32; 3]>,
        /// Whether bodies collide with the back of each triangle too (the
        /// usual choice for level geometry, whatever its winding). A one-sided
        /// mesh (`false`) ignores contacts from behind its triangles: bodies
        /// pass through it from the back, as through a one-way platform.
        two_sided: bool,
    },
    /// A heightfield: terrain over a regular grid in the body's x–z plane,
    /// its surface facing +y. It has no volume, so only fixed and kinematic
    /// bodies may carry one. Like [`Shape::TriMesh`], each grid cell is two
    /// triangles whose contacts are kept inside their edges' normal cones, so
    /// rolling across cell edges gives no bumps. Bodies below the surface
    /// get no contact from it (it is one-sided).
    ///
    /// Row `i` and column `j` is the grid point at
    ///
    /// ```text
    /// x = (j / (cols − 1) − ½) · scale.x    z = (i / (rows − 1) − ½) · scale.z    y = heights[i·cols + j] · scale.y
    /// ```
    ///
    /// so the grid spans `scale.x` by `scale.z` metres centred on the body
    /// origin; cell `(i, j)` is split along the diagonal from `(i + 1, j)`
    /// to `(i, j + 1)`.
    ///
    /// ```
    /// use tether::{BodyDesc, Shape, Vec3, World, WorldConfig};
    /// // A 3 × 3 grid, 10 m square, rising 1 m from z = −5 to z = 5.
    /// let terrain = Shape::HeightField {
    ///     heights: vec![0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0],
    ///     rows: 3,
    ///     cols: 3,
    ///     scale: Vec3::new(10.0, 1.0, 10.0),
    /// };
    /// let mut world = World::new(WorldConfig::default())?;
    /// world.add_body(&BodyDesc::fixed(terrain))?;
    /// # Ok::<(), tether::Error>(())
    /// ```
    HeightField {
        /// `rows × cols` heights, row after row (row `i` starts at
        /// `i · cols`), each finite, in units of `scale.y`.
        heights: Vec<f32>,
        /// Grid points along z, at least 2.
        rows: usize,
        /// Grid points along x, at least 2.
        cols: usize,
        /// The grid's extent along x and z and the multiplier of the
        /// heights, each in [[`limits::MIN_SIZE`](crate::limits::MIN_SIZE),
        /// [`limits::MAX_SIZE`](crate::limits::MAX_SIZE)]; every scaled
        /// height must be within ±`MAX_SIZE` too.
        scale: Vec3,
    },
}

/// A shape checked and converted for collision detection.
#[derive(Clone)]
pub(crate) struct Collider {
    pub(crate) shape: SharedShape,
    /// The radius of a sphere bounding the shape around the body origin
    /// (infinite for a plane), used to bound how fast its points move.
    pub(crate) bounding_radius: f32,
    /// A heightfield's normal cones, one per triangle (see
    /// [`Collider::triangle_cone`]); empty for other shapes.
    cones: Arc<[Option<TrianglePseudoNormals>]>,
}

/// A heightfield with at most this many triangles keeps their normal cones
/// (52 bytes each: 13 MB at the cap, 0.4 MB for the 8,192 of the terrain
/// scene); a larger one has them rebuilt per contact test as before.
const MAX_CACHED_CONES: usize = 1 << 18;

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
            Shape::TriMesh { vertices, triangles, two_sided } => {
                (self.clone(), trimesh(vertices, triangles, *two_sided)?)
            }
            Shape::HeightField { heights, rows, cols, scale } => {
                (self.clone(), heightfield(heights, *rows, *cols, *scale)?)
            }
        };
        let bounding_radius = match &shape {
            Shape::Plane { .. } => f32::INFINITY,
            _ => {
                let local = parry.compute_local_aabb();
                local.mins.abs().max(local.maxs.abs()).length()
            }
        };
        // parry rebuilds a heightfield triangle's cone from the four
        // triangles around it (with three square roots) on every call: that
        // was a quarter of the terrain scene's narrow phase. They depend on
        // the triangle alone, so they are built once here.
        let cones = match parry.as_heightfield() {
            Some(field) if 2 * field.nrows() * field.ncols() <= MAX_CACHED_CONES => {
                (0..(2 * field.nrows() * field.ncols()) as u32).map(|id| field.triangle_normal_constraints(id)).collect()
            }
            _ => Arc::from([]),
        };
        Ok((shape, Collider { shape: parry, bounding_radius, cones }))
    }

    /// Whether this is a plane (an unbounded half-space).
    pub fn is_plane(&self) -> bool {
        matches!(self, Shape::Plane { .. })
    }

    /// Whether the shape encloses a volume, and so has a mass: false for a
    /// plane, a triangle mesh and a heightfield, which only fixed (and, but
    /// for the plane, kinematic) bodies may carry.
    pub fn has_volume(&self) -> bool {
        !matches!(self, Shape::Plane { .. } | Shape::TriMesh { .. } | Shape::HeightField { .. })
    }

    /// Whether contacts with this shape are found triangle by triangle (a
    /// triangle mesh or a heightfield), one manifold per triangle.
    pub(crate) fn is_composite(&self) -> bool {
        matches!(self, Shape::TriMesh { .. } | Shape::HeightField { .. })
    }

    /// How many triangles a mesh or heightfield has (a heightfield cell is
    /// two); `None` for other shapes.
    pub(crate) fn triangle_count(&self) -> Option<usize> {
        match self {
            Shape::TriMesh { triangles, .. } => Some(triangles.len()),
            Shape::HeightField { rows, cols, .. } => Some(2 * (rows - 1) * (cols - 1)),
            _ => None,
        }
    }
}

/// Checks a triangle mesh and builds parry's, with internal-edge fixing.
fn trimesh(vertices: &[Vec3], triangles: &[[u32; 3]], two_sided: bool) -> Result<SharedShape, Error> {
    if vertices.is_empty() {
        return Err(Error::invalid("vertices", "a mesh needs at least three vertices, got none"));
    }
    if let Some((i, v)) = vertices.iter().enumerate().find(|(_, v)| !v.is_finite() || v.abs().max_element() > MAX_SIZE) {
        return Err(Error::invalid(
            "vertices",
            format!("vertex {i} is {v}: every coordinate must be finite and within ±{MAX_SIZE:e} m"),
        ));
    }
    if triangles.is_empty() {
        return Err(Error::invalid("triangles", "a mesh needs at least one triangle, got none"));
    }
    let n = vertices.len();
    for (k, t) in triangles.iter().enumerate() {
        if let Some(&bad) = t.iter().find(|&&i| i as usize >= n) {
            return Err(Error::invalid(
                "triangles",
                format!("triangle {k} {t:?} refers to vertex {bad}, but the mesh has {n} vertices (0 to {})", n - 1),
            ));
        }
        let [a, b, c] = t.map(|i| vertices[i as usize].as_dvec3());
        let longest = (b - a).length_squared().max((c - b).length_squared()).max((a - c).length_squared());
        let twice_area = (b - a).cross(c - a).length();
        let normal = Triangle::new(vertices[t[0] as usize], vertices[t[1] as usize], vertices[t[2] as usize]).normal();
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || twice_area <= MIN_TRIANGLE_ASPECT * longest || normal.is_none() {
            return Err(Error::invalid(
                "triangles",
                format!("triangle {k} {t:?} is degenerate: its vertices coincide or lie (nearly) in one line"),
            ));
        }
    }
    let flags = if two_sided { TriMeshFlags::FIX_INTERNAL_EDGES_TWO_SIDED } else { TriMeshFlags::FIX_INTERNAL_EDGES };
    // Every triangle was checked, so parry's only refusal (no triangles)
    // cannot happen; map it anyway rather than unwrap.
    SharedShape::trimesh_with_flags(vertices.to_vec(), triangles.to_vec(), flags)
        .map_err(|e| Error::invalid("triangles", format!("refused by parry: {e:?}")))
}

/// Checks a heightfield and builds parry's, with internal-edge fixing.
fn heightfield(heights: &[f32], rows: usize, cols: usize, scale: Vec3) -> Result<SharedShape, Error> {
    if rows < 2 {
        return Err(Error::invalid("rows", format!("a heightfield needs at least 2 rows, got {rows}")));
    }
    if cols < 2 {
        return Err(Error::invalid("cols", format!("a heightfield needs at least 2 columns, got {cols}")));
    }
    if rows.checked_mul(cols) != Some(heights.len()) {
        return Err(Error::invalid(
            "heights",
            format!("expected rows × cols = {rows} × {cols} heights, got {}", heights.len()),
        ));
    }
    let scale = finite_vec("scale", scale)?;
    for c in scale.to_array() {
        size("scale", c)?;
    }
    if let Some((k, h)) = heights.iter().enumerate().find(|(_, h)| !(h.is_finite() && (*h * scale.y).abs() <= MAX_SIZE)) {
        return Err(Error::invalid(
            "heights",
            format!(
                "height {k} (row {}, column {}) is {h}: every height must be finite and, times scale.y, within ±{MAX_SIZE:e} m",
                k / cols,
                k % cols
            ),
        ));
    }
    // parry's grid is column-major: element (i, j) at i + j·rows.
    let grid = Array2::from_fn(rows, cols, |i, j| heights[i * cols + j]);
    Ok(SharedShape::heightfield_with_flags(grid, scale, HeightFieldFlags::FIX_INTERNAL_EDGES))
}

impl Collider {
    /// The normal cone of triangle `id` of a triangle mesh or heightfield
    /// (its face normal and its edges' pseudo-normals, from the triangles
    /// beside it), inside which contact normals on it are kept; `None` for
    /// other shapes and for degenerate triangles.
    pub(crate) fn triangle_cone(&self, id: u32) -> Option<TrianglePseudoNormals> {
        if let Some(cone) = self.cones.get(id as usize) {
            return cone.clone();
        }
        match self.shape.as_trimesh() {
            Some(mesh) => mesh.triangle_normal_constraints(id),
            None => self.shape.as_heightfield().and_then(|f| f.triangle_normal_constraints(id)),
        }
    }

    /// The world bounding box of the shape at the given pose.
    pub(crate) fn aabb(&self, position: Vec3, rotation: Quat) -> Aabb {
        self.shape.compute_aabb(&Pose::from_parts(position, rotation))
    }
}
