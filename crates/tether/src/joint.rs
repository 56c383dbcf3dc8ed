//! Joint descriptions and the joints a world stores. The constraint math
//! lives in `solve::joint`.

use crate::math::limits::{MAX_COORDINATE, MAX_SPEED};
use crate::math::{coordinate, positive_at_most};
use crate::{BodyHandle, Error, Vec3};

/// How stiff a joint is.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub enum Softness {
    /// As stiff as the solver can make it: position error is removed at the
    /// world's [`joint_hertz`](crate::WorldConfig::joint_hertz).
    #[default]
    Rigid,
    /// A damped spring toward the rest length.
    Spring {
        /// Natural frequency, Hz (> 0).
        hertz: f32,
        /// Damping ratio: 1 is critical damping (>= 0).
        damping_ratio: f32,
    },
}

/// Keeps two anchor points at a fixed distance: the seed's distance
/// constraint `C = |x₂ − x₁| − L`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DistanceJointDesc {
    /// The first body, or `None` to anchor to a fixed point of the world.
    pub body_a: Option<BodyHandle>,
    /// The second body.
    pub body_b: BodyHandle,
    /// Anchor on body A in A's frame (relative to its origin); a world point
    /// when `body_a` is `None`.
    pub local_anchor_a: Vec3,
    /// Anchor on body B in B's frame.
    pub local_anchor_b: Vec3,
    /// Rest length; `None` keeps the anchors' current distance.
    pub length: Option<f32>,
    /// Rigid, or a spring.
    pub softness: Softness,
    /// The seed's energy-adding bias: the rest length changes at this rate
    /// (m/s) and the constraint drives `dC/dt` to match, like a winch.
    /// The length stops at zero.
    pub drive_rate: f32,
    /// Whether the two bodies still collide with each other.
    pub collide_connected: bool,
}

impl DistanceJointDesc {
    /// A rigid distance joint keeping the anchors' current distance.
    #[must_use]
    pub fn new(body_a: Option<BodyHandle>, body_b: BodyHandle, local_anchor_a: Vec3, local_anchor_b: Vec3) -> Self {
        DistanceJointDesc {
            body_a,
            body_b,
            local_anchor_a,
            local_anchor_b,
            length: None,
            softness: Softness::Rigid,
            drive_rate: 0.0,
            collide_connected: false,
        }
    }

    /// Sets the rest length.
    #[must_use]
    pub fn length(mut self, length: f32) -> Self {
        self.length = Some(length);
        self
    }

    /// Makes the joint a spring.
    #[must_use]
    pub fn spring(mut self, hertz: f32, damping_ratio: f32) -> Self {
        self.softness = Softness::Spring { hertz, damping_ratio };
        self
    }

    /// Sets the drive rate (m/s).
    #[must_use]
    pub fn drive_rate(mut self, rate: f32) -> Self {
        self.drive_rate = rate;
        self
    }
}

/// Makes two anchor points coincide, leaving rotation free: a spherical
/// joint, three rows `C = x₂ − x₁ = 0`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BallJointDesc {
    /// The first body, or `None` to pin to a fixed point of the world.
    pub body_a: Option<BodyHandle>,
    /// The second body.
    pub body_b: BodyHandle,
    /// Anchor on body A in A's frame; a world point when `body_a` is `None`.
    pub local_anchor_a: Vec3,
    /// Anchor on body B in B's frame.
    pub local_anchor_b: Vec3,
    /// Whether the two bodies still collide with each other.
    pub collide_connected: bool,
}

impl BallJointDesc {
    /// A ball joint between the two anchors.
    #[must_use]
    pub fn new(body_a: Option<BodyHandle>, body_b: BodyHandle, local_anchor_a: Vec3, local_anchor_b: Vec3) -> Self {
        BallJointDesc { body_a, body_b, local_anchor_a, local_anchor_b, collide_connected: false }
    }
}

/// Any joint a world can hold.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum JointDesc {
    /// See [`DistanceJointDesc`].
    Distance(DistanceJointDesc),
    /// See [`BallJointDesc`].
    Ball(BallJointDesc),
}

impl From<DistanceJointDesc> for JointDesc {
    fn from(d: DistanceJointDesc) -> Self {
        JointDesc::Distance(d)
    }
}

impl From<BallJointDesc> for JointDesc {
    fn from(d: BallJointDesc) -> Self {
        JointDesc::Ball(d)
    }
}

impl JointDesc {
    pub(crate) fn bodies(&self) -> (Option<BodyHandle>, BodyHandle) {
        match self {
            JointDesc::Distance(d) => (d.body_a, d.body_b),
            JointDesc::Ball(d) => (d.body_a, d.body_b),
        }
    }

    pub(crate) fn collide_connected(&self) -> bool {
        match self {
            JointDesc::Distance(d) => d.collide_connected,
            JointDesc::Ball(d) => d.collide_connected,
        }
    }
}

/// What differs between joint kinds at run time.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) enum JointKind {
    Distance { length: f32, softness: Softness, drive_rate: f32, impulse: f32 },
    Ball { impulse: Vec3 },
}

/// A joint as the world stores it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct Joint {
    pub(crate) slot: u32,
    pub(crate) body_a: Option<BodyHandle>,
    pub(crate) body_b: BodyHandle,
    pub(crate) local_anchor_a: Vec3,
    pub(crate) local_anchor_b: Vec3,
    pub(crate) collide_connected: bool,
    pub(crate) kind: JointKind,
}

impl Joint {
    /// Validates a description. `world_anchors` gives the two anchors in
    /// world coordinates (for the default length).
    pub(crate) fn from_desc(desc: &JointDesc, slot: u32, world_anchors: (Vec3, Vec3)) -> Result<Joint, Error> {
        let (body_a, body_b) = desc.bodies();
        if body_a == Some(body_b) {
            return Err(Error::invalid("body_b", "a joint needs two different bodies"));
        }
        let (la, lb) = match desc {
            JointDesc::Distance(d) => (d.local_anchor_a, d.local_anchor_b),
            JointDesc::Ball(d) => (d.local_anchor_a, d.local_anchor_b),
        };
        coordinate("local_anchor_a", la)?;
        coordinate("local_anchor_b", lb)?;
        let kind = match desc {
            JointDesc::Distance(d) => {
                let length = match d.length {
                    Some(l) => positive_at_most("length", l, MAX_COORDINATE)?,
                    None => {
                        let l = (world_anchors.1 - world_anchors.0).length();
                        if l <= 1e-6 || !l.is_finite() {
                            return Err(Error::invalid(
                                "length",
                                "the anchors coincide, so the current distance is 0 and the constraint has no \
                                 direction; give a positive length (or use a ball joint)",
                            ));
                        }
                        l
                    }
                };
                if let Softness::Spring { hertz, damping_ratio } = d.softness {
                    positive_at_most("hertz", hertz, 1e6)?;
                    if !(damping_ratio.is_finite() && damping_ratio >= 0.0) {
                        return Err(Error::invalid("damping_ratio", format!("must be finite and >= 0, got {damping_ratio}")));
                    }
                }
                if !(d.drive_rate.is_finite() && d.drive_rate.abs() <= MAX_SPEED) {
                    return Err(Error::invalid("drive_rate", format!("must be finite and within ±{MAX_SPEED:e} m/s")));
                }
                let drive_rate = d.drive_rate;
                JointKind::Distance { length, softness: d.softness, drive_rate, impulse: 0.0 }
            }
            JointDesc::Ball(_) => JointKind::Ball { impulse: Vec3::ZERO },
        };
        Ok(Joint {
            slot,
            body_a,
            body_b,
            local_anchor_a: la,
            local_anchor_b: lb,
            collide_connected: desc.collide_connected(),
            kind,
        })
    }
}
