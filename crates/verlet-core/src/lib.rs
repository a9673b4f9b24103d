//! verlet-core: the points, the integrator and the stage trait that every verlet layer
//! shares.
//!
//! ```
//! use verlet_core::{Damping, Point, Points, integrate, math::vec2};
//!
//! // A ball thrown at 3 m/s, stepped at 60 Hz for one second.
//! let mut points = Points::new();
//! let ball = points.add(Point::new(vec2(0.0, 0.0)).with_velocity(vec2(3.0, 3.0)))?;
//! let (h, g) = (1.0 / 60.0, vec2(0.0, -9.81));
//! let mut h_prev = 0.0;
//! for _ in 0..60 {
//!     integrate::predict(&mut points, h, h_prev, g, Damping::NONE);
//!     // ... solver stages correct the displacements here ...
//!     integrate::commit(&mut points, h);
//!     h_prev = h;
//! }
//! let x = points.position(ball).unwrap();
//! // Verlet is exact for constant acceleration: x = v0 t + g t^2 / 2.
//! assert!((x.x - 3.0).abs() < 1e-4 && (x.y - (3.0 - 0.5 * 9.81)).abs() < 1e-4);
//! # Ok::<(), verlet_core::CoreError>(())
//! ```
//!
//! # The design, and why
//!
//! **Structure of arrays.** [`Points`] keeps each component of each quantity in its own
//! `f32` array. Integration is a vectorised sweep; a distance constraint reads four
//! floats of position and two of inverse mass and touches nothing else. The
//! [`PointStorage`] trait hands all the arrays out in one borrow, disjoint, so solver code
//! reads masses while it writes positions without fighting the borrow checker, and a game
//! with particle arrays of its own can implement it and use every stage on them. Each array
//! is a [`column::Column`], which starts on a cache line whatever the heap did before.
//!
//! **Summed-form Verlet.** The state is position plus displacement rather than position
//! plus previous position (see [`points`] for the reasoning): the same scheme, with the
//! rounding moved where it does no harm, so a rope 1 km from the origin behaves like one at
//! the origin.
//!
//! **Stages, not constraint objects.** A [`Stage`] owns a whole set of constraints as arrays
//! and solves them in one call: dynamic dispatch once per stage per iteration, never per
//! constraint. Layers (distance and area constraints, collisions, inverse kinematics) and
//! a user's own crate all implement the same trait and plug into the world the same way.
//! Each substep calls [`Stage::begin_substep`] (reset multipliers, read start-of-substep
//! gradients), [`Stage::solve`] once per iteration, and [`Stage::end_substep`]
//! (velocity-level work), so PBD, XPBD and SHAKE-style projections all fit. Two optional
//! methods let a world do less: [`Stage::has_velocity_work`] (without it anywhere, a
//! substep's commit and the next prediction share one pass) and
//! [`Stage::solve_iterations`] (a world's only stage gets all of a substep's iterations
//! at once). Two more let bodies sleep apart: [`Stage::couple`] says which points a stage
//! ties together, so that a world can tell its bodies ([`island`]) apart, and
//! [`Stage::set_sleeping`] tells the stage which of them sleep.
//!
//! **Damping per second.** [`Damping`] is a rate, so one setting decays the same amount per
//! second at any frame rate.
//!
//! **Validate at the door.** Every mutation checks its input and returns a
//! [`CoreError`] naming what is wrong, leaving the storage unchanged; the integrator
//! itself never fails and never commits a non-finite position.
//!
//! Conventions: metres, kilograms, seconds; +y up; counter-clockwise is positive.

#![deny(missing_docs)]

pub mod column;
pub mod damping;
pub mod error;
pub mod integrate;
pub mod island;
pub mod math;
#[cfg(feature = "parallel")]
pub mod parallel;
pub mod points;
pub mod snapshot;
pub mod stage;

pub use damping::Damping;
pub use error::CoreError;
pub use math::Vec2;
pub use points::{
    MAX_POINTS, Mass, Point, PointSlices, PointSlicesMut, PointStorage, Points, PointsMut,
    PointsParts, VelocitiesMut,
};
pub use stage::{Held, Phase, Stage, StepContext, check_indices};

/// nalgebra, re-exported so users get the exact version verlet (and parry2d) use.
pub use nalgebra as na;
