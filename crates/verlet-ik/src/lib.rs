//! verlet-ik: inverse kinematics that acts directly on the simulated points.
//!
//! ```
//! use verlet_ik::{ChainSpec, IkChains, Joint, Solver};
//! use verlet_core::{Damping, Point, Points, PointStorage, PointsMut, Stage, StepContext,
//!     integrate, math::vec2};
//!
//! // A three-segment arm, pinned at the root, reaching for a point above it by FABRIK,
//! // its elbows bending one way only.
//! let mut points = Points::new();
//! let arm = points.add_all(&[
//!     Point::new(vec2(0.0, 0.0)).pinned(),
//!     Point::new(vec2(1.0, 0.0)),
//!     Point::new(vec2(2.0, 0.0)),
//!     Point::new(vec2(3.0, 0.0)),
//! ])?;
//! let target = vec2(1.0, 2.0);
//! let mut ik = IkChains::new();
//! let spec = ChainSpec { solver: Solver::Fabrik, ..ChainSpec::new(target) };
//! let chain = ik.add_chain(&points, arm, &spec)?;
//! ik.set_joint(chain, 1, Joint::limited(0.0, 2.5))?;
//! ik.set_joint(chain, 2, Joint::limited(0.0, 2.5))?;
//!
//! // One substep of a world, driven by hand: predict, eight solver iterations, commit.
//! let h = 1.0 / 60.0;
//! let ctx = StepContext::new(h, 1, 8, vec2(0.0, 0.0));
//! integrate::predict(&mut points, h, 0.0, vec2(0.0, 0.0), Damping::NONE);
//! let mut view = PointsMut::from_slices(points.slices_mut());
//! for it in 0..8 {
//!     ik.solve(&mut view, &ctx.at(0, it));
//! }
//! integrate::commit(&mut points, h);
//! assert!(ik.tip_error(&points, chain).unwrap() < 1e-3);
//! for j in 1..3 {
//!     let bend = ik.joint_angle(&points, chain, j).unwrap();
//!     assert!((-1e-5..=2.5 + 1e-5).contains(&bend), "joint {j} at {bend} rad");
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # The design, and why
//!
//! **IK runs inside the solver loop.** A chain is a list of indices into the same points
//! the distance constraints, collisions and area constraints act on, and the stage runs in
//! the [`Drive`](verlet_core::Phase::Drive) phase of every solver iteration, before them.
//! An IK solver run on a separate skeleton and copied onto the body afterwards would undo
//! whatever the physics did (a foot would sink into the floor it was pushed out of, an arm
//! would pass through a wall); run after the physics it would leave the links stretched.
//! Interleaved, each iteration the IK pulls the pose toward the target and the constraints
//! and contacts pull it back toward what is physical, and Gauss-Seidel settles on a pose
//! that satisfies both where both can be satisfied. What the IK moves is displacement, so
//! the motion it makes is also velocity: a chain whips if its target jumps far in one step.
//! Once its tip is within tolerance a chain holds the pose it got there in, so it comes to
//! rest and can sleep rather than swing on through the poses that reach (see [`IkChains`],
//! "Holding still"). The root is never moved by IK: it may be
//! pinned, or a free point of a body (a creature's shoulder) that the physics moves. The
//! IK is a drive, not a force between bodies: it has no reaction, so a chain does not
//! push its body back, and the little its motion stretches the links is all a free root
//! feels of it.
//!
//! **CCD and FABRIK, behind one interface.** Each chain picks its [`Solver`]; everything
//! else (limits, weights, tolerance, cap, blend, the saddle guard) is shared, and both solve
//! a copy of the chain in its root's frame. [`ccd`] turns one joint at a time from the tip
//! back, with an `atan2` per joint: simple and exact about segment lengths, but it curls
//! chains toward the tip and, near full extension, converges slowly. [`fabrik`] moves
//! points along lines in two passes: about as cheap per iteration, a third to a quarter as
//! many iterations, smoother poses; with limits both can settle short of a target they
//! could reach, CCD more often. `cargo bench --bench ik` measures both on the same 1,000 targets; its numbers
//! are in `docs/IK.md` (FABRIK: 97.4% within 1 mm in 100 iterations, 5.9 µs a solve; CCD:
//! 80.4%, 17.3 µs, on an 8-segment arm).
//!
//! **Segment lengths.** A chain holds its segments at the lengths they had when it was
//! added. The world's prediction stretches a moving chain; after solving, the stage takes
//! that stretch out itself, in passes from the root that hold the root still, rather than
//! leave it to the distance constraints, which would take it out of both ends of each link
//! and so let every fast IK motion drag a free root after the chain. FABRIK places points
//! at exactly those lengths; CCD turns the stretched pose and the passes fix it after. See
//! [`chains`].
//!
//! **What limits mean.** A joint's angle is the signed angle from its parent segment to its
//! own segment, 0 for a straight chain; the root joint's parent is the chain's
//! [`RootFrame`], a fixed direction or the direction from a body point to the root, so a
//! shoulder's limits turn with the body. After every solve call every joint of a chain
//! with blend > 0 is within its limits (to 1e-5 rad of rounding): the physics may push a
//! joint out between calls, and the next call puts it back. See [`joint`].
//!
//! **Weights, tolerance, cap, blend.** A joint's weight is the fraction of the asked turn it
//! takes per iteration (0 locks it). A chain stops iterating once its tip is within its
//! tolerance, and does at most `max_iterations` IK iterations per solver iteration (1 by
//! default: the world's substeps and iterations supply the rest). The blend is the fraction
//! of the way from where the physics left the chain to where the solver would put it that
//! the chain goes in each call: 0 leaves the chain to the physics (a limp ragdoll arm), 1
//! is pure IK, and in between the chain follows its target more slowly and softly while
//! the physics keeps a share of every call.
//!
//! **Out of reach, on a saddle, degenerate.** A target out of reach lays the chain
//! straight toward it: CCD converges there and FABRIK goes there in one iteration; once
//! straight, every pivot sees a zero angle, so the pose stays still from step to step. A
//! straight chain whose target lies on its own line within reach is a saddle both solvers
//! stay on (every angle asked is 0); when an iteration makes no progress there, the joint
//! nearest the root that may turn is bent by 0.1 rad (times its weight, within its limits)
//! and the solve goes on from the bent pose. A target on the root, zero-length segments and coincident points give zero
//! vectors, which the solvers treat as "no direction" and skip: the step stays finite.
//!
//! **Costs.** A chain of `n` points costs `n` offsets in and out, eight length passes of
//! `n` square roots, and per iteration `n` `atan2`s and `n^2 / 2` rotations (CCD) or about
//! `3 n` square roots (FABRIK with free joints; a limited joint adds an `atan2`). Chains
//! are flat arrays back to back; the solver is picked per chain by a `match`, never per
//! point; the scratch poses are sized when a chain is added, so a step allocates nothing. The same inputs give bit-identical poses.

#![deny(missing_docs)]

pub mod ccd;
pub mod chains;
pub mod error;
pub mod fabrik;
pub mod joint;
mod pose;

pub use chains::{CcdChains, ChainSpec, IkChains, MAX_ITERATIONS, RootFrame, Solver};
pub use error::IkError;
pub use joint::Joint;
