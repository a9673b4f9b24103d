//! Two pressure blobs dropped on the ground: one incompressible, one soft. They bounce,
//! wobble, and settle.
//!
//! Each blob is a ring of points held by rigid perimeter links and an area constraint.
//! Prints, every quarter second: the height of each blob's centre, its area against its
//! target, and the deepest penetration of any point into the ground.
//!
//! `cargo run --release --example blob`

use verlet::prelude::*;

fn main() -> Result<(), WorldError> {
    // Jelly wobbles until something takes the energy out: damp at the classic 0.98 per 0.02 s.
    let mut world = World::new(WorldConfig {
        damping: Damping::SEED,
        ..Default::default()
    })?;
    world.set_profiling(true); // the stats' worst error per stage
    let layers = Layers::add(&mut world, Projection::Xpbd)?;
    layers.add_ground(&mut world, 0.0, Material::new(0.3)?)?;
    let (links, areas) = (layers.links, layers.areas);

    let firm = BlobSpec {
        point_radius: 0.02,
        ..BlobSpec::new(vec2(-0.6, 1.2), 0.35, 32)
    };
    let soft = BlobSpec {
        point_radius: 0.02,
        area: Area::incompressible().with_compliance(2e-3),
        ..BlobSpec::new(vec2(0.6, 1.2), 0.35, 32)
    };
    let a = scene::blob(&mut world, links, areas, &firm)?;
    let b = scene::blob(&mut world, links, areas, &soft)?;

    println!(
        "two blobs of 32 points, r = 0.35 m, dropped from 1.2 m onto the ground (restitution 0.3)"
    );
    println!(
        "firm: incompressible; soft: area compliance 2e-3 m^3/N; damping {:.3} /s\n",
        Damping::SEED.rate()
    );
    println!(
        "{:>6} {:>10} {:>12} {:>10} {:>12} {:>16}",
        "t (s)", "firm y", "firm area %", "soft y", "soft area %", "penetration (m)"
    );
    for frame in 1..=300 {
        world.step(1.0 / 60.0)?;
        if frame % 15 == 0 {
            let stage = world.stage(areas)?;
            let pct =
                |k| 100.0 * stage.area(world.points(), k).unwrap() / stage.target_area(k).unwrap();
            let pen = world
                .stats()
                .stage("planes")
                .and_then(|s| s.max_error)
                .unwrap_or(0.0);
            println!(
                "{:>6.2} {:>10.4} {:>12.3} {:>10.4} {:>12.3} {:>16.2e}",
                world.time(),
                world
                    .points()
                    .centroid(a.points.clone())
                    .expect("a body has points")
                    .y,
                pct(a.area),
                world
                    .points()
                    .centroid(b.points.clone())
                    .expect("a body has points")
                    .y,
                pct(b.area),
                pen.max(0.0)
            );
        }
    }
    Ok(())
}
