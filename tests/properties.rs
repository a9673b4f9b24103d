//! Properties over random input (proptest): random valid scenes never produce a value
//! that is not finite; distance and area projections keep the mass-weighted centroid of
//! the points they move and never increase their own constraint's error; every invalid
//! builder input is refused with a typed error that leaves the world as it was.

use proptest::prelude::*;
use verlet::prelude::*;
use verlet::world::HealthCheck;

fn projection() -> impl Strategy<Value = Projection> {
    prop_oneof![
        Just(Projection::Pbd),
        Just(Projection::Xpbd),
        Just(Projection::Shake)
    ]
}

fn solver() -> impl Strategy<Value = LinkSolver> {
    prop_oneof![
        Just(LinkSolver::Auto),
        Just(LinkSolver::GaussSeidel),
        Just(LinkSolver::Coloured),
        Just(LinkSolver::Mesh)
    ]
}

/// A point of the plane within `r` m of the origin.
fn near(r: f32) -> impl Strategy<Value = Vec2> {
    (-r..r, -r..r).prop_map(|(x, y)| vec2(x, y))
}

/// A body of a random scene, at a random place with random masses and stiffness.
#[derive(Debug, Clone)]
enum Body {
    Rope {
        at: Vec2,
        segments: usize,
        mass: f32,
        end_mass: f32,
        compliance: f32,
    },
    Cloth {
        at: Vec2,
        columns: usize,
        rows: usize,
        shear: bool,
    },
    Blob {
        at: Vec2,
        radius: f32,
        points: usize,
        compliance: f32,
        velocity: Vec2,
    },
    Arm {
        at: Vec2,
        segments: usize,
        target: Vec2,
    },
}

fn body() -> impl Strategy<Value = Body> {
    prop_oneof![
        (
            near(3.0),
            1usize..30,
            1e-3f32..10.0,
            1e-3f32..1e3,
            0.0f32..1e-2
        )
            .prop_map(|(at, segments, mass, end_mass, compliance)| Body::Rope {
                at,
                segments,
                mass,
                end_mass,
                compliance
            }),
        (near(3.0), 2usize..12, 2usize..12, any::<bool>()).prop_map(
            |(at, columns, rows, shear)| {
                Body::Cloth {
                    at,
                    columns,
                    rows,
                    shear,
                }
            }
        ),
        (
            near(3.0),
            0.05f32..1.0,
            3usize..40,
            0.0f32..1e-2,
            near(20.0)
        )
            .prop_map(|(at, radius, points, compliance, velocity)| Body::Blob {
                at,
                radius,
                points,
                compliance,
                velocity
            }),
        (near(3.0), 1usize..8, near(4.0)).prop_map(|(at, segments, target)| Body::Arm {
            at,
            segments,
            target
        }),
    ]
}

fn build(w: &mut World, layers: &Layers, body: &Body) -> Result<(), WorldError> {
    match *body {
        Body::Rope {
            at,
            segments,
            mass,
            end_mass,
            compliance,
        } => {
            let spec = RopeSpec {
                point_mass: mass,
                end_mass: Some(end_mass),
                link: Link::rigid().with_compliance(compliance),
                ..RopeSpec::new(at, at + vec2(1.0, 0.3), segments)
            };
            scene::rope(w, layers.links, &spec).map(|_| ())
        }
        Body::Cloth {
            at,
            columns,
            rows,
            shear,
        } => {
            let spec = ClothSpec {
                shear,
                ..ClothSpec::new(at, columns, rows)
            };
            scene::cloth(w, layers.links, &spec).map(|_| ())
        }
        Body::Blob {
            at,
            radius,
            points,
            compliance,
            velocity,
        } => {
            let spec = BlobSpec {
                point_radius: 0.01,
                velocity,
                link: Link::rigid().with_compliance(compliance),
                ..BlobSpec::new(at, radius, points)
            };
            scene::blob(w, layers.links, layers.areas, &spec).map(|_| ())
        }
        Body::Arm {
            at,
            segments,
            target,
        } => {
            let spec = ArmSpec {
                target,
                ..ArmSpec::new(at, segments, 0.3)
            };
            scene::arm(w, layers.links, layers.chains, &spec).map(|_| ())
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_valid_scenes_never_produce_a_value_that_is_not_finite(
        bodies in prop::collection::vec(body(), 1..5),
        projection in projection(),
        solver in solver(),
        substeps in 1u32..16,
        iterations in 1u32..4,
        rate in prop_oneof![Just(10.0f32), Just(30.0), Just(60.0), Just(240.0)],
        damping in prop_oneof![Just(Damping::NONE), Just(Damping::SEED)],
    ) {
        let mut w = World::new(WorldConfig { substeps, iterations, damping, ..Default::default() }).unwrap();
        let layers = Layers::add(&mut w, projection).unwrap();
        w.edit_stage(layers.links, |d, _| d.set_solver(solver)).unwrap();
        layers.add_ground(&mut w, -4.0, Material::new(0.3).unwrap()).unwrap();
        for b in &bodies {
            build(&mut w, &layers, b).unwrap();
        }
        for _ in 0..60 {
            w.step(1.0 / rate).unwrap();
            let health = w.health(&HealthCheck::default());
            prop_assert!(health.non_finite.is_empty() && health.repaired.is_empty(), "{}", health);
        }
    }
}

/// `n` free points at rest, at random places with random masses, in a weightless world.
fn points() -> impl Strategy<Value = Vec<(Vec2, f32)>> {
    prop::collection::vec((near(2.0), 1e-2f32..1e2), 3..12)
}

fn centroid(w: &World) -> Vec2 {
    let (mut sum, mut mass) = (Vec2::zeros(), 0.0);
    for i in 0..w.points().len() {
        let m = 1.0 / w.points().inverse_mass(i).unwrap();
        sum += w.points().position(i).unwrap() * m;
        mass += m;
    }
    sum / mass
}

/// A weightless world of the free points `pts`, at rest, stepped at 1 substep x 1
/// iteration: nothing moves them but the projections of its stages.
fn weightless(pts: &[(Vec2, f32)]) -> World {
    let mut w = World::new(WorldConfig {
        gravity: Vec2::zeros(),
        substeps: 1,
        iterations: 1,
        ..Default::default()
    })
    .unwrap();
    let points: Vec<Point> = pts
        .iter()
        .map(|&(p, m)| Point::new(p).with_mass(m))
        .collect();
    w.add_points(&points).unwrap();
    w
}

/// The largest distance of a point from the origin, to scale round-off by.
fn extent(w: &World) -> f32 {
    w.points().positions().map(|p| p.norm()).fold(1.0, f32::max)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn distance_projections_keep_the_centroid_and_never_increase_their_error(
        pts in points(),
        pairs in prop::collection::vec((0usize..12, 0usize..12, 0.05f32..3.0), 1..12),
        compliance in prop_oneof![Just(0.0f32), 1e-6f32..1e-2],
        projection in projection(),
        solver in solver(),
    ) {
        let mut w = weightless(&pts);
        let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
        w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
        let n = pts.len();
        let pairs: Vec<_> = pairs.into_iter().filter(|&(a, b, _)| a % n != b % n).collect();
        prop_assume!(!pairs.is_empty());
        for &(a, b, rest) in &pairs {
            let link = Link::rigid().with_rest(rest).with_compliance(compliance);
            w.edit_stage(links, |d, p| d.add(p, a % n, b % n, link)).unwrap();
        }
        let (c0, scale) = (centroid(&w), extent(&w));
        let error = |w: &World| {
            let d = w.stage(links).unwrap();
            (d.length(w.points(), 0).unwrap() - d.rest_length(0).unwrap()).abs()
        };
        let e0 = error(&w);
        w.step(1.0 / 60.0).unwrap();
        let moved = (centroid(&w) - c0).norm();
        prop_assert!(moved <= 1e-5 * scale, "the centroid moved {} m", moved);
        if pairs.len() == 1 {
            prop_assert!(error(&w) <= e0 * (1.0 + 1e-5) + 1e-6 * scale, "{} -> {}", e0, error(&w));
        }
    }

    #[test]
    fn area_projections_keep_the_centroid_and_never_increase_their_error(
        pts in points(),
        target in 0.0f32..4.0,
        compliance in prop_oneof![Just(0.0f32), 1e-6f32..1e-2],
        projection in projection(),
    ) {
        let mut w = weightless(&pts);
        let areas = w.add_stage(AreaConstraints::new(projection)).unwrap();
        let area = Area::incompressible().with_target(target).with_compliance(compliance);
        w.edit_stage(areas, |a, p| a.add(p, 0..pts.len(), area)).unwrap();
        let (c0, scale) = (centroid(&w), extent(&w));
        let error = |w: &World| {
            let a = w.stage(areas).unwrap();
            // A polygon turned inside out is held at its target size, mirrored.
            (a.area(w.points(), 0).unwrap().abs() - target).abs()
        };
        let e0 = error(&w);
        w.step(1.0 / 60.0).unwrap();
        let moved = (centroid(&w) - c0).norm();
        prop_assert!(moved <= 1e-5 * scale, "the centroid moved {} m", moved);
        let e1 = error(&w);
        prop_assert!(e1 <= e0 * (1.0 + 1e-5) + 1e-6 * scale * scale, "{} -> {}", e0, e1);
    }
}

/// A value no builder may take for a length, mass or position component.
fn bad_float() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(-1.0f32),
        Just(0.0f32),
        -1e30f32..-1e-30,
    ]
}

/// A builder call with one invalid field: which builder, which field, what value.
#[derive(Debug, Clone)]
enum Bad {
    RopeMass(f32),
    RopeStart(f32),
    RopeSegments,
    RopeCompliance(f32),
    ClothSpacing(f32),
    ClothMass(f32),
    ClothColumns(usize),
    BlobRadius(f32),
    BlobPoints(usize),
    BlobVelocity(f32),
    BlobTarget(f32),
    ArmSegment(f32),
    ArmTarget(f32),
    BlockSpacing(f32),
    BlockRadius(f32),
    TooMany(usize),
}

fn bad() -> impl Strategy<Value = Bad> {
    prop_oneof![
        bad_float().prop_map(Bad::RopeMass),
        bad_float()
            .prop_filter("finite starts are valid", |v| !v.is_finite())
            .prop_map(Bad::RopeStart),
        Just(Bad::RopeSegments),
        bad_float()
            .prop_filter("zero compliance is rigid", |&v| v != 0.0)
            .prop_map(Bad::RopeCompliance),
        bad_float().prop_map(Bad::ClothSpacing),
        bad_float().prop_map(Bad::ClothMass),
        (0usize..2).prop_map(Bad::ClothColumns),
        bad_float().prop_map(Bad::BlobRadius),
        (0usize..3).prop_map(Bad::BlobPoints),
        bad_float()
            .prop_filter("finite velocities are valid", |v| !v.is_finite())
            .prop_map(Bad::BlobVelocity),
        bad_float()
            .prop_filter("a zero target is valid", |&v| v != 0.0)
            .prop_map(Bad::BlobTarget),
        bad_float().prop_map(Bad::ArmSegment),
        bad_float()
            .prop_filter("finite targets are valid", |v| !v.is_finite())
            .prop_map(Bad::ArmTarget),
        bad_float().prop_map(Bad::BlockSpacing),
        bad_float()
            .prop_filter("a zero radius is valid", |&v| v != 0.0)
            .prop_map(Bad::BlockRadius),
        (1usize << 24..usize::MAX).prop_map(Bad::TooMany),
    ]
}

fn build_bad(w: &mut World, l: &Layers, bad: &Bad) -> Result<(), WorldError> {
    let o = vec2(0.0, 0.0);
    let rope = RopeSpec::new(o, vec2(1.0, 0.0), 5);
    let cloth = ClothSpec::new(o, 4, 4);
    let blob = BlobSpec::new(o, 0.5, 8);
    let arm = ArmSpec::new(o, 3, 0.3);
    let block = BlockSpec::new(o, 3, 3);
    match *bad {
        Bad::RopeMass(v) => scene::rope(
            w,
            l.links,
            &RopeSpec {
                point_mass: v,
                ..rope
            },
        )
        .map(drop),
        Bad::RopeStart(v) => scene::rope(
            w,
            l.links,
            &RopeSpec {
                start: vec2(v, 0.0),
                ..rope
            },
        )
        .map(drop),
        Bad::RopeSegments => scene::rope(
            w,
            l.links,
            &RopeSpec {
                segments: 0,
                ..rope
            },
        )
        .map(drop),
        Bad::RopeCompliance(v) => {
            let link = Link::rigid().with_compliance(v);
            scene::rope(w, l.links, &RopeSpec { link, ..rope }).map(drop)
        }
        Bad::ClothSpacing(v) => scene::cloth(
            w,
            l.links,
            &ClothSpec {
                spacing: v,
                ..cloth
            },
        )
        .map(drop),
        Bad::ClothMass(v) => scene::cloth(
            w,
            l.links,
            &ClothSpec {
                point_mass: v,
                ..cloth
            },
        )
        .map(drop),
        Bad::ClothColumns(n) => scene::cloth(
            w,
            l.links,
            &ClothSpec {
                columns: n,
                ..cloth
            },
        )
        .map(drop),
        Bad::BlobRadius(v) => {
            scene::blob(w, l.links, l.areas, &BlobSpec { radius: v, ..blob }).map(drop)
        }
        Bad::BlobPoints(n) => {
            scene::blob(w, l.links, l.areas, &BlobSpec { points: n, ..blob }).map(drop)
        }
        Bad::BlobVelocity(v) => scene::blob(
            w,
            l.links,
            l.areas,
            &BlobSpec {
                velocity: vec2(0.0, v),
                ..blob
            },
        )
        .map(drop),
        Bad::BlobTarget(v) => {
            let area = Area::incompressible().with_target(v);
            scene::blob(w, l.links, l.areas, &BlobSpec { area, ..blob }).map(drop)
        }
        Bad::ArmSegment(v) => scene::arm(
            w,
            l.links,
            l.chains,
            &ArmSpec {
                segment_length: v,
                ..arm
            },
        )
        .map(drop),
        Bad::ArmTarget(v) => scene::arm(
            w,
            l.links,
            l.chains,
            &ArmSpec {
                target: vec2(v, 1.0),
                ..arm
            },
        )
        .map(drop),
        Bad::BlockSpacing(v) => scene::block(
            w,
            l.links,
            &BlockSpec {
                spacing: v,
                ..block
            },
        )
        .map(drop),
        Bad::BlockRadius(v) => scene::block(
            w,
            l.links,
            &BlockSpec {
                point_radius: v,
                ..block
            },
        )
        .map(drop),
        Bad::TooMany(n) => scene::cloth(w, l.links, &ClothSpec { rows: n, ..cloth }).map(drop),
    }
}

/// Everything a builder could have added to: the counts of points and of every stage.
fn counts(w: &World, l: &Layers) -> [usize; 4] {
    [
        w.points().len(),
        w.stage(l.links).unwrap().len(),
        w.stage(l.areas).unwrap().len(),
        w.stage(l.chains).unwrap().len(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn every_invalid_builder_input_is_refused_and_changes_nothing(bad in bad(), before in body()) {
        let mut w = World::new(WorldConfig::default()).unwrap();
        let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
        build(&mut w, &l, &before).unwrap();
        w.step(1.0 / 60.0).unwrap();
        let (was, state): (_, Vec<Vec2>) = (counts(&w, &l), w.points().positions().collect());
        let e = build_bad(&mut w, &l, &bad);
        prop_assert!(e.is_err(), "{:?} was accepted", bad);
        prop_assert_eq!(counts(&w, &l), was);
        prop_assert_eq!(w.points().positions().collect::<Vec<_>>(), state);
        w.step(1.0 / 60.0).unwrap();
    }
}
