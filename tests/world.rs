//! The world's guarantees: validation, atomic rejection, stage order and dispatch,
//! custom stages, determinism.

use std::sync::{Arc, Mutex};

use rail_constraint::CircleRails;
use verlet::prelude::*;
use verlet::reference::pendulum_period;
use verlet::{CoreError, PointsMut, VelocitiesMut};

fn snapshot(w: &World) -> Vec<(Vec2, Vec2)> {
    (0..w.points().len())
        .map(|i| {
            (
                w.points().position(i).unwrap(),
                w.points().velocity(i).unwrap(),
            )
        })
        .collect()
}

fn rope_world() -> (World, StageHandle<DistanceConstraints>) {
    rope_world_with(WorldConfig::default())
}

/// A ten-link rope pinned at one end, laid out level, in a world with `config`.
fn rope_world_with(config: WorldConfig) -> (World, StageHandle<DistanceConstraints>) {
    let mut w = World::new(config).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    scene::rope(
        &mut w,
        links,
        &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10),
    )
    .unwrap();
    (w, links)
}

#[test]
fn rejected_calls_leave_the_world_as_it_was() {
    let (mut w, links) = rope_world();
    w.step(1.0 / 60.0).unwrap();
    let before = snapshot(&w);
    let time = w.time();
    let len = w.stage(links).unwrap().len();

    for dt in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e-12] {
        assert!(
            matches!(w.step(dt), Err(WorldError::InvalidTimeStep(_))),
            "dt {dt} accepted"
        );
    }
    assert!(w.set_substeps(0).is_err());
    assert!(w.set_iterations(100_000).is_err());
    assert!(w.set_gravity(vec2(f32::NAN, 0.0)).is_err());
    assert!(w.add_point(Point::new(vec2(0.0, f32::NAN))).is_err());
    assert!(
        w.add_points(&[
            Point::new(vec2(0.0, 0.0)),
            Point::new(vec2(0.0, 0.0)).with_mass(-1.0)
        ])
        .is_err()
    );
    assert!(w.set_velocity(99, vec2(0.0, 0.0)).is_err());
    assert!(
        w.edit_stage(links, |d, p| d.add(p, 0, 99, Link::rigid()))
            .is_err()
    );
    assert!(
        w.edit_stage(links, |d, p| d.add(
            p,
            0,
            1,
            Link::rigid().with_compliance(-1.0)
        ))
        .is_err()
    );
    let pairs = [(0, 2, Link::rigid()), (0, 50, Link::rigid())];
    assert!(w.edit_stage(links, |d, p| d.add_all(p, pairs)).is_err());
    let mut bad = DistanceConstraints::new(Projection::Xpbd);
    let mut other = verlet::Points::new();
    other.add_all(&[Point::new(vec2(0.0, 0.0)); 40]).unwrap();
    bad.add(&other, 3, 30, Link::rigid()).unwrap();
    assert!(matches!(
        w.add_stage(bad),
        Err(WorldError::InvalidStage { .. })
    ));
    let spec = RopeSpec {
        point_mass: 0.0,
        ..RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 4)
    };
    assert!(scene::rope(&mut w, links, &spec).is_err());
    let spec = RopeSpec {
        segments: 0,
        ..RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 4)
    };
    assert!(scene::rope(&mut w, links, &spec).is_err());

    assert_eq!(snapshot(&w), before);
    assert_eq!(w.time(), time);
    assert_eq!(w.stage(links).unwrap().len(), len);
    assert_eq!(w.points().len(), 11);
}

#[test]
fn handles_only_open_their_own_stage_in_their_own_world() {
    let (a, links) = rope_world();
    let (mut b, _) = rope_world();
    assert!(a.stage(links).is_ok());
    assert!(
        matches!(b.stage(links), Err(WorldError::WrongHandle { .. })),
        "a handle from another world"
    );
    let ik = b.add_stage(CcdChains::new()).unwrap();
    assert!(b.stage(ik).is_ok());
    assert!(matches!(a.stage(ik), Err(WorldError::WrongHandle { .. })));
}

type Log = Arc<Mutex<Vec<String>>>;

/// A stage that logs every call it gets.
struct Recorder {
    name: &'static str,
    phase: Phase,
    work: bool,
    log: Log,
}

impl Recorder {
    fn note(&self, what: &str, ctx: &StepContext) {
        self.log.lock().unwrap().push(format!(
            "{} {what} s{} i{}",
            self.name, ctx.substep, ctx.iteration
        ));
    }
}

impl Stage for Recorder {
    fn name(&self) -> &str {
        self.name
    }
    fn phase(&self) -> Phase {
        self.phase
    }
    fn has_work(&self) -> bool {
        self.work
    }
    fn validate(&self, _: usize) -> Result<(), CoreError> {
        Ok(())
    }
    fn begin_substep(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        self.note("begin", ctx);
    }
    fn solve(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        self.note("solve", ctx);
    }
    fn end_substep(&mut self, _: &mut VelocitiesMut<'_>, ctx: &StepContext) {
        self.note("end", ctx);
    }
}

#[test]
fn stages_run_in_phase_order_and_idle_stages_are_never_called() {
    let log: Log = Arc::default();
    let mut w = World::new(WorldConfig {
        substeps: 2,
        iterations: 2,
        ..Default::default()
    })
    .unwrap();
    w.add_point(Point::new(vec2(0.0, 0.0))).unwrap();
    for (name, phase, work) in [
        ("contact", Phase::Contact, true),
        ("idle", Phase::Drive, false),
        ("drive", Phase::Drive, true),
        ("user", Phase::Constraint, true),
    ] {
        w.add_stage(Recorder {
            name,
            phase,
            work,
            log: log.clone(),
        })
        .unwrap();
    }
    w.step(0.1).unwrap();
    let got = log.lock().unwrap().clone();
    let mut want = Vec::new();
    for s in 0..2 {
        for n in ["drive", "user", "contact"] {
            want.push(format!("{n} begin s{s} i0"));
        }
        for i in 0..2 {
            for n in ["drive", "user", "contact"] {
                want.push(format!("{n} solve s{s} i{i}"));
            }
        }
        for n in ["drive", "user", "contact"] {
            want.push(format!("{n} end s{s} i0"));
        }
    }
    assert_eq!(got, want);
    let names: Vec<_> = w
        .stats()
        .stages
        .iter()
        .map(|s| (s.name.as_str(), s.active))
        .collect();
    assert_eq!(
        names,
        [
            ("idle", false),
            ("drive", true),
            ("user", true),
            ("contact", true)
        ]
    );
}

/// A user stage whose index can be set from outside, to break it on purpose.
struct Anchor {
    point: usize,
}

impl Stage for Anchor {
    fn name(&self) -> &str {
        "anchor"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn validate(&self, n: usize) -> Result<(), CoreError> {
        verlet::check_indices("anchor", [self.point], n)
    }
    fn solve(&mut self, p: &mut PointsMut<'_>, _: &StepContext) {
        p.set_position(self.point, vec2(0.0, 0.0));
    }
}

#[test]
fn an_edit_that_breaks_a_user_stage_quarantines_it_until_fixed() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_point(Point::new(vec2(0.0, 0.0))).unwrap();
    let anchor = w.add_stage(Anchor { point: 0 }).unwrap();
    let err = w
        .edit_stage(anchor, |a, _| {
            a.point = 7;
            Ok::<_, WorldError>(())
        })
        .unwrap_err();
    assert!(matches!(err, WorldError::InvalidStage { .. }), "{err}");
    w.step(1.0 / 60.0).unwrap(); // would index point 7 if it ran
    assert!(w.stats().stages[0].quarantined && !w.stats().stages[0].active);
    assert!(
        w.points().position(0).unwrap().y < 0.0,
        "unanchored, the point fell"
    );
    w.edit_stage(anchor, |a, _| {
        a.point = 0;
        Ok::<_, WorldError>(())
    })
    .unwrap();
    w.step(1.0 / 60.0).unwrap();
    assert!(w.stats().stages[0].active);
    assert_eq!(w.points().position(0), Some(vec2(0.0, 0.0)));
}

#[test]
fn a_user_constraint_crate_plugs_in_beside_the_built_in_layers() {
    // rail-constraint depends on verlet-core alone. A bead on a 1 m rail is a pendulum.
    let theta0 = 30f32.to_radians();
    let mut w = World::new(WorldConfig {
        substeps: 16,
        iterations: 1,
        ..Default::default()
    })
    .unwrap();
    let bead = w
        .add_point(Point::new(vec2(theta0.sin(), -theta0.cos())))
        .unwrap();
    let mut rails = CircleRails::new();
    rails.add(w.points(), bead, vec2(0.0, 0.0), 0.0).unwrap();
    w.add_stage(rails).unwrap();
    let dt = 1.0 / 120.0;
    let (mut last, mut crossings) = (theta0.sin(), Vec::new());
    for _ in 0..1200 {
        w.step(dt).unwrap();
        let x = w.points().position(bead).unwrap().x;
        if last > 0.0 && x <= 0.0 {
            crossings.push(w.time() - dt as f64 * (x / (x - last)) as f64);
        }
        last = x;
    }
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let exact = pendulum_period(1.0, 9.81, theta0 as f64);
    assert!(
        (period / exact - 1.0).abs() < 5e-3,
        "period {period} s vs exact {exact} s"
    );
    let on_rail = w.points().position(bead).unwrap().norm();
    assert!(
        (on_rail - 1.0).abs() < 1e-4,
        "bead left its rail: r = {on_rail}"
    );
}

fn busy_world() -> World {
    let mut w = World::new(WorldConfig {
        damping: Damping::SEED,
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    l.add_ground(&mut w, 0.0, Material::new(0.4).unwrap())
        .unwrap();
    scene::rope(
        &mut w,
        l.links,
        &RopeSpec::new(vec2(-2.0, 2.0), vec2(0.0, 2.0), 16),
    )
    .unwrap();
    scene::blob(
        &mut w,
        l.links,
        l.areas,
        &BlobSpec::new(vec2(1.0, 1.0), 0.3, 20),
    )
    .unwrap();
    let arm = ArmSpec {
        target: vec2(2.5, 1.5),
        ..ArmSpec::new(vec2(2.0, 0.5), 5, 0.2)
    };
    scene::arm(&mut w, l.links, l.chains, &arm).unwrap();
    w
}

fn bits(w: &World) -> Vec<u32> {
    snapshot(w)
        .into_iter()
        .flat_map(|(p, v)| [p.x, p.y, v.x, v.y])
        .map(f32::to_bits)
        .collect()
}

#[test]
fn the_same_inputs_give_bit_identical_results() {
    let (mut a, mut b) = (busy_world(), busy_world());
    assert!(!b.is_profiling(), "off by default");
    a.set_profiling(true);
    for k in 0..300 {
        let dt = if k % 3 == 0 { 1.0 / 60.0 } else { 1.0 / 90.0 };
        a.step(dt).unwrap();
        b.step(dt).unwrap();
    }
    assert_eq!(bits(&a), bits(&b), "profiling must not change the physics");
    assert!(
        b.stats()
            .stages
            .iter()
            .all(|s| s.max_error.is_none() && s.time.is_zero())
    );
    // Every stage that ran reports its error; the body contacts, with no bodies, did not.
    let ran = a.stats().stages.iter().filter(|s| s.active);
    assert!(ran.clone().count() >= 4 && ran.clone().all(|s| s.max_error.is_some()));
}

/// A stage with velocity work that does nothing: beside it, a world commits each substep
/// and predicts the next in separate passes. It cannot say which points it ties either
/// (it keeps [`Stage::couple`]'s default), so a world with it is one island.
pub(crate) struct Idle;

impl Stage for Idle {
    fn name(&self) -> &str {
        "idle"
    }
    fn has_work(&self) -> bool {
        true
    }
    fn validate(&self, _: usize) -> Result<(), CoreError> {
        Ok(())
    }
    fn solve(&mut self, _: &mut PointsMut<'_>, _: &StepContext) {}
    fn end_substep(&mut self, _: &mut VelocitiesMut<'_>, _: &StepContext) {}
}

#[test]
fn committing_and_predicting_together_changes_no_bit() {
    // A damped rope, blob and cloth (more points than one block of the commit), pushed
    // now and then, at varying frame times; without contacts no stage has velocity work,
    // so the world commits and predicts together unless `Idle` is there.
    let run = |separately: bool| {
        let mut w = World::new(WorldConfig {
            damping: Damping::from_rate(0.7).unwrap(),
            ..Default::default()
        })
        .unwrap();
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Xpbd))
            .unwrap();
        let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
        scene::rope(
            &mut w,
            links,
            &RopeSpec::new(vec2(-2.0, 2.0), vec2(0.0, 2.0), 16),
        )
        .unwrap();
        scene::blob(
            &mut w,
            links,
            areas,
            &BlobSpec::new(vec2(1.0, 1.0), 0.3, 20),
        )
        .unwrap();
        scene::cloth(&mut w, links, &ClothSpec::new(vec2(3.0, 2.0), 24, 16)).unwrap();
        if separately {
            w.add_stage(Idle).unwrap();
        }
        let n = w.points().len();
        for k in 0..120 {
            if k % 7 == 0 {
                w.apply_force(k % n, vec2(3.0, 1.0)).unwrap();
            }
            let dt = if k % 3 == 0 { 1.0 / 60.0 } else { 1.0 / 90.0 };
            w.step(dt).unwrap();
        }
        bits(&w)
    };
    assert_eq!(run(false), run(true));
}

/// A blob dropped onto the ground (with friction), damped, with sleeping on.
fn sleepy_blob() -> (World, std::ops::Range<usize>) {
    let (mut w, l) = crate::sleep::sleepy_world();
    let blob = scene::blob(
        &mut w,
        l.links,
        l.areas,
        &BlobSpec::new(vec2(0.0, 0.6), 0.3, 24),
    )
    .unwrap();
    (w, blob.points)
}

/// Steps until the world falls asleep; the number of steps it took.
fn steps_to_sleep(w: &mut World, most: usize) -> Option<usize> {
    (1..=most).find(|_| {
        w.step(1.0 / 60.0).unwrap();
        w.is_asleep()
    })
}

#[test]
fn a_world_at_rest_falls_asleep_stays_put_and_wakes_on_a_push() {
    let (mut w, blob) = sleepy_blob();
    let took = steps_to_sleep(&mut w, 60 * 20).expect("the blob comes to rest");
    // It fell for at least a few frames and then needed half a second of stillness.
    assert!(took > 30, "asleep after {took} steps");
    assert!(w.stats().asleep);
    let still = snapshot(&w);
    assert!(still.iter().all(|&(_, v)| v == Vec2::zeros()));
    let t = w.time();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert_eq!(snapshot(&w), still, "a sleeping world does not move");
    assert_eq!(w.stats().iterations_run, 0);
    assert!((w.time() - t - 2.0).abs() < 1e-5, "but its clock runs");

    // A rejected call changes nothing, so the world sleeps on.
    assert!(w.apply_force(usize::MAX, vec2(1.0, 0.0)).is_err());
    assert!(w.is_asleep());

    // A push wakes it, and it moves.
    let p = blob.start;
    w.apply_impulse(p, vec2(0.0, 0.05)).unwrap();
    assert!(!w.is_asleep());
    w.step(1.0 / 60.0).unwrap();
    assert!(w.points().position(p).unwrap().y > still[p].0.y);
    // And it falls asleep again once it is still.
    assert!(steps_to_sleep(&mut w, 60 * 20).is_some());
}

#[test]
fn a_moving_world_never_sleeps() {
    // An undamped rope swings for ever.
    let (mut w, _) = rope_world_with(WorldConfig {
        sleep: Some(Sleep::default()),
        ..Default::default()
    });
    assert_eq!(steps_to_sleep(&mut w, 600), None);

    // A pinned point that moves by its own velocity keeps an otherwise still world awake.
    let (mut w, _) = sleepy_blob();
    steps_to_sleep(&mut w, 60 * 20).expect("the blob comes to rest");
    let anchor = w.add_point(Point::new(vec2(5.0, 5.0)).pinned()).unwrap();
    w.set_velocity(anchor, vec2(0.1, 0.0)).unwrap();
    assert_eq!(steps_to_sleep(&mut w, 600), None);
}

#[test]
fn invalid_sleep_settings_are_rejected() {
    for (speed, time, jitter) in [
        (-1.0, 0.5, 0.0),
        (f32::NAN, 0.5, 0.0),
        (0.1, -0.5, 0.0),
        (0.1, f32::INFINITY, 0.0),
        (0.1, 0.5, -1e-3),
        (0.1, 0.5, f32::NAN),
    ] {
        let config = WorldConfig {
            sleep: Some(Sleep {
                speed,
                time,
                jitter,
            }),
            ..Default::default()
        };
        assert!(matches!(
            World::new(config),
            Err(WorldError::InvalidSleep { .. })
        ));
        let mut w = World::new(WorldConfig::default()).unwrap();
        assert!(w.set_config(config).is_err());
        assert_eq!(w.config().sleep, None);
    }
}

#[test]
fn a_rope_at_rest_below_the_origin_never_keeps_subnormal_coordinates() {
    // Released level, the rope swings down and, damped, comes to rest along the y axis:
    // its x coordinates and velocities decay towards zero, into the range where squaring
    // them underflows (where x86 arithmetic takes microcode assists). The world's
    // periodic flush takes such values to exactly zero within FLUSH_EVERY steps.
    let (mut w, _) = rope_world_with(WorldConfig {
        damping: Damping::from_rate(1.0).unwrap(),
        ..Default::default()
    });
    let tiny = |v: f32| v != 0.0 && !(v * v).is_normal();
    let (mut run, mut longest, mut seen) = (0u64, 0u64, false);
    for _ in 0..60 * 150 {
        w.step(1.0 / 60.0).unwrap();
        let any = (0..w.points().len()).any(|i| {
            let (p, v) = (
                w.points().position(i).unwrap(),
                w.points().velocity(i).unwrap(),
            );
            tiny(p.x) || tiny(v.x)
        });
        run = if any { run + 1 } else { 0 };
        longest = longest.max(run);
        seen |= any;
    }
    assert!(
        seen,
        "the rope never got that still: the test proves nothing"
    );
    assert!(
        longest <= verlet::world::FLUSH_EVERY,
        "tiny values lasted {longest} steps"
    );
    assert!((0..w.points().len()).all(|i| w.points().position(i).unwrap().x == 0.0));
}
