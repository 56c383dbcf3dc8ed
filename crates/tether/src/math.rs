//! Math types (glam, at the version parry uses) and input validity checks.

pub use glam::{Mat3, Quat, Vec3};

use crate::Error;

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
    let len = q.length();
    if q.is_finite() && len > 1e-6 {
        Ok(q / len)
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
