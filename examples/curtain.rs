//! The curtain: 128 x 128 points 0.02 m apart, 0.01 kg each, the top row pinned,
//! structural links only, 60 Hz, one thread. For each solver and setting it prints the
//! worst strain (|length - rest| / rest over every link) and the time per frame, beside the
//! seed design's 1 x 7 frame of a 128 x 128 cloth measured in the same run (the budget).
//!
//! Two starts: hanging straight at rest (strain after 2 s), and released from a shear of
//! 20 degrees so it swings (worst strain over 2 s), each with and without tethers. `inf`
//! marks a run that overflowed. The curtain is `verlet::reference::curtain`.
//!
//! `cargo run --release --example curtain`

#[path = "../benches/common/seed.rs"]
mod seed;

use std::time::Instant;

use verlet::constraints::{Projection, Solver};
use verlet::reference::{CurtainStart, Settings, curtain_strain};

const N: usize = 128;
const FRAMES: usize = 120;
const DT: f32 = 1.0 / 60.0;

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
}
