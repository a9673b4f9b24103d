//! Every layer in one world: a rope swinging from a peg, two jelly blobs dropped on the
//! ground, and an arm reaching for a target that circles it.
//!
//! Prints, every half second, one number per body that says whether the physics holds —
//! the blobs' area against their target, the rope's worst stretch, the arm's distance to its
//! target, the deepest penetration into the ground — and what a step cost, on average over
//! the half second. Ends with the per-stage profile of one more step, taken with profiling
//! on ([`World::set_profiling`]; off, as by default, for the others).
//!
//! `cargo run --release --example demo`

use std::time::Instant;

use verlet::prelude::*;

fn main() -> Result<(), WorldError> {
    let mut world = World::new(WorldConfig {
        damping: Damping::SEED,
        ..Default::default()
    })?;
    let layers = Layers::add(&mut world, Projection::Xpbd)?;
    layers.add_ground(&mut world, 0.0, Material::new(0.2)?)?;
    let Layers {
        links,
        areas,
        chains,
        ..
    } = layers;

    let rope_spec = RopeSpec {
        radius: 0.02,
        ..RopeSpec::new(vec2(-2.0, 2.5), vec2(-0.4, 2.5), 24)
    };
    let rope = scene::rope(&mut world, links, &rope_spec)?;
    let blobs = [
        scene::blob(
            &mut world,
            links,
            areas,
            &BlobSpec {
                point_radius: 0.02,
                ..BlobSpec::new(vec2(0.3, 1.5), 0.3, 28)
            },
        )?,
        scene::blob(
            &mut world,
            links,
            areas,
            &BlobSpec {
                point_radius: 0.02,
                ..BlobSpec::new(vec2(1.0, 2.6), 0.25, 24)
            },
        )?,
    ];
    let arm_spec = ArmSpec::new(vec2(2.5, 0.8), 6, 0.2);
    let arm = scene::arm(&mut world, links, chains, &arm_spec)?;

    println!(
        "verlet demo: {} points, {} links, {} pressure bodies, {} IK chain; {} substeps x {} iterations at 60 Hz\n",
        world.points().len(),
        world.stage(links)?.len(),
        world.stage(areas)?.len(),
        world.stage(chains)?.len(),
        world.config().substeps,
        world.config().iterations,
    );
    println!(
        "{:>5} {:>9} {:>9} {:>13} {:>11} {:>16} {:>10}",
        "t (s)", "blob 1 %", "blob 2 %", "rope stretch", "arm miss", "penetration (m)", "step (us)"
    );
    let rest = world.stage(links)?.rest_length(rope.links.start).unwrap();
    let dt = 1.0 / 60.0;
    let aim = |frame: usize| {
        let t = frame as f32 * dt;
        arm_spec.root + vec2((1.5 * t).cos(), (1.5 * t).sin().abs()) * 0.9
    };
    let mut stepping = std::time::Duration::ZERO;
    for frame in 1..=300 {
        let t = frame as f32 * dt;
        let target = aim(frame);
        world.edit_stage(chains, |c, _| c.set_target(arm.chain, target))?;
        let started = Instant::now();
        world.step(dt)?;
        stepping += started.elapsed();
        if frame % 30 == 0 {
            let a = world.stage(areas)?;
            let pct = |b: &scene::Blob| {
                100.0 * a.area(world.points(), b.area).unwrap() / a.target_area(b.area).unwrap()
            };
            let d = world.stage(links)?;
            let stretch = rope
                .links
                .clone()
                .map(|k| d.length(world.points(), k).unwrap() / rest - 1.0)
                .fold(0.0f32, f32::max);
            let tip = world.points().position(arm.points.end - 1).unwrap();
            // The ground is the plane y = 0: a point is in it by its radius less its height.
            let p = world.points();
            let pen = (0..p.len())
                .map(|i| p.radius(i).unwrap() - p.position(i).unwrap().y)
                .fold(0.0f32, f32::max);
            println!(
                "{:>5.1} {:>9.3} {:>9.3} {:>12.3}% {:>10.4}m {:>16.1e} {:>10.1}",
                t,
                pct(&blobs[0]),
                pct(&blobs[1]),
                100.0 * stretch,
                (tip - target).norm(),
                pen,
                stepping.as_secs_f64() * 1e6 / 30.0
            );
            stepping = std::time::Duration::ZERO;
        }
    }
    world.set_profiling(true);
    let target = aim(301);
    world.edit_stage(chains, |c, _| c.set_target(arm.chain, target))?;
    world.step(dt)?;
    println!("\none more step, profiled:\n{}", world.stats());
    Ok(())
}
