//! Sleeping swept over every projection (PBD, XPBD, SHAKE), 1 to 32 substeps and 1 to 4
//! iterations of a 60 Hz frame: six jelly blobs dropped in a heap on a floor with friction,
//! damped at 2/s, once with `Sleep::default()` (a point still while slower than 0.01 m/s or
//! within 1 mm of one place) and once with the speed alone (`jitter` 0).
//!
//! Prints, per setting, the frame at which the whole heap fell asleep under each rule
//! (`-` if not within 20 s), how far apart the blobs' centres were then between the two
//! runs (the same bits until a first body falls asleep in either), and the fastest
//! point on the step before the heap fell asleep with the jitter rule. Ends with the
//! counts. About ten seconds.
//!
//! `cargo run --release --example sleep_sweep`

use verlet::prelude::*;

/// The heap at `p`, `s` substeps and `it` iterations, sleeping with `jitter` (m): the frame
/// it fell asleep (if within 20 s), its blobs' centres then, and its fastest point on the
/// step before.
fn heap(p: Projection, s: u32, it: u32, jitter: f32) -> (Option<usize>, Vec<Vec2>, f32) {
    let mut w = World::new(WorldConfig {
        substeps: s,
        iterations: it,
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep {
            jitter,
            ..Sleep::default()
        }),
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, p).unwrap();
    // The coloured solver, as resting blobs need (examples/pile says why).
    w.edit_stage(l.links, |d, _| d.set_solver(LinkSolver::Coloured))
        .unwrap();
    let floor = Material::default().with_friction(0.6, 0.5).unwrap();
    l.add_ground(&mut w, 0.0, floor).unwrap();
    let jelly = Material::default().with_friction(0.5, 0.4).unwrap();
    let blobs: Vec<_> = (0..6)
        .map(|k| {
            let centre = vec2((k % 3) as f32 * 0.62, 0.4 + (k / 3) as f32 * 0.65);
            let spec = BlobSpec {
                point_radius: 0.02,
                ..BlobSpec::new(centre, 0.25, 24)
            };
            l.add_blob_body(&mut w, &spec, jelly).unwrap().points
        })
        .collect();
    let speed = |w: &World| {
        let p = w.points();
        (0..p.len())
            .map(|i| p.velocity(i).unwrap().norm())
            .fold(0.0f32, f32::max)
    };
    let mut fastest = 0.0;
    let frame = (1..=20 * 60).find(|_| {
        fastest = speed(&w);
        w.step(1.0 / 60.0).unwrap();
        w.is_asleep()
    });
    let centres = blobs
        .iter()
        .map(|b| w.points().centroid(b.clone()).unwrap())
        .collect();
    (frame, centres, fastest)
}

fn main() {
    println!(
        "{:>6} {:>7} {:>10} {:>12} {:>10} {:>12}",
        "proj", "s x i", "asleep at", "speed alone", "apart", "fastest"
    );
    let shown = |f: Option<usize>| f.map_or("-".to_string(), |f| f.to_string());
    let (mut settings, mut with, mut without, mut later) = (0, 0, 0, 0);
    let mut gaps = Vec::new();
    for p in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        for s in [1u32, 2, 4, 8, 16, 32] {
            for it in 1..=4u32 {
                let (fj, cj, vj) = heap(p, s, it, Sleep::default().jitter);
                let (f0, c0, _) = heap(p, s, it, 0.0);
                let apart = (cj.iter().zip(&c0))
                    .map(|(a, b)| (a - b).norm())
                    .fold(0.0f32, f32::max);
                settings += 1;
                with += usize::from(fj.is_some());
                without += usize::from(f0.is_some());
                if let (Some(a), Some(b)) = (fj, f0) {
                    later += usize::from(a > b);
                    gaps.push(apart);
                }
                println!(
                    "{:>6} {:>3} x {} {:>10} {:>12} {:>7.2} mm {:>8.3} m/s",
                    format!("{p:?}"),
                    s,
                    it,
                    shown(fj),
                    shown(f0),
                    apart * 1e3,
                    vj
                );
            }
        }
    }
    gaps.sort_by(f32::total_cmp);
    let median = gaps.get(gaps.len() / 2).copied().unwrap_or(0.0);
    println!(
        "\nasleep within 20 s: {with} of {settings} settings with the jitter rule, {without} by the speed alone; \
         where both slept, the centres {:.2} mm apart at the median and {:.2} mm at worst, \
         and the jitter rule later in {later}",
        median * 1e3,
        gaps.last().copied().unwrap_or(0.0) * 1e3
    );
}
