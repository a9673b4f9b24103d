//! The solver-stage trait: the one interface every layer, and a user's own crate, plugs in
//! through.
//!
//! A world step is, for each substep: predict (integration), then every stage's
//! [`begin_substep`](Stage::begin_substep), then `iterations` rounds of every stage's
//! [`solve`](Stage::solve) in [`Phase`] order (or, for a world's only stage, one
//! [`solve_iterations`](Stage::solve_iterations)), then commit, then every stage's
//! [`end_substep`](Stage::end_substep). Dispatch is dynamic once per stage per call, never
//! per point or per constraint: a stage owns its constraints as arrays and loops over them
//! itself.

use std::any::Any;

use crate::error::CoreError;
use crate::island::{Couplings, Edit, Sleeping};
use crate::math::Vec2;
use crate::points::{PointSlices, PointsMut, VelocitiesMut};
use crate::snapshot::{StateReader, StateWriter};

/// Where in each solver iteration a stage runs. Stages run in this order, and in the order
/// they were added within one phase.
///
/// Gauss-Seidel favours whatever runs last, so contacts go last: a point ends each
/// iteration outside the geometry, and the constraints pull it back in only as far as the
/// next iteration's contacts undo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum Phase {
    /// Stages that drive points toward goals: inverse kinematics, drag handles.
    Drive,
    /// Constraints between points: distance, area, user constraints.
    #[default]
    Constraint,
    /// Contacts with the environment: planes and colliders.
    Contact,
}

/// What a stage knows about the substep being solved.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct StepContext {
    /// The substep length `h`, in s.
    pub dt: f32,
    /// `1 / h`, in 1/s.
    pub inv_dt: f32,
    /// `1 / h^2`, in 1/s^2: XPBD's compliance scale.
    pub inv_dt2: f32,
    /// The length of the whole frame being stepped, in s.
    pub frame_dt: f32,
    /// Which substep this is, from 0.
    pub substep: u32,
    /// Substeps per frame.
    pub substeps: u32,
    /// Which solver iteration this is, from 0 (meaningful in [`Stage::solve`]).
    pub iteration: u32,
    /// Solver iterations per substep.
    pub iterations: u32,
    /// Gravity, in m/s^2.
    pub gravity: Vec2,
    /// How many threads the world steps with. A stage may split work above a size
    /// threshold across this many threads of the rayon pool the step runs in; results must
    /// not depend on it.
    pub threads: u32,
}

impl StepContext {
    /// The context for substep 0, iteration 0, of a frame of `substeps` substeps of `dt`
    /// seconds each: for driving a stage by hand, as a unit test does.
    pub fn new(dt: f32, substeps: u32, iterations: u32, gravity: Vec2) -> Self {
        StepContext {
            dt,
            inv_dt: 1.0 / dt,
            inv_dt2: 1.0 / (dt * dt),
            frame_dt: dt * substeps as f32,
            substep: 0,
            substeps,
            iteration: 0,
            iterations,
            gravity,
            threads: 1,
        }
    }

    /// The same context at another substep and iteration.
    pub fn at(mut self, substep: u32, iteration: u32) -> Self {
        self.substep = substep;
        self.iteration = iteration;
        self
    }
}

/// A solver stage: a set of constraints, contacts or goals acting on points.
///
/// A stage holds its own data as arrays of point indices and parameters. Its methods get
/// the points through views that expose exactly what that moment of the step may change.
/// Only [`solve`](Stage::solve) and [`validate`](Stage::validate) must be written; the rest
/// have defaults that do nothing.
///
/// ```
/// use verlet_core::{CoreError, PointsMut, Stage, StepContext, math::Vec2};
///
/// /// Keeps points above the floor y = 0.
/// struct Floor { points: Vec<u32> }
///
/// impl Stage for Floor {
///     fn name(&self) -> &str { "floor" }
///     fn has_work(&self) -> bool { !self.points.is_empty() }
///     fn has_velocity_work(&self) -> bool { false }
///     fn validate(&self, point_count: usize) -> Result<(), CoreError> {
///         verlet_core::check_indices("floor", self.points.iter().map(|&i| i as usize), point_count)
///     }
///     fn solve(&mut self, p: &mut PointsMut<'_>, _: &StepContext) {
///         for &i in &self.points {
///             let i = i as usize;
///             let y = p.position(i).y;
///             if y < 0.0 && p.inv_mass(i) > 0.0 {
///                 p.translate(i, Vec2::new(0.0, -y));
///             }
///         }
///     }
/// }
/// ```
pub trait Stage: Any + Send {
    /// A short name for stats tables and error messages, e.g. "distance".
    fn name(&self) -> &str;

    /// Where in each iteration this stage runs.
    fn phase(&self) -> Phase {
        Phase::Constraint
    }

    /// Whether the stage has anything to do. A stage without work is never called, so an
    /// empty stage costs nothing.
    fn has_work(&self) -> bool;

    /// Checks that every point index the stage holds is below `point_count`. The world
    /// calls this before it accepts the stage, and after each edit of it; every other
    /// method may assume it passed.
    fn validate(&self, point_count: usize) -> Result<(), CoreError>;

    /// Called once per substep after prediction and before the first iteration: the place
    /// to reset accumulated multipliers, record incoming velocities or precompute
    /// start-of-substep gradients.
    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        let _ = (points, ctx);
    }

    /// One solver iteration: move points toward satisfying the stage.
    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext);

    /// `iterations` solver iterations back to back, as many calls of
    /// [`solve`](Stage::solve) in turn would run them (`ctx.iteration` numbers the first).
    /// A world calls this instead of `solve` when no other stage could run between the
    /// iterations: this is its only active stage, and the world has no tolerance to check
    /// between them. The default calls `solve`; a stage may do better, as the coloured
    /// distance solver does by carrying all the iterations through its points at once, but
    /// must give the bits the calls of `solve` would.
    fn solve_iterations(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext, iterations: u32) {
        for k in 0..iterations {
            self.solve(points, &ctx.at(ctx.substep, ctx.iteration + k));
        }
    }

    /// Called once per substep after positions were committed: velocity-level work such
    /// as restitution and friction.
    fn end_substep(&mut self, points: &mut VelocitiesMut<'_>, ctx: &StepContext) {
        let _ = (points, ctx);
    }

    /// Whether [`end_substep`](Stage::end_substep) has anything to do. When no active stage
    /// of a world has, the world makes no end-of-substep calls and commits each substep in
    /// the same trip through memory as it predicts the next
    /// ([`commit_predict`](crate::integrate::commit_predict)). The default, `true`, is right
    /// for every stage that writes `end_substep`; a stage that does not write it should
    /// return `false`.
    fn has_velocity_work(&self) -> bool {
        true
    }

    /// Reports which points the stage ties together, for sleeping body by body (see
    /// [`crate::island`]): join every pair of points one of its constraints couples, and
    /// return `true`. A stage that returns `true` promises to honour
    /// [`set_sleeping`](Stage::set_sleeping): from the next substep on, it moves no point
    /// the world says sleeps.
    ///
    /// The default, `false`, says the stage cannot tell; a world with such a stage treats
    /// all its points as one island, which sleeps only when every point is still, and then
    /// does no work at all. A stage that touches points one at a time, such as a contact
    /// stage against fixed geometry, joins nothing and returns `true`.
    ///
    /// Called, while sleeping is on, after the stage was added or edited and after points
    /// were added.
    fn couple(&self, couplings: &mut Couplings) -> bool {
        let _ = couplings;
        false
    }

    /// Whether the couplings the stage reports ([`couple`](Stage::couple)) changed during
    /// the last step, as those of a stage of contacts between bodies do when two bodies
    /// meet: the world then finds the bodies again before the next step, and the bodies
    /// that joined wake together. Called after every step while sleeping is on, on a stage
    /// whose `couple` returned `true`. The default, `false`, is right for every stage whose
    /// couplings change only when it is edited.
    fn recouple(&mut self) -> bool {
        false
    }

    /// The set of sleeping points changed (only called on a stage whose
    /// [`couple`](Stage::couple) returned `true`). A sleeping point is at rest and must stay
    /// exactly where it is: the stage neither moves it nor changes its velocity until a
    /// later call says it is awake, and may skip all the work that concerns only sleeping
    /// points, which is what sleeping is for. `sleeping` covers every point, or none
    /// ([`Sleeping::none`]) when every point is awake again.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        let _ = sleeping;
    }

    /// Whether the stage moves something on a clock of its own, such as a kinematic
    /// collider sliding along: a world whose bodies all sleep keeps stepping such a stage,
    /// so that it can reach them and wake them ([`take_disturbed`](Stage::take_disturbed)).
    /// The default, `false`, lets a world whose bodies all sleep skip its steps whole.
    fn keeps_moving(&self) -> bool {
        false
    }

    /// Says what the edits since the last call changed, handing the points they concern
    /// to `wake`: the world calls this after each [`edit`](https://docs.rs/verlet-world)
    /// of the stage, wakes those points' bodies, and finds the bodies again if couplings
    /// changed ([`Edit`]). A muscle's rest length edited every frame then wakes only its
    /// own body. The default, [`Edit::Everything`], wakes every body.
    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        let _ = wake;
        Edit::Everything
    }

    /// Hands over the sleeping points the stage found disturbed since the last call:
    /// points it would have had to move had they been awake, such as those a moving
    /// collider reached. The world wakes their bodies, and the stage acts on them from the
    /// next step on. Called after every step in which some points slept (only on a stage
    /// whose [`couple`](Stage::couple) returned `true`); the default reports none.
    fn take_disturbed(&mut self, wake: &mut dyn FnMut(usize)) {
        let _ = wake;
    }

    /// The stage's worst violation now, mid-substep, as a length in metres (a distance
    /// error, a penetration depth, an area error over the perimeter), for the world's
    /// early-out ([`tolerance`](https://docs.rs/verlet-world)): `None`, the default, never
    /// holds the iterations back. Called only when the world has a tolerance set.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let _ = points;
        None
    }

    /// The worst violation of the stage on the committed state, in the stage's own unit
    /// (documented by each stage: m for lengths and penetrations, m^2 for areas). `None`
    /// when the stage has no notion of error. The world calls this once per step when
    /// profiling is on.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let _ = points;
        None
    }

    /// Reports each of the stage's constraints strained beyond `factor` on the committed
    /// state, for a world's health report: `report(constraint, ratio)` with the
    /// constraint's index in the stage and its measure over its rest measure (a length
    /// over its rest length, an area over its target), for every ratio above `factor` or
    /// below `1 / factor` (`factor` > 1). A constraint whose rest measure is zero has no
    /// ratio and is not reported. The default reports nothing: the stage has no notion of
    /// strain.
    fn strained(&self, points: &PointSlices<'_>, factor: f32, report: &mut dyn FnMut(usize, f32)) {
        let _ = (points, factor, report);
    }

    /// Appends to `held` every point the stage's contacts touched this substep: against fixed
    /// geometry (planes, colliders) with the surface's outward normal there, against
    /// another body with a zero normal. The stages that settle on contacts
    /// ([`settle`](Stage::settle)) push no point into fixed geometry, and leave a body
    /// touching another to the iterations. Appended in order of point, the world merges
    /// the stages' lists in one pass; in any other order it sorts them first. The default
    /// holds none.
    fn held_points(&mut self, held: &mut Vec<Held>) {
        let _ = held;
    }

    /// Whether the stage has a [`settle`](Stage::settle) for the world to call.
    fn settles_on_contacts(&self) -> bool {
        false
    }

    /// One more correction after each substep's iterations, in which no point held against
    /// fixed geometry (`held`, sorted by point; a point on two surfaces is there twice)
    /// moves into its surface. The stages that held points then solve once more, so that
    /// the contacts keep the last word.
    ///
    /// The contacts are solved after the constraints, so what they push back is taken from
    /// the constraints: a 32-point blob resting on the ground lost 1.2e-4 of its area so at
    /// 8 x 2. Settled, it is 4.1e-6 off, still on the ground (`tests/bodies.rs`). Held points
    /// may slide along their surface: holding them still would let a frictionless floor
    /// push a body sideways. A polygon touching another body is left to the iterations, as
    /// a body pressed against another moves with it. Right for a constraint over a whole
    /// body corrected at once along its gradient, such as an area; a sweep of links one at
    /// a time would turn the held points' share into a drift of the free ones in its
    /// sweep's order. Called only when [`settles_on_contacts`](Stage::settles_on_contacts)
    /// says so and some point is held; the default does nothing.
    fn settle(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext, held: &[Held]) {
        let _ = (points, ctx, held);
    }

    /// Writes what the stage carries from one step to the next, for a world's snapshot
    /// ([`crate::snapshot`]): whatever a step reads that an earlier step wrote (friction
    /// state, held poses, breaks), what its queries report (multipliers, contacts), and the
    /// values a program animates as the world runs (targets, rest lengths, gas amounts,
    /// collider poses), enough that a stage of the same structure given it steps on bit for
    /// bit as this one would. Structure (which points each constraint joins) is written to
    /// be checked, not restored; other parameters (materials, compliances, limits, solver
    /// settings) are the receiving stage's own. The default refuses: a world with a stage
    /// that cannot save its state cannot be snapshotted.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        let _ = out;
        Err(CoreError::NoState {
            stage: self.name().to_string(),
        })
    }

    /// Reads back what [`save_state`](Stage::save_state) wrote, in a world of `point_count`
    /// points. A state that does not fit
    /// (another structure, truncated, corrupt) is refused with [`CoreError::BadState`]; the
    /// world then restores the state it had, so a stage may refuse halfway. After a load
    /// the world tells the stage which points sleep ([`set_sleeping`](Stage::set_sleeping))
    /// as after any change of them.
    fn load_state(
        &mut self,
        input: &mut StateReader<'_>,
        point_count: usize,
    ) -> Result<(), CoreError> {
        let _ = (input, point_count);
        Err(CoreError::NoState {
            stage: self.name().to_string(),
        })
    }
}

/// A point a contact touched during a substep, and the surface's unit outward normal there,
/// or zero where the surface is another body ([`Stage::held_points`], [`Stage::settle`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// The point's index.
    pub point: u32,
    /// The surface's unit normal, out of it; zero for another body.
    pub normal: Vec2,
}

/// Whether `ratio`, a measure over its rest measure, is beyond `factor` either way (above
/// it, below its inverse, or not finite): the test of [`Stage::strained`].
#[inline]
pub fn beyond(ratio: f32, factor: f32) -> bool {
    !(ratio <= factor && ratio * factor >= 1.0)
}

/// Checks that every index is below `point_count`, naming the first one that is not.
/// `what` names the holder in the error, e.g. "distance constraints".
pub fn check_indices(
    what: &str,
    indices: impl IntoIterator<Item = usize>,
    point_count: usize,
) -> Result<(), CoreError> {
    for (k, index) in indices.into_iter().enumerate() {
        if index >= point_count {
            return Err(CoreError::PointOutOfRange {
                what: format!("{what} (entry {k})"),
                index,
                len: point_count,
            });
        }
    }
    Ok(())
}
