//! The mesh solver and the solver the default picks: the one-iteration divergence of
//! insertion-order Gauss-Seidel on a swinging curtain, the mesh solver's stability and
//! stretch on the same curtain, and `Solver::Auto`'s choices.

use verlet::constraints::{DistanceConstraints, Link, Projection, Solver};
use verlet::prelude::*;

/// A curtain of `n` x `n` points 0.02 m apart, 0.01 kg each, its top row pinned, with
/// structural links only (none between two pinned points), added point by point, row by
/// row: the link to the right, then the link down.
/// Sheared, point (i, j) starts at (0.02 i + 0.02 j sin 20°, -0.02 j cos 20°): every link
/// at rest, the whole curtain swinging.
fn curtain(n: usize, sheared: bool, solver: Solver) -> (World, StageHandle<DistanceConstraints>) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let (s, tilt) = (0.02f32, if sheared { 20f32.to_radians() } else { 0.0 });
    let pts: Vec<Point> = (0..n * n)
        .map(|k| {
            let (i, j) = ((k % n) as f32, (k / n) as f32);
            let p = Point::new(vec2(s * (i + j * tilt.sin()), -s * j * tilt.cos()));
            if k < n { p.pinned() } else { p.with_mass(0.01) }
        })
        .collect();
    w.add_points(&pts).unwrap();
    let id = |i: usize, j: usize| j * n + i;
    let mut pairs = Vec::new();
    for j in 0..n {
        for i in 0..n {
            if i + 1 < n && j > 0 {
                pairs.push((id(i, j), id(i + 1, j)));
            }
            if j + 1 < n {
                pairs.push((id(i, j), id(i, j + 1)));
            }
        }
    }
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, p| {
        d.set_solver(solver)?;
        d.add_all(p, pairs.iter().map(|&(a, b)| (a, b, Link::rigid())))
    })
    .unwrap();
    (w, links)
}

fn max_strain(w: &World, links: StageHandle<DistanceConstraints>) -> f32 {
    let d = w.stage(links).unwrap();
    (0..d.len())
        .map(|k| {
            let rest = d.rest_length(k).unwrap();
            (d.length(w.points(), k).unwrap() - rest).abs() / rest
        })
        .fold(0.0, f32::max)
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

#[test]
fn one_gauss_seidel_iteration_diverges_on_a_swinging_curtain() {
    // The reproduction the mesh solver's docs explain (`verlet_constraints::mesh`): one
    // sweep in insertion order has modes the Verlet feedback amplifies. Two sweeps do not.
    // The curtain, 128 x 128, for 2 s at 2 substeps.
    let (mut w, links) = curtain(128, true, Solver::GaussSeidel);
    w.set_iterations(1).unwrap();
    w.set_substeps(2).unwrap();
    let (one, _) = run(&mut w, links, 120);
    let (mut w, links) = curtain(128, true, Solver::GaussSeidel);
    w.set_iterations(2).unwrap();
    w.set_substeps(2).unwrap();
    let (two, repaired) = run(&mut w, links, 120);
    assert!(one > 1e6, "one iteration: strain {one}");
    assert!(two < 20.0 && repaired == 0, "two iterations: strain {two}");
    // The mesh solver at one iteration, same setting.
    let (mut w, links) = curtain(128, true, Solver::Mesh);
    w.set_iterations(1).unwrap();
    w.set_substeps(2).unwrap();
    let (mesh, repaired) = run(&mut w, links, 120);
    assert!(mesh < 10.0 && repaired == 0, "mesh: strain {mesh}");
    eprintln!("2 x 1: Gauss-Seidel {one:e}, 2 x 2: {two}; mesh 2 x 1: {mesh}");
}

#[test]
fn the_mesh_solver_never_diverges_from_one_to_32_substeps() {
    // The sweep the issue asks for, on a 48 x 48 curtain released sheared, for 1 s: no
    // setting of 1 to 32 substeps and 1 or 2 iterations repairs a point or lets the strain
    // grow without bound, and from 4 substeps on it stays below 1e-2.
    for substeps in [1, 2, 4, 8, 16, 32] {
        for iterations in [1, 2] {
            let (mut w, links) = curtain(48, true, Solver::Mesh);
            w.set_substeps(substeps).unwrap();
            w.set_iterations(iterations).unwrap();
            let (worst, repaired) = run(&mut w, links, 60);
            let setting = format!("{substeps} x {iterations}");
            assert_eq!(repaired, 0, "{setting}: points repaired");
            assert!(
                worst.is_finite() && worst < 50.0,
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
