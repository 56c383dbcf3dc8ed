//! Collision filters: which pairs of bodies may touch, decided before the
//! narrow phase (a filtered pair costs one bit test after the broad phase),
//! and which bodies a scene query sees.

/// The collision groups a body belongs to and the groups it collides with,
/// 32 bits each. Two bodies touch only when each one's `groups` meets the
/// other's `mask`:
///
/// ```text
/// (a.groups & b.mask) != 0  &&  (b.groups & a.mask) != 0
/// ```
///
/// so either body can refuse the pair. The default, [`CollisionFilter::ALL`],
/// belongs to every group and collides with every group. A scene query with a
/// `mask` sees a body when `body.groups & mask != 0`.
///
/// ```
/// use tether::CollisionFilter;
/// const PLAYER: u32 = 1 << 0;
/// const DEBRIS: u32 = 1 << 1;
/// let player = CollisionFilter::new(PLAYER, !DEBRIS);
/// let debris = CollisionFilter::new(DEBRIS, u32::MAX);
/// assert!(!player.interacts_with(debris), "the player's mask leaves debris out");
/// assert!(debris.interacts_with(CollisionFilter::ALL));
/// ```
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct CollisionFilter {
    /// The groups (bits) the body belongs to.
    pub groups: u32,
    /// The groups (bits) the body collides with.
    pub mask: u32,
}

impl CollisionFilter {
    /// Every group, colliding with every group: the default.
    pub const ALL: CollisionFilter = CollisionFilter { groups: u32::MAX, mask: u32::MAX };

    /// A filter from its two bit sets.
    pub const fn new(groups: u32, mask: u32) -> CollisionFilter {
        CollisionFilter { groups, mask }
    }

    /// Whether two bodies with these filters may touch: each one's groups
    /// meet the other's mask.
    #[inline]
    pub const fn interacts_with(self, other: CollisionFilter) -> bool {
        (self.groups & other.mask) != 0 && (other.groups & self.mask) != 0
    }

    /// Whether a query with this `mask` sees a body with this filter.
    #[inline]
    pub const fn seen_by(self, mask: u32) -> bool {
        (self.groups & mask) != 0
    }
}

impl Default for CollisionFilter {
    fn default() -> Self {
        CollisionFilter::ALL
    }
}
