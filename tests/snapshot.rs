//! Snapshots: a world saved mid-run and restored steps on bit for bit as the world it was
//! taken of; a damaged snapshot, or one of another world, is refused and changes nothing.

use verlet::prelude::*;
use verlet_core::{CoreError, PointSlices, PointsMut, StepContext};
use verlet_world::file::{self, Limits, Loaded};
use verlet_world::{Snapshot, WorldError};

fn scene(name: &str) -> String {
    let path = format!("{}/examples/scenes/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

fn load(text: &str) -> Loaded {
    file::load_str(text, &Limits::default()).unwrap()
}

/// Every column a step changes, of every point, as bits, and the world's clock and sleep.
pub(crate) fn bits(world: &World) -> Vec<u32> {
    let p = world.points();
    let mut out: Vec<u32> = (0..p.len())
        .flat_map(|i| {
            let (x, v) = (p.position(i).unwrap(), p.velocity(i).unwrap());
            [x.x, x.y, v.x, v.y].map(f32::to_bits)
        })
        .collect();
    out.extend([
        world.time().to_bits() as u32,
        world.sleeping_points() as u32,
    ]);
    out
}

fn steps(l: &mut Loaded, frames: usize) {
    for _ in 0..frames {
        l.step(l.run.dt).unwrap();
    }
}

/// What the stages' queries report: contacts with planes, colliders and bodies, and the
/// links that broke.
fn queries(l: &Loaded) -> String {
    let w = &l.world;
    let s = &l.stages;
    let mut out = String::new();
    if let Some(p) = s.planes {
        out += &format!("{:?}", w.stage(p).unwrap().contacts().collect::<Vec<_>>());
    }
    if let Some(c) = s.colliders {
        out += &format!("{:?}", w.stage(c).unwrap().contacts().collect::<Vec<_>>());
    }
    if let Some(b) = s.bodies {
        out += &format!("{:?}", w.stage(b).unwrap().touching());
    }
    if let Some(k) = s.limits {
        let limits = w.stage(k).unwrap();
        out += &format!("{:?} {}", limits.broken(), limits.broken_count());
    }
    out
}

#[test]
fn a_snapshot_mid_run_restores_to_a_bit_identical_continuation() {
    for name in [
        "catalogue.json",
        "pile.json",
        "default.json",
        "terrain.json",
    ] {
        let text = scene(name);
        let mut run = load(&text);
        steps(&mut run, 150);
        let taken = run.world.snapshot().unwrap();
        let (at, asked) = (bits(&run.world), queries(&run));
        steps(&mut run, 150);
        let after = bits(&run.world);

        // A world built from the same file, given the snapshot through bytes.
        let mut other = load(&text);
        let stored = Snapshot::from_bytes(taken.to_bytes()).unwrap();
        other.world.restore(&stored).unwrap();
        assert_eq!(bits(&other.world), at, "{name}: restored");
        assert_eq!(
            queries(&other),
            asked,
            "{name}: the queries report the same"
        );
        steps(&mut other, 150);
        assert_eq!(
            bits(&other.world),
            after,
            "{name}: stepped on from the snapshot"
        );

        // The world it was taken of, rewound.
        run.world.restore(&taken).unwrap();
        steps(&mut run, 150);
        assert_eq!(bits(&run.world), after, "{name}: rewound");
        println!(
            "{name}: {} bytes, {} of {} points asleep at the snapshot",
            taken.len(),
            at[at.len() - 1],
            run.world.points().len()
        );
    }
}

#[test]
fn sleeping_bodies_restore_asleep_and_wake_as_they_would_have() {
    // Half the catalogue settles and sleeps; a push after the restore wakes the same body.
    let text = scene("catalogue.json");
    let mut run = load(&text);
    steps(&mut run, 300);
    let asleep = run.world.sleeping_points();
    let pushed = (0..run.world.points().len())
        .find(|&i| run.world.is_point_asleep(i) == Some(true))
        .expect("some of the catalogue sleeps");
    let taken = run.world.snapshot().unwrap();
    let mut other = load(&text);
    other.world.restore(&taken).unwrap();
    assert_eq!(other.world.sleeping_points(), asleep);
    assert_eq!(other.world.islands(), run.world.islands());
    for l in [&mut run, &mut other] {
        l.world.apply_impulse(pushed, vec2(0.0, 0.05)).unwrap();
        steps(l, 5);
        assert!(l.world.sleeping_points() < asleep, "the push woke a body");
        assert_eq!(l.world.is_point_asleep(pushed), Some(false));
        steps(l, 55);
    }
    assert_eq!(bits(&run.world), bits(&other.world));
}

#[test]
fn a_snapshot_taken_between_an_edit_and_the_next_step_restores() {
    // With sleeping on, added points wait for the next step to join an island: a snapshot
    // taken then is still the world's, and restores onto it.
    let mut run = load(&scene("catalogue.json"));
    steps(&mut run, 120);
    run.world.add_point(Point::new(vec2(0.5, 3.0))).unwrap();
    let taken = run.world.snapshot().unwrap();
    steps(&mut run, 30);
    let after = bits(&run.world);
    run.world.restore(&taken).unwrap();
    steps(&mut run, 30);
    assert_eq!(bits(&run.world), after);
}

#[test]
fn a_damaged_snapshot_is_refused() {
    let mut run = load(&scene("default.json"));
    steps(&mut run, 30);
    let bytes = run.world.snapshot().unwrap().to_bytes();
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    let cut = bytes[..bytes.len() - 100].to_vec();
    let mut long = bytes.clone();
    long.push(0);
    for (what, b) in [
        ("a flipped bit", flipped),
        ("cut short", cut),
        ("padded", long),
        ("empty", Vec::new()),
        ("not a snapshot", b"{ \"bodies\": [] }".to_vec()),
    ] {
        let e = Snapshot::from_bytes(b).unwrap_err();
        assert!(matches!(e, WorldError::BadSnapshot(_)), "{what}: {e}");
        println!("{what}: {e}");
    }
}

/// FNV-1a, as snapshots are sealed: to forge one whose checksum matches.
fn seal(bytes: &mut [u8]) {
    let n = bytes.len();
    let sum = bytes[20..n - 8]
        .iter()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
    bytes[n - 8..].copy_from_slice(&sum.to_le_bytes());
}

#[test]
fn a_snapshot_that_does_not_fit_leaves_the_world_as_it_was() {
    let mut run = load(&scene("default.json"));
    steps(&mut run, 60);
    let before = (bits(&run.world), run.world.snapshot().unwrap());

    // Another world's snapshot: other points, other stages.
    let mut pile = load(&scene("pile.json"));
    steps(&mut pile, 10);
    let foreign = pile.world.snapshot().unwrap();
    let e = run.world.restore(&foreign).unwrap_err();
    println!("another world: {e}");
    assert_eq!((bits(&run.world), run.world.snapshot().unwrap()), before);

    // The same world's, forged with a sound checksum but a position no point may have:
    // refused after the points were read, and the world put back.
    let mut forged = before.1.to_bytes();
    // The header (20 bytes), the settings and clock (55), the point count and the length
    // of the x column (16): the first point's x.
    forged[91..95].copy_from_slice(&f32::NAN.to_bits().to_le_bytes());
    seal(&mut forged);
    let forged = Snapshot::from_bytes(forged).unwrap();
    let e = run.world.restore(&forged).unwrap_err();
    assert!(
        matches!(e, WorldError::Point(CoreError::BadState { .. })),
        "{e}"
    );
    println!("a forged position: {e}");
    assert_eq!((bits(&run.world), run.world.snapshot().unwrap()), before);

    // A stage refusing halfway (its contacts are not its world's) puts everything back.
    let mut other = load(&scene("default.json"));
    steps(&mut other, 200);
    let mut mixed = other.world.snapshot().unwrap().to_bytes();
    let n = mixed.len();
    mixed[n - 20..n - 8].fill(0xff);
    seal(&mut mixed);
    let mixed = Snapshot::from_bytes(mixed).unwrap();
    assert!(run.world.restore(&mixed).is_err());
    assert_eq!((bits(&run.world), run.world.snapshot().unwrap()), before);
}

/// A user's stage that does not say what it carries between steps.
struct Opaque;

impl Stage for Opaque {
    fn name(&self) -> &str {
        "opaque"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn validate(&self, _: usize) -> Result<(), CoreError> {
        Ok(())
    }
    fn solve(&mut self, _: &mut PointsMut<'_>, _: &StepContext) {}
    fn max_error(&self, _: &PointSlices<'_>) -> Option<f32> {
        None
    }
}

#[test]
fn a_world_with_a_stage_that_cannot_save_its_state_refuses_a_snapshot() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_point(Point::new(vec2(0.0, 1.0))).unwrap();
    w.add_stage(Opaque).unwrap();
    let e = w.snapshot().unwrap_err();
    assert!(
        matches!(&e, WorldError::Point(CoreError::NoState { stage }) if stage == "opaque"),
        "{e}"
    );
}
