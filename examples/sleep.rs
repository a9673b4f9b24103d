//! Bodies that sleep apart: forty blobs dropped from staggered heights onto the ground,
//! then a kinematic wall sliding through the pile.
//!
//! Each blob is an island of its own. It falls asleep once all its points have been still
//! for half a second, and from then on costs nothing: the step time falls as the pile
//! settles. The wall, a kinematic collider set off with a velocity, wakes each blob it
//! reaches and pushes it along, and no other.
//!
//! Prints, every half second: how many blobs sleep, how many points, and the mean time of
//! the half second's steps.
//!
//! `cargo run --release --example sleep`

use std::time::Instant;

use verlet::collide::parry::shape::SharedShape;
use verlet::math::Isometry2;
use verlet::prelude::*;

fn main() -> Result<(), WorldError> {
    let mut world = World::new(WorldConfig {
        damping: Damping::from_rate(2.0)?,
        sleep: Some(Sleep::default()),
        ..Default::default()
    })?;
    world.set_profiling(false);
    let layers = Layers::add(&mut world, Projection::Xpbd)?;
    world.edit_stage(layers.links, |d, _| d.set_solver(LinkSolver::Coloured))?;
    let ground = Material::default().with_friction(0.6, 0.5)?;
    layers.add_ground(&mut world, 0.0, ground)?;

    // Forty blobs in a row, each dropped from a little higher than the one before: the
    // first ones land and settle while the last are still falling.
    let blobs: Vec<_> = (0..40)
        .map(|k| {
            let centre = vec2(k as f32 * 0.7, 0.4 + 0.1 * k as f32);
            let spec = BlobSpec::new(centre, 0.3, 24);
            scene::blob(&mut world, layers.links, layers.areas, &spec).map(|b| b.points)
        })
        .collect::<Result<_, _>>()?;

    // The wall starts left of the pile and sets off at 6 s, at 2 m/s.
    let level = world.add_stage(Colliders::new())?;
    let wall = Collider::kinematic(
        SharedShape::cuboid(0.1, 1.0),
        Isometry2::translation(-1.0, 1.0),
        Vec2::zeros(),
        0.0,
    )?;
    let wall = world.edit_stage(level, |c, _| Ok::<_, WorldError>(c.add(wall)))?;

    println!("40 blobs of 24 points dropped onto the ground; a wall slides through at 6 s\n");
    println!("t (s)  blobs asleep  points asleep  step (us)");
    let dt = 1.0 / 60.0;
    let mut spent = 0.0f64;
    for frame in 1..=12 * 60 {
        if frame == 6 * 60 {
            world.edit_stage(level, |c, _| c.set_velocity(wall, vec2(2.0, 0.0), 0.0))?;
        }
        let t = Instant::now();
        world.step(dt)?;
        spent += t.elapsed().as_secs_f64();
        if frame % 30 == 0 {
            let asleep = blobs
                .iter()
                .filter(|b| world.is_point_asleep(b.start) == Some(true))
                .count();
            println!(
                "{:>5.1}  {asleep:>12}  {:>13}  {:>9.1}",
                world.time(),
                world.sleeping_points(),
                spent * 1e6 / 30.0
            );
            spent = 0.0;
        }
    }
    Ok(())
}
