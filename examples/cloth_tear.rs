//! A cloth pinned at its top corners, grabbed at the middle of its top edge by a hand (drag
//! handles, as a mouse would hold it) and pulled down until it tears apart: limit links
//! that break above a force, reported as events, and drag handles in the drive phase.
//!
//! `cargo run --release --example cloth_tear` prints, every quarter second, the links
//! broken so far and in that quarter, the pieces the cloth is in, the force the handle
//! pulls with, and the time per frame.

use std::time::Instant;

use verlet::constraints::{Handle, Handles, LimitLinks, Projection};
use verlet::island::Couplings;
use verlet::prelude::*;

const DT: f32 = 1.0 / 60.0;
/// The force a link of the cloth breaks at, in N.
const BREAK: f32 = 20.0;

/// How many pieces the unbroken links of `links` hold `points` in: the islands the stage
/// reports for sleeping, which leave its broken links out.
fn pieces(links: &LimitLinks, points: std::ops::Range<usize>) -> usize {
    let mut islands = Couplings::new(points.end);
    links.couple(&mut islands);
    points.filter(|&i| islands.root(i) == Some(i)).count()
}

fn main() -> Result<(), WorldError> {
    let mut world = World::new(WorldConfig {
        damping: Damping::from_rate(0.5)?,
        ..WorldConfig::default()
    })?;
    world.set_profiling(false);
    let handles = world.add_stage(Handles::new(Projection::Xpbd))?;
    let limits = world.add_stage(LimitLinks::new(Projection::Xpbd))?;
    // 40 x 30 points 2.5 cm apart, 2 g each: a 1 m x 0.73 m cloth of 2.4 N, whose links
    // tear above BREAK.
    let spec = ClothSpec {
        spacing: 0.025,
        point_mass: 0.002,
        ..ClothSpec::new(vec2(-0.4875, 0.0), 40, 30)
    };
    let cloth = scene::tearable_cloth(&mut world, limits, &spec, BREAK)?;
    // Pinned at its two top corners only, by eyelets: the links within three points of a
    // corner are sewn to hold five times as much.
    for c in 1..spec.columns - 1 {
        world.set_mass(cloth.point(0, c), Mass::Dynamic(spec.point_mass))?;
    }
    let corners = [cloth.point(0, 0), cloth.point(0, spec.columns - 1)];
    let near = |i: usize| {
        let at = world.points().position(i).expect("a cloth point");
        corners.iter().any(|&c| {
            let d = world.points().position(c).expect("a corner") - at;
            d.norm() < 3.01 * spec.spacing
        })
    };
    let sewn: Vec<usize> = cloth
        .links
        .clone()
        .filter(|&k| {
            let (a, b) = world
                .stage(limits)
                .map(|l| l.points(k))
                .ok()
                .flatten()
                .expect("a link");
            near(a) && near(b)
        })
        .collect();
    world.edit_stage(limits, |l, _| {
        for &k in &sewn {
            let limit = l.limit(k).expect("a link");
            l.set_limit(k, limit.breaking_at(5.0 * BREAK))?;
        }
        Ok::<_, WorldError>(())
    })?;
    // Let it sag into shape, then grab the middle of the bottom edge.
    let mut broken = 0usize;
    for _ in 0..120 {
        world.step(DT)?;
        broken += world.stage(limits)?.broken().len();
    }
    // A hand closes on the middle of the top edge: 6 points of each of the top 2 rows,
    // each held by a handle that keeps its place in the hand.
    let held: Vec<(usize, Vec2)> = (0..2)
        .flat_map(|r| (spec.columns / 2 - 3..spec.columns / 2 + 3).map(move |c| (r, c)))
        .map(|(r, c)| {
            let i = cloth.point(r, c);
            (i, world.points().position(i).expect("a cloth point"))
        })
        .collect();
    let hand: Vec<usize> = held
        .iter()
        .map(|&(i, at)| {
            world.edit_stage(handles, |h, p| {
                h.grab(p, i, at, Handle::with_compliance(1e-3))
            })
        })
        .collect::<Result<_, _>>()?;
    println!(
        "{} links, {} points, tearing at {BREAK} N; the hand pulls down at 0.5 m/s from t = 2 s",
        cloth.links.len(),
        cloth.points.len()
    );
    println!(
        "{:>6} {:>8} {:>8} {:>7} {:>10} {:>10}",
        "t (s)", "broken", "new", "pieces", "pull (N)", "ms/frame"
    );
    println!("{broken} links broke as it sagged");
    let (mut since, mut time, mut frames) = (0usize, 0.0f64, 0u32);
    for frame in 1..=360 {
        let t = frame as f32 * DT;
        let down = vec2(0.0, -0.5 * t);
        world.edit_stage(handles, |h, _| {
            for (&k, &(_, at)) in hand.iter().zip(&held) {
                h.set_target(k, at + down)?;
            }
            Ok::<_, WorldError>(())
        })?;
        let clock = Instant::now();
        world.step(DT)?;
        time += clock.elapsed().as_secs_f64();
        frames += 1;
        let torn = world.stage(limits)?.broken().len();
        broken += torn;
        since += torn;
        if frame % 15 == 0 {
            let l = world.stage(limits)?;
            let h = world.stage(handles)?;
            let pull: f32 = hand.iter().map(|&k| -h.force(k).expect("held").y).sum();
            println!(
                "{:>6.2} {:>8} {:>8} {:>7} {:>10.2} {:>10.3}",
                2.0 + t,
                broken,
                since,
                pieces(l, cloth.points.clone()),
                pull,
                1e3 * time / frames as f64
            );
            (since, time, frames) = (0, 0.0, 0);
        }
    }
    let l = world.stage(limits)?;
    assert_eq!(broken, l.broken_count(), "every break was reported once");
    Ok(())
}
