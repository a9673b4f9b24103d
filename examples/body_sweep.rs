//! The body contacts swept over every projection (PBD, XPBD, SHAKE), 1 to 32 substeps and
//! 1 to 4 iterations of a 60 Hz frame, on two scenes: twelve blobs dropped into a box, and
//! an 80-link rope with self-collision dropped in a heap.
//!
//! For the pile it prints the fastest point and the deepest penetration over the last 2 of
//! 4 s, then the points inside another blob and the worst area error at the end. For the
//! rope it prints how many pairs of links crossed (counted each frame) and the fastest
//! point.
//!
//! One start can be lucky, so a second table runs both scenes from several starts a little
//! apart at the settings near where they begin to hold: the pile from 8 (every other
//! column of blobs shifted by 0 to 28 mm), the rope from 12 (its first point thrown at 0.5
//! to 1.05 m/s), and counts the starts that fail: a pile with a point inside another blob,
//! a rope whose links crossed. About two minutes.
//!
//! `cargo run --release --example body_sweep`

use verlet::prelude::*;
/// The pile at `p`, `s` substeps and `it` iterations: fastest speed (m/s), deepest
/// penetration (m), points inside another blob, worst area error (fraction).
fn pile(p: Projection, s: u32, it: u32, shift: f32) -> (f32, f32, usize, f32) {
    let mut w = World::new(WorldConfig {
        substeps: s,
        iterations: it,
        ..Default::default()
    })
    .unwrap();
    w.set_profiling(true);
    let l = Layers::add(&mut w, p).unwrap();
    let walls = Material::default().with_friction(0.4, 0.3).unwrap();
    l.add_ground(&mut w, 0.0, walls).unwrap();
    w.edit_stage(l.planes, |q, _| {
        q.add(Plane::new(vec2(1.0, 0.0), vec2(0.0, 0.0))?, walls);
        q.add(Plane::new(vec2(-1.0, 0.0), vec2(1.8, 0.0))?, walls);
        Ok::<_, WorldError>(())
    })
    .unwrap();
    let mut blobs = vec![];
    for k in 0..12 {
        let x = 0.3 + (k % 3) as f32 * 0.6 + if k % 2 == 1 { shift } else { 0.0 };
        let centre = vec2(x, 0.3 + (k / 3) as f32 * 0.6);
        let spec = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(centre, 0.25, 32)
        };
        blobs.push(l.add_blob_body(&mut w, &spec, walls).unwrap());
    }
    let (mut vmax, mut pen) = (0.0f32, 0.0f32);
    for f in 0..240 {
        w.step(1.0 / 60.0).unwrap();
        if f >= 120 {
            for i in 0..w.points().len() {
                vmax = vmax.max(w.points().velocity(i).unwrap().norm());
            }
            pen = pen.max(
                w.stats()
                    .stage("bodies")
                    .and_then(|s| s.max_error)
                    .unwrap_or(0.0),
            );
        }
    }
    let b = w.stage(l.bodies).unwrap();
    let mut inside = 0;
    for (k, bl) in blobs.iter().enumerate() {
        for i in bl.points.clone() {
            let at = w.points().position(i).unwrap();
            inside += (0..blobs.len())
                .filter(|&o| o != k)
                .any(|o| b.contains(w.points(), o, at) == Some(true))
                as usize;
        }
    }
    let a = w.stage(l.areas).unwrap();
    let area = blobs
        .iter()
        .map(|bl| {
            (a.area(w.points(), bl.area).unwrap() / a.target_area(bl.area).unwrap() - 1.0).abs()
        })
        .fold(0.0f32, f32::max);
    (vmax, pen, inside, area)
}
/// The rope heap at `p`, `s` substeps and `it` iterations, its first point thrown at `throw`
/// m/s: link crossings, fastest speed.
fn rope(p: Projection, s: u32, it: u32, throw: f32) -> (usize, f32) {
    let mut w = World::new(WorldConfig {
        substeps: s,
        iterations: it,
        damping: Damping::from_rate(1.0).unwrap(),
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, p).unwrap();
    let floor = Material::default().with_friction(0.4, 0.3).unwrap();
    l.add_ground(&mut w, 0.0, floor).unwrap();
    let spec = RopeSpec {
        radius: 0.02,
        pin_start: false,
        ..RopeSpec::new(vec2(0.0, 4.2), vec2(0.0, 0.2), 80)
    };
    let r = scene::rope(&mut w, l.links, &spec).unwrap();
    let body = l
        .add_body(&mut w, Outline::Open, r.points.clone(), floor)
        .unwrap();
    w.edit_stage(l.bodies, |b, _| b.set_self_collision(body, true))
        .unwrap();
    w.set_velocity(r.points.start, vec2(throw, 0.0)).unwrap();
    let n = r.points.len();
    let at = |w: &World, k: usize| w.points().position(r.points.start + k).unwrap();
    let mut crossings = 0;
    let mut vmax = 0.0f32;
    for _ in 0..240 {
        w.step(1.0 / 60.0).unwrap();
        for j in 0..n - 1 {
            for k in j + 2..n - 1 {
                let (p1, q1, r1, s1) = (at(&w, j), at(&w, j + 1), at(&w, k), at(&w, k + 1));
                let side = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp(&(c - a));
                if side(r1, s1, p1) * side(r1, s1, q1) < 0.0
                    && side(p1, q1, r1) * side(p1, q1, s1) < 0.0
                {
                    crossings += 1;
                }
            }
        }
        for i in 0..n {
            vmax = vmax.max(w.points().velocity(r.points.start + i).unwrap().norm());
        }
    }
    (crossings, vmax)
}
fn main() {
    println!(
        "{:>5} {:>3} {:>3} | pile: {:>8} {:>10} {:>6} {:>9} | rope: {:>9} {:>8}",
        "proj", "s", "it", "vmax", "pen mm", "inside", "area %", "crossings", "vmax"
    );
    for p in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        for s in [1u32, 2, 4, 8, 16, 32] {
            for it in 1..=4u32 {
                let (v, pen, inside, area) = pile(p, s, it, 0.0);
                let (cr, rv) = rope(p, s, it, 0.8);
                println!(
                    "{:>5} {:>3} {:>3} | pile: {:>8.3} {:>10.3} {:>6} {:>9.4} | rope: {:>9} {:>8.3}",
                    format!("{p:?}"),
                    s,
                    it,
                    v,
                    pen * 1e3,
                    inside,
                    area * 100.0,
                    cr,
                    rv
                );
            }
        }
    }
    println!(
        "\nfrom several starts: the piles with a point inside another blob (and the worst area"
    );
    println!("error of any), the ropes whose links crossed");
    for p in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        for (s, it) in [
            (1u32, 4u32),
            (2, 1),
            (2, 2),
            (2, 3),
            (4, 1),
            (4, 2),
            (8, 1),
            (8, 2),
        ] {
            let piles: Vec<(usize, f32)> = (0..8)
                .map(|k| {
                    let (_, _, inside, area) = pile(p, s, it, 0.004 * k as f32);
                    (inside, area)
                })
                .collect();
            let failed = piles.iter().filter(|r| r.0 > 0).count();
            let worst = piles.iter().map(|r| r.1).fold(0.0f32, f32::max);
            let crossed = (0..12)
                .filter(|&k| rope(p, s, it, 0.5 + 0.05 * k as f32).0 > 0)
                .count();
            println!(
                "{:>5} {:>3} {:>3} | piles: {failed} of 8 ({:.2} %) | ropes: {crossed} of 12",
                format!("{p:?}"),
                s,
                it,
                worst * 100.0
            );
        }
    }
}
