//! The curtain: 128 x 128 points 0.02 m apart, 0.01 kg each, the top row pinned,
//! structural links only, 60 Hz, one thread. For each solver and setting it prints the
//! worst strain (|length - rest| / rest over every link) and the time per frame, beside the
//! seed design's 1 x 7 frame of a 128 x 128 cloth measured in the same run (the budget).
//!
//! Two starts: hanging straight at rest (strain after 2 s), and released from a shear of
//! 20 degrees so it swings (worst strain over 2 s), each with and without tethers. `inf`
//! marks a run that overflowed. The curtain is `verlet::reference::curtain`.
//!
//! A second table measures a candidate the mesh solver was chosen over: Chebyshev
//! semi-iterative acceleration (Wang 2015) of the coloured solver's iterations, written
//! here as a stage of its own that runs after the links in every iteration.
//!
//! `cargo run --release --example curtain`

#[path = "../benches/common/seed.rs"]
mod seed;

use std::time::Instant;

use verlet::constraints::{Projection, Solver};
use verlet::prelude::*;
use verlet::reference::{CurtainStart, Outcome, Settings, curtain_strain, curtain_strain_with};
use verlet::{CoreError, PointsMut};

const N: usize = 128;
const FRAMES: usize = 120;
const DT: f32 = 1.0 / 60.0;

/// Chebyshev semi-iterative acceleration over the iterations of each substep (Wang 2015,
/// "A Chebyshev semi-iterative approach for accelerating projective and position-based
/// dynamics"): after iteration `k` of the other stages has moved the points to `x^`, each
/// point goes to `omega_k (x^ - x_(k-1)) + x_(k-1)`, with `omega_0 = 1`,
/// `omega_1 = 2 / (2 - rho^2)` and `omega_k = 4 / (4 - rho^2 omega_(k-1))`, where `rho`
/// estimates the spectral radius of one iteration.
struct Chebyshev {
    rho: f32,
    omega: f32,
    /// Each point after the iteration before last, and after the last.
    older: Vec<Vec2>,
    old: Vec<Vec2>,
}

impl Chebyshev {
    fn new(rho: f32) -> Self {
        Chebyshev {
            rho,
            omega: 1.0,
            older: Vec::new(),
            old: Vec::new(),
        }
    }
}

impl Stage for Chebyshev {
    fn name(&self) -> &str {
        "chebyshev"
    }

    /// After the links, in every iteration.
    fn phase(&self) -> Phase {
        Phase::Contact
    }

    fn has_work(&self) -> bool {
        true
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, _: usize) -> Result<(), CoreError> {
        Ok(())
    }

    fn begin_substep(&mut self, points: &mut PointsMut<'_>, _: &StepContext) {
        let now = (0..points.len()).map(|i| points.position(i));
        self.older.clear();
        self.older.extend(now);
        self.old.clone_from(&self.older);
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        let r2 = self.rho * self.rho;
        self.omega = match ctx.iteration {
            0 => 1.0,
            1 => 2.0 / (2.0 - r2),
            _ => 4.0 / (4.0 - r2 * self.omega),
        };
        for i in 0..points.len() {
            if points.inv_mass(i) == 0.0 {
                continue;
            }
            let x = self.older[i] + (points.position(i) - self.older[i]) * self.omega;
            points.set_position(i, x);
            (self.older[i], self.old[i]) = (self.old[i], x);
        }
    }
}

/// The curtain from `start` on the coloured solver at `substeps` x `iterations`, with
/// Chebyshev acceleration of estimate `rho`: what `curtain_strain` reports.
fn chebyshev_curtain(start: CurtainStart, rho: f32, substeps: u32, iterations: u32) -> Outcome {
    let s = Settings::new(Projection::Xpbd, substeps, iterations).with_solver(Solver::Coloured);
    curtain_strain_with(&s, N, start, FRAMES as f32 * DT, |w, _| {
        w.add_stage(Chebyshev::new(rho)).expect("a new stage");
    })
}

fn main() {
    let mut seed = seed::SeedWorld::default();
    seed::cloth(&mut seed, N);
    let t = Instant::now();
    for _ in 0..FRAMES {
        seed.step(DT);
    }
    let budget = t.elapsed().as_secs_f64() * 1e3 / FRAMES as f64;
    println!("budget: the seed design's 1 x 7 frame, {budget:.2} ms\n");
    println!("| start | solver | setting | max strain | ms per frame | x budget |");
    println!("|---|---|---|---|---|---|");
    let solvers = [
        (Solver::Auto, false, "default (mesh)"),
        (Solver::Auto, true, "default + tethers"),
        (Solver::Coloured, false, "coloured"),
        (Solver::Coloured, true, "coloured + tethers"),
        (Solver::GaussSeidel, false, "insertion order"),
    ];
    let settings = [(1, 1), (2, 1), (4, 1), (8, 1), (8, 2), (16, 1)];
    for (start, start_name) in [
        (CurtainStart::Hanging, "at rest"),
        (CurtainStart::Sheared, "swinging"),
    ] {
        for (solver, tethers, name) in solvers {
            for (substeps, iterations) in settings {
                let s = Settings::new(Projection::Xpbd, substeps, iterations).with_solver(solver);
                let o = curtain_strain(&s, N, start, tethers, FRAMES as f32 * DT);
                let ms = o.time_per_frame.as_secs_f64() * 1e3;
                println!(
                    "| {start_name} | {name} | {substeps} x {iterations} | {:.2e} | {ms:.2} | {:.2} |",
                    o.error,
                    ms / budget
                );
            }
        }
    }
    println!("\ncandidate: the coloured solver with Chebyshev acceleration (Wang 2015)\n");
    println!("| start | rho | setting | max strain | ms per frame | x budget |");
    println!("|---|---|---|---|---|---|");
    for (start, start_name) in [
        (CurtainStart::Hanging, "at rest"),
        (CurtainStart::Sheared, "swinging"),
    ] {
        for rho in [0.9, 0.99, 0.999] {
            for (substeps, iterations) in [(1, 8), (1, 16), (2, 4), (4, 2)] {
                let o = chebyshev_curtain(start, rho, substeps, iterations);
                let ms = o.time_per_frame.as_secs_f64() * 1e3;
                println!(
                    "| {start_name} | {rho} | {substeps} x {iterations} | {:.2e} | {ms:.2} | {:.2} |",
                    o.error,
                    ms / budget
                );
            }
        }
    }
}
