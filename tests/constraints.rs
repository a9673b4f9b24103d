//! Distance and area constraints, plane contacts and CCD, stepped in a world.

use verlet::prelude::*;

fn world(substeps: u32, iterations: u32) -> World {
    World::new(WorldConfig {
        substeps,
        iterations,
        ..Default::default()
    })
    .unwrap()
}

/// A rope hanging straight down from a pinned top, at rest with every link at its rest
/// length, left to settle under gravity; returns the worst relative stretch of any link.
/// Solved by Gauss-Seidel on purpose: these tests measure how it converges. The default
/// solver holds the rope exactly (`the_default_solver_holds_a_hanging_rope_exactly`).
fn hanging_rope_stretch(substeps: u32, iterations: u32, projection: Projection) -> f32 {
    hanging_rope_stretch_with(substeps, iterations, projection, LinkSolver::GaussSeidel)
}

fn hanging_rope_stretch_with(
    substeps: u32,
    iterations: u32,
    projection: Projection,
    solver: LinkSolver,
) -> f32 {
    let mut w = world(substeps, iterations);
    w.set_damping(Damping::from_rate(2.0).unwrap());
    let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
    w.edit_stage(links, |d, _| d.set_solver(solver)).unwrap();
    let rope = scene::rope(
        &mut w,
        links,
        &RopeSpec::new(vec2(0.0, 0.0), vec2(0.0, -2.0), 20),
    )
    .unwrap();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    let d = w.stage(links).unwrap();
    rope.links
        .map(|k| d.length(w.points(), k).unwrap() / d.rest_length(k).unwrap() - 1.0)
        .fold(0.0f32, |m, e| m.max(e.abs()))
}

#[test]
fn the_default_solver_holds_a_hanging_rope_exactly() {
    let worst = hanging_rope_stretch_with(1, 1, Projection::Xpbd, LinkSolver::Auto);
    let gauss_seidel = hanging_rope_stretch(1, 1, Projection::Xpbd);
    assert!(worst < 1e-5, "stretched by {worst} at 1 x 1");
    assert!(
        gauss_seidel > 1e3 * worst,
        "Gauss-Seidel stretched by {gauss_seidel}"
    );
}

#[test]
fn hanging_rope_stays_near_rest_length() {
    // Gauss-Seidel leaves a steady residual each substep: gravity sags the chain by about
    // g h^2 and a few sweeps cannot carry the correction up 20 links. The top link, which
    // carries the whole rope, stretches most; the residual shrinks like h^2.
    let coarse = hanging_rope_stretch(8, 4, Projection::Xpbd);
    assert!(coarse < 2.5e-3, "links stretched by {coarse} at 8 substeps");
    let fine = hanging_rope_stretch(16, 4, Projection::Xpbd);
    assert!(
        fine < coarse / 3.0,
        "halving h should cut the stretch ~4x: {coarse} -> {fine}"
    );
}

#[test]
fn rope_error_falls_as_iterations_rise() {
    let errors: Vec<f32> = [1, 2, 4, 8, 16, 32]
        .iter()
        .map(|&it| hanging_rope_stretch(1, it, Projection::Xpbd))
        .collect();
    for pair in errors.windows(2) {
        assert!(
            pair[1] < pair[0],
            "error did not fall with iterations: {errors:?}"
        );
    }
    assert!(
        errors[5] < errors[0] / 10.0,
        "32 iterations should gain a decade: {errors:?}"
    );
}

#[test]
fn pbd_rope_also_converges_with_iterations() {
    let few = hanging_rope_stretch(1, 2, Projection::Pbd);
    let many = hanging_rope_stretch(1, 32, Projection::Pbd);
    assert!(many < few / 10.0, "{few} -> {many}");
}

#[test]
fn a_hanging_mass_reads_its_weight_as_tension() {
    let mut w = world(8, 4);
    w.set_damping(Damping::from_rate(5.0).unwrap());
    let top = w.add_point(Point::new(vec2(0.0, 0.0)).pinned()).unwrap();
    let bob = w
        .add_point(Point::new(vec2(0.0, -1.0)).with_mass(3.0))
        .unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd).with_forces(true))
        .unwrap();
    let k = w
        .edit_stage(links, |d, p| d.add(p, top, bob, Link::rigid()))
        .unwrap();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    let tension = w.stage(links).unwrap().force(k).unwrap();
    assert!(
        (tension - 3.0 * 9.81).abs() < 0.01 * 3.0 * 9.81,
        "tension {tension} N"
    );
}

#[test]
fn force_output_changes_no_bit_of_the_motion() {
    // A coloured XPBD cloth of compliant links (whose multipliers every projection reads)
    // beside one of rigid links (whose multipliers only force output keeps), stepped with
    // force output on and off: reporting forces must not move a point by one bit.
    let run = |forces: bool| {
        let mut w = world(8, 2);
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Xpbd).with_forces(forces))
            .unwrap();
        w.edit_stage(links, |d, _| d.set_solver(LinkSolver::Coloured))
            .unwrap();
        for (x, compliance) in [(0.0, 1e-4), (2.0, 0.0)] {
            let mut spec = ClothSpec::new(vec2(x, 0.0), 24, 16);
            spec.link = Link::rigid().with_compliance(compliance);
            spec.shear = true;
            scene::cloth(&mut w, links, &spec).unwrap();
        }
        for _ in 0..60 {
            w.step(1.0 / 60.0).unwrap();
        }
        let p = w.points().positions();
        p.flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect::<Vec<_>>()
    };
    assert_eq!(run(true), run(false));
}

#[test]
fn a_compliant_link_stretches_by_weight_times_compliance() {
    // Hooke's law through XPBD: compliance 1e-3 m/N under 2 kg: 19.62 N -> 19.62 mm.
    let mut w = world(8, 4);
    w.set_damping(Damping::from_rate(5.0).unwrap());
    let top = w.add_point(Point::new(vec2(0.0, 0.0)).pinned()).unwrap();
    let bob = w
        .add_point(Point::new(vec2(0.0, -1.0)).with_mass(2.0))
        .unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let k = w
        .edit_stage(links, |d, p| {
            d.add(p, top, bob, Link::rigid().with_compliance(1e-3))
        })
        .unwrap();
    for _ in 0..300 {
        w.step(1.0 / 60.0).unwrap();
    }
    let stretch = w.stage(links).unwrap().length(w.points(), k).unwrap() - 1.0;
    let expected = 2.0 * 9.81 * 1e-3;
    assert!(
        (stretch - expected).abs() < 0.01 * expected,
        "stretch {stretch} m, expected {expected}"
    );
}

fn blob_world(damping: Damping, link: Link) -> (World, StageHandle<AreaConstraints>, scene::Blob) {
    let mut w = World::new(WorldConfig {
        damping,
        ..Default::default()
    })
    .unwrap();
    let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
    l.add_ground(&mut w, 0.0, Material::default()).unwrap();
    let spec = BlobSpec {
        point_radius: 0.01,
        link,
        ..BlobSpec::new(vec2(0.0, 0.8), 0.3, 24)
    };
    let blob = scene::blob(&mut w, l.links, l.areas, &spec).unwrap();
    (w, l.areas, blob)
}

#[test]
fn a_blob_settles_on_the_ground_keeping_its_area() {
    let skin = BlobSpec::new(Vec2::zeros(), 1.0, 3).link;
    let (mut w, areas, blob) = blob_world(Damping::from_rate(3.0).unwrap(), skin);
    for _ in 0..360 {
        w.step(1.0 / 60.0).unwrap();
    }
    let a = w.stage(areas).unwrap();
    let ratio = a.area(w.points(), blob.area).unwrap() / a.target_area(blob.area).unwrap();
    assert!(
        (ratio - 1.0).abs() < 1e-3,
        "area off its target by {:.4} %",
        100.0 * (ratio - 1.0)
    );
    let lowest = blob
        .points
        .clone()
        .map(|i| w.points().position(i).unwrap().y)
        .fold(f32::MAX, f32::min);
    assert!(
        lowest > 0.01 - 1e-4,
        "a point sank into the ground: lowest centre at {lowest}"
    );
    assert!(
        lowest < 0.01 + 1e-3,
        "the blob is not resting on the ground: {lowest}"
    );
    let speed = blob
        .points
        .clone()
        .map(|i| w.points().velocity(i).unwrap().norm())
        .fold(0.0, f32::max);
    println!(
        "after 6 s: area {:.1e} off, fastest point {speed:.1e} m/s",
        (ratio - 1.0).abs()
    );
    assert!(speed < 1e-3, "still moving at {speed} m/s after 6 s");
}

#[test]
fn a_blob_inflates_to_a_new_target() {
    // Stretchy skin (compliant perimeter links), incompressible gas: the area wins.
    let skin = Link::rigid().with_compliance(1e-3);
    let (mut w, areas, blob) = blob_world(Damping::from_rate(3.0).unwrap(), skin);
    let target = 1.4 * w.stage(areas).unwrap().target_area(blob.area).unwrap();
    w.edit_stage(areas, |a, _| a.set_target_area(blob.area, target))
        .unwrap();
    for _ in 0..240 {
        w.step(1.0 / 60.0).unwrap();
    }
    let area = w.stage(areas).unwrap().area(w.points(), blob.area).unwrap();
    assert!(
        (area / target - 1.0).abs() < 1e-3,
        "area {area} vs target {target}"
    );
    let pressure = w.stage(areas).unwrap().pressure(blob.area).unwrap();
    assert!(
        pressure > 0.0,
        "an inflated blob pushes outward: {pressure} N/m"
    );
}

#[test]
fn a_frictionless_plane_keeps_the_tangent_velocity_and_drops_the_normal_one() {
    let mut w = world(8, 2);
    let mut ground = Planes::new();
    ground.add(Plane::ground(0.0).unwrap(), Material::default());
    w.add_stage(ground).unwrap();
    let i = w
        .add_point(Point::new(vec2(0.0, 0.5)).with_velocity(vec2(2.0, 0.0)))
        .unwrap();
    for _ in 0..60 {
        w.step(1.0 / 60.0).unwrap();
    }
    let v = w.points().velocity(i).unwrap();
    let p = w.points().position(i).unwrap();
    assert!((v.x - 2.0).abs() < 1e-5, "tangent velocity changed: {v:?}");
    assert!(
        v.y.abs() < 0.1 && p.y.abs() < 1e-3 && p.y >= -1e-6,
        "not resting on the plane: {p:?} {v:?}"
    );
}

fn arm_world(target: Vec2) -> (World, scene::Arm) {
    let mut w = world(8, 2);
    w.set_profiling(true); // the stats' worst stretch
    w.set_damping(Damping::from_rate(4.0).unwrap());
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let chains = w.add_stage(CcdChains::new()).unwrap();
    let spec = ArmSpec {
        target,
        ..ArmSpec::new(vec2(0.0, 0.0), 6, 0.25)
    };
    let arm = scene::arm(&mut w, links, chains, &spec).unwrap();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    (w, arm)
}

#[test]
fn ccd_brings_the_tip_to_a_reachable_target_under_gravity() {
    for target in [
        vec2(0.8, 0.6),
        vec2(-0.5, 1.0),
        vec2(0.3, -1.2),
        vec2(1.0, 0.0),
    ] {
        let (w, arm) = arm_world(target);
        let tip = w.points().position(arm.points.end - 1).unwrap();
        assert!(
            (tip - target).norm() < 5e-3,
            "target {target:?}: tip at {tip:?}"
        );
        let stretch = w.stats().stage("distance").unwrap().max_error.unwrap();
        assert!(
            stretch < 1e-3,
            "links stretched by {stretch} m reaching {target:?}"
        );
    }
}

#[test]
fn an_unreachable_target_straightens_the_arm_toward_it() {
    let target = vec2(2.0, 2.0);
    let (w, arm) = arm_world(target);
    let tip = w.points().position(arm.points.end - 1).unwrap();
    let expected = target.norm() - 1.5;
    assert!(
        ((tip - target).norm() - expected).abs() < 5e-3,
        "tip {tip:?}"
    );
    for i in arm.points.clone() {
        let p = w.points().position(i).unwrap();
        assert!(
            verlet::math::cross(target, p).abs() < 5e-3,
            "point {i} off the line: {p:?}"
        );
    }
}

#[test]
fn a_parameter_edited_in_place_steps_as_a_fresh_layout_would() {
    // Two identical coloured cloths; both get the same edits, but one is then laid out
    // afresh (switching the solver re-lays the set) while the other was edited in place.
    let build = || {
        let mut w = world(4, 2);
        let links = w
            .add_stage(DistanceConstraints::new(Projection::Xpbd))
            .unwrap();
        w.edit_stage(links, |d, _| d.set_solver(LinkSolver::Coloured))
            .unwrap();
        scene::cloth(&mut w, links, &ClothSpec::new(vec2(0.0, 0.0), 16, 16)).unwrap();
        w.step(1.0 / 60.0).unwrap();
        (w, links)
    };
    let (mut a, la) = build();
    let (mut b, lb) = build();
    for (w, l) in [(&mut a, la), (&mut b, lb)] {
        w.edit_stage(l, |d, _| {
            d.set_rest_length(160, 0.04)?;
            d.set_compliance(170, 1e-3)?;
            d.set_rest_length(171, 0.06)
        })
        .unwrap();
    }
    b.edit_stage(lb, |d, _| d.set_solver(LinkSolver::Coloured))
        .unwrap();
    for _ in 0..30 {
        a.step(1.0 / 60.0).unwrap();
        b.step(1.0 / 60.0).unwrap();
    }
    let bits = |w: &World| -> Vec<u32> {
        w.points()
            .positions()
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    // And the edits took: link 160, low in the cloth, was pulled toward its new length.
    let d = a.stage(la).unwrap();
    let l = d.length(a.points(), 160).unwrap();
    assert!(l < 0.047, "{l}");
}

/// A world whose only stage is a set of links on the direct solver runs a substep's
/// iterations in one call, and stops once every tree is measured to hold: the iterations
/// left would change nothing. So a rope stepped alone gets the bits of the same rope with
/// a plane far below it, which makes the world call the links once an iteration. Stiff
/// XPBD, a heavy end (more Newton steps), soft PBD (a step every iteration, never
/// settled) and four ropes side by side in lanes, at 1 to 4 iterations.
#[test]
fn links_alone_on_the_direct_solver_get_the_bits_of_links_solved_an_iteration_at_a_time() {
    let rope =
        |projection: Projection, link: Link, heavy: bool, ropes: usize, iterations, plane| {
            let mut w = world(8, iterations);
            let links = w.add_stage(DistanceConstraints::new(projection)).unwrap();
            for r in 0..ropes {
                let x = r as f32;
                let top = w.add_point(Point::new(vec2(x, 0.0)).pinned()).unwrap();
                for k in 1..24 {
                    let mass = if heavy && k == 23 { 100.0 } else { 0.1 };
                    let p = Point::new(vec2(x + 0.1 * k as f32, 0.0)).with_mass(mass);
                    let i = w.add_point(p).unwrap();
                    w.edit_stage(links, |d, p| d.add(p, i - 1, i, link))
                        .unwrap();
                }
                let _ = top;
            }
            if plane {
                let mut planes = Planes::new();
                planes.add(Plane::ground(-1000.0).unwrap(), Material::default());
                w.add_stage(planes).unwrap();
            }
            for _ in 0..90 {
                w.step(1.0 / 60.0).unwrap();
            }
            let p = w.points();
            (0..p.len())
                .flat_map(|i| {
                    let v = p.position(i).unwrap();
                    [v.x.to_bits(), v.y.to_bits()]
                })
                .collect::<Vec<u32>>()
        };
    let soft = Link::rigid().with_stiffness(0.5);
    let cases = [
        (Projection::Xpbd, Link::rigid(), false, 1),
        (Projection::Xpbd, Link::rigid(), true, 1),
        (Projection::Pbd, Link::rigid(), true, 1),
        (Projection::Pbd, soft, false, 1),
        (Projection::Xpbd, Link::rigid(), true, 4),
    ];
    for (projection, link, heavy, ropes) in cases {
        for iterations in 1..=4 {
            let alone = rope(projection, link, heavy, ropes, iterations, false);
            let beside = rope(projection, link, heavy, ropes, iterations, true);
            assert!(
                alone == beside,
                "{projection:?}, heavy {heavy}, {ropes} ropes, {iterations} iterations"
            );
        }
    }
}
