//! The fixed costs of a step: an empty world, one point, one pendulum, and one stage of
//! each kind holding one constraint, each against the same world without it, beside the
//! seed design's loop on the pendulum measured in the same run.
//!
//! `cargo bench --bench overhead` prints a table of nanoseconds per 60 Hz frame, the cost of
//! a substep (from 8 substeps against one) and of one stage call (a world with the stage
//! against the same points without it). Each figure is the median over 41 rounds of the
//! first 1,000 frames of its scene, built afresh (untimed) at the start of every round, each
//! round at another depth of the stack (`report::at_stack_depth`), the scenes taking turns
//! within a round: a slow spell of the machine then falls on all of
//! them alike, and no scene drifts into a state the others are not in (the seed's damped
//! pendulum slows into subnormal numbers within a few thousand frames).

#[path = "common/seed.rs"]
mod seed;

#[path = "common/report.rs"]
mod report;

use std::hint::black_box;
use std::time::Instant;

use criterion::Criterion;
use verlet::constraints::{Area, AreaConstraints, DistanceConstraints, Link, Projection};
use verlet::prelude::*;
use verlet::world::step_all;

const DT: f32 = 1.0 / 60.0;

/// A world of `substeps` x 1 iteration, profiling off, with `points` points 1 m apart
/// along x, the first pinned when `pin`.
fn world(substeps: u32, points: usize, pin: bool) -> World {
    let config = WorldConfig {
        substeps,
        iterations: 1,
        ..WorldConfig::default()
    };
    let mut w = World::new(config).expect("valid settings");
    w.set_profiling(false);
    for k in 0..points {
        let p = Point::new(vec2(k as f32, 0.0));
        w.add_point(if pin && k == 0 { p.pinned() } else { p })
            .expect("a finite point");
    }
    w
}

/// The pendulum: a pinned pivot, one 1 kg point 1 m away, one rigid link.
fn pendulum(substeps: u32) -> World {
    let mut w = world(substeps, 2, true);
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .expect("a new stage");
    w.edit_stage(links, |d, p| d.add(p, 0, 1, Link::rigid()))
        .expect("a valid link");
    w
}

/// Three free points and one area constraint on them.
fn triangle() -> World {
    let mut w = world(1, 3, false);
    w.set_position(2, vec2(0.5, 1.0))
        .expect("a finite position");
    let areas = w
        .add_stage(AreaConstraints::new(Projection::Xpbd))
        .expect("a new stage");
    w.edit_stage(areas, |a, p| a.add(p, [0, 1, 2], Area::incompressible()))
        .expect("a valid polygon");
    w
}

/// One free point above a ground plane far below, which it does not reach within the
/// 1,000 frames of a round.
fn over_a_plane() -> World {
    let mut w = world(1, 1, false);
    let mut planes = Planes::new();
    planes.add(
        Plane::new(vec2(0.0, 1.0), vec2(0.0, -1e9)).expect("a valid plane"),
        Material::default(),
    );
    w.add_stage(planes).expect("a new stage");
    w
}

/// A scene to time: built afresh each round, then stepped one frame per call.
type Scene = Box<dyn Fn() -> Box<dyn FnMut()>>;

/// Each scene's time per frame in ns: the median over `rounds` rounds of the first `frames`
/// frames of a fresh copy, the scenes taking turns within each round.
fn interleaved(rounds: usize, frames: usize, scenes: &[Scene]) -> Vec<f64> {
    let mut times = vec![Vec::with_capacity(rounds); scenes.len()];
    for round in 0..rounds {
        for (scene, t) in scenes.iter().zip(&mut times) {
            let mut step = scene();
            let ns = report::at_stack_depth(round, &mut || {
                let start = Instant::now();
                for _ in 0..frames {
                    step();
                }
                start.elapsed().as_secs_f64() * 1e9 / frames as f64
            });
            t.push(ns);
        }
    }
    times
        .into_iter()
        .map(|mut t| {
            t.sort_by(f64::total_cmp);
            t[t.len() / 2]
        })
        .collect()
}

/// A scene of `build`'s world.
fn scene(build: impl Fn() -> World + 'static) -> Scene {
    Box::new(move || {
        let mut w = build();
        Box::new(move || w.step(black_box(DT)).expect("a valid step"))
    })
}

fn benches(c: &mut Criterion) {
    let mut w = pendulum(1);
    c.bench_function("overhead/pendulum 1 x 1", |b| {
        b.iter(|| w.step(black_box(DT)).expect("a valid step"))
    });
}

fn summary() {
    let seed_pendulum: Scene = Box::new(|| {
        let mut seed = seed::SeedWorld::default();
        drop(seed::rope(&mut seed, vec2(0.0, 0.0), vec2(1.0, 0.0), 1));
        Box::new(move || seed.step(black_box(DT)))
    });
    let scenes = vec![
        seed_pendulum,
        scene(|| world(1, 0, false)),
        scene(|| world(1, 1, false)),
        scene(|| world(8, 1, false)),
        scene(|| pendulum(1)),
        scene(|| pendulum(8)),
        scene(|| world(1, 2, true)),
        scene(|| world(1, 3, false)),
        scene(triangle),
        scene(over_a_plane),
    ];
    let t = interleaved(41, 1000, &scenes);
    let [
        seed_ns,
        empty,
        one,
        one_8,
        pend,
        pend_8,
        two,
        three,
        tri,
        plane,
    ] = t[..]
    else {
        unreachable!("ten scenes")
    };
    println!(
        "\nfixed costs (ns per 60 Hz frame, 1 iteration a substep; medians of 41 interleaved rounds of the first 1,000 frames):"
    );
    println!("| world | 1 substep | 8 substeps | per substep |");
    println!("|---|---|---|---|");
    println!("| seed design, pendulum (1 x 7) | {seed_ns:.1} | | |");
    println!("| empty | {empty:.1} | | |");
    println!(
        "| one free point | {one:.1} | {one_8:.1} | {:.1} |",
        (one_8 - one) / 7.0
    );
    println!(
        "| pendulum (pin, point, one link) | {pend:.1} ({:.1}x the seed) | {pend_8:.1} | {:.1} |",
        pend / seed_ns,
        (pend_8 - pend) / 7.0
    );
    println!("\none stage call (a world with it, 1 x 1, against the same points without it):");
    println!("| stage | with it | without | the call |");
    println!("|---|---|---|---|");
    println!(
        "| distance, one link | {pend:.1} | {two:.1} | {:.1} |",
        pend - two
    );
    println!(
        "| area, one triangle | {tri:.1} | {three:.1} | {:.1} |",
        tri - three
    );
    println!(
        "| planes, one plane, no contact | {plane:.1} | {one:.1} | {:.1} |",
        plane - one
    );
}

/// 10,000 small worlds (an 8-link rope each, at the defaults) stepped one by one on this
/// thread, and with `step_all` on pools of one and two threads: ns per world-frame, the
/// median of 11 rounds of 10 frames, the three taking turns.
fn many_worlds() {
    let build = || -> Vec<World> {
        (0..10_000)
            .map(|k| {
                let mut w = World::new(WorldConfig::default()).expect("valid settings");
                w.set_profiling(false);
                let links = w
                    .add_stage(DistanceConstraints::new(Projection::default()))
                    .expect("a new stage");
                let x = 0.001 * k as f32;
                scene::rope(
                    &mut w,
                    links,
                    &RopeSpec::new(vec2(x, 0.0), vec2(x + 1.0, 0.0), 8),
                )
                .expect("a valid rope");
                w
            })
            .collect()
    };
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a pool")
    };
    let (one, two) = (pool(1), pool(2));
    let (mut alone, mut on_one, mut on_two) = (build(), build(), build());
    let frames = 10;
    let per = |t: Instant, n: usize| t.elapsed().as_secs_f64() * 1e9 / (frames * n) as f64;
    let mut times = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..11 {
        let t = Instant::now();
        for _ in 0..frames {
            for w in &mut alone {
                w.step(black_box(DT)).expect("a valid step");
            }
        }
        times[0].push(per(t, alone.len()));
        for (k, (worlds, pool)) in [(&mut on_one, &one), (&mut on_two, &two)]
            .into_iter()
            .enumerate()
        {
            let t = Instant::now();
            pool.install(|| {
                for _ in 0..frames {
                    step_all(worlds, black_box(DT)).expect("a valid step");
                }
            });
            times[k + 1].push(per(t, worlds.len()));
        }
    }
    let [a, b, c] = times.map(|mut t| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    });
    println!(
        "\n10,000 worlds, an 8-link rope each at 8 x 2 (ns per world-frame, medians of 11 rounds of 10 frames):"
    );
    println!("| one by one | step_all, 1 thread | step_all, 2 threads | 2 threads against 1 |");
    println!("|---|---|---|---|");
    println!("| {a:.0} | {b:.0} | {c:.0} | {:.2}x |", b / c);
}

fn main() {
    report::main_with_summary(benches, || {
        summary();
        many_worlds();
    });
}
