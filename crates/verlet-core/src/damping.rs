//! Velocity damping that means the same thing at every time step.
//!
//! Multiplying the velocity by a fixed factor each step, as `v *= 0.98` does, makes the
//! decay depend on how many steps there are per second: at 50 Hz it keeps 36 % of the
//! velocity after a second, at 200 Hz only 1.8 %. verlet damps exponentially in time
//! instead: `v <- v * exp(-c dt)`, with the rate `c` in 1/s. After `t` seconds a free point
//! keeps `exp(-c t)` of its velocity at any frame rate and substep count.
//!
//! The classic `v *= 0.98` per 0.02 s step is `c = -ln(0.98) / 0.02 = 1.0101 /s`
//! ([`Damping::SEED`]): 36.4 % of the velocity kept after one second, a half-life of
//! 0.686 s.

use crate::error::CoreError;

/// An exponential velocity damping rate, in 1/s (see the module docs).
///
/// ```
/// use verlet_core::Damping;
/// let d = Damping::from_factor_per_step(0.98, 0.02)?;
/// assert!((d.rate() - 1.0101).abs() < 1e-4);
/// // The same decay per second whatever the step:
/// let per_second_50hz = d.factor(0.02).powi(50);
/// let per_second_240hz = d.factor(1.0 / 240.0).powi(240);
/// assert!((per_second_50hz - per_second_240hz).abs() < 1e-4);
/// # Ok::<(), verlet_core::CoreError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    rate: f32,
}

impl Default for Damping {
    fn default() -> Self {
        Damping::NONE
    }
}

impl Damping {
    /// No damping: energy is kept (up to the solver's own losses).
    pub const NONE: Damping = Damping { rate: 0.0 };

    /// The classic `v *= 0.98` per 0.02 s step, as a rate: `-ln(0.98) / 0.02` per second.
    pub const SEED: Damping = Damping { rate: 1.010_135_4 };

    /// Damping at `rate` per second (finite, >= 0).
    pub fn from_rate(rate: f32) -> Result<Self, CoreError> {
        if rate.is_finite() && rate >= 0.0 {
            Ok(Damping { rate })
        } else {
            Err(CoreError::InvalidDampingRate(rate))
        }
    }

    /// The rate that keeps `factor` of the velocity per step of `dt` seconds:
    /// `-ln(factor) / dt`. `factor` in (0, 1], `dt` > 0.
    pub fn from_factor_per_step(factor: f32, dt: f32) -> Result<Self, CoreError> {
        if factor > 0.0 && factor <= 1.0 && dt.is_finite() && dt > 0.0 {
            Self::from_rate(-(factor.ln()) / dt)
                .map_err(|_| CoreError::InvalidDampingFactor { factor, dt })
        } else {
            Err(CoreError::InvalidDampingFactor { factor, dt })
        }
    }

    /// The rate, in 1/s.
    pub fn rate(self) -> f32 {
        self.rate
    }

    /// The velocity factor over `dt` seconds: `exp(-rate dt)`.
    #[inline]
    pub fn factor(self, dt: f32) -> f32 {
        // exp(0) is exactly 1: no call into libm for the undamped world.
        if self.rate == 0.0 {
            return 1.0;
        }
        (-self.rate * dt).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_constant_matches_its_definition() {
        let d = Damping::from_factor_per_step(0.98, 0.02).unwrap();
        assert!((d.rate() - Damping::SEED.rate()).abs() < 1e-5);
        assert!((Damping::SEED.factor(0.02) - 0.98).abs() < 1e-7);
    }

    #[test]
    fn bad_rates_are_rejected() {
        assert!(Damping::from_rate(-1.0).is_err());
        assert!(Damping::from_rate(f32::NAN).is_err());
        assert!(Damping::from_factor_per_step(0.0, 0.02).is_err());
        assert!(Damping::from_factor_per_step(1.5, 0.02).is_err());
        assert!(Damping::from_factor_per_step(0.9, 0.0).is_err());
        assert!(Damping::from_factor_per_step(0.9, f32::NAN).is_err());
    }
}
