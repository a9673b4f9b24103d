//! Collisions: restitution against the analytic rebound height, Coulomb friction on an
//! incline, resting on every parry shape kind, no tunnelling at 20 m/s, kinematic
//! platforms, contact queries, rejected input and degenerate geometry.

use verlet::collide::parry::na::DVector;
use verlet::collide::parry::shape::SharedShape;
use verlet::collide::{CollideError, Collider, Colliders, Contact};
use verlet::math::{Isometry2, Point2};
use verlet::prelude::*;

const G: f32 = 9.81;
const DT: f32 = 1.0 / 60.0;

fn world(substeps: u32) -> World {
    World::new(WorldConfig {
        substeps,
        ..Default::default()
    })
    .unwrap()
}

fn pos(w: &World, i: usize) -> Vec2 {
    w.points().position(i).unwrap()
}

fn vel(w: &World, i: usize) -> Vec2 {
    w.points().velocity(i).unwrap()
}

fn centroid(w: &World, points: std::ops::Range<usize>) -> Vec2 {
    w.points().centroid(points).unwrap()
}

fn ground_box() -> Collider {
    Collider::new(
        SharedShape::cuboid(20.0, 0.5),
        Isometry2::translation(0.0, -0.5),
    )
    .unwrap()
}

/// Drops a ball of radius 0.1 m from 1 m (its bottom) onto the ground `add_ground` builds
/// with `material`, and returns the height its bottom reaches after the first bounce.
fn rebound(material: Material, add_ground: impl FnOnce(&mut World, Material)) -> f32 {
    let mut w = world(8);
    add_ground(&mut w, material);
    let ball = w
        .add_point(Point::new(vec2(0.0, 1.1)).with_radius(0.1))
        .unwrap();
    let mut bounced = false;
    let mut peak = f32::MIN;
    for _ in 0..240 {
        w.step(DT).unwrap();
        let (y, vy) = (pos(&w, ball).y, vel(&w, ball).y);
        if vy > 0.0 {
            bounced = true;
        }
        if bounced {
            peak = peak.max(y - 0.1);
            if vy < 0.0 {
                break;
            }
        }
    }
    assert!(bounced, "the ball never bounced");
    peak
}

#[test]
fn a_ball_rebounds_to_restitution_squared_of_its_drop_height() {
    // Tolerance 1 % of the 1 m drop: the bounce happens at the end of the substep in which
    // the ball arrives, so the arrival speed is off by up to g h (h = 1/480 s), 0.5 % of
    // the 4.4 m/s impact, and the rebound height by twice that.
    let plane = |w: &mut World, m: Material| {
        let mut p = Planes::new();
        p.add(Plane::ground(0.0).unwrap(), m);
        w.add_stage(p).unwrap();
    };
    let cuboid = |w: &mut World, m: Material| {
        let mut c = Colliders::new();
        c.add(ground_box().with_material(m));
        w.add_stage(c).unwrap();
    };
    for e in [0.3f32, 0.6, 0.9] {
        let m = Material::new(e).unwrap();
        for (what, h) in [("plane", rebound(m, plane)), ("cuboid", rebound(m, cuboid))] {
            assert!(
                (h - e * e).abs() < 0.01,
                "{what}, e = {e}: rebound {h} m, expected {} m",
                e * e
            );
        }
    }
    // The seed's behaviour (restitution 0) does not bounce at all.
    let h = rebound(Material::default(), plane);
    assert!(h < 1e-3, "restitution 0 rebounded to {h} m");
}

/// A 4 x 2 block resting on an incline of `theta` (rad) through the origin, made of a
/// plane or of a turned cuboid, for `seconds` at 8 substeps of 2 iterations; returns how far
/// its centre moved down the slope (m).
fn slide(theta: f32, material: Material, cuboid: bool, seconds: f32) -> f32 {
    slide_at(theta, material, cuboid, seconds, 8, 2)
}

/// [`slide`] at `substeps` x `iterations`.
fn slide_at(
    theta: f32,
    material: Material,
    cuboid: bool,
    seconds: f32,
    substeps: u32,
    iterations: u32,
) -> f32 {
    let mut w = World::new(WorldConfig {
        substeps,
        iterations,
        ..Default::default()
    })
    .unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let normal = vec2(-theta.sin(), theta.cos());
    let down = -vec2(theta.cos(), theta.sin());
    if cuboid {
        let mut c = Colliders::new();
        let pose = Isometry2::new(-normal * 0.5, theta);
        c.add(
            Collider::new(SharedShape::cuboid(20.0, 0.5), pose)
                .unwrap()
                .with_material(material),
        );
        w.add_stage(c).unwrap();
    } else {
        let mut p = Planes::new();
        p.add(Plane::new(normal, vec2(0.0, 0.0)).unwrap(), material);
        w.add_stage(p).unwrap();
    }
    let r = 0.01;
    let spec = BlockSpec {
        angle: theta,
        point_radius: r,
        ..BlockSpec::new(normal * r, 4, 2)
    };
    let block = scene::block(&mut w, links, &spec).unwrap();
    let start = centroid(&w, block.points.clone());
    let steps = (seconds / DT).round() as usize;
    for _ in 0..steps {
        w.step(DT).unwrap();
    }
    (centroid(&w, block.points.clone()) - start).dot(&down)
}

#[test]
fn a_block_on_an_incline_stays_put_while_static_friction_holds() {
    // tan(0.35) = 0.365 < mu_s = 0.4: the block must not creep more than 0.1 mm in 2 s
    // (sliding at the kinetic rate would take it 1.4 m).
    let theta = 0.35f32;
    let grip = Material::default().with_friction(0.4, 0.3).unwrap();
    for cuboid in [false, true] {
        let s = slide(theta, grip, cuboid, 2.0);
        assert!(s.abs() < 1e-4, "cuboid {cuboid}: crept {s} m");
    }
}

/// The same block holds at every setting, and creeps less with more work: a corner that
/// exceeds its cone for a moment, before the links have spread the load, slips a little at
/// `mu_s N` and keeps static friction (`SLIP_LENGTH`). (Switched to kinetic friction the
/// substep after it broke away, the block held only at two iterations a substep and slid
/// off at one, three and four, at any number of substeps.)
#[test]
fn a_block_on_an_incline_holds_at_every_substep_and_iteration_count() {
    let theta = 0.35f32;
    let grip = Material::default().with_friction(0.4, 0.3).unwrap();
    for cuboid in [false, true] {
        let mut worst = (0.0f32, String::new());
        for substeps in [2, 4, 8, 16, 32] {
            let mut before = f32::INFINITY;
            for iterations in 1..=4 {
                let s = slide_at(theta, grip, cuboid, 2.0, substeps, iterations).abs();
                assert!(
                    s < 1e-3,
                    "cuboid {cuboid} at {substeps} x {iterations}: crept {s} m"
                );
                assert!(
                    s <= before * 1.05 + 1e-6,
                    "cuboid {cuboid} at {substeps} x {iterations}: crept {s} m, {before} m at one iteration fewer"
                );
                before = s;
                if s > worst.0 {
                    worst = (s, format!("{substeps} x {iterations}"));
                }
            }
        }
        println!(
            "cuboid {cuboid}: crept at most {:.3} mm ({})",
            worst.0 * 1e3,
            worst.1
        );
    }
}

#[test]
fn a_block_on_an_incline_slides_at_the_coulomb_acceleration() {
    // s = a t^2 / 2 with a = g (sin(theta) - mu_k cos(theta)), within 2 % of a.
    let theta = 0.35f32;
    let t = 1.5;
    for (mu_s, mu_k) in [(0.3f32, 0.2f32), (0.0, 0.0)] {
        let m = Material::default().with_friction(mu_s, mu_k).unwrap();
        let a = G * (theta.sin() - mu_k * theta.cos());
        for cuboid in [false, true] {
            let s = slide(theta, m, cuboid, t);
            let measured = 2.0 * s / (t * t);
            assert!(
                (measured / a - 1.0).abs() < 0.02,
                "mu_k {mu_k}, cuboid {cuboid}: a = {measured} m/s^2, expected {a}"
            );
        }
    }
}

/// One shape of each kind, each with its top at y = 0 around x = 0.
fn every_shape_kind() -> Vec<(&'static str, SharedShape, Isometry2)> {
    let p = Point2::new;
    let at = Isometry2::translation;
    vec![
        // A blob is a wheel: on a ball it balances only while the symmetry lasts, so the
        // ball is large enough that rounding takes longer than the test to tip it.
        ("ball", SharedShape::ball(20.0), at(0.0, -20.0)),
        ("cuboid", SharedShape::cuboid(2.0, 0.5), at(0.0, -0.5)),
        ("capsule", SharedShape::capsule_x(1.5, 0.5), at(0.0, -0.5)),
        (
            "segment",
            SharedShape::segment(p(-2.0, 0.0), p(2.0, 0.0)),
            at(0.0, 0.0),
        ),
        (
            "triangle",
            SharedShape::triangle(p(-2.0, 0.0), p(0.0, -2.0), p(2.0, 0.0)),
            at(0.0, 0.0),
        ),
        (
            "convex polygon",
            SharedShape::convex_hull(&[
                p(-2.0, 0.0),
                p(2.0, 0.0),
                p(2.5, -1.0),
                p(1.0, -2.0),
                p(-1.0, -2.0),
                p(-2.5, -1.0),
            ])
            .unwrap(),
            at(0.0, 0.0),
        ),
        (
            "polyline",
            SharedShape::polyline(
                vec![p(-3.0, 0.5), p(-1.0, 0.0), p(1.0, 0.0), p(3.0, 0.5)],
                None,
            ),
            at(0.0, 0.0),
        ),
        (
            "heightfield",
            SharedShape::heightfield(
                DVector::from_vec(vec![0.3, 0.0, 0.0, 0.0, 0.3]),
                vec2(4.0, 1.0),
            ),
            at(0.0, 0.0),
        ),
        (
            "compound (overlapping boxes)",
            SharedShape::compound(vec![
                (at(-0.9, -0.5), SharedShape::cuboid(1.0, 0.5)),
                (at(0.9, -0.5), SharedShape::cuboid(1.0, 0.5)),
            ]),
            at(0.0, 0.0),
        ),
    ]
}

#[test]
fn a_blob_comes_to_rest_on_every_shape_kind_without_sinking_in() {
    // Penetration tolerance 0.1 mm at every step, landing included; at the end the blob must
    // rest on top (centre between 0.1 and 0.3 m up, moving slower than 1 cm/s) and be
    // touching. Damping (3 /s) takes the jelly's wobble out within the 4 s.
    let mut failures = Vec::new();
    for (name, shape, pose) in every_shape_kind() {
        let mut w = World::new(WorldConfig {
            damping: Damping::from_rate(3.0).unwrap(),
            ..Default::default()
        })
        .unwrap();
        w.set_profiling(true); // the stats' worst penetration
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Xpbd))
            .unwrap();
        let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
        let mut level = Colliders::new();
        let k = level.add(
            Collider::new(shape, pose)
                .unwrap()
                .with_material(Material::new(0.2).unwrap().with_friction(0.8, 0.6).unwrap()),
        );
        let level = w.add_stage(level).unwrap();
        let spec = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(vec2(0.0, 0.32), 0.25, 20)
        };
        let blob = scene::blob(&mut w, links, areas, &spec).unwrap();
        let mut worst = 0.0f32;
        for _ in 0..240 {
            w.step(DT).unwrap();
            worst = worst.max(w.stats().stage("colliders").unwrap().max_error.unwrap());
        }
        let c = centroid(&w, blob.points.clone());
        let n = blob.points.len() as f32;
        let speed = (blob.points.clone().map(|i| vel(&w, i)).sum::<Vec2>() / n).norm();
        let touching = w.stage(level).unwrap().contacts_with(k).count();
        eprintln!(
            "{name}: penetration {worst:.2e} m, centre {c:?}, speed {speed:.2e}, {touching} touching"
        );
        if !(worst <= 1e-4 && c.y > 0.1 && c.y < 0.3 && speed < 0.01 && touching > 0) {
            failures.push(name);
        }
    }
    assert!(failures.is_empty(), "failed on {failures:?} (see stderr)");
}

/// Fires points at 20 m/s at `shape` (whose surface is y = `surface(x)`), from above and
/// from below, and checks that each stays on the side it came from.
fn assert_no_tunnelling(
    name: &str,
    shape: SharedShape,
    substeps: u32,
    radius: f32,
    surface: impl Fn(f32) -> f32,
) {
    let mut w = world(substeps);
    w.set_gravity(vec2(0.0, 0.0)).unwrap();
    let mut level = Colliders::new();
    level.add(Collider::new(shape, Isometry2::identity()).unwrap());
    w.add_stage(level).unwrap();
    let mut shots = Vec::new();
    for (x, vx) in [(0.0f32, 0.0f32), (-1.0, 20.0), (0.7, -7.0), (0.33, 3.0)] {
        for side in [1.0f32, -1.0] {
            let v = vec2(vx, -20.0 * side);
            let speed = v.norm();
            // Start 1 m from the surface along the path, aimed to reach x at the surface.
            let start = vec2(x, surface(x)) - v / speed;
            let i = w
                .add_point(
                    Point::new(start)
                        .with_radius(radius)
                        .with_velocity(v / speed * 20.0),
                )
                .unwrap();
            shots.push((i, side));
        }
    }
    for _ in 0..30 {
        w.step(DT).unwrap();
        for &(i, side) in &shots {
            let p = pos(&w, i);
            if p.x.abs() < 1.9 {
                assert!(
                    (p.y - surface(p.x)) * side > 0.0,
                    "{name}, {substeps} substeps, r = {radius}: shot {i} from side {side} is at {p:?}"
                );
            }
            assert!(p.x.is_finite() && p.y.is_finite());
        }
    }
}

#[test]
fn points_at_20_m_per_s_do_not_tunnel_through_thin_shapes() {
    let p = Point2::new;
    for substeps in [1, 8] {
        for radius in [0.0, 0.01] {
            let segment = SharedShape::segment(p(-2.0, 0.0), p(2.0, 0.0));
            assert_no_tunnelling("segment", segment, substeps, radius, |_| 0.0);
            // A roof: the shot at x = 0 hits the vertex exactly.
            let roof = SharedShape::polyline(vec![p(-2.0, -0.4), p(0.0, 0.0), p(2.0, -0.4)], None);
            assert_no_tunnelling("polyline", roof, substeps, radius, |x| -0.2 * x.abs());
            let field = SharedShape::heightfield(
                DVector::from_vec(vec![0.0, 0.2, 0.0, 0.2, 0.0]),
                vec2(4.0, 1.0),
            );
            let zigzag = |x: f32| {
                let u = (x + 2.0).clamp(0.0, 4.0);
                let f = u - u.floor();
                0.2 * if (u as i32) % 2 == 0 { f } else { 1.0 - f }
            };
            assert_no_tunnelling("heightfield", field, substeps, radius, zigzag);
            let sheet = SharedShape::cuboid(2.0, 0.0005);
            let top = |x: f32| if x.abs() <= 2.0 { 0.0 } else { f32::NAN };
            assert_no_tunnelling("1 mm cuboid", sheet, substeps, radius, top);
        }
    }
}

#[test]
fn a_platform_sweeping_up_at_20_m_per_s_carries_points_instead_of_passing_them() {
    let mut w = world(1);
    w.set_gravity(vec2(0.0, 0.0)).unwrap();
    let mut level = Colliders::new();
    level.add(
        Collider::kinematic(
            SharedShape::segment(Point2::new(-1.0, 0.0), Point2::new(1.0, 0.0)),
            Isometry2::translation(0.0, -0.5),
            vec2(0.0, 20.0),
            0.0,
        )
        .unwrap(),
    );
    w.add_stage(level).unwrap();
    let pts = w
        .add_points(&[Point::new(vec2(-0.5, 0.0)), Point::new(vec2(0.3, 0.2))])
        .unwrap();
    for step in 1..=10 {
        w.step(DT).unwrap();
        let platform = -0.5 + 20.0 * DT * step as f32;
        for i in pts.clone() {
            assert!(
                pos(&w, i).y >= platform,
                "step {step}: point {i} at {:?} below the platform at {platform}",
                pos(&w, i)
            );
        }
    }
}

#[test]
fn a_platform_carries_a_resting_point_through_friction() {
    // The platform moves at 1 m/s under a point at rest. Kinetic friction accelerates the
    // point at mu g until it moves with the platform, t = v / (mu g); meanwhile it slips
    // back v^2 / (2 mu g) = 0.102 m relative to the platform (within 3 %), then rides
    // along at the platform's speed (within 1 %) without drifting (0.5 mm over the last
    // second) and without sinking in or lifting off (0.5 mm).
    let (v, mu) = (1.0f32, 0.5f32);
    let mut w = world(8);
    let mut level = Colliders::new();
    let deck = level.add(
        Collider::kinematic(
            SharedShape::cuboid(3.0, 0.05),
            Isometry2::identity(),
            vec2(v, 0.0),
            0.0,
        )
        .unwrap()
        .with_material(Material::default().with_friction(mu, mu).unwrap()),
    );
    let level = w.add_stage(level).unwrap();
    let r = 0.02;
    let rider = w
        .add_point(Point::new(vec2(0.0, 0.05 + r)).with_radius(r))
        .unwrap();
    let offset = |w: &World| {
        let deck = w
            .stage(level)
            .unwrap()
            .collider(deck)
            .unwrap()
            .pose()
            .translation
            .vector;
        pos(w, rider) - deck
    };
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let slip = -offset(&w).x;
    let expected = v * v / (2.0 * mu * G);
    assert!(
        (slip / expected - 1.0).abs() < 0.03,
        "slipped {slip} m, expected {expected} m"
    );
    let before = offset(&w);
    for _ in 0..60 {
        w.step(DT).unwrap();
        assert!(
            (offset(&w).y - (0.05 + r)).abs() < 5e-4,
            "height above the deck {}",
            offset(&w).y
        );
    }
    assert!((offset(&w) - before).norm() < 5e-4, "drifted on the deck");
    assert!(
        (vel(&w, rider).x - v).abs() < 0.01 * v,
        "{:?}",
        vel(&w, rider)
    );

    // A lift rising at 0.5 m/s lifts a resting point with it (the level's first collider
    // is a static wall, so the lift is not the first part the stage holds).
    let mut w = world(8);
    let mut level = Colliders::new();
    level.add(
        Collider::new(
            SharedShape::cuboid(0.1, 2.0),
            Isometry2::translation(5.0, 0.0),
        )
        .unwrap(),
    );
    level.add(
        Collider::kinematic(
            SharedShape::cuboid(1.0, 0.05),
            Isometry2::identity(),
            vec2(0.0, 0.5),
            0.0,
        )
        .unwrap(),
    );
    w.add_stage(level).unwrap();
    let p = w
        .add_point(Point::new(vec2(0.0, 0.05 + r)).with_radius(r))
        .unwrap();
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    assert!(
        (pos(&w, p).y - (0.55 + r)).abs() < 5e-4,
        "rode to {:?}",
        pos(&w, p)
    );
    assert!((vel(&w, p).y - 0.5).abs() < 5e-3, "{:?}", vel(&w, p));
}

#[test]
fn contacts_name_the_points_touching_each_collider_with_normal_and_depth() {
    let mut w = world(8);
    let mut level = Colliders::new();
    let ground = level.add(ground_box());
    let rock =
        level.add(Collider::new(SharedShape::ball(0.5), Isometry2::translation(5.0, 0.5)).unwrap());
    let level = w.add_stage(level).unwrap();
    let r = 0.05;
    let on_ground = w
        .add_points(&[
            Point::new(vec2(-1.0, r)).with_radius(r),
            Point::new(vec2(0.0, r)).with_radius(r),
            Point::new(vec2(1.0, r)).with_radius(r),
        ])
        .unwrap();
    let on_rock = w
        .add_point(Point::new(vec2(5.0, 1.0 + r)).with_radius(r))
        .unwrap();
    let flying = w.add_point(Point::new(vec2(0.0, 3.0))).unwrap();
    w.step(DT).unwrap();
    let stage = w.stage(level).unwrap();
    let h = DT / 8.0;
    let check = |c: &Contact| {
        assert!((c.normal - vec2(0.0, 1.0)).norm() < 1e-4, "{c:?}");
        // Resting under gravity: pushed in by g h^2 per substep.
        assert!(c.depth > 0.0 && c.depth <= G * h * h * 1.01, "{c:?}");
    };
    let g: Vec<u32> = stage.contacts_with(ground).map(|c| c.point).collect();
    assert_eq!(g, on_ground.clone().map(|i| i as u32).collect::<Vec<_>>());
    stage.contacts_with(ground).for_each(check);
    let k: Vec<u32> = stage.contacts_with(rock).map(|c| c.point).collect();
    assert_eq!(k, vec![on_rock as u32]);
    stage.contacts_with(rock).for_each(check);
    assert_eq!(stage.contacts_of(on_rock)[0].collider, rock as u32);
    assert!(stage.contacts_of(flying).is_empty());
    // Thrown off, a point leaves the list.
    w.set_velocity(on_rock, vec2(0.0, 5.0)).unwrap();
    w.step(DT).unwrap();
    assert!(w.stage(level).unwrap().contacts_with(rock).next().is_none());
}

/// Past the first 32 planes a point is still met by each one it touches, and its contacts
/// are listed in plane order: the planes' search keeps a bit a plane, 32 to a word.
#[test]
fn a_point_touching_planes_past_the_32nd_meets_each_in_order() {
    let mut w = world(8);
    let mut planes = Planes::new();
    let r = 0.05;
    // 40 planes: a wall at x = 0 as plane 5, the ground as plane 37, the rest walls 100 m
    // and more away.
    for k in 0..40 {
        let plane = match k {
            5 => Plane::new(vec2(1.0, 0.0), vec2(0.0, 0.0)).unwrap(),
            37 => Plane::ground(0.0).unwrap(),
            _ => Plane::new(vec2(1.0, 0.0), vec2(-100.0 - k as f32, 0.0)).unwrap(),
        };
        planes.add(plane, Material::default());
    }
    let stage = w.add_stage(planes).unwrap();
    // In the corner, 1 cm into the wall and the ground.
    let cornered = w
        .add_point(Point::new(vec2(r - 0.01, r - 0.01)).with_radius(r))
        .unwrap();
    let flying = w.add_point(Point::new(vec2(3.0, 2.0))).unwrap();
    w.step(DT).unwrap();
    let planes = w.stage(stage).unwrap();
    let met: Vec<u32> = (planes.contacts_of(cornered).iter())
        .map(|c| c.collider)
        .collect();
    assert_eq!(met, [5, 37], "the wall and the ground, in order");
    assert!(planes.contacts_of(flying).is_empty());
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let p = pos(&w, cornered);
    assert!(p.x > r - 1e-4 && p.y > r - 1e-4, "out of the corner: {p:?}");
}

#[test]
fn bad_collision_input_is_rejected_by_name_and_changes_nothing() {
    use CollideError::*;
    assert!(matches!(
        Plane::new(vec2(0.0, 0.0), vec2(0.0, 0.0)),
        Err(InvalidNormal { .. })
    ));
    assert!(matches!(
        Plane::new(vec2(f32::NAN, 1.0), vec2(0.0, 0.0)),
        Err(InvalidNormal { .. })
    ));
    assert!(matches!(
        Plane::new(vec2(0.0, 1.0), vec2(0.0, f32::INFINITY)),
        Err(NonFinite {
            what: "plane point",
            ..
        })
    ));
    let ball = SharedShape::ball(1.0);
    let nan_pose = Isometry2::new(vec2(f32::NAN, 0.0), 0.0);
    assert!(matches!(
        Collider::new(ball.clone(), nan_pose),
        Err(InvalidPose { .. })
    ));
    assert!(matches!(
        Collider::new(ball.clone(), Isometry2::new(vec2(0.0, 0.0), f32::NAN)),
        Err(InvalidPose { .. })
    ));
    assert!(matches!(
        Collider::new(
            SharedShape::cuboid(f32::INFINITY, 1.0),
            Isometry2::identity()
        ),
        Err(InvalidShape { .. })
    ));
    assert!(matches!(
        Collider::kinematic(
            ball.clone(),
            Isometry2::identity(),
            vec2(0.0, 0.0),
            f32::NAN
        ),
        Err(NonFinite {
            what: "collider angular velocity",
            ..
        })
    ));
    assert_eq!(Material::new(-0.1), Err(InvalidRestitution(-0.1)));
    assert!(matches!(
        Material::default().with_friction(f32::NAN, 0.0),
        Err(InvalidFriction(v)) if v.is_nan()
    ));
    assert!(matches!(
        Material::default().with_friction(0.2, 0.5),
        Err(KineticAboveStatic { .. })
    ));
    assert!(Colliders::new().with_margin(-1.0).is_err());
    assert!(Colliders::new().with_skin(f32::NAN).is_err());

    let mut level = Colliders::new();
    let fixed = level.add(Collider::new(ball, Isometry2::translation(1.0, 2.0)).unwrap());
    assert_eq!(
        level.set_pose(3, Isometry2::identity()),
        Err(ColliderOutOfRange { index: 3, len: 1 })
    );
    assert!(level.set_pose(fixed, nan_pose).is_err());
    assert_eq!(
        level.set_velocity(fixed, vec2(1.0, 0.0), 0.0),
        Err(NotKinematic { index: fixed })
    );
    assert_eq!(
        level.collider(fixed).unwrap().pose(),
        &Isometry2::translation(1.0, 2.0)
    );
}

#[test]
fn degenerate_contacts_stay_finite_and_end_outside() {
    // A point at a ball's centre, points exactly on a segment (with and without radius),
    // a zero-length segment, and points on the edge two boxes share: one sliding across
    // the seam on top, one on the seam deep inside.
    let p = Point2::new;
    let mut w = world(8);
    let mut level = Colliders::new();
    level.add(Collider::new(SharedShape::ball(0.3), Isometry2::translation(-3.0, 1.0)).unwrap());
    level.add(
        Collider::new(
            SharedShape::segment(p(-1.0, 0.0), p(1.0, 0.0)),
            Isometry2::identity(),
        )
        .unwrap(),
    );
    level.add(
        Collider::new(
            SharedShape::segment(p(3.0, 1.0), p(3.0, 1.0)),
            Isometry2::identity(),
        )
        .unwrap(),
    );
    for x in [4.5f32, 5.5] {
        level.add(
            Collider::new(
                SharedShape::cuboid(0.5, 0.5),
                Isometry2::translation(x, 0.5),
            )
            .unwrap(),
        );
    }
    let level = w.add_stage(level).unwrap();
    let pts = w
        .add_points(&[
            Point::new(vec2(-3.0, 1.0)).with_radius(0.05),
            Point::new(vec2(0.2, 0.0)),
            Point::new(vec2(-0.4, 0.0)).with_radius(0.05),
            Point::new(vec2(3.0, 1.0)).with_radius(0.05),
            Point::new(vec2(4.5, 1.0 + 0.05))
                .with_radius(0.05)
                .with_velocity(vec2(2.0, 0.0)),
            Point::new(vec2(5.0, 1.0)),
        ])
        .unwrap();
    let slider = pts.start + 4;
    let deep = w.add_point(Point::new(vec2(5.0, 0.5))).unwrap();
    for step in 0..60 {
        w.step(DT).unwrap();
        for i in pts.clone().chain([deep]) {
            let (q, v) = (pos(&w, i), vel(&w, i));
            assert!(q.x.is_finite() && q.y.is_finite() && v.x.is_finite() && v.y.is_finite());
        }
        assert_eq!(w.stats().repaired_points, 0);
        if step < 40 {
            // Frictionless at 2 m/s: it reaches the seam at step 15, the far end at 45.
            let (q, v) = (pos(&w, slider), vel(&w, slider));
            assert!(
                (v.x - 2.0).abs() < 1e-3 && (q.y - 1.05).abs() < 1e-4,
                "{q:?} {v:?}"
            );
        }
    }
    let stage = w.stage(level).unwrap();
    for i in pts {
        let depth = stage.penetration(pos(&w, i), w.points().radius(i).unwrap());
        assert!(
            depth < 1e-4,
            "point {i} at {:?} still {depth} m in",
            pos(&w, i)
        );
    }
}

#[test]
fn a_scene_of_colliders_steps_bit_identically() {
    let run = || {
        let mut w = world(8);
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Xpbd))
            .unwrap();
        let mut level = Colliders::new();
        for (_, shape, pose) in every_shape_kind() {
            level.add(
                Collider::new(shape, pose)
                    .unwrap()
                    .with_material(Material::new(0.4).unwrap().with_friction(0.5, 0.3).unwrap()),
            );
        }
        w.add_stage(level).unwrap();
        let spec = RopeSpec {
            radius: 0.01,
            pin_start: false,
            ..RopeSpec::new(vec2(-1.0, 1.0), vec2(1.0, 1.5), 20)
        };
        scene::rope(&mut w, links, &spec).unwrap();
        for _ in 0..120 {
            w.step(DT).unwrap();
        }
        (0..w.points().len())
            .flat_map(|i| {
                let (p, v) = (pos(&w, i), vel(&w, i));
                [p.x, p.y, v.x, v.y].map(f32::to_bits)
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_turning_plank_carries_a_point_round_with_it() {
    // A plank turning at 0.2 rad/s about its centre: after 0.5 s it is at 0.1 rad, a slope
    // well inside the friction cone (tan 0.1 < mu_s = 1), so a point resting on it 1 m from
    // the pivot stays where it was on the plank, within 1 mm.
    let mut w = world(8);
    let mut level = Colliders::new();
    let plank = level.add(
        Collider::kinematic(
            SharedShape::cuboid(2.0, 0.05),
            Isometry2::identity(),
            vec2(0.0, 0.0),
            0.2,
        )
        .unwrap()
        .with_material(Material::default().with_friction(1.0, 0.8).unwrap()),
    );
    let level = w.add_stage(level).unwrap();
    let r = 0.02;
    let on_plank = vec2(1.0, 0.05 + r);
    let rider = w.add_point(Point::new(on_plank).with_radius(r)).unwrap();
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    let pose = *w.stage(level).unwrap().collider(plank).unwrap().pose();
    assert!((pose.rotation.angle() - 0.1).abs() < 1e-5, "{pose:?}");
    let expected = pose * Point2::from(on_plank);
    assert!(
        (pos(&w, rider) - expected.coords).norm() < 1e-3,
        "at {:?}, expected {expected:?}",
        pos(&w, rider)
    );
}
