//! The stability sweep of the constraint catalogue: each kind on a chain, a tall mesh and a
//! ring where it applies, every projection, 1 to 32 substeps x 1 to 4 iterations, 2 s at
//! 60 Hz from a violent start, no damping. For each it prints the worst error over the
//! sweep (a strain, or for shapes and bends what the row says), the settings that
//! diverged (a value stopped being finite, or the world repaired a point), and the ones
//! where one more iteration per substep more than doubled the error.
//!
//! The scenes, 0.02 m spacing, 0.01 kg points:
//! - `limits chain`: 64 points of exact limit links, pinned at the top, released 60 degrees
//!   from the vertical; `limits slack`: the same of slack ropes (`Limit::max`) 10 % longer
//!   than the spacing; `limits mesh`: a tearable cloth 16 x 64 that cannot tear, its top row
//!   pinned, released sheared 0.3 rad; `limits ring`: 32 exact links on a 0.3 m circle hung
//!   from one point.
//! - `rods chain`: a rod of 64 points pinned at its first two, compliance 1e-3 rad/(N m),
//!   released horizontal; strain of its links.
//! - `bends chain`: the same rope of distance links with bends at its joints; `bends mesh`:
//!   the 16 x 64 cloth of distance links with bends along its rows and columns, released
//!   sheared; `bends ring`: the ring with a bend at every point. Strain of the links.
//! - `shapes block`: a 12 x 12 jelly (one shape, 5 Hz) dropped 0.5 m onto the ground, and
//!   `shapes clusters` the same in 3 x 3-cell clusters; the worst distance of a point from
//!   its goal over the block's size.
//! - `gas ring`: a 32-point balloon on the ground pumped to twice its amount at the start;
//!   strain of its skin.
//!
//! `cargo run --release --example catalogue_sweep` runs them all; `-- rods gas` some.

use std::f32::consts::TAU;

use verlet::PointStorage;
use verlet::constraints::{
    Balloons, Bend, BendConstraints, DistanceConstraints, Limit, LimitLinks, Link, Match,
    Projection, Rods, ShapeMatching,
};
use verlet::prelude::*;
use verlet::scene::{BalloonSpec, JellySpec};

const SUBSTEPS: [u32; 6] = [1, 2, 4, 8, 16, 32];
const SPACING: f32 = 0.02;
const SCENES: [&str; 11] = [
    "limits chain",
    "limits slack",
    "limits mesh",
    "limits ring",
    "rods chain",
    "bends chain",
    "bends mesh",
    "bends ring",
    "shapes block",
    "shapes clusters",
    "gas ring",
];

/// A measure of how wrong the world is now.
type Measure = Box<dyn Fn(&World) -> f32>;

fn chain_points(n: usize, angle: f32, pins: usize) -> Vec<Point> {
    let dir = vec2(angle.sin(), -angle.cos());
    (0..n)
        .map(|k| {
            let p = Point::new(dir * (SPACING * k as f32)).with_mass(0.01);
            if k < pins { p.pinned() } else { p }
        })
        .collect()
}

fn ring_points(n: usize) -> Vec<Point> {
    (0..n)
        .map(|k| {
            let a = TAU * k as f32 / n as f32;
            let p = Point::new(vec2(0.3 * a.cos(), 0.3 * a.sin()));
            if k == n / 4 {
                p.pinned()
            } else {
                p.with_mass(0.01)
            }
        })
        .collect()
}

/// A 16 x 64 mesh's points (top row pinned) and its structural links, sheared.
fn mesh(w: &mut World) -> (std::ops::Range<usize>, Vec<(usize, usize)>) {
    let (cols, rows) = (16, 64);
    let pts: Vec<Point> = (0..cols * rows)
        .map(|k| {
            let (r, c) = ((k / cols) as f32, (k % cols) as f32);
            let p = Point::new(vec2(c * SPACING + 0.3 * r * SPACING, -r * SPACING)).with_mass(0.01);
            if k < cols { p.pinned() } else { p }
        })
        .collect();
    // Built unsheared lengths: the shear is the violent start.
    let range = w.add_points(&pts).expect("finite points");
    let mut pairs = Vec::new();
    for k in 0..cols * rows {
        if k % cols + 1 < cols {
            pairs.push((range.start + k, range.start + k + 1));
        }
        if k + cols < cols * rows {
            pairs.push((range.start + k, range.start + k + cols));
        }
    }
    (range, pairs)
}

fn strain_of(links: StageHandle<DistanceConstraints>) -> Measure {
    Box::new(move |w: &World| {
        let s = w.stage(links).expect("the stage");
        (0..s.len())
            .map(|k| {
                let rest = s.rest_length(k).expect("a link");
                (s.length(w.points(), k).expect("a link") - rest).abs() / rest
            })
            .fold(0.0, f32::max)
    })
}

fn limit_strain(links: StageHandle<LimitLinks>) -> Measure {
    Box::new(move |w: &World| {
        let s = w.stage(links).expect("the stage");
        s.max_error(&w.points().slices()).unwrap_or(0.0) / SPACING
    })
}

fn build(
    scene: &str,
    projection: Projection,
    (substeps, iterations): (u32, u32),
) -> (World, Measure) {
    let config = WorldConfig {
        substeps,
        iterations,
        ..WorldConfig::default()
    };
    let mut w = World::new(config).expect("valid settings");
    w.set_profiling(false);
    let exact = Limit::exact(SPACING);
    let measure: Measure = match scene {
        "limits chain" | "limits slack" => {
            let l = w.add_stage(LimitLinks::new(projection)).expect("a stage");
            let r = w.add_points(&chain_points(64, 1.05, 1)).expect("points");
            let limit = if scene == "limits chain" {
                exact
            } else {
                Limit::max(1.1 * SPACING)
            };
            w.edit_stage(l, |s, p| {
                s.add_all(p, (r.start..r.end - 1).map(|k| (k, k + 1, limit)))
            })
            .expect("links");
            limit_strain(l)
        }
        "limits mesh" => {
            let l = w.add_stage(LimitLinks::new(projection)).expect("a stage");
            let (_, pairs) = mesh(&mut w);
            let tough = exact.breaking_at(1e9);
            w.edit_stage(l, |s, p| {
                s.add_all(p, pairs.iter().map(|&(a, b)| (a, b, tough)))
            })
            .expect("links");
            limit_strain(l)
        }
        "limits ring" => {
            let l = w.add_stage(LimitLinks::new(projection)).expect("a stage");
            let r = w.add_points(&ring_points(32)).expect("points");
            let side = (w.points().position(r.start).unwrap()
                - w.points().position(r.start + 1).unwrap())
            .norm();
            w.edit_stage(l, |s, p| {
                s.add_all(
                    p,
                    (0..32).map(|k| (r.start + k, r.start + (k + 1) % 32, Limit::exact(side))),
                )
            })
            .expect("links");
            Box::new(move |w: &World| {
                let s = w.stage(l).expect("the stage");
                s.max_error(&w.points().slices()).unwrap_or(0.0) / side
            })
        }
        "rods chain" => {
            let rods = w.add_stage(Rods::new(projection)).expect("a stage");
            let r = w
                .add_points(&chain_points(64, std::f32::consts::FRAC_PI_2, 2))
                .expect("points");
            let bend = Bend::rigid().with_compliance(1e-3).with_stiffness(0.5);
            w.edit_stage(rods, |s, p| s.add(p, r, Link::rigid(), bend))
                .expect("a rod");
            Box::new(move |w: &World| {
                let s = w.stage(rods).expect("the stage");
                s.max_error(&w.points().slices()).unwrap_or(0.0) / SPACING
            })
        }
        "bends chain" | "bends mesh" | "bends ring" => {
            let links = w
                .add_stage(DistanceConstraints::new(projection))
                .expect("a stage");
            let bends = w
                .add_stage(BendConstraints::new(projection))
                .expect("a stage");
            let bend = Bend::rigid().with_compliance(1e-2).with_stiffness(0.5);
            let (pairs, triples): (Vec<(usize, usize)>, Vec<[usize; 3]>) = match scene {
                "bends chain" => {
                    let r = w.add_points(&chain_points(64, 1.05, 1)).expect("points");
                    let pairs = (r.start..r.end - 1).map(|k| (k, k + 1)).collect();
                    let triples = (r.start..r.end - 2).map(|k| [k, k + 1, k + 2]).collect();
                    (pairs, triples)
                }
                "bends mesh" => {
                    let (r, pairs) = mesh(&mut w);
                    let cols = 16;
                    let mut triples = Vec::new();
                    for k in 0..r.len() {
                        if k % cols + 2 < cols {
                            triples.push([r.start + k, r.start + k + 1, r.start + k + 2]);
                        }
                        if k + 2 * cols < r.len() {
                            triples.push([r.start + k, r.start + k + cols, r.start + k + 2 * cols]);
                        }
                    }
                    (pairs, triples)
                }
                _ => {
                    let r = w.add_points(&ring_points(32)).expect("points");
                    let at = |k: usize| r.start + k % 32;
                    let pairs = (0..32).map(|k| (at(k), at(k + 1))).collect();
                    let triples = (0..32).map(|k| [at(k), at(k + 1), at(k + 2)]).collect();
                    (pairs, triples)
                }
            };
            w.edit_stage(links, |d, p| {
                d.add_all(p, pairs.iter().map(|&(a, b)| (a, b, Link::rigid())))
            })
            .expect("links");
            w.edit_stage(bends, |b, p| {
                for t in &triples {
                    b.add(p, t[0], t[1], t[2], bend)?;
                }
                Ok::<_, WorldError>(())
            })
            .expect("bends");
            strain_of(links)
        }
        "shapes block" | "shapes clusters" => {
            let layers = Layers::add(&mut w, projection).expect("stages");
            layers
                .add_ground(&mut w, 0.0, Material::default())
                .expect("ground");
            let shapes = w
                .add_stage(ShapeMatching::new(projection))
                .expect("a stage");
            let spec = JellySpec {
                spacing: SPACING,
                shape: Match::with_frequency(5.0).with_stiffness(0.5),
                cluster: (scene == "shapes clusters").then_some(3),
                ..JellySpec::new(vec2(0.0, 0.5), 12, 12)
            };
            scene::jelly(&mut w, shapes, &spec).expect("a jelly");
            Box::new(move |w: &World| {
                let s = w.stage(shapes).expect("the stage");
                s.max_error(&w.points().slices()).unwrap_or(0.0) / (11.0 * SPACING)
            })
        }
        _ => {
            let balloons = w.add_stage(Balloons::new()).expect("a stage");
            let layers = Layers::add(&mut w, projection).expect("stages");
            layers
                .add_ground(&mut w, 0.0, Material::default())
                .expect("ground");
            let spec = BalloonSpec::new(vec2(0.0, 0.32), 0.3, 32);
            let b = scene::balloon(&mut w, balloons, layers.links, &spec).expect("a balloon");
            let gas = w
                .stage(balloons)
                .expect("the stage")
                .gas(b.balloon)
                .expect("a gas");
            w.edit_stage(balloons, |s, _| s.set_amount(b.balloon, 2.0 * gas.amount))
                .expect("more gas");
            strain_of(layers.links)
        }
    };
    (w, measure)
}

fn main() {
    let asked: Vec<String> = std::env::args().skip(1).collect();
    let scenes: Vec<&str> = SCENES
        .into_iter()
        .filter(|s| asked.is_empty() || asked.iter().any(|a| s.starts_with(a.as_str()) || s == a))
        .collect();
    println!("| scene | projection | worst (at) | diverged | worse with one more iteration |");
    println!("|---|---|---|---|---|");
    for scene in scenes {
        let projections: &[Projection] = if scene == "gas ring" {
            &[Projection::Xpbd]
        } else {
            &[Projection::Pbd, Projection::Xpbd, Projection::Shake]
        };
        for &projection in projections {
            let (mut worst, mut at) = (0.0f32, (0, 0));
            let (mut diverged, mut worse) = (Vec::new(), Vec::new());
            for substeps in SUBSTEPS {
                let mut before: Option<f32> = None;
                for iterations in 1..=4 {
                    let (mut w, measure) = build(scene, projection, (substeps, iterations));
                    let (mut error, mut repaired) = (0.0f32, 0);
                    for _ in 0..120 {
                        w.step(1.0 / 60.0).expect("a valid step");
                        repaired += w.stats().repaired_points;
                        let e = measure(&w);
                        error = if e.is_finite() {
                            error.max(e)
                        } else {
                            f32::INFINITY
                        };
                    }
                    let setting = format!("{substeps}x{iterations}");
                    if std::env::var_os("VERBOSE").is_some() {
                        eprintln!("{scene} {projection:?} {setting}: {error:.2e}");
                    }
                    if error > worst || !error.is_finite() {
                        (worst, at) = (error, (substeps, iterations));
                    }
                    if repaired > 0 || !error.is_finite() {
                        diverged.push(setting.clone());
                    }
                    if let Some(b) = before
                        && error > 2.0 * b
                        && error > 1e-3
                    {
                        worse.push(format!("{setting} ({b:.1e} to {error:.1e})"));
                    }
                    before = Some(error);
                }
            }
            let list = |v: &[String]| {
                if v.is_empty() {
                    "none".to_string()
                } else {
                    v.join(", ")
                }
            };
            println!(
                "| {scene} | {projection:?} | {worst:.2e} ({}x{}) | {} | {} |",
                at.0,
                at.1,
                list(&diverged),
                list(&worse)
            );
        }
    }
}
