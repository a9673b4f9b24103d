//! Soft bodies that touch: blobs stack, a rope heaps on itself without passing through,
//! contacts conserve momentum, points found inside a body leave through its nearest side,
//! touching bodies sleep and wake together, and bad bodies are refused.

use std::ops::Range;

use verlet::prelude::*;

const DT: f32 = 1.0 / 60.0;

fn world(config: WorldConfig) -> (World, Layers) {
    let mut w = World::new(config).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    (w, l)
}

/// [`world`] with the coloured solver for the links, as blobs at rest need: the default
/// solver sweeps a free ring's links in order, and the bias of that order rolls a blob
/// resting on a floor with friction along it at about 1.6 cm/s, so it never rests.
fn blob_world(config: WorldConfig) -> (World, Layers) {
    let (mut w, l) = world(config);
    w.edit_stage(l.links, |d, _| d.set_solver(LinkSolver::Coloured))
        .unwrap();
    (w, l)
}

/// Frictionless walls at `x = -half` and `x = half`: a column a blob fits in.
fn column(w: &mut World, l: &Layers, half: f32) {
    w.edit_stage(l.planes, |p, _| {
        p.add(
            Plane::new(vec2(1.0, 0.0), vec2(-half, 0.0))?,
            Material::default(),
        );
        p.add(
            Plane::new(vec2(-1.0, 0.0), vec2(half, 0.0))?,
            Material::default(),
        );
        Ok::<_, WorldError>(())
    })
    .unwrap();
}

/// A blob of 32 points of radius 2 cm at `centre`, a closed body with `material`.
fn blob(w: &mut World, l: &Layers, centre: Vec2, material: Material) -> scene::Blob {
    let spec = BlobSpec {
        point_radius: 0.02,
        ..BlobSpec::new(centre, 0.25, 32)
    };
    l.add_blob_body(w, &spec, material).unwrap()
}

fn centroid(w: &World, points: &Range<usize>) -> Vec2 {
    w.points().centroid(points.clone()).unwrap()
}

fn momentum(w: &World) -> Vec2 {
    let p = w.points();
    (0..p.len())
        .map(|i| p.velocity(i).unwrap() / p.inverse_mass(i).unwrap())
        .fold(Vec2::zeros(), |a, b| a + b)
}

/// How many points of `of` lie inside body `body`.
fn inside(w: &World, l: &Layers, body: usize, of: &Range<usize>) -> usize {
    let bodies = w.stage(l.bodies).unwrap();
    of.clone()
        .filter(|&i| {
            bodies.contains(w.points(), body, w.points().position(i).unwrap()) == Some(true)
        })
        .count()
}

#[test]
fn two_blobs_dropped_onto_each_other_rest_stacked() {
    let (mut w, l) = blob_world(WorldConfig {
        damping: Damping::from_rate(1.0).unwrap(),
        ..Default::default()
    });
    let jelly = Material::default().with_friction(0.5, 0.4).unwrap();
    l.add_ground(&mut w, 0.0, jelly).unwrap();
    // In a column a little wider than a blob: one round blob balanced on another is an
    // unstable equilibrium, which rolling settles off to the side.
    column(&mut w, &l, 0.3);
    let low = blob(&mut w, &l, vec2(0.0, 0.3), jelly);
    // Off centre by a fifth of a radius, so it does not land by symmetry alone.
    let high = blob(&mut w, &l, vec2(0.05, 1.2), jelly);
    for _ in 0..600 {
        w.step(DT).unwrap();
    }
    let (a, b) = (centroid(&w, &low.points), centroid(&w, &high.points));
    assert!(b.y > a.y + 0.3, "stacked: low {a:?}, high {b:?}");
    assert!((b.x - a.x).abs() < 0.2, "on top: low {a:?}, high {b:?}");
    let speed = (0..w.points().len())
        .map(|i| w.points().velocity(i).unwrap().norm())
        .fold(0.0f32, f32::max);
    assert!(speed < 0.05, "at rest: {speed} m/s");
    assert_eq!(
        inside(&w, &l, 0, &high.points) + inside(&w, &l, 1, &low.points),
        0
    );
    let areas = w.stage(l.areas).unwrap();
    for k in [low.area, high.area] {
        let ratio = areas.area(w.points(), k).unwrap() / areas.target_area(k).unwrap();
        assert!((ratio - 1.0).abs() < 0.01, "area of blob {k}: {ratio}");
    }
    // The lower blob carries the upper one: the force between them is its weight.
    let pair = w.stage(l.bodies).unwrap().touching().to_vec();
    assert_eq!(
        (pair.len(), pair[0].first, pair[0].second),
        (1, 0, 1),
        "{pair:?}"
    );
    let weight = 32.0 * 0.05 * 9.81;
    assert!(
        (pair[0].force - weight).abs() < 0.05 * weight,
        "force {} N against a weight of {weight} N",
        pair[0].force
    );
}

#[test]
fn an_isolated_collision_conserves_linear_momentum() {
    let (mut w, l) = world(WorldConfig {
        gravity: vec2(0.0, 0.0),
        ..Default::default()
    });
    let bouncy = Material::new(0.5).unwrap().with_friction(0.6, 0.4).unwrap();
    let a = blob(&mut w, &l, vec2(0.0, 0.0), bouncy);
    let b = blob(&mut w, &l, vec2(0.7, 0.1), bouncy);
    // Unequal bodies: the second blob's points are three times as heavy.
    for i in b.points.clone() {
        w.set_mass(i, Mass::Dynamic(0.15)).unwrap();
    }
    for i in a.points.clone() {
        w.set_velocity(i, vec2(3.0, 0.5)).unwrap();
    }
    let before = momentum(&w);
    let mut touched = false;
    for _ in 0..60 {
        w.step(DT).unwrap();
        touched |= !w.stage(l.bodies).unwrap().touching().is_empty();
        let now = momentum(&w);
        assert!(
            (now - before).norm() < 1e-5 * before.norm(),
            "momentum {now:?} against {before:?}"
        );
    }
    assert!(touched, "they met");
    let (xa, xb) = (centroid(&w, &a.points).x, centroid(&w, &b.points).x);
    assert!(xb > xa, "the struck blob moved on ahead: {xa} {xb}");
}

#[test]
fn a_rope_dropped_in_a_heap_does_not_pass_through_itself() {
    let (mut w, l) = world(WorldConfig {
        damping: Damping::from_rate(1.0).unwrap(),
        ..Default::default()
    });
    let floor = Material::default().with_friction(0.4, 0.3).unwrap();
    l.add_ground(&mut w, 0.0, floor).unwrap();
    // A rope of 80 links of 5 cm with points of 2 cm radius, hanging straight down and
    // let go 0.2 m above the floor: it folds onto itself in a heap.
    let spec = RopeSpec {
        radius: 0.02,
        pin_start: false,
        ..RopeSpec::new(vec2(0.0, 4.2), vec2(0.0, 0.2), 80)
    };
    let rope = scene::rope(&mut w, l.links, &spec).unwrap();
    let body = l
        .add_body(&mut w, Outline::Open, rope.points.clone(), floor)
        .unwrap();
    w.edit_stage(l.bodies, |b, _| b.set_self_collision(body, true))
        .unwrap();
    // Nudge the top sideways so the rope coils rather than stacking in a column.
    w.set_velocity(rope.points.start, vec2(0.8, 0.0)).unwrap();
    let n = rope.points.len();
    let at = |w: &World, k: usize| w.points().position(rope.points.start + k).unwrap();
    let mut worst = f32::MAX;
    for frame in 0..240 {
        w.step(DT).unwrap();
        // No two links that share no point cross; no point comes closer than its own
        // radius to a link it is not on.
        for j in 0..n - 1 {
            for k in j + 2..n - 1 {
                let (p, q, r, s) = (at(&w, j), at(&w, j + 1), at(&w, k), at(&w, k + 1));
                assert!(
                    !crosses(p, q, r, s),
                    "links {j} and {k} cross at frame {frame}"
                );
            }
        }
        if frame > 120 {
            for i in 0..n {
                for k in 0..n - 1 {
                    if i + 2 > k && i < k + 4 {
                        continue; // the point's own links and its neighbours'
                    }
                    worst = worst.min(distance_to_segment(at(&w, i), at(&w, k), at(&w, k + 1)));
                }
            }
        }
    }
    let top = (0..n).map(|k| at(&w, k).y).fold(0.0f32, f32::max);
    assert!(top > 0.1, "a heap, not a flat line: {top} m high");
    assert!(
        worst > 0.02,
        "closest non-neighbour approach {worst} m, radius 0.02 m"
    );
}

fn crosses(p: Vec2, q: Vec2, r: Vec2, s: Vec2) -> bool {
    let side = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp(&(c - a));
    let (d1, d2) = (side(r, s, p), side(r, s, q));
    let (d3, d4) = (side(p, q, r), side(p, q, s));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

fn distance_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

#[test]
fn a_point_found_deep_inside_a_body_leaves_through_the_nearest_side() {
    let (mut w, l) = world(WorldConfig {
        gravity: vec2(0.0, 0.0),
        ..Default::default()
    });
    let b = blob(&mut w, &l, vec2(0.0, 0.0), Material::default());
    // A heavy loose point 0.1 m right of the centre, far from every side: its nearest
    // side is the right one, 0.15 m away.
    let p = w
        .add_point(Point::new(vec2(0.1, 0.0)).with_mass(0.2).with_radius(0.02))
        .unwrap();
    l.add_body(&mut w, Outline::Points, p..p + 1, Material::default())
        .unwrap();
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    let at = w.points().position(p).unwrap();
    let c = centroid(&w, &b.points);
    assert_eq!(inside(&w, &l, 0, &(p..p + 1)), 0, "out: {at:?}");
    let out = at - c;
    assert!(
        out.x > 0.2 && out.x > 3.0 * out.y.abs(),
        "out to the right: {at:?}, blob at {c:?}"
    );
}

#[test]
fn a_fast_point_does_not_tunnel_through_a_rope() {
    let (mut w, l) = world(WorldConfig {
        gravity: vec2(0.0, 0.0),
        substeps: 1,
        ..Default::default()
    });
    // A rope pinned at both ends, and a point at 30 m/s crossing it: 0.5 m a step, ten
    // times the rope's thickness.
    let spec = RopeSpec {
        radius: 0.01,
        pin_end: true,
        ..RopeSpec::new(vec2(-1.0, 0.0), vec2(1.0, 0.0), 20)
    };
    let rope = scene::rope(&mut w, l.links, &spec).unwrap();
    l.add_body(
        &mut w,
        Outline::Open,
        rope.points.clone(),
        Material::default(),
    )
    .unwrap();
    // A light point: the rope stops it rather than being carried off by it.
    let p = w
        .add_point(
            Point::new(vec2(0.13, 1.0))
                .with_mass(0.01)
                .with_radius(0.01)
                .with_velocity(vec2(0.0, -30.0)),
        )
        .unwrap();
    l.add_body(&mut w, Outline::Points, p..p + 1, Material::default())
        .unwrap();
    for _ in 0..20 {
        w.step(DT).unwrap();
        // Above the link under it.
        let at = w.points().position(p).unwrap();
        let k = rope.points.start + ((at.x + 1.0) / 0.1).floor() as usize;
        let (a, b) = (
            w.points().position(k).unwrap(),
            w.points().position(k + 1).unwrap(),
        );
        assert!(
            (b - a).perp(&(at - a)) > 0.0,
            "through the rope: {at:?} under {a:?} {b:?}"
        );
    }
}

#[test]
fn touching_bodies_sleep_together_and_a_push_on_either_wakes_both() {
    let (mut w, l) = blob_world(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep::default()),
        ..Default::default()
    });
    let jelly = Material::default().with_friction(0.6, 0.5).unwrap();
    l.add_ground(&mut w, 0.0, jelly).unwrap();
    column(&mut w, &l, 0.3);
    let low = blob(&mut w, &l, vec2(0.0, 0.26), jelly);
    let high = blob(&mut w, &l, vec2(0.0, 0.78), jelly);
    let mut frames = 0;
    while !w.is_asleep() {
        w.step(DT).unwrap();
        frames += 1;
        assert!(frames < 1200, "asleep within 20 s");
    }
    assert_eq!(w.islands(), 1, "one island: the stack");
    w.apply_impulse(low.points.start, vec2(0.01, 0.0)).unwrap();
    w.step(DT).unwrap();
    assert!(
        !w.is_point_asleep(high.points.start).unwrap(),
        "the push woke the top"
    );
    assert!(centroid(&w, &high.points).y > centroid(&w, &low.points).y + 0.3);
}

#[test]
fn bodies_that_are_wrong_are_refused_and_change_nothing() {
    let (mut w, l) = world(WorldConfig::default());
    let ring = w
        .add_points(&[
            Point::new(vec2(0.0, 0.0)),
            Point::new(vec2(1.0, 0.0)),
            Point::new(vec2(1.0, 1.0)),
            Point::new(vec2(0.0, 1.0)),
        ])
        .unwrap();
    let m = Material::default();
    let clockwise = ring.clone().rev();
    let errors = [
        l.add_body(&mut w, Outline::Closed, ring.start..ring.start + 2, m),
        w.edit_stage(l.bodies, |b, p| b.add(p, Outline::Closed, clockwise, m)),
        w.edit_stage(l.bodies, |b, p| b.add(p, Outline::Open, [0, 1, 1], m)),
        w.edit_stage(l.bodies, |b, p| b.add(p, Outline::Points, [0, 9], m)),
        w.edit_stage(l.bodies, |b, p| b.add(p, Outline::Points, [], m)),
    ];
    for e in &errors {
        assert!(e.is_err(), "{e:?}");
    }
    let text: Vec<String> = errors
        .iter()
        .map(|e| e.as_ref().unwrap_err().to_string())
        .collect();
    assert!(text[0].contains("needs more than 2"), "{}", text[0]);
    assert!(text[1].contains("counter-clockwise"), "{}", text[1]);
    assert!(text[2].contains("point 1 is already"), "{}", text[2]);
    assert!(text[3].contains("point 9 does not exist"), "{}", text[3]);
    assert!(w.stage(l.bodies).unwrap().is_empty(), "nothing was added");
    l.add_body(&mut w, Outline::Closed, ring.clone(), m)
        .unwrap();
    let again = l.add_body(&mut w, Outline::Points, ring.start..ring.start + 1, m);
    assert!(again.unwrap_err().to_string().contains("already in body 0"));
    assert_eq!(w.stage(l.bodies).unwrap().len(), 1);
}

/// Frictionless blobs stacked four high in a box as wide as one come to rest at 8 x 2,
/// damped at 2/s: the body contacts are swept in order of point and back again in turn.
/// (Swept always in one order, the order's bias drove the second blob's skin around it, and
/// it was still turning at 13 cm/s after 20 s.) The links are coloured: swept in insertion
/// order, as a free ring's are by default, their own order's bias still turns the skin.
#[test]
fn frictionless_blobs_stacked_in_a_box_come_to_rest() {
    let (mut w, l) = blob_world(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        ..Default::default()
    });
    l.add_ground(&mut w, 0.0, Material::default()).unwrap();
    column(&mut w, &l, 0.3);
    for k in 0..4 {
        blob(
            &mut w,
            &l,
            vec2(0.0, 0.5 + 0.6 * k as f32),
            Material::default(),
        );
    }
    for _ in 0..1200 {
        w.step(DT).unwrap();
    }
    let fastest = (0..w.points().len())
        .map(|i| w.points().velocity(i).unwrap().norm())
        .fold(0.0f32, f32::max);
    println!("fastest point after 20 s: {fastest:.2e} m/s");
    assert!(fastest < 1e-3, "{fastest} m/s");
}

/// A blob of 32 points built by `blob` (returning its area constraint and its points) on a
/// plane with friction, in a world of `substeps` x `iterations` damped at 1/s: the worst
/// area error and the deepest point below the ground over its sixth second.
fn resting_blob(
    projection: Projection,
    substeps: u32,
    iterations: u32,
    blob: impl FnOnce(&mut World, &Layers, &BlobSpec) -> (usize, Vec<usize>),
) -> (f32, f32) {
    let mut w = World::new(WorldConfig {
        substeps,
        iterations,
        damping: Damping::from_rate(1.0).unwrap(),
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, projection).unwrap();
    let ground = Material::new(0.2).unwrap().with_friction(0.5, 0.4).unwrap();
    l.add_ground(&mut w, 0.0, ground).unwrap();
    let spec = BlobSpec::new(vec2(0.0, 0.3), 0.25, 32);
    let (poly, ring) = blob(&mut w, &l, &spec);
    let (mut area, mut sink) = (0.0f32, 0.0f32);
    for frame in 0..360 {
        w.step(DT).unwrap();
        if frame < 300 {
            continue;
        }
        let a = w.stage(l.areas).unwrap();
        let (now, target) = (
            a.area(w.points(), poly).unwrap(),
            a.target_area(poly).unwrap(),
        );
        area = area.max((now / target - 1.0).abs());
        for &i in &ring {
            sink = sink.max(-w.points().position(i).unwrap().y);
        }
    }
    (area, sink)
}

/// The settling finds a polygon's held points by their indices, whatever they are: a blob
/// whose ring skips another point's index (its points are not one run of indices) rests on
/// the ground as the same blob over one run does, within 1e-5 of its area and 0.1 mm of
/// the ground. (Were its held points missed, it would lose the 1.2e-4 of its area the
/// contacts take without the settling.)
#[test]
fn a_blob_over_scattered_indices_settles_as_one_over_a_run() {
    let settled = |gap: bool| {
        resting_blob(Projection::Xpbd, 8, 2, |w, l, spec| {
            let mut ring = Vec::new();
            for k in 0..spec.points {
                if gap && k == spec.points / 2 {
                    w.add_point(Point::new(vec2(3.0, 2.0)).pinned()).unwrap();
                }
                let a = std::f32::consts::TAU * k as f32 / spec.points as f32;
                let at = spec.centre + vec2(a.cos(), a.sin()) * spec.radius;
                ring.push(
                    w.add_point(Point::new(at).with_mass(spec.point_mass))
                        .unwrap(),
                );
            }
            let n = ring.len();
            w.edit_stage(l.links, |d, p| {
                d.add_all(p, (0..n).map(|k| (ring[k], ring[(k + 1) % n], spec.link)))
            })
            .unwrap();
            let poly = w
                .edit_stage(l.areas, |a, p| a.add(p, ring.iter().copied(), spec.area))
                .unwrap();
            (poly, ring)
        })
    };
    let (run, scattered) = (settled(false), settled(true));
    println!("one run: {run:?}; scattered: {scattered:?}");
    assert!(scattered.0 < 1e-5 && scattered.1 < 1e-4, "{scattered:?}");
    assert!((scattered.0 - run.0).abs() < 1e-6, "{run:?} {scattered:?}");
}

/// A blob resting on the ground keeps its area and its footing: the area stage settles after
/// the contacts (`Stage::settle`) and the plane has the last word. At the defaults within
/// 1e-5 of its area and 0.1 mm of the ground; at every projection, 1-32 substeps and 1-4
/// iterations within 5e-4 and on the ground. (Before, the contacts' last word took 1.2e-4 of
/// the area at the defaults.)
#[test]
fn a_blob_on_the_ground_keeps_its_area_and_its_footing() {
    let settled = |projection, substeps, iterations| {
        resting_blob(projection, substeps, iterations, |w, l, spec| {
            let b = scene::blob(w, l.links, l.areas, spec).unwrap();
            (b.area, b.points.collect())
        })
    };
    let (area, sink) = settled(Projection::Xpbd, 8, 2);
    println!(
        "8 x 2: area {area:.1e} off, {:.4} mm into the ground",
        sink * 1e3
    );
    assert!(area < 1e-5 && sink < 1e-4, "{area} {sink}");
    let mut worst = (0.0f32, 0.0f32, String::new());
    for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        for substeps in [1, 2, 4, 8, 16, 32] {
            for iterations in 1..=4 {
                let (area, sink) = settled(projection, substeps, iterations);
                assert!(
                    area < 5e-4 && sink < 1e-4,
                    "{projection:?} {substeps} x {iterations}: area {area}, {sink} m in"
                );
                if area > worst.0 {
                    worst.0 = area;
                    worst.2 = format!("{projection:?} {substeps} x {iterations}");
                }
                worst.1 = worst.1.max(sink);
            }
        }
    }
    println!(
        "sweep: area at worst {:.1e} off ({}), at worst {:.4} mm into the ground",
        worst.0,
        worst.2,
        worst.1 * 1e3
    );
}

#[test]
fn a_point_rests_on_a_side_a_hundred_thousand_radii_long() {
    // A pinned slab 1 km long and 1 m thick, tilted 0.3 rad, and a ball of radius 5 mm
    // dropped onto its top side 317 m from the origin, where f32 coordinates are 3e-5 m
    // apart: 2e5 of its radii along the side. The contact test that clears a point
    // farther than its radius and 0.4 % from a side must not clear it while it touches.
    let (mut w, l) = world(WorldConfig::default());
    let (c, s) = (0.3f32.cos(), 0.3f32.sin());
    let at = |x: f32, y: f32| vec2(c * x - s * y, s * x + c * y);
    let corners = [(-500.0, -1.0), (500.0, -1.0), (500.0, 0.0), (-500.0, 0.0)];
    let first = w.points().len();
    for (x, y) in corners {
        w.add_point(Point::new(at(x, y)).pinned().with_radius(0.005))
            .unwrap();
    }
    let rough = Material::default().with_friction(1.0, 1.0).unwrap();
    l.add_body(&mut w, Outline::Closed, first..first + 4, rough)
        .unwrap();
    let r = 0.005;
    let p = w
        .add_point(Point::new(at(317.0, 0.05)).with_radius(r))
        .unwrap();
    l.add_body(&mut w, Outline::Points, p..p + 1, rough)
        .unwrap();
    // The ball's height over the top side's line (its outward normal is the tilted +y),
    // less the two radii, in f64.
    let gap = |w: &World| {
        let q = w.points().position(p).unwrap();
        let (x, y) = (q.x as f64, q.y as f64);
        -(s as f64) * x + (c as f64) * y - 2.0 * r as f64
    };
    let mut deepest = 0.0f64;
    for _ in 0..120 {
        w.step(DT).unwrap();
        deepest = deepest.min(gap(&w));
    }
    // It landed (it falls 4.5 cm in about 0.1 s) and stays on the side, in by no more
    // than a few of the side's round-offs: a contact cleared while touching would let it
    // sink by 0.4 % of the radius and more each substep, or fall through.
    assert!(gap(&w).abs() < 1e-4, "at rest on the side: gap {}", gap(&w));
    assert!(deepest > -1e-4, "deepest {deepest} m into the side");
}
