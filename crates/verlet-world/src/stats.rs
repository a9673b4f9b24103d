//! What the last step cost and how well it did.

use std::fmt;
use std::time::Duration;

use verlet_core::Phase;

/// Time and error of one stage over the last step.
#[derive(Debug, Clone, PartialEq)]
pub struct StageStats {
    /// The stage's name.
    pub name: String,
    /// Its phase.
    pub phase: Phase,
    /// Whether it ran (it had work and was not quarantined).
    pub active: bool,
    /// Whether an edit left it invalid, so that steps skip it.
    pub quarantined: bool,
    /// Time spent in its calls over the whole step (zero when profiling is off).
    pub time: Duration,
    /// Its worst violation after the step, in its own unit (m, m^2; see each stage), when
    /// profiling is on and the stage reports one.
    pub max_error: Option<f32>,
}

/// Statistics of the last [`World::step`](crate::World::step).
///
/// The stage list is kept between steps, so reading stats allocates nothing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepStats {
    /// How many steps the world has taken.
    pub steps: u64,
    /// The frame length of the last step, in s.
    pub dt: f32,
    /// Substeps in that step.
    pub substeps: u32,
    /// Solver iterations per substep.
    pub iterations: u32,
    /// Iterations actually run, over all substeps: fewer than `substeps * iterations` when
    /// the early-out tolerance cut substeps short.
    pub iterations_run: u32,
    /// Time in integration (predict and commit) over the step.
    pub integrate: Duration,
    /// Wall time of the whole step (zero when profiling is off).
    pub total: Duration,
    /// Points whose displacement was not finite and that were therefore held in place.
    pub repaired_points: usize,
    /// Whether the whole world is asleep after the step, every body of it (see
    /// [`WorldConfig::sleep`](crate::WorldConfig::sleep)); a step that began asleep did no
    /// work.
    pub asleep: bool,
    /// How many points sleep after the step: those of the bodies that fell asleep, which
    /// the step left out (see [`Sleep`](crate::Sleep)).
    pub sleeping_points: usize,
    /// One entry per stage, in the order the world runs them.
    pub stages: Vec<StageStats>,
}

impl StepStats {
    /// The largest error any stage reported, each in its own unit: meaningful when the
    /// stages share one (lengths and penetrations are all metres).
    pub fn worst_error(&self) -> Option<f32> {
        self.stages
            .iter()
            .filter_map(|s| s.max_error)
            .reduce(f32::max)
    }

    /// The stats of the first stage named `name`.
    pub fn stage(&self, name: &str) -> Option<&StageStats> {
        self.stages.iter().find(|s| s.name == name)
    }
}

impl fmt::Display for StepStats {
    /// A small table: one line per stage with its time and worst error.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "step {} dt {:.4} s, {} substeps x {} iterations, total {:?}, integrate {:?}",
            self.steps, self.dt, self.substeps, self.iterations, self.total, self.integrate
        )?;
        if self.sleeping_points > 0 {
            write!(f, ", {} points asleep", self.sleeping_points)?;
        }
        writeln!(f)?;
        for s in &self.stages {
            let err = s.max_error.map_or("-".to_string(), |e| format!("{e:.3e}"));
            let state = if s.quarantined {
                "quarantined"
            } else if s.active {
                "active"
            } else {
                "idle"
            };
            writeln!(
                f,
                "  {:<12} {:<11} {:>12?}  max error {err}",
                s.name, state, s.time
            )?;
        }
        Ok(())
    }
}
