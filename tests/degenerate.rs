//! Degenerate geometry stays finite and sane: the cases where a naive solver divides by zero.

use verlet::prelude::*;
use verlet::{CoreError, PointsMut};

fn weightless() -> World {
    World::new(WorldConfig {
        gravity: Vec2::zeros(),
        ..Default::default()
    })
    .unwrap()
}

fn assert_finite(w: &World) {
    for i in 0..w.points().len() {
        let (p, v) = (
            w.points().position(i).unwrap(),
            w.points().velocity(i).unwrap(),
        );
        assert!(
            p.x.is_finite() && p.y.is_finite() && v.x.is_finite() && v.y.is_finite(),
            "point {i}: {p:?} {v:?}"
        );
    }
}

/// A weightless, damped world holding one polygon over `corners` with target `target`.
fn polygon_world(corners: &[Vec2], target: f32) -> (World, StageHandle<AreaConstraints>) {
    let mut w = weightless();
    w.set_damping(Damping::from_rate(5.0).unwrap());
    let pts: Vec<Point> = corners.iter().map(|&c| Point::new(c)).collect();
    let poly = w.add_points(&pts).unwrap();
    let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
    w.edit_stage(areas, |a, p| {
        a.add(p, poly, Area::incompressible().with_target(target))
    })
    .unwrap();
    (w, areas)
}

fn positions(w: &World) -> Vec<Vec2> {
    w.points().positions().collect()
}

#[test]
fn coincident_points_with_a_rest_length_stay_put() {
    let mut w = weightless();
    let a = w.add_point(Point::new(vec2(1.0, 1.0))).unwrap();
    let b = w.add_point(Point::new(vec2(1.0, 1.0))).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(links, |d, p| d.add(p, a, b, Link::rigid().with_rest(0.5)))
        .unwrap();
    let pbd = w
        .add_stage(DistanceConstraints::new(Projection::Pbd))
        .unwrap();
    w.edit_stage(pbd, |d, p| d.add(p, a, b, Link::rigid().with_rest(0.5)))
        .unwrap();
    let before = positions(&w);
    for _ in 0..10 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert_finite(&w);
    assert_eq!(positions(&w), before);
}

#[test]
fn a_link_between_two_pinned_points_does_nothing() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let a = w.add_point(Point::new(vec2(0.0, 0.0)).pinned()).unwrap();
    let b = w.add_point(Point::new(vec2(3.0, 0.0)).pinned()).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd).with_forces(true))
        .unwrap();
    w.edit_stage(links, |d, p| d.add(p, a, b, Link::rigid().with_rest(1.0)))
        .unwrap();
    w.step(1.0 / 60.0).unwrap();
    assert_eq!(positions(&w), vec![vec2(0.0, 0.0), vec2(3.0, 0.0)]);
    assert_eq!(w.stage(links).unwrap().force(0), Some(0.0));
}

#[test]
fn a_polygon_collapsed_to_a_point_stays_finite_and_unchanged() {
    let (mut w, _) = polygon_world(&[vec2(2.0, 2.0); 5], 1.0);
    let before = positions(&w);
    for _ in 0..10 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert_finite(&w);
    assert_eq!(
        positions(&w),
        before,
        "zero gradient: nothing to push along"
    );
}

#[test]
fn a_flat_polygon_opens_up_toward_its_target() {
    let line: Vec<Vec2> = (0..6).map(|k| vec2(k as f32 * 0.2, 0.0)).collect();
    let (mut w, areas) = polygon_world(&line, 0.1);
    for _ in 0..10 {
        w.step(1.0 / 60.0).unwrap();
        assert_finite(&w);
    }
    // Collinear points have gradients only at the two ends (the chord from neighbour to
    // neighbour has a normal there); they start the opening.
    let area = w.stage(areas).unwrap().area(w.points(), 0).unwrap();
    assert!((area - 0.1).abs() < 1e-3, "area {area}");
}

const CLOCKWISE_SQUARE: [Vec2; 4] = [
    Vec2::new(0.0, 0.0),
    Vec2::new(0.0, 1.0),
    Vec2::new(1.0, 1.0),
    Vec2::new(1.0, 0.0),
];

#[test]
fn an_inverted_polygon_keeps_its_size_mirrored() {
    // A unit square listed clockwise (area -1), asked to hold 1.5 m^2: it grows, inside out,
    // instead of being pulled through zero area.
    let (mut w, areas) = polygon_world(&CLOCKWISE_SQUARE, 1.5);
    for _ in 0..60 {
        w.step(1.0 / 60.0).unwrap();
        assert_finite(&w);
        let area = w.stage(areas).unwrap().area(w.points(), 0).unwrap();
        assert!(
            (-1.5 - 1e-3..=-1.0 + 1e-3).contains(&area),
            "area left [-1.5, -1]: {area}"
        );
    }
    let area = w.stage(areas).unwrap().area(w.points(), 0).unwrap();
    assert!((area + 1.5).abs() < 1e-3, "ended at area {area}");
}

#[test]
fn clockwise_polygons_without_a_target_are_rejected() {
    let mut w = weightless();
    let poly = w.add_points(&CLOCKWISE_SQUARE.map(Point::new)).unwrap();
    let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
    let err = w
        .edit_stage(areas, |a, p| a.add(p, poly, Area::incompressible()))
        .unwrap_err();
    assert!(err.to_string().contains("counter-clockwise"), "{err}");
    assert!(w.stage(areas).unwrap().is_empty());
}

#[test]
fn ccd_with_its_target_on_the_root_or_a_zero_length_segment_stays_finite() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let chain = w
        .add_points(&[
            Point::new(vec2(0.0, 0.0)).pinned(),
            Point::new(vec2(0.5, 0.0)),
            Point::new(vec2(0.5, 0.0)), // zero-length segment
            Point::new(vec2(1.0, 0.0)),
        ])
        .unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let pairs: Vec<_> = (0..3)
        .map(|k| (chain.start + k, chain.start + k + 1, Link::rigid()))
        .collect();
    w.edit_stage(links, |d, p| d.add_all(p, pairs)).unwrap();
    let ik = w.add_stage(CcdChains::new()).unwrap();
    w.edit_stage(ik, |c, p| c.add(p, chain.clone(), vec2(0.0, 0.0)))
        .unwrap();
    for target in [
        vec2(0.0, 0.0),
        vec2(0.5, 0.0),
        vec2(0.5, 0.5),
        vec2(0.0, 0.0),
    ] {
        w.edit_stage(ik, |c, _| c.set_target(0, target)).unwrap();
        for _ in 0..30 {
            w.step(1.0 / 60.0).unwrap();
            assert_finite(&w);
            // Sane too: the root stays pinned and no point leaves the 1 m reach of the arm.
            assert_eq!(w.points().position(chain.start), Some(vec2(0.0, 0.0)));
            for p in w.points().positions() {
                assert!(p.norm() < 1.0 + 1e-2, "{target:?}: a point reached {p:?}");
            }
        }
    }
}

/// A user stage gone wrong: it writes NaN into a displacement.
struct Poison;

impl Stage for Poison {
    fn name(&self) -> &str {
        "poison"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn validate(&self, n: usize) -> Result<(), CoreError> {
        verlet::check_indices("poison", [0], n)
    }
    fn solve(&mut self, p: &mut PointsMut<'_>, _: &StepContext) {
        p.translate(0, vec2(f32::NAN, 0.0));
    }
}

#[test]
fn a_stage_that_writes_nan_cannot_corrupt_the_world() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_point(Point::new(vec2(0.0, 1.0))).unwrap();
    w.add_point(Point::new(vec2(1.0, 1.0))).unwrap();
    w.add_stage(Poison).unwrap();
    w.step(1.0 / 60.0).unwrap();
    assert_finite(&w);
    assert_eq!(
        w.points().position(0),
        Some(vec2(0.0, 1.0)),
        "the poisoned point is held"
    );
    assert!(
        w.points().position(1).unwrap().y < 1.0,
        "the healthy point falls"
    );
    assert_eq!(w.stats().repaired_points, 8, "one repair per substep");
}
