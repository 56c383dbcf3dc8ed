//! Sleeping: islands at rest leave the step. After each step (with
//! [`WorldConfig::sleeping`](crate::WorldConfig::sleeping) on), a body whose
//! points all move slower than
//! [`sleep_speed`](crate::WorldConfig::sleep_speed) (`|v| + r|ω|`, `r` its
//! bounding radius) accumulates rest time; an island (dynamic bodies linked
//! by contact manifolds and joints; fixed and kinematic bodies do not link)
//! whose bodies have all rested for
//! [`sleep_time`](crate::WorldConfig::sleep_time) falls asleep: its
//! velocities become zero, and from then on its bodies are not integrated,
//! its contacts and joints are not solved, and its pairs are not tested by
//! the narrow phase (their manifolds are kept as they are).
//!
//! The whole island wakes when an awake body or a moving kinematic body
//! touches one of its bodies (a contact manifold appears between them), when
//! a force, impulse, velocity or pose is given to one of its bodies, when a
//! joint of its bodies is added or removed, when a body touching it is
//! removed, moved or refiltered, or on [`World::wake`]. A force keeps its
//! body awake; so does touching a moving kinematic body.
//!
//! A sleeping island is remembered as the slots of its bodies, so waking it
//! costs its size. Its membership is a function of the state (the connected
//! components of the sleeping bodies through manifolds and joints), which is
//! how [`World::restore`] rebuilds it.

use crate::body::NO_ISLAND;
use crate::collide::broad::Activity;
use crate::{BodyHandle, Error, Vec3, World};
use crate::math::{find_root, union_min};

/// The sleeping islands, by id: each the slots of its bodies.
#[derive(Clone, Debug, Default)]
pub(crate) struct Islands {
    members: Vec<Vec<u32>>,
    free: Vec<u32>,
    /// Bodies asleep.
    pub(crate) sleeping: usize,
}

impl Islands {
    fn insert(&mut self, slots: Vec<u32>) -> u32 {
        self.sleeping += slots.len();
        if let Some(id) = self.free.pop() {
            self.members[id as usize] = slots;
            id
        } else {
            self.members.push(slots);
            (self.members.len() - 1) as u32
        }
    }

    fn take(&mut self, id: u32) -> Vec<u32> {
        let slots = std::mem::take(&mut self.members[id as usize]);
        self.sleeping -= slots.len();
        self.free.push(id);
        slots
    }
}


impl World {
    /// Whether the body is asleep (always false for fixed and kinematic
    /// bodies).
    pub fn is_sleeping(&self, handle: BodyHandle) -> Result<bool, Error> {
        Ok(self.bodies[self.dense(handle)?].asleep)
    }

    /// Wakes the body's island (nothing for an awake, fixed or kinematic
    /// body). Its bodies keep their (zero) velocities and start counting
    /// rest time again.
    pub fn wake(&mut self, handle: BodyHandle) -> Result<(), Error> {
        let i = self.dense(handle)?;
        self.wake_dense(i);
        Ok(())
    }

    /// Puts the body's island to sleep now, whatever its speed: every
    /// dynamic body linked to it by contacts and joints stops (velocities
    /// zeroed) and sleeps until something wakes it (see the module docs).
    /// Refused for fixed and kinematic bodies. Works with automatic sleeping
    /// off too.
    pub fn sleep(&mut self, handle: BodyHandle) -> Result<(), Error> {
        let i = self.dense(handle)?;
        if !self.bodies[i].is_dynamic() {
            return Err(Error::invalid("body", "only a dynamic body can sleep"));
        }
        let component = self.component_of(i);
        self.put_to_sleep(&component);
        Ok(())
    }

    /// Bodies asleep now.
    pub fn sleeping_body_count(&self) -> usize {
        self.islands.sleeping
    }

    /// Wakes the island of the body at dense index `i`, if it sleeps.
    pub(crate) fn wake_dense(&mut self, i: usize) {
        // Nothing sleeps: do not even read the body (removing 10,000 bodies
        // one by one paid a cache miss each for it).
        if self.islands.sleeping == 0 {
            return;
        }
        let b = &self.bodies[i];
        if !b.asleep {
            return;
        }
        let slots = self.islands.take(b.island);
        for slot in slots {
            let dense = self.body_slots.slots[slot as usize].dense.expect("sleeping islands hold live bodies") as usize;
            let b = &mut self.bodies[dense];
            b.asleep = false;
            b.island = NO_ISLAND;
            b.sleep_time = 0.0;
        }
        // The solver's joint forest is built from the awake joints.
        self.topology += 1;
        self.stats_woken += 1;
    }

    /// Wakes the islands of every body touching the body at dense index `i`
    /// (its contact manifolds) or jointed to it: for changes to a body that
    /// does not sleep itself (a fixed body moved or removed, a filter
    /// changed). O(contacts) when something sleeps, nothing otherwise.
    pub(crate) fn wake_touching(&mut self, i: usize) {
        if self.islands.sleeping == 0 {
            return;
        }
        let i = i as u32;
        let mut partners: Vec<u32> = Vec::new();
        for m in &self.contacts.manifolds {
            if m.a == i {
                partners.push(m.b);
            } else if m.b == i {
                partners.push(m.a);
            }
        }
        let slot = self.bodies[i as usize].slot;
        if let Some(joints) = self.body_joints.get(&slot) {
            for &j in joints {
                if let Some(jd) = self.joint_slots.get(j.index, j.generation) {
                    let joint = &self.joints[jd];
                    for h in joint.body_a.into_iter().chain([joint.body_b]) {
                        if let Some(d) = self.body_slots.get(h.index, h.generation) {
                            partners.push(d as u32);
                        }
                    }
                }
            }
        }
        for p in partners {
            self.wake_dense(p as usize);
        }
    }

    /// Wakes everything.
    pub(crate) fn wake_all(&mut self) {
        for i in 0..self.bodies.len() {
            if self.bodies[i].asleep {
                self.wake_dense(i);
            }
        }
    }

    /// The dense indices of the dynamic bodies linked to `start` by contact
    /// manifolds and joints (sleeping or not), in dense order.
    fn component_of(&self, start: usize) -> Vec<usize> {
        let n = self.bodies.len();
        let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); n];
        // Live dynamic bodies only: a removed body's entry (and its
        // manifolds) waits for compaction.
        let dynamic = |i: u32| self.bodies[i as usize].is_dynamic() && self.body_alive(i as usize);
        for m in &self.contacts.manifolds {
            if dynamic(m.a) && dynamic(m.b) {
                adjacency[m.a as usize].push(m.b);
                adjacency[m.b as usize].push(m.a);
            }
        }
        for j in &self.joints {
            let (Some(a), Some(b)) = (j.body_a.and_then(|h| self.body_slots.get(h.index, h.generation)), self.body_slots.get(j.body_b.index, j.body_b.generation)) else {
                continue;
            };
            if dynamic(a as u32) && dynamic(b as u32) {
                adjacency[a].push(b as u32);
                adjacency[b].push(a as u32);
            }
        }
        let mut seen = vec![false; n];
        let mut stack = vec![start as u32];
        seen[start] = true;
        let mut out = Vec::new();
        while let Some(i) = stack.pop() {
            out.push(i as usize);
            for &k in &adjacency[i as usize] {
                if !seen[k as usize] {
                    seen[k as usize] = true;
                    stack.push(k);
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Puts the dynamic bodies at these dense indices to sleep as one
    /// island, absorbing whole any island one of them already sleeps in.
    pub(crate) fn put_to_sleep(&mut self, component: &[usize]) {
        let mut members: Vec<usize> = component.to_vec();
        let mut absorbed: Vec<u32> = component.iter().filter(|&&i| self.bodies[i].asleep).map(|&i| self.bodies[i].island).collect();
        absorbed.sort_unstable();
        absorbed.dedup();
        for id in absorbed {
            for slot in self.islands.take(id) {
                if let Some(d) = self.body_slots.slots[slot as usize].dense {
                    members.push(d as usize);
                }
            }
        }
        members.sort_unstable();
        members.dedup();
        let mut slots = Vec::with_capacity(members.len());
        for &i in &members {
            let b = &mut self.bodies[i];
            b.asleep = true;
            b.linear_velocity = Vec3::ZERO;
            b.angular_velocity = Vec3::ZERO;
            slots.push(b.slot);
        }
        let id = self.islands.insert(slots);
        for &i in &members {
            self.bodies[i].island = id;
        }
        self.topology += 1;
    }

    /// After a step: rest timers, then the islands that have rested long
    /// enough fall asleep. `activity` is each body's activity at the step's
    /// start (a moving kinematic body keeps what it touches awake). Returns
    /// how many islands fell asleep.
    pub(crate) fn update_sleep(&mut self, dt: f32, activity: &[Activity]) -> usize {
        let speed = self.config.sleep_speed;
        let mut candidates = 0usize;
        for b in &mut self.bodies {
            if !b.is_awake_dynamic() {
                continue;
            }
            let pushed = b.force != Vec3::ZERO || b.torque != Vec3::ZERO;
            if pushed || b.point_speed_bound() > speed {
                b.sleep_time = 0.0;
            } else {
                b.sleep_time += dt;
                if b.sleep_time >= self.config.sleep_time {
                    candidates += 1;
                }
            }
        }
        // Touching a moving kinematic body, or jointed to one, keeps a body
        // awake.
        for m in &self.contacts.manifolds {
            for (x, y) in [(m.a, m.b), (m.b, m.a)] {
                if activity.get(y as usize) == Some(&Activity::Kinematic) && self.bodies[x as usize].is_awake_dynamic() {
                    self.bodies[x as usize].sleep_time = 0.0;
                }
            }
        }
        let n = self.bodies.len();
        for j in &self.joints {
            let dense: Vec<usize> = j
                .body_a
                .into_iter()
                .chain([j.body_b])
                .filter_map(|h| self.body_slots.get(h.index, h.generation))
                .collect();
            if dense.iter().any(|&d| d < activity.len() && activity[d] == Activity::Kinematic) {
                for &d in &dense {
                    if self.bodies[d].is_awake_dynamic() {
                        self.bodies[d].sleep_time = 0.0;
                    }
                }
            }
        }
        if candidates == 0 {
            return 0;
        }
        // Islands of the awake dynamic bodies.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let awake = |w: &World, i: u32| w.bodies[i as usize].is_awake_dynamic();
        for m in &self.contacts.manifolds {
            if awake(self, m.a) && awake(self, m.b) {
                union_min(&mut parent, m.a, m.b);
            }
        }
        for j in &self.joints {
            let a = j.body_a.and_then(|h| self.body_slots.get(h.index, h.generation));
            let b = self.body_slots.get(j.body_b.index, j.body_b.generation);
            if let (Some(a), Some(b)) = (a, b) {
                if awake(self, a as u32) && awake(self, b as u32) {
                    union_min(&mut parent, a as u32, b as u32);
                }
            }
        }
        // An island sleeps when its least rested body has rested enough.
        let mut rest = vec![f32::INFINITY; n];
        for i in 0..n {
            if self.bodies[i].is_awake_dynamic() {
                let r = find_root(&mut parent, i as u32) as usize;
                rest[r] = rest[r].min(self.bodies[i].sleep_time);
            }
        }
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut island_of = vec![u32::MAX; n];
        for i in 0..n {
            if !self.bodies[i].is_awake_dynamic() {
                continue;
            }
            let r = find_root(&mut parent, i as u32) as usize;
            if rest[r] < self.config.sleep_time {
                continue;
            }
            if island_of[r] == u32::MAX {
                island_of[r] = members.len() as u32;
                members.push(Vec::new());
            }
            members[island_of[r] as usize].push(i);
        }
        for island in &members {
            self.put_to_sleep(island);
        }
        members.len()
    }

    /// Rebuilds the sleeping islands from the bodies' sleep flags (after a
    /// restore): the connected components of the sleeping bodies through
    /// manifolds and joints, in dense order.
    pub(crate) fn rebuild_islands(&mut self) {
        self.islands = Islands::default();
        let n = self.bodies.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let asleep = |w: &World, i: usize| w.bodies[i].asleep;
        for m in &self.contacts.manifolds {
            if asleep(self, m.a as usize) && asleep(self, m.b as usize) {
                union_min(&mut parent, m.a, m.b);
            }
        }
        for j in &self.joints {
            let a = j.body_a.and_then(|h| self.body_slots.get(h.index, h.generation));
            let b = self.body_slots.get(j.body_b.index, j.body_b.generation);
            if let (Some(a), Some(b)) = (a, b) {
                if asleep(self, a) && asleep(self, b) {
                    union_min(&mut parent, a as u32, b as u32);
                }
            }
        }
        let mut island_of = vec![u32::MAX; n];
        let mut groups: Vec<Vec<u32>> = Vec::new();
        for i in 0..n {
            if !self.bodies[i].asleep {
                continue;
            }
            let r = find_root(&mut parent, i as u32) as usize;
            if island_of[r] == u32::MAX {
                island_of[r] = groups.len() as u32;
                groups.push(Vec::new());
            }
            groups[island_of[r] as usize].push(self.bodies[i].slot);
        }
        for (i, b) in self.bodies.iter_mut().enumerate() {
            if b.asleep {
                let r = find_root(&mut parent, i as u32) as usize;
                b.island = island_of[r];
            }
        }
        for g in groups {
            self.islands.insert(g);
        }
    }
}
