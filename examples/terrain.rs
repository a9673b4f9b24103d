//! Six jelly blobs and a rope dropped onto a landscape: a rolling heightfield, a ledge
//! (a polyline), rocks of every shape kind and a platform that shuttles left and right.
//!
//! Prints, once per simulated second: how many points touch the level, how many
//! point-collider contacts and distinct colliders that makes, the worst penetration of
//! any point during that second, and the lowest point of any body.
//!
//! `cargo run --release --example terrain`

use std::collections::BTreeSet;

use verlet::collide::parry::na::DVector;
use verlet::collide::parry::shape::SharedShape;
use verlet::math::{Isometry2, Point2};
use verlet::prelude::*;

/// The ground's height at `x` (m), for x in [-20, 20].
fn ground(x: f32) -> f32 {
    1.2 * (x / 3.0).sin() + 0.4 * (x / 1.3).cos()
}

fn main() -> Result<(), WorldError> {
    let mut world = World::new(WorldConfig {
        damping: Damping::SEED,
        ..Default::default()
    })?;
    world.set_profiling(true); // the stats' worst error per stage
    let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
    let areas = world.add_stage(AreaConstraints::new(Projection::Xpbd))?;

    let rock = Material::new(0.3)?.with_friction(0.7, 0.5)?;
    let at = |x: f32, lift: f32, angle: f32| Isometry2::new(vec2(x, ground(x) + lift), angle);
    let p = Point2::new;
    let mut level = Colliders::new();
    let cells = 80;
    let heights = (0..=cells).map(|k| ground(-20.0 + 40.0 * k as f32 / cells as f32));
    let shapes = [
        (
            "heightfield",
            SharedShape::heightfield(DVector::from_iterator(cells + 1, heights), vec2(40.0, 1.0)),
            Isometry2::identity(),
        ),
        (
            "ledge",
            SharedShape::polyline(vec![p(-17.0, 5.0), p(-13.0, 4.2), p(-10.0, 4.6)], None),
            Isometry2::identity(),
        ),
        ("ball", SharedShape::ball(0.7), at(-6.0, 0.3, 0.0)),
        ("cuboid", SharedShape::cuboid(0.8, 0.4), at(-2.0, 0.2, 0.3)),
        (
            "capsule",
            SharedShape::capsule_x(0.8, 0.3),
            at(2.5, 0.1, -0.2),
        ),
        (
            "triangle",
            SharedShape::triangle(p(-0.8, 0.0), p(0.8, 0.0), p(0.0, 1.0)),
            at(6.0, -0.1, 0.0),
        ),
        (
            "convex polygon",
            SharedShape::convex_hull(&[
                p(-0.7, 0.0),
                p(0.7, 0.0),
                p(0.9, 0.6),
                p(0.0, 1.1),
                p(-0.9, 0.6),
            ])
            .expect("a hull of five points"),
            at(10.0, -0.1, 0.0),
        ),
        (
            "compound",
            SharedShape::compound(vec![
                (
                    Isometry2::translation(0.0, 0.3),
                    SharedShape::cuboid(1.0, 0.3),
                ),
                (
                    Isometry2::translation(0.8, 1.0),
                    SharedShape::cuboid(0.2, 0.5),
                ),
            ]),
            at(14.0, -0.2, 0.0),
        ),
    ];
    for (name, shape, pose) in shapes {
        let collider = Collider::new(shape, pose)?.with_material(rock);
        println!("collider {:>2}: {name}", level.add(collider));
    }
    let platform = level.add(
        Collider::kinematic(
            SharedShape::cuboid(1.5, 0.1),
            Isometry2::translation(-8.0, 3.0),
            vec2(2.0, 0.0),
            0.0,
        )?
        .with_material(rock),
    );
    println!("collider {platform:>2}: platform (kinematic, 2 m/s, turning every 2 s)\n");
    let level = world.add_stage(level)?;

    let mut bodies = Vec::new();
    for k in 0..6 {
        let spec = BlobSpec {
            point_radius: 0.03,
            ..BlobSpec::new(vec2(-14.0 + 5.5 * k as f32, 7.0 + (k % 2) as f32), 0.4, 24)
        };
        bodies.push(scene::blob(&mut world, links, areas, &spec)?.points);
    }
    let rope = RopeSpec {
        radius: 0.02,
        pin_start: false,
        ..RopeSpec::new(vec2(-4.0, 9.0), vec2(4.0, 9.0), 40)
    };
    bodies.push(scene::rope(&mut world, links, &rope)?.points);

    println!(
        "{} points: 6 blobs of 24, a rope of 41; 60 Hz, {} substeps x {} iterations\n",
        world.points().len(),
        world.config().substeps,
        world.config().iterations
    );
    println!(
        "{:>5} {:>10} {:>9} {:>10} {:>16} {:>12}",
        "t (s)", "touching", "contacts", "colliders", "penetration (m)", "lowest (m)"
    );
    let mut worst = 0.0f32;
    for frame in 1..=600 {
        if frame % 120 == 0 {
            let v = if (frame / 120) % 2 == 1 { -2.0 } else { 2.0 };
            world.edit_stage(level, |c, _| c.set_velocity(platform, vec2(v, 0.0), 0.0))?;
        }
        world.step(1.0 / 60.0)?;
        let stats = world.stats().stage("colliders").and_then(|s| s.max_error);
        worst = worst.max(stats.unwrap_or(0.0));
        if frame % 60 == 0 {
            let contacts: Vec<_> = world.stage(level)?.contacts().collect();
            let points: BTreeSet<u32> = contacts.iter().map(|c| c.point).collect();
            let colliders: BTreeSet<u32> = contacts.iter().map(|c| c.collider).collect();
            let lowest = bodies
                .iter()
                .flat_map(|b| b.clone())
                .map(|i| world.points().position(i).unwrap().y)
                .fold(f32::MAX, f32::min);
            println!(
                "{:>5.1} {:>10} {:>9} {:>10} {:>16.2e} {:>12.3}",
                world.time(),
                points.len(),
                contacts.len(),
                colliders.len(),
                worst,
                lowest
            );
            worst = 0.0;
        }
    }
    Ok(())
}
