//! Generational handles: an index into a slot table plus the generation the
//! slot had when the handle was made, so a handle of a removed object is
//! detected instead of silently naming whatever reuses its slot. Each handle
//! also carries its world's identity, so a handle of another world is refused
//! instead of naming one of this world's bodies.

use std::fmt;
use std::hash::BuildHasher;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::OnceLock;

/// A fresh world identity: a process-wide counter that starts at a random
/// value, so identities are unique among the worlds of one process (until
/// 2³² of them were made) and unlikely to match a restored snapshot's from
/// another process.
pub(crate) fn fresh_world_id() -> u32 {
    static NEXT: OnceLock<AtomicU32> = OnceLock::new();
    let next = NEXT.get_or_init(|| AtomicU32::new(std::collections::hash_map::RandomState::new().hash_one(0u8) as u32));
    next.fetch_add(1, Ordering::Relaxed)
}

macro_rules! handle_type {
    ($(#[$doc:meta])* $name:ident, $tag:literal) => {
        $(#[$doc])*
        #[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name {
            pub(crate) index: u32,
            pub(crate) generation: u32,
            pub(crate) world: u32,
        }

        impl $name {
            /// The slot index. Slots are reused after removal; the pair
            /// (index, generation) is unique over a world's lifetime.
            pub fn index(self) -> u32 {
                self.index
            }

            /// The generation of the slot when this handle was made.
            pub fn generation(self) -> u32 {
                self.generation
            }

            /// The identity of the world that made this handle. Copies of a
            /// world ([`Clone`], [`World::restore`](crate::World::restore) of
            /// its snapshot) keep it, since they hold the same objects.
            pub fn world(self) -> u32 {
                self.world
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($tag, "({}v{} of world {:08x})"), self.index, self.generation, self.world)
            }
        }
    };
}

handle_type!(
    /// Names a body of a [`World`](crate::World).
    BodyHandle,
    "Body"
);
handle_type!(
    /// Names a joint of a [`World`](crate::World).
    JointHandle,
    "Joint"
);

/// A slot table mapping handles to dense positions in a `Vec`.
///
/// Objects live densely, in insertion order, in the owner's arrays (the solver
/// walks them linearly); the table only translates handles to those positions.
/// A removed object's slot is freed at once, while its dense entry may stay
/// until the owner compacts its arrays: an entry is live exactly when its
/// slot points back at it.
#[derive(Clone, Debug, Default)]
pub(crate) struct Slots {
    /// Per slot: its generation, and its dense position when occupied.
    pub(crate) slots: Vec<Slot>,
    /// Free slot indices, reused last-in first-out.
    pub(crate) free: Vec<u32>,
}

#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct Slot {
    pub(crate) generation: u32,
    pub(crate) dense: Option<u32>,
}

impl Slots {
    /// Reserves a slot for an object stored at dense position `dense`.
    pub(crate) fn insert(&mut self, dense: u32) -> (u32, u32) {
        if let Some(index) = self.free.pop() {
            let slot = &mut self.slots[index as usize];
            slot.dense = Some(dense);
            (index, slot.generation)
        } else {
            self.slots.push(Slot { generation: 0, dense: Some(dense) });
            ((self.slots.len() - 1) as u32, 0)
        }
    }

    /// The dense position of a live handle.
    pub(crate) fn get(&self, index: u32, generation: u32) -> Option<usize> {
        let slot = self.slots.get(index as usize)?;
        (slot.generation == generation).then_some(slot.dense? as usize)
    }

    /// Frees a slot; its generation advances so old handles are refused.
    pub(crate) fn remove(&mut self, index: u32) {
        let slot = &mut self.slots[index as usize];
        slot.dense = None;
        slot.generation = slot.generation.wrapping_add(1);
        self.free.push(index);
    }

    /// Records that the object in slot `index` moved to dense position `dense`.
    pub(crate) fn relocate(&mut self, index: u32, dense: u32) {
        self.slots[index as usize].dense = Some(dense);
    }
}
