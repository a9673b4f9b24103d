//! Snapshots: the catalogue scene (every kind of constraint, bodies asleep and awake, a
//! tearing cloth, a moving platform) runs 3 s, is saved to a file, runs 2 s more; then a
//! world built afresh from the same scene file is restored from the file and runs the same
//! 2 s. The table shows both ends bit for bit alike, and what the snapshot cost.

use std::time::Instant;

use verlet::{Snapshot, World, WorldError};
use verlet_world::file::{self, Limits};

fn bits(w: &World) -> Vec<u32> {
    let p = w.points();
    (0..p.len())
        .flat_map(|i| {
            let (x, v) = (
                p.position(i).unwrap_or_default(),
                p.velocity(i).unwrap_or_default(),
            );
            [x.x, x.y, v.x, v.y].map(f32::to_bits)
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/scenes/catalogue.json"
    );
    let limits = Limits::default();
    let mut run = file::load_path(path, &limits)?;
    let dt = run.run.dt;
    let steps = |l: &mut file::Loaded, frames: u32| -> Result<(), WorldError> {
        (0..frames).try_for_each(|_| l.step(dt))
    };
    steps(&mut run, 180)?;

    let clock = Instant::now();
    let saved = run.world.snapshot()?;
    let took = clock.elapsed();
    let file = std::env::temp_dir().join(format!("verlet-rewind-{}.snapshot", std::process::id()));
    std::fs::write(&file, saved.as_bytes())?;
    let asleep = run.world.sleeping_points();
    steps(&mut run, 120)?;

    let mut again = file::load_path(path, &limits)?;
    let clock = Instant::now();
    again
        .world
        .restore(&Snapshot::from_bytes(std::fs::read(&file)?)?)?;
    let restored_in = clock.elapsed();
    steps(&mut again, 120)?;
    std::fs::remove_file(&file)?;

    let same = bits(&run.world) == bits(&again.world);
    println!(
        "| points | asleep at 3 s | snapshot | taken in | restored in | 5 s, uninterrupted and restored |"
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} | {asleep} | {:.1} KB | {:.0} us | {:.0} us | {} |",
        run.world.points().len(),
        saved.len() as f64 / 1e3,
        took.as_secs_f64() * 1e6,
        restored_in.as_secs_f64() * 1e6,
        if same {
            "bit for bit the same"
        } else {
            "DIFFERENT"
        },
    );
    if !same {
        return Err("the restored world went another way".into());
    }
    Ok(())
}
