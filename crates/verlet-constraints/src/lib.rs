//! verlet-constraints: distance constraints, area-preserving polygons and tethers, and the
//! catalogue of bends, rods, limit links that slacken or tear, balloons of gas, shape
//! matching and drag handles; each set a solver stage over the shared points.
//!
//! | kind | stage | for | unit of compliance |
//! |---|---|---|---|
//! | [`Link`] | [`DistanceConstraints`] | ropes, cloth, skins, skeletons | m/N |
//! | [`Area`] | [`AreaConstraints`] | jelly blobs that keep their area | m^3/N |
//! | tether | [`Tethers`] | bodies hung from pins that must not sag | rigid |
//! | [`Bend`] | [`BendConstraints`] | bending over a network: cloth, a spine | rad/(N m) |
//! | a rope of links and bends | [`Rods`] | ropes that bend but do not stretch, beams | m/N, rad/(N m) |
//! | [`Limit`] | [`LimitLinks`] | ropes with slack, spacers, links that tear | m/N |
//! | [`Gas`] | [`Balloons`] | balloons that inflate and deflate, `P = n R T / A` | (a pressure law) |
//! | [`Match`] | [`ShapeMatching`] | jelly that keeps its shape, whole or in clusters | a frequency, Hz |
//! | [`Handle`] | [`Handles`] | a mouse or a hand dragging a point | m/N |
//!
//! ```
//! use verlet_constraints::{Area, AreaConstraints, DistanceConstraints, Link, Projection};
//! use verlet_core::{Damping, Point, Points, Stage, StepContext, PointsMut, integrate, math::vec2};
//!
//! // A pendulum: a pinned anchor and a 1 kg bob on a rigid 1 m link, started sideways.
//! let mut points = Points::new();
//! let anchor = points.add(Point::new(vec2(0.0, 0.0)).pinned())?;
//! let bob = points.add(Point::new(vec2(1.0, 0.0)))?;
//! let mut links = DistanceConstraints::new(Projection::Xpbd);
//! links.add(&points, anchor, bob, Link::rigid())?;
//!
//! let (h, g) = (1.0 / 240.0, vec2(0.0, -9.81));
//! for step in 0..240 {
//!     let ctx = StepContext::new(h, 1, 4, g);
//!     integrate::predict(&mut points, h, if step == 0 { 0.0 } else { h }, g, Damping::NONE);
//!     let mut view = PointsMut::from_slices(verlet_core::PointStorage::slices_mut(&mut points));
//!     links.begin_substep(&mut view, &ctx);
//!     for it in 0..4 {
//!         links.solve(&mut view, &ctx.at(0, it));
//!     }
//!     integrate::commit(&mut points, h);
//! }
//! let length = points.position(bob).unwrap().norm();
//! assert!((length - 1.0).abs() < 1e-4, "the link held: {length}");
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```
//!
//! The world (`verlet-world`) runs this loop for you, with every stage in order; the
//! example spells it out to show that a stage needs nothing but `verlet-core`.
//!
//! # Choosing a projection
//!
//! Every set takes a [`Projection`]: [`Projection::Xpbd`] (the default) gives stiffness in
//! physical units that holds at any iteration count and frame rate, and reports forces;
//! [`Projection::Pbd`] is the classic projection with a stiffness in [0, 1], kept so the two
//! can be compared on the same scene.

#![deny(missing_docs)]

pub mod bend;
pub mod chain;
pub mod colour;
pub mod distance;
pub mod error;
pub mod gas;
mod group;
pub mod handle;
mod kernel;
mod lanes;
pub mod limit;
pub mod matching;
pub mod mesh;
pub mod pressure;
pub mod projection;
pub mod rod;
pub mod tether;

pub use bend::{Bend, BendConstraints};
pub use chain::Solver;
pub use distance::{DistanceConstraints, Link};
pub use error::ConstraintError;
pub use gas::{Balloons, Gas};
pub use handle::{Handle, Handles};
pub use limit::{Broken, Limit, LimitLinks};
pub use matching::{Match, ShapeMatching};
pub use pressure::{Area, AreaConstraints};
pub use projection::Projection;
pub use rod::Rods;
pub use tether::Tethers;
