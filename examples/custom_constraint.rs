//! A constraint type from outside verlet's layers, registered without touching the world.
//!
//! `rail-constraint` (in `crates/`) depends on `verlet-core` alone and implements its
//! `Stage` trait: beads threaded on circular wires. Two systems swing side by side:
//!
//! - one bead on a 1 m rail: a simple pendulum, period `4 sqrt(R/g) K(sin(theta0/2))`;
//! - two beads on another 1 m rail, 60 degrees apart and joined by a built-in rigid
//!   distance constraint: a rigid pair whose centre of mass sits at `R cos 30` from the
//!   centre, so it swings like a simple pendulum of length `R / cos 30`.
//!
//! Both periods are measured and set against the exact values.
//!
//! `cargo run --release --example custom_constraint`

use rail_constraint::CircleRails;
use verlet::prelude::*;
use verlet::reference::pendulum_period;

/// Angle from straight down, counter-clockwise positive.
fn angle(p: Vec2, centre: Vec2) -> f32 {
    let d = p - centre;
    d.x.atan2(-d.y)
}

fn on_rail(centre: Vec2, radius: f32, angle: f32) -> Vec2 {
    centre + vec2(angle.sin(), -angle.cos()) * radius
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let theta0 = 40f32.to_radians();
    let half = 30f32.to_radians();
    let (c1, c2) = (vec2(-1.5, 0.0), vec2(1.5, 0.0));

    let mut world = World::new(WorldConfig::default())?;
    world.set_profiling(true); // the stats' worst error per stage
    let single = world.add_point(Point::new(on_rail(c1, 1.0, theta0)))?;
    let left = world.add_point(Point::new(on_rail(c2, 1.0, theta0 - half)))?;
    let right = world.add_point(Point::new(on_rail(c2, 1.0, theta0 + half)))?;

    let mut rails = CircleRails::new();
    rails.add(world.points(), single, c1, 0.0)?;
    rails.add(world.points(), left, c2, 0.0)?;
    rails.add(world.points(), right, c2, 0.0)?;
    world.add_stage(rails)?;
    let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
    world.edit_stage(links, |d, p| d.add(p, left, right, Link::rigid()))?;

    println!("bead on a 1 m rail, and a rigid pair of beads 60 degrees apart on another,");
    println!(
        "both released at {:.0} degrees; the rails are a user stage, the pair's link a built-in one\n",
        theta0.to_degrees()
    );
    println!(
        "{:>6} {:>13} {:>11} {:>14} {:>14}",
        "t (s)", "single (deg)", "pair (deg)", "rail err (m)", "link err (m)"
    );

    let dt = 1.0 / 60.0;
    let mut crossings = [Vec::new(), Vec::new()];
    let mut last = [theta0, theta0];
    for frame in 1..=1200 {
        world.step(dt)?;
        let pos = |i| world.points().position(i).unwrap();
        let now = [
            angle(pos(single), c1),
            angle((pos(left) + pos(right)) * 0.5, c2),
        ];
        for k in 0..2 {
            if last[k] > 0.0 && now[k] <= 0.0 {
                // The moment the swing crossed the bottom going left, interpolated.
                let frac = last[k] / (last[k] - now[k]);
                crossings[k].push(world.time() - dt as f64 * (1.0 - frac as f64));
            }
        }
        last = now;
        if frame % 60 == 0 {
            let stats = world.stats();
            let rail = stats
                .stage("circle rails")
                .and_then(|s| s.max_error)
                .unwrap_or(0.0);
            let link = stats
                .stage("distance")
                .and_then(|s| s.max_error)
                .unwrap_or(0.0);
            println!(
                "{:>6.2} {:>13.3} {:>11.3} {:>14.2e} {:>14.2e}",
                world.time(),
                now[0].to_degrees(),
                now[1].to_degrees(),
                rail,
                link
            );
        }
    }
    let period = |c: &Vec<f64>| (c[c.len() - 1] - c[0]) / (c.len() - 1) as f64;
    let exact = [
        pendulum_period(1.0, 9.81, theta0 as f64),
        pendulum_period(1.0 / (half as f64).cos(), 9.81, theta0 as f64),
    ];
    println!(
        "\n{:>8} {:>14} {:>12} {:>10}",
        "", "measured (s)", "exact (s)", "error"
    );
    for (k, name) in ["single", "pair"].into_iter().enumerate() {
        let t = period(&crossings[k]);
        println!(
            "{name:>8} {t:>14.5} {:>12.5} {:>9.3}%",
            exact[k],
            100.0 * (t - exact[k]) / exact[k]
        );
    }
    Ok(())
}
