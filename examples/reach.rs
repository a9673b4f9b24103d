//! An arm of eight points reaching for a moving target by CCD, inside the physics.
//!
//! The arm's links are distance constraints and gravity pulls on it; the CCD stage turns its
//! joints toward the target in the same solver loop. The target circles within reach for two
//! seconds, then moves out of reach, where the arm points straight at it.
//!
//! `cargo run --release --example reach`

use verlet::prelude::*;

fn main() -> Result<(), WorldError> {
    let mut world = World::new(WorldConfig {
        damping: Damping::from_rate(4.0)?,
        ..Default::default()
    })?;
    world.set_profiling(true); // the stats' worst error per stage
    let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
    let chains = world.add_stage(CcdChains::new())?;
    let spec = ArmSpec::new(vec2(0.0, 0.0), 7, 0.2);
    let arm = scene::arm(&mut world, links, chains, &spec)?;
    let reach = 7.0 * 0.2;

    println!(
        "arm: 7 segments of 0.2 m (reach {reach:.1} m), root pinned at the origin, gravity on\n"
    );
    println!(
        "{:>6} {:>17} {:>17} {:>10} {:>12}",
        "t (s)", "target", "tip", "miss (m)", "stretch (m)"
    );
    let dt = 1.0 / 60.0;
    for frame in 1..=240 {
        let t = frame as f32 * dt;
        let target = if t < 2.0 {
            vec2(0.5, 0.2) + vec2((2.0 * t).cos(), (2.0 * t).sin()) * 0.6
        } else {
            vec2(3.0, 1.0)
        };
        world.edit_stage(chains, |c, _| c.set_target(arm.chain, target))?;
        world.step(dt)?;
        if frame % 15 == 0 {
            let tip = world.points().position(arm.points.end - 1).unwrap();
            let stretch = world
                .stats()
                .stage("distance")
                .and_then(|s| s.max_error)
                .unwrap_or(0.0);
            println!(
                "{:>6.2} ({:>6.3}, {:>6.3}) ({:>6.3}, {:>6.3}) {:>10.4} {:>12.2e}",
                t,
                target.x,
                target.y,
                tip.x,
                tip.y,
                (tip - target).norm(),
                stretch
            );
        }
    }
    let far = (vec2(3.0, 1.0) - vec2(0.0, 0.0)).norm() - reach;
    println!(
        "\nout of reach, the tip can come no closer than |target - root| - reach = {far:.4} m"
    );
    Ok(())
}
