//! Sensor overlaps: for each broad-phase pair with a sensor in it, whether
//! the two shapes overlap at the poses the step ended with. Sensors take no
//! part in contacts; what changes here becomes the step's sensor events.

use super::{sphere_plane, sphere_sphere};
use crate::body::Body;
use crate::Shape;
use parry3d::math::Pose;
use parry3d::query::{DefaultQueryDispatcher, QueryDispatcher};

/// The overlapping pairs with a sensor in them, as dense `(min, max)`
/// pairs, sorted.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Overlaps {
    pub(crate) pairs: Vec<(u32, u32)>,
}

/// Whether the shapes of two bodies overlap (touching counts) at their
/// current poses. A pair parry has no test for counts as apart.
pub(crate) fn overlap(a: &Body, b: &Body) -> bool {
    match (&a.shape, &b.shape) {
        (Shape::Sphere { radius: ra }, Shape::Sphere { radius: rb }) => {
            sphere_sphere(a.center, *ra, b.center, *rb, 0.0).is_some_and(|c| c.depth >= 0.0)
        }
        (Shape::Plane { normal }, Shape::Sphere { radius }) => {
            let n = a.rotation * *normal;
            sphere_plane(b.center, *radius, n, n.dot(a.center), 0.0).is_some_and(|c| c.depth >= 0.0)
        }
        (Shape::Sphere { .. }, Shape::Plane { .. }) => overlap(b, a),
        _ => {
            let pose_a = Pose::from_parts(a.position(), a.rotation);
            let pose_b = Pose::from_parts(b.position(), b.rotation);
            DefaultQueryDispatcher
                .intersection_test(&pose_a.inv_mul(&pose_b), a.collider.shape.as_ref(), b.collider.shape.as_ref())
                .is_ok_and(|i| i.intersecting)
        }
    }
}

impl Overlaps {
    /// The overlaps of this step into `out` (cleared first): the `pairs`
    /// (sorted, each with a sensor) that overlap, and the old overlaps no
    /// pair tested again where `carry` keeps them (bodies that did not
    /// move). Overlaps that start go to `begun`, old ones that stop to
    /// `ended`.
    pub(crate) fn update(
        &self,
        bodies: &[Body],
        pairs: &[(u32, u32)],
        carry: impl Fn(u32, u32) -> bool,
        out: &mut Overlaps,
        begun: &mut Vec<(u32, u32)>,
        ended: &mut Vec<(u32, u32)>,
    ) {
        out.pairs.clear();
        let mut cursor = 0;
        let old = &self.pairs;
        for &(i, j) in pairs {
            let key = (i.min(j), i.max(j));
            while cursor < old.len() && old[cursor] < key {
                let (a, b) = old[cursor];
                if carry(a, b) {
                    out.pairs.push((a, b));
                } else {
                    ended.push((a, b));
                }
                cursor += 1;
            }
            let was = cursor < old.len() && old[cursor] == key;
            if was {
                cursor += 1;
            }
            let now = overlap(&bodies[key.0 as usize], &bodies[key.1 as usize]);
            if now {
                out.pairs.push(key);
            }
            match (was, now) {
                (false, true) => begun.push(key),
                (true, false) => ended.push(key),
                _ => {}
            }
        }
        for &(a, b) in &old[cursor..] {
            if carry(a, b) {
                out.pairs.push((a, b));
            } else {
                ended.push((a, b));
            }
        }
    }

    /// Renumbers after a compaction (`map[old] = new`, `u32::MAX` for a
    /// removed body); pairs with a removed body go to `dropped`, as old
    /// dense pairs.
    pub(crate) fn renumber(&mut self, map: &[u32], dropped: &mut Vec<(u32, u32)>) {
        self.pairs.retain_mut(|(a, b)| {
            let (na, nb) = (map[*a as usize], map[*b as usize]);
            if na == u32::MAX || nb == u32::MAX {
                dropped.push((*a, *b));
                return false;
            }
            // Compaction keeps order, so (min, max) stays (min, max).
            *a = na;
            *b = nb;
            true
        });
    }
}
