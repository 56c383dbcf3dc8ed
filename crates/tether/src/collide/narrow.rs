//! Narrow phase: turns each broad-phase pair into contact manifolds (one
//! normal, one or more points each), and carries the previous step's impulses
//! over to the points that persist, keyed by the features that touch.
//!
//! A pair of convex shapes has at most one manifold. A pair with a triangle
//! mesh or a heightfield (always body A, as a plane is) has one per triangle
//! touched, each with its triangle's index as `subshape`: the triangles whose
//! bounding boxes meet the other shape's box grown by the contact reach, each
//! tested as a convex triangle whose contact normals parry keeps inside the
//! normal cone of its edges (pseudo-normals from the neighbouring triangles),
//! so a body sliding or rolling across an edge inside a flat or convex
//! surface gets the face normal, never a bump from the edge. A triangle a
//! cheap separating axis puts out of reach (`ReachTest`) skips parry.

use super::{sphere_plane, sphere_sphere_or, ContactData};
use crate::body::Body;
use crate::{BodyKind, Mat3, Quat, Shape, Vec3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::query::details::{contact_manifold_convex_ball, contact_manifold_cuboid_triangle, contact_support_map_support_map_with_params, NormalConstraints};
use parry3d::query::gjk::{GJKResult, VoronoiSimplex};
use parry3d::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
use parry3d::shape::{Ball, Cuboid, SupportMap, Triangle};

/// One contact point of a manifold.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct ManifoldPoint {
    /// The contact point on A's surface, world frame, at detection time.
    pub(crate) point_a: Vec3,
    /// The contact point on B's surface.
    pub(crate) point_b: Vec3,
    /// `(point_b − point_a)·normal`: negative when overlapping.
    pub(crate) separation: f32,
    /// Identifies the touching features, for warm starting.
    pub(crate) key: u64,
    /// The point on A in A's frame, relative to its centre of mass: where a
    /// point whose features changed is matched by position instead.
    pub(crate) local_a: Vec3,
    /// The point on B in B's frame, relative to its centre of mass.
    pub(crate) local_b: Vec3,
    /// Accumulated normal impulse, N·s (the solver's λ), from the last step.
    pub(crate) normal_impulse: f32,
    /// Accumulated friction impulse, world frame.
    pub(crate) tangent_impulse: Vec3,
    /// The normal impulse this point applied over the whole last step
    /// (every substep, the collision stage and restitution), N·s: what
    /// [`Contact::normal_impulse`](crate::Contact::normal_impulse) reports.
    pub(crate) step_impulse: f32,
}

/// Contact points between two bodies sharing one normal: all of them for
/// two convex shapes, those with one triangle for a mesh or heightfield.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct Manifold {
    /// Dense index of body A.
    pub(crate) a: u32,
    /// Dense index of body B.
    pub(crate) b: u32,
    /// Unit normal from A to B.
    pub(crate) normal: Vec3,
    /// The normal in A's frame.
    pub(crate) local_normal: Vec3,
    /// B's centre of mass in A's frame when the points were computed.
    pub(crate) rel_position: Vec3,
    /// B's orientation relative to A's when the points were computed.
    pub(crate) rel_rotation: Quat,
    /// First point in [`ContactSet::points`].
    pub(crate) first: u32,
    /// Number of points.
    pub(crate) count: u32,
    /// The triangle of body A (a mesh or heightfield) the points touch; 0
    /// for two convex shapes.
    pub(crate) subshape: u32,
    /// Whether the points were looked for only [`SHORT_MARGIN`] of the
    /// contact margin beyond the bodies' sweeps (the pair moved too fast
    /// relative to itself to keep them; see `NarrowPhase::collide_one`).
    pub(crate) short: bool,
    /// Whether the pair (every manifold of it holds the same) touched during
    /// the last step: a point overlapped when it was found, or pushed at some
    /// time in the step.
    pub(crate) touching: bool,
    /// Whether the pair touched in the step before (for begin and end
    /// events).
    pub(crate) was_touching: bool,
}

impl Manifold {
    /// The pair key the contact set is sorted by.
    #[inline]
    pub(crate) fn key(&self) -> (u32, u32) {
        (self.a.min(self.b), self.a.max(self.b))
    }
}

/// The manifolds of one step, sorted by body pair and, within a pair, by
/// subshape; it doubles as the warm-starting cache for the next.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct ContactSet {
    pub(crate) manifolds: Vec<Manifold>,
    pub(crate) points: Vec<ManifoldPoint>,
}

impl ContactSet {
    pub(crate) fn points_of(&self, m: &Manifold) -> &[ManifoldPoint] {
        &self.points[m.first as usize..(m.first + m.count) as usize]
    }

    /// Appends a manifold of another set with its points.
    pub(crate) fn push_from(&mut self, other: &ContactSet, m: &Manifold) {
        let first = self.points.len() as u32;
        self.points.extend_from_slice(other.points_of(m));
        self.manifolds.push(Manifold { first, ..*m });
    }

    /// Whether the shapes of these manifolds (one pair's) touched in the
    /// step just solved: a point overlapped when found, or took an impulse.
    pub(crate) fn touched(&self, manifolds: &[Manifold]) -> bool {
        manifolds.iter().any(|m| self.points_of(m).iter().any(|p| p.separation <= 0.0 || p.step_impulse > 0.0))
    }

    /// The largest step impulse of these manifolds' points, N·s.
    pub(crate) fn largest_impulse(&self, manifolds: &[Manifold]) -> f32 {
        manifolds.iter().flat_map(|m| self.points_of(m)).fold(0.0f32, |a, p| a.max(p.step_impulse))
    }
}

/// How far (relative to the smaller body's size) a point may have moved on
/// body A and still inherit an old point's impulse when its feature ids
/// changed.
const MATCH_TOLERANCE: f32 = 0.05;

/// Gives each new point the impulses of the old point it continues: the one
/// with the same feature ids, else the nearest one (in A's frame) within
/// `tolerance`. Feature ids alone are not enough: two stacked boxes that yaw
/// by a hair swap the edges their contact polygon is clipped from, and a
/// 20-box tower then lost its warm start every few steps and sank 13 cm.
/// `taken` marks the old points already handed on (at most 16 are looked
/// at), so no impulse is given twice.
fn warm_start(old: &[ManifoldPoint], taken: &mut [bool], new: &mut [ManifoldPoint], tolerance: f32) {
    let old = &old[..old.len().min(taken.len())];
    let mut found = [false; 16];
    for (k, p) in new.iter_mut().enumerate().take(16) {
        if let Some(i) = old.iter().position(|q| q.key == p.key) {
            if !taken[i] {
                taken[i] = true;
                found[k] = true;
                p.normal_impulse = old[i].normal_impulse;
                p.tangent_impulse = old[i].tangent_impulse;
            }
        }
    }
    for (k, p) in new.iter_mut().enumerate().take(16) {
        if found[k] {
            continue;
        }
        let mut best = None;
        let mut best_d2 = tolerance * tolerance;
        for (i, q) in old.iter().enumerate() {
            let d2 = q.local_a.distance_squared(p.local_a);
            if !taken[i] && d2 <= best_d2 {
                best = Some(i);
                best_d2 = d2;
            }
        }
        if let Some(i) = best {
            taken[i] = true;
            p.normal_impulse = old[i].normal_impulse;
            p.tangent_impulse = old[i].tangent_impulse;
        }
    }
}

/// How far any point of B may have moved relative to A since a pair's points
/// were found, relative to the smaller body's size, and the pair keep them
/// (see `NarrowPhase::reused`). A reused point is exact for a corner on a
/// face, but a point clipped where a triangle's edge crosses a box's moves
/// along the box as it slides. Measured (terrain's deepest overlap at the
/// end; the resting 210-box pyramid's jitter): 0.0005, 1.48 mm, 2.4 mm/s;
/// 0.0015, 1.47 mm, 3.0 mm/s, and the mesh bowl's narrow phase 20% faster;
/// 0.005, 1.83 mm; 0.02, 2.6 mm. (Before the points rode with their bodies
/// as they do now: 0.0005 of the size and 0.0005 rad.)
const REUSE_SIZE: f32 = 0.0015;
/// ... and how far, with this step's sweep, it may have moved (a feature
/// beyond the margin when the points were found must not touch before
/// they are found again).
const REUSE_REACH: f32 = 0.5;
/// Bodies that moved relative to each other by less than this fraction of
/// the smaller one's size, and turned by less than this (rad), keep their
/// points whatever their sweep (the rule before the two above): the links
/// of a folding chain slide together, each moving far in a step but hardly
/// relative to the next, and with the sweep's test alone the 1,000-link
/// chain's narrow phase took twice as long.
const REUSE_STILL: f32 = 0.0005;
/// How much deeper than a reused manifold's deepest point, as a fraction of
/// the contact margin, B's deepest point toward A may have come since.
const REUSE_DEPTH: f32 = 0.005;

/// The fraction of the contact margin beyond the sweeps within which a pair
/// moving too fast to keep its points looks for them. Measured on the mesh
/// bowl, instructions per run: the whole margin 4.50e9, 0.25 4.12e9, 0.1
/// 4.12e9. The deepest overlaps, mean of five runs nudged by a few µm, whole
/// margin against 0.25: mesh bowl 4.10 and 3.46 mm, terrain 1.62 and 1.64,
/// limited ragdolls 4.45 and 4.66, ragdoll pile 3.67 and 3.68 (single runs
/// of each ranged over a third).
const SHORT_MARGIN: f32 = 0.25;

/// How far from its centre of mass a point of `b`'s shape can be: what a
/// turn of it moves its points by, per radian.
fn lever(b: &Body) -> f32 {
    b.collider.bounding_radius + b.center.distance(b.position())
}

/// A bound on how far any point of B moves relative to A in one step of
/// `dt` at the bodies' current velocities (what `NarrowPhase::reused`
/// measures after the fact).
fn relative_motion(a: &Body, b: &Body, dt: f32) -> f32 {
    let lever = lever(b);
    let spin_a = a.angular_velocity.length() * (lever + b.center.distance(a.center));
    ((b.linear_velocity - a.linear_velocity).length() + spin_a + b.angular_velocity.length() * lever) * dt
}

/// How a body moves this step, as far as the gap between it and another
/// can close: its velocity, what gravity and the applied force add to it
/// per second, and a bound on its turn rate (with the applied torque's
/// part). From these [`relative_sweep`] bounds how far two bodies close,
/// which for bodies moving together is far less than the sum of their
/// sweeps.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct Motion {
    /// Linear velocity, m/s.
    pub(crate) velocity: Vec3,
    /// Linear acceleration from gravity and the applied force, m/s².
    pub(crate) accel: Vec3,
    /// Bound on the turn rate over the step, rad/s.
    pub(crate) spin: f32,
    /// How far a turn about its centre of mass moves its surface, per
    /// radian (0 for a ball centred there: turning, it covers the same
    /// space).
    pub(crate) own_lever: f32,
}

/// How far any point of `b` can move in a step of `dt` at its current
/// velocities, with what gravity and its applied force and torque add: its
/// sweep, a bound on the distance at which a contact must exist now so it
/// cannot be missed. A fixed body sweeps nothing.
pub(crate) fn sweep_of(b: &Body, gravity: Vec3, dt: f32) -> f32 {
    if b.kind == BodyKind::Fixed {
        return 0.0;
    }
    let push = gravity.length() * b.gravity_scale.abs() + b.force.length() * b.inv_mass;
    let speed = b.linear_velocity.length() + push * dt;
    let spin = spin_bound(b, dt);
    speed * dt + if spin > 0.0 { spin * own_lever(b) * dt } else { 0.0 }
}

/// How far a turn of `b` about its centre of mass moves its surface, per
/// radian. A ball centred there covers the same space turning: only its
/// centre's offset from the centre of mass counts (twice the reach for a
/// rolling ball otherwise). Any other shape turns its points as far from
/// the centre of mass as its bounding radius (about the shape's origin)
/// and the offset between the two ([`lever`]): a hull whose mass lies off
/// its origin, left at the radius alone, swept short by the offset times
/// its turn.
fn own_lever(b: &Body) -> f32 {
    match b.shape {
        Shape::Sphere { .. } => b.center.distance(b.position()),
        _ => lever(b),
    }
}

/// A bound on `b`'s turn rate over a step of `dt`: its angular velocity and
/// what its applied torque adds (the Frobenius norm bounds the inverse
/// inertia's).
fn spin_bound(b: &Body, dt: f32) -> f32 {
    let turn = b.torque.length() * b.inv_inertia_local.to_cols_array().iter().map(|x| x * x).sum::<f32>().sqrt();
    b.angular_velocity.length() + turn * dt
}

/// `b`'s [`Motion`] over a step of `dt`, for [`relative_sweep`] (a fixed
/// body has none). Made only in a world with joints.
pub(crate) fn motion_of(b: &Body, gravity: Vec3, dt: f32) -> Motion {
    if b.kind == BodyKind::Fixed {
        return Motion::default();
    }
    // Only a dynamic body is moved by gravity and forces: a kinematic one
    // follows its own velocity, and gravity must not cancel against it.
    let accel = if b.kind == BodyKind::Dynamic { gravity * b.gravity_scale + b.force * b.inv_mass } else { Vec3::ZERO };
    Motion { velocity: b.linear_velocity, accel, spin: spin_bound(b, dt), own_lever: own_lever(b) }
}

/// A bound on how far B's surface moves relative to A's (in A's frame)
/// this step of `dt`, from the two bodies' motions: the relative velocity
/// and acceleration (gravity cancels for two bodies that fall alike), B's
/// turn, and A's turn carrying B round. At the step's velocities both this
/// and the sum of the two sweeps bound how far the gap closes.
///
/// The narrow phase takes the smaller only for two bodies joints link
/// (see `World::joint_groups`). The sweeps also cover a velocity that
/// changes within the step: of two boxes falling side by side, one
/// stopped by the ground leaves the other moving on, and the sum of their
/// sweeps still has points between them, which this bound would not. Two
/// links of one chain are held to move together: the joints carry the
/// stop to the next link in the same solve. The links of a whipping chain
/// each sweep up to 1.5 m a step, so neighbours many links apart were
/// paired and given points they could not reach (measured, one run each:
/// the 1,000-link capsule chain 5.4 ms a step instead of 7.0, the
/// 1,000-ball distance chain 5.1 instead of 8.1, the 500-link chain 2.4
/// instead of 2.7; joint errors and energy within their bars).
pub(crate) fn relative_sweep(a: &Body, ma: &Motion, b: &Body, mb: &Motion, dt: f32) -> f32 {
    let linear = (mb.velocity - ma.velocity).length() + (mb.accel - ma.accel).length() * dt;
    // A's turn carries B's points round at up to their distance from A's
    // centre of mass, which grows by at most the relative motion.
    let reach = lever(b) + b.center.distance(a.center) + linear * dt;
    let carried = if ma.spin > 0.0 { ma.spin * reach } else { 0.0 };
    let own = if mb.spin > 0.0 { mb.spin * mb.own_lever } else { 0.0 };
    (linear + carried + own) * dt
}

/// Whether a pair goes to parry (the seed's analytic pairs are cheaper to
/// recompute than to reuse).
fn uses_parry(a: &Body, b: &Body) -> bool {
    !matches!(
        (&a.shape, &b.shape),
        (Shape::Sphere { .. }, Shape::Sphere { .. }) | (Shape::Plane { .. }, Shape::Sphere { .. })
    )
}

/// Reusable state of the narrow phase.
#[derive(Default, Clone)]
pub(crate) struct NarrowPhase {
    scratch: ContactManifold<(), ()>,
    /// The triangles of a mesh or heightfield near the other shape.
    triangles: Vec<(u32, Triangle)>,
    /// The old points of a composite pair whose triangle no longer touches,
    /// offered to the new triangles' points (a body moving from one
    /// triangle to the next keeps its warm start), and which are taken.
    orphans: Vec<ManifoldPoint>,
    orphans_taken: Vec<bool>,
    /// Per point of a composite pair: its manifold, and whether it stays.
    owner: Vec<u32>,
    keep: Vec<bool>,
    /// Merging a composite pair's manifolds: the group leaders, a copy of
    /// the pair's manifolds and points, and one group's points.
    leaders: Vec<u32>,
    merged_manifolds: Vec<Manifold>,
    merged_points: Vec<ManifoldPoint>,
    group: Vec<ManifoldPoint>,
    /// A composite pair's points in order along x in B's frame (looking
    /// for repeats).
    order: Vec<u64>,
    /// What the last step learnt of pairs, by pair (see [`Clearance`]);
    /// filled anew each step.
    clearances: Vec<Clearance>,
    next_clearances: Vec<Clearance>,
    /// The world's topology they were learnt in: bodies keep their dense
    /// indices, and shapes theirs, only while it holds.
    clearance_version: u64,
}

/// B's pose relative to A's as the narrow phase finds them: B's centre of
/// mass in A's frame, B's orientation relative to A's, and the smaller of
/// their bounding radii.
#[derive(Copy, Clone, Debug)]
struct Relative {
    position: Vec3,
    rotation: Quat,
    size: f32,
}

/// What one step learnt of a pair that spares the next some work without
/// changing what it finds: the narrow phase finds the same points with
/// these as without (and a restored world, which has none, the same).
#[derive(Copy, Clone, Debug)]
struct Clearance {
    key: (u32, u32),
    kind: ClearanceKind,
}

#[derive(Copy, Clone, Debug)]
enum ClearanceKind {
    /// Two boxes apart: a face axis of A's (or B's, `of_b`) separated them
    /// by more than the reach. While it still does (a few dot products),
    /// parry's own test of that axis would put them apart too, and they
    /// get no points without asking it.
    Face { of_b: bool, axis: u8 },
    /// A box (A's frame) around B's reach grown by a quarter of B's size,
    /// in which a search of a mesh or heightfield A found no triangle:
    /// while B's reach stays inside it, a search would find none.
    Empty { region: Aabb },
    /// Two convex shapes apart: a unit axis in A's frame along which they
    /// were farther apart than the reach. The gap along any axis bounds
    /// their distance from below, so while it is still more than the
    /// reach (two support points) parry would find no point within it.
    /// Pairs of capsules, boxes and balls that pass near each other without
    /// touching were half the parry calls of a ragdoll pile, and found
    /// nothing at 150 to 400 ns each; with this, instructions per run:
    /// ragdoll pile −1.5%, limited ragdolls −2.2%, mesh bowl (two boxes
    /// edge to edge) −1.1%. (Found by parry's exact closest points instead
    /// of GJK's first separating axis, the pile took 1.2% more.)
    Axis { normal: Vec3 },
}

/// How much beyond B's reach a composite pair's region reaches, as a
/// fraction of B's bounding radius.
const REGION_GROWTH: f32 = 0.25;

/// The gap between two boxes along a face axis of A (`of_b` false: axis
/// `i` of A's frame) or of B, `pos12` B's pose in A's frame: what parry's
/// one-way separating-axis test of the cuboids computes for that axis.
fn face_gap(ha: Vec3, hb: Vec3, pos12: &Pose, of_b: bool, i: usize) -> f32 {
    let r = Mat3::from_quat(pos12.rotation);
    let t = pos12.translation;
    if of_b {
        let t_b = r.transpose() * t;
        let column = r.col(i);
        t_b[i].abs() - hb[i] - (ha.x * column.x.abs() + ha.y * column.y.abs() + ha.z * column.z.abs())
    } else {
        let row = r.row(i);
        t[i].abs() - ha[i] - (hb.x * row.x.abs() + hb.y * row.y.abs() + hb.z * row.z.abs())
    }
}

/// How far past the reach a face gap must be to count ([`gap_margin`] of
/// the boxes' largest half extents).
fn face_gap_margin(ha: Vec3, hb: Vec3, pos12: &Pose, reach: f32) -> f32 {
    gap_margin(ha.max_element(), hb.max_element(), pos12, reach)
}

/// How far past the reach a gap along an axis must be to count, for
/// shapes of sizes `ra` and `rb` (largest half extents, bounding radii):
/// far more than round-off, so parry, computing the same gap its own way,
/// agrees.
fn gap_margin(ra: f32, rb: f32, pos12: &Pose, reach: f32) -> f32 {
    1e-3 * reach + 1e-5 * (pos12.translation.length() + ra + rb)
}

/// How far a shape reaches along the unit axis `n` of its own frame from
/// its origin (its support function): in closed form for the shapes
/// symmetric about their origin, from parry's support point otherwise.
fn extent(shape: &Shape, support: &dyn SupportMap, n: Vec3) -> f32 {
    match shape {
        Shape::Sphere { radius } => *radius,
        Shape::Cuboid { half_extents } => n.abs().dot(*half_extents),
        Shape::Capsule { radius, half_height } => n.y.abs() * half_height + radius,
        _ => support.local_support_point(n).dot(n),
    }
}

/// The gap between two convex shapes along the unit axis `normal` of A's
/// frame, `pos12` B's pose in A's frame: how far B's lowest point along it
/// lies beyond A's highest. At most their distance.
fn axis_gap(a: (&Shape, &dyn SupportMap), b: (&Shape, &dyn SupportMap), pos12: &Pose, normal: Vec3) -> f32 {
    let toward_a = pos12.rotation.inverse() * -normal;
    normal.dot(pos12.translation) - extent(a.0, a.1, normal) - extent(b.0, b.1, toward_a)
}

/// An axis (unit, in A's frame) along which two convex shapes that parry
/// found no point of within `reach` are farther apart than it, if one is
/// found: the line between their origins, else the first axis that GJK,
/// stopping as soon as one shows them apart by more, comes to.
fn separating_axis(a: &Body, b: &Body, pos12: &Pose, reach: f32) -> Option<Vec3> {
    let (sa, sb) = (a.collider.shape.as_support_map()?, b.collider.shape.as_support_map()?);
    let need = reach + gap_margin(a.collider.bounding_radius, b.collider.bounding_radius, pos12, reach);
    let apart = |normal: Vec3| normal.is_finite() && axis_gap((&a.shape, sa), (&b.shape, sb), pos12, normal) > need;
    let line = pos12.translation.normalize_or_zero();
    if line != Vec3::ZERO && apart(line) {
        return Some(line);
    }
    let mut simplex = VoronoiSimplex::new();
    match contact_support_map_support_map_with_params(pos12, sa, sb, need, &mut simplex, None) {
        GJKResult::NoIntersection(dir) => Some(dir.normalize_or_zero()).filter(|&n| n != Vec3::ZERO && apart(n)),
        _ => None,
    }
}

/// Points of B closer than this fraction of its bounding radius, on two
/// triangles of a mesh, count as one (see `NarrowPhase::drop_duplicates`).
const DUPLICATE_DISTANCE: f32 = 0.01;
/// ... when the triangles' contact normals are within this angle (rad): a
/// crease sharper than it (a floor meeting a wall) keeps both points.
const DUPLICATE_ANGLE: f32 = 0.2;
/// Manifolds of one composite pair whose normals are within this angle
/// (rad) become one (see `NarrowPhase::merge_manifolds`): triangles of one
/// plane, give or take round-off. Wider merges tilt a resting body's normal
/// from the triangle it lies on: at 0.1 rad, boxes resting on a bumpy
/// heightfield's 19° slope crept down it at 1.5 cm/s and sank 4 mm (1.2 mm
/// and at rest at 0.01 rad).
const MERGE_ANGLE: f32 = 0.01;

/// Depths within this fraction of a manifold's extent count as equal when
/// [`reduce_to_four`] picks its deepest point; a point of two that are one
/// gains this fraction of its distance from B's centre as depth when
/// `NarrowPhase::drop_duplicates` picks the one it keeps.
const TIE: f32 = 1e-3;

/// Keeps at most four of a manifold's points: the deepest, the one
/// farthest from it across the normal, the one farthest from the line
/// through those two, and the one that adds the most area on the other
/// side (the manifold reduction of Box2D and Jolt). Order is kept.
fn reduce_to_four(points: &mut Vec<ManifoldPoint>, normal: Vec3) {
    if points.len() <= 4 {
        return;
    }
    let at = |p: &ManifoldPoint| {
        let m = 0.5 * (p.point_a + p.point_b);
        m - normal * normal.dot(m)
    };
    // Ties go to the earlier point, so the choice is the same every time.
    let best = |score: &dyn Fn(usize) -> f32| {
        let mut k = 0;
        for i in 1..points.len() {
            if score(i) > score(k) {
                k = i;
            }
        }
        k
    };
    // The deepest of `candidates`, of those within a hair of it the farthest
    // from `from`.
    let deepest_far = |candidates: &dyn Fn(usize) -> bool, from: Vec3, tie: f32| {
        let deepest = (0..points.len()).filter(|&i| candidates(i)).map(|i| -points[i].separation).fold(f32::MIN, f32::max);
        best(&|i| {
            let near = candidates(i) && -points[i].separation >= deepest - tie;
            if near { at(&points[i]).distance_squared(from) } else { -1.0 }
        })
    };
    // The deepest point, of those within a hair of it (a face lying flat on
    // another: all of them) the farthest from their centre: a corner, not a
    // point along an edge.
    let centre = points.iter().map(at).sum::<Vec3>() / points.len() as f32;
    let extent = points.iter().map(|p| at(p).distance(centre)).fold(0.0, f32::max);
    let tie = TIE * extent;
    let first = deepest_far(&|_| true, centre, tie);
    let p0 = at(&points[first]);
    // The deepest of the points at least half as far from it as the
    // farthest, not simply the farthest: a box lying across a ridge of a
    // heightfield rests on the ridge's two ends, and keeping one of them
    // and three corners, it rocked onto the other, 2.2 mm deep.
    let far = points.iter().map(|p| at(p).distance_squared(p0)).fold(0.0, f32::max);
    let second = deepest_far(&|i| at(&points[i]).distance_squared(p0) >= 0.25 * far, p0, tie);
    let p1 = at(&points[second]);
    let area = |i: usize, u: Vec3, v: Vec3| (u - at(&points[i])).cross(v - at(&points[i])).dot(normal);
    let third = best(&|i| area(i, p0, p1).abs());
    let side = area(third, p0, p1).signum();
    let p2 = at(&points[third]);
    // The fourth beyond one of the triangle's edges (where the triangle a
    // point makes with that edge turns the other way round), the one
    // adding the largest triangle.
    let fourth = best(&|i| {
        let outside = [area(i, p0, p1), area(i, p1, p2), area(i, p2, p0)].map(|x| -side * x);
        outside.into_iter().fold(f32::MIN, f32::max)
    });
    let mut keep = [first, second, third, fourth];
    keep.sort_unstable();
    let mut write = 0;
    for (n, &k) in keep.iter().enumerate() {
        if n == 0 || k != keep[n - 1] {
            points[write] = points[k];
            write += 1;
        }
    }
    points.truncate(write);
}

/// A direction for two spheres whose centres coincide, different for each
/// pair (so a pile spawned at one point spreads in all directions) but fixed
/// for a given pair: a point of a Fibonacci spiral on the unit sphere.
fn fallback_normal(slot_a: u32, slot_b: u32) -> Vec3 {
    let k = (slot_a.wrapping_mul(73_856_093) ^ slot_b.wrapping_mul(19_349_663)) % 1024;
    let z = 1.0 - (2.0 * k as f32 + 1.0) / 1024.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = k as f32 * 2.399_963_2; // the golden angle
    Vec3::new(r * phi.cos(), z, r * phi.sin())
}

impl NarrowPhase {
    /// Computes the manifold of every pair into `out` (cleared first), taking
    /// impulses of persisting points from `previous`. `sweeps[k]` bounds how
    /// far pair `k`'s bodies can close this step (of length `dt`): the sum
    /// of their sweeps, or their [`relative_sweep`] where that is smaller
    /// and joints link them (see `World::pair_sweeps`); pairs farther apart
    /// than it plus `margin` get no points (plus a quarter of it,
    /// [`SHORT_MARGIN`], for pairs moving too fast to keep them).
    ///
    /// Old manifolds of pairs the broad phase did not pair again are kept
    /// unchanged where `carry` says so (bodies that did not move: a sleeping
    /// pile), and otherwise dropped; the pairs dropped that touched, and the
    /// old pairs that no longer have points, go to `ended` (as old dense
    /// pairs, once each) for the end events. `out` stays sorted.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn collide(
        &mut self,
        bodies: &[Body],
        pairs: &[(u32, u32)],
        sweeps: &[f32],
        margin: f32,
        dt: f32,
        previous: &ContactSet,
        carry: impl Fn(&Manifold) -> bool,
        version: u64,
        out: &mut ContactSet,
        ended: &mut Vec<(u32, u32)>,
    ) {
        out.manifolds.clear();
        out.points.clear();
        if version != self.clearance_version {
            self.clearances.clear();
            self.clearance_version = version;
        }
        self.next_clearances.clear();
        let mut known = 0;
        let mut cursor = 0;
        // An old manifold no pair continues: kept, or its pair ended.
        let leave = |m: &Manifold, out: &mut ContactSet, ended: &mut Vec<(u32, u32)>| {
            if carry(m) {
                out.push_from(previous, m);
            } else if m.touching && ended.last() != Some(&(m.a, m.b)) {
                ended.push((m.a, m.b));
            }
        };
        for (&(i, j), &sweep) in pairs.iter().zip(sweeps) {
            // A plane, mesh or heightfield is always body A, so the normal
            // is its own (two of them never pair: neither moves).
            let first_is_b = |s: &Shape| s.is_plane() || s.is_composite();
            let (a, b) = if first_is_b(&bodies[j as usize].shape) { (j, i) } else { (i, j) };
            let (ba, bb) = (&bodies[a as usize], &bodies[b as usize]);
            // Both lists are sorted by pair: advance through the old one.
            let key = (a.min(b), a.max(b));
            while cursor < previous.manifolds.len() {
                let m = &previous.manifolds[cursor];
                if m.key() >= key {
                    break;
                }
                leave(m, out, ended);
                cursor += 1;
            }
            let olds_end = cursor
                + previous.manifolds[cursor..].iter().take_while(|m| m.a == a && m.b == b).count();
            let olds = &previous.manifolds[cursor..olds_end];
            // This pair's old manifolds are consumed by it: continued, or
            // ended when it has no points now.
            cursor = olds_end;
            let was_touching = olds.iter().any(|m| m.touching);
            let new_from = out.manifolds.len();
            while known < self.clearances.len() && self.clearances[known].key < key {
                known += 1;
            }
            let clearance = self.clearances.get(known).filter(|c| c.key == key).map(|c| c.kind);
            self.collide_one(ba, bb, a, b, olds, margin, dt, sweep, previous, clearance, out);
            for m in &mut out.manifolds[new_from..] {
                m.was_touching = was_touching;
            }
            if was_touching && out.manifolds.len() == new_from {
                ended.push((a, b));
            }
        }
        for m in &previous.manifolds[cursor..] {
            leave(m, out, ended);
        }
        std::mem::swap(&mut self.clearances, &mut self.next_clearances);
    }

    /// Keeps what this step learnt of pair `key` for the next.
    fn keep_clearance(&mut self, key: (u32, u32), kind: ClearanceKind) {
        self.next_clearances.push(Clearance { key, kind });
    }

    /// The manifolds of one pair (`a` the plane, mesh or heightfield, if
    /// any) into `out`, continuing `olds`, the pair's manifolds of the last
    /// step; points are made up to `margin + sweep` apart, `sweep` being how
    /// far the two bodies may close this step.
    #[allow(clippy::too_many_arguments)]
    fn collide_one(
        &mut self,
        ba: &Body,
        bb: &Body,
        a: u32,
        b: u32,
        olds: &[Manifold],
        margin: f32,
        dt: f32,
        sweep: f32,
        previous: &ContactSet,
        clearance: Option<ClearanceKind>,
        out: &mut ContactSet,
    ) {
        let key = (a.min(b), a.max(b));
        let inv_rot_a = ba.rotation.inverse();
        let rel_position = inv_rot_a * (bb.center - ba.center);
        let rel_rotation = inv_rot_a * bb.rotation;
        let size = ba.collider.bounding_radius.min(bb.collider.bounding_radius);
        // Shapes that moved little relative to each other since their
        // points were found keep them: the points ride along with the
        // bodies (parry's manifold computation was most of the narrow
        // phase of resting piles). See `reused` for when that is safe.
        let now = Relative { position: rel_position, rotation: rel_rotation, size };
        if uses_parry(ba, bb) && self.reused(ba, bb, a, b, olds, now, margin, sweep, previous, out) {
            if let Some(kind) = clearance {
                self.keep_clearance(key, kind);
            }
            return;
        }
        // A pair whose points would not be kept into the next step, moving
        // relative to itself faster than `reused` allows, looks for them
        // only a little beyond the sweeps: those farther out would be
        // found again before they could be used. (Of the mesh bowl's
        // box-box and box-triangle manifolds, most were found again every
        // step while the boxes tumbled into the heap; mesh bowl 8% fewer
        // instructions, poured balls 2.5%, overlaps as before.)
        let short = relative_motion(ba, bb, dt) > REUSE_SIZE * size;
        let reach = if short { SHORT_MARGIN * margin } else { margin } + sweep;
        let boxes = match (&ba.shape, &bb.shape) {
            (Shape::Cuboid { half_extents: ha }, Shape::Cuboid { half_extents: hb }) => Some((*ha, *hb)),
            _ => None,
        };
        let pos12 = || Pose::from_parts(ba.position(), ba.rotation).inv_mul(&Pose::from_parts(bb.position(), bb.rotation));
        if let (Some((ha, hb)), Some(ClearanceKind::Face { of_b, axis })) = (boxes, clearance) {
            let pos12 = pos12();
            if face_gap(ha, hb, &pos12, of_b, axis as usize) > reach + face_gap_margin(ha, hb, &pos12, reach) {
                self.keep_clearance(key, ClearanceKind::Face { of_b, axis });
                return;
            }
        }
        if let Some(ClearanceKind::Axis { normal }) = clearance {
            if let (Some(sa), Some(sb)) = (ba.collider.shape.as_support_map(), bb.collider.shape.as_support_map()) {
                let pos12 = pos12();
                let margin = gap_margin(ba.collider.bounding_radius, bb.collider.bounding_radius, &pos12, reach);
                if axis_gap((&ba.shape, sa), (&bb.shape, sb), &pos12, normal) > reach + margin {
                    self.keep_clearance(key, ClearanceKind::Axis { normal });
                    return;
                }
            }
        }
        let template = Manifold {
            a,
            b,
            normal: Vec3::ZERO,
            local_normal: Vec3::ZERO,
            rel_position,
            rel_rotation,
            first: 0,
            count: 0,
            subshape: 0,
            short,
            touching: false,
            was_touching: false,
        };
        let new_from = out.manifolds.len();
        if ba.shape.is_composite() {
            if let Some(empty) = self.collide_composite(ba, bb, reach, clearance, template, out) {
                self.keep_clearance(key, empty);
            }
        } else {
            let first = out.points.len() as u32;
            let Some(normal) = self.collide_pair(ba, bb, reach, &mut out.points) else {
                // Two boxes apart: the face axis that shows it, if one does
                // by more than the reach.
                if let Some((ha, hb)) = boxes {
                    let pos12 = pos12();
                    let faces = (0..6).map(|k| (k >= 3, (k % 3) as u8));
                    let (gap, of_b, axis) = faces.map(|(of_b, axis)| (face_gap(ha, hb, &pos12, of_b, axis as usize), of_b, axis)).fold(
                        (f32::MIN, false, 0),
                        |best, x| if x.0 > best.0 { x } else { best },
                    );
                    if gap > reach + face_gap_margin(ha, hb, &pos12, reach) {
                        self.keep_clearance(key, ClearanceKind::Face { of_b, axis });
                        return;
                    }
                }
                // Any other convex pair (or two boxes no face axis shows
                // apart: an edge against an edge), by a general axis.
                if let Some(normal) = uses_parry(ba, bb).then(|| separating_axis(ba, bb, &pos12(), reach)).flatten() {
                    self.keep_clearance(key, ClearanceKind::Axis { normal });
                }
                return;
            };
            if out.points.len() - first as usize > 4 {
                // Two aligned faces clip to up to eight points, four of them
                // doubles of the others: four span the same support.
                self.group.clear();
                self.group.extend(out.points.drain(first as usize..));
                reduce_to_four(&mut self.group, normal);
                out.points.extend_from_slice(&self.group);
            }
            let count = out.points.len() as u32 - first;
            if count == 0 {
                return;
            }
            out.manifolds.push(Manifold { normal, local_normal: inv_rot_a * normal, first, count, ..template });
        }
        if olds.is_empty() {
            return;
        }
        let tolerance = MATCH_TOLERANCE * size;
        let (new_manifolds, new_points) = (&out.manifolds[new_from..], &mut out.points);
        // Old points of triangles that no longer touch, for the new
        // triangles (a body crossing from one to the next).
        self.orphans.clear();
        for old in olds {
            if !new_manifolds.iter().any(|m| m.subshape == old.subshape) {
                self.orphans.extend_from_slice(previous.points_of(old));
            }
        }
        self.orphans_taken.clear();
        self.orphans_taken.resize(self.orphans.len().min(64), false);
        for m in new_manifolds {
            let new = &mut new_points[m.first as usize..(m.first + m.count) as usize];
            if let Some(old) = olds.iter().find(|o| o.subshape == m.subshape) {
                warm_start(previous.points_of(old), &mut [false; 16], new, tolerance);
            } else if !self.orphans.is_empty() {
                warm_start(&self.orphans, &mut self.orphans_taken, new, tolerance);
            }
        }
    }

    /// Continues a pair's old manifolds at the bodies' new poses into
    /// `out`, if that is safe, and says whether it did.
    ///
    /// A's point rides with A (on a mesh or heightfield, it slides along
    /// the triangle with B's centre), B's with B: a corner of a box is a
    /// point of the box. A ball's or a capsule's point is its core's (the
    /// centre, or the point of its segment) pushed out by the radius
    /// against the normal, so a rolling body's point stays under its core.
    /// (Carried round with a rolling ball, B's point turned behind its
    /// centre, and the push, applied there, spun the ball faster: one
    /// resting in a heightfield groove rolled off along it, gaining 5 mm/s
    /// in 4.5 s. Keeping B's orientation for every shape instead, a box
    /// resting on the heightfield, turned by 0.004 rad since its points
    /// were found, sank 2.5 mm instead of 1.5.) The normal stays A's.
    ///
    /// Safe means, with `moved` a bound on how far any point of B has
    /// moved relative to A since the points were found (unless B has barely
    /// moved relative to A, see [`REUSE_STILL`]):
    /// - `moved` is within [`REUSE_SIZE`] of the smaller body's size, which
    ///   bounds the error of points that do not ride with a body (where an
    ///   edge crosses a face);
    /// - `moved` plus this step's sweep is within [`REUSE_REACH`] of the
    ///   margin the points were looked for within (the whole margin, or
    ///   [`SHORT_MARGIN`] of it), so a feature out of reach then cannot
    ///   touch before the next step;
    /// - B's deepest point toward A has come no deeper, relative to the
    ///   manifold's deepest point, than [`REUSE_DEPTH`] of the margin: a
    ///   manifold keeps four points, and a turn lowers the corners left
    ///   out.
    #[allow(clippy::too_many_arguments)]
    fn reused(
        &mut self,
        ba: &Body,
        bb: &Body,
        a: u32,
        b: u32,
        olds: &[Manifold],
        now: Relative,
        margin: f32,
        sweep: f32,
        previous: &ContactSet,
        out: &mut ContactSet,
    ) -> bool {
        let Some(first_old) = olds.first() else { return false };
        let reach_margin = if first_old.short { SHORT_MARGIN * margin } else { margin };
        let Relative { position: rel_position, rotation: rel_rotation, size } = now;
        let shift = (first_old.rel_position - rel_position).length();
        // The shift alone can decide: `moved` is at least it (most pairs
        // of a pour, without the turn's arc cosine).
        let far = |moved: f32| moved > REUSE_SIZE * size || moved + sweep > REUSE_REACH * reach_margin;
        if shift > REUSE_STILL * size && far(shift) {
            return false;
        }
        let turn = first_old.rel_rotation.angle_between(rel_rotation);
        let lever = lever(bb);
        let moved = shift + turn * lever;
        let barely = shift <= REUSE_STILL * size && turn <= REUSE_STILL;
        if !barely && far(moved) {
            return false;
        }
        let Some(support_b) = bb.collider.shape.as_support_map() else { return false };
        // Depth along `n` (B's frame) of B's deepest point toward A, less
        // that of the manifold's deepest point.
        let gap = |n: Vec3, points: &[ManifoldPoint]| {
            let deepest = match bb.shape {
                Shape::Cuboid { half_extents } => -n.abs().dot(half_extents) - bb.local_com.dot(n),
                _ => (support_b.local_support_point(-n) - bb.local_com).dot(n),
            };
            deepest - points.iter().map(|p| p.local_b.dot(n)).fold(f32::MAX, f32::min)
        };
        let inv_rel = rel_rotation.inverse();
        let tolerance = REUSE_DEPTH * margin;
        let composite = ba.shape.is_composite();
        let round = match bb.shape {
            Shape::Sphere { radius } | Shape::Capsule { radius, .. } => radius,
            _ => 0.0,
        };
        let (manifolds_from, points_from) = (out.manifolds.len(), out.points.len());
        for old in olds {
            let first = out.points.len() as u32;
            let normal = ba.rotation * old.local_normal;
            // The normal in B's frame when the points were found.
            let normal_b = old.rel_rotation.inverse() * old.local_normal;
            let slide = if composite {
                let moved = rel_position - old.rel_position;
                moved - old.local_normal * old.local_normal.dot(moved)
            } else {
                Vec3::ZERO
            };
            let old_points = previous.points_of(old);
            for p in old_points {
                let point_a = ba.center + ba.rotation * (p.local_a + slide);
                let point_b = bb.center + bb.rotation * (p.local_b + round * normal_b) - round * normal;
                out.points.push(ManifoldPoint { point_a, point_b, separation: (point_b - point_a).dot(normal), ..*p });
            }
            // A turn moves a point of B by at most `turn` times its
            // distance from the manifold's, at most twice the lever.
            let could_sink = round == 0.0 && 2.0 * turn * lever > tolerance;
            if could_sink && gap(inv_rel * old.local_normal, old_points) < gap(normal_b, old_points) - tolerance {
                out.manifolds.truncate(manifolds_from);
                out.points.truncate(points_from);
                return false;
            }
            out.manifolds.push(Manifold { a, b, normal, first, ..*old });
        }
        true
    }

    /// Appends one manifold per triangle of body A (a mesh or heightfield)
    /// that body B (a convex shape) touches or nearly touches, in triangle
    /// order.
    ///
    /// Returns a region around B's reach found empty, for the next step.
    fn collide_composite(
        &mut self,
        a: &Body,
        b: &Body,
        reach: f32,
        clearance: Option<ClearanceKind>,
        template: Manifold,
        out: &mut ContactSet,
    ) -> Option<ClearanceKind> {
        let pose_a = Pose::from_parts(a.position(), a.rotation);
        let pose_b = Pose::from_parts(b.position(), b.rotation);
        let pos12 = pose_a.inv_mul(&pose_b);
        // B's box in A's frame, grown by the reach: every triangle a point
        // of B can meet this step overlaps it.
        let near = b.collider.shape.compute_aabb(&pos12).loosened(reach);
        self.triangles.clear();
        let shape = a.collider.shape.as_ref();
        // Nothing near B while its reach stays inside a region found empty.
        if let Some(ClearanceKind::Empty { region }) = clearance {
            if region.contains(&near) {
                return Some(ClearanceKind::Empty { region });
            }
        }
        let search = |region: &Aabb, triangles: &mut Vec<(u32, Triangle)>| {
            if let Some(mesh) = shape.as_trimesh() {
                let n = mesh.num_triangles() as u32;
                // The BVH may pad its leaves with ids past the last triangle.
                triangles.extend(mesh.bvh().intersect_aabb(region).filter(|&id| id < n).map(|id| (id, mesh.triangle(id))));
            } else if let Some(field) = shape.as_heightfield() {
                field.map_elements_in_local_aabb(region, &mut |id, t| triangles.push((id, *t)));
            }
        };
        search(&near, &mut self.triangles);
        if self.triangles.is_empty() {
            // A search finds all it found in a smaller box (the BVH's boxes,
            // the heightfield's cells), so nothing in a grown one means
            // nothing while B's reach stays inside it.
            let region = near.loosened(REGION_GROWTH * b.collider.bounding_radius);
            search(&region, &mut self.triangles);
            let found = !self.triangles.is_empty();
            self.triangles.clear();
            return (!found).then_some(ClearanceKind::Empty { region });
        }
        // In triangle order, whatever order the search found them in.
        self.triangles.sort_unstable_by_key(|t| t.0);
        self.triangles.dedup_by_key(|t| t.0);
        let inv_rot_a = a.rotation.inverse();
        let (first_manifold, first_point) = (out.manifolds.len(), out.points.len());
        let test = ReachTest::new(b.collider.shape.as_ref(), b.collider.bounding_radius, &pos12, reach);
        let pos21 = pos12.inverse();
        let shape_b = b.collider.shape.as_ref();
        let pair_shape = match (shape_b.as_ball(), shape_b.as_cuboid()) {
            (Some(ball), _) => PairShape::Ball(ball),
            (None, Some(cuboid)) => PairShape::Cuboid(cuboid),
            (None, None) => PairShape::Other(shape_b),
        };
        for &(id, triangle) in &self.triangles {
            // Many triangles whose boxes meet B's are out of reach (of a
            // box's, a third in the terrain scene, 60% in the mesh bowl): a
            // separating axis shows it for a fraction of the cost of
            // parry's manifold.
            if test.out_of_reach(&triangle) {
                continue;
            }
            let cone = a.collider.triangle_cone(id);
            let m = &mut self.scratch;
            m.clear();
            m.local_n1 = Vec3::ZERO;
            m.local_n2 = Vec3::ZERO;
            let cone = cone.as_ref().map(|c| c as &dyn NormalConstraints);
            // What parry's dispatcher would call, without its look-ups and
            // the inverse pose it takes per triangle.
            let found = match pair_shape {
                PairShape::Ball(ball) => {
                    contact_manifold_convex_ball(&pos12, &triangle, ball, cone, None, reach, m, false);
                    Ok(())
                }
                PairShape::Cuboid(cuboid) => {
                    contact_manifold_cuboid_triangle(&pos21, &pos12, cuboid, &triangle, None, cone, reach, m, true);
                    Ok(())
                }
                PairShape::Other(shape) => {
                    DefaultQueryDispatcher.contact_manifold_convex_convex(&pos12, &triangle, shape, cone, None, reach, m)
                }
            };
            if found.is_err() || m.points.is_empty() {
                continue;
            }
            let normal = (a.rotation * m.local_n1).normalize_or_zero();
            if normal == Vec3::ZERO {
                continue;
            }
            // parry keeps every corner of a clipped face once one is within
            // reach; those farther than the bodies can close this step only
            // cost solver time (a quarter of the points of 200 boxes in a
            // mesh bowl).
            m.points.retain(|p| p.dist <= reach);
            if m.points.is_empty() {
                continue;
            }
            let first = out.points.len() as u32;
            push_parry_points(a, b, &pose_a, &pose_b, m, &mut out.points);
            let count = out.points.len() as u32 - first;
            out.manifolds.push(Manifold { normal, local_normal: inv_rot_a * normal, first, count, subshape: id, ..template });
        }
        self.drop_duplicates(b, first_manifold, first_point, out);
        self.merge_manifolds(a, first_manifold, first_point, out);
        None
    }

    /// Merges the manifolds of a composite pair whose normals are within
    /// [`MERGE_ANGLE`] of their group's first (in triangle order), that is
    /// the triangles of one plane, into one with their mean normal, and
    /// keeps at most four of its points: the deepest and the three that
    /// span the largest area with it. A box lying on a flat patch of a mesh
    /// then has one manifold of four points, as on a plane, instead of one
    /// per triangle under it, each a lane of the solver with its own
    /// friction rows.
    fn merge_manifolds(&mut self, a: &Body, first_manifold: usize, first_point: usize, out: &mut ContactSet) {
        let count = out.manifolds.len() - first_manifold;
        if count < 2 {
            return;
        }
        let cos = MERGE_ANGLE.cos();
        // Each manifold's group: that of the first earlier leader within
        // the angle, or a new one it leads.
        self.owner.clear();
        self.leaders.clear();
        for k in 0..count {
            let n = out.manifolds[first_manifold + k].local_normal;
            let leaders = &self.leaders;
            match leaders.iter().position(|&l| out.manifolds[first_manifold + l as usize].local_normal.dot(n) >= cos) {
                Some(g) => self.owner.push(g as u32),
                None => {
                    self.owner.push(self.leaders.len() as u32);
                    self.leaders.push(k as u32);
                }
            }
        }
        if self.leaders.len() == count {
            return;
        }
        self.merged_points.clear();
        self.merged_points.extend_from_slice(&out.points[first_point..]);
        self.merged_manifolds.clear();
        self.merged_manifolds.extend_from_slice(&out.manifolds[first_manifold..]);
        out.points.truncate(first_point);
        out.manifolds.truncate(first_manifold);
        for g in 0..self.leaders.len() {
            let leader = self.merged_manifolds[self.leaders[g] as usize];
            let mut local_normal = Vec3::ZERO;
            self.group.clear();
            for (k, m) in self.merged_manifolds.iter().enumerate() {
                if self.owner[k] as usize == g {
                    local_normal += m.local_normal * m.count as f32;
                    let range = m.first as usize - first_point..(m.first + m.count) as usize - first_point;
                    self.group.extend_from_slice(&self.merged_points[range]);
                }
            }
            let local_normal = local_normal.normalize_or(leader.local_normal);
            let normal = (a.rotation * local_normal).normalize_or(leader.normal);
            for p in &mut self.group {
                p.separation = (p.point_b - p.point_a).dot(normal);
            }
            reduce_to_four(&mut self.group, normal);
            let first = out.points.len() as u32;
            out.points.extend_from_slice(&self.group);
            out.manifolds.push(Manifold { normal, local_normal, first, count: self.group.len() as u32, ..leader });
        }
    }

    /// Drops the points of a composite pair that another triangle of the
    /// pair already has: a point of B within [`DUPLICATE_DISTANCE`] of one
    /// on another triangle whose normal is within [`DUPLICATE_ANGLE`], and
    /// at least as deep (the earlier one on a tie). Neighbouring triangles
    /// each report the corner of a box lying across their common edge, and
    /// the points along it: of the points of 200 boxes in a mesh bowl, more
    /// than half were such repeats, constraining the same point twice along
    /// almost the same direction. Manifolds left without points go too.
    fn drop_duplicates(&mut self, b: &Body, first_manifold: usize, first_point: usize, out: &mut ContactSet) {
        let manifolds = &out.manifolds[first_manifold..];
        if manifolds.len() < 2 {
            return;
        }
        let points = &out.points[first_point..];
        self.owner.clear();
        for (k, m) in manifolds.iter().enumerate() {
            self.owner.extend(std::iter::repeat_n(k as u32, m.count as usize));
        }
        let tol2 = (DUPLICATE_DISTANCE * b.collider.bounding_radius).powi(2);
        // The deeper point stays, and of two as deep the one farther out
        // on B (by [`TIE`] of their distance from B's centre): of a box
        // lying flat on a heightfield, its corner, not a point 4.5 mm in
        // along its edge where a triangle's edge crosses it. (One score, so
        // no three points can each drop the next: a tolerance on the
        // depths dropped every point of a wheel over an edge.)
        let score = |p: &ManifoldPoint| p.separation - TIE * p.local_b.length();
        let cos = DUPLICATE_ANGLE.cos();
        // The points in order of their x in B's frame: a point's repeats lie
        // within the tolerance of it along x, so each point looks only at a
        // window of that order, not at every other point (a box on a
        // heightfield has some forty points on up to ten triangles; the
        // search over all pairs was 8% of the terrain scene's step).
        // Sorted as integers: x's bits in `f32::total_cmp`'s order, then the
        // index (twice as fast as comparing through the points).
        self.order.clear();
        self.order.extend(points.iter().enumerate().map(|(i, p)| {
            let bits = p.local_b.x.to_bits() as i32;
            let ordered = (bits ^ ((((bits >> 31) as u32) >> 1) as i32)) as u32 ^ 0x8000_0000;
            (u64::from(ordered) << 32) | i as u64
        }));
        self.order.sort_unstable();
        self.keep.clear();
        self.keep.resize(points.len(), true);
        let (owner, order) = (&self.owner, &self.order);
        for (r, &i) in order.iter().enumerate() {
            let (i, p) = (i as u32 as usize, &points[i as u32 as usize]);
            let mi = &manifolds[owner[i] as usize];
            // Whether `j` repeats `i` and scores better (or as well and
            // comes earlier); `None` once `j` is
            // farther along x than the tolerance (as is every point after
            // it): then `d² ≥ dx² > tol²`, in floating point too.
            let repeats = |j: u64| {
                let (j, q) = (j as u32 as usize, &points[j as u32 as usize]);
                let dx = q.local_b.x - p.local_b.x;
                if dx * dx > tol2 {
                    return None;
                }
                Some(
                    owner[j] != owner[i]
                        && q.local_b.distance_squared(p.local_b) <= tol2
                        && mi.local_normal.dot(manifolds[owner[j] as usize].local_normal) >= cos
                        && (score(q) < score(p) || (score(q) == score(p) && j < i)),
                )
            };
            let after = order[r + 1..].iter().map_while(|&j| repeats(j)).any(|d| d);
            self.keep[i] = !(after || order[..r].iter().rev().map_while(|&j| repeats(j)).any(|d| d));
        }
        if self.keep.iter().all(|&k| k) {
            return;
        }
        // Compact the pair's points and manifolds in place, in order.
        let mut write = first_point;
        let mut kept_manifolds = first_manifold;
        for k in first_manifold..out.manifolds.len() {
            let m = out.manifolds[k];
            let start = write;
            for i in m.first as usize..(m.first + m.count) as usize {
                if self.keep[i - first_point] {
                    out.points[write] = out.points[i];
                    write += 1;
                }
            }
            if write > start {
                out.manifolds[kept_manifolds] = Manifold { first: start as u32, count: (write - start) as u32, ..m };
                kept_manifolds += 1;
            }
        }
        out.points.truncate(write);
        out.manifolds.truncate(kept_manifolds);
    }

    /// Appends the contact points of one pair; returns the normal.
    fn collide_pair(&mut self, a: &Body, b: &Body, reach: f32, points: &mut Vec<ManifoldPoint>) -> Option<Vec3> {
        let inv_rot_a = a.rotation.inverse();
        let inv_rot_b = b.rotation.inverse();
        let push = |points: &mut Vec<ManifoldPoint>, c: ContactData| {
            // The seed's P lies on A's surface; B's deepest point is `p`
            // back along N from it.
            points.push(ManifoldPoint {
                point_a: c.point,
                point_b: c.point - c.normal * c.depth,
                separation: -c.depth,
                key: 0,
                local_a: inv_rot_a * (c.point - a.center),
                local_b: inv_rot_b * (c.point - c.normal * c.depth - b.center),
                normal_impulse: 0.0,
                tangent_impulse: Vec3::ZERO,
                step_impulse: 0.0,
            });
            Some(c.normal)
        };
        match (&a.shape, &b.shape) {
            (Shape::Sphere { radius: ra }, Shape::Sphere { radius: rb }) => {
                let fallback = fallback_normal(a.slot, b.slot);
                let c = sphere_sphere_or(a.center, *ra, b.center, *rb, reach, fallback)?;
                push(points, c)
            }
            (Shape::Plane { normal }, Shape::Sphere { radius }) => {
                let n = a.rotation * *normal;
                let c = sphere_plane(b.center, *radius, n, n.dot(a.center), reach)?;
                push(points, c)
            }
            _ => {
                let pose_a = Pose::from_parts(a.position(), a.rotation);
                let pose_b = Pose::from_parts(b.position(), b.rotation);
                let pos12 = pose_a.inv_mul(&pose_b);
                let m = &mut self.scratch;
                m.clear();
                m.local_n1 = Vec3::ZERO;
                m.local_n2 = Vec3::ZERO;
                DefaultQueryDispatcher
                    .contact_manifold_convex_convex(
                        &pos12,
                        a.collider.shape.as_ref(),
                        b.collider.shape.as_ref(),
                        None,
                        None,
                        reach,
                        m,
                    )
                    .ok()?;
                let normal = (a.rotation * m.local_n1).normalize_or_zero();
                // As for a triangle (see `collide_composite`): the corners
                // of a clipped face farther than the bodies can close this
                // step only cost solver time.
                m.points.retain(|p| p.dist <= reach);
                if m.points.is_empty() || normal == Vec3::ZERO {
                    return None;
                }
                push_parry_points(a, b, &pose_a, &pose_b, m, points);
                Some(normal)
            }
        }
    }
}

/// The convex shape of a composite pair, as parry's manifold functions for
/// it against a triangle take it.
#[derive(Copy, Clone)]
enum PairShape<'a> {
    /// parry's `contact_manifold_convex_ball`.
    Ball(&'a Ball),
    /// parry's `contact_manifold_cuboid_triangle`.
    Cuboid(&'a Cuboid),
    /// Whatever parry's dispatcher picks.
    Other(&'a dyn parry3d::shape::Shape),
}

/// A cheap test of whether a triangle is out of a convex shape's reach,
/// set up once per pair in the triangles' frame: an axis that separates
/// them by more than the reach means parry would find no point within it.
/// The axes are the triangle's normal (against the shape's bounding
/// sphere, then its support point), a cuboid's three face normals (parry's
/// own first SAT axes for a cuboid) and the line from the triangle's
/// nearest point to the shape's origin (against the bounding sphere).
/// A ball gets the first only: parry's ball test starts with the nearest
/// point. Edge–edge axes and the normal cones are left to parry.
struct ReachTest<'a> {
    /// The shape's origin, in the triangles' frame.
    center: Vec3,
    /// A radius bounding the shape around its origin.
    radius: f32,
    /// How far apart points are still made.
    reach: f32,
    kind: ReachShape<'a>,
}

/// What [`ReachTest`] knows of the shape beyond its bounding sphere.
enum ReachShape<'a> {
    /// A ball: its bounding sphere is the shape.
    Ball,
    /// A cuboid's axes (in the triangles' frame) and half extents.
    Cuboid([Vec3; 3], Vec3),
    /// Any other shape, by its support function at its pose (if convex).
    Other(Option<&'a dyn parry3d::shape::SupportMap>, &'a Pose),
}

impl<'a> ReachTest<'a> {
    fn new(shape: &'a dyn parry3d::shape::Shape, radius: f32, pose: &'a Pose, reach: f32) -> Self {
        let kind = if shape.as_ball().is_some() {
            ReachShape::Ball
        } else if let Some(cuboid) = shape.as_cuboid() {
            ReachShape::Cuboid([Vec3::X, Vec3::Y, Vec3::Z].map(|u| pose.rotation * u), cuboid.half_extents)
        } else {
            ReachShape::Other(shape.as_support_map(), pose)
        };
        ReachTest { center: pose.translation, radius, reach, kind }
    }

    fn out_of_reach(&self, t: &Triangle) -> bool {
        use parry3d::query::PointQuery;
        let c = self.center;
        // The normal is left unnormalised (every test below is scaled by
        // its length, and compared squared): the square root and division
        // were a quarter of this test's time.
        let n = (t.b - t.a).cross(t.c - t.a);
        let n2 = n.length_squared();
        let d = n.dot(c - t.a).abs();
        let far = |gap: f32, limit: f32| gap > 0.0 && gap * gap > limit * limit * n2;
        if far(d, self.radius + self.reach) {
            return true;
        }
        match &self.kind {
            // parry projects the centre on the triangle anyway, before
            // anything else: doing it here too only costs.
            ReachShape::Ball => false,
            ReachShape::Cuboid(axes, h) => {
                // The cuboid's extent along the normal, on the centre's
                // side: beyond reach, all of it is.
                let extent = h.x * axes[0].dot(n).abs() + h.y * axes[1].dot(n).abs() + h.z * axes[2].dot(n).abs();
                if far(d - extent, self.reach) {
                    return true;
                }
                for (k, u) in axes.iter().enumerate() {
                    let (pa, pb, pc) = (u.dot(t.a - c), u.dot(t.b - c), u.dot(t.c - c));
                    let limit = h[k] + self.reach;
                    if pa.min(pb).min(pc) > limit || pa.max(pb).max(pc) < -limit {
                        return true;
                    }
                }
                t.distance_to_local_point(c, true) > self.radius + self.reach
            }
            ReachShape::Other(support, pose) => {
                if let (Some(support), true) = (support, n2 > 0.0) {
                    let n = n / n2.sqrt();
                    let side = if n.dot(c - t.a) >= 0.0 { 1.0 } else { -1.0 };
                    let p = support.support_point(pose, -side * n);
                    if side * n.dot(p - t.a) > self.reach {
                        return true;
                    }
                }
                t.distance_to_local_point(c, true) > self.radius + self.reach
            }
        }
    }
}

/// Appends the points of a parry manifold between `a` and `b` (at these
/// poses), keyed by their feature ids.
fn push_parry_points(a: &Body, b: &Body, pose_a: &Pose, pose_b: &Pose, m: &ContactManifold<(), ()>, points: &mut Vec<ManifoldPoint>) {
    for p in &m.points {
        points.push(ManifoldPoint {
            local_a: p.local_p1 - a.local_com,
            local_b: p.local_p2 - b.local_com,
            point_a: pose_a.transform_point(p.local_p1),
            point_b: pose_b.transform_point(p.local_p2),
            separation: p.dist,
            key: (u64::from(p.fid1.0) << 32) | u64::from(p.fid2.0),
            normal_impulse: 0.0,
            tangent_impulse: Vec3::ZERO,
            step_impulse: 0.0,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BodyDesc;

    const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);
    const DT: f32 = 1.0 / 60.0;

    /// A vector of entries drawn from `[-s, s]`.
    fn v3(r: &mut dyn FnMut(f32, f32) -> f32, s: f32) -> Vec3 {
        Vec3::new(r(-s, s), r(-s, s), r(-s, s))
    }

    /// A small xorshift generator: the same cases on every run.
    fn floats(mut seed: u64) -> impl FnMut(f32, f32) -> f32 {
        move |lo, hi| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            lo + (hi - lo) * (seed >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// `relative_sweep` against the motion itself: two boxes moving with
    /// constant velocities, accelerations (gravity, each its own scale and
    /// force) and turn rates, B's corners followed in A's frame at 64 times
    /// over the step. No corner may move farther from where it started than
    /// the bound (the largest move of any point of a box is a corner's: a
    /// rigid motion moves the points of a box by an affine map of them).
    /// The sum of the two sweeps bounds the gap the same way when neither
    /// turns, and the relative bound is far smaller for two bodies falling
    /// alike.
    #[test]
    fn relative_sweep_bounds_the_motion_of_every_corner() {
        let mut r = floats(0x9e37_79b9_7f4a_7c15);
        let (gravity, dt) = (GRAVITY, DT);
        let mut tightest = 0.0f32;
        for case in 0..500 {
            // Each term alone in some cases (each is zero in half of them),
            // so that a bound leaving one out fails.
            let body = |r: &mut dyn FnMut(f32, f32) -> f32| {
                let mut some = |s: f32| if r(0.0, 1.0) < 0.5 { 0.0 } else { s };
                let (speed, spin, scale, force) = (some(20.0), some(30.0), some(2.0), some(50.0));
                let half = Vec3::new(r(0.05, 1.0), r(0.05, 1.0), r(0.05, 1.0));
                let desc = BodyDesc::dynamic(Shape::Cuboid { half_extents: half })
                    .position(v3(r, 3.0))
                    .rotation(Quat::from_scaled_axis(v3(r, 3.0)))
                    .linear_velocity(v3(r, speed))
                    .angular_velocity(v3(r, spin))
                    .gravity_scale(r(-scale, scale));
                let mut b = Body::from_desc(&desc, 0).expect("valid body");
                b.force = v3(r, force);
                (b, half)
            };
            let (a, _) = body(&mut r);
            let (b, half) = body(&mut r);
            let (ma, mb) = (motion_of(&a, gravity, dt), motion_of(&b, gravity, dt));
            let bound = relative_sweep(&a, &ma, &b, &mb, dt);
            let accel = |x: &Body| gravity * x.gravity_scale + x.force * x.inv_mass;
            let pose = |x: &Body, t: f32| {
                let center = x.center + x.linear_velocity * t + 0.5 * accel(x) * t * t;
                (center, Quat::from_scaled_axis(x.angular_velocity * t) * x.rotation)
            };
            let corner = |k: usize| Vec3::new(if k & 1 == 0 { -half.x } else { half.x }, if k & 2 == 0 { -half.y } else { half.y }, if k & 4 == 0 { -half.z } else { half.z });
            let in_a = |t: f32, k: usize| {
                let ((ca, qa), (cb, qb)) = (pose(&a, t), pose(&b, t));
                let point = cb + qb * (b.rotation.inverse() * (b.position() - b.center) + corner(k));
                qa.inverse() * (point - ca)
            };
            let moved = (1..=64).flat_map(|i| (0..8).map(move |k| (i as f32 / 64.0 * dt, k))).map(|(t, k)| (in_a(t, k) - in_a(0.0, k)).length()).fold(0.0f32, f32::max);
            assert!(moved <= bound * (1.0 + 1e-4) + 1e-6, "case {case}: a corner moved {moved} in A's frame, bound {bound}");
            tightest = tightest.max(moved / bound);
        }
        // The bound is not loose everywhere: some case comes within half of it.
        assert!(tightest > 0.5, "largest moved/bound {tightest}");

        // Two boxes falling side by side at 5 m/s, not turning.
        let fall = |x: f32| {
            let desc = BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(x, 3.0, 0.0)).linear_velocity(Vec3::new(0.0, -5.0, 0.0));
            Body::from_desc(&desc, 0).expect("valid body")
        };
        let (a, b) = (fall(0.0), fall(1.1));
        let (sa, sb) = (sweep_of(&a, gravity, dt), sweep_of(&b, gravity, dt));
        let (ma, mb) = (motion_of(&a, gravity, dt), motion_of(&b, gravity, dt));
        assert!(sa + sb > 0.16, "the sweeps {sa} + {sb}");
        assert!(relative_sweep(&a, &ma, &b, &mb, dt) < 1e-6);
    }

    /// `sweep_of` against the motion itself for hulls whose centre of mass
    /// lies well off their origin (a block with a spike out the other
    /// side): every vertex, followed at 64 times over the step as the body
    /// moves and turns about its centre of mass, stays within the sweep of
    /// where it started.
    #[test]
    fn sweep_bounds_the_motion_of_every_vertex_of_an_off_centre_hull() {
        let mut r = floats(0x2545_f491_4f6c_dd1d);
        let (gravity, dt) = (GRAVITY, DT);
        let (mut tightest, mut short) = (0.0f32, 0);
        for case in 0..300 {
            // A block at x0..x0 + 1 with a spike out to x_tip on the other
            // side of the origin: the mass lies in the block, off the
            // origin, and the spike's tip is farther from it than from the
            // origin.
            let (x0, tip, w) = (r(0.3, 1.0), r(-5.0, -2.0), r(0.3, 0.6));
            let mut points = vec![Vec3::new(tip, 0.0, 0.0)];
            for k in 0..8 {
                let x = if k & 4 == 0 { x0 } else { x0 + 1.0 };
                points.push(Vec3::new(x, if k & 1 == 0 { -w } else { w }, if k & 2 == 0 { -w } else { w }));
            }
            let spin = if r(0.0, 1.0) < 0.2 { 0.0 } else { r(0.0, 40.0) };
            let desc = BodyDesc::dynamic(Shape::ConvexHull { points: points.clone() })
                .position(v3(&mut r, 3.0))
                .rotation(Quat::from_scaled_axis(v3(&mut r, 3.0)))
                .linear_velocity(v3(&mut r, 2.0))
                .angular_velocity(v3(&mut r, 1.0).normalize_or(Vec3::X) * spin);
            let b = Body::from_desc(&desc, 0).expect("valid hull");
            let sweep = sweep_of(&b, gravity, dt);
            let at = |t: f32, p: Vec3| {
                let center = b.center + b.linear_velocity * t + 0.5 * gravity * t * t;
                center + Quat::from_scaled_axis(b.angular_velocity * t) * (b.rotation * (p - b.local_com))
            };
            let moved = (1..=64)
                .flat_map(|i| points.iter().map(move |&p| (i as f32 / 64.0 * dt, p)))
                .map(|(t, p)| (at(t, p) - at(0.0, p)).length())
                .fold(0.0f32, f32::max);
            assert!(moved <= sweep * (1.0 + 1e-4) + 1e-6, "case {case}: a vertex moved {moved}, sweep {sweep}");
            tightest = tightest.max(moved / sweep);
            // The turn taken about the bounding radius alone, as before.
            let speed = b.linear_velocity.length() + gravity.length() * dt;
            short += usize::from(moved > (speed + spin * b.collider.bounding_radius) * dt);
        }
        assert!(tightest > 0.5, "largest moved/sweep {tightest}");
        // The cases are ones the offset matters in: the radius alone falls
        // short of the motion in many of them.
        assert!(short > 30, "{short} of 300 cases beyond the radius alone");
    }
}
