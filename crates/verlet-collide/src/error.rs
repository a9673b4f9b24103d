//! The error type of verlet-collide.

use thiserror::Error;

/// Why a collision call was rejected. A call that returns an error changed nothing.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CollideError {
    /// A plane normal was zero, subnormal or not finite.
    #[error("plane normal must be finite and non-zero, got ({x}, {y})")]
    InvalidNormal {
        /// The x component as given.
        x: f32,
        /// The y component as given.
        y: f32,
    },
    /// A point, offset or velocity was not finite.
    #[error("{what} must be finite, got {value}")]
    NonFinite {
        /// What was given: "plane point", "collider linear velocity", ...
        what: &'static str,
        /// The offending value (the first non-finite component).
        value: f32,
    },
    /// An isometry had a non-finite translation or a rotation that is not a finite unit
    /// complex number.
    #[error(
        "collider pose must be a finite isometry, got translation ({x}, {y}), rotation ({re}, {im})"
    )]
    InvalidPose {
        /// The translation's x (m) as given.
        x: f32,
        /// The translation's y (m) as given.
        y: f32,
        /// The rotation's real part (the cosine of the angle) as given.
        re: f32,
        /// The rotation's imaginary part (the sine of the angle) as given.
        im: f32,
    },
    /// A shape's bounding box was not finite (a NaN or infinite radius, extent or vertex).
    #[error(
        "{kind} shape must have finite geometry, got bounds ({min_x}, {min_y})..({max_x}, {max_y})"
    )]
    InvalidShape {
        /// The shape's parry type, e.g. "Ball".
        kind: String,
        /// The local bounding box's lower x (m).
        min_x: f32,
        /// The local bounding box's lower y (m).
        min_y: f32,
        /// The local bounding box's upper x (m).
        max_x: f32,
        /// The local bounding box's upper y (m).
        max_y: f32,
    },
    /// A restitution coefficient was outside [0, 1].
    #[error("restitution must be in [0, 1], got {0}")]
    InvalidRestitution(f32),
    /// A friction coefficient was negative or not finite.
    #[error("friction coefficient must be finite and >= 0, got {0}")]
    InvalidFriction(f32),
    /// The kinetic friction coefficient exceeded the static one.
    #[error(
        "kinetic friction ({kinetic}) must not exceed static friction ({static_friction}): a sliding contact cannot grip harder than a resting one"
    )]
    KineticAboveStatic {
        /// The static coefficient as given.
        static_friction: f32,
        /// The kinetic coefficient as given.
        kinetic: f32,
    },
    /// A velocity threshold was negative or not finite.
    #[error("restitution threshold must be finite and >= 0 m/s, got {0}")]
    InvalidThreshold(f32),
    /// A distance setting (margin, skin) was negative or not finite.
    #[error("{what} must be finite and >= 0 m, got {value}")]
    InvalidDistance {
        /// Which setting: "contact margin", "contact skin".
        what: &'static str,
        /// The value as given (m).
        value: f32,
    },
    /// A plane index did not name a plane.
    #[error("plane {index} does not exist: there are {len}")]
    PlaneOutOfRange {
        /// The index as given.
        index: usize,
        /// How many planes there are.
        len: usize,
    },
    /// A collider index did not name a collider.
    #[error("collider {index} does not exist: there are {len}")]
    ColliderOutOfRange {
        /// The index as given.
        index: usize,
        /// How many colliders there are.
        len: usize,
    },
    /// A push speed was not finite and > 0.
    #[error("push speed must be finite and > 0 m/s, got {0}")]
    InvalidPushSpeed(f32),
    /// A point index did not name a point of the storage.
    #[error("point {index} does not exist: there are {len}")]
    PointOutOfRange {
        /// The index as given.
        index: usize,
        /// How many points there are.
        len: usize,
    },
    /// A point was given to a body twice, or to a second body.
    #[error("point {point} is already in body {body}: a point belongs to one body, once")]
    PointInTwoBodies {
        /// The point's index.
        point: usize,
        /// The body that holds it (the one being built, if named twice).
        body: usize,
    },
    /// A body had fewer points than its outline needs.
    #[error(
        "a body outlined {outline:?} needs more than {points} points (closed 3, open 2, points 1)"
    )]
    BodyTooSmall {
        /// The outline asked for.
        outline: crate::Outline,
        /// How many points were given.
        points: usize,
    },
    /// A closed body's ring was clockwise, flat or not finite.
    #[error("a closed body's ring must be counter-clockwise with positive area, got area {0} m^2")]
    NotCounterClockwise(f32),
    /// A body index did not name a body.
    #[error("body {index} does not exist: there are {len}")]
    BodyOutOfRange {
        /// The index as given.
        index: usize,
        /// How many bodies there are.
        len: usize,
    },
    /// A velocity was given to a static collider.
    #[error("collider {index} is static: only a kinematic collider has a velocity")]
    NotKinematic {
        /// The collider's index.
        index: usize,
    },
}

/// The first non-finite component of `(x, y)`, for [`CollideError::NonFinite`].
pub(crate) fn first_non_finite(x: f32, y: f32) -> f32 {
    if x.is_finite() { y } else { x }
}
