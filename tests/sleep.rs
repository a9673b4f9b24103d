//! Sleeping body by body: islands fall asleep apart, stay exactly put, cost their
//! neighbours nothing, and wake on a push, a force or a collider that reaches them.

use std::ops::Range;

use verlet::collide::parry::shape::SharedShape;
use verlet::math::Isometry2;
use verlet::prelude::*;

const DT: f32 = 1.0 / 60.0;

/// A world with the layers, a ground with friction, damping, and sleeping on.
pub(crate) fn sleepy_world() -> (World, Layers) {
    let mut w = World::new(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep::default()),
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    // The coloured solver: the awake links get a layout of their own, filtered from the
    // whole set's.
    w.edit_stage(l.links, |d, _| d.set_solver(LinkSolver::Coloured))
        .unwrap();
    let ground = Material::default().with_friction(0.6, 0.5).unwrap();
    l.add_ground(&mut w, 0.0, ground).unwrap();
    (w, l)
}

/// A blob of 24 points resting just above the ground at `x`.
fn blob_at(w: &mut World, l: &Layers, x: f32) -> Range<usize> {
    let spec = BlobSpec::new(vec2(x, 0.32), 0.3, 24);
    scene::blob(w, l.links, l.areas, &spec).unwrap().points
}

/// The force that keeps a body moving: a slow sideways sway.
fn sway(step: usize) -> Vec2 {
    vec2(0.4 * (step as f32 * 0.05).sin(), 0.0)
}

/// The bits of the positions of `points`.
fn positions(w: &World, points: Range<usize>) -> Vec<[u32; 2]> {
    points
        .map(|i| {
            let p = w.points().position(i).unwrap();
            [p.x.to_bits(), p.y.to_bits()]
        })
        .collect()
}

/// Whether every one of `points` sleeps.
fn asleep(w: &World, points: Range<usize>) -> bool {
    points
        .into_iter()
        .all(|i| w.is_point_asleep(i) == Some(true))
}

/// Steps until every body sleeps; the steps it took, if within 20 s.
fn settle(w: &mut World) -> Option<usize> {
    (0..1200).find(|_| {
        w.step(DT).unwrap();
        w.is_asleep()
    })
}

/// Two blobs at rest on the ground, both asleep.
fn two_asleep() -> (World, Layers, Range<usize>, Range<usize>) {
    let (mut w, l) = sleepy_world();
    let a = blob_at(&mut w, &l, 0.0);
    let b = blob_at(&mut w, &l, 2.0);
    assert!(settle(&mut w).is_some(), "both blobs come to rest");
    (w, l, a, b)
}

#[test]
fn a_body_at_rest_sleeps_while_its_neighbour_moves_and_costs_it_no_bit() {
    let (mut both, l) = sleepy_world();
    let resting = blob_at(&mut both, &l, 0.0);
    let swaying = blob_at(&mut both, &l, 2.0);
    // The swaying blob alone, in the same place: nothing ties the two blobs together, so
    // it must move exactly as it does beside the other, asleep or awake.
    let (mut alone, la) = sleepy_world();
    let single = blob_at(&mut alone, &la, 2.0);
    let push = swaying.start + 3;

    let mut fell = None;
    for step in 0..600 {
        both.apply_force(push, sway(step)).unwrap();
        alone.apply_force(single.start + 3, sway(step)).unwrap();
        both.step(DT).unwrap();
        alone.step(DT).unwrap();
        assert_eq!(
            positions(&both, swaying.clone()),
            positions(&alone, single.clone()),
            "step {step}: the swaying blob moved differently beside the other"
        );
        assert!(
            !asleep(&both, swaying.clone()),
            "step {step}: a pushed body sleeps"
        );
        if fell.is_none() && asleep(&both, resting.clone()) {
            fell = Some(step);
        }
    }
    let fell = fell.expect("the resting blob falls asleep");
    // It needs half a second of stillness after it settled.
    assert!(fell >= 30, "asleep after {fell} steps");
    assert_eq!(both.islands(), 2, "two blobs, each its own island");
    assert_eq!(both.sleeping_points(), resting.len());
    assert_eq!(both.stats().sleeping_points, resting.len());
    assert!(!both.is_asleep() && !both.stats().asleep);

    // Asleep, it stays exactly where it is, velocities zero, while the other moves; and
    // it keeps the contacts with the ground it had.
    let still = positions(&both, resting.clone());
    let contacts = |w: &World| {
        let planes = w.stage(l.planes).unwrap();
        let of = |i: usize| planes.contacts_of(i).to_vec();
        resting.clone().flat_map(of).collect::<Vec<_>>()
    };
    let touching = contacts(&both);
    assert!(touching.len() >= 3, "resting on {} points", touching.len());
    for step in 600..720 {
        both.apply_force(push, sway(step)).unwrap();
        both.step(DT).unwrap();
    }
    assert_eq!(positions(&both, resting.clone()), still);
    assert_eq!(contacts(&both), touching);
    assert!(
        resting
            .clone()
            .all(|i| both.points().velocity(i) == Some(Vec2::zeros()))
    );
}

#[test]
fn a_push_wakes_its_own_body_and_no_other() {
    let (mut w, _, a, b) = two_asleep();
    assert!(asleep(&w, a.clone()) && asleep(&w, b.clone()));
    w.step(DT).unwrap();
    assert_eq!(w.stats().iterations_run, 0, "a world asleep does no work");

    // A rejected call wakes nothing.
    assert!(w.apply_impulse(usize::MAX, vec2(0.0, 1.0)).is_err());
    assert!(w.wake_point(usize::MAX).is_err());
    assert!(w.is_asleep());

    let b_still = positions(&w, b.clone());
    let top = a.start + 6; // the top of the ring
    let y0 = w.points().position(top).unwrap().y;
    w.apply_impulse(top, vec2(0.0, 0.02)).unwrap();
    assert!(!asleep(&w, a.clone()) && asleep(&w, b.clone()));
    for _ in 0..5 {
        w.step(DT).unwrap();
    }
    assert!(
        w.points().position(top).unwrap().y > y0,
        "the pushed blob moves"
    );
    assert_eq!(positions(&w, b.clone()), b_still, "the other sleeps on");
    assert_eq!(w.sleeping_points(), b.len());

    // A force wakes a body just as well, and so does asking.
    w.apply_force(b.start, vec2(0.0, 0.0)).unwrap();
    assert!(!asleep(&w, b.clone()));
    assert!(settle(&mut w).is_some(), "both come to rest again");
    w.wake_point(b.start + 2).unwrap();
    assert!(asleep(&w, a.clone()) && !asleep(&w, b.clone()));
    w.wake();
    assert_eq!(w.sleeping_points(), 0);
}

#[test]
fn a_kinematic_collider_that_reaches_a_sleeping_body_wakes_it_and_pushes_it() {
    let (mut w, l) = sleepy_world();
    let blob = blob_at(&mut w, &l, 0.0);
    // A wall 4 m to the left, sliding right at 0.5 m/s: it reaches the blob after 7 s.
    let colliders = w.add_stage(Colliders::new()).unwrap();
    let wall = Collider::kinematic(
        SharedShape::cuboid(0.2, 1.0),
        Isometry2::translation(-4.0, 1.0),
        vec2(0.5, 0.0),
        0.0,
    )
    .unwrap();
    w.edit_stage(colliders, |c, _| Ok::<_, WorldError>(c.add(wall)))
        .unwrap();
    let x0 = w.points().centroid(blob.clone()).unwrap().x;
    for _ in 0..(5.0 / DT) as usize {
        w.step(DT).unwrap();
    }
    assert!(
        asleep(&w, blob.clone()),
        "at rest long before the wall arrives"
    );
    let mut woke = None;
    for step in 0..(6.0 / DT) as usize {
        w.step(DT).unwrap();
        if woke.is_none() && !asleep(&w, blob.clone()) {
            woke = Some(step);
        }
    }
    let woke = woke.expect("the wall wakes the blob") as f32 * DT + 5.0;
    // The wall's face is at x = -4.2 + 0.5 t - ... ; it meets the blob's left side
    // (x = -0.3, less the point radius) at about 7 s.
    assert!((6.0..7.6).contains(&woke), "woken at {woke} s");
    let x = w.points().centroid(blob.clone()).unwrap().x;
    assert!(x > x0 + 1.0, "pushed along: {x0} -> {x}");
    // And no point of it ever ended a step inside the wall.
    let face = -4.0 + 0.2 + 0.5 * w.time() as f32;
    assert!(
        blob.clone()
            .all(|i| w.points().position(i).unwrap().x > face - 0.05)
    );
}

#[test]
fn a_sleeping_rope_reports_the_tension_it_held() {
    let (mut w, l) = sleepy_world();
    w.edit_stage(l.links, |d, _| {
        d.set_forces(true);
        Ok::<_, WorldError>(())
    })
    .unwrap();
    // Ten links hanging straight down from a pin, every link at rest length.
    let first = w.stage(l.links).unwrap().len();
    let spec = RopeSpec::new(vec2(-3.0, 3.0), vec2(-3.0, 2.0), 10);
    let rope = scene::rope(&mut w, l.links, &spec).unwrap();
    // A blob kept moving beside it, so the world never sleeps whole.
    let blob = blob_at(&mut w, &l, 2.0);
    let weight: f32 = (rope.points.start + 1..rope.points.end)
        .map(|i| 9.81 / w.points().inverse_mass(i).unwrap())
        .sum();

    // The tension the top link reports over the step in which the rope fell asleep.
    let mut before = None;
    for step in 0..1200 {
        w.apply_force(blob.start, sway(step)).unwrap();
        w.step(DT).unwrap();
        if asleep(&w, rope.points.clone()) {
            before = Some(w.stage(l.links).unwrap().force(first).unwrap());
            break;
        }
    }
    let before = before.expect("the rope comes to rest");
    assert!(
        (before - weight).abs() < 0.02 * weight,
        "the top link carries the rope's weight: {before} N of {weight} N"
    );
    for step in 0..120 {
        w.apply_force(blob.start, sway(step)).unwrap();
        w.step(DT).unwrap();
        let top = w.stage(l.links).unwrap().force(first).unwrap();
        assert!(
            (top - before).abs() <= 1e-3 * weight,
            "asleep, the top link reports {top} N; awake it held {before} N"
        );
    }
}

#[test]
fn a_stage_that_cannot_say_what_it_ties_makes_the_world_one_island() {
    let (mut w, l) = sleepy_world();
    let resting = blob_at(&mut w, &l, 0.0);
    let swaying = blob_at(&mut w, &l, 2.0);
    // A stage that cannot say which points it ties: the world must assume the worst.
    w.add_stage(crate::world::Idle).unwrap();
    for step in 0..600 {
        w.apply_force(swaying.start, sway(step)).unwrap();
        w.step(DT).unwrap();
        assert!(
            !asleep(&w, resting.clone()),
            "step {step}: asleep beside a moving body"
        );
    }
    assert_eq!(w.islands(), 1);
    assert_eq!(w.sleeping_points(), 0);
}

#[test]
fn points_and_bodies_added_to_a_sleeping_world_start_awake_on_islands_of_their_own() {
    let (mut w, l) = sleepy_world();
    let blob = blob_at(&mut w, &l, 0.0);
    assert!(settle(&mut w).is_some());
    let still = positions(&w, blob.clone());
    let ball = w.add_point(Point::new(vec2(3.0, 1.0))).unwrap();
    assert!(!w.is_asleep());
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    assert!(
        w.points().position(ball).unwrap().y < 1.0,
        "the new point falls"
    );
    assert_eq!(positions(&w, blob.clone()), still, "the blob sleeps on");
    assert!(asleep(&w, blob.clone()));
    assert_eq!(w.islands(), 2);

    // A whole new blob, links and area and all, dropped beside it: the new one falls, the
    // old one sleeps on.
    let dropped = scene::blob(
        &mut w,
        l.links,
        l.areas,
        &BlobSpec::new(vec2(-2.0, 1.5), 0.3, 24),
    );
    let dropped = dropped.unwrap().points;
    let top = w.points().position(dropped.start + 6).unwrap().y;
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    assert!(w.points().position(dropped.start + 6).unwrap().y < top - 0.1);
    assert_eq!(positions(&w, blob.clone()), still, "the blob sleeps on");
    assert_eq!(w.islands(), 3);
}

#[test]
fn a_user_stage_that_says_what_it_ties_lets_its_points_sleep_apart() {
    let (mut w, l) = sleepy_world();
    let swaying = blob_at(&mut w, &l, 2.0);
    // A bead on a circular wire of radius 0.5 m, released a little off the bottom.
    let bead = w
        .add_point(Point::new(vec2(
            -3.0 + 0.5 * 0.2f32.sin(),
            2.0 - 0.5 * 0.2f32.cos(),
        )))
        .unwrap();
    let mut rails = rail_constraint::CircleRails::new();
    rails.add(w.points(), bead, vec2(-3.0, 2.0), 0.0).unwrap();
    w.add_stage(rails).unwrap();
    let fell = (0..1200).find(|&step| {
        w.apply_force(swaying.start, sway(step)).unwrap();
        w.step(DT).unwrap();
        w.is_point_asleep(bead) == Some(true)
    });
    assert!(
        fell.is_some(),
        "the bead comes to rest at the bottom and sleeps"
    );
    // Sleeping stops a swing once it is slower than 0.01 m/s (or within 1 mm of one
    // place) for half a second: on this wire, where the bead swings at sqrt(g / r) =
    // 4.4 rad/s, one of at most 2.3 mm each way about the bottom.
    let p = w.points().position(bead).unwrap();
    assert!(
        (p - vec2(-3.0, 1.5)).norm() < 2.5e-3,
        "at the bottom of the wire: {p:?}"
    );
    assert!(!asleep(&w, swaying.clone()));
    assert_eq!(w.islands(), 2);
}

#[test]
fn every_solver_leaves_a_sleeping_rope_alone_and_its_neighbour_as_if_alone() {
    for (solver, projection) in [
        (LinkSolver::GaussSeidel, Projection::Xpbd),
        (LinkSolver::Direct, Projection::Shake),
        (LinkSolver::Coloured, Projection::Pbd),
    ] {
        let world = |ropes: &[f32]| {
            let mut w = World::new(WorldConfig {
                damping: Damping::from_rate(2.0).unwrap(),
                sleep: Some(Sleep::default()),
                ..Default::default()
            })
            .unwrap();
            let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
            w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
            // Ropes hanging straight down from pins, every link at rest length.
            let points: Vec<Range<usize>> = ropes
                .iter()
                .map(|&x| {
                    let spec = RopeSpec::new(vec2(x, 2.0), vec2(x, 1.0), 12);
                    scene::rope(&mut w, links, &spec).unwrap().points
                })
                .collect();
            (w, points)
        };
        let (mut both, ropes) = world(&[0.0, 1.0]);
        let (mut alone, single) = world(&[1.0]);
        let (resting, swaying, lone) = (ropes[0].clone(), ropes[1].clone(), single[0].clone());
        let (mut slept, mut still) = (0, None);
        for step in 0..400 {
            both.apply_force(swaying.end - 1, sway(step)).unwrap();
            alone.apply_force(lone.end - 1, sway(step)).unwrap();
            both.step(DT).unwrap();
            alone.step(DT).unwrap();
            assert_eq!(
                positions(&both, swaying.clone()),
                positions(&alone, lone.clone()),
                "{solver:?}, step {step}"
            );
            if asleep(&both, resting.clone()) {
                slept += 1;
                let now = positions(&both, resting.clone());
                assert_eq!(*still.get_or_insert_with(|| now.clone()), now, "{solver:?}");
            }
        }
        assert!(
            slept > 300,
            "{solver:?}: the resting rope slept {slept} steps of 400"
        );
        assert!(!asleep(&both, swaying.clone()));
    }
}

#[test]
fn a_rejected_edit_or_call_wakes_nothing_and_new_settings_wake_everything() {
    let (mut w, l, a, b) = two_asleep();
    let still = positions(&w, a.start..b.end);
    // A link from a point to itself is refused, and the edit with it.
    let refused = w.edit_stage(l.links, |d, p| d.add(p, a.start, a.start, Link::rigid()));
    assert!(refused.is_err());
    assert!(w.set_position(usize::MAX, vec2(0.0, 0.0)).is_err());
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    assert!(w.is_asleep());
    assert_eq!(positions(&w, a.start..b.end), still);

    // A point moved by hand wakes its body; the other sleeps on, and the moved one stays
    // where it was put until it falls back.
    let top = b.start + 6;
    let raised = w.points().position(top).unwrap() + vec2(0.0, 0.01);
    w.set_position(top, raised).unwrap();
    assert!(asleep(&w, a.clone()) && !asleep(&w, b.clone()));
    w.step(DT).unwrap();
    assert_eq!(positions(&w, a.clone()), still[..a.len()]);

    // Sleeping turned off wakes every body, and the stages solve them all again.
    w.set_config(WorldConfig {
        sleep: None,
        ..*w.config()
    })
    .unwrap();
    assert_eq!(w.sleeping_points(), 0);
    w.apply_impulse(a.start + 6, vec2(0.0, 0.02)).unwrap();
    w.step(DT).unwrap();
    assert_ne!(positions(&w, a.clone()), still[..a.len()]);
    let area = w.stage(l.areas).unwrap();
    let (ring, target) = (
        area.area(w.points(), 0).unwrap(),
        area.target_area(0).unwrap(),
    );
    assert!(
        (ring - target).abs() < 0.01 * target,
        "{ring} against {target}"
    );
}

#[test]
fn an_ik_chain_whose_points_sleep_is_not_solved_and_is_tied_together() {
    use verlet::ik::{ChainSpec, IkChains};
    use verlet::island::{Couplings, Sleeping};
    use verlet::{PointStorage, Points, integrate};

    // Two bent arms of four segments, each reaching for a point it does not yet touch.
    let mut points = Points::new();
    let mut ik = IkChains::new();
    let mut arms = Vec::new();
    for x in [0.0, 3.0] {
        let pts: Vec<Point> = (0..5)
            .map(|k| {
                let p = Point::new(vec2(x + 0.25 * k as f32, 0.05 * (k * k) as f32));
                if k == 0 { p.pinned() } else { p }
            })
            .collect();
        let arm = points.add_all(&pts).unwrap();
        ik.add_chain(&points, arm.clone(), &ChainSpec::new(vec2(x + 0.3, 0.6)))
            .unwrap();
        arms.push(arm);
    }
    // Each chain ties its own points and no others.
    let mut c = Couplings::new(points.len());
    assert!(ik.couple(&mut c));
    assert!(c.joined(arms[0].start, arms[0].end - 1) && c.joined(arms[1].start, arms[1].end - 1));
    assert!(!c.joined(arms[0].start, arms[1].start));

    // The first arm sleeps: a solve moves the second and leaves the first exactly put.
    let flags: Vec<bool> = (0..points.len()).map(|i| arms[0].contains(&i)).collect();
    ik.set_sleeping(&Sleeping::new(&flags));
    let before: Vec<Vec2> = points.positions().collect();
    let h = 1.0 / 60.0;
    let ctx = StepContext::new(h, 1, 1, Vec2::zeros());
    integrate::predict(&mut points, h, h, Vec2::zeros(), Damping::NONE);
    let mut view = verlet::PointsMut::from_slices(points.slices_mut());
    ik.solve(&mut view, &ctx);
    let moved = |i: usize| (view.position(i) - before[i]).norm();
    assert!(arms[0].clone().all(|i| moved(i) == 0.0));
    assert!(moved(arms[1].end - 1) > 0.1, "the awake arm reaches");
    // Awake again, it is solved too.
    ik.set_sleeping(&Sleeping::none());
    ik.solve(&mut view, &ctx);
    assert!(view.position(arms[0].end - 1) != before[arms[0].end - 1]);
}

#[test]
fn an_edit_wakes_only_the_bodies_it_concerns() {
    let (mut w, l, a, b) = two_asleep();
    let b_still = positions(&w, b.clone());
    // Which links are blob a's: those whose ends are its points.
    let links = w.stage(l.links).unwrap();
    let a_link = (0..links.len())
        .find(|&k| a.contains(&links.points(k).unwrap().0))
        .unwrap();
    let rest = links.rest_length(a_link).unwrap();

    // A muscle: one of a's links shortened a little every frame. It wakes a, and b sleeps
    // on, untouched, however many frames it goes on.
    for frame in 0..120 {
        let shorter = rest * (1.0 - 0.001 * frame as f32);
        w.edit_stage(l.links, |d, _| d.set_rest_length(a_link, shorter))
            .unwrap();
        w.step(DT).unwrap();
        assert!(
            !asleep(&w, a.clone()) && asleep(&w, b.clone()),
            "frame {frame}"
        );
    }
    assert_eq!(positions(&w, b.clone()), b_still);
    let shorter = rest * (1.0 - 0.001 * 119.0);
    let now = w
        .stage(l.links)
        .unwrap()
        .length(w.points(), a_link)
        .unwrap();
    assert!(
        (now - shorter).abs() < 0.05 * rest,
        "the muscle pulls: {now} for {shorter}"
    );

    // Inflating b wakes b, and it grows; a blob's area edit is its own.
    let target = w.stage(l.areas).unwrap().target_area(1).unwrap();
    w.edit_stage(l.areas, |s, _| s.set_target_area(1, 1.3 * target))
        .unwrap();
    assert!(!asleep(&w, b.clone()));
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let grown = w.stage(l.areas).unwrap().area(w.points(), 1).unwrap();
    assert!(grown > 1.2 * target, "{grown} against {target}");

    // A new link between the two blobs ties them into one body.
    let islands = w.islands();
    w.edit_stage(l.links, |d, p| d.add(p, a.start, b.start, Link::default()))
        .unwrap();
    w.step(DT).unwrap();
    assert_eq!(w.islands(), islands - 1);
}

#[test]
fn a_tethered_cloth_sleeps_and_a_push_wakes_it_with_its_tethers() {
    // A hanging 12 x 12 cloth with tethers: the tethers join each point to its pin, so the
    // cloth is one body; it falls asleep, stays exactly put, and a force on its bottom
    // corner wakes it, tethers and all.
    let (mut w, l) = sleepy_world();
    let spec = ClothSpec {
        spacing: 0.02,
        ..ClothSpec::new(vec2(0.0, 1.0), 12, 12)
    };
    let cloth = scene::cloth(&mut w, l.links, &spec).unwrap();
    let tethers = scene::tethers(&mut w, l.links).unwrap();
    assert!(settle(&mut w).is_some(), "the cloth came to rest");
    let still = positions(&w, cloth.points.clone());
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    assert_eq!(positions(&w, cloth.points.clone()), still);
    let corner = cloth.point(11, 11);
    w.apply_force(corner, vec2(50.0, 0.0)).unwrap();
    w.step(DT).unwrap();
    assert!(!asleep(&w, cloth.points.clone()));
    assert_ne!(positions(&w, cloth.points.clone()), still);
    // Awake again, the tethers hold: no point is past its rest path from its pin.
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    let t = w.stage(tethers).unwrap();
    for k in 0..t.len() {
        let (p, a, max) = t.tether(k).unwrap();
        let d = (w.points().position(p).unwrap() - w.points().position(a).unwrap()).norm();
        assert!(d <= max * (1.0 + 1e-5), "tether {k}: {d} m of {max} m");
    }
}

/// A stage that holds one point a distance `amplitude` to one side of `at` and then the
/// other, a substep each, as a solver that never settles shakes a corner: with 0.05 mm, a
/// jitter of 0.1 mm at 240 Hz, at 0.048 m/s, with no drift.
struct Shaker {
    point: usize,
    at: Vec2,
    amplitude: f32,
}

impl Stage for Shaker {
    fn name(&self) -> &str {
        "shaker"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn validate(&self, points: usize) -> Result<(), verlet::CoreError> {
        assert!(self.point < points);
        Ok(())
    }
    /// It ties nothing.
    fn couple(&self, _: &mut verlet::island::Couplings) -> bool {
        true
    }
    fn solve(&mut self, p: &mut verlet::PointsMut<'_>, ctx: &StepContext) {
        let side = if ctx.substep.is_multiple_of(2) {
            1.0
        } else {
            -1.0
        };
        p.set_position(self.point, self.at + vec2(side * self.amplitude, 0.0));
    }
    fn end_substep(&mut self, _: &mut verlet::VelocitiesMut<'_>, _: &StepContext) {}
    /// It has no state: its settings are its own.
    fn save_state(&self, _: &mut verlet::snapshot::StateWriter) -> Result<(), verlet::CoreError> {
        Ok(())
    }
    fn load_state(
        &mut self,
        _: &mut verlet::snapshot::StateReader<'_>,
        _: usize,
    ) -> Result<(), verlet::CoreError> {
        Ok(())
    }
}

/// A shaken rope, a point gliding at 2 cm/s and one at 0.5 cm/s: the rope's points, the
/// fast point and the slow one.
fn shaken() -> (World, Range<usize>, usize, usize) {
    let mut w = World::new(WorldConfig {
        gravity: vec2(0.0, 0.0),
        sleep: Some(Sleep::default()),
        ..Default::default()
    })
    .unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    // A rope whose end is shaken: the end moves at 0.048 m/s, far above the sleep speed
    // (0.01 m/s), but never strays 0.1 mm from one place, well within the jitter (1 mm).
    let rope = scene::rope(
        &mut w,
        links,
        &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10),
    )
    .unwrap();
    let end = rope.points.end - 1;
    w.add_stage(Shaker {
        point: end,
        at: vec2(1.0, 0.0),
        amplitude: 5e-5,
    })
    .unwrap();
    let fast = w
        .add_point(Point::new(vec2(0.0, 2.0)).with_velocity(vec2(0.02, 0.0)))
        .unwrap();
    let slow = w
        .add_point(Point::new(vec2(0.0, 3.0)).with_velocity(vec2(0.005, 0.0)))
        .unwrap();
    (w, rope.points, fast, slow)
}

#[test]
fn a_body_that_jitters_in_place_sleeps_and_one_that_drifts_does_not() {
    let (mut w, rope, fast, slow) = shaken();
    let end = rope.end - 1;
    let mut fastest = 0.0f32;
    let mut fell = None;
    for step in 0..120 {
        w.step(DT).unwrap();
        if fell.is_none() {
            fastest = fastest.max(w.points().velocity(end).unwrap().norm());
        }
        if fell.is_none() && w.is_point_asleep(end) == Some(true) {
            fell = Some(step);
        }
    }
    assert!(fastest > 0.04, "the end shakes at {fastest} m/s");
    let fell = fell.expect("the shaken rope sleeps");
    // Half a second of jitter, and no more than a step or two to find it still.
    assert!((29..=32).contains(&fell), "asleep after {fell} steps");
    assert!(rope.clone().all(|i| w.is_point_asleep(i) == Some(true)));
    assert_eq!(
        w.is_point_asleep(fast),
        Some(false),
        "a drifting point sleeps"
    );
    assert_eq!(w.is_point_asleep(slow), Some(true), "a slow one does not");

    // Where the points were when the clocks started is part of a snapshot: one taken
    // halfway through the rope's still half second restores to the same sleep.
    let (mut run, rope, _, _) = shaken();
    for _ in 0..15 {
        run.step(DT).unwrap();
    }
    let taken = run.snapshot().unwrap();
    let (mut other, _, _, _) = shaken();
    other.restore(&taken).unwrap();
    for step in 15..40 {
        run.step(DT).unwrap();
        other.step(DT).unwrap();
        assert_eq!(
            other.is_point_asleep(end),
            run.is_point_asleep(end),
            "step {step}"
        );
        assert_eq!(
            positions(&other, rope.clone()),
            positions(&run, rope.clone())
        );
    }
    assert_eq!(run.is_point_asleep(end), Some(true));
}
