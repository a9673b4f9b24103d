//! Soft bodies touching: the time of a frame of a settled pile of 10, 100 and 1,000 blobs
//! against the number of blobs, at the world's defaults (8 substeps of 2 iterations).
//!
//! Each pile is five rows of blobs (32 points, r = 0.25 m, point radius 2 cm) dropped into a
//! box as wide as its columns, let settle for two seconds, then timed: every size has the
//! same local structure, so a frame should cost the same per blob. After criterion's own
//! report, a summary prints the time per frame and per blob, the frame's share in the body
//! contacts, and the ratio to linear from 100 to 1,000 blobs.
//!
//! `cargo bench --bench bodies`

#[path = "common/report.rs"]
mod report;

use std::time::Duration;

use criterion::{BenchmarkId, Criterion};
use report::median;
use verlet::prelude::*;

const ROWS: usize = 5;
const SPACING: f32 = 0.6;

/// `count` blobs in a box, settled.
fn pile(count: usize) -> World {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    w.edit_stage(l.links, |d, _| d.set_solver(LinkSolver::Coloured))
        .unwrap();
    let columns = count / ROWS;
    let width = columns as f32 * SPACING;
    let walls = Material::default().with_friction(0.4, 0.3).unwrap();
    l.add_ground(&mut w, 0.0, walls).unwrap();
    w.edit_stage(l.planes, |p, _| {
        p.add(Plane::new(vec2(1.0, 0.0), vec2(0.0, 0.0))?, walls);
        p.add(Plane::new(vec2(-1.0, 0.0), vec2(width, 0.0))?, walls);
        Ok::<_, WorldError>(())
    })
    .unwrap();
    let jelly = Material::default().with_friction(0.5, 0.4).unwrap();
    for k in 0..count {
        let (column, row) = (k % columns, k / columns);
        let shift = if row % 2 == 0 { 0.25 } else { 0.75 } * SPACING;
        let centre = vec2(column as f32 * SPACING + shift, 0.5 + row as f32 * SPACING);
        let spec = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(centre, 0.25, 32)
        };
        l.add_blob_body(&mut w, &spec, jelly).unwrap();
    }
    w.set_profiling(false);
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    w
}

const SIZES: [usize; 3] = [10, 100, 1_000];

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("pile of blobs");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for count in SIZES {
        let mut w = pile(count);
        group.bench_function(BenchmarkId::new("frame", format!("{count} blobs")), |b| {
            b.iter(|| w.step(1.0 / 60.0).unwrap())
        });
    }
    group.finish();
}

fn summary() {
    println!("\npile of blobs, settled, 8 x 2, one thread:");
    println!(
        "{:>7} {:>12} {:>14} {:>16}",
        "blobs", "frame", "per blob", "body contacts"
    );
    let mut per_blob = Vec::new();
    for count in SIZES {
        let mut w = pile(count);
        let frame = median(5, 10, || w.step(1.0 / 60.0).unwrap());
        w.set_profiling(true);
        let mut contacts = Duration::ZERO;
        let mut total = Duration::ZERO;
        for _ in 0..10 {
            w.step(1.0 / 60.0).unwrap();
            contacts += w.stats().stage("bodies").map_or(Duration::ZERO, |s| s.time);
            total += w.stats().total;
        }
        let share = contacts.as_secs_f64() / total.as_secs_f64();
        let each = frame.as_secs_f64() / count as f64;
        per_blob.push(each);
        println!(
            "{count:>7} {:>9.3} ms {:>11.2} us {:>15.0} %",
            frame.as_secs_f64() * 1e3,
            each * 1e6,
            share * 100.0
        );
    }
    println!(
        "time per blob at 1,000 over that at 100: {:.2} (1.00 is linear)",
        per_blob[2] / per_blob[1]
    );
}

fn main() {
    report::main_with_summary(benches, summary);
}
