//! Builders for the bodies of the constraint catalogue: a rope that bends but does not
//! stretch, a balloon, a jelly block and a cloth that tears. Like the other builders, each
//! starts its body at rest with every constraint satisfied, and adds it whole or not at
//! all.

use std::f32::consts::TAU;
use std::ops::Range;

use verlet_constraints::{
    Balloons, Bend, DistanceConstraints, Gas, Limit, LimitLinks, Link, Match, Rods, ShapeMatching,
};
use verlet_core::{Point, Vec2};

use super::{
    Cloth, ClothSpec, RopeSpec, add_ring, bad, check_positive, check_vec, cloth_layout, gather,
    ring_points,
};
use crate::error::WorldError;
use crate::world::{StageHandle, World};

/// The indices of a built stiff rope.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StiffRope {
    /// Its points, first to last.
    pub points: Range<usize>,
    /// Its rod in the rod stage.
    pub rod: usize,
}

/// Builds a rope that bends but does not stretch: the points of `spec`, and one rod of
/// `rods` along them, with `spec.link` between neighbours and `bend` at every inner point
/// (rest angles measured, so a straight rope's are 0). The rope needs at least 2 segments.
///
/// ```
/// use verlet_world::{World, WorldConfig, scene::{self, RopeSpec}};
/// use verlet_constraints::{Bend, Projection, Rods};
/// use verlet_core::math::vec2;
///
/// let mut world = World::new(WorldConfig::default())?;
/// let rods = world.add_stage(Rods::new(Projection::Xpbd))?;
/// let spec = RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10);
/// let rope = scene::stiff_rope(&mut world, rods, &spec, Bend::rigid().with_compliance(0.05))?;
/// assert_eq!(world.stage(rods)?.joints(rope.rod), Some(9));
/// # Ok::<(), verlet_world::WorldError>(())
/// ```
pub fn stiff_rope(
    world: &mut World,
    rods: StageHandle<Rods>,
    spec: &RopeSpec,
    bend: Bend,
) -> Result<StiffRope, WorldError> {
    if spec.segments < 2 {
        return Err(bad("stiff rope segments", spec.segments));
    }
    let pts = spec.points(world)?;
    world.stage(rods)?;
    spec.link.validate()?;
    bend.validate()?;
    let mark = world.points().len();
    let points = world.add_points(&pts)?;
    let (chain, link) = (points.clone(), spec.link);
    match world.edit_stage(rods, |r, p| r.add(p, chain, link, bend)) {
        Ok(rod) => Ok(StiffRope { points, rod }),
        Err(e) => {
            world.truncate_points(mark);
            Err(e)
        }
    }
}

/// A round balloon: a ring of points held by a skin of links, filled with gas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalloonSpec {
    /// The centre, in m.
    pub centre: Vec2,
    /// The ring's radius, in m.
    pub radius: f32,
    /// Points on the ring (>= 3).
    pub points: usize,
    /// The mass of each point, in kg.
    pub point_mass: f32,
    /// The collision radius of each point, in m.
    pub point_radius: f32,
    /// The skin's links between neighbours (the rest length is their spacing).
    pub skin: Link,
    /// The gas temperature, in K.
    pub temperature: f32,
    /// The pressure outside, in N/m.
    pub ambient: f32,
    /// The amount of gas in mol; `None` fills the ring at the ambient pressure, so the
    /// balloon starts at rest with a slack skin. Raise it later with
    /// [`Balloons::set_amount`] to inflate the balloon.
    pub amount: Option<f32>,
}

impl BalloonSpec {
    /// A balloon of `points` points of 0.01 kg on a ring of `radius` m, in a skin of
    /// compliance 1e-3 m/N, filled at 293.15 K to the ambient pressure of 1,000 N/m.
    pub fn new(centre: Vec2, radius: f32, points: usize) -> Self {
        BalloonSpec {
            centre,
            radius,
            points,
            point_mass: 0.01,
            point_radius: 0.0,
            skin: Link::rigid().with_compliance(1e-3),
            temperature: 293.15,
            ambient: 1000.0,
            amount: None,
        }
    }
}

/// The indices of a built balloon.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Balloon {
    /// Its ring of points, counter-clockwise.
    pub points: Range<usize>,
    /// Its skin's links.
    pub links: Range<usize>,
    /// Its polygon in the balloon stage.
    pub balloon: usize,
}

/// Builds a balloon: a counter-clockwise ring of points, skin links in `links` and one
/// balloon in `balloons`. Add the balloon stage to the world before the link stage, so
/// that the skin has the last word in each iteration ([`verlet_constraints::gas`]).
pub fn balloon(
    world: &mut World,
    balloons: StageHandle<Balloons>,
    links: StageHandle<DistanceConstraints>,
    spec: &BalloonSpec,
) -> Result<Balloon, WorldError> {
    check_vec("balloon centre", spec.centre)?;
    check_positive("balloon radius", spec.radius)?;
    check_positive("balloon point mass", spec.point_mass)?;
    if spec.points < 3 {
        return Err(bad("balloon points", spec.points));
    }
    if !(spec.point_radius.is_finite() && spec.point_radius >= 0.0) {
        return Err(bad("balloon point radius", spec.point_radius));
    }
    world.stage(balloons)?;
    world.stage(links)?;
    spec.skin.validate()?;
    let n = spec.points;
    let ring_area = 0.5 * n as f32 * spec.radius * spec.radius * (TAU / n as f32).sin();
    let amount = spec
        .amount
        .unwrap_or_else(|| Gas::amount_for(ring_area, spec.temperature, spec.ambient));
    let gas = Gas::new(amount, spec.temperature).with_ambient(spec.ambient);
    gas.validate()?;
    let pts = ring_points(spec.centre, spec.radius, n)
        .map(|p| p.with_mass(spec.point_mass).with_radius(spec.point_radius));
    let pts = gather(world, Some(n), pts, "balloon points")?;
    let (points, links, balloon) = add_ring(world, links, &pts, spec.skin, |w, ring| {
        w.edit_stage(balloons, |b, p| b.add(p, ring, gas))
    })?;
    Ok(Balloon {
        points,
        links,
        balloon,
    })
}

/// A rectangular block of jelly: a lattice of points that keeps its shape by shape
/// matching, as one shape or in overlapping clusters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JellySpec {
    /// The bottom-left point, in m.
    pub origin: Vec2,
    /// Points per row (>= 2).
    pub columns: usize,
    /// Rows of points (>= 2).
    pub rows: usize,
    /// The distance between neighbours, in m.
    pub spacing: f32,
    /// The mass of each point, in kg.
    pub point_mass: f32,
    /// The collision radius of each point, in m.
    pub point_radius: f32,
    /// How each shape springs back.
    pub shape: Match,
    /// `None`: one shape over the whole block, which keeps it rigid but for the spring.
    /// `Some(c)`: clusters of `c` x `c` cells, each sharing its edge points with the next,
    /// so the block bends while each cluster keeps its shape.
    pub cluster: Option<usize>,
}

impl JellySpec {
    /// A block of `columns` x `rows` points 0.05 m apart, 0.02 kg each, radius 0, one
    /// shape springing back at 5 Hz.
    pub fn new(origin: Vec2, columns: usize, rows: usize) -> Self {
        JellySpec {
            origin,
            columns,
            rows,
            spacing: 0.05,
            point_mass: 0.02,
            point_radius: 0.0,
            shape: Match::with_frequency(5.0),
            cluster: None,
        }
    }
}

/// The indices of a built jelly block: point `(row, column)`, row 0 at the bottom, is
/// `points.start + row * columns + column`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Jelly {
    /// Its points, row by row from the bottom.
    pub points: Range<usize>,
    /// Its shapes in the shape-matching stage.
    pub shapes: Range<usize>,
}

/// Builds a jelly block: its points, and its shape or clusters in `shapes`.
pub fn jelly(
    world: &mut World,
    shapes: StageHandle<ShapeMatching>,
    spec: &JellySpec,
) -> Result<Jelly, WorldError> {
    check_vec("jelly origin", spec.origin)?;
    if spec.columns < 2 {
        return Err(bad("jelly columns", spec.columns));
    }
    if spec.rows < 2 {
        return Err(bad("jelly rows", spec.rows));
    }
    check_positive("jelly spacing", spec.spacing)?;
    check_positive("jelly point mass", spec.point_mass)?;
    if !(spec.point_radius.is_finite() && spec.point_radius >= 0.0) {
        return Err(bad("jelly point radius", spec.point_radius));
    }
    if spec.cluster == Some(0) {
        return Err(bad("jelly cluster", 0));
    }
    world.stage(shapes)?;
    spec.shape.validate()?;
    let (w, h) = (spec.columns, spec.rows);
    let count = w.checked_mul(h);
    let pts = (0..count.unwrap_or(0)).map(|k| {
        let local = Vec2::new((k % w) as f32, (k / w) as f32) * spec.spacing;
        Point::new(spec.origin + local)
            .with_mass(spec.point_mass)
            .with_radius(spec.point_radius)
    });
    let pts = gather(world, count, pts, "jelly points")?;
    let mark = world.points().len();
    let points = world.add_points(&pts)?;
    // Cluster corners every `c` cells; the last of a row or column is cut at the edge.
    let c = spec.cluster.unwrap_or(w.max(h));
    let starts = |n: usize| (0..n - 1).step_by(c);
    let first = points.start;
    let shape = spec.shape;
    let built = world.edit_stage(shapes, |m, p| {
        let before = m.len();
        for r0 in starts(h) {
            for c0 in starts(w) {
                let (r1, c1) = ((r0 + c).min(h - 1), (c0 + c).min(w - 1));
                let members = (r0..=r1).flat_map(|r| (c0..=c1).map(move |col| first + r * w + col));
                if let Err(e) = m.add(p, members, shape) {
                    m.truncate(before);
                    return Err(e);
                }
            }
        }
        Ok(before..m.len())
    });
    match built {
        Ok(shapes) => Ok(Jelly { points, shapes }),
        Err(e) => {
            world.truncate_points(mark);
            Err(e)
        }
    }
}

/// Builds a cloth as [`cloth`](super::cloth) does, but of limit links that tear: each
/// link of `spec` held at its rest length by [`Limit::exact`] (with the compliance and
/// stiffness of `spec.link`) in `limits`, breaking once it holds more than `break_force`
/// N.
pub fn tearable_cloth(
    world: &mut World,
    limits: StageHandle<LimitLinks>,
    spec: &ClothSpec,
    break_force: f32,
) -> Result<Cloth, WorldError> {
    world.stage(limits)?;
    spec.link.validate()?;
    let limit = |length: f32| {
        Limit::exact(length)
            .with_compliance(spec.link.compliance)
            .with_stiffness(spec.link.stiffness)
            .breaking_at(break_force)
    };
    limit(spec.spacing).validate()?;
    let (pts, pairs) = cloth_layout(world, spec)?;
    let mark = world.points().len();
    let points = world.add_points(&pts)?;
    let triples = pairs.iter().map(|&(a, b)| {
        let length = (pts[b].position - pts[a].position).norm();
        (points.start + a, points.start + b, limit(length))
    });
    match world.edit_stage(limits, |l, p| l.add_all(p, triples)) {
        Ok(links) => Ok(Cloth {
            points,
            links,
            columns: spec.columns,
        }),
        Err(e) => {
            world.truncate_points(mark);
            Err(e)
        }
    }
}
