//! The stability sweep: every projection and distance solver, 1 to 32 substeps x 1 to 4
//! iterations (1 to 2 on the largest scene), on six scenes, each run for 2 s at 60 Hz with
//! no damping. For each scene,
//! projection and solver it prints the worst strain (|length - rest| / rest over every
//! link, after any frame) over the whole sweep, the settings where it passed 100 %, the
//! ones that diverged (a value stopped being finite, or the world repaired a point), and
//! the ones where one more iteration per substep more than doubled the strain.
//!
//! The scenes: `chain` (128 points 0.02 m apart, 0.01 kg, pinned at the top, released 20
//! degrees from the vertical), `heavy` (10 links of 0.1 m, 1 kg points, 1000 kg at the end,
//! released horizontal), `mesh` (the curtain of `verlet::reference::curtain`, 24 wide and
//! 128 tall, released sheared), `curtain` (the whole 128 x 128 curtain, released sheared:
//! the sweep, 1 to 32 substeps x 1 or 2 iterations), `ring` (32 points on a 0.3 m
//! circle, links only, hung from one point) and `block` (24 x 24 points 0.02 m apart with
//! both diagonals, free, dropped from 0.5 m onto the ground).
//!
//! `cargo run --release --example sweep` runs them all (13 minutes on two cores);
//! `cargo run --release --example sweep -- chain ring` runs some.

use std::f32::consts::TAU;

use verlet::constraints::{DistanceConstraints, Link, Projection, Solver};
use verlet::prelude::*;
use verlet::reference::{CurtainStart, curtain, max_strain};

const SUBSTEPS: [u32; 10] = [1, 2, 3, 4, 6, 8, 12, 16, 24, 32];
const SCENES: [&str; 6] = ["chain", "heavy", "mesh", "curtain", "ring", "block"];

/// `scene` in a world of `substeps` x `iterations`, its links on `solver` with
/// `projection`; `None` when the solver refuses the links (the direct solver, a loop).
fn build(
    scene: &str,
    projection: Projection,
    solver: Solver,
    (substeps, iterations): (u32, u32),
) -> Option<(World, StageHandle<DistanceConstraints>)> {
    let config = WorldConfig {
        substeps,
        iterations,
        ..WorldConfig::default()
    };
    let mut w = World::new(config).expect("valid settings");
    w.set_profiling(false);
    let l = Layers::add(&mut w, projection).expect("empty stages");
    w.edit_stage(l.links, |d, _| d.set_solver(solver))
        .expect("an empty set takes any solver");
    let built = match scene {
        "chain" => curtain(&mut w, l.links, (1, 128), CurtainStart::Sheared).map(drop),
        "heavy" => {
            let spec = RopeSpec {
                point_mass: 1.0,
                end_mass: Some(1000.0),
                ..RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10)
            };
            scene::rope(&mut w, l.links, &spec).map(drop)
        }
        "mesh" => curtain(&mut w, l.links, (24, 128), CurtainStart::Sheared).map(drop),
        "curtain" => curtain(&mut w, l.links, (128, 128), CurtainStart::Sheared).map(drop),
        "ring" => {
            let n = 32;
            let ring: Vec<Point> = (0..n)
                .map(|k| {
                    let a = TAU * k as f32 / n as f32;
                    let p = Point::new(vec2(0.3 * a.cos(), 0.3 * a.sin()));
                    if k == n / 4 {
                        p.pinned()
                    } else {
                        p.with_mass(0.01)
                    }
                })
                .collect();
            let first = w.add_points(&ring).expect("finite points").start;
            let links = (0..n).map(|k| (first + k, first + (k + 1) % n, Link::rigid()));
            w.edit_stage(l.links, |d, p| d.add_all(p, links)).map(drop)
        }
        _ => {
            l.add_ground(&mut w, 0.0, Material::default())
                .expect("a valid plane");
            let spec = BlockSpec {
                spacing: 0.02,
                point_mass: 0.01,
                ..BlockSpec::new(vec2(0.0, 0.5), 24, 24)
            };
            scene::block(&mut w, l.links, &spec).map(drop)
        }
    };
    built.ok().map(|()| (w, l.links))
}

/// The worst strain after any of 120 frames (infinite once a value is not finite), and
/// the points the world repaired.
fn run(w: &mut World, links: StageHandle<DistanceConstraints>) -> (f32, usize) {
    let (mut worst, mut repaired) = (0.0f32, 0);
    for _ in 0..120 {
        w.step(1.0 / 60.0).expect("a valid step");
        repaired += w.stats().repaired_points;
        worst = worst.max(max_strain(w, links));
    }
    (worst, repaired)
}

fn main() {
    let asked: Vec<String> = std::env::args().skip(1).collect();
    let scenes: Vec<&str> = SCENES
        .into_iter()
        .filter(|s| asked.is_empty() || asked.iter().any(|a| a == s))
        .collect();
    let projections = [Projection::Pbd, Projection::Xpbd, Projection::Shake];
    let solvers = [
        Solver::Auto,
        Solver::Direct,
        Solver::Mesh,
        Solver::Coloured,
        Solver::GaussSeidel,
    ];
    println!(
        "| scene | projection | solver | worst strain (at) | > 100 % | diverged | worse with one more iteration |"
    );
    println!("|---|---|---|---|---|---|---|");
    for scene in scenes {
        let most = if scene == "curtain" { 2 } else { 4 };
        for projection in projections {
            for solver in solvers {
                let (mut worst, mut at) = (0.0f32, (0, 0));
                let (mut over, mut diverged, mut worse) = (0, Vec::new(), Vec::new());
                let mut refused = false;
                for substeps in SUBSTEPS {
                    let mut before = None;
                    for iterations in 1..=most {
                        let Some((mut w, links)) =
                            build(scene, projection, solver, (substeps, iterations))
                        else {
                            refused = true;
                            break;
                        };
                        let (strain, repaired) = run(&mut w, links);
                        let setting = format!("{substeps}x{iterations}");
                        if strain > worst || strain.is_nan() {
                            (worst, at) = (strain, (substeps, iterations));
                        }
                        if strain > 1.0 {
                            over += 1;
                        }
                        if repaired > 0 || !strain.is_finite() {
                            diverged.push(setting.clone());
                        }
                        if before.is_some_and(|b: f32| strain > 2.0 * b && strain > 1e-3) {
                            worse.push(format!(
                                "{setting} ({:.1e} to {strain:.1e})",
                                before.unwrap_or(0.0)
                            ));
                        }
                        before = Some(strain);
                    }
                    if refused {
                        break;
                    }
                }
                if refused {
                    println!("| {scene} | {projection:?} | {solver:?} | refused (a loop) | | | |");
                    continue;
                }
                let list = |v: &[String]| {
                    if v.is_empty() {
                        "none".to_string()
                    } else {
                        v.join(", ")
                    }
                };
                println!(
                    "| {scene} | {projection:?} | {solver:?} | {worst:.2e} ({}x{}) | {over} of {} | {} | {} |",
                    at.0,
                    at.1,
                    SUBSTEPS.len() * most as usize,
                    list(&diverged),
                    list(&worse)
                );
            }
        }
    }
}
