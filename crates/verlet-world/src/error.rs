//! The error type of verlet-world.

use thiserror::Error;
use verlet_core::CoreError;

/// Why a world call was rejected. A call that returns an error has left the world as it was.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum WorldError {
    /// A step length was not finite and > 0, or so small that a substep underflows.
    #[error("time step must be finite and > 0 s (with substeps of at least 1e-9 s), got {0} s")]
    InvalidTimeStep(f32),
    /// A substep count was 0 or above [`MAX_SUBSTEPS`](crate::MAX_SUBSTEPS).
    #[error("substeps must be in 1..={max}, got {value}")]
    InvalidSubsteps {
        /// The count as given.
        value: u32,
        /// The largest accepted count.
        max: u32,
    },
    /// An iteration count was 0 or above [`MAX_ITERATIONS`](crate::MAX_ITERATIONS).
    #[error("iterations must be in 1..={max}, got {value}")]
    InvalidIterations {
        /// The count as given.
        value: u32,
        /// The largest accepted count.
        max: u32,
    },
    /// An early-out tolerance was not finite and > 0.
    #[error("tolerance must be finite and > 0 m, got {0}")]
    InvalidTolerance(f32),
    /// A sleep speed, time or jitter was not finite and >= 0.
    #[error(
        "sleep speed, time and jitter must be finite and >= 0, got {speed} m/s for {time} s, {jitter} m"
    )]
    InvalidSleep {
        /// The speed as given (m/s).
        speed: f32,
        /// The time as given (s).
        time: f32,
        /// The jitter as given (m).
        jitter: f32,
    },
    /// A thread count was 0, above the limit, or above 1 without the `parallel` feature.
    #[error("threads must be in 1..={max} (1 without the `parallel` feature), got {value}")]
    InvalidThreads {
        /// The count as given.
        value: u32,
        /// The largest accepted count.
        max: u32,
    },
    /// [`step_all`](crate::step_all) was refused by one of its worlds, and stepped none.
    #[error("world {index} of the batch refused the step: {source}")]
    InBatch {
        /// The position of the first world that refused, in the slice.
        index: usize,
        /// Why it refused.
        source: Box<WorldError>,
    },
    /// The thread pool could not be built.
    #[error("could not start the thread pool: {0}")]
    ThreadPool(String),
    /// Gravity was not finite.
    #[error("gravity must be finite, got ({x}, {y})")]
    NonFiniteGravity {
        /// The x component as given.
        x: f32,
        /// The y component as given.
        y: f32,
    },
    /// A scene description held a value out of range.
    #[error("scene parameter {what} is out of range: {value}")]
    InvalidScene {
        /// The parameter, e.g. "rope segments".
        what: &'static str,
        /// The value as given, printed.
        value: String,
    },
    /// A request would take the world past one of its limits ([`WorldConfig::max_points`](crate::WorldConfig::max_points)).
    #[error(
        "{requested} more {what} would pass the limit of {limit} (the world has {len}); raise WorldConfig::max_points for bigger scenes"
    )]
    LimitExceeded {
        /// What the limit counts: "points".
        what: &'static str,
        /// How many more were asked for (`usize::MAX` for a count too large to compute).
        requested: usize,
        /// How many the world holds now.
        len: usize,
        /// The limit.
        limit: usize,
    },
    /// A stage handle named no stage of this world, or a stage of another type.
    #[error("stage handle {index} does not name a stage of type {expected} in this world")]
    WrongHandle {
        /// The handle's index.
        index: usize,
        /// The type the handle expected.
        expected: &'static str,
    },
    /// A stage failed validation: it refers to points the world does not have. When this
    /// comes back from an edit, the stage is quarantined (skipped by every step) until an
    /// edit makes it valid again.
    #[error("stage '{stage}' is invalid: {source}")]
    InvalidStage {
        /// The stage's name.
        stage: String,
        /// What validation found.
        source: CoreError,
    },
    /// Bytes that are not a whole, undamaged snapshot, or a snapshot of another world
    /// ([`crate::Snapshot`]).
    #[error("bad snapshot: {0}")]
    BadSnapshot(String),
    /// A point-level error.
    #[error(transparent)]
    Point(#[from] CoreError),
    /// A constraint-level error.
    #[cfg(feature = "constraints")]
    #[error(transparent)]
    Constraint(#[from] verlet_constraints::ConstraintError),
    /// A collision-level error.
    #[cfg(feature = "collide")]
    #[error(transparent)]
    Collide(#[from] verlet_collide::CollideError),
    /// An inverse-kinematics error.
    #[cfg(feature = "ik")]
    #[error(transparent)]
    Ik(#[from] verlet_ik::IkError),
    /// An error from a user's own stage.
    #[error(transparent)]
    Custom(#[from] Box<dyn std::error::Error + Send + Sync>),
}
