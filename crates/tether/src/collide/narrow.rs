//! Narrow phase: turns each broad-phase pair into a contact manifold (one
//! normal, one or more points), and carries the previous step's impulses over
//! to the points that persist, keyed by the features that touch.

use super::{sphere_plane, sphere_sphere_or, ContactData};
use crate::body::Body;
use crate::{Quat, Shape, Vec3};
use parry3d::math::Pose;
use parry3d::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};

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

/// All contact points between two bodies, sharing one normal.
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
    /// Whether the shapes touched during the last step: a point overlapped
    /// when it was found, or pushed at some time in the step.
    pub(crate) touching: bool,
    /// Whether they touched in the step before (for begin and end events).
    pub(crate) was_touching: bool,
}

impl Manifold {
    /// The pair key the contact set is sorted by.
    #[inline]
    pub(crate) fn key(&self) -> (u32, u32) {
        (self.a.min(self.b), self.a.max(self.b))
    }
}

/// The manifolds of one step, sorted by body pair; it doubles as the
/// warm-starting cache for the next.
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

    /// Whether a manifold's shapes touched in the step just solved: a point
    /// overlapped when found, or took an impulse.
    pub(crate) fn touched(&self, m: &Manifold) -> bool {
        self.points_of(m).iter().any(|p| p.separation <= 0.0 || p.step_impulse > 0.0)
    }

    /// The largest step impulse of a manifold's points, N·s.
    pub(crate) fn largest_impulse(&self, m: &Manifold) -> f32 {
        self.points_of(m).iter().fold(0.0f32, |a, p| a.max(p.step_impulse))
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
fn warm_start(old: &[ManifoldPoint], new: &mut [ManifoldPoint], tolerance: f32) {
    let mut taken = [false; 16];
    let mut found = [false; 16];
    for (k, p) in new.iter_mut().enumerate().take(16) {
        if let Some(i) = old.iter().take(16).position(|q| q.key == p.key) {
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
        for (i, q) in old.iter().enumerate().take(16) {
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

/// How far (relative to the smaller body's size) and by what angle (rad)
/// two bodies may move relative to each other and keep their manifold. At
/// 0.002 a 20-box tower jittered at 0.17 m/s; at 0.0005 resting piles keep
/// their metrics and the pyramid's narrow phase takes 0.26 ms instead of 0.70.
const REUSE_DISTANCE: f32 = 0.0005;
const REUSE_ANGLE: f32 = 0.0005;

/// Whether a pair goes to parry (the seed's analytic pairs are cheaper to
/// recompute than to reuse).
fn uses_parry(a: &Body, b: &Body) -> bool {
    !matches!(
        (&a.shape, &b.shape),
        (Shape::Sphere { .. }, Shape::Sphere { .. }) | (Shape::Plane { .. }, Shape::Sphere { .. })
    )
}

/// Where an unpaired manifold is needed: no points, touching nothing.
const NO_MANIFOLD: Manifold = Manifold {
    a: u32::MAX,
    b: u32::MAX,
    normal: Vec3::ZERO,
    local_normal: Vec3::ZERO,
    rel_position: Vec3::ZERO,
    rel_rotation: Quat::IDENTITY,
    first: 0,
    count: 0,
    touching: false,
    was_touching: false,
};

/// How far apart two bodies may be and still get contact points: the
/// margin plus how far each may travel this step.
fn reach(margin: f32, prediction: &[f32], a: u32, b: u32) -> f32 {
    margin + prediction[a as usize] + prediction[b as usize]
}

/// Reusable state of the narrow phase.
#[derive(Default, Clone)]
pub(crate) struct NarrowPhase {
    scratch: ContactManifold<(), ()>,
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
    /// impulses of persisting points from `previous`. `prediction[i]` is how
    /// far body `i` may travel this step; pairs farther apart than the sum
    /// plus `margin` get no points.
    ///
    /// Old manifolds the broad phase did not pair again are kept unchanged
    /// where `carry` says so (bodies that did not move: a sleeping pile),
    /// and otherwise dropped; the dropped ones that touched, and the old
    /// ones whose pair no longer has points, go to `ended` (as old dense
    /// pairs) for the end events. `out` stays sorted by pair.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn collide(
        &mut self,
        bodies: &[Body],
        pairs: &[(u32, u32)],
        prediction: &[f32],
        margin: f32,
        previous: &ContactSet,
        carry: impl Fn(&Manifold) -> bool,
        out: &mut ContactSet,
        ended: &mut Vec<(u32, u32)>,
    ) {
        out.manifolds.clear();
        out.points.clear();
        let mut cursor = 0;
        // An old manifold no pair continues: kept, or ended.
        let leave = |m: &Manifold, out: &mut ContactSet, ended: &mut Vec<(u32, u32)>| {
            if carry(m) {
                out.push_from(previous, m);
            } else if m.touching {
                ended.push((m.a, m.b));
            }
        };
        for &(i, j) in pairs {
            // A plane is always body A, so the normal is the plane's.
            let (a, b) = if bodies[j as usize].shape.is_plane() { (j, i) } else { (i, j) };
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
            // The old manifold of this pair is consumed by it: continued, or
            // ended when the pair has no points now.
            let old = previous.manifolds.get(cursor).filter(|m| m.key() == key);
            if old.is_some() {
                cursor += 1;
            }
            let same = old.filter(|m| (m.a, m.b) == (a, b));
            let has_points = self.continues(ba, bb, a, b, same.unwrap_or(&NO_MANIFOLD), reach(margin, prediction, a, b), previous, out);
            if let Some(m) = old.filter(|m| m.touching && !(has_points && same.is_some())) {
                ended.push((m.a, m.b));
            }
        }
        for m in &previous.manifolds[cursor..] {
            leave(m, out, ended);
        }
    }

    /// Computes the manifold of one pair into `out`, continuing `old` (the
    /// pair's manifold of the last step, or [`NO_MANIFOLD`]). Returns whether
    /// the pair has points.
    #[allow(clippy::too_many_arguments)]
    fn continues(
        &mut self,
        ba: &Body,
        bb: &Body,
        a: u32,
        b: u32,
        old: &Manifold,
        reach: f32,
        previous: &ContactSet,
        out: &mut ContactSet,
    ) -> bool {
        let old = Some(old).filter(|m| m.count > 0);
        let inv_rot_a = ba.rotation.inverse();
        let rel_position = inv_rot_a * (bb.center - ba.center);
        let rel_rotation = inv_rot_a * bb.rotation;
        let size = ba.collider.bounding_radius.min(bb.collider.bounding_radius);
        let first = out.points.len() as u32;
        // Shapes that barely moved relative to each other keep their
        // manifold: its points ride along with the bodies (parry's
        // manifold computation was most of the narrow phase for resting
        // piles). The tolerance is measured from when the points were
        // computed, so the error never accumulates.
        if let Some(old) = old.filter(|m| {
            uses_parry(ba, bb)
                && (m.rel_position - rel_position).length() <= REUSE_DISTANCE * size
                && m.rel_rotation.angle_between(rel_rotation) <= REUSE_ANGLE
        }) {
            let normal = ba.rotation * old.local_normal;
            for p in previous.points_of(old) {
                let point_a = ba.center + ba.rotation * p.local_a;
                let point_b = bb.center + bb.rotation * p.local_b;
                out.points.push(ManifoldPoint { point_a, point_b, separation: (point_b - point_a).dot(normal), ..*p });
            }
            out.manifolds.push(Manifold { a, b, normal, first, was_touching: old.touching, ..*old });
            return true;
        }
        let Some(normal) = self.collide_pair(ba, bb, reach, &mut out.points) else {
            out.points.truncate(first as usize);
            return false;
        };
        let count = out.points.len() as u32 - first;
        if count == 0 {
            return false;
        }
        if let Some(old) = old {
            let tolerance = MATCH_TOLERANCE * size;
            warm_start(previous.points_of(old), &mut out.points[first as usize..], tolerance);
        }
        out.manifolds.push(Manifold {
            a,
            b,
            normal,
            local_normal: inv_rot_a * normal,
            rel_position,
            rel_rotation,
            first,
            count,
            touching: false,
            was_touching: old.is_some_and(|m| m.touching),
        });
        true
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
                if m.points.is_empty() {
                    return None;
                }
                let normal = (a.rotation * m.local_n1).normalize_or_zero();
                if normal == Vec3::ZERO {
                    return None;
                }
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
                Some(normal)
            }
        }
    }
}
