//! Math types (glam, at the version parry uses) and input validity checks.

pub use glam::{Mat3, Quat, Vec3};

use crate::Error;

/// The root of `i` in a union-find forest over dense indices (`parent[i] ==
/// i` at a root), halving the path on the way.
pub(crate) fn find_root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let up = parent[parent[i as usize] as usize];
        parent[i as usize] = up;
        i = up;
    }
    i
}

/// Joins the sets of `a` and `b`; the smaller root becomes the root, so the
/// result does not depend on the order of the links.
pub(crate) fn union_min(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find_root(parent, a), find_root(parent, b));
    if ra != rb {
        parent[ra.max(rb) as usize] = ra.min(rb);
    }
}

/// The largest and smallest values the world accepts. Beyond them f32
/// arithmetic in the solver and in parry's collision queries overflows or
/// loses all precision (measured: a box of half extent 1e30 made parry's EPA
/// panic; a plane 3e38 m from the origin turned the state into NaN), so they
/// are refused at the boundary with an error naming the argument.
pub mod limits {
    /// Largest coordinate of a position or anchor, metres.
    pub const MAX_COORDINATE: f32 = 1e7;
    /// Smallest size (radius, half extent, half height), metres.
    pub const MIN_SIZE: f32 = 1e-4;
    /// Largest size, metres.
    pub const MAX_SIZE: f32 = 1e5;
    /// Largest speed (linear, m/s; angular, rad/s) a body may be given.
    pub const MAX_SPEED: f32 = 1e5;
    /// Largest mass, kg.
    pub const MAX_MASS: f32 = 1e12;
    /// Largest density, kg/m³.
    pub const MAX_DENSITY: f32 = 1e9;
    /// Largest time step, seconds.
    pub const MAX_DT: f32 = 10.0;
    /// Largest gravitational acceleration, m/s².
    pub const MAX_GRAVITY: f32 = 1e4;
    /// How far a joint anchor on a dynamic or kinematic body may lie from the
    /// body's origin, in multiples of the radius of a sphere bounding the
    /// body (a capsule link's end is 1, a pendulum bob's pivot given in its
    /// own frame is 10–50). Beyond it a small rotation swings the anchor so
    /// far that the joint's correction overflows (measured: an anchor 1e7 m
    /// from a 1 m ball sent it to 2.1e5 m/s in one step).
    pub const MAX_ANCHOR_REACH: f32 = 100.0;
    /// Largest accumulated impulse, N·s, of a contact or joint (the largest
    /// mass times twice the largest speed is 2e17; this leaves room). A
    /// warm-start impulse beyond it can only come from a blow-up or a
    /// corrupt snapshot.
    pub const MAX_IMPULSE: f32 = 1e20;
    /// Largest force (N) or torque (N·m) a body may carry for a step, the
    /// sum of every force applied to it since the last step.
    pub const MAX_FORCE: f32 = 1e20;
}

use limits::*;

/// Checks a position-like vector: finite, each coordinate within
/// [`limits::MAX_COORDINATE`].
pub(crate) fn coordinate(argument: &'static str, v: Vec3) -> Result<Vec3, Error> {
    finite_vec(argument, v)?;
    if v.abs().max_element() > MAX_COORDINATE {
        return Err(Error::invalid(argument, format!("coordinates must be within ±{MAX_COORDINATE:e}, got {v}")));
    }
    Ok(v)
}

/// Checks a vector's length is at most `max`.
pub(crate) fn bounded_vec(argument: &'static str, v: Vec3, max: f32) -> Result<Vec3, Error> {
    finite_vec(argument, v)?;
    if v.length() > max {
        return Err(Error::invalid(argument, format!("must have magnitude at most {max:e}, got {v}")));
    }
    Ok(v)
}

/// Checks a size: finite and within [`limits::MIN_SIZE`, `limits::MAX_SIZE`].
pub(crate) fn size(argument: &'static str, v: f32) -> Result<f32, Error> {
    if v.is_finite() && (MIN_SIZE..=MAX_SIZE).contains(&v) {
        Ok(v)
    } else {
        Err(Error::invalid(argument, format!("must be in [{MIN_SIZE:e}, {MAX_SIZE:e}] m, got {v}")))
    }
}

/// Checks a scalar is positive and at most `max`.
pub(crate) fn positive_at_most(argument: &'static str, v: f32, max: f32) -> Result<f32, Error> {
    positive(argument, v)?;
    if v > max {
        return Err(Error::invalid(argument, format!("must be at most {max:e}, got {v}")));
    }
    Ok(v)
}

/// Checks that a scalar is finite.
pub(crate) fn finite(argument: &'static str, v: f32) -> Result<f32, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(argument, format!("must be finite, got {v}")))
    }
}

/// Checks that a scalar is finite and strictly positive.
pub(crate) fn positive(argument: &'static str, v: f32) -> Result<f32, Error> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(argument, format!("must be finite and > 0, got {v}")))
    }
}

/// Checks that a scalar is finite and not negative.
pub(crate) fn non_negative(argument: &'static str, v: f32) -> Result<f32, Error> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(argument, format!("must be finite and >= 0, got {v}")))
    }
}

/// Checks that every component of a vector is finite.
pub(crate) fn finite_vec(argument: &'static str, v: Vec3) -> Result<Vec3, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(argument, format!("must be finite, got {v}")))
    }
}

/// Checks a vector can be normalised and returns the unit vector. This is the
/// guard the seed's `Normalise()` lacks: a zero vector has no direction.
pub(crate) fn unit_vec(argument: &'static str, v: Vec3) -> Result<Vec3, Error> {
    finite_vec(argument, v)?;
    let len = v.length();
    if len > 1e-6 && len.is_finite() {
        Ok(v / len)
    } else {
        Err(Error::invalid(argument, format!("must be a non-zero direction, got {v}")))
    }
}

/// Checks a quaternion is finite and not zero, and returns it normalised.
pub(crate) fn unit_quat(argument: &'static str, q: Quat) -> Result<Quat, Error> {
    // The length in f64: components near f32::MAX overflow an f32 length.
    let len = q.to_array().iter().map(|&c| f64::from(c) * f64::from(c)).sum::<f64>().sqrt();
    if q.is_finite() && len > 1e-6 {
        let inv = 1.0 / len;
        let [x, y, z, w] = q.to_array().map(|c| (f64::from(c) * inv) as f32);
        Ok(Quat::from_xyzw(x, y, z, w))
    } else {
        Err(Error::invalid(argument, format!("must be a finite non-zero quaternion, got {q}")))
    }
}

/// `1/x`, or 0 where `x` is 0: the inverse of an infinite mass is zero.
pub(crate) fn recip_or_zero(x: f32) -> f32 {
    if x != 0.0 {
        1.0 / x
    } else {
        0.0
    }
}

/// Two unit vectors orthogonal to `n` and to each other (a right-handed
/// frame `t1, t2, n`), continuous except near one pole.
pub(crate) fn tangent_basis(n: Vec3) -> (Vec3, Vec3) {
    let t1 = n.any_orthonormal_vector();
    (t1, n.cross(t1))
}

/// The cross-product matrix `[r]`, with `[r] v = r × v`.
pub(crate) fn skew(r: Vec3) -> Mat3 {
    Mat3::from_cols(Vec3::new(0.0, r.z, -r.y), Vec3::new(-r.z, 0.0, r.x), Vec3::new(r.y, -r.x, 0.0))
}

/// `atan2(y, x)` in [−π, π], within 4e-7 rad of the exact angle: an odd
/// polynomial of degree 15 in `t`, the smaller of |x| and |y| over the
/// larger, fitted to `atan t` on [0, 1] (its own largest error there is
/// 1.5e-7 rad, evaluated in f32), then moved to the octant of `(x, y)`.
/// The solver takes the angles of limited joints from it, some 600,000
/// times per second of a pile of ten limited ragdolls: the platform's
/// `atan2f` took three times the instructions. (The contacts' rotation
/// vectors keep the platform's: with this one there, contact-only scenes
/// took other chaotic paths for no gain.) Both zero gives 0.
pub(crate) fn atan2(y: f32, x: f32) -> f32 {
    const C: [f32; 8] = [
        0.999_999_34,
        -0.333_298_6,
        0.199_465_65,
        -0.139_086_26,
        0.096_421_9,
        -0.055_912_22,
        0.021_862_887,
        -0.004_054_548,
    ];
    let (ax, ay) = (x.abs(), y.abs());
    let (small, large) = if ay > ax { (ax, ay) } else { (ay, ax) };
    let t = if large > 0.0 { small / large } else { small };
    let z = t * t;
    let mut p = C[7];
    for &c in C[..7].iter().rev() {
        p = p * z + c;
    }
    let mut r = t * p;
    if ay > ax {
        r = std::f32::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = std::f32::consts::PI - r;
    }
    if y < 0.0 {
        -r
    } else {
        r
    }
}

#[cfg(test)]
mod atan2_tests {
    use super::atan2;

    /// Against the exact angle (f64) over every direction of a fine grid of
    /// the plane, small and large lengths, the axes and the diagonals.
    #[test]
    fn atan2_is_within_4e_7_rad_everywhere() {
        let mut worst = 0.0f64;
        for k in 0..200_000 {
            let angle = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / 200_000.0;
            for length in [1e-30f64, 1e-3, 1.0, 1e3, 1e30] {
                let (y, x) = ((angle.sin() * length) as f32, (angle.cos() * length) as f32);
                let exact = f64::from(y).atan2(f64::from(x));
                worst = worst.max((f64::from(atan2(y, x)) - exact).abs());
            }
        }
        for (y, x) in [(0.0f32, 1.0f32), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            worst = worst.max((f64::from(atan2(y, x)) - f64::from(y).atan2(f64::from(x))).abs());
        }
        assert!(worst < 4e-7, "largest error {worst:e} rad");
        assert_eq!(atan2(0.0, 0.0), 0.0);
    }
}
