//! Integration alone, and a world that holds nothing but points against bare integration.
//!
//! `cargo bench --bench integration`. Throughput is in points per second.

use std::hint::black_box;
use std::time::Duration;

#[path = "common/report.rs"]
mod report;
use report::median;

use criterion::{Criterion, Throughput};
use verlet::prelude::*;
use verlet::{Points, integrate};

fn cloud(n: usize) -> Vec<Point> {
    (0..n)
        .map(|k| {
            let x = k as f32 * 1e-3;
            Point::new(vec2(x, (x * 7.0).sin())).with_velocity(vec2((x * 3.0).cos(), 1.0))
        })
        .collect()
}

fn points(n: usize) -> Points {
    let mut p = Points::new();
    p.add_all(&cloud(n)).unwrap();
    p
}

const G: Vec2 = Vec2::new(0.0, -9.81);

/// One substep of integration in a steady run of them: a commit and the next prediction,
/// together, as a world with no velocity work does them.
fn substep(p: &mut Points, h: f32) {
    integrate::commit_predict(p, h, next(h));
}

fn substep_parallel(p: &mut Points, h: f32, threads: u32) {
    integrate::commit_predict_parallel(p, h, next(h), threads);
}

/// The next substep, as a world without applied forces predicts it.
fn next(h: f32) -> integrate::NextSubstep {
    integrate::NextSubstep {
        h,
        gravity: G,
        damping: Damping::SEED,
        forces: false,
    }
}

/// One substep as two passes: predict, then commit.
fn substep_apart(p: &mut Points, h: f32) {
    integrate::predict(p, h, h, G, Damping::SEED);
    integrate::commit(p, h);
}

/// Bare integration of a step of 8 substeps: predict, commit and predict together 7 times,
/// commit.
fn step(p: &mut Points, h: f32) {
    integrate::predict(p, h, h, G, Damping::SEED);
    for _ in 0..7 {
        substep(p, h);
    }
    integrate::commit(p, h);
}

fn only_points(n: usize, threads: u32) -> World {
    let mut w = World::new(WorldConfig {
        damping: Damping::SEED,
        ..Default::default()
    })
    .unwrap();
    w.set_threads(threads).unwrap();
    w.set_profiling(false);
    w.add_points(&cloud(n)).unwrap();
    w
}

fn benches(c: &mut Criterion) {
    let h = 1.0 / 480.0;
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for n in [1_000usize, 100_000, 1_000_000] {
        let mut g = c.benchmark_group(format!("integration/{n} points"));
        g.throughput(Throughput::Elements(n as u64));
        if n >= 1_000_000 {
            g.sample_size(20);
        }
        let mut p = points(n);
        g.bench_function("one substep, 1 thread", |b| {
            b.iter(|| substep(&mut p, black_box(h)))
        });
        g.bench_function("one substep, 2 threads", |b| {
            two.install(|| b.iter(|| substep_parallel(&mut p, black_box(h), 2)))
        });
        // A world step is 8 substeps; a world with only points should cost 8 of the above.
        g.throughput(Throughput::Elements(8 * n as u64));
        let mut w = only_points(n, 1);
        g.bench_function("world step of points only (8 substeps)", |b| {
            b.iter(|| w.step(black_box(1.0 / 60.0)).unwrap())
        });
        g.finish();
    }
}

fn summary() {
    println!("\nsummary (medians of 21 batches):");
    let h = 1.0 / 480.0;
    for n in [1_000usize, 100_000, 1_000_000] {
        let inner = (1_000_000 / n).clamp(2, 400);
        let mut p = points(n);
        let bare = median(21, inner, || step(&mut p, h));
        let apart = median(21, inner, || {
            for _ in 0..8 {
                substep_apart(&mut p, h);
            }
        });
        let flushed = median(21, inner, || {
            for _ in 0..8 {
                integrate::predict(&mut p, h, h, G, Damping::SEED);
                integrate::commit_flush(&mut p, h);
            }
        });
        let mut w = only_points(n, 1);
        let world = median(21, inner, || w.step(1.0 / 60.0).unwrap());
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let mut q = points(n);
        let par = two.install(|| median(21, inner, || substep_parallel(&mut q, h, 2))) * 8;
        let ns = |d: Duration| d.as_secs_f64() * 1e9 / (8 * n) as f64;
        println!(
            "{n:>9} points: bare integration {:.3} ns per point-substep, world of points only {:.3} ({:+.1} %), 2 threads {:.3} ({:.2}x)",
            ns(bare),
            ns(world),
            100.0 * (world.as_secs_f64() / bare.as_secs_f64() - 1.0),
            ns(par),
            bare.as_secs_f64() / par.as_secs_f64()
        );
        println!(
            "{:>9}         predict and commit in passes of their own: {:.3} ({:+.1} %); and with the flush in every commit (commit_flush): {:+.1} % over that",
            "",
            ns(apart),
            100.0 * (apart.as_secs_f64() / bare.as_secs_f64() - 1.0),
            100.0 * (flushed.as_secs_f64() / apart.as_secs_f64() - 1.0)
        );
    }
    println!(
        "bytes per point: {} (ten f32 arrays: position, velocity, inverse mass, radius, force, commit residual)",
        10 * 4
    );
}

fn main() {
    report::main_with_summary(benches, summary);
}
