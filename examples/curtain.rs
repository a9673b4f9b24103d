//! The curtain: 128 x 128 points 0.02 m apart, 0.01 kg each, the top row pinned,
//! structural links only, 60 Hz, one thread. For each solver and setting it prints the
//! worst strain (|length - rest| / rest over every link) and the time per frame, beside the
//! seed design's 1 x 7 frame of a 128 x 128 cloth measured in the same run (the budget).
//!
//! Two starts: hanging straight at rest (strain after 2 s), and released from a shear of
//! 20 degrees so it swings (worst strain over 2 s). `inf` marks a run that overflowed.
//!
//! `cargo run --release --example curtain`

#[path = "../benches/common/seed.rs"]
mod seed;

use std::time::Instant;

use verlet::constraints::{DistanceConstraints, Link, Projection, Solver};
use verlet::prelude::*;

const N: usize = 128;
const FRAMES: usize = 120;
const DT: f32 = 1.0 / 60.0;

fn curtain(sheared: bool, solver: Solver) -> (World, StageHandle<DistanceConstraints>) {
    let mut w = World::new(WorldConfig::default()).expect("default settings are valid");
    w.set_profiling(false);
    let (s, tilt) = (0.02f32, if sheared { 20f32.to_radians() } else { 0.0 });
    let pts: Vec<Point> = (0..N * N)
        .map(|k| {
            let (i, j) = ((k % N) as f32, (k / N) as f32);
            let p = Point::new(vec2(s * (i + j * tilt.sin()), -s * j * tilt.cos()));
            if k < N { p.pinned() } else { p.with_mass(0.01) }
        })
        .collect();
    w.add_points(&pts).expect("finite points");
    // Point by point, row by row: the link to the right (none between two pins), then down.
    let id = |i: usize, j: usize| j * N + i;
    let mut pairs = Vec::new();
    for j in 0..N {
        for i in 0..N {
            if i + 1 < N && j > 0 {
                pairs.push((id(i, j), id(i + 1, j), Link::rigid()));
            }
            if j + 1 < N {
                pairs.push((id(i, j), id(i, j + 1), Link::rigid()));
            }
        }
    }
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .expect("a new stage");
    w.edit_stage(links, |d, p| {
        d.set_solver(solver)?;
        d.add_all(p, pairs)
    })
    .expect("valid links");
    (w, links)
}

fn max_strain(w: &World, links: StageHandle<DistanceConstraints>) -> f32 {
    let d = w.stage(links).expect("the handle is the world's");
    (0..d.len())
        .map(|k| {
            let rest = d.rest_length(k).unwrap_or(1.0);
            (d.length(w.points(), k).unwrap_or(f32::INFINITY) - rest).abs() / rest
        })
        .fold(0.0f32, |m, s| {
            if s.is_finite() {
                m.max(s)
            } else {
                f32::INFINITY
            }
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
        (Solver::Auto, "default (mesh)"),
        (Solver::Coloured, "coloured"),
        (Solver::GaussSeidel, "insertion order"),
    ];
    let settings = [(1, 1), (2, 1), (4, 1), (8, 1), (8, 2), (16, 1)];
    for (sheared, start) in [(false, "at rest"), (true, "swinging")] {
        for (solver, name) in solvers {
            for (substeps, iterations) in settings {
                let (mut w, links) = curtain(sheared, solver);
                w.set_substeps(substeps).expect("in range");
                w.set_iterations(iterations).expect("in range");
                let (mut worst, mut time) = (0.0f32, 0.0f64);
                for _ in 0..FRAMES {
                    let t = Instant::now();
                    w.step(DT).expect("dt is valid");
                    time += t.elapsed().as_secs_f64();
                    if sheared {
                        worst = worst.max(max_strain(&w, links));
                    }
                }
                if !sheared {
                    worst = max_strain(&w, links);
                }
                let ms = time * 1e3 / FRAMES as f64;
                println!(
                    "| {start} | {name} | {substeps} x {iterations} | {worst:.2e} | {ms:.2} | {:.2} |",
                    ms / budget
                );
            }
        }
    }
}
