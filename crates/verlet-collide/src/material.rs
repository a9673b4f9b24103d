//! How a surface treats the points that hit it: restitution on the normal part of the
//! motion, Coulomb friction on the tangent part.
//!
//! One [`Material`] type serves planes and parry colliders alike, and the defaults are the
//! seed's behaviour: the normal velocity is dropped, the tangent velocity kept (no
//! restitution, no friction). See [`crate::contact`] for how the coefficients act.

use crate::error::CollideError;

/// A surface's restitution and friction.
///
/// ```
/// use verlet_collide::Material;
/// let ice = Material::default(); // slides forever, never bounces
/// let rubber = Material::new(0.8)?.with_friction(1.0, 0.8)?;
/// assert_eq!((ice.static_friction(), rubber.kinetic_friction()), (0.0, 0.8));
/// assert!(Material::default().with_friction(0.3, 0.5).is_err(), "kinetic above static");
/// # Ok::<(), verlet_collide::CollideError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    restitution: f32,
    restitution_threshold: f32,
    static_friction: f32,
    kinetic_friction: f32,
}

impl Default for Material {
    /// Restitution 0 (the normal velocity is dropped), threshold 0.5 m/s, no friction (the
    /// tangent velocity is kept): the seed's plane.
    fn default() -> Self {
        Material {
            restitution: 0.0,
            restitution_threshold: 0.5,
            static_friction: 0.0,
            kinetic_friction: 0.0,
        }
    }
}

impl Material {
    /// A frictionless material with restitution `restitution` in [0, 1]: the fraction of
    /// the normal speed a point leaves with (0 sticks, 1 bounces elastically).
    pub fn new(restitution: f32) -> Result<Self, CollideError> {
        Material::default().with_restitution(restitution)
    }

    /// The same material with restitution `restitution` in [0, 1].
    pub fn with_restitution(mut self, restitution: f32) -> Result<Self, CollideError> {
        if !(0.0..=1.0).contains(&restitution) {
            return Err(CollideError::InvalidRestitution(restitution));
        }
        self.restitution = restitution;
        Ok(self)
    }

    /// The same material with restitution threshold `threshold` (m/s, >= 0): arrivals
    /// slower than this do not bounce, so resting contact does not jitter.
    pub fn with_restitution_threshold(mut self, threshold: f32) -> Result<Self, CollideError> {
        if !(threshold.is_finite() && threshold >= 0.0) {
            return Err(CollideError::InvalidThreshold(threshold));
        }
        self.restitution_threshold = threshold;
        Ok(self)
    }

    /// The same material with Coulomb friction: static coefficient `static_friction` and
    /// kinetic coefficient `kinetic_friction`, both dimensionless, finite, >= 0, kinetic
    /// not above static. A point at rest on the surface stays at rest while the tangential
    /// push on it is at most `static_friction` times the normal one (on an incline: while
    /// `tan(theta) <= static_friction`); a sliding point is slowed by `kinetic_friction`
    /// times the normal push.
    pub fn with_friction(
        mut self,
        static_friction: f32,
        kinetic_friction: f32,
    ) -> Result<Self, CollideError> {
        for mu in [static_friction, kinetic_friction] {
            if !(mu.is_finite() && mu >= 0.0) {
                return Err(CollideError::InvalidFriction(mu));
            }
        }
        if kinetic_friction > static_friction {
            return Err(CollideError::KineticAboveStatic {
                static_friction,
                kinetic: kinetic_friction,
            });
        }
        self.static_friction = static_friction;
        self.kinetic_friction = kinetic_friction;
        Ok(self)
    }

    /// The restitution coefficient, in [0, 1].
    pub fn restitution(&self) -> f32 {
        self.restitution
    }

    /// The restitution threshold in m/s.
    pub fn restitution_threshold(&self) -> f32 {
        self.restitution_threshold
    }

    /// The static friction coefficient (dimensionless).
    pub fn static_friction(&self) -> f32 {
        self.static_friction
    }

    /// The kinetic friction coefficient (dimensionless).
    pub fn kinetic_friction(&self) -> f32 {
        self.kinetic_friction
    }

    /// The material of a contact between a surface of `self` and one of `other`, as
    /// between two bodies ([`Bodies`](crate::Bodies)): the larger restitution and
    /// restitution threshold (the bouncier surface bounces), and the geometric mean of
    /// each friction coefficient (ice on anything slides; two rubbers grip as rubber), as
    /// Box2D mixes them. Symmetric, and kinetic stays at most static.
    ///
    /// ```
    /// use verlet_collide::Material;
    /// let rubber = Material::new(0.8)?.with_friction(1.0, 0.8)?;
    /// let wood = Material::new(0.2)?.with_friction(0.25, 0.2)?;
    /// let mixed = rubber.combine(&wood);
    /// assert_eq!((mixed.restitution(), mixed.static_friction()), (0.8, 0.5));
    /// assert_eq!(mixed, wood.combine(&rubber));
    /// # Ok::<(), verlet_collide::CollideError>(())
    /// ```
    pub fn combine(&self, other: &Material) -> Material {
        Material {
            restitution: self.restitution.max(other.restitution),
            restitution_threshold: self.restitution_threshold.max(other.restitution_threshold),
            static_friction: (self.static_friction * other.static_friction).sqrt(),
            kinetic_friction: (self.kinetic_friction * other.kinetic_friction).sqrt(),
        }
    }

    /// Whether the material has any friction.
    #[inline]
    pub(crate) fn has_friction(&self) -> bool {
        self.static_friction > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_out_of_range_are_rejected_by_name() {
        let m = Material::default();
        assert_eq!(
            m.with_restitution(1.5),
            Err(CollideError::InvalidRestitution(1.5))
        );
        assert!(m.with_restitution(f32::NAN).is_err());
        assert_eq!(
            m.with_friction(-0.1, 0.0),
            Err(CollideError::InvalidFriction(-0.1))
        );
        assert!(matches!(
            m.with_friction(0.5, f32::INFINITY),
            Err(CollideError::InvalidFriction(_))
        ));
        assert_eq!(
            m.with_friction(0.2, 0.3),
            Err(CollideError::KineticAboveStatic {
                static_friction: 0.2,
                kinetic: 0.3
            })
        );
        assert!(m.with_restitution_threshold(-1.0).is_err());
        let ok = m.with_friction(0.6, 0.4).unwrap();
        assert_eq!((ok.static_friction(), ok.kinetic_friction()), (0.6, 0.4));
    }
}
