//! Whole-world steps of the canonical scenes, each against the seed design in the same run.
//!
//! `cargo bench --bench step`. Throughput is in points per second. verlet runs each scene
//! twice: at the seed's own settings (one substep of 7 iterations, as the seed loop does) and
//! at verlet's defaults (8 substeps of 2 iterations, which buy far more accuracy; see
//! docs/ACCURACY.md). A summary of the ratios follows criterion's report.

#[path = "common/seed.rs"]
mod seed;

use std::hint::black_box;

#[path = "common/report.rs"]
mod report;
use report::median;

use criterion::{Criterion, Throughput};
use verlet::constraints::{DistanceConstraints, Projection, Solver};
use verlet::prelude::*;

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
        "cloth 128x128" => seed::cloth(&mut w, 128),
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

const SCENES: [(&str, Build); 4] = [
    ("rope 64", rope_64),
    ("cloth 128x128", cloth_128),
    ("100 blobs x 32", blobs_100),
    ("arm 8", arm_8),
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
    for (name, build) in SCENES {
        let mut g = c.benchmark_group(format!("step/{name}"));
        let mut s = seed_scene(name);
        for _ in 0..30 {
            s.step(1.0 / 60.0);
        }
        g.throughput(Throughput::Elements(s.particles.len() as u64));
        g.bench_function("seed design (1 x 7)", |b| {
            b.iter(|| s.step(black_box(1.0 / 60.0)))
        });
        for (sub, it) in [(1, 7), (8, 2)] {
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
    for (name, build) in SCENES {
        let mut s = seed_scene(name);
        let seed = median(15, 10, || s.step(1.0 / 60.0));
        let mut a = world(build, 1, 7);
        let same = median(15, 10, || a.step(1.0 / 60.0).unwrap());
        let mut b = world(build, 8, 2);
        let default = median(15, 10, || b.step(1.0 / 60.0).unwrap());
        println!(
            "{name:<15} seed {:>10.1} us; verlet 1 x 7 {:>10.1} us ({:.1}x faster); verlet 8 x 2 {:>10.1} us ({:.1}x the seed's time)",
            seed.as_secs_f64() * 1e6,
            same.as_secs_f64() * 1e6,
            seed.as_secs_f64() / same.as_secs_f64(),
            default.as_secs_f64() * 1e6,
            default.as_secs_f64() / seed.as_secs_f64()
        );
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
