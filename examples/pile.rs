//! A pile of jelly: 100 blobs of 32 points dropped into a box, where they land on each
//! other, squash and settle.
//!
//! Each blob is a ring of points held by compliant perimeter links and an incompressible
//! area, and is a closed body of the body-contact stage, so the blobs push on each other
//! instead of passing through. The world runs at its defaults (8 substeps of 2 iterations,
//! one thread); the links use the coloured solver, as resting blobs need (the default
//! sweeps a free ring's links in order, and that order's bias rolls a blob along a floor
//! with friction). Prints, for every second of simulated time: the mean and worst time per
//! frame, the deepest penetration of a point into another body, how many points lie inside
//! another body, the worst area error of any blob, how many points sleep and the fastest
//! point's speed.
//!
//! `cargo run --release --example pile`
//!
//! Options, for looking at how the pile comes to rest: `--sleep` lets the world sleep
//! (`Sleep::default()`), `--jitter M` sets how far a point may tremble and still count as
//! still (m; 0.001, and 0 for the speed alone), `--damping RATE` damps it (1/s),
//! `--kinetic MU` sets the jelly's kinetic friction (0.4, against its static 0.5),
//! `--substeps N` and `--iterations N` set the world's (8 and 2), and `--seconds N` runs
//! it for `N` seconds (10).

use std::time::Instant;

use verlet::prelude::*;

const COLUMNS: usize = 10;
const ROWS: usize = 10;
const RADIUS: f32 = 0.25;
const POINTS: usize = 32;
const POINT_RADIUS: f32 = 0.02;
const SPACING: f32 = 0.6;

/// The run's settings (see the module docs).
struct Options {
    sleep: bool,
    jitter: f32,
    damping: f32,
    kinetic: f32,
    substeps: u32,
    iterations: u32,
    seconds: u32,
}

/// The settings from the command line, or what is wrong with it.
fn options() -> Result<Options, String> {
    let mut o = Options {
        sleep: false,
        jitter: Sleep::default().jitter,
        damping: 0.0,
        kinetic: 0.4,
        substeps: WorldConfig::default().substeps,
        iterations: WorldConfig::default().iterations,
        seconds: 10,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut number = || {
            (args.next().and_then(|v| v.parse::<f32>().ok()))
                .ok_or_else(|| format!("{arg} needs a number"))
        };
        match arg.as_str() {
            "--sleep" => o.sleep = true,
            "--jitter" => o.jitter = number()?,
            "--damping" => o.damping = number()?,
            "--kinetic" => o.kinetic = number()?,
            "--substeps" => o.substeps = number()? as u32,
            "--iterations" => o.iterations = number()? as u32,
            "--seconds" => o.seconds = number()?.clamp(1.0, 3600.0) as u32,
            _ => return Err(format!("unknown option {arg}")),
        }
    }
    Ok(o)
}

fn main() -> Result<(), WorldError> {
    let o = match options() {
        Ok(o) => o,
        Err(why) => {
            eprintln!("pile: {why}");
            std::process::exit(2);
        }
    };
    let mut world = World::new(WorldConfig {
        damping: Damping::from_rate(o.damping)?,
        sleep: o.sleep.then_some(Sleep {
            jitter: o.jitter,
            ..Sleep::default()
        }),
        substeps: o.substeps,
        iterations: o.iterations,
        ..WorldConfig::default()
    })?;
    let layers = Layers::add(&mut world, Projection::Xpbd)?;
    world.edit_stage(layers.links, |d, _| d.set_solver(LinkSolver::Coloured))?;
    let walls = Material::default().with_friction(0.4, 0.3)?;
    let width = COLUMNS as f32 * SPACING;
    layers.add_ground(&mut world, 0.0, walls)?;
    world.edit_stage(layers.planes, |p, _| {
        p.add(Plane::new(vec2(1.0, 0.0), vec2(0.0, 0.0))?, walls);
        p.add(Plane::new(vec2(-1.0, 0.0), vec2(width, 0.0))?, walls);
        Ok::<_, WorldError>(())
    })?;
    let jelly = Material::default().with_friction(0.5, o.kinetic)?;
    let mut blobs = Vec::new();
    for k in 0..COLUMNS * ROWS {
        let (column, row) = (k % COLUMNS, k / COLUMNS);
        // Every other row shifted by a quarter spacing, so the columns do not stack.
        let shift = if row % 2 == 0 { 0.25 } else { 0.75 } * SPACING;
        let centre = vec2(column as f32 * SPACING + shift, 0.5 + row as f32 * SPACING);
        let spec = BlobSpec {
            point_radius: POINT_RADIUS,
            ..BlobSpec::new(centre, RADIUS, POINTS)
        };
        blobs.push(layers.add_blob_body(&mut world, &spec, jelly)?);
    }

    println!(
        "{} blobs of {POINTS} points (r = {RADIUS} m, point radius {POINT_RADIUS} m) dropped into a box {width} m wide",
        blobs.len()
    );
    let (config, defaults) = (world.config(), WorldConfig::default());
    let default = config.substeps == defaults.substeps
        && config.iterations == defaults.iterations
        && o.damping == 0.0
        && !o.sleep;
    println!(
        "{}: {} substeps x {} iterations, damping {}/s, sleep {}, 60 Hz, one thread\n",
        if default {
            "at the defaults"
        } else {
            "settings"
        },
        config.substeps,
        config.iterations,
        o.damping,
        if o.sleep {
            format!("on (jitter {} mm)", o.jitter * 1e3)
        } else {
            "off".to_string()
        }
    );
    println!(
        "{:>5} {:>14} {:>14} {:>16} {:>8} {:>14} {:>7} {:>12}",
        "t (s)",
        "mean frame",
        "worst frame",
        "penetration",
        "inside",
        "worst area",
        "asleep",
        "fastest"
    );
    let dt = 1.0 / 60.0;
    let (mut sum, mut worst, mut frames) = (0.0f64, 0.0f64, 0u32);
    for frame in 1..=60 * o.seconds {
        // The last frame of each second measures each stage's worst error, for the
        // penetration printed (off, as by default, for the others).
        world.set_profiling(frame % 60 == 0);
        let started = Instant::now();
        world.step(dt)?;
        let took = started.elapsed().as_secs_f64();
        sum += took;
        worst = worst.max(took);
        frames += 1;
        if frame % 60 != 0 {
            continue;
        }
        let penetration = world
            .stats()
            .stage("bodies")
            .and_then(|s| s.max_error)
            .unwrap_or(0.0);
        let bodies = world.stage(layers.bodies)?;
        let areas = world.stage(layers.areas)?;
        let points = world.points();
        let mut inside = 0;
        for (k, blob) in blobs.iter().enumerate() {
            for i in blob.points.clone() {
                let p = points.position(i).expect("a blob's point");
                let within = (0..blobs.len())
                    .filter(|&other| other != k)
                    .any(|other| bodies.contains(points, other, p) == Some(true));
                inside += usize::from(within);
            }
        }
        let area_error = blobs
            .iter()
            .map(|b| {
                let target = areas.target_area(b.area).expect("a blob's area");
                (areas.area(points, b.area).expect("a blob's area") / target - 1.0).abs()
            })
            .fold(0.0f32, f32::max);
        let fastest = (0..points.len())
            .filter_map(|i| points.velocity(i))
            .fold(0.0f32, |f, v| f.max(v.norm()));
        println!(
            "{:>5.0} {:>11.3} ms {:>11.3} ms {:>13.2} mm {:>8} {:>13.4} % {:>7} {:>8.3} m/s",
            world.time(),
            sum / frames as f64 * 1e3,
            worst * 1e3,
            penetration * 1e3,
            inside,
            area_error * 100.0,
            world.sleeping_points(),
            fastest
        );
        (sum, worst, frames) = (0.0, 0.0, 0);
    }
    Ok(())
}
