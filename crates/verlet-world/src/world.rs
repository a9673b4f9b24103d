//! The world: points, stages, and the step that runs them.

use std::any::{Any, type_name};
use std::marker::PhantomData;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use verlet_core::integrate::NextSubstep;
use verlet_core::island::Edit;
use verlet_core::{
    Damping, Held, Mass, Phase, Point, PointSlicesMut, PointStorage, Points, PointsMut, Stage,
    StepContext, Vec2, VelocitiesMut, integrate, math::is_finite,
};

use crate::error::WorldError;
use crate::health::{Energy, Health, HealthCheck, Strain};
use crate::sleep::{Islands, Run};
use crate::stats::{StageStats, StepStats};

/// The largest substep count a world accepts.
pub const MAX_SUBSTEPS: u32 = 4096;
/// The largest iteration count a world accepts.
pub const MAX_ITERATIONS: u32 = 4096;
/// The shortest substep a world accepts, in s.
pub const MIN_SUBSTEP: f32 = 1e-9;
/// The most threads a world steps with.
pub const MAX_THREADS: u32 = 256;
/// Below this many points a world steps on the calling thread whatever its thread count:
/// handing the step to the pool, and the data to another core's cache, costs more than a
/// small scene's parallel parts can save. From here on integration is split too
/// ([`integrate::PARALLEL_MIN_POINTS`] a thread), so the points stay in the cache of the
/// thread that sweeps their links: a 128 x 128 cloth (16,384 points) steps at 1.16-1.71x on
/// two threads, where with integration left on one thread it stepped at 0.69x
/// (`cargo bench --bench scaling`).
pub const PARALLEL_MIN_POINTS: usize = 16 * 1024;

/// A world flushes positions and velocities below [`integrate::TINY`] to zero once in this
/// many steps ([`integrate::commit_flush`]). Values decay into that range over many frames
/// and zero stays zero, so an occasional flush keeps the solver out of subnormal
/// arithmetic. On every step it cost a world of points alone 4-5 % of its time
/// (`cargo bench --bench integration`); once in 16 steps it is within that bench's noise.
pub const FLUSH_EVERY: u64 = 16;

/// The most points a world holds unless its [`WorldConfig::max_points`] says otherwise:
/// 2^24, 16,777,216 points, about 670 MB of point storage (ten `f32` columns) before any
/// constraint. A 4,096 x 4,096 cloth fits; a request for more is refused with
/// [`WorldError::LimitExceeded`] before anything is allocated for it.
pub const DEFAULT_MAX_POINTS: usize = 1 << 24;

/// The world's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldConfig {
    /// Gravity in m/s^2. Default `(0, -9.81)`.
    pub gravity: Vec2,
    /// Velocity damping, a rate per second. Default [`Damping::NONE`].
    pub damping: Damping,
    /// Substeps per step (1..=[`MAX_SUBSTEPS`]). Default 8: substeps buy more accuracy per
    /// unit of run time than iterations (Macklin et al. 2019, "Small Steps").
    pub substeps: u32,
    /// Solver iterations per substep (1..=[`MAX_ITERATIONS`]). Default 2.
    pub iterations: u32,
    /// Early-out: when set, a substep stops iterating as soon as every stage that reports
    /// a residual ([`Stage::residual`]) is within this many metres. `None` (the default)
    /// always runs every iteration.
    pub tolerance: Option<f32>,
    /// Sleeping: when set, each body falls asleep once all its points have stayed still
    /// (slower than [`Sleep::speed`], or within [`Sleep::jitter`] of one place) for
    /// [`Sleep::time`], and costs nothing until something wakes it (see
    /// [`World::is_point_asleep`]); a world all of whose bodies sleep does no work at all.
    /// `None` (the default) never sleeps.
    pub sleep: Option<Sleep>,
    /// The most points the world may hold (default [`DEFAULT_MAX_POINTS`]; at most
    /// [`verlet_core::MAX_POINTS`], which a larger value means). Adding points beyond it,
    /// one by one or through a scene builder, is refused with
    /// [`WorldError::LimitExceeded`] before anything is allocated, so a mistyped size
    /// gets an error rather than an out-of-memory abort. Raise it for bigger scenes;
    /// lowering it below the points a world already has refuses only further additions.
    pub max_points: usize,
}

/// When a body may fall asleep: every point of it, pinned ones included, still for
/// `time` on end, a point being still while it is slower than `speed` or within `jitter`
/// of where it was when that time began.
///
/// The second test is for bodies a solver leaves trembling: a pile of soft bodies whose
/// corners stick and slip by a fraction of a millimetre (`examples/pile`, whose fastest
/// points keep moving at 0.04 to 0.06 m/s once settled) comes to rest to the eye but not
/// below `speed`. A tremble within `jitter` of one place counts as still however fast it
/// is; a drift does not, since it leaves that place, unless it is slower than `speed` (or
/// than `jitter / time`, 2 mm/s at the defaults). A swing wider than `jitter` sleeps only
/// once it is slow: a bead on a wire (`tests/sleep.rs`) comes to rest within 2.5 mm of
/// the bottom. A heap whose bodies sleep earlier may settle a little elsewhere, as each
/// body that sleeps holds still for the others (`examples/sleep_sweep`). `jitter` 0
/// leaves the speed alone to say.
///
/// A body here is an *island* ([`verlet_core::island`]): the points the stages tie
/// together. A point in a distance, area or IK constraint is on one island with the other
/// points of that constraint; a contact against fixed geometry ties nothing. Each island
/// sleeps and wakes on its own: a moving point keeps its own island awake and no other. A
/// stage that cannot say which points it ties ([`Stage::couple`] returns `false`, as a
/// user's stage does unless it says otherwise) makes the whole world one island, which
/// sleeps only when everything is still.
///
/// A call that moves, pushes or changes a point wakes its island. An edit of a stage wakes
/// the islands of the points the stage says the edit concerns ([`Stage::take_edit`]): a
/// link's rest length edited every frame, as a muscle's is, keeps only its own body awake,
/// and a kinematic collider given a velocity wakes only the bodies it reaches. A stage that
/// cannot say (the default), a collider moved by hand, a stage added and new settings wake
/// every island. A stage that starts moving points on a clock of its own (an animation, a
/// motor) is not told while their island sleeps: whoever starts it calls [`World::wake`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sleep {
    /// The speed (m/s, finite and >= 0) below which a point counts as still.
    pub speed: f32,
    /// How long (s, finite and >= 0) every point must stay still before the world sleeps.
    pub time: f32,
    /// How far (m, finite and >= 0) a point may tremble about one place and still count as
    /// still, whatever its speed.
    pub jitter: f32,
}

impl Default for Sleep {
    /// 0.01 m/s or 1 mm, for 0.5 s.
    fn default() -> Self {
        Sleep {
            speed: 0.01,
            time: 0.5,
            jitter: 1e-3,
        }
    }
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            gravity: Vec2::new(0.0, -9.81),
            damping: Damping::NONE,
            substeps: 8,
            iterations: 2,
            tolerance: None,
            sleep: None,
            max_points: DEFAULT_MAX_POINTS,
        }
    }
}

impl WorldConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), WorldError> {
        if !is_finite(self.gravity) {
            return Err(WorldError::NonFiniteGravity {
                x: self.gravity.x,
                y: self.gravity.y,
            });
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(WorldError::InvalidSubsteps {
                value: self.substeps,
                max: MAX_SUBSTEPS,
            });
        }
        if let Some(t) = self.tolerance
            && !(t.is_finite() && t > 0.0)
        {
            return Err(WorldError::InvalidTolerance(t));
        }
        let fine = |v: f32| v.is_finite() && v >= 0.0;
        if let Some(Sleep {
            speed,
            time,
            jitter,
        }) = self.sleep
            && !(fine(speed) && fine(time) && fine(jitter))
        {
            return Err(WorldError::InvalidSleep {
                speed,
                time,
                jitter,
            });
        }
        if !(1..=MAX_ITERATIONS).contains(&self.iterations) {
            return Err(WorldError::InvalidIterations {
                value: self.iterations,
                max: MAX_ITERATIONS,
            });
        }
        Ok(())
    }
}

/// What [`World::relax`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relaxed {
    /// The rounds it ran.
    pub rounds: u32,
    /// The worst violation any constraint or contact stage reported before, each in its
    /// own unit ([`Stage::max_error`]: m for lengths and penetrations, m^2 for areas);
    /// `None` when no stage reports one.
    pub worst_before: Option<f32>,
    /// The same after the last round.
    pub worst_after: Option<f32>,
    /// Corrections that were not finite and so not made, summed over the rounds.
    pub repaired_points: usize,
}

/// A typed handle to a stage of a world, returned by [`World::add_stage`].
pub struct StageHandle<T> {
    index: u32,
    world: u64,
    _type: PhantomData<fn() -> T>,
}

impl<T> StageHandle<T> {
    /// The stage's position in the world's list of stages.
    pub fn index(&self) -> usize {
        self.index as usize
    }
}

impl<T> Clone for StageHandle<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for StageHandle<T> {}

impl<T> std::fmt::Debug for StageHandle<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "StageHandle<{}>({})", type_name::<T>(), self.index)
    }
}

struct Entry {
    stage: Box<dyn Stage>,
    quarantined: bool,
    /// Whether the stage said which points it ties together ([`Stage::couple`]), and so
    /// hears which of them sleep.
    couples: bool,
}

mod snapshot;
pub use snapshot::Snapshot;

static NEXT_WORLD_ID: AtomicU64 = AtomicU64::new(1);

/// Points, the stages that act on them, and the step that runs it all.
///
/// ```
/// use verlet_world::{World, WorldConfig};
/// use verlet_core::{Point, math::vec2};
///
/// let mut world = World::new(WorldConfig::default())?;
/// let ball = world.add_point(Point::new(vec2(0.0, 10.0)))?;
/// for _ in 0..60 {
///     world.step(1.0 / 60.0)?;
/// }
/// let y = world.points().position(ball).unwrap().y;
/// assert!((y - (10.0 - 0.5 * 9.81)).abs() < 1e-3);
/// # Ok::<(), verlet_world::WorldError>(())
/// ```
///
/// # The step
///
/// [`World::step`] divides the frame into `substeps` substeps of `h = dt / substeps` and
/// for each one:
///
/// 1. predicts: integrates velocity and forces into displacements ([`integrate::predict`]);
/// 2. begins the substep in every active stage ([`Stage::begin_substep`]);
/// 3. runs `iterations` solver iterations, each calling every active stage's
///    [`Stage::solve`] in [`Phase`] order (drive, constraints,
///    contacts), registration order within a phase (a world with one active stage and no
///    tolerance hands that stage all of them in one [`Stage::solve_iterations`]); then,
///    where a contact stage touched fixed geometry ([`Stage::held_points`]), lets every
///    stage that settles on contacts (an area) correct once more without pushing those
///    points into it ([`Stage::settle`]), and the contact stages that held them solve
///    once more;
/// 4. commits positions and velocities ([`integrate::commit`]; on the last substep of
///    every [`FLUSH_EVERY`]th step [`integrate::commit_flush`], which also sets values too
///    small to matter to zero);
/// 5. ends the substep in every active stage, for velocity-level work
///    ([`Stage::end_substep`]).
///
/// When no active stage has velocity work ([`Stage::has_velocity_work`]), step 5 has
/// nothing to do, and each substep's commit and the next one's prediction go through the
/// points together, a block at a time ([`integrate::commit_predict`]), with the same bits.
///
/// Then it clears the accumulated forces and, when profiling is on, records each stage's
/// time and worst error in [`World::stats`]. A stage without work is never called. With
/// sleeping on ([`WorldConfig::sleep`]) each body whose points have all been still for long
/// enough falls asleep, and is left out of the steps until a change wakes it.
pub struct World {
    points: Points,
    stages: Vec<Entry>,
    /// Stage indices in run order (by phase, then registration).
    order: Vec<u32>,
    /// Scratch: the stages that run this step, in order.
    active: Vec<Active>,
    config: WorldConfig,
    /// The previous substep length (s); 0 before the first step.
    last_h: f32,
    /// The islands and which of them sleep, while sleeping is on.
    islands: Islands,
    /// Whether a force was applied since the last step: without one every accumulated
    /// force is zero, and the step neither reads nor clears them.
    forced: bool,
    /// Where the commits record the points they hold in place ([`integrate::Held`]).
    held: integrate::Held,
    /// Scratch: the points the contacts held this substep and a list to merge them in,
    /// and the stages that hold points on fixed geometry.
    held_scratch: (Vec<Held>, Vec<Held>),
    holders: Vec<Active>,
    /// The points the last step held in place, sorted: what [`World::health`] lists.
    repaired: Vec<u32>,
    time: f64,
    profiling: bool,
    stats: StepStats,
    id: u64,
    threads: u32,
    #[cfg(feature = "parallel")]
    pool: Option<rayon::ThreadPool>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("points", &self.points.len())
            .field(
                "stages",
                &self
                    .stats
                    .stages
                    .iter()
                    .map(|s| &s.name)
                    .collect::<Vec<_>>(),
            )
            .field("config", &self.config)
            .field("time", &self.time)
            .finish()
    }
}

impl World {
    /// An empty world with `config`.
    pub fn new(config: WorldConfig) -> Result<Self, WorldError> {
        config.validate()?;
        Ok(World {
            points: Points::new(),
            stages: Vec::new(),
            order: Vec::new(),
            active: Vec::new(),
            config,
            last_h: 0.0,
            islands: Islands::default(),
            forced: false,
            held: integrate::Held::default(),
            held_scratch: (Vec::new(), Vec::new()),
            holders: Vec::new(),
            repaired: Vec::new(),
            time: 0.0,
            profiling: false,
            stats: StepStats::default(),
            id: NEXT_WORLD_ID.fetch_add(1, Ordering::Relaxed),
            threads: 1,
            #[cfg(feature = "parallel")]
            pool: None,
        })
    }

    /// The points, read-only. Change them through the world's methods, which validate.
    pub fn points(&self) -> &Points {
        &self.points
    }

    /// The settings.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Replaces the settings; rejected (and nothing changed) if any field is out of range.
    pub fn set_config(&mut self, config: WorldConfig) -> Result<(), WorldError> {
        config.validate()?;
        self.config = config;
        self.wake();
        Ok(())
    }

    /// Sets gravity (m/s^2).
    pub fn set_gravity(&mut self, gravity: Vec2) -> Result<(), WorldError> {
        self.set_config(WorldConfig {
            gravity,
            ..self.config
        })
    }

    /// Sets the substep count.
    pub fn set_substeps(&mut self, substeps: u32) -> Result<(), WorldError> {
        self.set_config(WorldConfig {
            substeps,
            ..self.config
        })
    }

    /// Sets the iteration count per substep.
    pub fn set_iterations(&mut self, iterations: u32) -> Result<(), WorldError> {
        self.set_config(WorldConfig {
            iterations,
            ..self.config
        })
    }

    /// Sets the damping.
    pub fn set_damping(&mut self, damping: Damping) {
        self.config.damping = damping;
        self.wake();
    }

    /// Whether the whole world is asleep: every body sleeps (see [`WorldConfig::sleep`]).
    /// A sleeping world's step only advances the clock. A call that moves, pushes or
    /// changes a point wakes that point's body, and an edit of a stage the bodies it
    /// concerns (see [`Sleep`]); adding a stage, new settings and [`World::wake`] wake them
    /// all. Added points start awake, on bodies of their own until a stage ties them to
    /// others. A call that is rejected changes nothing, and so wakes nothing either.
    pub fn is_asleep(&self) -> bool {
        !self.islands.is_stale() && self.islands.all_asleep()
    }

    /// Whether point `i` sleeps: its body has been still for the sleep time
    /// ([`WorldConfig::sleep`]). `None` if there is no point `i`.
    pub fn is_point_asleep(&self, i: usize) -> Option<bool> {
        (i < self.points.len()).then(|| self.islands.is_point_asleep(i))
    }

    /// How many points sleep.
    pub fn sleeping_points(&self) -> usize {
        self.islands.sleeping_points()
    }

    /// How many bodies (islands of points tied together by the stages) the world held at
    /// its last step with sleeping on; 0 before such a step. See [`Sleep`].
    pub fn islands(&self) -> usize {
        self.islands.count()
    }

    /// Wakes every body, and starts their stillness counts again.
    pub fn wake(&mut self) {
        self.islands.wake_all();
    }

    /// Wakes the body of point `i`, and starts its stillness count again; the others sleep
    /// on.
    pub fn wake_point(&mut self, i: usize) -> Result<(), WorldError> {
        if i >= self.points.len() {
            return Err(WorldError::Point(verlet_core::CoreError::PointOutOfRange {
                what: "wake_point".to_string(),
                index: i,
                len: self.points.len(),
            }));
        }
        self.islands.wake_point(i);
        Ok(())
    }

    /// Simulated time so far, in s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Statistics of the last step.
    pub fn stats(&self) -> &StepStats {
        &self.stats
    }

    /// How many threads the world steps with.
    pub fn threads(&self) -> u32 {
        self.threads
    }

    /// Sets how many threads the world steps with (1..=[`MAX_THREADS`]; default 1). The
    /// world then runs its steps in a rayon pool of its own with that many threads, and
    /// splits integration and large constraint batches across them; a world of fewer than
    /// [`PARALLEL_MIN_POINTS`] points steps on the calling thread. While a step runs, the
    /// pool's other threads keep looking for work rather than sleep (they spin), so that a
    /// split never waits for a thread to wake; between steps they sleep. Results are
    /// bit-identical for any thread count. Without the `parallel` feature only 1 is
    /// accepted.
    pub fn set_threads(&mut self, threads: u32) -> Result<(), WorldError> {
        if !(1..=MAX_THREADS).contains(&threads) || (threads > 1 && !cfg!(feature = "parallel")) {
            return Err(WorldError::InvalidThreads {
                value: threads,
                max: MAX_THREADS,
            });
        }
        #[cfg(feature = "parallel")]
        {
            self.pool = if threads > 1 {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads as usize)
                    .thread_name(|k| format!("verlet-{k}"))
                    .build()
                    .map_err(|e| WorldError::ThreadPool(e.to_string()))?;
                Some(pool)
            } else {
                None
            };
        }
        self.threads = threads;
        Ok(())
    }

    /// Turns per-stage timing and error measurement on or off (off by default). On, each
    /// step reads the clock around every stage call and measures every active stage's
    /// worst error once at its end, into [`World::stats`]: what a profiler or a test of
    /// accuracy wants, at a price a small world notices (the clock alone is about 20 ns a
    /// reading, two per stage call). Off, a step reads no clock and measures no error, and
    /// the stats keep their counts (steps, iterations run, repaired and sleeping points)
    /// with zero times and no errors. Either way the physics is the same, bit for bit.
    pub fn set_profiling(&mut self, on: bool) {
        self.profiling = on;
    }

    /// Whether profiling is on ([`World::set_profiling`]).
    pub fn is_profiling(&self) -> bool {
        self.profiling
    }

    // ----- points -------------------------------------------------------------------

    /// Whether `count` more points fit within [`WorldConfig::max_points`]: the check
    /// [`add_points`](Self::add_points) and the scene builders make before they allocate.
    pub fn check_room(&self, count: usize) -> Result<(), WorldError> {
        let limit = self.config.max_points.min(verlet_core::MAX_POINTS);
        let len = self.points.len();
        if count > limit.saturating_sub(len) {
            return Err(WorldError::LimitExceeded {
                what: "points",
                requested: count,
                len,
                limit,
            });
        }
        Ok(())
    }

    /// Adds a point; see [`Points::add`]. Refused beyond [`WorldConfig::max_points`].
    pub fn add_point(&mut self, point: Point) -> Result<usize, WorldError> {
        self.check_room(1)?;
        let r = self.points.add(point)?;
        self.islands.invalidate();
        Ok(r)
    }

    /// Adds all of `points` or none; see [`Points::add_all`]. Refused beyond
    /// [`WorldConfig::max_points`].
    pub fn add_points(&mut self, points: &[Point]) -> Result<Range<usize>, WorldError> {
        self.check_room(points.len())?;
        let r = self.points.add_all(points)?;
        self.islands.invalidate();
        Ok(r)
    }

    /// Moves point `i` to `position` (m), keeping its velocity.
    pub fn set_position(&mut self, i: usize, position: Vec2) -> Result<(), WorldError> {
        self.points.set_position(i, position)?;
        self.islands.wake_point(i);
        Ok(())
    }

    /// Sets the velocity of point `i` (m/s).
    pub fn set_velocity(&mut self, i: usize, velocity: Vec2) -> Result<(), WorldError> {
        self.points.set_velocity(i, velocity)?;
        self.islands.wake_point(i);
        Ok(())
    }

    /// Sets the mass of point `i`, or pins it.
    pub fn set_mass(&mut self, i: usize, mass: Mass) -> Result<(), WorldError> {
        self.points.set_mass(i, mass)?;
        self.islands.wake_point(i);
        Ok(())
    }

    /// Sets the radius of point `i` (m).
    pub fn set_radius(&mut self, i: usize, radius: f32) -> Result<(), WorldError> {
        self.points.set_radius(i, radius)?;
        self.islands.wake_point(i);
        Ok(())
    }

    /// Adds `force` (N) to point `i` for the next step.
    pub fn apply_force(&mut self, i: usize, force: Vec2) -> Result<(), WorldError> {
        self.points.apply_force(i, force)?;
        self.forced = true;
        self.islands.wake_point(i);
        Ok(())
    }

    /// Changes the velocity of point `i` at once by `impulse` (N s) over its mass.
    pub fn apply_impulse(&mut self, i: usize, impulse: Vec2) -> Result<(), WorldError> {
        self.points.apply_impulse(i, impulse)?;
        self.islands.wake_point(i);
        Ok(())
    }

    /// Removes points added from index `len` on, to undo a partly built body. Only the
    /// scene builders use this, before any stage refers to the new points.
    #[cfg_attr(not(feature = "constraints"), allow(dead_code))]
    pub(crate) fn truncate_points(&mut self, len: usize) {
        self.points.truncate(len);
        self.islands.invalidate();
    }

    // ----- stages -------------------------------------------------------------------

    /// Adds a stage and returns a typed handle to it. The stage's point indices are
    /// validated against the world's points first; an invalid stage is rejected.
    pub fn add_stage<T: Stage>(&mut self, stage: T) -> Result<StageHandle<T>, WorldError> {
        stage
            .validate(self.points.len())
            .map_err(|source| WorldError::InvalidStage {
                stage: stage.name().to_string(),
                source,
            })?;
        let index = self.stages.len() as u32;
        // Whatever the stage recorded before it joined: every body wakes anyway.
        let mut stage = stage;
        stage.take_edit(&mut |_| {});
        self.stages.push(Entry {
            stage: Box::new(stage),
            quarantined: false,
            couples: false,
        });
        self.rebuild_order();
        self.islands.invalidate();
        self.wake();
        Ok(StageHandle {
            index,
            world: self.id,
            _type: PhantomData,
        })
    }

    fn rebuild_order(&mut self) {
        self.order = (0..self.stages.len() as u32).collect();
        let stages = &self.stages;
        self.order
            .sort_by_key(|&i| stages[i as usize].stage.phase()); // stable
        self.active.reserve(self.order.len());
        self.stats.stages = self
            .order
            .iter()
            .map(|&i| {
                let e = &self.stages[i as usize];
                StageStats {
                    name: e.stage.name().to_string(),
                    phase: e.stage.phase(),
                    active: false,
                    quarantined: e.quarantined,
                    time: Duration::ZERO,
                    max_error: None,
                }
            })
            .collect();
    }

    fn entry<T: Stage>(&self, h: StageHandle<T>) -> Result<usize, WorldError> {
        let i = h.index as usize;
        let ok = h.world == self.id
            && self
                .stages
                .get(i)
                .is_some_and(|e| (&*e.stage as &dyn Any).is::<T>());
        if ok {
            Ok(i)
        } else {
            Err(WorldError::WrongHandle {
                index: i,
                expected: type_name::<T>(),
            })
        }
    }

    /// The stage behind `handle`, read-only.
    pub fn stage<T: Stage>(&self, handle: StageHandle<T>) -> Result<&T, WorldError> {
        let i = self.entry(handle)?;
        let any: &dyn Any = &*self.stages[i].stage;
        Ok(any.downcast_ref::<T>().expect("type checked by entry()"))
    }

    /// Edits the stage behind `handle`. The closure gets the stage and the points (to
    /// validate indices and measure rest lengths against); its error is passed through.
    ///
    /// After the closure the world validates the stage again. The built-in stages check
    /// every index they are given and reject bad ones without changing anything, so with
    /// them this never fails; a user stage that let an invalid index in is quarantined —
    /// skipped by every step, and marked so in [`World::stats`] — until a later edit makes
    /// it valid.
    ///
    /// With sleeping on, the stage says what the edit changed ([`Stage::take_edit`]): the
    /// bodies of the points it concerns wake, and no others, or every body when the stage
    /// cannot say. A call that changed nothing of a stage that can say wakes nothing.
    pub fn edit_stage<T: Stage, R, E>(
        &mut self,
        handle: StageHandle<T>,
        edit: impl FnOnce(&mut T, &Points) -> Result<R, E>,
    ) -> Result<R, WorldError>
    where
        WorldError: From<E>,
    {
        let i = self.entry(handle)?;
        let entry = &mut self.stages[i];
        let any: &mut dyn Any = &mut *entry.stage;
        let stage = any.downcast_mut::<T>().expect("type checked by entry()");
        let result = edit(stage, &self.points);
        let islands = &mut self.islands;
        let changed = entry.stage.take_edit(&mut |i| islands.wake_point(i));
        let check = entry.stage.validate(self.points.len());
        let was_quarantined = std::mem::replace(&mut entry.quarantined, check.is_err());
        let pos = self
            .order
            .iter()
            .position(|&k| k as usize == i)
            .expect("every stage is ordered");
        self.stats.stages[pos].quarantined = entry.quarantined;
        // New or removed couplings, or a stage going into or out of quarantine, change the
        // bodies: they are found again before the next step, and those left as they were
        // keep their sleep.
        match changed {
            Edit::Points if was_quarantined == entry.quarantined => {}
            Edit::Points | Edit::Couplings => self.islands.invalidate(),
            Edit::Everything => {
                self.islands.invalidate();
                self.islands.wake_all();
            }
        }
        if let Err(source) = check {
            return Err(WorldError::InvalidStage {
                stage: entry.stage.name().to_string(),
                source,
            });
        }
        result.map_err(WorldError::from)
    }

    // ----- the step -----------------------------------------------------------------

    /// Advances the world by `dt` seconds (see the type's docs for what a step does).
    ///
    /// Rejected, with nothing changed: `dt` not finite and > 0, or so small that a
    /// substep would be shorter than [`MIN_SUBSTEP`]. Otherwise the step cannot fail: it
    /// never commits a non-finite position (see [`StepStats::repaired_points`]).
    pub fn step(&mut self, dt: f32) -> Result<(), WorldError> {
        self.check_time_step(dt)?;
        self.step_checked(dt);
        Ok(())
    }

    /// Takes the violations out of the world's constraints and contacts without setting
    /// anything in motion: for a world whose bodies start out of shape (links built at
    /// other lengths than their rest lengths, points inside a collider, an area far from
    /// its target). A position-based step turns every correction into velocity, so a
    /// violated start explodes outward at the speed of correction / h; relaxing first
    /// makes the same corrections and keeps every velocity as it was.
    ///
    /// Each of `rounds` rounds is one substep with no motion: every point's displacement
    /// starts at zero, then the world's `iterations` solver iterations of every active
    /// stage of the [`Constraint`](verlet_core::Phase::Constraint) and
    /// [`Contact`](verlet_core::Phase::Contact) phases (drives such as IK are not run,
    /// gravity and forces do nothing), then the positions move by the displacements and
    /// the velocities stay what they were. Compliance is that of a substep of the world's
    /// last step (1/60 s over its substeps before the first step), so soft constraints
    /// relax part of the way each round and rigid ones all of it, as far as the iterations
    /// converge. A large violation may settle in a folded pose rather than the one meant:
    /// a 6 x 6 block (`scene::block`) asked to grow by 30 % relaxes to within 2e-6 m of
    /// every rest length in 20 rounds, but asked to grow by 50 % it folds and keeps links
    /// 0.12 m off, where 20 steps of 1/60 s without gravity get it to 3e-5 m. Every body
    /// wakes. The world's clock does not advance; the stats are not touched; the contact
    /// stages' logs start over, so their contact queries report nothing until the next
    /// step.
    ///
    /// Rejected, with nothing changed: `rounds` outside 1..=[`MAX_ITERATIONS`], or no
    /// memory for a copy of the velocities (it allocates two floats a point).
    ///
    /// ```
    /// use verlet_world::{World, WorldConfig, scene::{self, BlockSpec}};
    /// use verlet_constraints::{DistanceConstraints, Projection};
    /// use verlet_core::math::vec2;
    ///
    /// let mut world = World::new(WorldConfig::default())?;
    /// let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
    /// let block = scene::block(&mut world, links, &BlockSpec::new(vec2(0.0, 0.0), 6, 6))?;
    /// // Every link wants to be 30 % longer than it is.
    /// world.edit_stage(links, |d, _| {
    ///     block.links.clone().try_for_each(|k| {
    ///         let rest = d.rest_length(k).unwrap();
    ///         d.set_rest_length(k, 1.3 * rest)
    ///     })
    /// })?;
    /// let relaxed = world.relax(20)?;
    /// assert!(relaxed.worst_after.unwrap() < 1e-3 * relaxed.worst_before.unwrap());
    /// let corner = block.points.end - 1;
    /// assert_eq!(world.points().velocity(corner), Some(vec2(0.0, 0.0)));
    /// # Ok::<(), verlet_world::WorldError>(())
    /// ```
    pub fn relax(&mut self, rounds: u32) -> Result<Relaxed, WorldError> {
        if !(1..=MAX_ITERATIONS).contains(&rounds) {
            return Err(WorldError::InvalidIterations {
                value: rounds,
                max: MAX_ITERATIONS,
            });
        }
        let n = self.points.len();
        let mut saved = Vec::new();
        saved
            .try_reserve_exact(2 * n)
            .map_err(|_| verlet_core::CoreError::OutOfMemory {
                what: "velocities saved while relaxing",
                count: n,
            })?;
        let worst_before = self.worst_violation();
        self.wake();
        if self.config.sleep.is_some() && self.islands.is_stale() {
            self.build_islands();
        }
        if self.islands.settle() {
            let sleeping = self.islands.sleeping();
            for e in self.stages.iter_mut().filter(|e| e.couples) {
                e.stage.set_sleeping(&sleeping);
            }
        }
        self.active.clear();
        for (pos, &i) in self.order.iter().enumerate() {
            let e = &self.stages[i as usize];
            if !e.quarantined && e.stage.has_work() && e.stage.phase() != Phase::Drive {
                self.active.push(Active {
                    pos,
                    index: i as usize,
                });
            }
        }
        let h = if self.last_h > 0.0 {
            self.last_h
        } else {
            (1.0 / 60.0) / self.config.substeps as f32
        };
        let ctx = StepContext::new(h, 1, self.config.iterations, Vec2::zeros());
        let lone = match &self.active[..] {
            [only] => Some(*only),
            _ => None,
        };
        let mut tally = Tally {
            clock: Clock::new(false),
            repaired: 0,
            iterations_run: 0,
        };
        {
            let s = self.points.slices();
            saved.extend_from_slice(s.vx);
            saved.extend_from_slice(s.vy);
        }
        let mut repaired = 0;
        let s = self.points.slices_mut();
        s.vx.fill(0.0);
        s.vy.fill(0.0);
        for _ in 0..rounds {
            self.begin_substep(&ctx, &mut tally);
            match lone {
                Some(stage) => self.solve_lone(stage, &ctx, &mut tally),
                None => self.solve_iterations(&ctx, None, &mut tally),
            }
            let s = self.points.slices_mut();
            for i in 0..n {
                let (x, y) = (s.x[i] + s.vx[i], s.y[i] + s.vy[i]);
                if x.is_finite() && y.is_finite() {
                    (s.x[i], s.y[i]) = (x, y);
                } else {
                    repaired += 1;
                }
                // The next round starts from rest where this one ended.
                s.vx[i] = 0.0;
                s.vy[i] = 0.0;
            }
        }
        let s = self.points.slices_mut();
        s.vx.copy_from_slice(&saved[..n]);
        s.vy.copy_from_slice(&saved[n..]);
        Ok(Relaxed {
            rounds,
            worst_before,
            worst_after: self.worst_violation(),
            repaired_points: repaired,
        })
    }

    /// The largest [`Stage::max_error`] of the stages that are not drives, on the state
    /// as it is.
    fn worst_violation(&self) -> Option<f32> {
        let slices = self.points.slices();
        self.stages
            .iter()
            .filter(|e| !e.quarantined && e.stage.has_work() && e.stage.phase() != Phase::Drive)
            .filter_map(|e| e.stage.max_error(&slices))
            .reduce(f32::max)
    }

    /// The kinetic and gravitational potential energy of the free points now (see
    /// [`Energy`]), summed in `f64`.
    pub fn energy(&self) -> Energy {
        let s = self.points.slices();
        let g = self.config.gravity;
        let mut e = Energy::default();
        for i in 0..s.len() {
            let w = s.inv_mass[i];
            if w > 0.0 {
                let m = 1.0 / w as f64;
                let (vx, vy) = (s.vx[i] as f64, s.vy[i] as f64);
                e.kinetic += 0.5 * m * (vx * vx + vy * vy);
                e.potential -= m * (g.x as f64 * s.x[i] as f64 + g.y as f64 * s.y[i] as f64);
            }
        }
        e
    }

    /// What is wrong with the world after its last step, with indices: points that are
    /// not finite or that the step held in place, quarantined stages, constraints strained
    /// beyond `check.strain`, and the energy against `check.energy`; also the fastest
    /// point. A frozen world (points held in place every step) and an exploding one
    /// (strained links, energy growing) say so here rather than only in counters. It reads
    /// every point and constraint once, and allocates for what it reports.
    ///
    /// ```
    /// use verlet_world::{HealthCheck, World, WorldConfig, scene::{self, RopeSpec}};
    /// use verlet_constraints::{DistanceConstraints, Projection};
    /// use verlet_core::math::vec2;
    ///
    /// let mut world = World::new(WorldConfig::default())?;
    /// let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
    /// let rope = scene::rope(&mut world, links, &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10))?;
    /// world.step(1.0 / 60.0)?;
    /// assert!(world.health(&HealthCheck::default()).is_healthy());
    /// // A link told to be ten times shorter than it is.
    /// world.edit_stage(links, |d, _| d.set_rest_length(rope.links.start, 0.01))?;
    /// let health = world.health(&HealthCheck::default());
    /// assert_eq!(health.strained[0].constraint, rope.links.start);
    /// assert!(!health.is_healthy());
    /// # Ok::<(), verlet_world::WorldError>(())
    /// ```
    pub fn health(&self, check: &HealthCheck) -> Health {
        let s = self.points.slices();
        let mut health = Health {
            repaired: self.repaired.iter().map(|&i| i as usize).collect(),
            energy: self.energy(),
            ..Health::default()
        };
        for i in 0..s.len() {
            let (x, y, vx, vy) = (s.x[i], s.y[i], s.vx[i], s.vy[i]);
            if !(x.is_finite() && y.is_finite() && vx.is_finite() && vy.is_finite()) {
                health.non_finite.push(i);
                continue;
            }
            let speed = vx.hypot(vy);
            if health.fastest.is_none_or(|(_, v)| speed > v) {
                health.fastest = Some((i, speed));
            }
        }
        for &i in &self.order {
            let e = &self.stages[i as usize];
            if e.quarantined {
                health
                    .quarantined
                    .push((i as usize, e.stage.name().to_string()));
                continue;
            }
            let strained = &mut health.strained;
            e.stage
                .strained(&s, check.strain, &mut |constraint, ratio| {
                    strained.push(Strain {
                        stage: i as usize,
                        constraint,
                        ratio,
                    })
                });
        }
        if let Some(bound) = check.energy {
            let excess = health.energy.total() - (bound.reference + bound.allowance);
            if excess > 0.0 || excess.is_nan() {
                health.energy_excess = Some(excess);
            }
        }
        health
    }

    /// Whether [`World::step`] accepts `dt`: the error it would return, if any.
    pub fn check_time_step(&self, dt: f32) -> Result<(), WorldError> {
        let h = dt / self.config.substeps as f32;
        if dt.is_finite() && dt > 0.0 && h >= MIN_SUBSTEP {
            Ok(())
        } else {
            Err(WorldError::InvalidTimeStep(dt))
        }
    }

    /// [`World::step`] of a `dt` [`World::check_time_step`] accepted.
    fn step_checked(&mut self, dt: f32) {
        let h = dt / self.config.substeps as f32;
        if self.config.sleep.is_some() && self.islands.is_stale() {
            self.build_islands();
        }
        // With every body asleep, the step has nothing to do, unless a stage moves on a
        // clock of its own and may reach one.
        if self.islands.all_asleep()
            && !self
                .stages
                .iter()
                .any(|e| !e.quarantined && e.stage.has_work() && e.stage.keeps_moving())
        {
            self.sleeping_step(dt);
            return;
        }
        if self.islands.settle() {
            let sleeping = self.islands.sleeping();
            for e in self.stages.iter_mut().filter(|e| e.couples) {
                e.stage.set_sleeping(&sleeping);
            }
        }
        #[cfg(feature = "parallel")]
        if self.points.len() >= PARALLEL_MIN_POINTS
            && let Some(pool) = self.pool.take()
        {
            let threads = self.threads;
            pool.install(|| {
                verlet_core::parallel::with_helpers(threads - 1, || self.run_step(dt, h, threads))
            });
            self.pool = Some(pool);
            return;
        }
        self.run_step(dt, h, 1);
    }

    /// Builds the islands from what the stages couple (see [`Sleep`]).
    fn build_islands(&mut self) {
        let stages = &mut self.stages;
        self.islands.build(self.points.len(), |couplings| {
            let mut known = true;
            for e in stages.iter_mut() {
                // Every stage that says what it ties hears what sleeps, even one with no
                // work now (all of its constraints may be asleep). One that cannot say
                // makes the world one island only if it has work: idle, it moves nothing.
                e.couples = !e.quarantined && e.stage.couple(couplings);
                known &= e.couples || e.quarantined || !e.stage.has_work();
            }
            if !known {
                couplings.join_everything();
            }
        });
    }

    /// One step of `substeps` substeps of length `h`: the sequence of the type's docs.
    fn run_step(&mut self, dt: f32, h: f32, threads: u32) {
        let started = self.profiling.then(Instant::now);
        let plan = self.plan_step(dt, h, threads);
        let mut tally = Tally {
            clock: Clock::new(self.profiling),
            repaired: 0,
            iterations_run: 0,
        };
        for substep in 0..plan.substeps {
            let ctx = plan.ctx.at(substep, 0);
            if substep == 0 || !plan.fuse {
                self.predict(&plan, &mut tally);
            }
            self.begin_substep(&ctx, &mut tally);
            match plan.lone {
                Some(stage) => self.solve_lone(stage, &ctx, &mut tally),
                None => {
                    self.solve_iterations(&ctx, plan.tolerance, &mut tally);
                    self.settle_on_contacts(&ctx, &mut tally);
                }
            }
            self.last_h = h;
            let last = substep + 1 == plan.substeps;
            if plan.fuse && !last {
                self.commit_and_predict(&plan, &mut tally);
            } else {
                self.commit(&plan, last, &mut tally);
                self.end_substep(&ctx, &mut tally);
            }
        }
        self.finish_step(&plan, started, tally);
    }

    /// What a step needs to know before its first substep: which stages run, the substep's
    /// context, and which of the fast paths it may take. Marks in the stats which stages
    /// are active.
    fn plan_step(&mut self, dt: f32, h: f32, threads: u32) -> Plan {
        let WorldConfig {
            gravity,
            damping,
            iterations,
            substeps,
            tolerance,
            ..
        } = self.config;
        self.active.clear();
        // While bodies sleep, only the stages that leave them alone run. Another stage can
        // only be there when the world is one island, which sleeps whole: it runs then only
        // because a stage moves on its own clock, and must not move what sleeps.
        let some_asleep = self.islands.sleeping_points() > 0;
        let mut fuse = true;
        for (pos, &i) in self.order.iter().enumerate() {
            let e = &self.stages[i as usize];
            let run = !e.quarantined && e.stage.has_work() && (e.couples || !some_asleep);
            let s = &mut self.stats.stages[pos];
            s.active = run;
            s.time = Duration::ZERO;
            s.max_error = None;
            if run {
                fuse &= !e.stage.has_velocity_work();
                self.active.push(Active {
                    pos,
                    index: i as usize,
                });
            }
        }
        let mut ctx = StepContext::new(h, substeps, iterations, gravity);
        ctx.frame_dt = dt;
        ctx.threads = threads;
        Plan {
            ctx,
            substeps,
            tolerance,
            next: integrate::NextSubstep {
                h,
                gravity,
                damping,
                forces: self.forced,
            },
            fuse,
            lone: match (&self.active[..], tolerance) {
                ([only], None) => Some(*only),
                _ => None,
            },
        }
    }

    /// Integration's first half over the awake points.
    fn predict(&mut self, plan: &Plan, tally: &mut Tally) {
        if self.points.is_empty() {
            return;
        }
        let (h, h_prev, threads) = (plan.ctx.dt, self.last_h, plan.ctx.threads);
        let NextSubstep {
            gravity, damping, ..
        } = plan.next;
        let (points, awake) = (&mut self.points, awake_runs(&self.islands));
        tally.clock.integrate(|| {
            each_run(points, awake, |s, _| {
                predict(s, h, h_prev, gravity, damping, threads);
                0
            })
        });
    }

    /// Every active stage's [`Stage::begin_substep`].
    // Inlined into the step's loop, as when it was their only caller: World::relax
    // calls them too, and the empty step went from 87 to 146 ns (8 substeps) once they
    // were calls.
    #[inline(always)]
    fn begin_substep(&mut self, ctx: &StepContext, tally: &mut Tally) {
        if self.active.is_empty() {
            return;
        }
        let mut view = PointsMut::from_slices(self.points.slices_mut());
        for &Active { pos, index } in &self.active {
            let stage = &mut self.stages[index].stage;
            tally.clock.stage(&mut self.stats.stages[pos], || {
                stage.begin_substep(&mut view, ctx)
            });
        }
    }

    /// The fast path of a world with one active stage and no tolerance to check: nothing
    /// runs between that stage's iterations, so it gets all of them in one call.
    // Inlined into the step's loop, as when it was their only caller: World::relax
    // calls them too, and the empty step went from 87 to 146 ns (8 substeps) once they
    // were calls.
    #[inline(always)]
    fn solve_lone(&mut self, only: Active, ctx: &StepContext, tally: &mut Tally) {
        let mut view = PointsMut::from_slices(self.points.slices_mut());
        let stage = &mut self.stages[only.index].stage;
        let iterations = ctx.iterations;
        tally.clock.stage(&mut self.stats.stages[only.pos], || {
            stage.solve_iterations(&mut view, ctx, iterations)
        });
        tally.iterations_run += iterations;
    }

    /// The substep's iterations: every active stage's [`Stage::solve`] in turn, until the
    /// iterations run out or, with a `tolerance`, every stage's residual is within it.
    // Inlined into the step's loop, as when it was their only caller: World::relax
    // calls them too, and the empty step went from 87 to 146 ns (8 substeps) once they
    // were calls.
    #[inline(always)]
    fn solve_iterations(&mut self, ctx: &StepContext, tolerance: Option<f32>, tally: &mut Tally) {
        if self.active.is_empty() {
            // As if they ran: with a tolerance, no stage is out of it after the first.
            tally.iterations_run += if tolerance.is_some() {
                1
            } else {
                ctx.iterations
            };
            return;
        }
        let mut view = PointsMut::from_slices(self.points.slices_mut());
        for iteration in 0..ctx.iterations {
            let ctx = ctx.at(ctx.substep, iteration);
            for &Active { pos, index } in &self.active {
                let stage = &mut self.stages[index].stage;
                tally
                    .clock
                    .stage(&mut self.stats.stages[pos], || stage.solve(&mut view, &ctx));
            }
            tally.iterations_run += 1;
            if let Some(tol) = tolerance {
                let converged = self.active.iter().all(|a| {
                    let residual = self.stages[a.index].stage.residual(&view);
                    residual.is_none_or(|r| r <= tol)
                });
                if converged {
                    break;
                }
            }
        }
    }

    /// After the iterations: every stage that settles on contacts ([`Stage::settle`]) once
    /// more, told which points the contacts touched ([`Stage::held_points`]).
    fn settle_on_contacts(&mut self, ctx: &StepContext, tally: &mut Tally) {
        let stages = &self.stages;
        let settles = |a: &Active| stages[a.index].stage.settles_on_contacts();
        if !self.active.iter().any(settles) {
            return;
        }
        let (mut held, mut merged) = std::mem::take(&mut self.held_scratch);
        let mut holders = std::mem::take(&mut self.holders);
        held.clear();
        holders.clear();
        for a in &self.active {
            let stage = &mut self.stages[a.index].stage;
            if stage.phase() == verlet_core::Phase::Contact {
                // Only a stage holding points against fixed geometry solves again: a body
                // touching another is not settled.
                let before = held.len();
                stage.held_points(&mut held);
                let fixed = held[before..].iter().any(|h| h.normal != Vec2::zeros());
                if fixed {
                    holders.push(*a);
                }
                merge_held(&mut held, before, &mut merged);
            }
        }
        if !held.is_empty() {
            let mut view = PointsMut::from_slices(self.points.slices_mut());
            let ctx = ctx.at(ctx.substep, ctx.iterations);
            for &Active { pos, index } in &self.active {
                let stage = &mut self.stages[index].stage;
                if stage.settles_on_contacts() {
                    tally.clock.stage(&mut self.stats.stages[pos], || {
                        stage.settle(&mut view, &ctx, &held)
                    });
                }
            }
            // Then the stages that held points solve once more: a point the settling moved
            // into a surface it did not touch comes out, and the contacts keep the last word.
            let ctx = ctx.at(ctx.substep, ctx.iterations + 1);
            for &Active { pos, index } in &holders {
                let stage = &mut self.stages[index].stage;
                tally
                    .clock
                    .stage(&mut self.stats.stages[pos], || stage.solve(&mut view, &ctx));
            }
        }
        (self.held_scratch, self.holders) = ((held, merged), holders);
    }

    /// The fast path of a world no active stage of which has velocity work: this
    /// substep's commit and the next one's prediction, a block of points at a time.
    fn commit_and_predict(&mut self, plan: &Plan, tally: &mut Tally) {
        if self.points.is_empty() {
            return;
        }
        let (h, next, threads) = (plan.ctx.dt, plan.next, plan.ctx.threads);
        let (points, awake) = (&mut self.points, awake_runs(&self.islands));
        let held = &self.held;
        tally.repaired += tally.clock.integrate(|| {
            each_run(points, awake, |s, at| {
                integrate::commit_recording(s, h, false, Some(next), threads, held, at)
            })
        });
    }

    /// Integration's second half over the awake points. Every [`FLUSH_EVERY`] steps the
    /// last commit also flushes values too small to matter.
    fn commit(&mut self, plan: &Plan, last: bool, tally: &mut Tally) {
        if self.points.is_empty() {
            return;
        }
        let (h, threads) = (plan.ctx.dt, plan.ctx.threads);
        let flush = last && self.stats.steps.is_multiple_of(FLUSH_EVERY);
        let (points, awake) = (&mut self.points, awake_runs(&self.islands));
        let held = &self.held;
        tally.repaired += tally.clock.integrate(|| {
            each_run(points, awake, |s, at| {
                integrate::commit_recording(s, h, flush, None, threads, held, at)
            })
        });
    }

    /// Every active stage's [`Stage::end_substep`].
    fn end_substep(&mut self, ctx: &StepContext, tally: &mut Tally) {
        if self.active.is_empty() {
            return;
        }
        let mut view = VelocitiesMut::from_slices(self.points.slices_mut());
        for &Active { pos, index } in &self.active {
            let stage = &mut self.stages[index].stage;
            tally.clock.stage(&mut self.stats.stages[pos], || {
                stage.end_substep(&mut view, ctx)
            });
        }
    }

    /// The points this step held in place, from the commits' record, for
    /// [`World::health`]: a point held in several substeps is listed once. Off the path of
    /// a step that held none.
    #[cold]
    #[inline(never)]
    fn list_repaired(&mut self) {
        self.repaired.clear();
        let held = self.held.indices();
        held.sort_unstable();
        held.dedup();
        self.repaired.extend_from_slice(held);
        held.clear();
    }

    /// After the last substep: forces cleared, the clock advanced, sleep counted, and the
    /// stats written.
    fn finish_step(&mut self, plan: &Plan, started: Option<Instant>, tally: Tally) {
        let dt = plan.ctx.frame_dt;
        if tally.repaired > 0 || !self.repaired.is_empty() {
            self.list_repaired();
        }
        if std::mem::take(&mut self.forced) {
            self.points.clear_forces();
        }
        self.time += dt as f64;
        if let Some(sleep) = self.config.sleep {
            if self.islands.sleeping_points() > 0 {
                // Bodies a stage found disturbed wake, to be stepped from the next step on.
                let islands = &mut self.islands;
                for e in self.stages.iter_mut().filter(|e| e.couples) {
                    e.stage.take_disturbed(&mut |i| islands.wake_point(i));
                }
            }
            // Bodies that met join islands: found again before the next step.
            for e in self.stages.iter_mut().filter(|e| e.couples) {
                if e.stage.recouple() {
                    self.islands.invalidate();
                }
            }
            self.islands
                .count_stillness(self.points.slices_mut(), sleep, dt);
        }
        if self.profiling {
            let slices = self.points.slices();
            for a in &self.active {
                self.stats.stages[a.pos].max_error = self.stages[a.index].stage.max_error(&slices);
            }
        }
        let st = &mut self.stats;
        st.steps += 1;
        st.dt = dt;
        st.substeps = plan.substeps;
        st.iterations = plan.ctx.iterations;
        st.iterations_run = tally.iterations_run;
        st.integrate = tally.clock.integrate;
        st.repaired_points = tally.repaired;
        st.asleep = self.islands.all_asleep();
        st.sleeping_points = self.islands.sleeping_points();
        st.total = started.map_or(Duration::ZERO, |t| t.elapsed());
    }

    /// The step of a sleeping world: the clock advances, nothing else.
    fn sleeping_step(&mut self, dt: f32) {
        self.time += dt as f64;
        if !self.repaired.is_empty() {
            self.list_repaired();
        }
        for s in &mut self.stats.stages {
            s.active = false;
            s.time = Duration::ZERO;
            s.max_error = None;
        }
        let st = &mut self.stats;
        st.steps += 1;
        st.dt = dt;
        st.substeps = self.config.substeps;
        st.iterations = self.config.iterations;
        st.iterations_run = 0;
        st.integrate = Duration::ZERO;
        st.total = Duration::ZERO;
        st.repaired_points = 0;
        st.asleep = true;
        st.sleeping_points = self.points.len();
    }
}

/// Steps every world of `worlds` by `dt`: many small independent worlds (a level's props,
/// a crowd's creatures, a parameter sweep) at once. With the `parallel` feature the worlds
/// are spread over the threads of the current rayon pool (the global one, or the one of an
/// enclosing rayon `ThreadPool::install`); each world is stepped whole on one thread,
/// so the results are bit-identical to stepping the worlds one by one, in any order and at
/// any thread count.
///
/// Rejected, with no world stepped: a `dt` that one of the worlds would reject
/// ([`World::check_time_step`]); the error names the first such world.
///
/// ```
/// use verlet_world::{World, WorldConfig, step_all};
/// use verlet_core::{Point, math::vec2};
///
/// let mut worlds: Vec<World> = (0..100)
///     .map(|k| {
///         let mut w = World::new(WorldConfig::default())?;
///         w.add_point(Point::new(vec2(k as f32, 10.0)))?;
///         Ok(w)
///     })
///     .collect::<Result<_, verlet_world::WorldError>>()?;
/// for _ in 0..60 {
///     step_all(&mut worlds, 1.0 / 60.0)?;
/// }
/// let y = worlds[7].points().position(0).unwrap().y;
/// assert!((y - (10.0 - 0.5 * 9.81)).abs() < 1e-3);
/// # Ok::<(), verlet_world::WorldError>(())
/// ```
pub fn step_all(worlds: &mut [World], dt: f32) -> Result<(), WorldError> {
    for (index, w) in worlds.iter().enumerate() {
        w.check_time_step(dt)
            .map_err(|source| WorldError::InBatch {
                index,
                source: Box::new(source),
            })?;
    }
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        worlds.par_iter_mut().for_each(|w| w.step_checked(dt));
    }
    #[cfg(not(feature = "parallel"))]
    worlds.iter_mut().for_each(|w| w.step_checked(dt));
    Ok(())
}

/// The runs of awake points; `None` while no body sleeps, for all of them.
#[inline]
fn awake_runs(islands: &Islands) -> Option<&[Run]> {
    (islands.sleeping_points() > 0).then(|| islands.awake())
}

/// Calls `f` on the slices of each run of `awake` points in turn (of all of them for
/// `None`), with the index of the run's first point, and sums what it returns.
#[inline]
fn each_run(
    points: &mut Points,
    awake: Option<&[Run]>,
    mut f: impl FnMut(PointSlicesMut<'_>, usize) -> usize,
) -> usize {
    let Some(runs) = awake else {
        return f(points.slices_mut(), 0);
    };
    // The runs are in order and disjoint: each is split off the rest in turn.
    let (mut rest, mut at) = (points.slices_mut(), 0usize);
    let mut sum = 0;
    for &(a, b) in runs {
        let (_, tail) = rest.split_at(a as usize - at);
        let (run, tail) = tail.split_at((b - a) as usize);
        sum += f(run, a as usize);
        (rest, at) = (tail, b as usize);
    }
    sum
}

/// Integration's first half, across threads when the world has them.
#[inline]
fn predict(
    mut points: PointSlicesMut<'_>,
    h: f32,
    h_prev: f32,
    g: Vec2,
    damping: Damping,
    threads: u32,
) {
    #[cfg(feature = "parallel")]
    if threads > 1 {
        return integrate::predict_parallel(&mut points, h, h_prev, g, damping, threads);
    }
    let _ = threads;
    integrate::predict(&mut points, h, h_prev, g, damping)
}

/// A stage that runs this step: where its stats are, and where it is.
#[derive(Clone, Copy)]
struct Active {
    /// Its position in the run order, and so in [`StepStats::stages`].
    pos: usize,
    /// Its index in the world's list of stages.
    index: usize,
}

/// What [`World::plan_step`] settled for the substeps of a step.
struct Plan {
    /// The substep's context (its substep and iteration numbers set as it runs).
    ctx: StepContext,
    substeps: u32,
    tolerance: Option<f32>,
    /// Every substep's prediction, as the fused commit hands it on.
    next: NextSubstep,
    /// No active stage has velocity work: each commit and the next prediction go through
    /// the points together ([`World::commit_and_predict`]).
    fuse: bool,
    /// The only active stage, when there is no tolerance to check between iterations
    /// ([`World::solve_lone`]).
    lone: Option<Active>,
}

/// What the substeps of a step add up.
struct Tally {
    clock: Clock,
    repaired: usize,
    iterations_run: u32,
}

/// Times closures into the stats when profiling is on; runs them bare when it is off.
struct Clock {
    on: bool,
    integrate: Duration,
}

impl Clock {
    fn new(on: bool) -> Self {
        Clock {
            on,
            integrate: Duration::ZERO,
        }
    }

    #[inline]
    fn integrate<R>(&mut self, f: impl FnOnce() -> R) -> R {
        if self.on {
            let t = Instant::now();
            let r = f();
            self.integrate += t.elapsed();
            r
        } else {
            f()
        }
    }

    #[inline]
    fn stage(&self, stats: &mut StageStats, f: impl FnOnce()) {
        if self.on {
            let t = Instant::now();
            f();
            stats.time += t.elapsed();
        } else {
            f()
        }
    }
}

/// The order the settling stages read held points in: by point, then normal, the same
/// whatever order the stages found them in.
fn held_key(h: &Held) -> (u32, u32, u32) {
    (h.point, h.normal.x.to_bits(), h.normal.y.to_bits())
}

/// Merges the run `held[from..]` a stage just appended into the sorted `held[..from]`:
/// one pass when the run came in order of point, as the built-in stages give it, a sort of
/// the run first when not. The result is the sort of the whole list by [`held_key`].
fn merge_held(held: &mut Vec<Held>, from: usize, scratch: &mut Vec<Held>) {
    let run = &mut held[from..];
    if !run.is_sorted_by_key(held_key) {
        run.sort_unstable_by_key(held_key);
    }
    if from == 0 || from == held.len() || held_key(&held[from - 1]) <= held_key(&held[from]) {
        return;
    }
    let (before, run) = held.split_at(from);
    verlet_core::math::merge_by_key(before, run, held_key, scratch);
    std::mem::swap(held, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs in order of point are merged, runs out of order sorted first; either way the
    /// list ends as the sort of the whole by point, then normal.
    #[test]
    fn held_points_merge_to_the_sort_of_the_whole() {
        let h = |point: u32, x: f32| Held {
            point,
            normal: Vec2::new(x, 0.0),
        };
        let runs: [&[Held]; 4] = [
            &[h(1, 0.0), h(4, 1.0), h(9, 0.0)],
            &[h(0, 1.0), h(4, 0.0), h(4, 1.0), h(12, 1.0)],
            &[h(7, 0.0), h(2, 1.0), h(3, 0.0)],
            &[],
        ];
        let (mut held, mut scratch) = (Vec::new(), Vec::new());
        for run in runs {
            let from = held.len();
            held.extend_from_slice(run);
            merge_held(&mut held, from, &mut scratch);
        }
        let mut sorted: Vec<Held> = runs.concat();
        sorted.sort_by_key(held_key);
        assert_eq!(held, sorted);
    }
}
