//! What is wrong with a world, if anything: [`World::health`](crate::World::health).

use std::fmt;

/// The kinetic and gravitational potential energy of a world's free points, in J.
///
/// Pinned points have no mass to count. Potential energy is measured from the origin,
/// `-m g . x`, so only its changes mean anything. A world without damping, drives or
/// applied forces, whose constraints are all rigid, keeps the total to within the
/// solver's error; compliant constraints also store elastic energy, which this leaves out.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// Kinetic energy, `m v^2 / 2` summed, in J.
    pub kinetic: f64,
    /// Gravitational potential energy, `-m g . x` summed, in J.
    pub potential: f64,
}

impl Energy {
    /// Kinetic plus potential, in J.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential
    }
}

/// What [`World::health`](crate::World::health) checks against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthCheck {
    /// A constraint counts as strained beyond this factor of its rest measure, either way
    /// (> 1; default 1.5: a link half as long again as it should be, or two thirds as
    /// long; an area half as large again, or two thirds as large or inverted).
    pub strain: f32,
    /// The energy the world should not grow past, and by how much it may (both J): for
    /// a world without drives or applied forces, the energy of an earlier frame
    /// ([`World::energy`](crate::World::energy)) and an allowance for its solver's error.
    /// `None` (the default) checks no energy.
    pub energy: Option<EnergyBound>,
}

impl Default for HealthCheck {
    fn default() -> Self {
        HealthCheck {
            strain: 1.5,
            energy: None,
        }
    }
}

/// An energy a world should stay below: [`HealthCheck::energy`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyBound {
    /// The total energy to compare with, in J.
    pub reference: f64,
    /// How far above it the world may go, in J (>= 0).
    pub allowance: f64,
}

/// A constraint strained beyond the factor of a [`HealthCheck`].
#[derive(Debug, Clone, PartialEq)]
pub struct Strain {
    /// The stage's index in the world ([`StageHandle::index`](crate::StageHandle::index)).
    pub stage: usize,
    /// The constraint's index in the stage.
    pub constraint: usize,
    /// Its measure over its rest measure (see [`verlet_core::Stage::strained`]).
    pub ratio: f32,
}

/// A world's health after its last step: each thing that is wrong, with indices. Every
/// list is empty, and [`is_healthy`](Health::is_healthy) is `true`, for a world that is
/// fine.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Health {
    /// Points with a position or velocity that is not finite. The step never commits
    /// one; a user's stage writing velocities in its `end_substep` could.
    pub non_finite: Vec<usize>,
    /// Points the last step held in place because a stage or a force moved them by a
    /// displacement that was not finite (see
    /// [`StepStats::repaired_points`](crate::StepStats::repaired_points)): frozen where
    /// they were. Sorted.
    pub repaired: Vec<usize>,
    /// Stages an edit left invalid, skipped by every step until an edit makes them valid:
    /// index and name.
    pub quarantined: Vec<(usize, String)>,
    /// Constraints strained beyond the check's factor, stage by stage in run order.
    pub strained: Vec<Strain>,
    /// The fastest point and its speed in m/s; `None` without points.
    pub fastest: Option<(usize, f32)>,
    /// The energy now.
    pub energy: Energy,
    /// How far the energy is above the check's bound (J), when it is.
    pub energy_excess: Option<f64>,
}

impl Health {
    /// Whether nothing is wrong: no non-finite, repaired or strained point, no
    /// quarantined stage, no energy above the bound.
    pub fn is_healthy(&self) -> bool {
        self.non_finite.is_empty()
            && self.repaired.is_empty()
            && self.quarantined.is_empty()
            && self.strained.is_empty()
            && self.energy_excess.is_none()
    }
}

/// At most this many indices of a list are printed; the count is always given.
const SHOWN: usize = 8;

fn list<T: fmt::Debug>(f: &mut fmt::Formatter<'_>, what: &str, items: &[T]) -> fmt::Result {
    if items.is_empty() {
        return Ok(());
    }
    let shown = &items[..items.len().min(SHOWN)];
    let more = if items.len() > SHOWN { ", ..." } else { "" };
    writeln!(f, "  {} {what}: {shown:?}{more}", items.len())
}

impl fmt::Display for Health {
    /// One line saying whether the world is healthy, then one per kind of trouble.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = if self.is_healthy() {
            "healthy"
        } else {
            "UNHEALTHY"
        };
        write!(f, "{state}: energy {:.6e} J", self.energy.total())?;
        if let Some((i, v)) = self.fastest {
            write!(f, ", fastest point {i} at {v:.3e} m/s")?;
        }
        writeln!(f)?;
        list(f, "points not finite", &self.non_finite)?;
        list(f, "points held in place", &self.repaired)?;
        list(f, "stages quarantined", &self.quarantined)?;
        let strained: Vec<_> = self
            .strained
            .iter()
            .map(|s| (s.stage, s.constraint, s.ratio))
            .collect();
        list(
            f,
            "constraints strained (stage, constraint, ratio)",
            &strained,
        )?;
        if let Some(excess) = self.energy_excess {
            writeln!(f, "  energy {excess:.3e} J above its bound")?;
        }
        Ok(())
    }
}
