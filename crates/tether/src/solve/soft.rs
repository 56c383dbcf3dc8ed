//! Soft constraints: one helper that turns a stiffness (frequency and damping
//! ratio) into the bias and the two scales the solvers use, for contacts and
//! joints alike.
//!
//! Derivation. Treat a constraint `C` with effective mass `m = 1/m_c` as a
//! damped spring: `m C̈ = −k C − c Ċ`, with `k = m ω²`, `c = 2 m ζ ω`,
//! `ω = 2π f`. Integrate one substep `h` implicitly (the new velocity `Ċ₂`
//! appears on the right, and `C₂ ≈ C₁ + h Ċ₂`):
//!
//! ```text
//! m (Ċ₂ − Ċ₁) = −h k (C₁ + h Ċ₂) − h c Ċ₂
//! ```
//!
//! The impulse `λ = m (Ċ₂ − Ċ₁)` with `Ċ₁ = JV` solves to
//!
//! ```text
//! λ = −mass_scale · m · (JV + bias_rate · C) − impulse_scale · λ_acc
//! bias_rate = ω / (2ζ + hω)
//! mass_scale = hω(2ζ + hω) / (1 + hω(2ζ + hω))
//! impulse_scale = 1 / (1 + hω(2ζ + hω))
//! ```
//!
//! where the last term accounts for the impulse already applied this step
//! (warm starting makes `λ_acc` act like a force). With `mass_scale = 1`,
//! `impulse_scale = 0` this is the seed's rigid `λ = −(JV + b)/m_c` with
//! `b = bias_rate · C`, a Baumgarte bias whose factor follows from a physical
//! frequency instead of a hand-tuned β. Limits: `f → ∞` gives
//! `bias_rate → 1/h` (remove all error in one substep, which overshoots and
//! adds energy), `f = 0` gives no bias at all (drift is never corrected).
//! We keep `f` at or below a quarter of the substep rate, where the implicit
//! spring is stable and does not ring.

/// The coefficients of one soft constraint row for a given substep (or of
/// one per lane, `S` a lane type).
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub(crate) struct Soft<S = f32> {
    pub(crate) bias_rate: S,
    pub(crate) mass_scale: S,
    pub(crate) impulse_scale: S,
}

impl Soft {
    /// No bias, full mass: the relax pass and rigid velocity constraints.
    pub(crate) const RIGID: Soft = Soft { bias_rate: 0.0, mass_scale: 1.0, impulse_scale: 0.0 };

    /// The coefficients for frequency `hertz`, damping ratio `zeta` and
    /// substep `h`.
    pub(crate) fn new(hertz: f32, zeta: f32, h: f32) -> Soft {
        if hertz <= 0.0 {
            return Soft::RIGID;
        }
        let omega = 2.0 * std::f32::consts::PI * hertz;
        let a1 = 2.0 * zeta + h * omega;
        let a2 = h * omega * a1;
        let a3 = 1.0 / (1.0 + a2);
        Soft { bias_rate: omega / a1, mass_scale: a2 * a3, impulse_scale: a3 }
    }
}

#[cfg(test)]
mod tests {
    use super::Soft;

    /// One soft row on a unit mass must reproduce the implicit-Euler spring
    /// it was derived from: v₂ = (v₁ − h ω² x₁) / (1 + 2ζωh + ω²h²).
    #[test]
    fn matches_implicit_euler_spring() {
        let (f, zeta, h) = (5.0f32, 0.7f32, 1.0 / 240.0);
        let w = 2.0 * std::f32::consts::PI * f;
        let s = Soft::new(f, zeta, h);
        let (x1, v1) = (0.3f32, -1.2f32);
        let lambda = -s.mass_scale * (v1 + s.bias_rate * x1);
        let v2 = v1 + lambda;
        let expected = (v1 - h * w * w * x1) / (1.0 + 2.0 * zeta * w * h + w * w * h * h);
        assert!((v2 - expected).abs() < 1e-5 * expected.abs().max(1.0), "{v2} vs {expected}");
    }
}
