//! Abuse: requests too large to meet, violated starts, extreme settings and scales. Each
//! case either fails cleanly, with a typed error that leaves the world as it was, or steps
//! on with every value finite and the energy bounded.
//!
//! Long soaks (10^5 steps of every example scene) are `#[ignore]`d; run them with
//! `cargo test --release --test tests stress -- --ignored`.

use verlet::CoreError;
use verlet::prelude::*;
use verlet::world::{DEFAULT_MAX_POINTS, HealthCheck};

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

/// A user's stage gone wrong: it moves `point` by a displacement that is not finite, or
/// (with `velocity`) writes a velocity that is not finite after the commit.
struct Saboteur {
    point: usize,
    velocity: bool,
}

impl Stage for Saboteur {
    fn name(&self) -> &str {
        "saboteur"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn validate(&self, n: usize) -> Result<(), CoreError> {
        verlet::check_indices("saboteur", [self.point], n)
    }
    fn solve(&mut self, p: &mut verlet::PointsMut<'_>, _: &StepContext) {
        if !self.velocity {
            p.translate(self.point, vec2(f32::NAN, 0.0));
        }
    }
    fn end_substep(&mut self, v: &mut verlet::VelocitiesMut<'_>, _: &StepContext) {
        if self.velocity {
            v.set_velocity(self.point, vec2(f32::INFINITY, 0.0));
        }
    }
}

#[test]
fn health_names_held_points_non_finite_points_and_quarantined_stages() {
    let check = HealthCheck::default();
    let mut w = World::new(WorldConfig::default()).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    scene::rope(
        &mut w,
        links,
        &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10),
    )
    .unwrap();
    w.step(1.0 / 60.0).unwrap();
    let health = w.health(&check);
    assert!(health.is_healthy(), "{health}");
    assert!(health.fastest.unwrap().1 > 0.1, "the rope falls: {health}");

    // A stage that moves point 5 by NaN every iteration: the step holds it in place.
    let sab = w
        .add_stage(Saboteur {
            point: 5,
            velocity: false,
        })
        .unwrap();
    w.step(1.0 / 60.0).unwrap();
    let health = w.health(&check);
    assert_eq!(health.repaired, [5], "{health}");
    assert!(health.non_finite.is_empty() && !health.is_healthy());
    assert!(
        health.to_string().contains("1 points held in place: [5]"),
        "{health}"
    );

    // Writing a velocity after the commit is the one way a non-finite value gets in: the
    // next prediction cannot move the point, which is held again, and the stage makes its
    // velocity infinite once more.
    w.edit_stage(sab, |s, _| {
        s.velocity = true;
        Ok::<_, WorldError>(())
    })
    .unwrap();
    w.step(1.0 / 60.0).unwrap();
    let health = w.health(&check);
    assert_eq!(health.repaired, [5], "{health}");
    assert_eq!(health.non_finite, [5], "{health}");

    // An edit that breaks the stage quarantines it, and health names it.
    let err = w.edit_stage(sab, |s, _| {
        s.point = 99;
        Ok::<_, WorldError>(())
    });
    assert!(matches!(err, Err(WorldError::InvalidStage { .. })));
    let health = w.health(&check);
    assert_eq!(health.quarantined, [(sab.index(), "saboteur".to_string())]);
}

#[test]
fn health_shows_a_violated_start_exploding_and_the_same_start_relaxed() {
    let w0 = compressed_cloth(Projection::Xpbd, 1, 1);
    let start = w0.energy().total();
    let check = HealthCheck {
        energy: Some(verlet::world::EnergyBound {
            reference: start,
            allowance: 0.01,
        }),
        ..HealthCheck::default()
    };
    // The pinned top row's 29 links can never reach their rest lengths.
    let top_row = 29;
    let mut raw = compressed_cloth(Projection::Xpbd, 1, 1);
    let mut relaxed = compressed_cloth(Projection::Xpbd, 1, 1);
    let all = raw.health(&check);
    assert_eq!(
        all.strained.len(),
        29 * 30 + 30 * 29,
        "every link starts at half its rest"
    );
    relaxed.relax(50).unwrap();
    raw.step(0.1).unwrap();
    relaxed.step(0.1).unwrap();
    let exploding = raw.health(&check);
    let calm = relaxed.health(&check);
    assert!(exploding.energy_excess.unwrap() > 1.0, "{exploding}");
    assert!(calm.energy_excess.is_none(), "{calm}");
    // Relaxed, what is left strained beyond 1.5 after a frame of 0.1 s is the top row and
    // a few links of the swing (11 measured), against 261 links unrelaxed.
    let top: Vec<usize> = calm
        .strained
        .iter()
        .filter(|s| s.ratio == 0.5)
        .map(|s| s.constraint)
        .collect();
    assert_eq!(top.len(), top_row, "{calm}");
    assert!(calm.strained.len() < top_row + 20, "{calm}");
    assert!(
        exploding.strained.len() > 5 * calm.strained.len(),
        "{exploding}"
    );
    assert!(exploding.fastest.unwrap().1 > 5.0 * calm.fastest.unwrap().1);
}
