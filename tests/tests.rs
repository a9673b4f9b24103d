//! verlet's integration tests: one binary (it links once), one module per topic.
//!
//! Every test asserts physics or an API guarantee: analytic solutions, invariants, error
//! bounds, stability. None times anything; speed lives in the criterion benches.

mod accuracy;
mod bodies;
mod catalogue;
mod collide;
mod constraints;
mod degenerate;
mod determinism;
mod files;
mod ik;
mod integration;
mod mesh;
mod parallel;
mod properties;
mod sleep;
mod snapshot;
mod stress;
mod world;
