//! Contact and sensor events: what started or stopped touching during a
//! step. Found after the solve, by comparing each pair's touching state with
//! the step before; removals between steps end their pairs' contacts at the
//! next step.
//!
//! A contact pair *touches* in a step when one of its points overlapped when
//! the narrow phase found it, or pushed at any time in the step (any
//! substep, the collision stage or restitution): a ball that lands and
//! bounces off within one step still begins touching, and a speculative
//! point that never closes does not. A sensor pair touches while the shapes
//! overlap at the poses the step ends with.

use crate::{BodyHandle, World};

/// Whether a pair started or stopped touching.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum ContactEventKind {
    /// The two shapes started touching (or overlapping, for a sensor).
    Begin,
    /// They stopped touching, or one of them was removed.
    End,
}

/// One change of touching between two bodies, reported by
/// [`World::events`] for the step that saw it. Each pair's events alternate,
/// begin first: a pair that touches for a while gives one `Begin` when it
/// starts and one `End` when it stops.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ContactEvent {
    /// Begin or end.
    pub kind: ContactEventKind,
    /// The first body: for a sensor pair, the sensor (the lower-numbered
    /// one when both are sensors); for contacts, the body the contact normal
    /// points away from (see [`Contact::body_a`](crate::Contact::body_a)).
    pub body_a: BodyHandle,
    /// The second body.
    pub body_b: BodyHandle,
    /// Whether a sensor is involved (an overlap, not a contact).
    pub sensor: bool,
    /// For a contact that begins: the largest normal impulse one of its
    /// points applied over the step, N·s (how hard the bodies met). Zero for
    /// sensors and for `End`.
    pub impulse: f32,
}

/// An event before its handles are known: dense body indices.
#[derive(Copy, Clone, Debug)]
pub(crate) struct RawEvent {
    pub(crate) a: u32,
    pub(crate) b: u32,
    pub(crate) kind: ContactEventKind,
    pub(crate) sensor: bool,
    pub(crate) impulse: f32,
}

impl RawEvent {
    /// The order events of one step are reported in: by pair, an end before
    /// a begin.
    fn order(&self) -> (u32, u32, bool, bool) {
        (self.a.min(self.b), self.a.max(self.b), self.kind == ContactEventKind::Begin, self.sensor)
    }
}

impl World {
    /// The begin and end events of the last [`World::step`], in a fixed
    /// order (by body pair; the ends of pairs whose body was removed before
    /// the step come first). Empty before the first step and after
    /// [`World::restore`] until the next step.
    ///
    /// ```
    /// use tether::{BodyDesc, ContactEventKind, Shape, Vec3, World, WorldConfig};
    /// let mut world = World::new(WorldConfig::default())?;
    /// let floor = world.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }))?;
    /// let ball = world.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.0, 0.6, 0.0)))?;
    /// let mut begun = 0;
    /// for _ in 0..60 {
    ///     world.step(1.0 / 60.0)?;
    ///     for e in world.events() {
    ///         assert_eq!((e.kind, e.body_a, e.body_b, e.sensor), (ContactEventKind::Begin, floor, ball, false));
    ///         assert!(e.impulse > 0.0);
    ///         begun += 1;
    ///     }
    /// }
    /// assert_eq!(begun, 1, "the ball lands once and stays");
    /// # Ok::<(), tether::Error>(())
    /// ```
    pub fn events(&self) -> &[ContactEvent] {
        &self.events
    }

    /// The pairs with a sensor in them that overlap now (as of the last
    /// step's end), the sensor first, in a fixed order (by body pair).
    pub fn sensor_overlaps(&self) -> Vec<(BodyHandle, BodyHandle)> {
        self.overlaps
            .pairs
            .iter()
            .filter(|&&(a, b)| self.body_alive(a as usize) && self.body_alive(b as usize))
            .map(|&(a, b)| {
                let e = self.event(&RawEvent { a, b, kind: ContactEventKind::Begin, sensor: true, impulse: 0.0 });
                (e.body_a, e.body_b)
            })
            .collect()
    }

    /// Turns a step's raw events into reported ones, in order, after the
    /// pending ones (removals since the last step).
    pub(crate) fn report_events(&mut self, raw: &mut [RawEvent]) {
        raw.sort_unstable_by_key(RawEvent::order);
        for e in raw.iter() {
            let event = self.event(e);
            self.events.push(event);
        }
    }

    /// A raw event with handles, the sensor first for sensor pairs.
    pub(crate) fn event(&self, e: &RawEvent) -> ContactEvent {
        let (mut a, mut b) = (e.a, e.b);
        if e.sensor && !self.bodies[a as usize].sensor && self.bodies[b as usize].sensor {
            std::mem::swap(&mut a, &mut b);
        }
        ContactEvent {
            kind: e.kind,
            body_a: self.handle_of(a as usize),
            body_b: self.handle_of(b as usize),
            sensor: e.sensor,
            impulse: if e.kind == ContactEventKind::Begin && !e.sensor { e.impulse } else { 0.0 },
        }
    }

    /// The handle of the body at dense index `i` (also of a removed body
    /// whose entry waits for compaction).
    pub(crate) fn handle_of(&self, i: usize) -> BodyHandle {
        let b = &self.bodies[i];
        BodyHandle { index: b.slot, generation: b.generation, world: self.id }
    }
}
