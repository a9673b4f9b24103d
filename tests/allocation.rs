//! No allocation inside a step. A test binary of its own, because it swaps the global
//! allocator for a counting one and must be the only test running in its process.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use verlet::constraints::{DistanceConstraints, Projection, Solver};
use verlet::prelude::*;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
/// Bytes allocated and not yet freed, and the most there have been since the last reset.
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

/// The most bytes held at once while `f` ran, beyond those held before it.
fn peak_of<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let r = f();
    (r, PEAK.load(Ordering::Relaxed) - base)
}

// SAFETY: forwards to the system allocator, counting calls and bytes on the way.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        grew(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // Counted as the new block arriving before the old one goes, as a move would.
        grew(new_size);
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Every layer and every solver in one world: rope (insertion order), heavy chain (direct,
/// SHAKE), cloth (coloured, large enough to go parallel), blobs with areas, an arm, ground.
/// Returns the cloth's links too.
fn everything(threads: u32) -> (World, StageHandle<DistanceConstraints>) {
    let mut w = World::new(WorldConfig {
        damping: Damping::SEED,
        ..Default::default()
    })
    .unwrap();
    w.set_threads(threads).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    l.add_ground(&mut w, -3.0, Material::new(0.3).unwrap())
        .unwrap();
    scene::rope(
        &mut w,
        l.links,
        &RopeSpec::new(vec2(-3.0, 2.0), vec2(-1.0, 2.0), 24),
    )
    .unwrap();
    scene::blob(
        &mut w,
        l.links,
        l.areas,
        &BlobSpec::new(vec2(1.0, 0.0), 0.3, 24),
    )
    .unwrap();
    let arm = ArmSpec {
        target: vec2(2.5, 1.0),
        ..ArmSpec::new(vec2(2.0, 0.0), 6, 0.2)
    };
    scene::arm(&mut w, l.links, l.chains, &arm).unwrap();
    let chain = w
        .add_stage(DistanceConstraints::new(Projection::Shake))
        .unwrap();
    w.edit_stage(chain, |d, _| d.set_solver(Solver::Direct))
        .unwrap();
    let heavy = RopeSpec {
        end_mass: Some(50.0),
        ..RopeSpec::new(vec2(4.0, 2.0), vec2(4.0, 0.0), 20)
    };
    scene::rope(&mut w, chain, &heavy).unwrap();
    let cloth = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    w.edit_stage(cloth, |d, _| d.set_solver(Solver::Coloured))
        .unwrap();
    // 256 x 128 = 32,768 points: past PARALLEL_MIN_POINTS, so two threads really are used.
    scene::cloth(&mut w, cloth, &ClothSpec::new(vec2(6.0, 2.0), 256, 128)).unwrap();
    (w, cloth)
}

#[test]
fn steps_allocate_nothing_once_warm() {
    for threads in [1, 2] {
        let (mut w, cloth) = everything(threads);
        // Warm up: scratch buffers and contact lists grow to their working size (the blob
        // lands on the ground after about 0.8 s).
        for _ in 0..120 {
            w.step(1.0 / 60.0).unwrap();
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for k in 0..60 {
            w.apply_force(0, vec2(0.1, 0.0)).unwrap();
            // A link of the cloth shortened a little every frame, as a muscle would be.
            let rest = 0.05 - 1e-4 * k as f32;
            w.edit_stage(cloth, |d, _| d.set_rest_length(7, rest))
                .unwrap();
            w.step(1.0 / 60.0).unwrap();
        }
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        // On one thread, nothing. On more, each step hands one job to the world's rayon
        // pool, whose queue (a crossbeam injector) takes a new block every 63 jobs: one
        // allocation per 63 steps, none inside the solver.
        let allowed = if threads == 1 {
            0
        } else {
            60usize.div_ceil(63)
        };
        assert!(
            during <= allowed,
            "{threads} thread(s): {during} allocations in 60 steps"
        );
    }
    steps_with_bodies_asleep_allocate_nothing();
    touching_bodies_allocate_nothing_once_warm();
    the_catalogue_allocates_nothing_once_warm();
    hostile_scene_files_are_refused_within_their_memory_bound();
}

/// A cloth of limit links torn by a hand of drag handles while it tears, a stiff rope, a
/// rope with bends, a balloon pumped up every frame and a clustered jelly: links break,
/// events are raised and targets and amounts are edited inside the measured steps.
fn the_catalogue_allocates_nothing_once_warm() {
    use verlet::constraints::{Balloons, Bend, BendConstraints, Handle, Handles, LimitLinks};
    use verlet::constraints::{Rods, ShapeMatching};
    use verlet::scene::{BalloonSpec, JellySpec};
    let mut w = World::new(WorldConfig::default()).unwrap();
    let handles = w.add_stage(Handles::new(Projection::Xpbd)).unwrap();
    let balloons = w.add_stage(Balloons::new()).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    l.add_ground(&mut w, -2.0, Material::new(0.3).unwrap())
        .unwrap();
    let limits = w.add_stage(LimitLinks::new(Projection::Xpbd)).unwrap();
    let rods = w.add_stage(Rods::new(Projection::Xpbd)).unwrap();
    let bends = w.add_stage(BendConstraints::new(Projection::Xpbd)).unwrap();
    let shapes = w.add_stage(ShapeMatching::new(Projection::Xpbd)).unwrap();
    let spec = ClothSpec {
        spacing: 0.025,
        point_mass: 0.002,
        ..ClothSpec::new(vec2(-0.4875, 0.0), 40, 30)
    };
    let cloth = scene::tearable_cloth(&mut w, limits, &spec, 20.0).unwrap();
    // Hung from its top corners only.
    for c in 1..spec.columns - 1 {
        w.set_mass(cloth.point(0, c), Mass::Dynamic(spec.point_mass))
            .unwrap();
    }
    let top: Vec<usize> = (17..23).map(|c| cloth.point(0, c)).collect();
    let hand: Vec<(usize, Vec2)> = top
        .iter()
        .map(|&i| {
            let at = w.points().position(i).unwrap();
            let k = w
                .edit_stage(handles, |h, p| {
                    h.grab(p, i, at, Handle::with_compliance(1e-3))
                })
                .unwrap();
            (k, at)
        })
        .collect();
    let rope = RopeSpec::new(vec2(1.0, 0.0), vec2(2.0, 0.0), 20);
    scene::stiff_rope(&mut w, rods, &rope, Bend::rigid().with_compliance(1e-2)).unwrap();
    let bent = scene::rope(
        &mut w,
        l.links,
        &RopeSpec::new(vec2(2.5, 0.0), vec2(3.5, 0.0), 20),
    )
    .unwrap();
    w.edit_stage(bends, |b, p| {
        b.add_chain(p, bent.points, Bend::rigid().with_compliance(1e-2))
    })
    .unwrap();
    let balloon = scene::balloon(
        &mut w,
        balloons,
        l.links,
        &BalloonSpec::new(vec2(-2.0, -1.0), 0.3, 32),
    )
    .unwrap();
    let jelly = JellySpec {
        cluster: Some(3),
        ..JellySpec::new(vec2(4.0, -1.9), 8, 8)
    };
    scene::jelly(&mut w, shapes, &jelly).unwrap();
    let amount = w
        .stage(balloons)
        .unwrap()
        .gas(balloon.balloon)
        .unwrap()
        .amount;
    let frame = |w: &mut World, k: usize| {
        let down = vec2(0.0, -0.5 * k as f32 / 60.0);
        w.edit_stage(handles, |h, _| {
            for &(j, at) in &hand {
                h.set_target(j, at + down)?;
            }
            Ok::<_, WorldError>(())
        })
        .unwrap();
        let more = amount * (1.0 + 0.005 * k as f32);
        w.edit_stage(balloons, |b, _| b.set_amount(balloon.balloon, more))
            .unwrap();
        w.step(1.0 / 60.0).unwrap();
    };
    for k in 0..45 {
        frame(&mut w, k);
    }
    let torn = w.stage(limits).unwrap().broken_count();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 45..105 {
        frame(&mut w, k);
    }
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    let tearing = w.stage(limits).unwrap().broken_count() - torn;
    assert!(tearing > 0, "the cloth tore while measured");
    assert_eq!(
        during, 0,
        "{during} allocations in 60 steps tearing {tearing} links"
    );
}

/// Twelve blobs that collide with each other, dropped into a box: once the pile has
/// settled, its steps find and resolve their contacts in buffers grown already.
fn touching_bodies_allocate_nothing_once_warm() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    let walls = Material::default().with_friction(0.4, 0.3).unwrap();
    l.add_ground(&mut w, 0.0, walls).unwrap();
    w.edit_stage(l.planes, |p, _| {
        p.add(Plane::new(vec2(1.0, 0.0), vec2(0.0, 0.0))?, walls);
        p.add(Plane::new(vec2(-1.0, 0.0), vec2(1.8, 0.0))?, walls);
        Ok::<_, WorldError>(())
    })
    .unwrap();
    for k in 0..12 {
        let centre = vec2(0.3 + (k % 3) as f32 * 0.6, 0.3 + (k / 3) as f32 * 0.6);
        let spec = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(centre, 0.25, 32)
        };
        l.add_blob_body(&mut w, &spec, walls).unwrap();
    }
    for _ in 0..240 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert!(
        !w.stage(l.bodies).unwrap().touching().is_empty(),
        "the blobs touch"
    );
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..60 {
        w.step(1.0 / 60.0).unwrap();
    }
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(
        during, 0,
        "{during} allocations in 60 steps of a settled pile"
    );
}

/// Two blobs on the ground, with sleeping on: one comes to rest, the other is kept
/// swaying by a force.
fn half_asleep() -> (World, std::ops::Range<usize>, usize) {
    let mut w = World::new(WorldConfig {
        damping: Damping::from_rate(2.0).unwrap(),
        sleep: Some(Sleep::default()),
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    w.edit_stage(l.links, |d, _| d.set_solver(Solver::Coloured))
        .unwrap();
    l.add_ground(&mut w, 0.0, Material::new(0.3).unwrap())
        .unwrap();
    let spec = |x| BlobSpec::new(vec2(x, 0.32), 0.3, 24);
    let resting = scene::blob(&mut w, l.links, l.areas, &spec(0.0)).unwrap();
    let swaying = scene::blob(&mut w, l.links, l.areas, &spec(2.0)).unwrap();
    (w, resting.points, swaying.points.start)
}

/// Part of the one test below: tests of one binary run at once, and would count each
/// other's allocations.
fn steps_with_bodies_asleep_allocate_nothing() {
    let (mut w, resting, push) = half_asleep();
    let sway = |k: usize| vec2(0.4 * (k as f32 * 0.05).sin(), 0.0);
    // Until the resting blob sleeps, and a step beyond: the stages hear of it and build
    // the awake sets they solve.
    let mut k = 0;
    while w.is_point_asleep(resting.start) != Some(true) {
        w.apply_force(push, sway(k)).unwrap();
        w.step(1.0 / 60.0).unwrap();
        k += 1;
        assert!(k < 1200, "the resting blob never fell asleep");
    }
    w.apply_force(push, sway(k)).unwrap();
    w.step(1.0 / 60.0).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in k + 1..k + 61 {
        w.apply_force(push, sway(k)).unwrap();
        w.step(1.0 / 60.0).unwrap();
    }
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(
        w.sleeping_points(),
        resting.len(),
        "one blob sleeps throughout"
    );
    assert_eq!(during, 0, "{during} allocations in 60 steps");
}

/// Each hostile scene is refused holding no more memory than its own text's worth of
/// parsing: a generator asking for 10^12 points, sizes that overflow, indices far out of
/// range, an infinite value, and texts made of the smallest items the format has, each
/// becoming the largest structure per byte of text. Run from the one test of this binary:
/// another test running beside it would count its bytes in.
fn hostile_scene_files_are_refused_within_their_memory_bound() {
    use verlet_world::file::{self, Limits, SceneError};
    let limits = Limits::default();
    let small = [
        r#"{ "bodies": [ { "rope": { "segments": 1000000000000 } } ] }"#.to_string(),
        r#"{ "bodies": [ { "cloth": { "columns": 4294967296, "rows": 4294967296 } } ] }"#.into(),
        r#"{ "bodies": [ { "points": { "points": [ {}, {} ], "links": [ { "points": [0, 1000000000000000000] } ] } } ] }"#.into(),
        r#"{ "bodies": [ { "blob": { "radius": 1e39 } } ] }"#.into(),
        r#"{ "colliders": [ { "shape": { "ball": { "radius": 1e39 } } } ] }"#.into(),
    ];
    for text in &small {
        let (r, peak) = peak_of(|| file::load_str(text, &limits));
        assert!(r.is_err(), "{text}");
        assert!(peak < 64 << 10, "{text}: {peak} bytes");
        println!("{peak:>9} bytes at most: {}", r.unwrap_err());
    }
    // A megabyte of the densest items: empty points past the point limit, bodies, links.
    let mb = 1 << 20;
    let fill = |head: &str, item: &str, tail: &str| {
        let n = (mb - head.len() - tail.len()) / (item.len() + 1);
        format!("{head}{}{tail}", vec![item; n].join(","))
    };
    let dense = [
        fill(
            r#"{ "bodies": [ { "points": { "points": ["#,
            "{}",
            "] } } ] }",
        ),
        fill(r#"{ "bodies": ["#, r#"{"rope":{}}"#, "] }"),
        fill(r#"{ "bodies": ["#, r#"{"points":{}}"#, "] }"),
        fill(
            r#"{ "bodies": [ { "points": { "points": [ {}, {} ], "links": ["#,
            r#"{"points":[0,1]}"#,
            "] } } ] }",
        ),
        fill(r#"{ "planes": ["#, "{}", "] }"),
    ];
    let tight = Limits {
        max_points: 1000,
        max_constraints: 1000,
        ..Limits::default()
    };
    for text in &dense {
        let (r, peak) = peak_of(|| file::load_str(text, &tight));
        assert!(matches!(r, Err(SceneError::Limit { .. })), "{:?}", r.err());
        let per_byte = peak as f64 / text.len() as f64;
        println!(
            "{peak:>9} bytes at most for {} bytes of text ({per_byte:.1} per byte): {}",
            text.len(),
            r.unwrap_err()
        );
        assert!(per_byte < 36.0, "{per_byte} bytes per byte of text");
    }
}
