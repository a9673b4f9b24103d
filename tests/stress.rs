//! Abuse: requests too large to meet, violated starts, extreme settings and scales. Each
//! case either fails cleanly, with a typed error that leaves the world as it was, or steps
//! on with every value finite and the energy bounded.
//!
//! Long soaks (10^5 steps of every example scene) are `#[ignore]`d; run them with
//! `cargo test --release --test tests stress -- --ignored`.

use verlet::prelude::*;
use verlet::{CoreError, world::DEFAULT_MAX_POINTS};

/// A world of `config` with one distance stage.
fn linked(config: WorldConfig) -> (World, StageHandle<DistanceConstraints>) {
    let mut w = World::new(config).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    (w, links)
}

fn limit_exceeded(e: &WorldError) -> bool {
    matches!(e, WorldError::LimitExceeded { what: "points", .. })
}

#[test]
fn requests_past_the_point_limit_are_refused_before_anything_is_allocated() {
    let (mut w, links) = linked(WorldConfig::default());
    let rope = scene::rope(
        &mut w,
        links,
        &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10),
    )
    .unwrap();
    let (points, count) = (w.points().len(), w.stage(links).unwrap().len());

    // 10^10 points: more than a u32 index names, let alone the default limit. This
    // aborted the process ("memory allocation of 11468800000 bytes failed") before there
    // was a limit.
    let huge = ClothSpec::new(vec2(0.0, 0.0), 100_000, 100_000);
    let e = scene::cloth(&mut w, links, &huge).unwrap_err();
    assert!(limit_exceeded(&e), "{e}");
    // Just past the default limit; and counts whose products overflow.
    let side = (DEFAULT_MAX_POINTS as f64).sqrt() as usize + 1;
    let big = [
        scene::cloth(&mut w, links, &ClothSpec::new(vec2(0.0, 0.0), side, side)).unwrap_err(),
        scene::cloth(
            &mut w,
            links,
            &ClothSpec::new(vec2(0.0, 0.0), usize::MAX, 3),
        )
        .unwrap_err(),
        scene::block(
            &mut w,
            links,
            &BlockSpec::new(vec2(0.0, 0.0), usize::MAX / 2, 4),
        )
        .unwrap_err(),
        scene::rope(
            &mut w,
            links,
            &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), usize::MAX),
        )
        .unwrap_err(),
        scene::rope_points(
            &mut w,
            &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), DEFAULT_MAX_POINTS),
        )
        .unwrap_err(),
    ];
    for e in &big {
        assert!(limit_exceeded(e), "{e}");
    }
    let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
    let blob = BlobSpec::new(vec2(0.0, 0.0), 1.0, 1 << 40);
    let e = scene::blob(&mut w, links, areas, &blob).unwrap_err();
    assert!(limit_exceeded(&e), "{e}");
    let chains = w.add_stage(IkChains::new()).unwrap();
    let arm = ArmSpec::new(vec2(0.0, 0.0), 1000, 0.1);
    let e = scene::tentacles(&mut w, links, chains, &arm, 1 << 20, 1.0).unwrap_err();
    assert!(limit_exceeded(&e), "{e}");
    assert!(
        e.to_string().contains("max_points"),
        "the message says what to raise: {e}"
    );

    // Nothing was added, and the world steps on.
    assert_eq!(
        (w.points().len(), w.stage(links).unwrap().len()),
        (points, count)
    );
    assert_eq!(w.stage(chains).unwrap().len(), 0);
    w.step(1.0 / 60.0).unwrap();
    assert!(w.points().position(rope.points.end - 1).unwrap().y < 0.0);
}

#[test]
fn the_point_limit_is_raisable_and_counts_every_way_in() {
    let config = WorldConfig {
        max_points: 100,
        ..Default::default()
    };
    let (mut w, links) = linked(config);
    let cloth = ClothSpec::new(vec2(0.0, 0.0), 10, 11);
    let e = scene::cloth(&mut w, links, &cloth).unwrap_err();
    assert!(
        matches!(
            e,
            WorldError::LimitExceeded {
                requested: 110,
                len: 0,
                limit: 100,
                ..
            }
        ),
        "{e:?}"
    );
    let ten = ClothSpec::new(vec2(0.0, 0.0), 10, 10);
    scene::cloth(&mut w, links, &ten).unwrap();
    assert!(limit_exceeded(
        &w.add_point(Point::new(vec2(0.0, 0.0))).unwrap_err()
    ));
    assert!(limit_exceeded(
        &w.add_points(&[Point::new(vec2(0.0, 0.0))]).unwrap_err()
    ));
    w.set_config(WorldConfig {
        max_points: 110,
        ..*w.config()
    })
    .unwrap();
    w.add_points(&[Point::new(vec2(0.0, 0.0)); 10]).unwrap();
    assert_eq!(w.points().len(), 110);
}

#[test]
fn a_link_request_the_allocator_cannot_meet_is_an_error_not_an_abort() {
    let (mut w, links) = linked(WorldConfig::default());
    let ab = w
        .add_points(&[Point::new(vec2(0.0, 0.0)), Point::new(vec2(1.0, 0.0))])
        .unwrap();
    // An iterator that says it holds 2^62 links: room for them is reserved first.
    let many = std::iter::repeat_n((ab.start, ab.start + 1, Link::rigid()), 1 << 62);
    let e = w.edit_stage(links, |d, p| d.add_all(p, many)).unwrap_err();
    assert!(
        matches!(
            e,
            WorldError::Constraint(verlet::constraints::ConstraintError::Core(
                CoreError::OutOfMemory { count, .. }
            )) if count == 1 << 62
        ),
        "{e:?}"
    );
    assert_eq!(w.stage(links).unwrap().len(), 0);
    w.step(1.0 / 60.0).unwrap();
}

/// The fastest point of `w`, in m/s.
fn fastest(w: &World) -> f32 {
    (0..w.points().len())
        .map(|i| w.points().velocity(i).unwrap().norm())
        .fold(0.0, f32::max)
}

/// A 30 x 30 cloth whose links all want twice the length they were built at: a start that
/// violates every constraint by half its rest length.
fn compressed_cloth(projection: Projection, substeps: u32, iterations: u32) -> World {
    let mut w = World::new(WorldConfig {
        substeps,
        iterations,
        ..Default::default()
    })
    .unwrap();
    let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
    let cloth = scene::cloth(&mut w, links, &ClothSpec::new(vec2(0.0, 0.0), 30, 30)).unwrap();
    w.edit_stage(links, |d, _| {
        cloth.links.clone().try_for_each(|k| {
            let rest = d.rest_length(k).unwrap();
            d.set_rest_length(k, 2.0 * rest)
        })
    })
    .unwrap();
    w
}

#[test]
fn a_relaxed_violated_start_moves_no_faster_than_its_own_fall() {
    // Once relaxed, the cloth starts from rest with its links at their lengths, so no
    // point can move faster than a fall from the top row to the bottom of the fully
    // extended cloth (29 links of 0.1 m) would make it: the speed bound of energy
    // conservation. Stepped straight from the violated start, the same cloth reached
    // 14.5 m/s at 1 x 1 and 50 m/s (SHAKE, 32 x 1) within 10 s at frames of 0.1 s.
    let bound = (2.0f32 * 9.81 * 2.9).sqrt();
    for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        for (substeps, iterations) in [(1, 1), (1, 4), (8, 2), (32, 1)] {
            let case = format!("{projection:?} {substeps} x {iterations}");
            let mut raw = compressed_cloth(projection, substeps, iterations);
            let mut relaxed = compressed_cloth(projection, substeps, iterations);
            let r = relaxed.relax(50).unwrap();
            assert_eq!(r.repaired_points, 0, "{case}");
            assert_eq!(fastest(&relaxed), 0.0, "{case}: relaxing set points moving");
            let (mut worst_raw, mut worst) = (0.0f32, 0.0f32);
            for _ in 0..100 {
                raw.step(0.1).unwrap();
                relaxed.step(0.1).unwrap();
                worst_raw = worst_raw.max(fastest(&raw));
                worst = worst.max(fastest(&relaxed));
            }
            assert!(worst < bound, "{case}: {worst} m/s relaxed, bound {bound}");
            assert!(
                worst_raw > bound,
                "{case}: the unrelaxed start did not explode ({worst_raw})"
            );
        }
    }
}

#[test]
fn relaxing_keeps_velocities_and_refuses_bad_rounds() {
    let mut w = compressed_cloth(Projection::Xpbd, 8, 2);
    let moving = 40;
    w.set_velocity(moving, vec2(1.0, -2.0)).unwrap();
    let before: Vec<Vec2> = w.points().positions().collect();
    for bad in [0, verlet::world::MAX_ITERATIONS + 1] {
        assert!(matches!(
            w.relax(bad),
            Err(WorldError::InvalidIterations { .. })
        ));
    }
    assert_eq!(w.points().positions().collect::<Vec<_>>(), before);
    let r = w.relax(10).unwrap();
    assert!(r.worst_before.unwrap() >= 0.05 - 1e-6);
    assert_eq!(w.points().velocity(moving), Some(vec2(1.0, -2.0)));
    assert_eq!(w.time(), 0.0);
    assert_ne!(w.points().positions().collect::<Vec<_>>(), before);
}
