//! Whole-world steps of the canonical scenes, each against the seed design in the same run.
//!
//! `cargo bench --bench step`. Throughput is in points per second. verlet runs each scene
//! at the seed's own settings (one substep of 7 iterations, as the seed loop does) and at
//! verlet's defaults (8 substeps of 2 iterations, which buy far more accuracy; see
//! docs/ACCURACY.md); the curtain, hanging and swinging, at the settings that fit the seed's
//! frame of the same cloth instead (1 x 1 and 2 x 1, beside 8 x 2). A summary of the
//! ratios follows criterion's report.

#[path = "common/seed.rs"]
mod seed;

use std::fmt::Write as _;
use std::hint::black_box;

#[path = "common/report.rs"]
mod report;
use report::median;

use criterion::{Criterion, Throughput};
use verlet::constraints::{DistanceConstraints, Projection, Solver};
use verlet::prelude::*;
use verlet::reference::CurtainStart;

type Build = fn(&mut World);

fn rope_64(w: &mut World) {
    rope_64_with(w, Solver::default());
}

/// The rope on the coloured solver: its two colours (even and odd links) have no
/// projection waiting on another.
fn rope_64_coloured(w: &mut World) {
    rope_64_with(w, Solver::Coloured);
}

fn rope_64_with(w: &mut World, solver: Solver) {
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
    scene::rope(w, links, &RopeSpec::new(vec2(0.0, 0.0), vec2(3.2, 0.0), 63)).unwrap();
}

fn cloth_128(w: &mut World) {
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, _| d.set_solver(Solver::Coloured))
        .unwrap();
    scene::cloth(w, links, &ClothSpec::new(vec2(0.0, 0.0), 128, 128)).unwrap();
}

/// The curtain of docs/ACCURACY.md (128 x 128, 0.02 m, top row pinned) on the default
/// solver.
fn curtain_with(w: &mut World, start: CurtainStart) {
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    verlet::reference::curtain(w, links, (128, 128), start).unwrap();
}

fn curtain_hanging(w: &mut World) {
    curtain_with(w, CurtainStart::Hanging);
}

fn curtain_swinging(w: &mut World) {
    curtain_with(w, CurtainStart::Sheared);
}

/// The heavy chain of docs/ACCURACY.md: 20 links of 0.01 m, 1 kg points, 1e5 kg at the
/// end, on the default solver (the direct one).
fn heavy_chain(w: &mut World) {
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let spec = RopeSpec {
        point_mass: 1.0,
        end_mass: Some(1e5),
        ..RopeSpec::new(vec2(0.0, 0.0), vec2(0.0, -0.2), 20)
    };
    scene::rope(w, links, &spec).unwrap();
}

fn blobs_100(w: &mut World) {
    let l = Layers::add(w, Projection::Xpbd).unwrap();
    // A hundred small rings: the coloured solver interleaves them instead of walking one
    // ring's chain of dependent projections after another.
    w.edit_stage(l.links, |d, _| d.set_solver(Solver::Coloured))
        .unwrap();
    l.add_ground(w, 0.0, Material::default()).unwrap();
    for k in 0..100 {
        let centre = vec2((k % 10) as f32 * 0.8, 0.5 + (k / 10) as f32 * 0.8);
        scene::blob(w, l.links, l.areas, &BlobSpec::new(centre, 0.3, 32)).unwrap();
    }
}

fn arm_8(w: &mut World) {
    let l = Layers::add(w, Projection::Xpbd).unwrap();
    let spec = ArmSpec {
        target: vec2(0.5, 0.9),
        ..ArmSpec::new(vec2(0.0, 0.0), 8, 0.15)
    };
    scene::arm(w, l.links, l.chains, &spec).unwrap();
}

fn seed_scene(name: &str) -> seed::SeedWorld {
    let mut w = seed::SeedWorld::default();
    match name {
        "rope 64" => drop(seed::rope(&mut w, vec2(0.0, 0.0), vec2(3.2, 0.0), 63)),
        "cloth 128x128" | "curtain hanging" | "curtain swinging" => seed::cloth(&mut w, 128),
        "heavy chain" => seed::heavy_chain(&mut w, 20, 0.01, 1e5),
        "100 blobs x 32" => {
            for k in 0..100 {
                let centre = vec2((k % 10) as f32 * 0.8, 0.5 + (k / 10) as f32 * 0.8);
                seed::blob(&mut w, centre, 0.3, 32);
            }
        }
        _ => seed::arm(&mut w, vec2(0.0, 0.0), 8, 0.15, vec2(0.5, 0.9)),
    }
    w
}

/// The settings verlet runs a scene at besides the seed's: its defaults.
const DEFAULTS: &[(u32, u32)] = &[(1, 7), (8, 2)];
/// The curtain's: what fits the seed's frame, and the defaults.
const CURTAIN: &[(u32, u32)] = &[(1, 1), (2, 1), (8, 2)];

/// A scene: its name, its builder, and the substeps x iterations verlet runs it at.
type Scene = (&'static str, Build, &'static [(u32, u32)]);

const SCENES: [Scene; 7] = [
    ("rope 64", rope_64, DEFAULTS),
    ("cloth 128x128", cloth_128, DEFAULTS),
    ("curtain hanging", curtain_hanging, CURTAIN),
    ("curtain swinging", curtain_swinging, CURTAIN),
    ("heavy chain", heavy_chain, DEFAULTS),
    ("100 blobs x 32", blobs_100, DEFAULTS),
    ("arm 8", arm_8, DEFAULTS),
];

/// The scene in motion: stepped 30 frames first.
fn world(build: Build, substeps: u32, iterations: u32) -> World {
    let mut w = World::new(WorldConfig {
        substeps,
        iterations,
        ..Default::default()
    })
    .unwrap();
    w.set_profiling(false);
    build(&mut w);
    for _ in 0..30 {
        w.step(1.0 / 60.0).unwrap();
    }
    w
}

fn benches(c: &mut Criterion) {
    for (name, build, settings) in SCENES {
        let mut g = c.benchmark_group(format!("step/{name}"));
        let mut s = seed_scene(name);
        for _ in 0..30 {
            s.step(1.0 / 60.0);
        }
        g.throughput(Throughput::Elements(s.particles.len() as u64));
        g.bench_function("seed design (1 x 7)", |b| {
            b.iter(|| s.step(black_box(1.0 / 60.0)))
        });
        for &(sub, it) in settings {
            let mut w = world(build, sub, it);
            g.throughput(Throughput::Elements(w.points().len() as u64));
            g.bench_function(format!("verlet ({sub} x {it})"), |b| {
                b.iter(|| w.step(black_box(1.0 / 60.0)).unwrap())
            });
        }
        g.finish();
    }
}

fn summary() {
    println!("\nsummary (medians of 15 batches of 10 steps):");
    for (name, build, settings) in SCENES {
        let mut s = seed_scene(name);
        let seed = median(15, 10, || s.step(1.0 / 60.0));
        let mut line = format!("{name:<16} seed {:>9.1} us;", seed.as_secs_f64() * 1e6);
        for &(sub, it) in settings {
            let mut w = world(build, sub, it);
            let t = median(15, 10, || w.step(1.0 / 60.0).unwrap());
            let _ = write!(
                line,
                " verlet {sub} x {it} {:>9.1} us ({:.2}x the seed's time);",
                t.as_secs_f64() * 1e6,
                t.as_secs_f64() / seed.as_secs_f64()
            );
        }
        println!("{}", line.trim_end_matches(';'));
    }
    let mut a = world(rope_64_coloured, 1, 7);
    let same = median(15, 10, || a.step(1.0 / 60.0).unwrap());
    let mut b = world(rope_64_coloured, 8, 2);
    let default = median(15, 10, || b.step(1.0 / 60.0).unwrap());
    println!(
        "{:<15} verlet 1 x 7 {:>10.1} us; verlet 8 x 2 {:>10.1} us (the same rope, coloured solver)",
        "rope 64",
        same.as_secs_f64() * 1e6,
        default.as_secs_f64() * 1e6
    );
    sleep_summary();
}

/// `count` of the hundred blobs on a floor with friction, damped, with sleeping on.
fn resting_blobs(count: usize) -> World {
    let mut w = World::new(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep::default()),
        ..Default::default()
    })
    .unwrap();
    w.set_profiling(false);
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    w.edit_stage(l.links, |d, _| d.set_solver(Solver::Coloured))
        .unwrap();
    let ground = Material::default().with_friction(0.6, 0.5).unwrap();
    l.add_ground(&mut w, 0.0, ground).unwrap();
    for k in 0..count {
        let centre = vec2((k % 10) as f32 * 0.8, 0.5 + (k / 10) as f32 * 0.8);
        scene::blob(&mut w, l.links, l.areas, &BlobSpec::new(centre, 0.3, 32)).unwrap();
    }
    w
}

/// What sleeping saves: the resting blobs' step once they are still, awake and asleep.
fn sleep_summary() {
    let mut w = resting_blobs(100);
    let frames = (1..=60 * 60).find(|_| {
        w.step(1.0 / 60.0).unwrap();
        w.is_asleep()
    });
    let Some(frames) = frames else {
        println!("resting blobs: not asleep after 60 s");
        return;
    };
    let asleep = median(15, 10, || w.step(1.0 / 60.0).unwrap());
    // One blob kept moving by a force on one of its points, every frame: it stays awake,
    // the 99 others sleep on.
    let mut frame = 0usize;
    let mut sway = |w: &mut World| {
        let push = vec2(0.3 * (frame as f32 * 0.05).sin(), 0.0);
        w.apply_force(0, push).unwrap();
        w.step(1.0 / 60.0).unwrap();
        frame += 1;
    };
    let one_awake = median(15, 10, || sway(&mut w));
    let sleeping = w.sleeping_points();
    // That blob in a world of its own, swayed the same way: what sleeping cannot save.
    let mut lone = resting_blobs(1);
    let alone = median(15, 10, || sway(&mut lone));
    // The same still scene kept awake: a world without sleeping, stepped as long.
    let mut awake = resting_blobs(100);
    awake
        .set_config(WorldConfig {
            sleep: None,
            ..*awake.config()
        })
        .unwrap();
    for _ in 0..frames {
        awake.step(1.0 / 60.0).unwrap();
    }
    let still = median(15, 10, || awake.step(1.0 / 60.0).unwrap());
    println!(
        "resting blobs (100 x 32, friction, damped, 8 x 2): asleep after {frames} frames; a still step {:.1} us awake, {:.3} us asleep, {:.1} us with one blob kept moving ({sleeping} points asleep; {:.1} us for that blob alone)",
        still.as_secs_f64() * 1e6,
        asleep.as_secs_f64() * 1e6,
        one_awake.as_secs_f64() * 1e6,
        alone.as_secs_f64() * 1e6
    );
}

fn main() {
    report::main_with_summary(benches, summary);
}
