//! The error type of verlet-constraints.

use thiserror::Error;
use verlet_core::CoreError;

/// Why a constraint call was rejected. A call that returns an error changed nothing.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ConstraintError {
    /// A point index did not name a point.
    #[error("point {index} does not exist: there are {len} points")]
    PointOutOfRange {
        /// The index as given.
        index: usize,
        /// How many points there are.
        len: usize,
    },
    /// A distance constraint joined a point to itself.
    #[error("a distance constraint needs two different points, got point {0} twice")]
    SamePoint(usize),
    /// A rest length was negative or not finite.
    #[error("rest length must be finite and >= 0 m, got {0}")]
    InvalidRestLength(f32),
    /// A PBD stiffness was outside [0, 1].
    #[error("PBD stiffness must be in [0, 1], got {0}")]
    InvalidStiffness(f32),
    /// A compliance was negative or not finite.
    #[error("compliance must be finite and >= 0, got {0}")]
    InvalidCompliance(f32),
    /// A polygon had fewer than three points.
    #[error("a polygon needs at least 3 points, got {0}")]
    PolygonTooSmall(usize),
    /// A polygon named the same point twice.
    #[error("polygon names point {index} twice (at positions {first} and {second})")]
    RepeatedPoint {
        /// The repeated point index.
        index: usize,
        /// Where it first appears in the polygon.
        first: usize,
        /// Where it appears again.
        second: usize,
    },
    /// A polygon measured at rest had no positive area: it is wound clockwise or collapsed.
    #[error(
        "polygon area at rest is {0} m^2: list its points counter-clockwise, or give a target area"
    )]
    NotCounterClockwise(f32),
    /// A target area was negative or not finite.
    #[error("target area must be finite and >= 0 m^2, got {0}")]
    InvalidArea(f32),
    /// A link would close a loop in a set solved by the direct solver.
    #[error(
        "a link from point {a} to point {b} would close a loop: the direct solver takes chains and trees only"
    )]
    ClosesLoop {
        /// One end of the refused link.
        a: usize,
        /// The other end.
        b: usize,
    },
    /// A constraint index did not name a constraint.
    #[error("constraint {index} does not exist: there are {len}")]
    ConstraintOutOfRange {
        /// The index as given.
        index: usize,
        /// How many constraints there are.
        len: usize,
    },
    /// A limit link's range was not `0 <= min <= max` with `min` finite.
    #[error("a limit link needs 0 <= min <= max (m) with min finite, got min {min} and max {max}")]
    InvalidLimits {
        /// The shortest length given.
        min: f32,
        /// The longest length given.
        max: f32,
    },
    /// A break force was not finite and > 0.
    #[error("break force must be finite and > 0 N, got {0}")]
    InvalidBreakForce(f32),
    /// A rest angle was outside [-pi, pi].
    #[error("rest angle must be in [-pi, pi] rad, got {0}")]
    InvalidAngle(f32),
    /// A bend measured at rest had a segment of zero length: no angle to measure.
    #[error(
        "the bend at point {b} between points {a} and {c} has a segment of zero length: give a rest angle or move the points apart"
    )]
    DegenerateBend {
        /// The first point.
        a: usize,
        /// The joint.
        b: usize,
        /// The last point.
        c: usize,
    },
    /// A gas parameter was out of range.
    #[error("gas {what} out of range: {value}")]
    InvalidGas {
        /// Which parameter, with its unit.
        what: &'static str,
        /// The value given.
        value: f32,
    },
    /// A shape-matching frequency was not > 0.
    #[error("shape-matching frequency must be > 0 Hz (infinity is rigid), got {0}")]
    InvalidFrequency(f32),
    /// A shape's points were all in one place at rest: no shape to match.
    #[error("the {0} points of a shape are all in one place: no rest shape to match")]
    DegenerateShape(usize),
    /// A handle's target was not finite.
    #[error("handle target must be finite, got ({x}, {y})")]
    InvalidTarget {
        /// x as given.
        x: f32,
        /// y as given.
        y: f32,
    },
    /// A handle index named no handle that holds a point (never grabbed, or released).
    #[error("handle {0} holds no point: it was released or never grabbed")]
    NotHeld(usize),
    /// A point-level error, passed through.
    #[error(transparent)]
    Core(#[from] CoreError),
}
