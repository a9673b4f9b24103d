//! Performance machinery that must not change the physics: the coloured solver, threads,
//! early-out, and no allocation inside a step.

use verlet::constraints::{DistanceConstraints, Projection, Solver};
use verlet::prelude::*;

type Links = StageHandle<DistanceConstraints>;

fn cloth_world(
    columns: usize,
    rows: usize,
    solver: Solver,
    projection: Projection,
) -> (World, scene::Cloth, Links) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
    w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
    let cloth = scene::cloth(
        &mut w,
        links,
        &ClothSpec::new(vec2(0.0, 0.0), columns, rows),
    )
    .unwrap();
    (w, cloth, links)
}

fn bits(w: &World) -> Vec<u32> {
    (0..w.points().len())
        .flat_map(|i| {
            let (p, v) = (
                w.points().position(i).unwrap(),
                w.points().velocity(i).unwrap(),
            );
            [p.x, p.y, v.x, v.y]
        })
        .map(f32::to_bits)
        .collect()
}

/// A breeze on the lower half, so the cloth does more than sag.
fn blow(w: &mut World, cloth: &scene::Cloth, frame: usize) {
    for r in cloth.rows() / 2..cloth.rows() {
        for c in 0..cloth.columns {
            let gust = 0.02 * ((frame as f32 * 0.3 + c as f32 * 0.1).sin() + 1.0);
            w.apply_force(cloth.point(r, c), vec2(gust, 0.0)).unwrap();
        }
    }
}

#[test]
fn the_coloured_solver_gives_the_same_bits_on_any_number_of_threads() {
    // 256 x 128: every colour holds more than the 16 Ki constraints that go parallel.
    let mut runs = Vec::new();
    for threads in [1, 2, 3] {
        for projection in [Projection::Xpbd, Projection::Shake] {
            let (mut w, cloth, _) = cloth_world(256, 128, Solver::Coloured, projection);
            w.set_threads(threads).unwrap();
            for frame in 0..20 {
                blow(&mut w, &cloth, frame);
                w.step(1.0 / 60.0).unwrap();
            }
            runs.push(((threads, projection), bits(&w)));
        }
    }
    for (key, b) in &runs[2..] {
        let base = &runs.iter().find(|(k, _)| k.1 == key.1).unwrap().1;
        assert!(b == base, "{key:?} differs from one thread");
    }
}

#[test]
fn the_coloured_solver_holds_a_cloth_as_well_as_insertion_order() {
    let stretch = |solver| {
        let (mut w, cloth, _) = cloth_world(48, 48, solver, Projection::Xpbd);
        w.set_profiling(true); // the stats' worst stretch
        w.set_damping(Damping::from_rate(2.0).unwrap());
        for frame in 0..120 {
            blow(&mut w, &cloth, frame);
            w.step(1.0 / 60.0).unwrap();
        }
        w.stats().stage("distance").unwrap().max_error.unwrap() / 0.05
    };
    let (gs, coloured) = (stretch(Solver::GaussSeidel), stretch(Solver::Coloured));
    // Insertion order carries a correction from the pinned top row to the bottom in one
    // sweep; colour order, two rows per sweep (the vertical links alternate between two
    // colours). On a 48-row cloth at 8 x 2 that costs about a factor of two in stretch.
    assert!(
        coloured < 0.08,
        "coloured: worst link stretched {:.3} %",
        100.0 * coloured
    );
    assert!(
        coloured < 2.5 * gs,
        "coloured {coloured} against insertion order {gs}"
    );
}

/// A stage that does nothing: beside it, a world's distance stage is no longer its only
/// one, and gets its iterations one call at a time.
struct Bystander;

impl Stage for Bystander {
    fn name(&self) -> &str {
        "bystander"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn has_velocity_work(&self) -> bool {
        false
    }
    fn validate(&self, _: usize) -> Result<(), verlet::CoreError> {
        Ok(())
    }
    fn solve(&mut self, _: &mut verlet::PointsMut<'_>, _: &StepContext) {}
}

#[test]
fn a_lone_cloth_carries_its_iterations_on_one_frontier_with_the_bits_of_one_each() {
    // 1024 x 520: more than the 2^20 links the frontier sweeps. Alone in its world the
    // distance stage gets each substep's two iterations in one call and carries both on one
    // frontier; beside a bystander it sweeps once per call.
    let run = |threads: u32, lone: bool| {
        let (mut w, cloth, links) = cloth_world(1024, 520, Solver::Coloured, Projection::Xpbd);
        assert!(w.stage(links).unwrap().len() >= 1 << 20);
        w.set_threads(threads).unwrap();
        if !lone {
            w.add_stage(Bystander).unwrap();
        }
        for frame in 0..3 {
            blow(&mut w, &cloth, frame);
            w.step(1.0 / 60.0).unwrap();
        }
        bits(&w)
    };
    let one_each = run(1, false);
    assert_eq!(run(1, true), one_each, "one thread");
    assert_eq!(run(2, true), one_each, "two threads");
    assert_eq!(run(2, false), one_each, "two threads, one sweep a call");
    assert_eq!(run(3, true), one_each, "three threads");
}

#[test]
fn the_cloth_layout_puts_every_link_in_a_vector_run() {
    let (mut w, cloth, links) = cloth_world(128, 128, Solver::Coloured, Projection::Xpbd);
    w.step(1.0 / 60.0).unwrap();
    let (colours, in_runs) = w.stage(links).unwrap().colouring().unwrap();
    assert_eq!(colours, 4);
    // The cloth adds its vertical links first, so the greedy colouring gives each row's
    // verticals one colour, edge columns included, and nothing is left to gather.
    assert_eq!(in_runs, cloth.links.len());
}

#[test]
fn integration_gives_the_same_bits_on_any_number_of_threads() {
    let run = |threads| {
        let mut w = World::new(WorldConfig {
            damping: Damping::SEED,
            ..Default::default()
        })
        .unwrap();
        w.set_threads(threads).unwrap();
        let pts: Vec<Point> = (0..100_000)
            .map(|k| {
                let x = k as f32 * 1e-3;
                Point::new(vec2(x, (x * 7.0).sin())).with_velocity(vec2((x * 3.0).cos(), 1.0))
            })
            .collect();
        w.add_points(&pts).unwrap();
        for frame in 0..10 {
            w.apply_force(frame * 37, vec2(1.0, 2.0)).unwrap();
            w.step(1.0 / 60.0).unwrap();
        }
        bits(&w)
    };
    let one = run(1);
    assert!(run(2) == one && run(4) == one);
}

#[test]
fn early_out_stops_iterating_once_within_tolerance() {
    let build = |tolerance| {
        let config = WorldConfig {
            substeps: 4,
            iterations: 32,
            tolerance,
            ..Default::default()
        };
        let mut w = World::new(config).unwrap();
        w.set_profiling(true); // the stats' worst stretch
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Xpbd))
            .unwrap();
        let spec = RopeSpec::new(vec2(0.0, 0.0), vec2(0.0, -1.0), 10);
        scene::rope(&mut w, links, &spec).unwrap();
        w
    };
    let mut full = build(None);
    let mut quick = build(Some(1e-4));
    for _ in 0..60 {
        full.step(1.0 / 60.0).unwrap();
        quick.step(1.0 / 60.0).unwrap();
    }
    assert_eq!(full.stats().iterations_run, 4 * 32);
    let run = quick.stats().iterations_run;
    assert!(
        run < 4 * 32 / 2,
        "early-out ran {run} of {} iterations",
        4 * 32
    );
    let err = quick.stats().stage("distance").unwrap().max_error.unwrap();
    assert!(err <= 1e-4, "stopped early but left an error of {err} m");
    assert!(
        World::new(WorldConfig {
            tolerance: Some(0.0),
            ..Default::default()
        })
        .is_err()
    );
}

#[test]
fn thread_counts_are_validated() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    assert!(w.set_threads(0).is_err());
    assert!(w.set_threads(100_000).is_err());
    assert_eq!(w.threads(), 1);
    w.set_threads(2).unwrap();
    assert_eq!(w.threads(), 2);
}

#[test]
fn bodies_asleep_leave_the_bits_of_any_number_of_threads_alone() {
    // 36,000 grains dropped from heights that grow along the row onto a ground: the low
    // ones settle and sleep while the high ones still fall, so the integrator goes
    // through the awake grains as runs between sleeping ones, on each thread count.
    let run = |threads| {
        let mut w = World::new(WorldConfig {
            damping: Damping::from_rate(2.0).unwrap(),
            sleep: Some(Sleep::default()),
            ..Default::default()
        })
        .unwrap();
        w.set_threads(threads).unwrap();
        let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
        let ground = Material::new(0.2).unwrap().with_friction(0.8, 0.6).unwrap();
        l.add_ground(&mut w, 0.0, ground).unwrap();
        let grains: Vec<Point> = (0..36_000)
            .map(|k| {
                let height = 0.02 + 3.0 * ((k % 600) as f32 / 600.0);
                Point::new(vec2(k as f32 * 0.01, height)).with_radius(0.005)
            })
            .collect();
        w.add_points(&grains).unwrap();
        let mut partly = 0;
        for _ in 0..90 {
            w.step(1.0 / 60.0).unwrap();
            let asleep = w.sleeping_points();
            partly += usize::from(asleep > 0 && asleep < grains.len());
        }
        (bits(&w), partly)
    };
    let (one, partly) = run(1);
    assert!(partly > 10, "the grains slept apart in {partly} steps only");
    assert!(run(2) == (one.clone(), partly) && run(3) == (one, partly));
}

/// A small world of its own for each `k`: a rope of 8 links, a blob or a falling point,
/// each started a little differently.
fn small_world(k: usize) -> World {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let x = 0.01 * k as f32;
    match k % 3 {
        0 => {
            let links = w
                .add_stage(DistanceConstraints::new(Projection::Xpbd))
                .unwrap();
            scene::rope(
                &mut w,
                links,
                &RopeSpec::new(vec2(x, 0.0), vec2(x + 1.0, 0.2), 8),
            )
            .unwrap();
        }
        1 => {
            let links = w
                .add_stage(DistanceConstraints::new(Projection::Xpbd))
                .unwrap();
            let areas = w
                .add_stage(verlet::constraints::AreaConstraints::new(Projection::Xpbd))
                .unwrap();
            scene::blob(&mut w, links, areas, &BlobSpec::new(vec2(x, 2.0), 0.5, 12)).unwrap();
            let mut planes = Planes::new();
            planes.add(
                Plane::new(vec2(0.0, 1.0), vec2(0.0, 0.0)).unwrap(),
                Material::default(),
            );
            w.add_stage(planes).unwrap();
        }
        _ => {
            w.add_point(Point::new(vec2(x, 1.0)).with_velocity(vec2(1.0, 2.0)))
                .unwrap();
        }
    }
    w
}

#[test]
fn a_world_can_be_sent_to_another_thread() {
    fn send<T: Send>(_: &T) {}
    let w = small_world(1);
    send(&w);
    let moved = std::thread::spawn(move || {
        let mut w = w;
        w.step(1.0 / 60.0).unwrap();
        w
    })
    .join()
    .unwrap();
    assert_eq!(moved.stats().steps, 1);
}

#[test]
fn many_worlds_stepped_together_give_the_bits_of_each_stepped_alone() {
    let n = 1500;
    let mut alone: Vec<World> = (0..n).map(small_world).collect();
    for _ in 0..30 {
        for w in &mut alone {
            w.step(1.0 / 60.0).unwrap();
        }
    }
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut batch: Vec<World> = (0..n).map(small_world).collect();
        pool.install(|| {
            for _ in 0..30 {
                verlet::world::step_all(&mut batch, 1.0 / 60.0).unwrap();
            }
        });
        for (k, (a, b)) in alone.iter().zip(&batch).enumerate() {
            assert_eq!(bits(a), bits(b), "world {k} on {threads} threads");
        }
    }
    // The blobs moved and came down on their planes: the batch did real work.
    let y = alone[1].points().position(0).unwrap().y;
    assert!(y < 2.0, "the blob fell: {y}");
}

#[test]
fn a_batch_refused_by_one_world_steps_none() {
    let mut worlds: Vec<World> = (0..4).map(small_world).collect();
    worlds[2].set_substeps(4096).unwrap();
    let before: Vec<Vec<u32>> = worlds.iter().map(bits).collect();
    // 4096 substeps of a 2e-6 s frame are shorter than MIN_SUBSTEP for world 2 only.
    let err = verlet::world::step_all(&mut worlds, 2e-6).unwrap_err();
    assert!(matches!(err, WorldError::InBatch { index: 2, .. }), "{err}");
    let after: Vec<Vec<u32>> = worlds.iter().map(bits).collect();
    assert_eq!(before, after);
    assert!(worlds.iter().all(|w| w.stats().steps == 0));
}

/// 1,100 blobs (35,200 points, enough for the world to step on threads) packed a little
/// tighter than they fit, so every one presses on its neighbours from the first step.
fn packed_blobs(threads: u32) -> (World, Layers) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    l.add_ground(&mut w, 0.0, Material::default()).unwrap();
    let jelly = Material::default().with_friction(0.5, 0.4).unwrap();
    for k in 0..1_100 {
        let centre = vec2((k % 100) as f32 * 0.52, 0.27 + (k / 100) as f32 * 0.52);
        let spec = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(centre, 0.25, 32)
        };
        l.add_blob_body(&mut w, &spec, jelly).unwrap();
    }
    w.set_threads(threads).unwrap();
    (w, l)
}

#[test]
fn body_contacts_give_the_same_bits_on_any_number_of_threads() {
    const {
        assert!(
            1_100 * 32 >= verlet::world::PARALLEL_MIN_POINTS
                && 1_100 * 32 >= verlet::collide::body::PARALLEL_MIN_EDGES
        )
    };
    let run = |threads| {
        let (mut w, l) = packed_blobs(threads);
        for _ in 0..10 {
            w.step(1.0 / 60.0).unwrap();
        }
        let touching = w.stage(l.bodies).unwrap().touching().len();
        (bits(&w), touching)
    };
    let (one, touching) = run(1);
    assert!(
        touching > 1_000,
        "the blobs press on each other: {touching} pairs"
    );
    assert!(one == run(2).0, "two threads changed the bits");
}
