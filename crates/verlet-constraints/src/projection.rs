//! How a constraint turns its violation into a position correction.

/// The projection a constraint set uses. Chosen per set, so the modes can be compared on
/// identical scenes.
///
/// - [`Pbd`](Projection::Pbd): plain position-based dynamics (Mueller et al. 2007), each
///   constraint scaled by a stiffness in [0, 1]. Cheap and robust, but a stiffness below 1
///   gets softer as iterations or substeps rise: the same setting means different materials
///   at different rates.
/// - [`Xpbd`](Projection::Xpbd): extended PBD (Macklin, Mueller, Chentanez 2016). Each
///   constraint has a compliance in physical units (the inverse of stiffness; 0 is rigid)
///   and an accumulated multiplier reset every substep, so stiffness is independent of the
///   iteration count and the time step, and the multiplier reads out as a force.
/// - [`Shake`](Projection::Shake): SHAKE (Ryckaert, Ciccotti, Berendsen 1977), with XPBD's
///   compliance and multipliers. PBD and XPBD correct along the constraint gradient at the
///   *predicted* positions, which drains energy from every swing; SHAKE corrects along the
///   gradient at the *start* of the substep, which with position Verlet makes the step
///   symplectic and time-reversible: energy errors stay bounded instead of accumulating.
///   It needs the constraints converged each substep (enough iterations, or the direct
///   chain solver) to pay off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Projection {
    /// Plain PBD with per-constraint stiffness in [0, 1].
    Pbd,
    /// XPBD with per-constraint compliance and accumulated multipliers.
    #[default]
    Xpbd,
    /// SHAKE: XPBD's multipliers, corrections along the start-of-substep gradients.
    Shake,
}
