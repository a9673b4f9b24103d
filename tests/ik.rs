//! Inverse kinematics: CCD and FABRIK chains driven by hand through the stage interface,
//! and stepped in a world with distance constraints and gravity.

use std::f32::consts::{FRAC_PI_2, PI, TAU};

use verlet::ik::{ChainSpec, IkChains, IkError, Joint, MAX_ITERATIONS, RootFrame, Solver};
use verlet::math::{cross, signed_angle};
use verlet::prelude::*;
use verlet::{PointStorage, Points, PointsMut, integrate};

const SOLVERS: [Solver; 2] = [Solver::Ccd, Solver::Fabrik];

/// The points of an arm rooted at `root`: `segments` segments of `length` m, each joint
/// bent `bend` rad from the one before, the first segment pointing along `heading` rad.
fn arm_points(root: Vec2, segments: usize, length: f32, heading: f32, bend: f32) -> Vec<Point> {
    let (mut p, mut a) = (root, heading);
    let mut pts = vec![Point::new(root).pinned()];
    for k in 0..segments {
        if k > 0 {
            a += bend;
        }
        p += vec2(a.cos(), a.sin()) * length;
        pts.push(Point::new(p));
    }
    pts
}

/// A storage holding one arm and a stage holding one chain over it with `spec`.
fn rig(pts: &[Point], spec: &ChainSpec) -> (Points, IkChains) {
    let mut points = Points::new();
    let arm = points.add_all(pts).unwrap();
    let mut ik = IkChains::new();
    ik.add_chain(&points, arm, spec).unwrap();
    (points, ik)
}

/// Runs one kinematic substep: velocities zeroed (so a substep starts where the last one
/// ended, with nothing carried over), no gravity, `calls` solve calls with `check` called
/// on the view after each, then the commit.
fn drive(
    points: &mut Points,
    ik: &mut IkChains,
    calls: u32,
    mut check: impl FnMut(&PointsMut<'_>, &IkChains, u32),
) {
    let h = 1.0 / 60.0;
    let ctx = StepContext::new(h, 1, calls, Vec2::zeros());
    for i in 0..points.len() {
        points.set_velocity(i, Vec2::zeros()).unwrap();
    }
    integrate::predict(points, h, h, Vec2::zeros(), Damping::NONE);
    let mut view = PointsMut::from_slices(points.slices_mut());
    for it in 0..calls {
        ik.solve(&mut view, &ctx.at(0, it));
        check(&view, ik, it);
    }
    integrate::commit(points, h);
}

/// The angle of every joint of chain 0 as the view has it, measured from scratch (root
/// joint from `frame`).
fn angles(view: &PointsMut<'_>, chain: &[usize], frame: Vec2) -> Vec<f32> {
    let seg = |i: usize| view.offset(chain[i], chain[i + 1]);
    (0..chain.len() - 1)
        .map(|j| {
            let parent = if j == 0 { frame } else { seg(j - 1) };
            signed_angle(parent, seg(j))
        })
        .collect()
}

/// `count` targets spread evenly over the disc of radius `radius` about `centre`
/// (a sunflower spiral: golden-angle turns, radius growing as the square root).
fn spiral(centre: Vec2, radius: f32, count: usize) -> impl Iterator<Item = Vec2> {
    (0..count).map(move |i| {
        let r = radius * ((i as f32 + 0.5) / count as f32).sqrt();
        let a = i as f32 * 2.399_963;
        centre + vec2(a.cos(), a.sin()) * r
    })
}

fn chain_of(ik: &IkChains) -> Vec<usize> {
    ik.chain(0).unwrap().collect()
}

fn segment_lengths(p: &Points, chain: &[usize]) -> Vec<f32> {
    chain
        .windows(2)
        .map(|w| (p.position(w[1]).unwrap() - p.position(w[0]).unwrap()).norm())
        .collect()
}

#[test]
fn reachable_targets_converge_within_tolerance() {
    // 8 segments of 0.15 m (reach 1.2 m), gently curled; targets over the inner 85% of the
    // disc, where both solvers converge well within the cap.
    for solver in SOLVERS {
        let spec = ChainSpec {
            solver,
            max_iterations: 500,
            ..ChainSpec::new(Vec2::zeros())
        };
        for target in spiral(vec2(0.0, 0.0), 0.85 * 1.2, 60) {
            let (mut points, mut ik) = rig(&arm_points(vec2(0.0, 0.0), 8, 0.15, 0.0, 0.15), &spec);
            let before = segment_lengths(&points, &chain_of(&ik));
            ik.set_target(0, target).unwrap();
            drive(&mut points, &mut ik, 1, |_, _, _| {});
            let error = ik.tip_error(&points, 0).unwrap();
            let used = ik.last_iterations(0).unwrap();
            assert!(
                error <= 1e-3,
                "{solver:?}, target {target:?}: tip {error} m off after {used} iterations"
            );
            assert!(used < 500, "{solver:?} hit the cap for {target:?}");
            for (a, b) in before.iter().zip(segment_lengths(&points, &chain_of(&ik))) {
                assert!(
                    (a - b).abs() < 1e-5,
                    "{solver:?}: a segment went {a} -> {b} m"
                );
            }
        }
    }
}

#[test]
fn every_limit_holds_after_every_iteration() {
    // Every joint within [-0.4, 1.0] rad, weights 0.5, blends 1 and 0.6, root joint measured
    // from +x (fixed) or from a point below the root; starting straight (inside the limits)
    // and curled by 1.5 rad a joint (outside them); targets all over and beyond the disc.
    let joint = Joint::limited(-0.4, 1.0).with_weight(0.5);
    let mut checked = 0;
    for solver in SOLVERS {
        for blend in [1.0, 0.6] {
            for (frame, bend) in [(false, 0.0), (true, 1.5)] {
                for target in spiral(vec2(0.0, 0.0), 1.4, 12) {
                    let mut pts = arm_points(vec2(0.0, 0.0), 6, 0.2, 0.0, bend);
                    pts.push(Point::new(vec2(0.0, -0.5)).pinned()); // point 7: the body below
                    let root_frame = if frame {
                        RootFrame::Point(7)
                    } else {
                        RootFrame::Fixed(0.0)
                    };
                    let spec = ChainSpec {
                        solver,
                        blend,
                        root_frame,
                        joint,
                        ..ChainSpec::new(target)
                    };
                    let mut points = Points::new();
                    points.add_all(&pts).unwrap();
                    let mut ik = IkChains::new();
                    ik.add_chain(&points, 0..7, &spec).unwrap();
                    let chain = chain_of(&ik);
                    drive(&mut points, &mut ik, 40, |view, _, it| {
                        let frame_dir = if frame {
                            view.offset(7, 0)
                        } else {
                            vec2(1.0, 0.0)
                        };
                        for (j, a) in angles(view, &chain, frame_dir).into_iter().enumerate() {
                            assert!(
                                (-0.4 - 2e-5..=1.0 + 2e-5).contains(&a),
                                "{solver:?} blend {blend} frame {frame} bend {bend} target \
                                 {target:?}: joint {j} at {a} rad after call {it}"
                            );
                            checked += 1;
                        }
                    });
                    // The getter measures the same angles on the committed points.
                    for j in 0..6 {
                        let a = ik.joint_angle(&points, 0, j).unwrap();
                        assert!((-0.4 - 2e-5..=1.0 + 2e-5).contains(&a), "joint {j}: {a}");
                    }
                }
            }
        }
    }
    assert_eq!(checked, 2 * 2 * 2 * 12 * 40 * 6);
}

#[test]
fn limits_hold_after_a_prediction_has_bent_and_stretched_the_chain() {
    // Every point but the root given its own velocity, so the predicted pose is bent and
    // stretched before the first solve call: after every call the limits hold again.
    for solver in SOLVERS {
        for blend in [1.0, 0.5] {
            let spec = ChainSpec {
                solver,
                blend,
                joint: Joint::limited(-0.3, 0.6),
                ..ChainSpec::new(vec2(0.6, 0.9))
            };
            let (mut points, mut ik) = rig(&arm_points(vec2(0.0, 0.0), 6, 0.2, 0.0, 0.1), &spec);
            for i in 1..7 {
                let k = i as f32;
                points
                    .set_velocity(i, vec2((1.7 * k).sin(), (2.3 * k).cos()) * 30.0)
                    .unwrap();
            }
            let h = 1.0 / 60.0;
            integrate::predict(&mut points, h, h, Vec2::zeros(), Damping::NONE);
            let ctx = StepContext::new(h, 1, 5, Vec2::zeros());
            let chain = chain_of(&ik);
            let mut view = PointsMut::from_slices(points.slices_mut());
            let bent = angles(&view, &chain, vec2(1.0, 0.0));
            assert!(
                bent.iter().any(|a| !(-0.3..=0.6).contains(a)),
                "the prediction left the limits alone: {bent:?}"
            );
            for it in 0..5 {
                ik.solve(&mut view, &ctx.at(0, it));
                for (j, a) in angles(&view, &chain, vec2(1.0, 0.0))
                    .into_iter()
                    .enumerate()
                {
                    assert!(
                        (-0.3 - 2e-5..=0.6 + 2e-5).contains(&a),
                        "{solver:?} blend {blend}: joint {j} at {a} rad after call {it}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_weight_or_a_blend_takes_its_fraction_of_the_turn() {
    // One segment, target 1 rad counter-clockwise of it: weight 0.5 turns it 0.5 rad, then
    // 0.25 rad more; so does blend 0.5; both together take a quarter each call; weight 0
    // or blend 0 leave it where it is.
    let quarter = [0.25, 0.4375, 0.578125];
    for solver in SOLVERS {
        for (weight, blend, expected) in [
            (0.5, 1.0, [0.5, 0.75, 0.875]),
            (1.0, 0.5, [0.5, 0.75, 0.875]),
            (0.5, 0.5, quarter),
            (0.0, 1.0, [0.0; 3]),
            (1.0, 0.0, [0.0; 3]),
        ] {
            let spec = ChainSpec {
                solver,
                blend,
                joint: Joint::FREE.with_weight(weight),
                ..ChainSpec::new(vec2(1.0f32.cos(), 1.0f32.sin()))
            };
            let (mut points, mut ik) = rig(&arm_points(vec2(0.0, 0.0), 1, 1.0, 0.0, 0.0), &spec);
            drive(&mut points, &mut ik, 3, |view, _, it| {
                let a = signed_angle(vec2(1.0, 0.0), view.offset(0, 1));
                assert!(
                    (a - expected[it as usize]).abs() < 1e-5,
                    "{solver:?} weight {weight} blend {blend}, call {it}: at {a} rad"
                );
            });
        }
    }
}

#[test]
fn unreachable_targets_end_at_the_distance_left_over_and_stay_still() {
    // 6 segments of 0.25 m (reach 1.5 m) reaching for targets 2 and 4 m away.
    for solver in SOLVERS {
        for target in [
            vec2(2.0, 0.0),
            vec2(-1.2, 1.6),
            vec2(0.0, -4.0),
            vec2(2.8, 2.8),
        ] {
            let spec = ChainSpec {
                solver,
                max_iterations: 1000,
                ..ChainSpec::new(target)
            };
            let (mut points, mut ik) = rig(&arm_points(vec2(0.0, 0.0), 6, 0.25, 0.3, 0.4), &spec);
            drive(&mut points, &mut ik, 1, |_, _, _| {});
            let expected = target.norm() - 1.5;
            let error = ik.tip_error(&points, 0).unwrap();
            assert!(
                (error - expected).abs() < 1e-4,
                "{solver:?} {target:?}: tip {error} m off, expected {expected}"
            );
            for p in points.positions() {
                assert!(
                    cross(target / target.norm(), p).abs() < 1e-4,
                    "{solver:?} {target:?}: {p:?} off the line"
                );
            }
            // Once straight, further calls leave the pose where it is (to 10 um of rounding).
            let settled: Vec<Vec2> = points.positions().collect();
            drive(&mut points, &mut ik, 20, |_, _, _| {});
            for (a, b) in settled.iter().zip(points.positions()) {
                assert!((a - b).norm() < 1e-5, "{solver:?}: moved {a:?} -> {b:?}");
            }
        }
    }
}

/// The damping most IK tests use: 4 per second, so a reached pose settles.
fn damped() -> WorldConfig {
    WorldConfig {
        damping: Damping::from_rate(4.0).unwrap(),
        ..Default::default()
    }
}

/// A world of `config` with an XPBD distance stage and an IK stage, in that order.
fn ik_world(
    config: WorldConfig,
) -> (
    World,
    StageHandle<DistanceConstraints>,
    StageHandle<IkChains>,
) {
    let mut w = World::new(config).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let chains = w.add_stage(IkChains::new()).unwrap();
    (w, links, chains)
}

fn arm_world(
    solver: Solver,
    target: Vec2,
    blend: f32,
) -> (World, scene::Arm, StageHandle<IkChains>) {
    let (mut w, links, chains) = ik_world(damped());
    let spec = ArmSpec {
        target,
        ..ArmSpec::new(vec2(0.0, 0.0), 6, 0.25)
    };
    let arm = scene::arm(&mut w, links, chains, &spec).unwrap();
    w.edit_stage(chains, |c, _| {
        c.set_solver(arm.chain, solver)?;
        c.set_blend(arm.chain, blend)
    })
    .unwrap();
    (w, arm, chains)
}

/// The fastest of `points`, in m/s.
fn fastest(w: &World, points: std::ops::Range<usize>) -> f32 {
    points
        .map(|i| w.points().velocity(i).unwrap().norm())
        .fold(0.0, f32::max)
}

#[test]
fn an_arm_holding_a_reachable_target_comes_to_rest_and_sleeps_at_every_substep_count() {
    // Undamped, as the default world is. Before chains held their pose this arm kept its
    // joints moving at 5-115 m/s (1-32 substeps) 2-3 s after reaching, and never slept.
    for solver in SOLVERS {
        for substeps in [1, 2, 4, 8, 16, 32] {
            let config = WorldConfig {
                substeps,
                sleep: Some(Sleep::default()),
                ..Default::default()
            };
            let (mut w, links, chains) = ik_world(config);
            let spec = ArmSpec {
                target: vec2(1.2, 0.9),
                ..ArmSpec::new(vec2(0.0, 0.0), 4, 0.5)
            };
            let arm = scene::arm(&mut w, links, chains, &spec).unwrap();
            w.edit_stage(chains, |c, _| c.set_solver(arm.chain, solver))
                .unwrap();
            let case = format!("{solver:?} at {substeps} substeps");
            for _ in 0..60 {
                w.step(1.0 / 60.0).unwrap();
            }
            let speed = fastest(&w, arm.points.clone());
            assert!(speed < 0.01, "{case}: joints at {speed} m/s after 1 s");
            let tip = w
                .stage(chains)
                .unwrap()
                .tip_error(w.points(), arm.chain)
                .unwrap();
            assert!(tip < 1e-3, "{case}: tip {tip} m off");
            for _ in 0..60 {
                w.step(1.0 / 60.0).unwrap();
            }
            assert!(w.is_asleep(), "{case}: awake after 2 s");

            // A new target wakes the arm, which lets go, reaches it and rests again.
            let next = vec2(-0.5, 1.5);
            w.edit_stage(chains, |c, _| c.set_target(arm.chain, next))
                .unwrap();
            assert!(!w.is_asleep(), "{case}: a new target left the arm asleep");
            for _ in 0..120 {
                w.step(1.0 / 60.0).unwrap();
            }
            let tip = w
                .stage(chains)
                .unwrap()
                .tip_error(w.points(), arm.chain)
                .unwrap();
            let speed = fastest(&w, arm.points.clone());
            assert!(tip < 1e-3, "{case}: tip {tip} m off the second target");
            assert!(
                speed < 0.01,
                "{case}: joints at {speed} m/s at the second target"
            );
        }
    }
}

#[test]
fn in_a_world_the_arm_reaches_under_gravity_and_straightens_out_of_reach() {
    for solver in SOLVERS {
        for target in [
            vec2(0.8, 0.6),
            vec2(-0.5, 1.0),
            vec2(0.3, -1.2),
            vec2(1.0, 0.0),
        ] {
            let (mut w, arm, _) = arm_world(solver, target, 1.0);
            for _ in 0..120 {
                w.step(1.0 / 60.0).unwrap();
            }
            let tip = w.points().position(arm.points.end - 1).unwrap();
            assert!(
                (tip - target).norm() < 5e-3,
                "{solver:?} {target:?}: tip at {tip:?}"
            );
        }
        // Out of reach: straight toward the target, |target - root| - reach short of it, and
        // still from one step to the next.
        let target = vec2(2.0, 2.0);
        let (mut w, arm, _) = arm_world(solver, target, 1.0);
        for _ in 0..120 {
            w.step(1.0 / 60.0).unwrap();
        }
        let tip = |w: &World| w.points().position(arm.points.end - 1).unwrap();
        let expected = target.norm() - 1.5;
        assert!(
            ((tip(&w) - target).norm() - expected).abs() < 5e-3,
            "{solver:?}: tip {:?}",
            tip(&w)
        );
        let mut drift = 0.0f32;
        for _ in 0..60 {
            let before = tip(&w);
            w.step(1.0 / 60.0).unwrap();
            drift = drift.max((tip(&w) - before).norm());
        }
        assert!(
            drift < 1e-4,
            "{solver:?}: the tip moved {drift} m in one step"
        );
    }
}

#[test]
fn segment_lengths_are_kept_by_the_combined_solve() {
    // IK, XPBD links and gravity in one loop, the target circling at 1.8 m/s through and
    // beyond reach: the links' worst stretch, checked every step after the first half
    // second, stays under 0.2% of a segment. Then the target jumps 2 m: the arm whips (the
    // IK's turn becomes velocity) and the links stretch, but within a second of the jump
    // they are back under 1 mm.
    for solver in SOLVERS {
        let (mut w, arm, chains) = arm_world(solver, vec2(1.3, 0.2), 1.0);
        w.set_profiling(true); // the stats' worst stretch
        let mut tracking = 0.0f32;
        let stretch = |w: &World| w.stats().stage("distance").unwrap().max_error.unwrap();
        for frame in 0..240 {
            let t = frame as f32 / 60.0;
            let target = vec2(0.4, 0.2) + vec2((2.0 * t).cos(), (2.0 * t).sin()) * 0.9;
            w.edit_stage(chains, |c, _| c.set_target(arm.chain, target))
                .unwrap();
            w.step(1.0 / 60.0).unwrap();
            if frame >= 30 {
                tracking = tracking.max(stretch(&w));
            }
        }
        assert!(
            tracking < 5e-4,
            "{solver:?}: links stretched by {tracking} m while tracking"
        );
        w.edit_stage(chains, |c, _| c.set_target(arm.chain, vec2(-1.0, -0.5)))
            .unwrap();
        for _ in 0..60 {
            w.step(1.0 / 60.0).unwrap();
        }
        assert!(
            stretch(&w) < 1e-3,
            "{solver:?}: links still stretched by {} m",
            stretch(&w)
        );
    }
}

#[test]
fn blend_zero_is_pure_physics_and_one_pure_ik() {
    // Blend 0 is the same world as one without the chain, to the bit; blend 1 reaches.
    let target = vec2(0.8, 0.6);
    let run = |blend: Option<f32>| {
        let (mut w, arm, chains) = arm_world(Solver::Ccd, target, blend.unwrap_or(0.0));
        if blend.is_none() {
            w.edit_stage(chains, |c, _| {
                c.truncate(0);
                Ok::<_, WorldError>(())
            })
            .unwrap();
        }
        for _ in 0..180 {
            w.step(1.0 / 60.0).unwrap();
        }
        let tip = w.points().position(arm.points.end - 1).unwrap();
        (tip, (tip - target).norm())
    };
    let (physics, _) = run(None);
    let (limp, limp_miss) = run(Some(0.0));
    assert_eq!(physics.map(f32::to_bits), limp.map(f32::to_bits));
    assert!(
        limp_miss > 1.0,
        "the limp arm hangs far from the target: {limp_miss} m"
    );
    let (_, full) = run(Some(1.0));
    assert!(full < 5e-3, "pure IK misses by {full} m");
}

#[test]
fn a_root_frame_point_turns_the_limits_with_the_body() {
    // The same limited arm and target, with the whole scene turned by 0.9 rad: measured
    // from a body point, the solved pose turns with the scene; measured from +x, it does
    // not (the limits stay in the world).
    let turn = |v: Vec2, a: f32| vec2(a.cos() * v.x - a.sin() * v.y, a.sin() * v.x + a.cos() * v.y);
    for solver in SOLVERS {
        let solve = |angle: f32, frame: RootFrame| {
            let mut pts = arm_points(vec2(0.0, 0.0), 5, 0.2, 0.0, 0.0);
            pts.push(Point::new(vec2(-0.3, 0.0)).pinned());
            for p in &mut pts {
                p.position = turn(p.position, angle);
            }
            let spec = ChainSpec {
                solver,
                max_iterations: 100,
                root_frame: frame,
                joint: Joint::limited(0.0, 0.5),
                ..ChainSpec::new(turn(vec2(0.2, 0.7), angle))
            };
            let mut points = Points::new();
            points.add_all(&pts).unwrap();
            let mut ik = IkChains::new();
            ik.add_chain(&points, 0..6, &spec).unwrap();
            drive(&mut points, &mut ik, 1, |_, _, _| {});
            (0..6)
                .map(|i| turn(points.position(i).unwrap(), -angle))
                .collect::<Vec<_>>()
        };
        let body = solve(0.0, RootFrame::Point(6));
        let body_turned = solve(0.9, RootFrame::Point(6));
        for (a, b) in body.iter().zip(&body_turned) {
            assert!((a - b).norm() < 1e-4, "{solver:?}: {a:?} vs {b:?}");
        }
        let world = solve(0.0, RootFrame::Fixed(0.0));
        let world_turned = solve(0.9, RootFrame::Fixed(0.0));
        let apart = world
            .iter()
            .zip(&world_turned)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f32::max);
        assert!(
            apart > 0.05,
            "{solver:?}: fixed frame ignored the turn ({apart} m)"
        );
    }
}

#[test]
fn a_free_root_is_left_where_the_physics_puts_it() {
    // Driven by hand, a solve call never touches the root, free or pinned: its displacement
    // is the same to the bit, while the rest of the chain moves.
    for solver in SOLVERS {
        let mut pts = arm_points(vec2(0.0, 0.0), 4, 0.3, 0.0, 0.2);
        pts[0] = Point::new(vec2(0.0, 0.0));
        let spec = ChainSpec {
            solver,
            max_iterations: 20,
            ..ChainSpec::new(vec2(0.2, 0.8))
        };
        let (mut points, mut ik) = rig(&pts, &spec);
        drive(&mut points, &mut ik, 3, |view, _, it| {
            assert_eq!(view.displacement(0), Vec2::zeros(), "{solver:?} call {it}");
            assert!(view.displacement(4).norm() > 0.1);
        });
    }
    // In a world without gravity, a free-rooted arm whose target glides from its tip to a
    // point in reach reaches it; the links pass a little of the arm's motion on to the
    // root: measured 0.7 cm with FABRIK and 6.7 cm with CCD, whose tip-first turns swing
    // the outer points fast.
    for (solver, bound) in [(Solver::Fabrik, 0.015), (Solver::Ccd, 0.1)] {
        let (mut w, links, chains) = ik_world(WorldConfig {
            gravity: Vec2::zeros(),
            ..damped()
        });
        let root = vec2(3.0, -2.0);
        let spec = ArmSpec {
            pin_root: false,
            ..ArmSpec::new(root, 5, 0.2)
        };
        let arm = scene::arm(&mut w, links, chains, &spec).unwrap();
        w.edit_stage(chains, |c, _| c.set_solver(arm.chain, solver))
            .unwrap();
        let (from, to) = (root + vec2(1.0, 0.0), root + vec2(0.4, 0.7));
        for frame in 0..180 {
            let s = (frame as f32 / 120.0).min(1.0);
            w.edit_stage(chains, |c, _| {
                c.set_target(arm.chain, from + (to - from) * s)
            })
            .unwrap();
            w.step(1.0 / 60.0).unwrap();
        }
        let moved = (w.points().position(arm.points.start).unwrap() - root).norm();
        assert!(moved < bound, "{solver:?}: the root moved {moved} m");
        let miss = w
            .stage(chains)
            .unwrap()
            .tip_error(w.points(), arm.chain)
            .unwrap();
        assert!(miss < 2e-3, "{solver:?}: tip {miss} m off");
    }
}

#[test]
fn a_straight_chain_leaves_the_saddle_of_a_target_on_its_line() {
    // Straight along +x, target straight ahead within reach (on a joint, between joints,
    // near the root): every angle asked is 0 until the chain is bent.
    for solver in SOLVERS {
        for x in [0.5, 1.25, 2.0, 2.9, 0.1] {
            let spec = ChainSpec {
                solver,
                max_iterations: 500,
                ..ChainSpec::new(vec2(x, 0.0))
            };
            let (mut points, mut ik) = rig(&arm_points(vec2(0.0, 0.0), 3, 1.0, 0.0, 0.0), &spec);
            drive(&mut points, &mut ik, 1, |_, _, _| {});
            let error = ik.tip_error(&points, 0).unwrap();
            assert!(
                error <= 1e-3,
                "{solver:?}, target at x = {x}: tip {error} m off"
            );
        }
    }
}

#[test]
fn degenerate_poses_stay_finite() {
    let finite = |p: &Points| p.positions().all(|v| v.x.is_finite() && v.y.is_finite());
    let cases: [(&str, Vec<Point>, Vec2); 5] = [
        (
            "target on the root",
            arm_points(vec2(0.0, 0.0), 4, 0.5, 0.0, 0.3),
            vec2(0.0, 0.0),
        ),
        (
            "target on a joint",
            arm_points(vec2(0.0, 0.0), 4, 0.5, 0.0, 0.0),
            vec2(1.0, 0.0),
        ),
        (
            "target behind a straight chain",
            arm_points(vec2(0.0, 0.0), 4, 0.5, 0.0, 0.0),
            vec2(-1.0, 0.0),
        ),
        (
            "all points coincident",
            vec![Point::new(vec2(1.0, 1.0)).pinned(); 1]
                .into_iter()
                .chain(vec![Point::new(vec2(1.0, 1.0)); 4])
                .collect(),
            vec2(2.0, 0.0),
        ),
        (
            "zero-length segments",
            vec![
                Point::new(vec2(0.0, 0.0)).pinned(),
                Point::new(vec2(0.5, 0.0)),
                Point::new(vec2(0.5, 0.0)),
                Point::new(vec2(0.5, 0.0)),
                Point::new(vec2(1.0, 0.0)),
            ],
            vec2(0.2, 0.6),
        ),
    ];
    for solver in SOLVERS {
        for (name, pts, target) in &cases {
            for joint in [Joint::FREE, Joint::limited(-1.0, 1.0).with_weight(0.7)] {
                let spec = ChainSpec {
                    solver,
                    max_iterations: 50,
                    blend: 0.8,
                    joint,
                    ..ChainSpec::new(*target)
                };
                let (mut points, mut ik) = rig(pts, &spec);
                for _ in 0..10 {
                    drive(&mut points, &mut ik, 4, |_, _, _| {});
                    assert!(
                        finite(&points),
                        "{solver:?}, {name}: {:?}",
                        points.positions().collect::<Vec<_>>()
                    );
                }
            }
        }
    }
}

/// Every position and velocity of a world as bits.
fn state_bits(w: &World) -> Vec<u32> {
    let p = w.points();
    (0..p.len())
        .flat_map(|i| {
            let (x, v) = (p.position(i).unwrap(), p.velocity(i).unwrap());
            [x.x, x.y, v.x, v.y].map(f32::to_bits)
        })
        .collect()
}

/// Twelve arms on a row of roots, CCD and FABRIK by turns, some limited, some blended,
/// reaching for targets that circle through and out of reach.
fn busy_world() -> (World, StageHandle<IkChains>) {
    let (mut w, links, chains) = ik_world(WorldConfig::default());
    let spec = ArmSpec {
        direction: vec2(0.0, 1.0),
        ..ArmSpec::new(vec2(0.0, 0.0), 6, 0.1)
    };
    let arms = scene::tentacles(&mut w, links, chains, &spec, 12, 0.4).unwrap();
    for (k, arm) in arms.into_iter().enumerate() {
        w.edit_stage(chains, |c, _| {
            c.set_solver(arm.chain, SOLVERS[k % 2])?;
            if k % 3 == 0 {
                c.set_joints(arm.chain, Joint::limited(-0.6, 0.6).with_weight(0.8))?;
            }
            c.set_blend(arm.chain, if k % 4 == 1 { 0.7 } else { 1.0 })
        })
        .unwrap();
    }
    (w, chains)
}

fn step_busy(w: &mut World, chains: StageHandle<IkChains>, frames: u32) {
    for frame in 0..frames {
        w.edit_stage(chains, |c, _| {
            (0..12).try_for_each(|k| {
                let a = frame as f32 / 60.0 * 3.0 + k as f32;
                c.set_target(k, vec2(k as f32 * 0.4, 0.3) + vec2(a.cos(), a.sin()) * 0.5)
            })
        })
        .unwrap();
        w.step(1.0 / 60.0).unwrap();
    }
}

#[test]
fn same_inputs_give_bit_identical_poses() {
    let (mut a, ca) = busy_world();
    let (mut b, cb) = busy_world();
    step_busy(&mut a, ca, 150);
    step_busy(&mut b, cb, 150);
    assert_eq!(state_bits(&a), state_bits(&b));
    assert!(
        state_bits(&a)
            .iter()
            .all(|&x| f32::from_bits(x).is_finite())
    );
}

#[test]
fn a_hundred_tentacles_reach_their_targets() {
    // 100 arms of 8 segments, 0.1 m each, on pinned roots 0.5 m apart, under gravity;
    // half of them CCD, half FABRIK, each with its own target.
    let (mut w, links, chains) = ik_world(damped());
    w.set_profiling(true); // the stats' worst errors
    let target = |k: usize| {
        let a = k as f32 * 0.7;
        vec2(k as f32 * 0.5 + 0.3 * a.cos(), 0.45 + 0.2 * a.sin())
    };
    let spec = ArmSpec {
        direction: vec2(0.0, 1.0),
        ..ArmSpec::new(vec2(0.0, 0.0), 8, 0.1)
    };
    let arms = scene::tentacles(&mut w, links, chains, &spec, 100, 0.5).unwrap();
    assert_eq!(
        arms.iter().map(|a| a.chain).collect::<Vec<_>>(),
        (0..100).collect::<Vec<_>>()
    );
    w.edit_stage(chains, |c, _| {
        (0..100).try_for_each(|k| {
            c.set_solver(k, SOLVERS[k % 2])?;
            c.set_target(k, target(k))
        })
    })
    .unwrap();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    let ik = w.stage(chains).unwrap();
    for k in 0..100 {
        let miss = ik.tip_error(w.points(), k).unwrap();
        assert!(
            miss < 5e-3,
            "tentacle {k} ({:?}): {miss} m off",
            SOLVERS[k % 2]
        );
    }
    let stretch = w.stats().stage("distance").unwrap().max_error.unwrap();
    assert!(stretch < 1e-3, "links stretched by {stretch} m");
    assert!(w.stats().stage("ik").unwrap().max_error.unwrap() < 5e-3);
}

#[test]
fn bad_input_is_rejected_and_changes_nothing() {
    let mut points = Points::new();
    points
        .add_all(&arm_points(vec2(0.0, 0.0), 3, 0.5, 0.0, 0.0))
        .unwrap();
    let mut ik = IkChains::new();
    ik.add(&points, 0..4, vec2(1.0, 1.0)).unwrap();
    let before = format!("{ik:?}");
    let t = vec2(1.0, 0.0);
    let spec = |f: fn(&mut ChainSpec)| {
        let mut s = ChainSpec::new(t);
        f(&mut s);
        s
    };
    let rejected: Vec<(Result<usize, IkError>, IkError)> = vec![
        (ik.add(&points, [0], t), IkError::ChainTooShort(1)),
        (ik.add(&points, [], t), IkError::ChainTooShort(0)),
        (
            ik.add(&points, [0, 1, 2, 1], t),
            IkError::RepeatedPoint {
                index: 1,
                first: 1,
                second: 3,
            },
        ),
        (
            ik.add(&points, [0, 9], t),
            IkError::PointOutOfRange { index: 9, len: 4 },
        ),
        (
            ik.add(&points, [0, 1], vec2(f32::NAN, 0.0)),
            IkError::NonFiniteTarget {
                x: f32::NAN,
                y: 0.0,
            },
        ),
        (
            ik.add_chain(
                &points,
                [0, 1],
                &spec(|s| s.joint = Joint::limited(0.5, -0.5)),
            ),
            IkError::LimitOrder {
                min: 0.5,
                max: -0.5,
            },
        ),
        (
            ik.add_chain(
                &points,
                [0, 1],
                &spec(|s| s.joint = Joint::limited(-4.0, 0.0)),
            ),
            IkError::LimitOutOfRange {
                min: -4.0,
                max: 0.0,
            },
        ),
        (
            ik.add_chain(
                &points,
                [0, 1],
                &spec(|s| s.joint = Joint::FREE.with_weight(1.5)),
            ),
            IkError::InvalidWeight(1.5),
        ),
        (
            ik.add_chain(&points, [0, 1], &spec(|s| s.tolerance = -1.0)),
            IkError::InvalidTolerance(-1.0),
        ),
        (
            ik.add_chain(&points, [0, 1], &spec(|s| s.max_iterations = 0)),
            IkError::InvalidIterations {
                value: 0,
                max: MAX_ITERATIONS,
            },
        ),
        (
            ik.add_chain(&points, [0, 1], &spec(|s| s.blend = -0.1)),
            IkError::InvalidBlend(-0.1),
        ),
        (
            ik.add_chain(
                &points,
                [0, 1],
                &spec(|s| s.root_frame = RootFrame::Fixed(f32::INFINITY)),
            ),
            IkError::NonFiniteAngle(f32::INFINITY),
        ),
        (
            ik.add_chain(
                &points,
                [0, 1],
                &spec(|s| s.root_frame = RootFrame::Point(1)),
            ),
            IkError::FramePointInChain {
                index: 1,
                position: 1,
            },
        ),
        (
            ik.add_chain(
                &points,
                [0, 1],
                &spec(|s| s.root_frame = RootFrame::Point(4)),
            ),
            IkError::PointOutOfRange { index: 4, len: 4 },
        ),
    ];
    for (got, want) in rejected {
        match (got, &want) {
            (Err(IkError::NonFiniteTarget { x, .. }), IkError::NonFiniteTarget { .. }) => {
                assert!(x.is_nan())
            }
            (got, want) => assert_eq!(got, Err(want.clone())),
        }
        assert_eq!(
            format!("{ik:?}"),
            before,
            "a rejected add changed the stage"
        );
    }
    let setters: Vec<(Result<(), IkError>, IkError)> = vec![
        (
            ik.set_target(0, vec2(0.0, f32::INFINITY)),
            IkError::NonFiniteTarget {
                x: 0.0,
                y: f32::INFINITY,
            },
        ),
        (
            ik.set_target(1, t),
            IkError::ChainOutOfRange { index: 1, len: 1 },
        ),
        (
            ik.set_solver(3, Solver::Fabrik),
            IkError::ChainOutOfRange { index: 3, len: 1 },
        ),
        (ik.set_blend(0, 2.0), IkError::InvalidBlend(2.0)),
        (
            ik.set_joint(0, 3, Joint::FREE),
            IkError::JointOutOfRange {
                chain: 0,
                index: 3,
                len: 3,
            },
        ),
        (
            ik.set_joint(0, 1, Joint::limited(1.0, 0.0)),
            IkError::LimitOrder { min: 1.0, max: 0.0 },
        ),
        (
            ik.set_joints(0, Joint::limited(0.0, f32::NAN)),
            IkError::LimitOutOfRange {
                min: 0.0,
                max: f32::NAN,
            },
        ),
        (
            ik.set_spec(&points, 0, &spec(|s| s.root_frame = RootFrame::Point(2))),
            IkError::FramePointInChain {
                index: 2,
                position: 2,
            },
        ),
        (
            ik.set_spec(&points, 0, &spec(|s| s.max_iterations = MAX_ITERATIONS + 1)),
            IkError::InvalidIterations {
                value: MAX_ITERATIONS + 1,
                max: MAX_ITERATIONS,
            },
        ),
    ];
    for (got, want) in setters {
        let err = got.unwrap_err();
        assert_eq!(format!("{err:?}"), format!("{want:?}"));
        assert_eq!(
            format!("{ik:?}"),
            before,
            "a rejected {want:?} changed the stage"
        );
    }
    // A world refuses a stage whose indices name no point, and nothing is added.
    let mut w = World::new(WorldConfig::default()).unwrap();
    assert!(matches!(
        w.add_stage(ik.clone()),
        Err(WorldError::InvalidStage { .. })
    ));
    // A default stage is an empty one, and takes chains like a new one.
    let mut fresh = IkChains::default();
    assert_eq!(fresh.add(&points, [2, 3], t), Ok(0));
    assert_eq!(fresh.chain(0).unwrap().collect::<Vec<_>>(), vec![2, 3]);
    // Good calls do change it.
    ik.set_joint(0, 1, Joint::limited(-PI, FRAC_PI_2)).unwrap();
    assert_eq!(ik.joint(0, 1), Some(Joint::limited(-PI, FRAC_PI_2)));
    assert!(ik.joint(0, 3).is_none() && ik.joint_count(0) == Some(3));
    let _ = TAU;
}
