//! Collision detection, the second step of the physics loop: after bodies
//! have moved, find where they interpenetrate (or are about to) and extract
//! what the solver needs to undo it: the contact point `P`, the normal `N`
//! (the direction body B must move to resolve the contact) and the
//! penetration depth `p`.
//!
//! The analytic tests of the course material are here as free functions;
//! The (internal) broad phase finds candidate pairs and the narrow phase
//! turns them into manifolds. [`CollisionFilter`] decides which pairs may
//! touch at all; pairs with a sensor in them get an overlap test instead of
//! a manifold (`sensor`).

pub(crate) mod broad;
mod filter;
pub(crate) mod narrow;
pub(crate) mod sensor;

pub use filter::CollisionFilter;

use crate::Vec3;

/// The contact data of the seed: point `P`, unit normal `N` from shape A
/// towards shape B, and penetration depth `p` (positive when overlapping,
/// negative when the shapes are apart but within the prediction distance).
///
/// `P` lies on shape A's surface, where the seed places it: on the plane for
/// sphere–plane, and at `S_B − N(r_B − p) = S_A + N r_A` for sphere–sphere,
/// the point of sphere A deepest inside sphere B. B's deepest point is
/// `P − N p`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ContactData {
    /// Contact point `P`, world frame.
    pub point: Vec3,
    /// Unit contact normal `N`, from A to B.
    pub normal: Vec3,
    /// Penetration depth `p`; the distance along `N` B must move to separate.
    pub depth: f32,
}

/// Sphere–sphere test of the seed. With centres `S_A`, `S_B` at distance
/// `d`, the spheres interface when `d < r_A + r_B`, and
///
/// ```text
/// p = r_A + r_B − d        N = (S_B − S_A) / d        P = S_B − N (r_B − p)
/// ```
///
/// `prediction` widens the test to `d < r_A + r_B + prediction` (0 gives the
/// seed's test exactly); `p` is then negative for spheres apart. Coinciding
/// centres have no direction between them: `N` is `+y` by convention.
///
/// ```
/// use tether::collide::sphere_sphere;
/// use tether::Vec3;
/// let c = sphere_sphere(Vec3::ZERO, 1.0, Vec3::new(1.5, 0.0, 0.0), 1.0, 0.0).unwrap();
/// assert_eq!(c.depth, 0.5);
/// assert_eq!(c.normal, Vec3::X);
/// assert_eq!(c.point, Vec3::new(1.0, 0.0, 0.0));
/// ```
pub fn sphere_sphere(sa: Vec3, ra: f32, sb: Vec3, rb: f32, prediction: f32) -> Option<ContactData> {
    sphere_sphere_or(sa, ra, sb, rb, prediction, Vec3::Y)
}

/// [`sphere_sphere`] with the normal to use when the centres coincide.
pub(crate) fn sphere_sphere_or(
    sa: Vec3,
    ra: f32,
    sb: Vec3,
    rb: f32,
    prediction: f32,
    fallback: Vec3,
) -> Option<ContactData> {
    let ab = sb - sa;
    let d2 = ab.length_squared();
    let reach = ra + rb + prediction;
    if d2 >= reach * reach {
        return None;
    }
    let d = d2.sqrt();
    let normal = if d > 1e-9 * (ra + rb) { ab / d } else { fallback };
    let depth = ra + rb - d;
    Some(ContactData { point: sb - normal * (rb - depth), normal, depth })
}

/// Sphere–plane test of the seed, for the plane `N·x = D` whose solid side
/// is `N·x < D`. The sphere with centre `S` interfaces when `N·S − D < r`,
/// and
///
/// ```text
/// p = r − (N·S − D)        N = the plane normal        P = S − N (r − p)
/// ```
///
/// so `P` is the point of the plane below the sphere's centre. Here the plane
/// is shape A and the sphere shape B, so `N` points from A to B. `normal`
/// must be unit length; `prediction` widens the test as in
/// [`sphere_sphere`].
///
/// ```
/// use tether::collide::sphere_plane;
/// use tether::Vec3;
/// let c = sphere_plane(Vec3::new(0.0, 0.4, 0.0), 0.5, Vec3::Y, 0.0, 0.0).unwrap();
/// assert!((c.depth - 0.1).abs() < 1e-6);
/// assert_eq!(c.point, Vec3::ZERO);
/// ```
pub fn sphere_plane(s: Vec3, r: f32, normal: Vec3, d: f32, prediction: f32) -> Option<ContactData> {
    let height = normal.dot(s) - d;
    if height >= r + prediction {
        return None;
    }
    let depth = r - height;
    Some(ContactData { point: s - normal * (r - depth), normal, depth })
}

/// The seed's AABB interface test, boxes given by centre and half extents
/// (`w/2`, `h/2`, `l/2`): they overlap when, on all three axes,
/// `|c_B − c_A| < half_A + half_B`. It returns `false` at the first axis
/// that fails, without computing the others.
///
/// ```
/// use tether::collide::aabb_overlap;
/// use tether::Vec3;
/// assert!(aabb_overlap(Vec3::ZERO, Vec3::ONE, Vec3::new(1.9, 0.0, 0.0), Vec3::ONE));
/// assert!(!aabb_overlap(Vec3::ZERO, Vec3::ONE, Vec3::new(0.0, 2.1, 0.0), Vec3::ONE));
/// ```
#[inline]
pub fn aabb_overlap(ca: Vec3, half_a: Vec3, cb: Vec3, half_b: Vec3) -> bool {
    // The three axes at once, lane-wise, without a branch per axis: the
    // same comparisons, so the same answer.
    let gap = (glam::Vec3A::from(cb) - glam::Vec3A::from(ca)).abs();
    gap.cmplt(glam::Vec3A::from(half_a) + glam::Vec3A::from(half_b)).all()
}
