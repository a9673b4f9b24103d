//! The mesh solver and the solver the default picks: the one-iteration divergence of
//! insertion-order Gauss-Seidel on a swinging curtain, the mesh solver's stability and
//! stretch on the same curtain, and `Solver::Auto`'s choices.

use verlet::constraints::{DistanceConstraints, Link, Projection, Solver, Tethers};
use verlet::prelude::*;
use verlet::reference::{self, CurtainStart, link_strain, max_strain};
use verlet::{PointStorage, PointsMut};

/// The curtain of `verlet::reference::curtain`, `n` x `n`, on `solver`; sheared, it swings.
fn curtain(n: usize, sheared: bool, solver: Solver) -> (World, StageHandle<DistanceConstraints>) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
    let start = if sheared {
        CurtainStart::Sheared
    } else {
        CurtainStart::Hanging
    };
    reference::curtain(&mut w, links, (n, n), start).unwrap();
    (w, links)
}

/// Steps `frames` frames at 60 Hz; returns the worst strain seen after any frame (infinite
/// if a value stopped being finite) and the points the world repaired.
fn run(w: &mut World, links: StageHandle<DistanceConstraints>, frames: usize) -> (f32, usize) {
    let (mut worst, mut repaired) = (0.0f32, 0);
    for _ in 0..frames {
        w.step(1.0 / 60.0).unwrap();
        repaired += w.stats().repaired_points;
        let s = max_strain(w, links);
        worst = if s.is_finite() {
            worst.max(s)
        } else {
            f32::INFINITY
        };
    }
    (worst, repaired)
}

/// The swinging curtain driven through the distance stage by hand, one forward sweep in
/// insertion order per substep, `substeps` per 60 Hz frame for `frames` frames: the worst
/// strain after any frame (infinite once a value stops being finite).
fn one_forward_sweep_a_substep(n: usize, substeps: u32, frames: usize) -> f32 {
    let (w, links) = curtain(n, true, Solver::GaussSeidel);
    let mut points = w.points().clone();
    let mut set = w.stage(links).unwrap().clone();
    let h = 1.0 / 60.0 / substeps as f32;
    let g = vec2(0.0, -9.81);
    // A context that announces two iterations, solved once: the single forward sweep a set
    // with loops replaces by a forward and a backward one when a substep has one iteration.
    let ctx = StepContext::new(h, substeps, 2, g);
    let mut worst = 0.0f32;
    for step in 0..frames * substeps as usize {
        let h_prev = if step == 0 { 0.0 } else { h };
        verlet::integrate::predict(&mut points, h, h_prev, g, Damping::NONE);
        let mut view = PointsMut::from_slices(PointStorage::slices_mut(&mut points));
        set.begin_substep(&mut view, &ctx);
        set.solve(&mut view, &ctx);
        verlet::integrate::commit(&mut points, h);
        if (step + 1) % substeps as usize == 0 {
            worst = worst.max(link_strain(&set, &points));
        }
    }
    worst
}

#[test]
fn one_forward_sweep_a_substep_diverges_on_a_swinging_curtain_and_the_default_does_not() {
    // The reproduction the mesh solver's docs explain (`verlet_constraints::mesh`): one
    // sweep in insertion order has modes the Verlet feedback amplifies. The issue's
    // curtain, 128 x 128, for 2 s at 2 substeps: driven by hand with one forward sweep a
    // substep, it overflows; through the world at one iteration, where the set sweeps
    // forward and then back, and at two iterations, it stays bounded; the mesh solver
    // holds it.
    let one = one_forward_sweep_a_substep(128, 2, 120);
    assert!(one > 1e6, "one forward sweep: strain {one}");
    for (solver, iterations, bound) in [
        (Solver::GaussSeidel, 1, 20.0),
        (Solver::GaussSeidel, 2, 20.0),
        (Solver::Auto, 1, 0.02),
    ] {
        let (mut w, links) = curtain(128, true, solver);
        w.set_iterations(iterations).unwrap();
        w.set_substeps(2).unwrap();
        let (worst, repaired) = run(&mut w, links, 120);
        let setting = format!("{solver:?} 2 x {iterations}");
        assert!(worst < bound && repaired == 0, "{setting}: strain {worst}");
        eprintln!("{setting}: strain {worst}");
    }
    eprintln!("one forward sweep a substep, 2 substeps: strain {one:e}");
}

#[test]
fn the_mesh_solver_never_diverges_from_one_to_32_substeps() {
    // The sweep the issue asks for, on a 48 x 48 curtain released sheared, for 1 s: no
    // setting of 1 to 32 substeps and 1 or 2 iterations repairs a point or stretches a
    // link to twice its length, and from 4 substeps on the strain stays below 1e-2.
    for substeps in [1, 2, 4, 8, 16, 32] {
        for iterations in [1, 2] {
            let (mut w, links) = curtain(48, true, Solver::Mesh);
            w.set_substeps(substeps).unwrap();
            w.set_iterations(iterations).unwrap();
            let (worst, repaired) = run(&mut w, links, 60);
            let setting = format!("{substeps} x {iterations}");
            assert_eq!(repaired, 0, "{setting}: points repaired");
            assert!(
                worst.is_finite() && worst < 1.0,
                "{setting}: strain {worst}"
            );
            if substeps >= 4 {
                assert!(worst < 1e-2, "{setting}: strain {worst}");
            }
        }
    }
}

#[test]
fn a_curtain_at_rest_hangs_at_its_rest_lengths_with_the_default_solver() {
    // Each column is a chain from a pin, solved exactly: the curtain does not sag, where
    // the coloured solver at the same setting stretches it by tens of per cent.
    let (mut w, links) = curtain(64, false, Solver::Auto);
    w.set_substeps(2).unwrap();
    w.set_iterations(1).unwrap();
    let (mesh, _) = run(&mut w, links, 120);
    assert_eq!(w.stage(links).unwrap().solver_in_use(), Solver::Mesh);
    let (mut w, links) = curtain(64, false, Solver::Coloured);
    w.set_substeps(2).unwrap();
    w.set_iterations(1).unwrap();
    let (coloured, _) = run(&mut w, links, 120);
    assert!(mesh < 1e-4, "mesh: strain {mesh}");
    assert!(coloured > 1000.0 * mesh, "coloured: strain {coloured}");
}

#[test]
fn auto_picks_direct_for_forests_and_mesh_for_loops_and_picks_again() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let pts: Vec<_> = (0..4).map(|k| Point::new(vec2(k as f32, 0.0))).collect();
    w.add_points(&pts).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let in_use = |w: &World| w.stage(links).unwrap().solver_in_use();
    assert_eq!(w.stage(links).unwrap().solver(), Solver::Auto);
    w.edit_stage(links, |d, p| {
        d.add_all(
            p,
            [
                (0, 1, Link::rigid()),
                (1, 2, Link::rigid()),
                (2, 3, Link::rigid()),
            ],
        )
    })
    .unwrap();
    assert_eq!(in_use(&w), Solver::Direct, "a chain");
    w.edit_stage(links, |d, p| d.add(p, 3, 0, Link::rigid()))
        .unwrap();
    assert_eq!(in_use(&w), Solver::Mesh, "a ring");
    w.edit_stage(links, |d, _| {
        d.truncate(3);
        Ok::<_, verlet::constraints::ConstraintError>(())
    })
    .unwrap();
    assert_eq!(in_use(&w), Solver::Direct, "a chain again");
    // Naming a solver keeps it, loops or not; Direct still refuses a loop.
    w.edit_stage(links, |d, _| d.set_solver(Solver::Direct))
        .unwrap();
    let ring = w.edit_stage(links, |d, p| d.add(p, 3, 0, Link::rigid()));
    assert!(ring.is_err());
    assert_eq!(
        w.stage(links).unwrap().len(),
        3,
        "the refused link was not added"
    );
}

#[test]
fn a_mesh_set_takes_edits_and_reports_forces() {
    // A square of four links hanging from one pinned corner: a loop, so the mesh solver.
    let mut w = World::new(WorldConfig {
        damping: Damping::from_rate(4.0).unwrap(),
        ..WorldConfig::default()
    })
    .unwrap();
    let corners = [(0.0, 0.0), (0.5, 0.0), (0.5, -0.5), (0.0, -0.5)];
    for (k, &(x, y)) in corners.iter().enumerate() {
        let p = Point::new(vec2(x, y)).with_mass(1.0);
        w.add_point(if k == 0 { p.pinned() } else { p }).unwrap();
    }
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd).with_forces(true))
        .unwrap();
    w.edit_stage(links, |d, p| {
        d.add_all(p, (0..4).map(|k| (k, (k + 1) % 4, Link::rigid())))
    })
    .unwrap();
    for _ in 0..600 {
        w.step(1.0 / 60.0).unwrap();
    }
    let d = w.stage(links).unwrap();
    assert_eq!(d.solver_in_use(), Solver::Mesh);
    // Hanging from a corner, the square's two links at the pin hold its whole weight,
    // 3 kg g, between them: their vertical components sum to it.
    let p = w.points();
    let up = |k: usize| {
        let (a, b) = d.points(k).unwrap();
        let other = if a == 0 { b } else { a };
        let dir = (p.position(0).unwrap() - p.position(other).unwrap()).normalize();
        d.force(k).unwrap() * dir.y
    };
    let held = up(0) + up(3);
    assert!(
        (held - 3.0 * 9.81).abs() < 0.03 * 3.0 * 9.81,
        "the pin's links hold {held} N"
    );
    // A rest length edited in place reaches the block that solves the link.
    w.edit_stage(links, |d, _| d.set_rest_length(1, 0.4))
        .unwrap();
    for _ in 0..600 {
        w.step(1.0 / 60.0).unwrap();
    }
    let length = w.stage(links).unwrap().length(w.points(), 1).unwrap();
    assert!((length - 0.4).abs() < 1e-3, "link 1 is {length} m long");
}

#[test]
fn the_default_holds_the_swinging_curtain_at_one_and_two_substeps() {
    // The 128 x 128 curtain released sheared, 2 s, one iteration: the forest's chains are
    // 127 links long, and the direct solver steps them until they hold (up to 16 Newton
    // steps). Capped at 4 steps, as it was, the curtain stretched to 31 and 3.9 times its
    // links' lengths at these settings (`cargo run --release --example curtain`).
    for (substeps, bound) in [(1, 0.05), (2, 0.02)] {
        let (mut w, links) = curtain(128, true, Solver::Auto);
        w.set_substeps(substeps).unwrap();
        w.set_iterations(1).unwrap();
        let (worst, repaired) = run(&mut w, links, 120);
        assert_eq!(repaired, 0);
        assert!(worst < bound, "{substeps} x 1: strain {worst}");
    }
}

/// Every tether of `t` in `w`: its length past its maximum, relative to the maximum.
fn worst_tether_excess(w: &World, t: StageHandle<Tethers>) -> f32 {
    let t = w.stage(t).unwrap();
    (0..t.len())
        .map(|k| {
            let (p, a, max) = t.tether(k).unwrap();
            let d = w.points().position(p).unwrap() - w.points().position(a).unwrap();
            (d.norm() - max) / max
        })
        .fold(f32::MIN, f32::max)
}

#[test]
fn a_tethered_point_never_passes_its_rest_path_length() {
    // The swinging 48 x 48 curtain on the coloured solver, which on its own lets it
    // stretch: with tethers, no point is ever farther from its pin than its column's rest
    // length above it (to f32 rounding), frame after frame.
    let (mut w, links) = curtain(48, true, Solver::Coloured);
    let t = scene::tethers(&mut w, links).unwrap();
    assert_eq!(w.stage(t).unwrap().len(), 48 * 47);
    w.set_substeps(2).unwrap();
    w.set_iterations(1).unwrap();
    let mut worst = f32::MIN;
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
        worst = worst.max(worst_tether_excess(&w, t));
    }
    assert!(
        worst < 1e-5,
        "a point passed its tether by {worst} of its length"
    );
    // And a taut tether holds a column straight: every tether's anchor is the pin at the
    // top of the point's own column, its maximum that column's rest length.
    let tethers = w.stage(t).unwrap();
    let (p, a, max) = tethers.tether(tethers.len() - 1).unwrap();
    assert_eq!((p, a), (48 * 48 - 1, 47));
    assert!((max - 47.0 * 0.02).abs() < 1e-5, "{max}");
}

#[test]
fn tethers_stop_a_hanging_curtain_from_stretching() {
    // The 64 x 64 curtain hanging at rest on the coloured solver, 2 x 1, for 2 s: without
    // tethers its links stretch by more than a tenth, with them by less than 1e-4.
    let strain = |tethers: bool| {
        let (mut w, links) = curtain(64, false, Solver::Coloured);
        if tethers {
            scene::tethers(&mut w, links).unwrap();
        }
        w.set_substeps(2).unwrap();
        w.set_iterations(1).unwrap();
        run(&mut w, links, 120).0
    };
    let (without, with) = (strain(false), strain(true));
    assert!(without > 0.1, "without tethers: {without}");
    assert!(with < 1e-4, "with tethers: {with}");
}
