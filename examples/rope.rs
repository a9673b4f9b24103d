//! A 2 m rope of 32 links, pinned at one end, released from horizontal, its links solved
//! exactly per chain (`Solver::Direct`).
//!
//! Prints, every quarter second: where the tip is, how far the rope stretched (the worst
//! link's error against its rest length), the tension in the top link, and what the step
//! cost.
//!
//! `cargo run --release --example rope`

use verlet::prelude::*;

fn main() -> Result<(), WorldError> {
    let mut world = World::new(WorldConfig::default())?;
    world.set_profiling(true); // the stats' worst error per stage and step time
    // Force output on: the top link's tension is printed below.
    let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd).with_forces(true))?;
    // A rope is one chain: the direct solver holds every link at its length each substep.
    world.edit_stage(links, |d, _| d.set_solver(LinkSolver::Direct))?;
    let spec = RopeSpec {
        point_mass: 0.05,
        ..RopeSpec::new(vec2(0.0, 0.0), vec2(2.0, 0.0), 32)
    };
    let rope = scene::rope(&mut world, links, &spec)?;
    let tip = rope.points.end - 1;
    let rest = 2.0 / 32.0;
    let weight = 32.0 * spec.point_mass * 9.81;

    println!(
        "rope: 32 links of {:.4} m, {} kg per point, direct chain solver, {} substeps x {} iterations at 60 Hz",
        rest,
        spec.point_mass,
        world.config().substeps,
        world.config().iterations
    );
    println!("hanging weight below the top link: {weight:.3} N\n");
    println!(
        "{:>6} {:>9} {:>9} {:>12} {:>14} {:>10}",
        "t (s)", "tip x", "tip y", "stretch (%)", "top force (N)", "step (us)"
    );
    let dt = 1.0 / 60.0;
    for frame in 1..=240 {
        world.step(dt)?;
        if frame % 15 == 0 {
            let p = world.points().position(tip).unwrap();
            let stats = world.stats();
            let err = stats
                .stage("distance")
                .and_then(|s| s.max_error)
                .unwrap_or(0.0);
            let top = world.stage(links)?.force(rope.links.start).unwrap_or(0.0);
            println!(
                "{:>6.2} {:>9.4} {:>9.4} {:>12.4} {:>14.3} {:>10.1}",
                world.time(),
                p.x,
                p.y,
                100.0 * err / rest,
                top,
                stats.total.as_secs_f64() * 1e6
            );
        }
    }
    Ok(())
}
