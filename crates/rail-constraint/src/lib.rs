//! rail-constraint: beads threaded on circular wires, a constraint type written outside
//! verlet's own layers.
//!
//! This crate depends on `verlet-core` alone. It implements [`Stage`], and that is all a
//! world needs to run it beside the built-in layers: `world.add_stage(rails)`. It is the
//! worked example of writing your own constraint crate.
//!
//! It also shows how a stage lets bodies sleep apart: [`Stage::couple`] says a bead is
//! tied to no other point, and [`Stage::set_sleeping`] keeps a copy of which points sleep,
//! so that the solve skips their beads. A stage that left both out would still run, but
//! would make its world one island that sleeps only when everything is still.
//!
//! A bead at `p` on a rail of centre `c` and radius `R` obeys `C = |p - c| - R = 0`. Each
//! iteration applies the XPBD correction for a point against a fixed curve (the rail has
//! infinite mass): `dl = (-C - alpha~ lambda) / (w + alpha~)` along `n = (p - c) / |p - c|`,
//! with `alpha~ = compliance / h^2`.
//!
//! ```
//! use rail_constraint::CircleRails;
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let bead = points.add(Point::new(vec2(1.0, 0.0)))?;
//! let mut rails = CircleRails::new();
//! let rail = rails.add(&points, bead, vec2(0.0, 0.0), 0.0)?;
//! assert_eq!(rails.radius(rail), Some(1.0));
//! assert!(rails.add(&points, 9, vec2(0.0, 0.0), 0.0).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

use thiserror::Error;
use verlet_core::island::{Couplings, SleepMask, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2, math::is_finite,
};

/// Why a rail call was rejected. Nothing was changed.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum RailError {
    /// The bead index did not name a point.
    #[error("point {index} does not exist: there are {len} points")]
    PointOutOfRange {
        /// The index as given.
        index: usize,
        /// How many points there are.
        len: usize,
    },
    /// The centre was not finite.
    #[error("rail centre must be finite, got ({0}, {1})")]
    NonFiniteCentre(f32, f32),
    /// The bead's distance from the centre was zero (it sits on the centre) or overflowed.
    #[error("bead {0} must sit at a finite, non-zero distance from the rail's centre")]
    InvalidRadius(usize),
    /// A compliance was negative or not finite.
    #[error("compliance must be finite and >= 0 m/N, got {0}")]
    InvalidCompliance(f32),
}

/// Beads on circular rails, solved as one stage.
#[derive(Debug, Clone, Default)]
pub struct CircleRails {
    bead: Vec<u32>,
    centre: Vec<Vec2>,
    radius: Vec<f32>,
    compliance: Vec<f32>,
    lambda: Vec<f32>,
    inv_dt2: f32,
    /// Which points sleep: their beads are left alone.
    asleep: SleepMask,
}

impl CircleRails {
    /// No rails.
    pub fn new() -> Self {
        Self::default()
    }

    /// The number of rails.
    pub fn len(&self) -> usize {
        self.bead.len()
    }

    /// Whether there are no rails.
    pub fn is_empty(&self) -> bool {
        self.bead.is_empty()
    }

    /// Threads point `bead` on a circular rail about `centre` (m) through its current
    /// position, with XPBD compliance `compliance` (m/N; 0 is a rigid wire). Returns the
    /// rail's index.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        bead: usize,
        centre: Vec2,
        compliance: f32,
    ) -> Result<usize, RailError> {
        let s = points.slices();
        if bead >= s.len() {
            return Err(RailError::PointOutOfRange {
                index: bead,
                len: s.len(),
            });
        }
        if !is_finite(centre) {
            return Err(RailError::NonFiniteCentre(centre.x, centre.y));
        }
        if !(compliance.is_finite() && compliance >= 0.0) {
            return Err(RailError::InvalidCompliance(compliance));
        }
        let radius = (s.position(bead) - centre).norm();
        if !radius.is_finite() || radius <= 0.0 {
            return Err(RailError::InvalidRadius(bead));
        }
        self.bead.push(bead as u32);
        self.centre.push(centre);
        self.radius.push(radius);
        self.compliance.push(compliance);
        self.lambda.push(0.0);
        Ok(self.bead.len() - 1)
    }

    /// The radius of rail `k`, in m.
    pub fn radius(&self, k: usize) -> Option<f32> {
        self.radius.get(k).copied()
    }

    /// The force (N) rail `k` pushed its bead with over the last substep, positive toward
    /// the centre.
    pub fn force(&self, k: usize) -> Option<f32> {
        Some(-*self.lambda.get(k)? * self.inv_dt2)
    }
}

impl Stage for CircleRails {
    /// A snapshot of the world holds the multipliers (a sleeping bead keeps its own from
    /// step to step) and checks the beads; the rails are structure.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.bead);
        out.f32s(&self.lambda);
        out.f32(self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        input.expect_u32s("circle rails", &self.bead)?;
        let mut lambda = vec![0.0; self.lambda.len()];
        input.f32s_into("circle rail multipliers", &mut lambda)?;
        let inv_dt2 = input.f32("circle rail substep")?;
        if !(lambda.iter().all(|l| l.is_finite()) && inv_dt2.is_finite()) {
            return Err(CoreError::BadState {
                what: "circle rails".into(),
                why: "a multiplier that is not finite".into(),
            });
        }
        (self.lambda, self.inv_dt2) = (lambda, inv_dt2);
        Ok(())
    }

    fn name(&self) -> &str {
        "circle rails"
    }

    fn has_work(&self) -> bool {
        !self.is_empty()
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        verlet_core::check_indices(
            "circle rails",
            self.bead.iter().map(|&i| i as usize),
            point_count,
        )
    }

    /// A bead is tied to its rail, which is fixed, and to no other point.
    fn couple(&self, _: &mut Couplings) -> bool {
        true
    }

    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.asleep.set(sleeping);
    }

    fn begin_substep(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        // A sleeping bead keeps the multiplier, and so the force, it had.
        for (l, &i) in self.lambda.iter_mut().zip(&self.bead) {
            if !self.asleep.point(i as usize) {
                *l = 0.0;
            }
        }
        self.inv_dt2 = ctx.inv_dt2;
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        for k in 0..self.bead.len() {
            let i = self.bead[k] as usize;
            let w = points.inv_mass(i);
            // p - c, with the large start coordinates subtracted first.
            let d = (points.start(i) - self.centre[k]) + points.displacement(i);
            let len = d.norm();
            if w <= 0.0 || len <= 1e-9 || self.asleep.point(i) {
                continue;
            }
            let alpha = self.compliance[k] * ctx.inv_dt2;
            let c = len - self.radius[k];
            let dl = (-c - alpha * self.lambda[k]) / (w + alpha);
            self.lambda[k] += dl;
            points.translate(i, d * (w * dl / len));
        }
    }

    /// The largest `| |p - c| - R |`, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len())
            .map(|k| {
                ((points.position(self.bead[k] as usize) - self.centre[k]).norm() - self.radius[k])
                    .abs()
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }
}
