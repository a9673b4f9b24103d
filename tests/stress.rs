//! Abuse: requests too large to meet, violated starts, extreme settings and scales. Each
//! case either fails cleanly, with a typed error that leaves the world as it was, or steps
//! on with every value finite and the energy bounded.
//!
//! Long soaks (10^5 steps of every example scene) are `#[ignore]`d; run them with
//! `cargo test --release --test tests stress -- --ignored`.

use verlet::CoreError;
use verlet::collide::parry::na::DVector;
use verlet::collide::parry::shape::SharedShape;
use verlet::math::Isometry2;
use verlet::prelude::*;
use verlet::reference::max_strain;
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

    // 10^10 points: more than a u32 index names, let alone the default limit. Before
    // there was a limit this ended the process: an abort ("memory allocation of
    // 11468800000 bytes failed"), or the kernel's out-of-memory kill.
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

// ----- the scenes of the examples, at every frame rate ---------------------------------

/// What moves a scene's targets for frame `f` (IK scenes).
type Drive = Box<dyn FnMut(&mut World, u32)>;

/// A scene under stress, and how to drive it each frame.
struct Scene {
    name: &'static str,
    world: World,
    /// `None` leaves the scene to the physics.
    drive: Option<Drive>,
}

/// The worst of what a run saw.
#[derive(Debug, Default, Clone, Copy)]
struct Worst {
    /// The fastest point, m/s.
    speed: f32,
    /// The worst link length error at a frame's end, in m (the distance stage's error).
    stretch: f32,
    /// The most the energy rose above its start (J), in scenes without drives.
    energy_gain: f64,
    /// The deepest penetration a contact stage reported (m).
    penetration: f32,
}

/// The circling target of the demo's arm, about `root`.
fn circling(chains: StageHandle<IkChains>, chain: usize, root: Vec2, dt: f32) -> Drive {
    Box::new(move |w, f| {
        let t = f as f32 * dt;
        let target = root + vec2((1.5 * t).cos(), (1.5 * t).sin().abs()) * 0.9;
        w.edit_stage(chains, |c, _| c.set_target(chain, target))
            .unwrap();
    })
}

/// The scenes of `examples/` (rope, blob, curtain, demo, reach, creature, terrain), built
/// from the same builders at the same sizes, to be stepped at frames of `dt`.
fn example_scenes(dt: f32) -> Vec<Scene> {
    let world = |damping| {
        let mut w = World::new(WorldConfig {
            damping,
            ..Default::default()
        })
        .unwrap();
        w.set_profiling(true);
        let layers = Layers::add(&mut w, Projection::Xpbd).unwrap();
        layers
            .add_ground(&mut w, 0.0, Material::new(0.2).unwrap())
            .unwrap();
        (w, layers)
    };
    let mut scenes = Vec::new();

    let (mut w, l) = world(Damping::NONE);
    let rope = RopeSpec {
        end_mass: Some(1.0),
        ..RopeSpec::new(vec2(0.0, 3.0), vec2(2.0, 3.0), 40)
    };
    scene::rope(&mut w, l.links, &rope).unwrap();
    scenes.push(Scene {
        name: "rope",
        world: w,
        drive: None,
    });

    let (mut w, l) = world(Damping::NONE);
    let blob = BlobSpec {
        point_radius: 0.02,
        ..BlobSpec::new(vec2(0.0, 1.5), 0.5, 32)
    };
    scene::blob(&mut w, l.links, l.areas, &blob).unwrap();
    scenes.push(Scene {
        name: "blob",
        world: w,
        drive: None,
    });

    let (mut w, l) = world(Damping::NONE);
    let curtain = ClothSpec {
        shear: true,
        ..ClothSpec::new(vec2(-1.0, 3.0), 32, 32)
    };
    scene::cloth(&mut w, l.links, &curtain).unwrap();
    scenes.push(Scene {
        name: "curtain",
        world: w,
        drive: None,
    });

    let (mut w, l) = world(Damping::SEED);
    let rope = RopeSpec {
        radius: 0.02,
        ..RopeSpec::new(vec2(-2.0, 2.5), vec2(-0.4, 2.5), 24)
    };
    scene::rope(&mut w, l.links, &rope).unwrap();
    for (c, r, n) in [(vec2(0.3, 1.5), 0.3, 28), (vec2(1.0, 2.6), 0.25, 24)] {
        let blob = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(c, r, n)
        };
        scene::blob(&mut w, l.links, l.areas, &blob).unwrap();
    }
    let root = vec2(2.5, 0.8);
    let arm = scene::arm(&mut w, l.links, l.chains, &ArmSpec::new(root, 6, 0.2)).unwrap();
    let drive = circling(l.chains, arm.chain, root, dt);
    scenes.push(Scene {
        name: "demo",
        world: w,
        drive: Some(drive),
    });

    let (mut w, l) = world(Damping::NONE);
    let root = vec2(0.0, 1.0);
    let arm = scene::arm(&mut w, l.links, l.chains, &ArmSpec::new(root, 8, 0.25)).unwrap();
    let drive = circling(l.chains, arm.chain, root, dt);
    scenes.push(Scene {
        name: "reach",
        world: w,
        drive: Some(drive),
    });

    // A creature: a blob with two arms growing from its skin, turning with it.
    let (mut w, l) = world(Damping::SEED);
    let body = BlobSpec {
        point_radius: 0.02,
        ..BlobSpec::new(vec2(0.0, 0.8), 0.4, 24)
    };
    let body = scene::blob(&mut w, l.links, l.areas, &body).unwrap();
    let mut arms = Vec::new();
    for (root, frame) in [
        (body.points.start + 3, body.points.start),
        (body.points.start + 9, body.points.start + 12),
    ] {
        let (r, f) = (
            w.points().position(root).unwrap(),
            w.points().position(frame).unwrap(),
        );
        let out = (r - f).normalize();
        let pts: Vec<Point> = (1..=4)
            .map(|k| Point::new(r + out * (0.15 * k as f32)).with_mass(0.02))
            .collect();
        let limb = w.add_points(&pts).unwrap();
        let chain: Vec<usize> = std::iter::once(root).chain(limb).collect();
        let pairs: Vec<_> = chain
            .windows(2)
            .map(|p| (p[0], p[1], Link::rigid()))
            .collect();
        w.edit_stage(l.links, |d, p| d.add_all(p, pairs)).unwrap();
        let spec = ChainSpec {
            root_frame: RootFrame::Point(frame),
            ..ChainSpec::new(r + out * 0.6)
        };
        arms.push(
            w.edit_stage(l.chains, |c, p| c.add_chain(p, chain, &spec))
                .unwrap(),
        );
    }
    let chains = l.chains;
    let drive: Drive = Box::new(move |w, f| {
        let t = f as f32 * dt;
        for (k, &arm) in arms.iter().enumerate() {
            let side = if k == 0 { 1.0 } else { -1.0 };
            let target = vec2(side * (0.8 + 0.3 * t.sin()), 0.9 + 0.4 * (1.3 * t).cos());
            w.edit_stage(chains, |c, _| c.set_target(arm, target))
                .unwrap();
        }
    });
    scenes.push(Scene {
        name: "creature",
        world: w,
        drive: Some(drive),
    });

    // Terrain: blobs and a block on a heightfield, a ball and a slope.
    let (mut w, l) = world(Damping::SEED);
    let heights = (0..=40).map(|k| 0.5 * (k as f32 * 0.4).sin());
    let mut level = Colliders::new();
    level.add(
        Collider::new(
            SharedShape::heightfield(DVector::from_iterator(41, heights), vec2(20.0, 1.0)),
            Isometry2::translation(0.0, 0.5),
        )
        .unwrap(),
    );
    level.add(Collider::new(SharedShape::ball(0.5), Isometry2::translation(-3.0, 1.5)).unwrap());
    w.add_stage(level).unwrap();
    for k in 0..3 {
        let blob = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(vec2(-4.0 + 2.5 * k as f32, 3.0), 0.35, 24)
        };
        scene::blob(&mut w, l.links, l.areas, &blob).unwrap();
    }
    let block = BlockSpec {
        point_radius: 0.02,
        ..BlockSpec::new(vec2(4.0, 2.5), 4, 3)
    };
    scene::block(&mut w, l.links, &block).unwrap();
    scenes.push(Scene {
        name: "terrain",
        world: w,
        drive: None,
    });
    scenes
}

/// Steps `scene` for `frames` frames of `dt` and returns the worst it saw, asserting on
/// the way that nothing is ever non-finite or held, and that a scene without drives never
/// gains more energy than lifting its mass by 1 mm.
fn soak(scene: &mut Scene, frames: u32, dt: f32) -> Worst {
    let w = &mut scene.world;
    let start = w.energy().total();
    let mass = w.points().total_mass();
    let allowance = mass * 9.81 * 1e-3;
    let mut worst = Worst::default();
    for f in 0..frames {
        if let Some(drive) = &mut scene.drive {
            drive(w, f);
        }
        w.step(dt).unwrap();
        let health = w.health(&HealthCheck::default());
        let case = format!("{} at dt {dt} frame {f}", scene.name);
        assert!(
            health.non_finite.is_empty() && health.repaired.is_empty(),
            "{case}: {health}"
        );
        worst.speed = worst.speed.max(health.fastest.map_or(0.0, |(_, v)| v));
        for s in w
            .stats()
            .stages
            .iter()
            .filter(|s| s.phase == Phase::Contact)
        {
            worst.penetration = worst.penetration.max(s.max_error.unwrap_or(0.0));
        }
        if let Some(links) = w.stats().stage("distance") {
            worst.stretch = worst.stretch.max(links.max_error.unwrap_or(0.0));
        }
        if scene.drive.is_none() {
            let gain = w.energy().total() - start;
            worst.energy_gain = worst.energy_gain.max(gain);
            assert!(
                gain <= allowance,
                "{case}: energy up {gain} J (allowed {allowance})"
            );
        }
    }
    worst
}

/// Runs every example scene at frames of `dt`, prints the worst of each, and asserts the
/// bounds every scene must keep: `passive` m/s for a scene left to the physics, `driven`
/// for one whose targets move.
fn soak_all(frames: u32, dt: f32, passive: f32, driven: f32) {
    for mut scene in example_scenes(dt) {
        let bound = if scene.drive.is_some() {
            driven
        } else {
            passive
        };
        let worst = soak(&mut scene, frames, dt);
        eprintln!("{:>9} dt {dt:<6} {frames} frames: {worst:?}", scene.name);
        assert!(worst.speed < bound, "{}: {worst:?}", scene.name);
    }
}

#[test]
fn every_example_scene_at_60_hz_and_at_frames_of_a_tenth_of_a_second_stays_sane() {
    // Measured: at most 9.1 m/s at 60 Hz (the weighted rope's tip, whipping through the
    // bottom of its swing) and 7.9 at 10 Hz; energy that grew would show far beyond.
    soak_all(600, 1.0 / 60.0, 12.0, 12.0);
    soak_all(200, 0.1, 12.0, 12.0);
}

#[test]
#[ignore = "a soak of 10^5 steps of every example scene: cargo test --release --test tests stress -- --ignored"]
fn every_example_scene_soaks_for_100_000_steps() {
    // Over 10^5 frames at 10 Hz the 8-segment arm chasing a target 0.9 m from its root,
    // folded back on itself, whips when CCD flips the fold: 81 m/s at worst (frame 22,969),
    // never growing. That is the IK's nature at a tenth of a second a frame, not energy
    // gained by the solver.
    soak_all(100_000, 1.0 / 60.0, 12.0, 12.0);
    soak_all(100_000, 0.1, 12.0, 100.0);
}

// ----- extremes of settings, masses, geometry and scale --------------------------------

#[test]
fn rigid_constraints_at_a_thousand_iterations_hold_without_gaining_energy() {
    for solver in [
        LinkSolver::GaussSeidel,
        LinkSolver::Mesh,
        LinkSolver::Coloured,
    ] {
        let (mut w, links) = linked(WorldConfig {
            substeps: 4,
            iterations: 1024,
            ..Default::default()
        });
        w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
        let spec = ClothSpec {
            shear: true,
            ..ClothSpec::new(vec2(0.0, 0.0), 12, 12)
        };
        let cloth = scene::cloth(&mut w, links, &spec).unwrap();
        // Swung sideways from the start, so the links carry load and change direction.
        for i in cloth.points.clone() {
            w.set_velocity(i, vec2(1.0, 0.0)).unwrap();
        }
        let start = w.energy().total();
        for _ in 0..60 {
            w.step(1.0 / 60.0).unwrap();
            assert!(
                w.energy().total() <= start + 1e-4,
                "{solver:?}: energy rose"
            );
        }
        let strain = max_strain(&w, links);
        assert!(strain < 1e-4, "{solver:?}: strain {strain}");
    }
}

#[test]
fn chains_holding_a_thousand_and_a_hundred_thousand_times_their_mass_stay_finite() {
    for ratio in [1e3f32, 1e5] {
        for solver in [LinkSolver::Auto, LinkSolver::GaussSeidel, LinkSolver::Mesh] {
            let (mut w, links) = linked(WorldConfig::default());
            w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
            let spec = RopeSpec {
                end_mass: Some(0.1 * ratio),
                ..RopeSpec::new(vec2(0.0, 0.0), vec2(2.0, 0.0), 20)
            };
            scene::rope(&mut w, links, &spec).unwrap();
            for _ in 0..300 {
                w.step(1.0 / 60.0).unwrap();
            }
            let health = w.health(&HealthCheck {
                strain: 100.0,
                ..HealthCheck::default()
            });
            let case = format!("1:{ratio} on {solver:?}");
            assert!(health.is_healthy(), "{case}: {health}");
            let strain = max_strain(&w, links);
            // The exact solver holds any ratio; the iterative ones stretch, boundedly.
            if solver == LinkSolver::Auto {
                assert!(strain < 1e-3, "{case}: strain {strain}");
            }
            eprintln!("{case}: strain {strain:.3e}");
        }
    }
}

#[test]
fn a_world_with_every_point_pinned_stays_exactly_where_it_is() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let layers = Layers::add(&mut w, Projection::Xpbd).unwrap();
    layers.add_ground(&mut w, 0.5, Material::default()).unwrap();
    let cloth = scene::cloth(&mut w, layers.links, &ClothSpec::new(vec2(0.0, 2.0), 6, 6)).unwrap();
    let blob = scene::blob(
        &mut w,
        layers.links,
        layers.areas,
        &BlobSpec::new(vec2(3.0, 0.0), 0.5, 12),
    )
    .unwrap();
    let arm = scene::arm(
        &mut w,
        layers.links,
        layers.chains,
        &ArmSpec {
            target: vec2(-1.0, 1.0),
            ..ArmSpec::new(vec2(-2.0, 0.0), 3, 0.4)
        },
    )
    .unwrap();
    let every = cloth.points.start..arm.points.end;
    assert_eq!(every.len(), w.points().len());
    // A blob pinned below the ground, and links and area a little off: nothing can move.
    for i in every.clone() {
        w.set_mass(i, Mass::Pinned).unwrap();
    }
    w.edit_stage(layers.links, |d, _| {
        d.set_rest_length(blob.links.start, 1.0)
    })
    .unwrap();
    let before: Vec<Vec2> = w.points().positions().collect();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert_eq!(w.points().positions().collect::<Vec<_>>(), before);
    assert!(
        every
            .clone()
            .all(|i| w.points().velocity(i) == Some(vec2(0.0, 0.0)))
    );
    assert!(
        w.health(&HealthCheck {
            strain: 1e6,
            ..HealthCheck::default()
        })
        .is_healthy()
    );
}

#[test]
fn points_spawned_inside_colliders_come_out_without_being_flung() {
    // A grid of points spawned inside a ball and below the ground, at rest.
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.set_profiling(true);
    let planes = w.add_stage(Planes::new()).unwrap();
    w.edit_stage(planes, |p, _| {
        Ok::<_, WorldError>(p.add(Plane::ground(0.0)?, Material::default()))
    })
    .unwrap();
    let mut level = Colliders::new();
    level.add(Collider::new(SharedShape::ball(0.5), Isometry2::translation(2.0, 1.0)).unwrap());
    let colliders = w.add_stage(level).unwrap();
    let inside_ball = (0..25).map(|k| vec2(1.8 + 0.1 * (k % 5) as f32, 0.8 + 0.1 * (k / 5) as f32));
    let under_ground = (0..25).map(|k| vec2(-1.0 + 0.1 * k as f32, -0.3 + 0.01 * k as f32));
    let pts: Vec<Point> = inside_ball
        .chain(under_ground)
        .map(|p| Point::new(p).with_radius(0.02))
        .collect();
    w.add_points(&pts).unwrap();
    let mut fastest = 0.0f32;
    for _ in 0..60 {
        w.step(1.0 / 60.0).unwrap();
        fastest = fastest.max(w.health(&HealthCheck::default()).fastest.unwrap().1);
    }
    let stats = w.stats();
    let deepest = [planes.index(), colliders.index()]
        .iter()
        .map(|&k| stats.stages[k].max_error.unwrap())
        .fold(0.0f32, f32::max);
    assert!(deepest < 1e-4, "still {deepest} m inside after 1 s");
    // Pushed out up to 0.3 m in a substep of 1/480 s, which as velocity was 202 m/s; now
    // a point that began a substep inside keeps only the bounce of the speed it arrived
    // with, so none moves faster than a fall from the top of the ball to the ground.
    let fall = (2.0f32 * 9.81 * 1.5).sqrt();
    assert!(
        fastest < fall,
        "flung out at {fastest} m/s (a fall is {fall})"
    );
    eprintln!("spawned inside: fastest {fastest} m/s, deepest after 1 s {deepest} m");
}

#[test]
fn scenes_at_ten_kilometres_and_at_a_millimetre_keep_their_shape() {
    // The same scene scaled by 10^4 and 10^-3, stepped in frames of the same fraction of
    // its own time scale (time goes as the square root of length under the same gravity,
    // and the skin's compliance, in m/N, as length): in exact arithmetic every run is the
    // scene at 1 m, so what differs is f32 rounding at each scale. The millimetre scene is
    // also stepped at plain 60 Hz, where each substep's fall (g h^2 = 43 um) is a third of
    // a link: coarse for it, but it must stay finite and bounded.
    for (scale, frame_rate) in [
        (1e4f32, None),
        (1.0, None),
        (1e-3, None),
        (1e-3, Some(60.0)),
    ] {
        let case = format!("scale {scale} at {frame_rate:?} Hz");
        let mut w = World::new(WorldConfig::default()).unwrap();
        let layers = Layers::add(&mut w, Projection::Xpbd).unwrap();
        layers.add_ground(&mut w, 0.0, Material::default()).unwrap();
        let rope = RopeSpec::new(vec2(0.0, 3.0) * scale, vec2(2.0, 3.0) * scale, 20);
        scene::rope(&mut w, layers.links, &rope).unwrap();
        let blob = BlobSpec {
            link: Link::rigid().with_compliance(1e-4 * scale),
            ..BlobSpec::new(vec2(4.0, 1.0) * scale, 0.5 * scale, 24)
        };
        let blob = scene::blob(&mut w, layers.links, layers.areas, &blob).unwrap();
        let cloth = ClothSpec {
            spacing: 0.05 * scale,
            ..ClothSpec::new(vec2(-3.0, 3.0) * scale, 10, 10)
        };
        scene::cloth(&mut w, layers.links, &cloth).unwrap();
        let start = w.energy().total();
        let dt = frame_rate.map_or(scale.sqrt() / 60.0, |hz| 1.0 / hz);
        // Four seconds of the scene at 1 m: long enough to land and settle.
        let frames = (4.0 * scale.sqrt() / dt) as u32;
        for _ in 0..frames {
            w.step(dt).unwrap();
        }
        let gain = w.energy().total() - start;
        assert!(gain <= 0.0, "{case}: energy up {gain} J");
        let strain = if frame_rate.is_some() { 3.0 } else { 1.05 };
        let health = w.health(&HealthCheck {
            strain,
            ..HealthCheck::default()
        });
        assert!(health.is_healthy(), "{case}: {health}");
        if frame_rate.is_some() {
            continue;
        }
        let areas = w.stage(layers.areas).unwrap();
        let area =
            areas.area(w.points(), blob.area).unwrap() / areas.target_area(blob.area).unwrap();
        assert!(
            (area - 1.0).abs() < 1e-3,
            "{case}: the blob's area is {area} of its target"
        );
        let lowest = w
            .points()
            .positions()
            .map(|p| p.y)
            .fold(f32::INFINITY, f32::min);
        assert!(
            lowest > -1e-3 * scale,
            "{case}: a point {lowest} m under the ground"
        );
    }
}

#[test]
fn collapsed_inverted_and_self_intersecting_polygons_recover_their_area() {
    // Weightless and damped, each starting polygon is pulled to its target size: a ring
    // of 16 collapsed onto a segment, the same ring listed clockwise (inside out), a
    // bow-tie whose shoelace area is 0, and a ring whose points are listed in a scrambled
    // order (a star that crosses itself).
    let ring = |k: usize| {
        let a = std::f32::consts::TAU * k as f32 / 16.0;
        vec2(a.cos(), a.sin())
    };
    let shapes: [(&str, Vec<Vec2>); 4] = [
        (
            "collapsed",
            (0..16).map(|k| vec2(ring(k).x, 1e-3 * ring(k).y)).collect(),
        ),
        ("inverted", (0..16).rev().map(ring).collect()),
        (
            "bow-tie",
            vec![
                vec2(0.0, 0.0),
                vec2(1.0, 1.0),
                vec2(1.0, 0.0),
                vec2(0.0, 1.0),
            ],
        ),
        ("star", (0..16).map(|k| ring((k * 5) % 16)).collect()),
    ];
    for (name, corners) in shapes {
        let mut w = World::new(WorldConfig {
            gravity: Vec2::zeros(),
            damping: Damping::from_rate(5.0).unwrap(),
            ..Default::default()
        })
        .unwrap();
        let pts: Vec<Point> = corners.iter().map(|&c| Point::new(c)).collect();
        let poly = w.add_points(&pts).unwrap();
        let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
        let target = 2.0;
        w.edit_stage(areas, |a, p| {
            a.add(p, poly, Area::incompressible().with_target(target))
        })
        .unwrap();
        for _ in 0..300 {
            w.step(1.0 / 60.0).unwrap();
        }
        let health = w.health(&HealthCheck::default());
        assert!(
            health.non_finite.is_empty() && health.repaired.is_empty(),
            "{name}: {health}"
        );
        let area = w.stage(areas).unwrap().area(w.points(), 0).unwrap().abs();
        eprintln!("{name}: area {area} of {target}");
        assert!(
            (area / target - 1.0).abs() < 1e-3,
            "{name}: area {area} of {target}"
        );
    }
}
