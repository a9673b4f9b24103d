//! Run time against error on the reference problems of `verlet::reference`.
//!
//! Sweeps substeps {1, 2, 4, ..., 128} x iterations {1, 2, 4, 8, 16} x projection {PBD, XPBD,
//! SHAKE} (and, on the chain problems, the direct chain solver) at 60 Hz; the 128 x 128
//! curtain, hanging and swinging, over substeps {1, 2, 4, 8, 16} x iterations {1, 2}, with
//! the coloured and mesh solvers and tethers besides. For every problem it prints the
//! Pareto front, writes every run to a CSV file and draws an SVG chart of error against run
//! time per frame with the front marked, then prints the comparisons `docs/ACCURACY.md`
//! reads, the curtain's against the seed design's 1 x 7 frame of the same cloth measured in
//! the same run.
//!
//! `cargo bench --bench accuracy` writes to `target/accuracy/`;
//! `VERLET_ACCURACY_OUT=docs/accuracy cargo bench --bench accuracy` refreshes the committed
//! copy. `VERLET_ACCURACY_QUICK=1` sweeps a coarser grid, for a smoke run;
//! `VERLET_ACCURACY_ONLY=curtain` runs only the problems whose name starts so.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use verlet::constraints::{Projection, Solver};
use verlet::reference::*;

#[path = "common/report.rs"]
mod report;
use report::Plot;

#[path = "common/seed.rs"]
mod seed;

/// One line of the sweep: a projection with a solver.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Series {
    name: &'static str,
    projection: Projection,
    solver: Solver,
    /// Whether hanging bodies get tethers (`scene::tethers`).
    tethers: bool,
    colour: &'static str,
}

const GS: [Series; 3] = [
    Series {
        name: "PBD",
        projection: Projection::Pbd,
        solver: Solver::GaussSeidel,
        tethers: false,
        colour: "#d62728",
    },
    Series {
        name: "XPBD",
        projection: Projection::Xpbd,
        solver: Solver::GaussSeidel,
        tethers: false,
        colour: "#1f77b4",
    },
    Series {
        name: "SHAKE",
        projection: Projection::Shake,
        solver: Solver::GaussSeidel,
        tethers: false,
        colour: "#2ca02c",
    },
];

const DIRECT: [Series; 2] = [
    Series {
        name: "XPBD direct",
        projection: Projection::Xpbd,
        solver: Solver::Direct,
        tethers: false,
        colour: "#9467bd",
    },
    Series {
        name: "SHAKE direct",
        projection: Projection::Shake,
        solver: Solver::Direct,
        tethers: false,
        colour: "#8c564b",
    },
];

const MESH: [Series; 4] = [
    Series {
        name: "XPBD coloured",
        projection: Projection::Xpbd,
        solver: Solver::Coloured,
        tethers: false,
        colour: "#ff7f0e",
    },
    Series {
        name: "XPBD coloured + tethers",
        projection: Projection::Xpbd,
        solver: Solver::Coloured,
        tethers: true,
        colour: "#bcbd22",
    },
    Series {
        name: "XPBD default (mesh)",
        projection: Projection::Xpbd,
        solver: Solver::Auto,
        tethers: false,
        colour: "#9467bd",
    },
    Series {
        name: "XPBD default + tethers",
        projection: Projection::Xpbd,
        solver: Solver::Auto,
        tethers: true,
        colour: "#17becf",
    },
];

/// Runs a problem under settings, with tethers or not: its error and the run time per
/// frame.
type Measure = Box<dyn Fn(&Settings, bool) -> (f64, Duration)>;

/// Which solvers a problem is swept with, and over which grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Points and single links: Gauss-Seidel.
    Points,
    /// Chains: Gauss-Seidel and the direct solver.
    Chains,
    /// The curtain: Gauss-Seidel, coloured and mesh, with and without tethers, over
    /// substeps {1, 2, 4, 8, 16} x iterations {1, 2}.
    Mesh,
}

/// A measured quantity of a reference problem.
struct Problem {
    /// File name and chart title.
    slug: &'static str,
    title: &'static str,
    unit: &'static str,
    kind: Kind,
    measure: Measure,
}

#[derive(Debug, Clone, Copy)]
struct Run {
    series: usize,
    substeps: u32,
    iterations: u32,
    micros: f64,
    error: f64,
}

fn problems() -> Vec<Problem> {
    let swing = converged_rope(RopeStart::Horizontal, 1.0, 4096);
    let hang = converged_rope(RopeStart::Hanging, 2.0, 4096);
    let first = |o: Outcome| (o.error, o.time_per_frame);
    let second = |o: Outcome| (o.second, o.time_per_frame);
    let theta = 30f32.to_radians();
    vec![
        Problem {
            slug: "free_fall",
            title: "free fall: largest position error over 2 s",
            unit: "m",
            kind: Kind::Points,
            measure: Box::new(move |s, _| first(free_fall_error(s))),
        },
        Problem {
            slug: "pendulum_period",
            title: "pendulum (1 m, 30 deg, 60 s): relative period error",
            unit: "",
            kind: Kind::Points,
            measure: Box::new(move |s, _| first(pendulum(s, theta, 60.0))),
        },
        Problem {
            slug: "pendulum_energy",
            title: "pendulum (1 m, 30 deg, 60 s): largest relative energy error",
            unit: "",
            kind: Kind::Points,
            measure: Box::new(move |s, _| second(pendulum(s, theta, 60.0))),
        },
        Problem {
            slug: "spring",
            title: "spring-mass (k = 100 N/m, 1 kg): relative frequency error",
            unit: "",
            kind: Kind::Points,
            measure: Box::new(move |s, _| first(spring(s, 100.0, 10.0))),
        },
        Problem {
            slug: "hanging_rope",
            title: "hanging rope (16 links, 2 s): RMS distance from the converged run",
            unit: "m",
            kind: Kind::Chains,
            measure: Box::new(move |s, _| first(rope(s, RopeStart::Hanging, 2.0, &hang))),
        },
        Problem {
            slug: "swinging_rope",
            title: "swinging rope (16 links, 1 s): RMS distance from the converged run",
            unit: "m",
            kind: Kind::Chains,
            measure: Box::new(move |s, _| first(rope(s, RopeStart::Horizontal, 1.0, &swing))),
        },
        Problem {
            slug: "heavy_chain",
            title: "heavy chain (20 x 1 kg, end 1e5 kg): largest relative stretch over 3 s",
            unit: "",
            kind: Kind::Chains,
            measure: Box::new(move |s, _| first(heavy_chain(s, 1e5, 3.0))),
        },
        Problem {
            slug: "heavy_chain_force",
            title: "heavy chain: relative error of the top link's force",
            unit: "",
            kind: Kind::Chains,
            measure: Box::new(move |s, _| second(heavy_chain(s, 1e5, 3.0))),
        },
        Problem {
            slug: "blob",
            title: "pressure blob at rest (24 points, 3 s): largest relative area error",
            unit: "",
            kind: Kind::Points,
            measure: Box::new(move |s, _| first(blob_at_rest(s, 3.0))),
        },
        Problem {
            slug: "cantilever",
            title: "cantilever (20 points): relative error of the tip's sag against Euler-Bernoulli",
            unit: "",
            kind: Kind::Chains,
            measure: Box::new(move |s, _| first(cantilever(s, 6.0))),
        },
        Problem {
            slug: "ik",
            title: "IK arm (8 segments): mean distance from tip to target",
            unit: "m",
            kind: Kind::Points,
            measure: Box::new(move |s, _| first(ik_reach(s))),
        },
        curtain_problem(
            "curtain_rest",
            "curtain (128 x 128, hanging): largest strain after 2 s",
            CurtainStart::Hanging,
        ),
        curtain_problem(
            "curtain_swinging",
            "curtain (128 x 128, released sheared 20 deg): largest strain over 2 s",
            CurtainStart::Sheared,
        ),
    ]
}

/// The curtain from `start`, strain over 2 s (`reference::curtain_strain`).
fn curtain_problem(slug: &'static str, title: &'static str, start: CurtainStart) -> Problem {
    Problem {
        slug,
        title,
        unit: "",
        kind: Kind::Mesh,
        measure: Box::new(move |s, t| {
            let o = curtain_strain(s, CURTAIN, start, t, 2.0);
            (o.error, o.time_per_frame)
        }),
    }
}

fn series_of(p: &Problem) -> Vec<Series> {
    let mut all = GS.to_vec();
    match p.kind {
        Kind::Points => {}
        Kind::Chains => all.extend(DIRECT),
        Kind::Mesh => all.extend(MESH),
    }
    all
}

/// The curtain's size, and its settings grid (the full one, then the quick one).
const CURTAIN: usize = 128;
const CURTAIN_GRID: ([u32; 5], [u32; 2]) = ([1, 2, 4, 8, 16], [1, 2]);
const CURTAIN_QUICK: ([u32; 3], [u32; 1]) = ([1, 4, 16], [1]);

/// The runs no other run beats on both time and error, fastest first.
fn pareto(runs: &[Run]) -> Vec<Run> {
    let mut sorted: Vec<Run> = runs
        .iter()
        .copied()
        .filter(|r| r.error.is_finite())
        .collect();
    sorted.sort_by(|a, b| {
        a.micros
            .total_cmp(&b.micros)
            .then(a.error.total_cmp(&b.error))
    });
    let mut front: Vec<Run> = Vec::new();
    for r in sorted {
        if front.last().is_none_or(|f| r.error < f.error) {
            front.push(r);
        }
    }
    front
}

/// Error floor for the log axis: a few problems are solved to exactly zero by some runs.
const FLOOR: f64 = 1e-10;

fn svg(p: &Problem, series: &[Series], runs: &[Run]) -> String {
    let xs: Vec<f64> = runs.iter().map(|r| r.micros.log10()).collect();
    let ys: Vec<f64> = runs
        .iter()
        .map(|r| r.error.max(FLOOR).log10())
        .filter(|y| y.is_finite())
        .collect();
    let lo = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min).floor();
    let hi = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max).ceil();
    let (x0, y0) = (lo(&xs), lo(&ys));
    let (x1, y1) = (hi(&xs).max(x0 + 1.0), hi(&ys).max(y0 + 1.0));
    let mut plot = Plot::new(p.title, 760.0, 520.0, x0, x1);
    let (top, height) = (plot.top, plot.inner_height());
    let py = |y: f64| top + (y1 - y) / (y1 - y0) * height;
    for d in (y0 as i32)..=(y1 as i32) {
        plot.y_grid(py(d as f64), &format!("1e{d}"));
    }
    let unit = if p.unit.is_empty() {
        String::new()
    } else {
        format!(" ({})", p.unit)
    };
    plot.axes("run time per 60 Hz frame (us)", &format!("error{unit}"));
    // Runs: dot size grows with substeps.
    for r in runs.iter().filter(|r| r.error.is_finite()) {
        let se = series[r.series];
        let tip = format!(
            "{} {}x{}: {:.3e} at {:.2} us",
            se.name, r.substeps, r.iterations, r.error, r.micros
        );
        let (x, y) = (plot.px(r.micros.log10()), py(r.error.max(FLOOR).log10()));
        plot.dot(
            x,
            y,
            2.0 + (r.substeps as f64).log2() * 0.6,
            se.colour,
            0.55,
            &tip,
        );
    }
    // The Pareto front as a staircase.
    let mut path = String::new();
    for (k, r) in pareto(runs).iter().enumerate() {
        let (x, y) = (plot.px(r.micros.log10()), py(r.error.max(FLOOR).log10()));
        let _ = if k == 0 {
            write!(path, "M{x:.1},{y:.1}")
        } else {
            write!(path, " H{x:.1} V{y:.1}")
        };
    }
    plot.path(&path, "black", 1.5);
    for se in series {
        plot.legend(se.colour, se.name, false);
    }
    plot.legend("black", "Pareto front", true);
    plot.note("larger dot: more substeps");
    plot.finish()
}

/// "At equal run time per frame": the time budget is that of the dearest plain-PBD
/// iteration setting (one substep, up to 16 iterations). Returns the best PBD iteration
/// setting and the best substepped setting that costs no more per frame.
fn equal_time(runs: &[Run], series: &[Series], gs_only: bool) -> Option<(Run, Run)> {
    let plain = |r: &&Run| {
        let se = series[r.series];
        se.projection == Projection::Pbd && se.solver == Solver::GaussSeidel && r.substeps == 1
    };
    let budget = runs
        .iter()
        .filter(plain)
        .map(|r| r.micros)
        .fold(0.0, f64::max);
    let pbd = runs
        .iter()
        .filter(plain)
        .min_by(|a, b| a.error.total_cmp(&b.error))?;
    let sub = runs
        .iter()
        .filter(|r| r.substeps > 1 && r.micros <= budget)
        .filter(|r| !gs_only || series[r.series].solver == Solver::GaussSeidel)
        .min_by(|a, b| a.error.total_cmp(&b.error))?;
    Some((*pbd, *sub))
}

/// The seed design's 1 x 7 frame of a 128 x 128 cloth (the curtain's budget), in us: the
/// median of 15 batches of 10 frames.
fn seed_cloth_frame() -> f64 {
    let mut seed = seed::SeedWorld::default();
    seed::cloth(&mut seed, CURTAIN);
    report::median(15, 10, || seed.step(1.0 / 60.0)).as_secs_f64() * 1e6
}

/// Per series, the best run that costs no more than `budget` us per frame; then how the
/// default (the mesh solver, no tethers) compares with the best of all.
fn within_budget(runs: &[Run], series: &[Series], budget: f64) {
    println!("  within the seed design's 1 x 7 frame ({budget:.1} us):");
    let best_of = |keep: &dyn Fn(&Run) -> bool| {
        runs.iter()
            .filter(|r| r.micros <= budget && r.error.is_finite() && keep(r))
            .min_by(|a, b| a.error.total_cmp(&b.error))
            .copied()
    };
    for (k, se) in series.iter().enumerate() {
        match best_of(&|r| r.series == k) {
            Some(r) => println!("    {:<24} {}", se.name, describe(&r, series)),
            None => println!("    {:<24} no setting fits", se.name),
        }
    }
    let default = |r: &Run| {
        let se = series[r.series];
        se.solver == Solver::Auto && !se.tethers
    };
    // A strain below f32's epsilon is rounding: such strains count as equal.
    let floor = f64::from(f32::EPSILON);
    let untethered = |r: &Run| !series[r.series].tethers;
    for (what, keep) in [
        (
            "every solver, no tethers",
            &untethered as &dyn Fn(&Run) -> bool,
        ),
        ("every solver, tethers or not", &|_: &Run| true),
    ] {
        if let (Some(best), Some(ours)) = (best_of(keep), best_of(&default)) {
            println!(
                "    the default's strain is {:.2}x the best's within the budget ({what}; strains below {floor:.1e} taken as {floor:.1e})",
                ours.error.max(floor) / best.error.max(floor)
            );
        }
    }
}

fn describe(r: &Run, series: &[Series]) -> String {
    format!(
        "{} {}x{} ({:.3e} at {:.2} us/frame)",
        series[r.series].name, r.substeps, r.iterations, r.error, r.micros
    )
}

fn main() {
    // Under `cargo test --benches` (or `cargo bench -- --list`) do nothing.
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let out = PathBuf::from(
        std::env::var("VERLET_ACCURACY_OUT").unwrap_or_else(|_| "target/accuracy".into()),
    );
    std::fs::create_dir_all(&out).expect("output directory");
    let quick = std::env::var_os("VERLET_ACCURACY_QUICK").is_some();
    let substeps: Vec<u32> = if quick {
        vec![1, 4, 16, 64]
    } else {
        (0..8).map(|k| 1 << k).collect()
    };
    let iterations: Vec<u32> = if quick {
        vec![1, 4, 16]
    } else {
        vec![1, 2, 4, 8, 16]
    };
    println!(
        "accuracy sweep, 60 Hz: substeps {substeps:?} x iterations {iterations:?}; writing to {}\n",
        out.display()
    );

    let mut verdicts = String::new();
    let only = std::env::var("VERLET_ACCURACY_ONLY").ok();
    let budget = seed_cloth_frame();
    for p in problems() {
        if only.as_deref().is_some_and(|o| !p.slug.starts_with(o)) {
            continue;
        }
        let series = series_of(&p);
        let (substeps, iterations): (Vec<u32>, Vec<u32>) = match (p.kind, quick) {
            (Kind::Mesh, false) => (CURTAIN_GRID.0.to_vec(), CURTAIN_GRID.1.to_vec()),
            (Kind::Mesh, true) => (CURTAIN_QUICK.0.to_vec(), CURTAIN_QUICK.1.to_vec()),
            _ => (substeps.clone(), iterations.clone()),
        };
        let mut runs = Vec::new();
        let mut csv = String::from("problem,series,substeps,iterations,time_per_frame_us,error\n");
        for (k, se) in series.iter().enumerate() {
            for &sub in &substeps {
                for &it in &iterations {
                    let s = Settings::new(se.projection, sub, it).with_solver(se.solver);
                    let (error, time) = (p.measure)(&s, se.tethers);
                    let micros = time.as_secs_f64() * 1e6;
                    let _ = writeln!(
                        csv,
                        "{},{},{sub},{it},{micros:.4},{error:e}",
                        p.slug, se.name
                    );
                    runs.push(Run {
                        series: k,
                        substeps: sub,
                        iterations: it,
                        micros,
                        error,
                    });
                }
            }
        }
        std::fs::write(out.join(format!("{}.csv", p.slug)), csv).expect("write csv");
        std::fs::write(out.join(format!("{}.svg", p.slug)), svg(&p, &series, &runs))
            .expect("write svg");
        println!("{}", p.title);
        for r in pareto(&runs) {
            println!("  front: {}", describe(&r, &series));
        }
        if p.kind == Kind::Mesh {
            within_budget(&runs, &series, budget);
        }
        if matches!(
            p.slug,
            "pendulum_period" | "pendulum_energy" | "swinging_rope" | "heavy_chain"
        ) {
            for gs_only in [true, false] {
                if let Some((pbd, sub)) = equal_time(&runs, &series, gs_only) {
                    let ratio = sub.error / pbd.error;
                    let _ = writeln!(
                        verdicts,
                        "{:<16} {}: best PBD iteration setting {}; best substep setting within the time of PBD 1x16 {}: {:.2e} of its error ({})",
                        p.slug,
                        if gs_only {
                            "Gauss-Seidel only"
                        } else {
                            "any solver      "
                        },
                        describe(&pbd, &series),
                        describe(&sub, &series),
                        ratio,
                        if ratio <= 0.1 {
                            "at most a tenth"
                        } else {
                            "MORE than a tenth"
                        }
                    );
                }
            }
        }
        println!();
    }
    println!("equal run time per frame:\n{verdicts}");

    // The heavy chain at 1:1000: the direct solver against 100 XPBD substeps.
    let direct = heavy_chain(
        &Settings::new(Projection::Xpbd, 1, 2).with_solver(Solver::Direct),
        1e3,
        3.0,
    );
    let xpbd = heavy_chain(&Settings::new(Projection::Xpbd, 100, 1), 1e3, 3.0);
    println!(
        "heavy chain 1:1000 at 60 Hz: direct 1x2 stretch {:.2e} at {:.2} us/frame; XPBD 100x1 stretch {:.2e} at {:.2} us/frame",
        direct.error,
        direct.time_per_frame.as_secs_f64() * 1e6,
        xpbd.error,
        xpbd.time_per_frame.as_secs_f64() * 1e6
    );
    // The pendulum at one and at eight substeps, every projection: the figures of
    // docs/ACCURACY.md.
    for (substeps, iterations) in [(1, 2), (8, 1)] {
        for se in GS {
            let s = Settings::new(se.projection, substeps, iterations);
            let o = pendulum(&s, 30f32.to_radians(), 60.0);
            println!(
                "pendulum 60 Hz {substeps}x{iterations} {:<5}: period error {:.4} %, largest energy error {:.4} %",
                se.name,
                100.0 * o.error,
                100.0 * o.second
            );
        }
    }
    // Stiffness at any rate, and precision far from the origin: deterministic figures the
    // docs quote.
    let exact = 1e-3 * 0.1 * 9.81 * 55.0;
    for (iterations, hz) in [(4, 60.0), (32, 60.0), (4, 30.0), (4, 240.0)] {
        let stretch =
            compliant_rope_stretch(&Settings::new(Projection::Xpbd, 8, iterations).at(hz), 1e-3);
        println!(
            "compliant rope (1e-3 m/N links), 8 x {iterations} at {hz} Hz: stretch {stretch:.6} m, Hooke {exact:.6} m ({:+.3} %)",
            100.0 * (stretch / exact - 1.0)
        );
    }
    let s = Settings::new(Projection::Xpbd, 8, 2);
    let near = rope_trajectory(
        &s,
        RopeStart::Horizontal,
        verlet::math::vec2(0.0, 0.0),
        10.0,
        1,
    )
    .0;
    let far = rope_trajectory(
        &s,
        RopeStart::Horizontal,
        verlet::math::vec2(1000.0, 0.0),
        10.0,
        1,
    )
    .0;
    println!(
        "rope 1 km from the origin against the same rope at it, 10 s: largest distance {:.3e} m",
        near.max_distance(&far)
    );
}
