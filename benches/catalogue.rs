//! The constraint catalogue: one solver iteration of each kind, in ns per constraint (the
//! throughput's elements), each beside the distance constraints of the same body solved
//! in insertion order as a yardstick measured in the same run.
//!
//! `cargo bench --bench catalogue`.
//!
//! - `bend`: a rope of 1,001 points and 999 bends, and its 1,000 links.
//! - `rod`: 10 rods of 100 points, 99 links and 98 bends each, solved whole; the same
//!   ropes' 990 links by the direct solver.
//! - `limits`: the 40 x 30 cloth of `examples/cloth_tear`, 2,330 limit links, and the same
//!   cloth's distance links.
//! - `gas`: 100 balloons of 32 points, per point, one substep's push (the gas acts once a
//!   substep, not per iteration); the same balloons' area constraints.
//! - `shape matching`: a 32 x 32 jelly as one shape and in 3 x 3-cell clusters, per
//!   member point.
//! - `handles`: 1,000 handles on 1,000 points.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use verlet::constraints::{
    AreaConstraints, Balloons, Bend, BendConstraints, DistanceConstraints, Handle, Handles,
    LimitLinks, Match, Projection, Rods, ShapeMatching, Solver,
};
use verlet::prelude::*;
use verlet::scene::{BalloonSpec, JellySpec};
use verlet::{PointStorage, Points, PointsMut, integrate};

/// A substep of the default frame (1/60 s in 8), its points predicted under gravity.
fn predicted(world: &World) -> (Points, StepContext) {
    let mut points = world.points().clone();
    let ctx = StepContext::new(1.0 / 480.0, 8, 2, vec2(0.0, -9.81));
    integrate::predict(&mut points, ctx.dt, 0.0, ctx.gravity, Damping::NONE);
    (points, ctx)
}

/// Benches one iteration of `stage` on `world`'s points as `name`, `elements` per call.
fn iteration<S: Stage>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    world: &World,
    mut stage: S,
    elements: usize,
) {
    let (mut points, ctx) = predicted(world);
    let mut view = PointsMut::from_slices(points.slices_mut());
    stage.begin_substep(&mut view, &ctx);
    g.throughput(Throughput::Elements(elements as u64));
    g.bench_function(name, |b| b.iter(|| stage.solve(black_box(&mut view), &ctx)));
}

fn world() -> World {
    World::new(WorldConfig::default()).expect("default settings")
}

fn bend(c: &mut Criterion) {
    let mut g = c.benchmark_group("catalogue/bend");
    for projection in [Projection::Pbd, Projection::Xpbd] {
        let mut w = world();
        let links = w
            .add_stage(DistanceConstraints::new(projection))
            .expect("a stage");
        let bends = w
            .add_stage(BendConstraints::new(projection))
            .expect("a stage");
        w.edit_stage(links, |d, _| d.set_solver(Solver::GaussSeidel))
            .expect("any solver");
        let spec = RopeSpec::new(vec2(0.0, 0.0), vec2(10.0, 0.0), 1000);
        let rope = scene::rope(&mut w, links, &spec).expect("a rope");
        let bend = Bend::rigid().with_compliance(1e-3);
        w.edit_stage(bends, |b, p| b.add_chain(p, rope.points.clone(), bend))
            .expect("bends");
        let b = w.stage(bends).expect("the stage").clone();
        let l = w.stage(links).expect("the stage").clone();
        iteration(&mut g, &format!("{projection:?} 999 bends"), &w, b, 999);
        iteration(
            &mut g,
            &format!("{projection:?} 1000 links (yardstick)"),
            &w,
            l,
            1000,
        );
    }
    g.finish();
}

fn rod(c: &mut Criterion) {
    let mut g = c.benchmark_group("catalogue/rod");
    let mut w = world();
    let rods = w.add_stage(Rods::new(Projection::Xpbd)).expect("a stage");
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .expect("a stage");
    let bend = Bend::rigid().with_compliance(1e-3);
    for k in 0..10 {
        let y = -(k as f32);
        let spec = RopeSpec::new(vec2(0.0, y), vec2(5.0, y), 99);
        scene::stiff_rope(&mut w, rods, &spec, bend).expect("a rod");
        scene::rope(
            &mut w,
            links,
            &RopeSpec::new(vec2(0.0, y - 0.5), vec2(5.0, y - 0.5), 99),
        )
        .expect("a rope");
    }
    let r = w.stage(rods).expect("the stage").clone();
    let l = w.stage(links).expect("the stage").clone();
    iteration(&mut g, "Xpbd 10 rods of 99 links and 98 bends", &w, r, 1970);
    iteration(&mut g, "Xpbd 990 links, direct (yardstick)", &w, l, 990);
    g.finish();
}

fn limits(c: &mut Criterion) {
    let mut g = c.benchmark_group("catalogue/limits");
    let spec = ClothSpec {
        spacing: 0.025,
        point_mass: 0.002,
        ..ClothSpec::new(vec2(0.0, 0.0), 40, 30)
    };
    for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
        let mut w = world();
        let limits = w.add_stage(LimitLinks::new(projection)).expect("a stage");
        let cloth = scene::tearable_cloth(&mut w, limits, &spec, 1e9).expect("a cloth");
        let mut y = world();
        let links = y
            .add_stage(DistanceConstraints::new(projection))
            .expect("a stage");
        y.edit_stage(links, |d, _| d.set_solver(Solver::GaussSeidel))
            .expect("any solver");
        scene::cloth(&mut y, links, &spec).expect("a cloth");
        let n = cloth.links.len();
        let l = w.stage(limits).expect("the stage").clone();
        let d = y.stage(links).expect("the stage").clone();
        iteration(&mut g, &format!("{projection:?} {n} limit links"), &w, l, n);
        iteration(
            &mut g,
            &format!("{projection:?} {n} links (yardstick)"),
            &y,
            d,
            n,
        );
    }
    g.finish();
}

fn gas(c: &mut Criterion) {
    let mut g = c.benchmark_group("catalogue/gas");
    let mut w = world();
    let balloons = w.add_stage(Balloons::new()).expect("a stage");
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .expect("a stage");
    let areas = w
        .add_stage(AreaConstraints::new(Projection::Xpbd))
        .expect("a stage");
    for k in 0..100 {
        let centre = vec2((k % 10) as f32 * 0.8, 0.5 + (k / 10) as f32 * 0.8);
        let b = scene::balloon(&mut w, balloons, links, &BalloonSpec::new(centre, 0.3, 32))
            .expect("a balloon");
        let ring = b.points.clone();
        w.edit_stage(areas, |a, p| a.add(p, ring, Area::incompressible()))
            .expect("an area");
    }
    let (mut points, ctx) = predicted(&w);
    let mut view = PointsMut::from_slices(points.slices_mut());
    let mut b = w.stage(balloons).expect("the stage").clone();
    g.throughput(Throughput::Elements(3200));
    g.bench_function("100 balloons x 32, one substep's push", |bench| {
        bench.iter(|| b.begin_substep(black_box(&mut view), &ctx))
    });
    let a = w.stage(areas).expect("the stage").clone();
    iteration(
        &mut g,
        "100 areas x 32, one iteration (yardstick)",
        &w,
        a,
        3200,
    );
    g.finish();
}

fn shape_matching(c: &mut Criterion) {
    let mut g = c.benchmark_group("catalogue/shape matching");
    for cluster in [None, Some(3)] {
        let mut w = world();
        let shapes = w
            .add_stage(ShapeMatching::new(Projection::Xpbd))
            .expect("a stage");
        let spec = JellySpec {
            shape: Match::with_frequency(5.0),
            cluster,
            ..JellySpec::new(vec2(0.0, 0.0), 32, 32)
        };
        let jelly = scene::jelly(&mut w, shapes, &spec).expect("a jelly");
        let s = w.stage(shapes).expect("the stage").clone();
        let members: usize = jelly
            .shapes
            .clone()
            .map(|k| s.members(k).expect("a shape").len())
            .sum();
        let name = match cluster {
            None => "Xpbd one 32 x 32 shape".to_string(),
            Some(c) => format!("Xpbd {} clusters of {c} x {c} cells", jelly.shapes.len()),
        };
        iteration(&mut g, &name, &w, s, members);
    }
    g.finish();
}

fn handles(c: &mut Criterion) {
    let mut g = c.benchmark_group("catalogue/handles");
    let mut w = world();
    let handles = w
        .add_stage(Handles::new(Projection::Xpbd))
        .expect("a stage");
    let pts: Vec<Point> = (0..1000)
        .map(|k| Point::new(vec2(k as f32 * 0.01, 0.0)))
        .collect();
    let range = w.add_points(&pts).expect("points");
    w.edit_stage(handles, |h, p| {
        for i in range.clone() {
            let at = p.position(i).expect("a point") + vec2(0.0, 0.1);
            h.grab(p, i, at, Handle::with_compliance(1e-3))?;
        }
        Ok::<_, WorldError>(())
    })
    .expect("handles");
    let h = w.stage(handles).expect("the stage").clone();
    iteration(&mut g, "Xpbd 1000 handles", &w, h, 1000);
    g.finish();
}

criterion_group!(benches, bend, rod, limits, gas, shape_matching, handles);
criterion_main!(benches);
