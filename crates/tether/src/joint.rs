//! Joint descriptions and the joints a world stores. The constraint math
//! lives in `solve::joint`.

use crate::math::limits::{MAX_COORDINATE, MAX_SPEED};
use crate::math::{coordinate, finite, positive_at_most, unit_quat, unit_vec};
use crate::{BodyHandle, Error, Quat, Vec3};
use std::f32::consts::PI;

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
/// joint, three rows `C = x₂ − x₁ = 0`. Optionally limited, for ragdoll
/// shoulders and hips, by a swing cone and a twist range about an axis.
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
    /// The twist axis in B's frame, about which the limits are measured.
    /// `None`: from the anchor toward B's centre of mass as the bodies are
    /// when the joint is added (A's own x axis if they coincide). A's copy
    /// of the axis is the same world direction at that moment, so the joint
    /// starts with no swing and no twist.
    pub local_axis_b: Option<Vec3>,
    /// Largest angle (rad, in (0, π]) between the two bodies' axes: a cone.
    pub swing_limit: Option<f32>,
    /// Range (rad, within [−π, π], lower < upper) of B's turn about the
    /// axis relative to A, measured from the pose at which the joint was
    /// added.
    pub twist_limits: Option<(f32, f32)>,
    /// Whether the two bodies still collide with each other.
    pub collide_connected: bool,
}

impl BallJointDesc {
    /// A ball joint between the two anchors.
    #[must_use]
    pub fn new(body_a: Option<BodyHandle>, body_b: BodyHandle, local_anchor_a: Vec3, local_anchor_b: Vec3) -> Self {
        BallJointDesc {
            body_a,
            body_b,
            local_anchor_a,
            local_anchor_b,
            local_axis_b: None,
            swing_limit: None,
            twist_limits: None,
            collide_connected: false,
        }
    }

    /// Limits the swing to a cone of this half-angle (rad).
    #[must_use]
    pub fn swing_limit(mut self, half_angle: f32) -> Self {
        self.swing_limit = Some(half_angle);
        self
    }

    /// Limits the twist about the axis to `[lower, upper]` (rad).
    #[must_use]
    pub fn twist_limits(mut self, lower: f32, upper: f32) -> Self {
        self.twist_limits = Some((lower, upper));
        self
    }

    /// Sets the twist axis, in B's frame.
    #[must_use]
    pub fn axis(mut self, local_axis_b: Vec3) -> Self {
        self.local_axis_b = Some(local_axis_b);
        self
    }
}

/// A drive on the free axis of a hinge (an angle, rad) or a slider (a
/// translation, m): the force
///
/// ```text
/// f = stiffness · (target_position − x) + damping · (target_velocity − ẋ)
/// ```
///
/// integrated implicitly, so any stiffness is stable, and clamped to
/// `±max_force` (N·m for a hinge, N for a slider). An infinite damping with
/// zero stiffness is a velocity motor (the seed's bias `b = −target_velocity`
/// on the motor row); an infinite stiffness is a servo that holds the
/// target like a locked joint, within the force limit.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Motor {
    /// The position the spring pulls toward (rad or m).
    pub target_position: f32,
    /// The velocity the damper pulls toward (rad/s or m/s).
    pub target_velocity: f32,
    /// N·m/rad or N/m, `>= 0`, may be infinite.
    pub stiffness: f32,
    /// N·m·s/rad or N·s/m, `>= 0`, may be infinite.
    pub damping: f32,
    /// The largest force or torque the motor exerts, `> 0`, may be infinite.
    pub max_force: f32,
}

impl Motor {
    /// A velocity motor: drives the joint's speed to `target` (rad/s or m/s).
    #[must_use]
    pub fn velocity(target: f32) -> Self {
        Motor { target_position: 0.0, target_velocity: target, stiffness: 0.0, damping: f32::INFINITY, max_force: f32::INFINITY }
    }

    /// A servo: holds the joint at `target` (rad or m) as stiffly as a
    /// locked joint.
    #[must_use]
    pub fn position(target: f32) -> Self {
        Motor { target_position: target, target_velocity: 0.0, stiffness: f32::INFINITY, damping: 0.0, max_force: f32::INFINITY }
    }

    /// Makes the drive a spring and damper of these constants.
    #[must_use]
    pub fn spring(mut self, stiffness: f32, damping: f32) -> Self {
        self.stiffness = stiffness;
        self.damping = damping;
        self
    }

    /// Limits the force or torque.
    #[must_use]
    pub fn max_force(mut self, max_force: f32) -> Self {
        self.max_force = max_force;
        self
    }

    fn validate(&self) -> Result<(), Error> {
        finite("motor_target", self.target_position)?;
        if !(self.target_velocity.is_finite() && self.target_velocity.abs() <= MAX_SPEED) {
            return Err(Error::invalid("motor_velocity", format!("must be finite and within ±{MAX_SPEED:e}")));
        }
        for (name, v) in [("motor_stiffness", self.stiffness), ("motor_damping", self.damping)] {
            if v.is_nan() || v < 0.0 {
                return Err(Error::invalid(name, format!("must be >= 0 (or infinite), got {v}")));
            }
        }
        if self.stiffness == 0.0 && self.damping == 0.0 {
            return Err(Error::invalid("motor_damping", "a motor with no stiffness and no damping exerts nothing"));
        }
        if self.max_force.is_nan() || self.max_force <= 0.0 {
            return Err(Error::invalid("motor_max_force", format!("must be > 0 (or infinite), got {}", self.max_force)));
        }
        Ok(())
    }
}

/// A revolute joint: the anchors coincide and the two axes stay aligned
/// (five locked rows), leaving one turn about the axis, optionally limited
/// and driven.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HingeJointDesc {
    /// The first body, or `None` to hinge on the world.
    pub body_a: Option<BodyHandle>,
    /// The second body.
    pub body_b: BodyHandle,
    /// Anchor on body A in A's frame; a world point when `body_a` is `None`.
    pub local_anchor_a: Vec3,
    /// Anchor on body B in B's frame.
    pub local_anchor_b: Vec3,
    /// The axis in A's frame (world frame when `body_a` is `None`).
    pub local_axis_a: Vec3,
    /// The axis in B's frame.
    pub local_axis_b: Vec3,
    /// `(lower, upper)` angle (rad) of B relative to A about the axis,
    /// measured from the pose at which the joint was added.
    pub limits: Option<(f32, f32)>,
    /// A drive on the angle.
    pub motor: Option<Motor>,
    /// Whether the two bodies still collide with each other.
    pub collide_connected: bool,
}

impl HingeJointDesc {
    /// A hinge about the given axes (each in its body's frame).
    #[must_use]
    pub fn new(
        body_a: Option<BodyHandle>,
        body_b: BodyHandle,
        local_anchor_a: Vec3,
        local_anchor_b: Vec3,
        local_axis_a: Vec3,
        local_axis_b: Vec3,
    ) -> Self {
        HingeJointDesc {
            body_a,
            body_b,
            local_anchor_a,
            local_anchor_b,
            local_axis_a,
            local_axis_b,
            limits: None,
            motor: None,
            collide_connected: false,
        }
    }

    /// Limits the angle to `[lower, upper]` (rad).
    #[must_use]
    pub fn limits(mut self, lower: f32, upper: f32) -> Self {
        self.limits = Some((lower, upper));
        self
    }

    /// Drives the angle.
    #[must_use]
    pub fn motor(mut self, motor: Motor) -> Self {
        self.motor = Some(motor);
        self
    }
}

/// A prismatic joint: B keeps its orientation relative to A and its anchor
/// on the line through A's anchor along the axis (five locked rows),
/// leaving one translation, optionally limited and driven.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SliderJointDesc {
    /// The first body, or `None` to slide along a line of the world.
    pub body_a: Option<BodyHandle>,
    /// The second body.
    pub body_b: BodyHandle,
    /// Anchor on body A in A's frame; a world point when `body_a` is `None`.
    pub local_anchor_a: Vec3,
    /// Anchor on body B in B's frame.
    pub local_anchor_b: Vec3,
    /// The axis in A's frame (world frame when `body_a` is `None`). The
    /// translation is `axis · (x_B − x_A)` of the anchors.
    pub local_axis_a: Vec3,
    /// `(lower, upper)` translation (m).
    pub limits: Option<(f32, f32)>,
    /// A drive on the translation.
    pub motor: Option<Motor>,
    /// Whether the two bodies still collide with each other.
    pub collide_connected: bool,
}

impl SliderJointDesc {
    /// A slider along the given axis (in A's frame).
    #[must_use]
    pub fn new(body_a: Option<BodyHandle>, body_b: BodyHandle, local_anchor_a: Vec3, local_anchor_b: Vec3, local_axis_a: Vec3) -> Self {
        SliderJointDesc { body_a, body_b, local_anchor_a, local_anchor_b, local_axis_a, limits: None, motor: None, collide_connected: false }
    }

    /// Limits the translation to `[lower, upper]` (m).
    #[must_use]
    pub fn limits(mut self, lower: f32, upper: f32) -> Self {
        self.limits = Some((lower, upper));
        self
    }

    /// Drives the translation.
    #[must_use]
    pub fn motor(mut self, motor: Motor) -> Self {
        self.motor = Some(motor);
        self
    }
}

/// A weld: all six rows locked. The anchors coincide and the frames
/// `rotation_a` (in A) and `rotation_b` (in B) keep the same world
/// orientation.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FixedJointDesc {
    /// The first body, or `None` to weld to the world.
    pub body_a: Option<BodyHandle>,
    /// The second body.
    pub body_b: BodyHandle,
    /// Anchor on body A in A's frame; a world point when `body_a` is `None`.
    pub local_anchor_a: Vec3,
    /// Anchor on body B in B's frame.
    pub local_anchor_b: Vec3,
    /// The joint frame in A's frame; `None` is the identity.
    pub local_rotation_a: Option<Quat>,
    /// The joint frame in B's frame; `None` keeps the bodies' relative
    /// orientation at the moment the joint is added.
    pub local_rotation_b: Option<Quat>,
    /// Whether the two bodies still collide with each other.
    pub collide_connected: bool,
}

impl FixedJointDesc {
    /// A weld keeping the bodies' current relative orientation.
    #[must_use]
    pub fn new(body_a: Option<BodyHandle>, body_b: BodyHandle, local_anchor_a: Vec3, local_anchor_b: Vec3) -> Self {
        FixedJointDesc {
            body_a,
            body_b,
            local_anchor_a,
            local_anchor_b,
            local_rotation_a: None,
            local_rotation_b: None,
            collide_connected: false,
        }
    }
}

/// Any joint a world can hold.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum JointDesc {
    /// See [`DistanceJointDesc`].
    Distance(DistanceJointDesc),
    /// See [`BallJointDesc`].
    Ball(BallJointDesc),
    /// See [`HingeJointDesc`].
    Hinge(HingeJointDesc),
    /// See [`SliderJointDesc`].
    Slider(SliderJointDesc),
    /// See [`FixedJointDesc`].
    Fixed(FixedJointDesc),
}

macro_rules! joint_desc_from {
    ($($ty:ident => $variant:ident),*) => {$(
        impl From<$ty> for JointDesc {
            fn from(d: $ty) -> Self {
                JointDesc::$variant(d)
            }
        }
    )*};
}
joint_desc_from!(DistanceJointDesc => Distance, BallJointDesc => Ball, HingeJointDesc => Hinge, SliderJointDesc => Slider, FixedJointDesc => Fixed);

impl JointDesc {
    pub(crate) fn bodies(&self) -> (Option<BodyHandle>, BodyHandle) {
        match self {
            JointDesc::Distance(d) => (d.body_a, d.body_b),
            JointDesc::Ball(d) => (d.body_a, d.body_b),
            JointDesc::Hinge(d) => (d.body_a, d.body_b),
            JointDesc::Slider(d) => (d.body_a, d.body_b),
            JointDesc::Fixed(d) => (d.body_a, d.body_b),
        }
    }

    /// The two anchors, each in its body's frame.
    pub(crate) fn anchors(&self) -> (Vec3, Vec3) {
        match self {
            JointDesc::Distance(d) => (d.local_anchor_a, d.local_anchor_b),
            JointDesc::Ball(d) => (d.local_anchor_a, d.local_anchor_b),
            JointDesc::Hinge(d) => (d.local_anchor_a, d.local_anchor_b),
            JointDesc::Slider(d) => (d.local_anchor_a, d.local_anchor_b),
            JointDesc::Fixed(d) => (d.local_anchor_a, d.local_anchor_b),
        }
    }

    pub(crate) fn collide_connected(&self) -> bool {
        match self {
            JointDesc::Distance(d) => d.collide_connected,
            JointDesc::Ball(d) => d.collide_connected,
            JointDesc::Hinge(d) => d.collide_connected,
            JointDesc::Slider(d) => d.collide_connected,
            JointDesc::Fixed(d) => d.collide_connected,
        }
    }
}

/// What differs between joint kinds at run time.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) enum JointKind {
    Distance { length: f32, softness: Softness, drive_rate: f32 },
    /// A ball joint; limited when either limit is set.
    Ball { swing: Option<f32>, twist: Option<(f32, f32)> },
    Hinge { limits: Option<(f32, f32)>, motor: Option<Motor> },
    Slider { limits: Option<(f32, f32)>, motor: Option<Motor> },
    Fixed,
}

/// The kind of a joint a world holds.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum JointType {
    /// [`DistanceJointDesc`].
    Distance,
    /// [`BallJointDesc`].
    Ball,
    /// [`HingeJointDesc`].
    Hinge,
    /// [`SliderJointDesc`].
    Slider,
    /// [`FixedJointDesc`].
    Fixed,
}

impl JointType {
    /// The lower-case name: "distance", "ball", "hinge", "slider" or "fixed".
    pub fn name(self) -> &'static str {
        match self {
            JointType::Distance => "distance",
            JointType::Ball => "ball",
            JointType::Hinge => "hinge",
            JointType::Slider => "slider",
            JointType::Fixed => "fixed",
        }
    }
}

impl JointKind {
    /// Checks the parameters a description could have given (a restored
    /// snapshot's, say); lengths are checked where they are made.
    pub(crate) fn validate(&self) -> Result<(), Error> {
        match self {
            JointKind::Distance { softness, .. } => {
                if let Softness::Spring { hertz, damping_ratio } = *softness {
                    positive_at_most("hertz", hertz, 1e6)?;
                    if !(damping_ratio.is_finite() && damping_ratio >= 0.0) {
                        return Err(Error::invalid("damping_ratio", format!("must be finite and >= 0, got {damping_ratio}")));
                    }
                }
            }
            JointKind::Ball { swing, twist } => {
                if let Some(s) = *swing {
                    if !(s.is_finite() && s > 0.0 && s <= PI) {
                        return Err(Error::invalid("cone_limit", format!("must be in (0, π] rad, got {s}")));
                    }
                }
                twist.map(|t| angle_range("twist_limits", t)).transpose()?;
            }
            JointKind::Hinge { limits, motor } => {
                limits.map(|l| angle_range("limits", l)).transpose()?;
                motor.map(|m| m.validate()).transpose()?;
            }
            JointKind::Slider { limits, motor } => {
                limits.map(|l| translation_range("limits", l)).transpose()?;
                motor.map(|m| m.validate()).transpose()?;
            }
            JointKind::Fixed => {}
        }
        Ok(())
    }

    pub(crate) fn joint_type(&self) -> JointType {
        match self {
            JointKind::Distance { .. } => JointType::Distance,
            JointKind::Ball { .. } => JointType::Ball,
            JointKind::Hinge { .. } => JointType::Hinge,
            JointKind::Slider { .. } => JointType::Slider,
            JointKind::Fixed => JointType::Fixed,
        }
    }
}

/// The poses a new joint is added at: each body's orientation (the
/// identity for the world) and the anchors and B's centre of mass in world
/// coordinates.
#[derive(Copy, Clone, Debug)]
pub(crate) struct JointPlacement {
    pub(crate) rotation_a: Quat,
    pub(crate) rotation_b: Quat,
    pub(crate) anchor_a: Vec3,
    pub(crate) anchor_b: Vec3,
    pub(crate) center_b: Vec3,
}

/// A joint as the world stores it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct Joint {
    pub(crate) slot: u32,
    pub(crate) body_a: Option<BodyHandle>,
    pub(crate) body_b: BodyHandle,
    pub(crate) local_anchor_a: Vec3,
    pub(crate) local_anchor_b: Vec3,
    /// The joint frame in each body's frame (its x axis is the hinge,
    /// slider or twist axis); the identity for kinds with no axis.
    pub(crate) frame_a: Quat,
    pub(crate) frame_b: Quat,
    pub(crate) collide_connected: bool,
    pub(crate) kind: JointKind,
    /// The iterative solver's accumulated impulse per row (warm starting);
    /// row layout as in `solve::joint`.
    pub(crate) impulse: [f32; 6],
    /// What the joint exerted on body B over the last step: linear impulse
    /// (N·s) and the angular impulse of its rotational rows (N·m·s), world
    /// frame.
    pub(crate) step_impulse: (Vec3, Vec3),
}

/// Checks a translation range: finite, lower <= upper.
fn translation_range(argument: &'static str, (lo, hi): (f32, f32)) -> Result<(f32, f32), Error> {
    if lo.is_finite() && hi.is_finite() && lo <= hi && lo.abs().max(hi.abs()) <= MAX_COORDINATE {
        Ok((lo, hi))
    } else {
        Err(Error::invalid(argument, format!("must be finite (lower, upper) with lower <= upper, got ({lo}, {hi})")))
    }
}

/// Checks an angle range within `[−π, π]`.
fn angle_range(argument: &'static str, (lo, hi): (f32, f32)) -> Result<(f32, f32), Error> {
    if lo.is_finite() && hi.is_finite() && -PI <= lo && lo <= hi && hi <= PI {
        Ok((lo, hi))
    } else {
        Err(Error::invalid(argument, format!("must be (lower, upper) with −π <= lower <= upper <= π rad, got ({lo}, {hi})")))
    }
}

impl Joint {
    /// Validates a description, placing its frames at the bodies' current
    /// poses.
    pub(crate) fn from_desc(desc: &JointDesc, slot: u32, at: &JointPlacement) -> Result<Joint, Error> {
        let (body_a, body_b) = desc.bodies();
        if body_a == Some(body_b) {
            return Err(Error::invalid("body_b", "a joint needs two different bodies"));
        }
        let (la, lb) = desc.anchors();
        coordinate("local_anchor_a", la)?;
        coordinate("local_anchor_b", lb)?;
        // A's frame with its x axis along `axis` (A's frame), and B's frame
        // that coincides with it in the world now.
        let aligned = |axis_a: Vec3| {
            let frame_a = Quat::from_rotation_arc(Vec3::X, axis_a);
            (frame_a, (at.rotation_b.inverse() * at.rotation_a * frame_a).normalize())
        };
        let kind = match desc {
            JointDesc::Distance(d) => {
                let length = match d.length {
                    Some(l) => positive_at_most("length", l, MAX_COORDINATE)?,
                    None => {
                        let l = (at.anchor_b - at.anchor_a).length();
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
                if !(d.drive_rate.is_finite() && d.drive_rate.abs() <= MAX_SPEED) {
                    return Err(Error::invalid("drive_rate", format!("must be finite and within ±{MAX_SPEED:e} m/s")));
                }
                JointKind::Distance { length, softness: d.softness, drive_rate: d.drive_rate }
            }
            JointDesc::Ball(d) => JointKind::Ball { swing: d.swing_limit, twist: d.twist_limits },
            JointDesc::Hinge(d) => JointKind::Hinge { limits: d.limits, motor: d.motor },
            JointDesc::Slider(d) => JointKind::Slider { limits: d.limits, motor: d.motor },
            JointDesc::Fixed(_) => JointKind::Fixed,
        };
        // The checks a restored snapshot's joints get too.
        kind.validate()?;
        let (frame_a, frame_b) = match desc {
            JointDesc::Distance(_) => (Quat::IDENTITY, Quat::IDENTITY),
            JointDesc::Ball(d) if d.swing_limit.is_none() && d.twist_limits.is_none() => (Quat::IDENTITY, Quat::IDENTITY),
            JointDesc::Ball(d) => {
                let world_axis = match d.local_axis_b {
                    Some(axis) => at.rotation_b * unit_vec("axis", axis)?,
                    None => {
                        let toward = at.center_b - at.anchor_b;
                        if toward.length() > 1e-6 {
                            toward.normalize()
                        } else {
                            at.rotation_a * Vec3::X
                        }
                    }
                };
                aligned((at.rotation_a.inverse() * world_axis).normalize())
            }
            JointDesc::Hinge(d) => {
                let axis_a = unit_vec("axis_a", d.local_axis_a)?;
                let axis_b = unit_vec("axis_b", d.local_axis_b)?;
                // B's frame: x along its own axis, and the rest turned from
                // A's frame as little as aligns the axes, so the angle is 0
                // at the pose the joint is added in.
                let frame_a = Quat::from_rotation_arc(Vec3::X, axis_a);
                let world_a = at.rotation_a * frame_a;
                let align = Quat::from_rotation_arc(world_a * Vec3::X, at.rotation_b * axis_b);
                (frame_a, (at.rotation_b.inverse() * align * world_a).normalize())
            }
            JointDesc::Slider(d) => aligned(unit_vec("axis_a", d.local_axis_a)?),
            JointDesc::Fixed(d) => {
                let frame_a = d.local_rotation_a.map(|q| unit_quat("rotation_a", q)).transpose()?.unwrap_or(Quat::IDENTITY);
                let frame_b = match d.local_rotation_b {
                    Some(q) => unit_quat("rotation_b", q)?,
                    None => (at.rotation_b.inverse() * at.rotation_a * frame_a).normalize(),
                };
                (frame_a, frame_b)
            }
        };
        Ok(Joint {
            slot,
            body_a,
            body_b,
            local_anchor_a: la,
            local_anchor_b: lb,
            frame_a,
            frame_b,
            collide_connected: desc.collide_connected(),
            kind,
            impulse: [0.0; 6],
            step_impulse: (Vec3::ZERO, Vec3::ZERO),
        })
    }
}
