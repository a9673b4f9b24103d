//! verlet-collide: collisions of points (with radius) against the environment — planes,
//! and any parry2d shape, static or kinematic — with restitution, Coulomb friction and no
//! tunnelling.
//!
//! ```
//! use verlet_collide::{Collider, Colliders, Material, parry::shape::SharedShape};
//! use verlet_core::{Damping, Point, Points, PointStorage, PointsMut, Stage, StepContext,
//!     VelocitiesMut, integrate, math::{Isometry2, vec2}};
//!
//! // A ball of radius 0.1 m thrown at 20 m/s straight down at a segment of no thickness,
//! // at 60 Hz with a single substep: it moves 33 cm per step, yet never passes through.
//! let mut points = Points::new();
//! let ball = points.add(Point::new(vec2(0.0, 1.0)).with_radius(0.1).with_velocity(vec2(0.0, -20.0)))?;
//! let mut level = Colliders::new();
//! let floor = level.add(
//!     Collider::new(SharedShape::segment([-1.0, 0.0].into(), [1.0, 0.0].into()), Isometry2::identity())?
//!         .with_material(Material::new(0.5)?.with_friction(0.6, 0.4)?),
//! );
//!
//! let (h, g) = (1.0 / 60.0, vec2(0.0, -9.81));
//! let ctx = StepContext::new(h, 1, 2, g);
//! let mut lowest = f32::MAX;
//! for step in 0..120 {
//!     integrate::predict(&mut points, h, if step == 0 { 0.0 } else { h }, g, Damping::NONE);
//!     let mut view = PointsMut::from_slices(points.slices_mut());
//!     level.begin_substep(&mut view, &ctx);
//!     for iteration in 0..2 {
//!         level.solve(&mut view, &ctx.at(0, iteration));
//!     }
//!     integrate::commit(&mut points, h);
//!     level.end_substep(&mut VelocitiesMut::from_slices(points.slices_mut()), &ctx);
//!     lowest = lowest.min(points.position(ball).unwrap().y);
//!     if step == 2 {
//!         // The step it landed in: the contact, with its normal, is there for the game.
//!         assert_eq!(level.contacts_with(floor).next().unwrap().normal, vec2(0.0, 1.0));
//!     }
//! }
//! assert!(lowest > 0.1 - 1e-4, "it stayed on top: {lowest}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! In a [`World`](https://docs.rs/verlet-world) the stages are simply added:
//! `world.add_stage(level)?` and the world runs the calls above in its step.
//!
//! # The pieces
//!
//! - [`Planes`] ([`plane`]): half-planes by signed distance; a half-plane cannot be
//!   tunnelled through.
//! - [`Colliders`] ([`shape`]): parry2d shapes at isometries, static or kinematic, behind a
//!   BVH broadphase, with the swept path of each point tested so nothing passes through a
//!   thin shape. The module's docs explain the broadphase and the tunnelling test.
//! - [`Bodies`] ([`body`]): soft bodies against each other — the points of each body
//!   against the edges of the others (and, where asked, of its own), behind a uniform grid
//!   rebuilt each step. Its module's docs explain how a contact between two bodies keeps
//!   momentum and why the stage lives in this layer.
//! - [`Material`] ([`material`]): restitution and static and kinetic friction, shared by
//!   all three; two bodies' materials mix by [`Material::combine`].
//! - [`Contact`] ([`contact`]): what a game can ask of each stage — which points touched
//!   which collider (or body) during the last step, with normal, depth and force. The
//!   module's docs explain why friction is applied in position space and restitution at
//!   the velocity level.
//!
//! All three stages run in [`Phase::Contact`](verlet_core::Phase::Contact), last in every
//! iteration, so each iteration ends with the points outside the geometry. None ever
//! moves a pinned point, allocates in a step once its buffers have grown, or fails: bad
//! input is rejected when it is given, with a [`CollideError`] naming the value.

#![deny(missing_docs)]

pub mod body;
pub mod contact;
pub mod error;
mod grid;
pub mod material;
pub mod plane;
pub mod shape;

/// parry2d, re-exported: its points and isometries are nalgebra 0.34's, the same types as
/// verlet's own.
pub use parry2d as parry;

pub use body::{Bodies, DEFAULT_PUSH_SPEED, Outline, Touching};
pub use contact::{Contact, Contacts, SLIP_LENGTH};
pub use error::CollideError;
pub use material::Material;
pub use plane::{Plane, Planes};
pub use shape::{Collider, Colliders, DEFAULT_SKIN, Motion};

/// The default contact margin of both stages, in m (see [`Colliders::with_margin`]).
pub const DEFAULT_MARGIN: f32 = 0.01;

fn check_distance(what: &'static str, value: f32) -> Result<f32, CollideError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CollideError::InvalidDistance { what, value })
    }
}

/// A repeatable stream of numbers in [0, 1] from `seed` (xorshift), for the tests.
#[cfg(test)]
pub(crate) fn uniform(mut seed: u32) -> impl FnMut() -> f32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed as f32 / u32::MAX as f32
    }
}
