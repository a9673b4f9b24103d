//! The error type of verlet-core.

use thiserror::Error;

/// Why a call into verlet-core was rejected.
///
/// Every variant names the offending value or index. A call that returns an error has
/// changed nothing.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A position, velocity, force or impulse component was NaN or infinite.
    #[error("{what} of point {index} is not finite: ({x}, {y})")]
    NonFiniteVector {
        /// Which quantity: "position", "velocity", "force" or "impulse".
        what: &'static str,
        /// The point's index (the index it would have had, for a point being added).
        index: usize,
        /// The x component as given.
        x: f32,
        /// The y component as given.
        y: f32,
    },
    /// A mass was zero, negative or not finite. Use [`Mass::Pinned`](crate::Mass::Pinned)
    /// for an immovable point.
    #[error("mass of point {index} must be finite and > 0 kg (or the point pinned), got {mass}")]
    InvalidMass {
        /// The point's index.
        index: usize,
        /// The mass as given, in kg.
        mass: f32,
    },
    /// A radius was negative or not finite.
    #[error("radius of point {index} must be finite and >= 0 m, got {radius}")]
    InvalidRadius {
        /// The point's index.
        index: usize,
        /// The radius as given, in m.
        radius: f32,
    },
    /// A point index did not name a point of the storage.
    #[error("{what} refers to point {index}, but there are only {len} points")]
    PointOutOfRange {
        /// What held the index, e.g. "distance constraint 3".
        what: String,
        /// The index as given.
        index: usize,
        /// How many points the storage holds.
        len: usize,
    },
    /// The storage would hold more points than a `u32` index can name.
    #[error("point storage is full: at most {max} points")]
    TooManyPoints {
        /// The largest number of points a storage can hold.
        max: usize,
    },
    /// The allocator could not give room for a request: memory is exhausted, or the request
    /// is larger than an allocation can be. Nothing was added.
    #[error("could not reserve memory for {count} more {what}")]
    OutOfMemory {
        /// What was being stored, e.g. "points".
        what: &'static str,
        /// How many more were asked for.
        count: usize,
    },
    /// A damping rate was negative or not finite.
    #[error("damping rate must be finite and >= 0 per second, got {0}")]
    InvalidDampingRate(f32),
    /// A per-step damping factor was outside (0, 1] or its step length was not > 0.
    #[error("damping factor must be in (0, 1] per step of dt > 0 s, got {factor} per {dt} s")]
    InvalidDampingFactor {
        /// The velocity factor per step as given.
        factor: f32,
        /// The step length as given, in s.
        dt: f32,
    },
    /// A saved state does not fit the receiver: it is truncated, corrupt, or of a stage or
    /// world of another structure ([`crate::snapshot`]).
    #[error("the saved state of {what} does not fit: {why}")]
    BadState {
        /// What was being read, e.g. "distance rest lengths".
        what: String,
        /// Why it does not fit.
        why: String,
    },
    /// A stage cannot save its state ([`crate::Stage::save_state`] is not implemented).
    #[error("stage {stage:?} cannot save or restore its state")]
    NoState {
        /// The stage's name.
        stage: String,
    },
}
