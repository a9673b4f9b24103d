//! The constraint catalogue against its references: a bent beam against Euler-Bernoulli, a
//! slack rope against free fall and a rigid link, a balloon against the ideal gas law, a
//! shape-matched block against its rest shape, a tearing rope against its threshold, and
//! drag handles; each with sleeping.

use std::ops::Range;

use verlet::prelude::*;

const DT: f32 = 1.0 / 60.0;
const G: f32 = 9.81;

fn world(config: WorldConfig) -> World {
    World::new(config).unwrap()
}

/// A world without gravity, damped at 3/s: bodies settle where their own forces balance.
fn floating() -> World {
    world(WorldConfig {
        gravity: Vec2::zeros(),
        damping: Damping::from_rate(3.0).unwrap(),
        ..Default::default()
    })
}

fn position(w: &World, i: usize) -> Vec2 {
    w.points().position(i).unwrap()
}

#[test]
fn a_beams_tip_deflection_under_gravity_matches_euler_bernoulli() {
    use verlet::reference::{Settings, cantilever};
    for (substeps, iterations) in [(8, 2), (1, 1), (32, 4)] {
        for projection in [Projection::Xpbd, Projection::Shake] {
            let s = Settings::new(projection, substeps, iterations).with_solver(LinkSolver::Direct);
            let error = cantilever(&s, 8.0).error;
            println!(
                "{projection:?} {substeps} x {iterations}: tip sag {error:.2e} off Euler-Bernoulli"
            );
            assert!(
                error < 0.05,
                "{projection:?} {substeps} x {iterations}: {error}"
            );
        }
    }
}

/// The angle between the segments meeting at point `j`, in rad.
fn turn_at(w: &World, j: usize) -> f32 {
    let (a, b, c) = (position(w, j - 1), position(w, j), position(w, j + 1));
    let (u, v) = (b - a, c - b);
    (u.x * v.y - u.y * v.x).atan2(u.dot(&v))
}

#[test]
fn a_curved_beam_returns_to_its_rest_angle_after_a_push() {
    for rod in [false, true] {
        for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
            let mut w = world(WorldConfig {
                gravity: Vec2::zeros(),
                damping: Damping::from_rate(2.0).unwrap(),
                ..Default::default()
            });
            // An arc of 20 points, clamped at its first two, each segment turned 0.05 rad
            // from the last.
            let (n, s, turn) = (20, 0.05f32, 0.05f32);
            let (mut at, mut heading) = (vec2(0.0, 0.0), 0.0f32);
            let mut pts = Vec::new();
            for k in 0..n {
                let p = Point::new(at).with_mass(0.01);
                pts.push(if k < 2 { p.pinned() } else { p });
                at += vec2(heading.cos(), heading.sin()) * s;
                heading += if k == 0 { 0.0 } else { turn };
            }
            let range = w.add_points(&pts).unwrap();
            let bend = Bend::rigid().with_compliance(0.02).with_stiffness(0.5);
            if rod {
                let rods = w.add_stage(Rods::new(projection)).unwrap();
                w.edit_stage(rods, |r, p| r.add(p, range.clone(), Link::rigid(), bend))
                    .unwrap();
            } else {
                let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
                let bends = w.add_stage(BendConstraints::new(projection)).unwrap();
                w.edit_stage(links, |d, p| {
                    d.add_all(p, (1..n).map(|k| (k - 1, k, Link::rigid())))
                })
                .unwrap();
                w.edit_stage(bends, |b, p| b.add_chain(p, range.clone(), bend))
                    .unwrap();
            }
            let worst_off = |w: &World| {
                (2..n - 1)
                    .map(|j| (turn_at(w, j) - turn).abs() / turn)
                    .fold(0.0, f32::max)
            };
            assert!(worst_off(&w) < 1e-3, "built at rest");
            // A sideways push on the tip.
            w.set_velocity(n - 1, vec2(0.0, -2.0)).unwrap();
            let mut bent = 0.0f32;
            for frame in 0..(6.0 / DT) as usize {
                w.step(DT).unwrap();
                if frame < 30 {
                    bent = bent.max(worst_off(&w));
                }
            }
            let off = worst_off(&w);
            println!(
                "rod {rod}, {projection:?}: bent {bent:.3} of the rest angle, back within {off:.2e}"
            );
            // A PBD rod takes its whole Newton step at any stiffness below 1 within a few
            // iterations: it is rigid, and the push turns it whole.
            if !(rod && projection == Projection::Pbd) {
                assert!(bent > 0.05, "the push bent the beam");
            }
            assert!(
                off < 0.01,
                "rod {rod}, {projection:?}: {off} of the rest angle off"
            );
        }
    }
}

#[test]
fn a_slack_rope_exerts_no_force_until_taut_then_holds_like_a_rigid_link() {
    let mut w = world(WorldConfig::default());
    let anchor = w.add_point(Point::new(vec2(0.0, 0.0)).pinned()).unwrap();
    let weight = w
        .add_point(Point::new(vec2(0.3, -0.2)).with_mass(2.0))
        .unwrap();
    let ropes = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    w.edit_stage(ropes, |r, p| r.add(p, anchor, weight, Limit::max(1.0)))
        .unwrap();
    // Slack, the weight falls freely, y(t) = -0.2 - g t^2 / 2, and the rope holds nothing.
    let mut t = 0.0f32;
    loop {
        w.step(DT).unwrap();
        t += DT;
        let p = position(&w, weight);
        if p.norm() > 0.95 {
            break;
        }
        let free = -0.2 - 0.5 * G * t * t;
        assert!((p.y - free).abs() < 1e-5, "t {t}: {p:?}");
        assert_eq!(w.stage(ropes).unwrap().force(0), Some(0.0), "t {t}");
        assert!((p.x - 0.3).abs() < 1e-6);
    }
    // Taut: it never stretches, and once at rest it carries the weight.
    w.set_damping(Damping::from_rate(1.0).unwrap());
    let mut longest = 0.0f32;
    for _ in 0..(10.0 / DT) as usize {
        w.step(DT).unwrap();
        longest = longest.max(position(&w, weight).norm());
    }
    let force = w.stage(ropes).unwrap().force(0).unwrap();
    println!("longest {longest:.7} m, force {force:.4} N");
    assert!(longest < 1.0 + 1e-4, "{longest}");
    assert!((force / (2.0 * G) - 1.0).abs() < 0.01, "{force} N");
    assert!((position(&w, weight) - vec2(0.0, -1.0)).norm() < 0.01);
}

#[test]
fn a_spacer_only_pushes() {
    let mut w = world(WorldConfig {
        gravity: Vec2::zeros(),
        ..Default::default()
    });
    let a = w.add_point(Point::new(vec2(0.0, 0.0))).unwrap();
    let b = w
        .add_point(Point::new(vec2(0.5, 0.0)).with_velocity(vec2(-1.0, 0.0)))
        .unwrap();
    let spacers = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    w.edit_stage(spacers, |s, p| s.add(p, a, b, Limit::min(0.3)))
        .unwrap();
    let mut closest = f32::MAX;
    for _ in 0..60 {
        w.step(DT).unwrap();
        closest = closest.min((position(&w, b) - position(&w, a)).norm());
    }
    // Pushed apart at 0.3 m, the pair moves on with the momentum it had and never pulls.
    assert!(closest > 0.3 - 1e-4, "{closest}");
    let p = w.points();
    let momentum = p.velocity(a).unwrap() + p.velocity(b).unwrap();
    assert!((momentum - vec2(-1.0, 0.0)).norm() < 1e-4, "{momentum:?}");
    assert!(p.velocity(a).unwrap().x < -0.4, "the spacer pushed a along");
}

/// A ring of `n` points of radius `r` around the origin, 0.01 kg each.
fn ring(w: &mut World, n: usize, r: f32) -> Range<usize> {
    let pts: Vec<Point> = (0..n)
        .map(|k| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            Point::new(vec2(a.cos(), a.sin()) * r).with_mass(0.01)
        })
        .collect();
    w.add_points(&pts).unwrap()
}

#[test]
fn a_balloons_area_follows_n_r_t_over_p_as_its_amount_changes() {
    let mut w = floating();
    let (n, r) = (32, 0.3f32);
    let skin = ring(&mut w, n, r);
    // A slack skin, free to grow to 1.6 times its circumference: the gas alone sets the
    // area, where its pressure meets the ambient one.
    let side = 2.0 * r * (std::f32::consts::PI / n as f32).sin();
    let links = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    w.edit_stage(links, |l, p| {
        l.add_all(p, (0..n).map(|k| (k, (k + 1) % n, Limit::max(1.6 * side))))
    })
    .unwrap();
    let balloons = w.add_stage(Balloons::new()).unwrap();
    let (temperature, ambient) = (300.0, 1000.0);
    let area0 = std::f32::consts::PI * r * r * (1.0 - 0.0064); // about the 32-gon's
    let amount = Gas::amount_for(area0, temperature, ambient);
    let gas = Gas::new(amount, temperature).with_ambient(ambient);
    let k = w
        .edit_stage(balloons, |b, p| b.add(p, skin.clone(), gas))
        .unwrap();
    for factor in [1.0, 1.8, 0.6, 1.3] {
        w.edit_stage(balloons, |b, _| b.set_amount(k, amount * factor))
            .unwrap();
        for _ in 0..(4.0 / DT) as usize {
            w.step(DT).unwrap();
        }
        let b = w.stage(balloons).unwrap();
        let area = b.area(w.points(), k).unwrap();
        let expected =
            amount * factor * verlet::constraints::gas::GAS_CONSTANT * temperature / ambient;
        let pressure = b.gas_pressure(w.points(), k).unwrap();
        println!("amount x{factor}: area {area:.5} m^2, n R T / P {expected:.5}, P {pressure:.2}");
        assert!(
            (area / expected - 1.0).abs() < 0.01,
            "x{factor}: {area} against {expected}"
        );
    }
}

#[test]
fn a_balloon_with_an_elastic_skin_settles_where_laplaces_law_holds() {
    // A 24-gon of radius 0.2 m in a skin of links of compliance 2 mm/N, in a vacuum. In
    // equilibrium each link's tension T = (s - s0) / c balances the gas on its corners:
    // P s cos(pi/n) = 2 T sin(pi/n) with P = n R T / A, solved here for the radius.
    let (n, r, c) = (24usize, 0.2f32, 2e-3f32);
    let gas = Gas::new(0.001, 300.0);
    let s0 = 2.0 * r * (std::f32::consts::PI / n as f32).sin();
    let (nf, pi) = (n as f64, std::f64::consts::PI);
    let balance = |radius: f64| {
        let area = 0.5 * nf * radius * radius * (2.0 * pi / nf).sin();
        let side = 2.0 * radius * (pi / nf).sin();
        let tension = (side - s0 as f64) / c as f64;
        gas.energy() as f64 / area * side * (pi / nf).cos() - 2.0 * tension * (pi / nf).sin()
    };
    let (mut lo, mut hi) = (r as f64, 10.0 * r as f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if balance(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let expected = (0.5 * nf * lo * lo * (2.0 * pi / nf).sin()) as f32;
    let mut w = floating();
    let skin = ring(&mut w, n, r);
    // The gas is a force the skin holds: its stage goes first, so that the skin has the
    // last word in each iteration.
    let balloons = w.add_stage(Balloons::new()).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, p| {
        let link = Link::rigid().with_compliance(c);
        d.add_all(p, (0..n).map(|k| (k, (k + 1) % n, link)))
    })
    .unwrap();
    let k = w.edit_stage(balloons, |b, p| b.add(p, skin, gas)).unwrap();
    for _ in 0..(5.0 / DT) as usize {
        w.step(DT).unwrap();
    }
    let b = w.stage(balloons).unwrap();
    let area = b.area(w.points(), k).unwrap();
    println!("area {area:.5} m^2, Laplace's law {expected:.5} m^2");
    assert!(
        (area / expected - 1.0).abs() < 0.01,
        "{area} against {expected}"
    );
    let pressure = b.gas_pressure(w.points(), k).unwrap();
    assert!((pressure * area / gas.energy() - 1.0).abs() < 1e-5);
}

#[test]
fn a_shape_matched_block_returns_to_its_rest_shape_after_a_hit() {
    for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        let mut w = world(WorldConfig {
            gravity: Vec2::zeros(),
            ..Default::default()
        });
        let (cols, rows, s, mass) = (6, 5, 0.1f32, 0.05f32);
        let pts: Vec<Point> = (0..cols * rows)
            .map(|k| Point::new(vec2((k % cols) as f32, (k / cols) as f32) * s).with_mass(mass))
            .collect();
        let block = w.add_points(&pts).unwrap();
        let shapes = w.add_stage(ShapeMatching::new(projection)).unwrap();
        let shape = Match::with_frequency(4.0).with_stiffness(0.05);
        let k = w
            .edit_stage(shapes, |m, p| m.add(p, block.clone(), shape))
            .unwrap();
        // A hit on one corner: 0.5 kg m/s.
        let hit = vec2(-0.5, 0.2);
        w.apply_impulse(block.end - 1, hit).unwrap();
        let size = s * (cols - 1) as f32;
        let mut dented = 0.0f32;
        for _ in 0..30 {
            w.step(DT).unwrap();
            let d = w.stage(shapes).unwrap().deviation(w.points(), k).unwrap();
            dented = dented.max(d / size);
        }
        // Undamped so far: the hit's momentum is all there, carried by the whole block.
        let p = w.points();
        let momentum = block
            .clone()
            .map(|i| p.velocity(i).unwrap() * mass)
            .fold(Vec2::zeros(), |a, b| a + b);
        println!(
            "{projection:?}: momentum off by {:.2e}",
            (momentum - hit).norm()
        );
        assert!(
            (momentum - hit).norm() < 1e-3 * hit.norm(),
            "{projection:?}: {momentum:?}"
        );
        w.set_damping(Damping::from_rate(2.0).unwrap());
        for _ in 0..(5.0 / DT) as usize {
            w.step(DT).unwrap();
        }
        let off = w.stage(shapes).unwrap().deviation(w.points(), k).unwrap() / size;
        println!("{projection:?}: dented {dented:.3} of its size, back within {off:.2e}");
        assert!(dented > 0.005, "the hit dented the block: {dented}");
        assert!(off < 0.01, "{projection:?}: {off}");
    }
}

#[test]
fn a_rope_tears_at_its_threshold_and_its_pieces_fall_freely() {
    let mut w = world(WorldConfig::default());
    let n = 10;
    let (mass, threshold) = (0.05f32, 20.0f32);
    let pts: Vec<Point> = (0..=n)
        .map(|k| {
            let p = Point::new(vec2(0.0, -0.1 * k as f32)).with_mass(mass);
            if k == 0 { p.pinned() } else { p }
        })
        .collect();
    let rope = w.add_points(&pts).unwrap();
    let links = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    let limit = Limit::exact(0.1).breaking_at(threshold);
    w.edit_stage(links, |l, p| {
        l.add_all(p, (0..n).map(|k| (k, k + 1, limit)))
    })
    .unwrap();
    // Settle, then pull the end down with a force growing at 10 N/s.
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let end = rope.end - 1;
    let weight = n as f32 * mass * G;
    let (mut pull, mut broke) = (0.0f32, None);
    for _ in 0..(3.0 / DT) as usize {
        pull += 10.0 * DT;
        w.apply_force(end, vec2(0.0, -pull)).unwrap();
        w.step(DT).unwrap();
        let l = w.stage(links).unwrap();
        if let Some(b) = l.broken().first() {
            broke = Some((*b, pull));
            assert_eq!(l.broken().len(), 1, "one link breaks");
            break;
        }
    }
    let (event, pull) = broke.expect("the rope tore");
    // The top link carries the rope's weight and the pull.
    let load = weight + pull;
    println!(
        "link {} broke at {:.3} N (its threshold {threshold} N), under a load of {load:.3} N",
        event.link, event.force
    );
    assert_eq!(
        event.link, 0,
        "the top link, which carries the most, breaks"
    );
    assert!((event.force / threshold - 1.0).abs() < 0.05, "{event:?}");
    assert!((load / threshold - 1.0).abs() < 0.05, "load {load} N");
    // The rest of the rope falls freely: its centre of mass accelerates at g.
    let piece = rope.start + 1..rope.end;
    let centre = |w: &World| w.points().centroid(piece.clone()).unwrap();
    let (y0, v0) = (centre(&w).y, {
        let p = w.points();
        piece.clone().map(|i| p.velocity(i).unwrap().y).sum::<f32>() / n as f32
    });
    let frames = 30;
    for _ in 0..frames {
        w.step(DT).unwrap();
    }
    let t = frames as f32 * DT;
    let fallen = centre(&w).y - y0;
    let free = v0 * t - 0.5 * G * t * t;
    println!("fell {fallen:.5} m in {t} s; free fall {free:.5} m");
    assert!(
        (fallen / free - 1.0).abs() < 0.01,
        "{fallen} against {free}"
    );
    let l = w.stage(links).unwrap();
    assert!(l.broken().is_empty(), "events last one step");
    assert_eq!(l.broken_count(), 1);
}

#[test]
fn a_drag_handle_pulls_with_the_force_its_compliance_gives() {
    let mut w = world(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        ..Default::default()
    });
    let p = w
        .add_point(Point::new(vec2(0.0, 0.0)).with_mass(0.5))
        .unwrap();
    let handles = w.add_stage(Handles::new(Projection::Xpbd)).unwrap();
    let compliance = 1e-3;
    let h = w
        .edit_stage(handles, |s, pts| {
            s.grab(pts, p, vec2(0.0, 0.0), Handle::with_compliance(compliance))
        })
        .unwrap();
    // Dragged 1 m to the right over a second, then held there.
    for frame in 1..=180 {
        let x = (frame as f32 / 60.0).min(1.0);
        w.edit_stage(handles, |s, _| s.set_target(h, vec2(x, 0.0)))
            .unwrap();
        w.step(DT).unwrap();
    }
    // At rest the spring carries the weight: it hangs m g c below the target.
    let at = position(&w, p);
    let force = w.stage(handles).unwrap().force(h).unwrap();
    println!("at {at:?}, force {force:?}");
    assert!(
        (at - vec2(1.0, -0.5 * G * compliance)).norm() < 1e-4,
        "{at:?}"
    );
    assert!(
        (force - vec2(0.0, 0.5 * G)).norm() < 0.01 * 0.5 * G,
        "{force:?}"
    );
    w.edit_stage(handles, |s, _| s.release(h)).unwrap();
    w.step(DT).unwrap();
    assert!(
        w.points().velocity(p).unwrap().y < 0.0,
        "released, it falls"
    );
}

#[test]
fn a_handle_moved_wakes_the_sleeping_body_it_holds_and_a_tear_splits_a_body() {
    let mut w = world(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep::default()),
        ..Default::default()
    });
    // Two ropes hung from pins, one held by a handle at its end.
    let ropes = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    let handles = w.add_stage(Handles::new(Projection::Xpbd)).unwrap();
    let mut ends = Vec::new();
    for x in [0.0f32, 1.0] {
        let pts: Vec<Point> = (0..5)
            .map(|k| {
                let p = Point::new(vec2(x, -0.1 * k as f32)).with_mass(0.05);
                if k == 0 { p.pinned() } else { p }
            })
            .collect();
        let r = w.add_points(&pts).unwrap();
        let limit = Limit::exact(0.1).breaking_at(50.0);
        w.edit_stage(ropes, |l, p| {
            l.add_all(p, (r.start..r.end - 1).map(|k| (k, k + 1, limit)))
        })
        .unwrap();
        ends.push(r.end - 1);
    }
    let end = ends[0];
    let at = position(&w, end);
    let h = w
        .edit_stage(handles, |s, p| {
            s.grab(p, end, at, Handle::with_compliance(1e-3))
        })
        .unwrap();
    for _ in 0..120 {
        w.step(DT).unwrap();
    }
    assert!(w.is_asleep(), "both ropes sleep");
    let islands = w.islands();
    w.edit_stage(handles, |s, _| s.set_target(h, vec2(0.2, -0.4)))
        .unwrap();
    assert_eq!(
        w.is_point_asleep(end),
        Some(false),
        "moving the handle woke its rope"
    );
    assert_eq!(w.is_point_asleep(ends[1]), Some(true), "and only its rope");
    // Yank it down hard enough to tear it.
    w.edit_stage(handles, |s, _| s.set_target(h, vec2(0.2, -3.0)))
        .unwrap();
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    assert!(w.stage(ropes).unwrap().broken_count() >= 1);
    assert!(w.islands() > islands, "the torn rope is two bodies");
}

/// Every kind in one world, settled on the ground.
fn catalogue_world(threads: u32) -> (World, StageHandle<Balloons>, usize, Range<usize>) {
    let mut w = world(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep::default()),
        ..Default::default()
    });
    w.set_threads(threads).unwrap();
    let balloons = w.add_stage(Balloons::new()).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    // The balloon's skin by colour: in insertion order, the bias of the sweep rolls a free
    // ring resting on a floor with friction along it (see `tests/bodies.rs`).
    w.edit_stage(l.links, |d, _| d.set_solver(LinkSolver::Coloured))
        .unwrap();
    l.add_ground(&mut w, 0.0, Material::new(0.5).unwrap())
        .unwrap();
    let limits = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    let rods = w.add_stage(Rods::new(Projection::Xpbd)).unwrap();
    let shapes = w.add_stage(ShapeMatching::new(Projection::Xpbd)).unwrap();
    let bend = Bend::rigid().with_compliance(1e-2);
    scene::stiff_rope(
        &mut w,
        rods,
        &RopeSpec::new(vec2(-2.0, 1.5), vec2(-1.0, 1.5), 10),
        bend,
    )
    .unwrap();
    let slack: Vec<Point> = (0..6)
        .map(|k| {
            let p = Point::new(vec2(-0.5 + 0.05 * k as f32, 1.0)).with_mass(0.05);
            if k == 0 { p.pinned() } else { p }
        })
        .collect();
    let r = w.add_points(&slack).unwrap();
    w.edit_stage(limits, |s, p| {
        s.add_all(
            p,
            (r.start..r.end - 1).map(|k| (k, k + 1, Limit::max(0.08))),
        )
    })
    .unwrap();
    let b = scene::balloon(
        &mut w,
        balloons,
        l.links,
        &scene::BalloonSpec::new(vec2(0.8, 0.31), 0.3, 24),
    )
    .unwrap();
    let jelly = scene::jelly(
        &mut w,
        shapes,
        &scene::JellySpec {
            cluster: Some(2),
            point_radius: 0.01,
            ..scene::JellySpec::new(vec2(2.0, 0.01), 5, 4)
        },
    )
    .unwrap();
    (w, balloons, b.balloon, jelly.points)
}

#[test]
fn every_kind_sleeps_at_rest_and_a_pumped_balloon_wakes_alone() {
    let (mut w, balloons, b, jelly) = catalogue_world(1);
    for _ in 0..(12.0 / DT) as usize {
        w.step(DT).unwrap();
    }
    let awake: Vec<usize> = (0..w.points().len())
        .filter(|&i| w.is_point_asleep(i) == Some(false))
        .collect();
    assert!(awake.is_empty(), "awake: {awake:?}");
    let amount = w.stage(balloons).unwrap().gas(b).unwrap().amount;
    w.edit_stage(balloons, |s, _| s.set_amount(b, 1.5 * amount))
        .unwrap();
    let ring: Vec<usize> = w.stage(balloons).unwrap().polygon(b).unwrap().collect();
    assert_eq!(w.is_point_asleep(ring[0]), Some(false), "the balloon woke");
    assert_eq!(
        w.is_point_asleep(jelly.start),
        Some(true),
        "the jelly sleeps on"
    );
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    let area = w.stage(balloons).unwrap().area(w.points(), b).unwrap();
    assert!(area > 0.3 * 0.3 * 3.0, "it grew: {area}");
}

#[test]
fn the_catalogue_gives_the_same_bits_on_any_number_of_threads() {
    let run = |threads| {
        let (mut w, ..) = catalogue_world(threads);
        // A 192 x 192 cloth that tears under its own weight: 36,864 more points, past the
        // world's parallel threshold, so two threads really share the step.
        let limits = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
        let spec = ClothSpec {
            spacing: 0.02,
            point_mass: 0.002,
            ..ClothSpec::new(vec2(4.0, 6.0), 192, 192)
        };
        scene::tearable_cloth(&mut w, limits, &spec, 2.0).unwrap();
        for _ in 0..40 {
            w.step(DT).unwrap();
        }
        assert!(
            w.stage(limits).unwrap().broken_count() > 0,
            "the cloth tore"
        );
        w.points()
            .positions()
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect::<Vec<u32>>()
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn a_balloon_crushed_flat_opens_again() {
    // A 16-point balloon whose points lie on a line: zero area, a pressure only the floor
    // of its area keeps finite.
    let mut w = floating();
    let n = 16;
    let flat: Vec<Point> = (0..n)
        .map(|k| {
            let x = if k < n / 2 { k } else { n - k } as f32 * 0.04;
            Point::new(vec2(x, 1e-4 * (k % 2) as f32)).with_mass(0.01)
        })
        .collect();
    let ring = w.add_points(&flat).unwrap();
    let balloons = w.add_stage(Balloons::new()).unwrap();
    let links = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    w.edit_stage(links, |l, p| {
        l.add_all(p, (0..n).map(|k| (k, (k + 1) % n, Limit::max(0.1))))
    })
    .unwrap();
    let gas = Gas::new(Gas::amount_for(0.05, 300.0, 100.0), 300.0).with_ambient(100.0);
    let k = w
        .edit_stage(balloons, |b, p| b.add(p, ring.clone(), gas))
        .unwrap();
    let area_of = |w: &World| {
        w.stage(balloons)
            .unwrap()
            .area(w.points(), k)
            .unwrap()
            .abs()
    };
    let (mut peak, mut opened) = (0.0f32, None);
    for frame in 0..(3.0 / DT) as usize {
        w.step(DT).unwrap();
        assert_eq!(w.stats().repaired_points, 0);
        let area = area_of(&w);
        peak = peak.max(area);
        if opened.is_none() && area > 0.9 * 0.05 {
            opened = Some(frame + 1);
        }
    }
    let area = area_of(&w);
    println!("opened to 90 % in {opened:?} frames, peak {peak:.4} m^2, {area:.4} m^2 after 3 s");
    assert!(opened.is_some_and(|f| f <= 10), "it opened: {opened:?}");
    // The gas's energy is unbounded as its area goes to zero; the limited step lets out a
    // finite share of it, which carries the skin past the gas's area once.
    assert!(
        peak < 2.0 * 0.05,
        "without being flung far past its gas's area: {peak}"
    );
    assert!(
        (area / 0.05 - 1.0).abs() < 0.01,
        "and settled at it: {area}"
    );
}

#[test]
fn every_kind_stays_finite_with_its_points_collapsed_to_one_spot() {
    let (mut w, ..) = catalogue_world(1);
    let handles = w.add_stage(Handles::new(Projection::Xpbd)).unwrap();
    w.edit_stage(handles, |h, p| {
        h.grab(p, 3, vec2(0.0, 0.0), Handle::rigid())
    })
    .unwrap();
    // Every point (pins too) at one spot, at rest: no direction for any constraint.
    for i in 0..w.points().len() {
        w.set_position(i, vec2(0.5, 0.5)).unwrap();
        w.set_velocity(i, Vec2::zeros()).unwrap();
    }
    for _ in 0..60 {
        w.step(DT).unwrap();
        assert_eq!(w.stats().repaired_points, 0);
    }
    let p = w.points();
    assert!((0..p.len()).all(|i| {
        let x = p.position(i).unwrap();
        x.x.is_finite() && x.y.is_finite()
    }));
}
