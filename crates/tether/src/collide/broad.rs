//! Broad phase: sweep-and-prune over the bodies' swept, inflated bounding
//! boxes. Planes have no bounded box; they are tested against each body's box
//! directly. The candidate list comes out sorted, so everything downstream
//! runs in the same order every time.

use super::aabb_overlap;
use crate::Vec3;

/// A body as the broad phase sees it: a box (seed form, centre and half
/// extents), or a plane.
#[derive(Copy, Clone, Debug)]
pub(crate) enum Proxy {
    /// Axis-aligned box; `movable` is false for fixed and kinematic bodies,
    /// which need not be paired with each other.
    Box { center: Vec3, half: Vec3, movable: bool },
    /// Half-space `normal·x < offset`.
    Plane { normal: Vec3, offset: f32 },
}

/// Reusable buffers, so a step allocates nothing once warmed up.
#[derive(Default, Clone)]
pub(crate) struct BroadPhase {
    order: Vec<(f32, u32)>,
    planes: Vec<u32>,
}

impl BroadPhase {
    /// Appends every pair `(i, j)`, `i < j`, whose proxies overlap and of
    /// which at least one is movable, to `pairs`, sorted. Returns how many
    /// box pairs were tested.
    pub(crate) fn find_pairs(&mut self, proxies: &[Proxy], pairs: &mut Vec<(u32, u32)>) -> usize {
        pairs.clear();
        self.order.clear();
        self.planes.clear();
        // Sweep along the axis on which box centres spread most: it
        // separates the most boxes.
        let (mut sum, mut sum2, mut n) = (Vec3::ZERO, Vec3::ZERO, 0.0f32);
        for p in proxies {
            if let Proxy::Box { center, .. } = p {
                sum += *center;
                sum2 += *center * *center;
                n += 1.0;
            }
        }
        let axis = if n > 0.0 {
            let var = sum2 / n - (sum / n) * (sum / n);
            if var.x >= var.y && var.x >= var.z {
                0
            } else if var.y >= var.z {
                1
            } else {
                2
            }
        } else {
            0
        };
        for (i, p) in proxies.iter().enumerate() {
            match p {
                Proxy::Box { center, half, .. } => self.order.push((center[axis] - half[axis], i as u32)),
                Proxy::Plane { .. } => self.planes.push(i as u32),
            }
        }
        // Ties broken by index: a total order, hence a deterministic sweep.
        self.order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut tested = 0;
        for (k, &(_, i)) in self.order.iter().enumerate() {
            let Proxy::Box { center: ca, half: ha, movable: ma } = proxies[i as usize] else { continue };
            let max_a = ca[axis] + ha[axis];
            for &(min_b, j) in &self.order[k + 1..] {
                if min_b > max_a {
                    break;
                }
                let Proxy::Box { center: cb, half: hb, movable: mb } = proxies[j as usize] else { continue };
                if !(ma || mb) {
                    continue;
                }
                tested += 1;
                if aabb_overlap(ca, ha, cb, hb) {
                    pairs.push((i.min(j), i.max(j)));
                }
            }
        }
        for &p in &self.planes {
            let Proxy::Plane { normal, offset } = proxies[p as usize] else { continue };
            for (i, proxy) in proxies.iter().enumerate() {
                if let Proxy::Box { center, half, movable: true } = proxy {
                    tested += 1;
                    // Lowest point of the box along the normal, against the plane.
                    if normal.dot(*center) - normal.abs().dot(*half) < offset {
                        let i = i as u32;
                        pairs.push((p.min(i), p.max(i)));
                    }
                }
            }
        }
        pairs.sort_unstable();
        tested
    }
}
