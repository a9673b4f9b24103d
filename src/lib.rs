//! verlet: 2D soft-body physics on point masses.
//!
//! Ropes, cloth, jelly blobs and reaching arms, simulated with Verlet integration and
//! position-based constraints. This crate is the facade: it re-exports the layers so one
//! dependency brings matching versions of all of them, each layer behind a feature
//! (`constraints`, `collide`, `ik`, all on by default).
//!
//! ```
//! use verlet::prelude::*;
//!
//! // A jelly blob dropped onto the ground.
//! let mut world = World::new(WorldConfig::default())?;
//! let layers = Layers::add(&mut world, Projection::Xpbd)?; // one stage per layer
//! layers.add_ground(&mut world, 0.0, Material::default())?;
//! let blob = scene::blob(&mut world, layers.links, layers.areas, &BlobSpec::new(vec2(0.0, 1.0), 0.3, 24))?;
//!
//! for _ in 0..180 {
//!     world.step(1.0 / 60.0)?;
//! }
//! let areas = world.stage(layers.areas)?;
//! let (area, target) = (areas.area(world.points(), blob.area).unwrap(), areas.target_area(blob.area).unwrap());
//! assert!((area / target - 1.0).abs() < 0.01, "the blob kept its area: {area} vs {target}");
//! # Ok::<(), verlet::WorldError>(())
//! ```
//!
//! | crate | what it holds |
//! |---|---|
//! | [`verlet_core`] (re-exported at the root) | points, integration, damping, the [`Stage`] trait |
//! | [`constraints`] | distance constraints, area (pressure) constraints, tethers |
//! | [`collide`] | collisions with planes, parry2d shapes and other bodies: restitution, friction, no tunnelling |
//! | [`ik`] | inverse kinematics: CCD and FABRIK chains with joint limits and weights |
//! | [`world`] | the [`World`] that runs the step and its [`Snapshot`]s, the [`scene`] builders, scene files (`file`, feature `serde`) |
//! | [`mod@reference`] | analytic solutions the tests and benches measure against |

#![deny(missing_docs)]

pub mod reference;

pub use verlet_core::*;
pub use verlet_world as world;
/// Scene files (feature `serde`): a world described in JSON and built in one call.
#[cfg(feature = "serde")]
pub use verlet_world::file;
pub use verlet_world::{
    Sleep, Snapshot, StageHandle, StepStats, World, WorldConfig, WorldError, scene,
};

#[cfg(feature = "collide")]
pub use verlet_collide as collide;
#[cfg(feature = "constraints")]
pub use verlet_constraints as constraints;
#[cfg(feature = "ik")]
pub use verlet_ik as ik;

/// The names most programs use.
pub mod prelude {
    pub use verlet_core::math::{Vec2, vec2};
    pub use verlet_core::{Damping, Mass, Phase, Point, Stage, StepContext};
    #[cfg(all(feature = "constraints", feature = "collide", feature = "ik"))]
    pub use verlet_world::scene::Layers;
    pub use verlet_world::scene::{self, ArmSpec, BlobSpec, BlockSpec, ClothSpec, RopeSpec};
    pub use verlet_world::{Sleep, Snapshot, StageHandle, World, WorldConfig, WorldError};

    #[cfg(feature = "collide")]
    pub use verlet_collide::{
        Bodies, Collider, Colliders, Contact, Material, Outline, Plane, Planes, Touching,
    };
    #[cfg(feature = "constraints")]
    pub use verlet_constraints::{
        Area, AreaConstraints, Balloons, Bend, BendConstraints, Broken, DistanceConstraints, Gas,
        Handle, Handles, Limit, LimitLinks, Link, Match, Projection, Rods, ShapeMatching,
        Solver as LinkSolver, Tethers,
    };
    #[cfg(feature = "ik")]
    pub use verlet_ik::{CcdChains, ChainSpec, IkChains, Joint, RootFrame, Solver as IkSolver};
}

/// The README's code, compiled and run as a doctest so it cannot go stale.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
