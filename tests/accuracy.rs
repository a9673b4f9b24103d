//! Accuracy against known answers: the reference problems of `verlet::reference`, each with
//! the bound it must meet. The accuracy bench (`cargo bench --bench accuracy`) sweeps the
//! same problems over substeps, iterations and projections.

use verlet::constraints::{DistanceConstraints, Link, Projection, Solver};
use verlet::math::vec2;
use verlet::prelude::{RopeSpec, World, WorldConfig};
use verlet::reference::*;

#[test]
fn shake_keeps_the_pendulum_period_and_energy_at_one_substep() {
    // The undamped 1 m pendulum released at 30 degrees, 60 Hz, one substep, 60 s.
    let shake = pendulum(
        &Settings::new(Projection::Shake, 1, 2),
        30f32.to_radians(),
        60.0,
    );
    assert!(
        shake.error < 5e-4,
        "period off by {:.4} %",
        100.0 * shake.error
    );
    assert!(
        shake.second < 1e-3,
        "energy strayed by {:.4} % at some frame",
        100.0 * shake.second
    );
    // XPBD, even with 8 substeps, drains most of the swing in the same minute.
    let xpbd = pendulum(
        &Settings::new(Projection::Xpbd, 8, 1),
        30f32.to_radians(),
        60.0,
    );
    assert!(
        xpbd.second > 100.0 * shake.second,
        "XPBD lost {:.1} % of the energy",
        100.0 * xpbd.second
    );
}

#[test]
fn the_heavy_chain_holds_at_100_substeps_with_the_direct_solver() {
    // 20 links of 0.01 m, 1 kg points, a 1e5 kg end mass, 60 Hz, 100 substeps.
    let s = Settings::new(Projection::Xpbd, 100, 1).with_solver(Solver::Direct);
    let o = heavy_chain(&s, 1e5, 3.0);
    assert!(o.error < 1e-2, "stretch {:.3} %", 100.0 * o.error);
    assert!(
        o.second < 1e-2,
        "top-link force off by {:.3} %",
        100.0 * o.second
    );
    // Gauss-Seidel cannot: each substep the end mass gets 1e-5 of the last link's
    // correction, so that link stretches by about 1e5 g h^2 = 2.7 cm, nearly three lengths.
    let gs = heavy_chain(&Settings::new(Projection::Xpbd, 100, 1), 1e5, 3.0);
    assert!(
        gs.error > 1.0,
        "Gauss-Seidel stretch {:.1} %",
        100.0 * gs.error
    );
}

#[test]
fn a_light_chain_holding_1000_times_its_mass_stays_inextensible_with_the_direct_solver() {
    let o = heavy_chain(
        &Settings::new(Projection::Xpbd, 1, 2).with_solver(Solver::Direct),
        1e3,
        3.0,
    );
    assert!(o.error < 1e-3, "stretch {:.4} %", 100.0 * o.error);
    assert!(
        o.second < 1e-3,
        "top-link force off by {:.4} %",
        100.0 * o.second
    );
}

#[test]
fn a_rigid_pbd_chain_is_stepped_until_it_holds_as_xpbd_is() {
    // PBD's stiffness is defined per step, so a soft PBD chain takes one Newton step per
    // iteration; a rigid one (stiffness 1) has nothing to soften and is solved exactly.
    let o = heavy_chain(
        &Settings::new(Projection::Pbd, 1, 1).with_solver(Solver::Direct),
        1e3,
        3.0,
    );
    assert!(o.error < 1e-3, "stretch {:.4} %", 100.0 * o.error);
}

#[test]
fn more_iterations_never_stretch_a_chain_more() {
    // The heavy chain (1:1000) at one substep in insertion order, PBD and XPBD, and the
    // 128-link chain swinging from 20 degrees with SHAKE: each added iteration leaves it
    // stretched less (the non-monotone cases were SHAKE's sideways overshoot along
    // directions turned far within the substep; see `SHAKE_MIN_COS` in
    // verlet-constraints' distance module).
    for projection in [Projection::Pbd, Projection::Xpbd] {
        let stretch: Vec<f64> = (1..=8)
            .map(|it| heavy_chain(&Settings::new(projection, 1, it), 1e3, 2.0).error)
            .collect();
        for k in 1..stretch.len() {
            assert!(
                stretch[k] <= stretch[k - 1],
                "{projection:?}: {} iterations {:.3}, {} iterations {:.3}",
                k,
                stretch[k - 1],
                k + 1,
                stretch[k]
            );
        }
    }
    let swing = |iterations: u32| {
        let config = WorldConfig {
            substeps: 1,
            iterations,
            ..WorldConfig::default()
        };
        let mut w = World::new(config).unwrap();
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Shake))
            .unwrap();
        w.edit_stage(links, |d, _| d.set_solver(Solver::GaussSeidel))
            .unwrap();
        curtain(&mut w, links, (1, 128), CurtainStart::Sheared).unwrap();
        (0..120)
            .map(|_| {
                w.step(1.0 / 60.0).unwrap();
                max_strain(&w, links)
            })
            .fold(0.0f32, f32::max)
    };
    let strain: Vec<f32> = (1..=4).map(swing).collect();
    for k in 1..strain.len() {
        assert!(
            strain[k] <= strain[k - 1],
            "SHAKE, iterations 1 to 4: {strain:?}"
        );
    }
}

#[test]
fn a_spring_oscillates_at_sqrt_k_over_m() {
    // k = 100 N/m on 1 kg: omega = 10 rad/s, as a link of compliance 1e-2 m/N.
    for (substeps, iterations) in [(8, 2), (1, 1)] {
        let o = spring(
            &Settings::new(Projection::Xpbd, substeps, iterations),
            100.0,
            10.0,
        );
        assert!(
            o.error < 1e-2,
            "{substeps}x{iterations}: frequency off by {:.3} %",
            100.0 * o.error
        );
    }
}

#[test]
fn compliance_means_the_same_stiffness_at_any_rate_and_iteration_count() {
    let exact = 1e-3 * 0.1 * 9.81 * 55.0; // compliance * m g * (1 + 2 + ... + 10)
    let at = |iterations, hz| {
        compliant_rope_stretch(&Settings::new(Projection::Xpbd, 8, iterations).at(hz), 1e-3)
    };
    let (few, many) = (at(4, 60.0), at(32, 60.0));
    assert!(
        (few / many - 1.0).abs() < 1e-2,
        "4 iterations {few} m, 32 iterations {many} m"
    );
    let (slow, fast) = (at(4, 30.0), at(4, 240.0));
    assert!(
        (slow / fast - 1.0).abs() < 1e-2,
        "30 Hz {slow} m, 240 Hz {fast} m"
    );
    for s in [few, many, slow, fast] {
        assert!(
            (s / exact - 1.0).abs() < 1e-2,
            "stretch {s} m against Hooke's {exact} m"
        );
    }
}

#[test]
fn a_rope_1_km_from_the_origin_swings_like_the_same_rope_at_the_origin() {
    let s = Settings::new(Projection::Xpbd, 8, 2);
    let near = rope_trajectory(&s, RopeStart::Horizontal, vec2(0.0, 0.0), 10.0, 1).0;
    let far = rope_trajectory(&s, RopeStart::Horizontal, vec2(1000.0, 0.0), 10.0, 1).0;
    // Positions at 1 km are reported on the f32 grid of 61 um; the bound asked for is 1 mm.
    let worst = near.max_distance(&far);
    assert!(
        worst < 1e-4,
        "the far rope strayed {worst:e} m from the near one within 10 s"
    );
}

#[test]
fn the_f64_reference_rope_is_converged() {
    let a = converged_rope(RopeStart::Horizontal, 1.0, 2048);
    let b = converged_rope(RopeStart::Horizontal, 1.0, 4096);
    assert!(a.rms_distance(&b) < 1e-6, "{:e} m", a.rms_distance(&b));
}

#[test]
fn shake_converges_at_second_order_and_xpbd_at_first() {
    let reference = converged_rope(RopeStart::Horizontal, 1.0, 4096);
    let err = |p, substeps| {
        let s = Settings::new(p, substeps, 2).with_solver(Solver::Direct);
        rope(&s, RopeStart::Horizontal, 1.0, &reference).error
    };
    let (s2, s4) = (err(Projection::Shake, 2), err(Projection::Shake, 4));
    let (x8, x16) = (err(Projection::Xpbd, 8), err(Projection::Xpbd, 16));
    assert!(
        s2 / s4 > 3.0,
        "SHAKE: halving h cut the error {:.2}x ({s2:e} -> {s4:e})",
        s2 / s4
    );
    assert!(
        (1.5..2.5).contains(&(x8 / x16)),
        "XPBD: {:.2}x ({x8:e} -> {x16:e})",
        x8 / x16
    );
    assert!(
        s4 < x16 / 10.0,
        "SHAKE at 4 substeps ({s4:e} m) beats XPBD at 16 ({x16:e} m)"
    );
}

#[test]
fn a_blob_at_rest_keeps_its_area() {
    let o = blob_at_rest(&Settings::new(Projection::Xpbd, 8, 2), 3.0);
    assert!(o.error < 1e-3, "area strayed by {:.4} %", 100.0 * o.error);
}

#[test]
fn free_fall_is_exact_in_every_projection() {
    for p in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        for substeps in [1, 3, 8] {
            // Exact but for f32 rounding: up to 960 substeps of velocity roundings of about
            // 1e-6 m/s random-walk to a few 1e-5 m over a 10 m arc.
            let o = free_fall_error(&Settings::new(p, substeps, 2));
            assert!(o.error < 1e-4, "{p:?} x{substeps}: {:e} m", o.error);
        }
    }
}

#[test]
fn ik_reaches_its_target_in_every_projection() {
    // CCD turns links by large angles inside a substep; SHAKE's start-of-substep directions
    // are then stale and it converges more slowly (see docs/ACCURACY.md), so its bound is
    // looser.
    for (p, bound) in [
        (Projection::Pbd, 2e-3),
        (Projection::Xpbd, 2e-3),
        (Projection::Shake, 2e-2),
    ] {
        let o = ik_reach(&Settings::new(p, 8, 2));
        assert!(
            o.error < bound,
            "{p:?}: tip {:.4} m from the target",
            o.error
        );
    }
}

#[test]
fn the_direct_solver_takes_chains_and_trees_and_refuses_loops() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let pts: Vec<_> = (0..5)
        .map(|k| verlet::Point::new(vec2(k as f32, 0.0)))
        .collect();
    w.add_points(&pts).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, _| d.set_solver(Solver::Direct))
        .unwrap();
    w.edit_stage(links, |d, p| {
        d.add_all(p, [(0, 1, Link::rigid()), (1, 2, Link::rigid())])
    })
    .unwrap();
    w.edit_stage(links, |d, p| d.add(p, 1, 3, Link::rigid()))
        .unwrap(); // a branch
    let ring = w.edit_stage(links, |d, p| d.add(p, 2, 3, Link::rigid()));
    assert!(ring.unwrap_err().to_string().contains("loop"));
    assert_eq!(
        w.stage(links).unwrap().len(),
        3,
        "the refused link was not added"
    );
    // Back to Gauss-Seidel, any topology goes; a set with a loop cannot switch back.
    w.edit_stage(links, |d, _| d.set_solver(Solver::GaussSeidel))
        .unwrap();
    w.edit_stage(links, |d, p| d.add(p, 2, 3, Link::rigid()))
        .unwrap();
    assert!(
        w.edit_stage(links, |d, _| d.set_solver(Solver::Direct))
            .is_err()
    );
    assert_eq!(w.stage(links).unwrap().solver(), Solver::GaussSeidel);
}

/// A pinned trunk of 6 links of 0.05 m, then three branches of 6 links splayed at 37
/// degrees either side of straight down, each ending in a `ratio` kg weight on 0.1 kg
/// points, released at rest; returns the worst relative link stretch over 2 s at 8 substeps
/// of `iterations` iterations.
fn branching_stretch(solver: Solver, ratio: f32, iterations: u32) -> f32 {
    let mut w = World::new(WorldConfig {
        iterations,
        ..Default::default()
    })
    .unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
    let l = 0.05;
    let trunk = RopeSpec {
        point_mass: 0.1,
        ..RopeSpec::new(vec2(0.0, 0.0), vec2(0.0, -6.0 * l), 6)
    };
    let trunk = verlet::scene::rope(&mut w, links, &trunk).unwrap();
    let fork = trunk.points.end - 1;
    let mut ends = Vec::new();
    for dir in [vec2(-0.6, -0.8), vec2(0.0, -1.0), vec2(0.6, -0.8)] {
        let start = w.points().position(fork).unwrap();
        let pts: Vec<_> = (1..=6)
            .map(|k| {
                let m = if k == 6 { ratio } else { 0.1 };
                verlet::Point::new(start + dir * (k as f32 * l)).with_mass(m)
            })
            .collect();
        let r = w.add_points(&pts).unwrap();
        let chain: Vec<_> = std::iter::once(fork).chain(r.clone()).collect();
        let pairs: Vec<_> = chain
            .windows(2)
            .map(|p| (p[0], p[1], Link::rigid()))
            .collect();
        w.edit_stage(links, |d, p| d.add_all(p, pairs)).unwrap();
        ends.push(r.end - 1);
    }
    let mut worst = 0.0f32;
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
        let d = w.stage(links).unwrap();
        for k in 0..d.len() {
            let e = (d.length(w.points(), k).unwrap() / d.rest_length(k).unwrap() - 1.0).abs();
            worst = worst.max(e);
        }
    }
    worst
}

#[test]
fn a_branching_skeleton_with_heavy_weights_stays_inextensible_with_the_direct_solver() {
    // 300 kg on a skeleton of 0.1 kg points: the branches swing in, whipping the light
    // joints. Left half-solved, such a stiff system gains energy; the direct solver steps
    // each tree until it holds, at any iteration count.
    for iterations in [1, 2, 8] {
        let direct = branching_stretch(Solver::Direct, 100.0, iterations);
        assert!(
            direct < 1e-4,
            "direct, {iterations} iterations: links stretched {:.4} %",
            100.0 * direct
        );
    }
    let direct = branching_stretch(Solver::Direct, 100.0, 2);
    let gauss_seidel = branching_stretch(Solver::GaussSeidel, 100.0, 2);
    assert!(
        gauss_seidel > 100.0 * direct,
        "Gauss-Seidel {gauss_seidel} against direct {direct}"
    );
}

#[test]
fn regression_shake_direct_ran_away_when_links_turned_far_in_one_substep() {
    // At one substep per 60 Hz frame the swinging rope's tip turns its links by tens of
    // degrees a step; SHAKE's Newton iterations along the start directions used to diverge
    // from the third iteration on (the rope flew to 66 km at 16 iterations).
    for iterations in [1, 3, 16] {
        let s = Settings::new(Projection::Shake, 1, iterations).with_solver(Solver::Direct);
        let (t, _) = rope_trajectory(&s, RopeStart::Horizontal, vec2(0.0, 0.0), 1.0, 1);
        let reach = t
            .frames
            .iter()
            .flatten()
            .map(|p| p[0].hypot(p[1]))
            .fold(0.0, f64::max);
        assert!(
            reach < 2.0 + 0.02,
            "1x{iterations}: a point got {reach} m from the anchor of a 2 m rope"
        );
    }
}
