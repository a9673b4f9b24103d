//! Distance constraints on cloth: the engine's sweeps against the yardstick and the seed.
//!
//! `cargo bench --bench distance`. Throughput is in constraint projections per second.
//! After criterion's own report, a summary prints the ratios `docs/PERFORMANCE.md` quotes.

#[path = "common/seed.rs"]
mod seed;
#[path = "common/yardstick.rs"]
mod yardstick;

use std::hint::black_box;
use std::time::Duration;

#[path = "common/report.rs"]
mod report;
use report::median;

use criterion::{Criterion, Throughput};
use verlet::constraints::{DistanceConstraints, Link, Projection, Solver};
use verlet::prelude::*;
use verlet::world::PARALLEL_MIN_POINTS;
use verlet::{PointStorage, Points, PointsMut, integrate};

/// A cloth of `n` x `n` points in the layout of `scene::cloth`, with its links in one set.
fn cloth_stage(n: usize, solver: Solver) -> (Points, DistanceConstraints) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
    scene::cloth(
        &mut w,
        links,
        &ClothSpec {
            point_mass: 0.01,
            ..ClothSpec::new(vec2(0.0, 0.0), n, n)
        },
    )
    .unwrap();
    let mut points = Points::new();
    let pts: Vec<Point> = w
        .points()
        .positions()
        .enumerate()
        .map(|(i, p)| {
            let pt = Point::new(p).with_mass(0.01);
            if w.points().inverse_mass(i) == Some(0.0) {
                pt.pinned()
            } else {
                pt
            }
        })
        .collect();
    points.add_all(&pts).unwrap();
    let d = w.stage(links).unwrap();
    let mut set = DistanceConstraints::new(Projection::Xpbd);
    set.set_solver(solver).unwrap();
    let all: Vec<_> = (0..d.len())
        .map(|k| {
            let (a, b) = d.points(k).unwrap();
            (a, b, Link::rigid())
        })
        .collect();
    set.add_all(&points, all).unwrap();
    (points, set)
}

/// Sweeps a substep: the seed design's iteration count, at which the summary compares the
/// two.
const ITERATIONS: u32 = 7;

/// Sweeps of one stage over a sagging cloth, in substeps of [`ITERATIONS`] sweeps.
struct Sweeper {
    points: Points,
    set: DistanceConstraints,
    ctx: StepContext,
}

impl Sweeper {
    /// `forces`: whether the set reports forces (off by default).
    fn new(n: usize, solver: Solver, threads: u32, forces: bool) -> Self {
        let (mut points, mut set) = cloth_stage(n, solver);
        set.set_forces(forces);
        let mut ctx = StepContext::new(1.0 / 60.0, 1, ITERATIONS, vec2(0.0, -9.81));
        ctx.threads = threads;
        integrate::predict(&mut points, ctx.dt, 0.0, ctx.gravity, Damping::NONE);
        let mut s = Sweeper { points, set, ctx };
        s.substep();
        s
    }

    /// One of a substep's later sweeps (the first, which also stores the start offsets,
    /// ran in `new`).
    fn sweep(&mut self) {
        let mut view = PointsMut::from_slices(self.points.slices_mut());
        self.set.solve(&mut view, &self.ctx.at(0, 1));
    }

    /// A whole substep's work for the stage: its start, then [`ITERATIONS`] sweeps. The
    /// start positions stay as they are, so it sweeps the same sagging cloth every time.
    fn substep(&mut self) {
        let mut view = PointsMut::from_slices(self.points.slices_mut());
        self.set.begin_substep(&mut view, &self.ctx);
        for k in 0..ITERATIONS {
            self.set.solve(&mut view, &self.ctx.at(0, k));
        }
    }
}

fn seed_cloth(n: usize) -> seed::SeedWorld {
    let mut w = seed::SeedWorld::default();
    seed::cloth(&mut w, n);
    w
}

/// The median time of `work` on a world's threads, as a world of `points` points steps:
/// below [`PARALLEL_MIN_POINTS`] on the calling thread, which is where a world steps so
/// few points; above, in `pool`, all 15 batches in one `install` with the pool's other
/// threads kept looking for work meanwhile ([`at_hand`]), as a world steps inside its pool.
fn in_pool(
    pool: &rayon::ThreadPool,
    points: usize,
    inner: usize,
    work: impl FnMut() + Send,
) -> Duration {
    if points < PARALLEL_MIN_POINTS {
        return median(15, inner, work);
    }
    at_hand(pool, || median(15, inner, work))
}

/// Runs `work` in `pool` while its other threads look for work, taking each job a sweep
/// hands out the moment it appears, as a world's step keeps them: a thread left to sleep
/// between sweeps joins a 20 µs sweep too late, and whole measurements then ran at
/// one-thread speed.
fn at_hand<R: Send>(pool: &rayon::ThreadPool, work: impl FnOnce() -> R + Send) -> R {
    let helpers = pool.current_num_threads().saturating_sub(1) as u32;
    pool.install(|| verlet::parallel::with_helpers(helpers, work))
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn benches(c: &mut Criterion) {
    for n in [128usize, 512] {
        let mut g = c.benchmark_group(format!("distance sweep/cloth {n}x{n}"));
        g.sample_size(if n > 256 { 20 } else { 60 });
        let constraints = 2 * n * (n - 1);
        g.throughput(Throughput::Elements(constraints as u64));

        let mut y = yardstick::Yardstick::cloth(n);
        y.sag(1e-4);
        g.bench_function("yardstick, vectorised", |b| b.iter(|| y.sweep_vector()));
        g.bench_function("yardstick, SSE2", |b| b.iter(|| y.sweep_scalar()));
        g.bench_function("lean yardstick, vectorised", |b| b.iter(|| y.sweep_lean()));
        let mut s = Sweeper::new(n, Solver::Coloured, 1, false);
        g.bench_function("verlet coloured, 1 thread", |b| b.iter(|| s.sweep()));
        let two = pool(2);
        let mut s2 = Sweeper::new(n, Solver::Coloured, 2, false);
        two.install(|| s2.sweep());
        g.bench_function("verlet coloured, 2 threads", |b| {
            // Where a world of this many points steps: on the calling thread below
            // PARALLEL_MIN_POINTS, else inside the pool for the whole measurement (a hop
            // into the pool per sweep would be timed too).
            if n * n < PARALLEL_MIN_POINTS {
                b.iter(|| s2.sweep())
            } else {
                at_hand(&two, || b.iter(|| s2.sweep()))
            }
        });
        let mut f = Sweeper::new(n, Solver::Coloured, 1, true);
        g.bench_function("verlet coloured, forces on, 1 thread", |b| {
            b.iter(|| f.sweep())
        });
        let mut gs = Sweeper::new(n, Solver::GaussSeidel, 1, false);
        g.bench_function("verlet insertion order", |b| b.iter(|| gs.sweep()));
        if n <= 128 {
            // The seed runs whole 7-iteration steps; one step is 7 sweeps.
            let mut w = seed_cloth(n);
            g.throughput(Throughput::Elements(w.projections() as u64));
            g.bench_function("seed design, 7-iteration step", |b| {
                b.iter(|| w.step(black_box(1.0 / 60.0)))
            });
        }
        g.finish();
    }
}

fn summary() {
    println!(
        "\nsummary (medians of 15 batches; ns per projection; verlet in substeps of 7 sweeps, one of its later sweeps unless said):"
    );
    assert!(
        yardstick::Yardstick::vector_matches_portable(33),
        "the yardstick's vector sweep must give the portable sweep's bits"
    );
    for n in [128usize, 512] {
        let m = (2 * n * (n - 1)) as f64;
        let inner = if n > 256 { 4 } else { 50 };
        let per = |d: Duration| d.as_secs_f64() * 1e9 / m;
        let mut y = yardstick::Yardstick::cloth(n);
        y.sag(1e-4);
        let yv = per(median(15, inner, || y.sweep_vector()));
        let ys = per(median(15, inner, || y.sweep_scalar()));
        let yl = per(median(15, inner, || y.sweep_lean()));
        let two = pool(2);
        let mut s = Sweeper::new(n, Solver::Coloured, 1, false);
        let e1 = per(median(15, inner, || s.sweep()));
        let whole = median(15, (inner / 7).max(1), || s.substep());
        let w1 = per(whole) / ITERATIONS as f64;
        let mut s2 = Sweeper::new(n, Solver::Coloured, 2, false);
        let e2 = per(in_pool(&two, n * n, inner, || s2.sweep()));
        let mut f = Sweeper::new(n, Solver::Coloured, 1, true);
        let f1 = per(median(15, inner, || f.sweep()));
        let mut f2 = Sweeper::new(n, Solver::Coloured, 2, true);
        let f2 = per(in_pool(&two, n * n, inner, || f2.sweep()));
        let mut gs = Sweeper::new(n, Solver::GaussSeidel, 1, false);
        let eg = per(median(15, inner, || gs.sweep()));
        println!(
            "cloth {n}x{n} ({m} links): verlet coloured {e1:.3} (1 thread) {e2:.3} (2 threads), insertion order {eg:.3}; lean yardstick {yl:.3}"
        );
        println!(
            "  force output on: verlet coloured {f1:.3} (1 thread) {f2:.3} (2 threads); yardstick {yv:.3}, yardstick SSE2 {ys:.3}"
        );
        println!(
            "  verlet coloured / yardstick: {:.2}x the time per projection (against the lean one); {:.2}x (force output on, against the general one)",
            e1 / yl,
            f1 / yv
        );
        println!(
            "  a whole substep of {ITERATIONS} sweeps, its start and its first sweep (which stores the start offsets) included: {w1:.3} per projection, {:.2}x the lean yardstick's",
            w1 / yl
        );
        println!(
            "  2 threads over 1: {:.2}x the speed ({:.2}x with force output on)",
            e1 / e2,
            f1 / f2
        );
        if n <= 128 {
            let mut w = seed_cloth(n);
            let seed =
                median(15, 4, || w.step(1.0 / 60.0)).as_secs_f64() * 1e9 / w.projections() as f64;
            println!(
                "  seed design: {seed:.3} ns per projection; verlet coloured on one thread does {:.1}x its projections per second ({:.1}x with force output on; {:.1}x over whole substeps)",
                seed / e1,
                seed / f1,
                seed / w1
            );
        }
    }
}

fn main() {
    report::main_with_summary(benches, summary);
}
