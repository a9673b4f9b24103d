//! verlet-world: the orchestrator. A [`World`] owns the points and the solver stages and runs
//! the step; [`scene`] builds the canonical bodies.
//!
//! ```
//! # #[cfg(feature = "constraints")] {
//! use verlet_constraints::{DistanceConstraints, Projection};
//! use verlet_core::math::vec2;
//! use verlet_world::{World, WorldConfig, scene::{self, RopeSpec}};
//!
//! // A 2 m rope of 20 links, pinned at one end, dropped from horizontal.
//! let mut world = World::new(WorldConfig::default())?;
//! world.set_profiling(true); // time and worst error per stage in the stats
//! let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
//! let rope = scene::rope(&mut world, links, &RopeSpec::new(vec2(0.0, 0.0), vec2(2.0, 0.0), 20))?;
//! for _ in 0..120 {
//!     world.step(1.0 / 60.0)?;
//! }
//! let tip = world.points().position(rope.points.end - 1).unwrap();
//! assert!(tip.norm() < 2.0 * 1.01, "the rope stretches less than 1 %");
//! assert!(tip.y < -1.0, "and it has swung down");
//! println!("{}", world.stats());
//! # }
//! # Ok::<(), verlet_world::WorldError>(())
//! ```
//!
//! # Layers are features
//!
//! `constraints`, `collide` and `ik` (all on by default) pull in the layer crates and the
//! scene builders that use them. With every feature off the world still builds and steps:
//! it integrates points and runs whatever stages the user registers, for the world only knows
//! the [`Stage`](verlet_core::Stage) trait. A user's own constraint crate plugs in through
//! [`World::add_stage`] exactly as the built-in layers do.

#![deny(missing_docs)]

pub mod error;
#[cfg(feature = "serde")]
pub mod file;
pub mod health;
pub mod scene;
mod sleep;
pub mod stats;
pub mod world;

pub use error::WorldError;
pub use health::{Energy, EnergyBound, Health, HealthCheck, Strain};
pub use stats::{StageStats, StepStats};
pub use world::{
    DEFAULT_MAX_POINTS, FLUSH_EVERY, MAX_ITERATIONS, MAX_SUBSTEPS, MAX_THREADS, MIN_SUBSTEP,
    PARALLEL_MIN_POINTS, Sleep, Snapshot, StageHandle, World, WorldConfig, step_all,
};
