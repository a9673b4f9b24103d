//! Builders for the canonical bodies: ropes, cloth, blobs and arms.
//!
//! The tests, benches, examples and command-line tools all build their scenes from these, so
//! a number in a bench and an assertion in a test speak of the same body. Every builder
//! starts its body at rest with every constraint satisfied (links at their rest lengths,
//! areas at their targets): a position-based solver turns a violated constraint at t = 0
//! into a velocity of correction / h, and the scene would explode for reasons that have
//! nothing to do with the solver.
//!
//! Each builder validates its description first and adds the body whole or not at all.

#[cfg(feature = "constraints")]
use std::f32::consts::TAU;
use std::ops::Range;

#[cfg(feature = "constraints")]
use verlet_constraints::{Area, AreaConstraints, DistanceConstraints, Link, Tethers};
use verlet_core::{Point, Vec2, math::is_finite};
#[cfg(all(feature = "constraints", feature = "ik"))]
use verlet_ik::IkChains;

use crate::error::WorldError;
#[cfg(feature = "constraints")]
use crate::world::StageHandle;
use crate::world::World;

fn bad(what: &'static str, value: impl std::fmt::Debug) -> WorldError {
    WorldError::InvalidScene {
        what,
        value: format!("{value:?}"),
    }
}

fn check_vec(what: &'static str, v: Vec2) -> Result<(), WorldError> {
    if is_finite(v) {
        Ok(())
    } else {
        Err(bad(what, v))
    }
}

fn check_positive(what: &'static str, v: f32) -> Result<(), WorldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(what, v))
    }
}

/// An empty vector with room for `count` items (`None`: a count too large to compute),
/// refused with an out-of-memory error where the allocator cannot give it.
fn reserved<T>(count: Option<usize>, what: &'static str) -> Result<Vec<T>, WorldError> {
    let count = count.unwrap_or(usize::MAX);
    let mut v = Vec::new();
    v.try_reserve_exact(count)
        .map_err(|_| verlet_core::CoreError::OutOfMemory { what, count })?;
    Ok(v)
}

/// The `count` points of `points` in a vector, refused before anything is allocated when
/// they would not fit in the world ([`World::check_room`]) or in memory: a builder asked
/// for too much fails without having allocated for it.
fn gather(
    world: &World,
    count: Option<usize>,
    points: impl Iterator<Item = Point>,
    what: &'static str,
) -> Result<Vec<Point>, WorldError> {
    world.check_room(count.unwrap_or(usize::MAX))?;
    let mut v = reserved(count, what)?;
    v.extend(points);
    Ok(v)
}

/// A straight rope of `segments` links from `start` to `end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RopeSpec {
    /// The first point, in m.
    pub start: Vec2,
    /// The last point, in m.
    pub end: Vec2,
    /// The number of links (>= 1); the rope has `segments + 1` points.
    pub segments: usize,
    /// The mass of each point, in kg.
    pub point_mass: f32,
    /// The radius of each point, in m.
    pub radius: f32,
    /// Whether the first point is pinned.
    pub pin_start: bool,
    /// Whether the last point is pinned.
    pub pin_end: bool,
    /// The mass of the last point in kg, if it differs from the others: a weight on the
    /// end of the rope.
    pub end_mass: Option<f32>,
    /// The link parameters (the rest length is the spacing).
    #[cfg(feature = "constraints")]
    pub link: Link,
}

impl RopeSpec {
    /// A rope of 0.1 kg points from `start` to `end`, pinned at `start`, rigid links.
    pub fn new(start: Vec2, end: Vec2, segments: usize) -> Self {
        RopeSpec {
            start,
            end,
            segments,
            point_mass: 0.1,
            radius: 0.0,
            pin_start: true,
            pin_end: false,
            end_mass: None,
            #[cfg(feature = "constraints")]
            link: Link::rigid(),
        }
    }

    fn points(&self, world: &World) -> Result<Vec<Point>, WorldError> {
        check_vec("rope start", self.start)?;
        check_vec("rope end", self.end)?;
        if self.segments == 0 {
            return Err(bad("rope segments", self.segments));
        }
        check_positive("rope point mass", self.point_mass)?;
        if let Some(m) = self.end_mass {
            check_positive("rope end mass", m)?;
        }
        let n = self.segments;
        let count = n.checked_add(1);
        let points = (0..=n).map(|k| {
            let p = self.start + (self.end - self.start) * (k as f32 / n as f32);
            let mass = if k == n {
                self.end_mass.unwrap_or(self.point_mass)
            } else {
                self.point_mass
            };
            let pt = Point::new(p).with_mass(mass).with_radius(self.radius);
            if (k == 0 && self.pin_start) || (k == n && self.pin_end) {
                pt.pinned()
            } else {
                pt
            }
        });
        gather(world, count, points, "rope points")
    }
}

/// The indices of a built rope.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rope {
    /// Its points, first to last.
    pub points: Range<usize>,
    /// Its distance constraints, first to last.
    pub links: Range<usize>,
}

/// Adds the points of `spec` only, with no constraints: a free string of points.
pub fn rope_points(world: &mut World, spec: &RopeSpec) -> Result<Range<usize>, WorldError> {
    let pts = spec.points(world)?;
    world.add_points(&pts)
}

/// Builds a rope: its points, and links between neighbours added to `links` from the
/// first point to the last.
#[cfg(feature = "constraints")]
pub fn rope(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    spec: &RopeSpec,
) -> Result<Rope, WorldError> {
    let pts = spec.points(world)?;
    world.stage(links)?;
    spec.link.validate()?;
    let mark = world.points().len();
    let points = world.add_points(&pts)?;
    let pairs = points
        .clone()
        .zip(points.clone().skip(1))
        .map(|(a, b)| (a, b, spec.link));
    match world.edit_stage(links, |d, p| d.add_all(p, pairs)) {
        Ok(links) => Ok(Rope { points, links }),
        Err(e) => {
            world.truncate_points(mark);
            Err(e)
        }
    }
}

/// A rectangular cloth hung from its whole top row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClothSpec {
    /// The top-left point, in m.
    pub top_left: Vec2,
    /// Points per row (>= 2).
    pub columns: usize,
    /// Rows of points (>= 2).
    pub rows: usize,
    /// The distance between neighbours, in m.
    pub spacing: f32,
    /// The mass of each point, in kg.
    pub point_mass: f32,
    /// Whether to add the two diagonals of each cell (shear links).
    pub shear: bool,
    /// The link parameters (rest lengths are the spacings).
    #[cfg(feature = "constraints")]
    pub link: Link,
}

impl ClothSpec {
    /// A cloth of `columns` x `rows` points, 0.05 m apart, 0.01 kg each, without shear
    /// links, its top row pinned.
    pub fn new(top_left: Vec2, columns: usize, rows: usize) -> Self {
        ClothSpec {
            top_left,
            columns,
            rows,
            spacing: 0.05,
            point_mass: 0.01,
            shear: false,
            #[cfg(feature = "constraints")]
            link: Link::rigid(),
        }
    }
}

/// The indices of a built cloth. Use [`Cloth::point`] to find a point: within each row the
/// points are stored even columns first, then odd ones (see [`cloth`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cloth {
    /// Its points, row by row from the top.
    pub points: Range<usize>,
    /// Its distance constraints.
    pub links: Range<usize>,
    /// Points per row.
    pub columns: usize,
}

impl Cloth {
    /// The index of the point at `row` (from the top) and `column` (from the left).
    pub fn point(&self, row: usize, column: usize) -> usize {
        self.points.start + row * self.columns + cloth_slot(self.columns, column)
    }

    /// Rows of points.
    pub fn rows(&self) -> usize {
        self.points.len() / self.columns
    }
}

/// Where column `c` of a row of `w` points is stored within the row: even columns first,
/// then odd ones.
fn cloth_slot(w: usize, c: usize) -> usize {
    if c.is_multiple_of(2) {
        c / 2
    } else {
        w.div_ceil(2) + c / 2
    }
}

/// Builds a cloth hung from its whole top row (a pinned straight row of inextensible links
/// carrying a load would need unbounded tension; pinning every top point avoids that).
/// Links are added in three passes, each row by row from the top: every vertical link,
/// then every horizontal one, then (with shear) the diagonals.
///
/// Within a row the points are stored even columns first, then odd columns. The links of
/// each colour of the coloured solver ([`verlet_constraints::Solver::Coloured`]) then join
/// consecutive points to consecutive points — (0, 1), (2, 3), ... become slots (k, k + w/2)
/// — and the whole cloth is solved by the vector path. The verticals go first so that the
/// greedy colouring gives every one of them the colour of its row: added row by row after
/// the horizontals, the links down from a row's two end points took other colours than
/// the rest of the row, and were projected one by one.
#[cfg(feature = "constraints")]
pub fn cloth(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    spec: &ClothSpec,
) -> Result<Cloth, WorldError> {
    world.stage(links)?;
    spec.link.validate()?;
    let (pts, pairs) = cloth_layout(world, spec)?;
    let (points, links) = add_linked(world, links, &pts, &pairs, spec.link)?;
    Ok(Cloth {
        points,
        links,
        columns: spec.columns,
    })
}

/// A body's points, and the pairs of them its links join (indices from its first point).
#[cfg(feature = "constraints")]
type Layout = (Vec<Point>, Vec<(usize, usize)>);

/// The points of a cloth and the pairs of them its links join, in the order [`cloth`]
/// adds them.
#[cfg(feature = "constraints")]
fn cloth_layout(world: &World, spec: &ClothSpec) -> Result<Layout, WorldError> {
    check_vec("cloth top-left", spec.top_left)?;
    if spec.columns < 2 {
        return Err(bad("cloth columns", spec.columns));
    }
    if spec.rows < 2 {
        return Err(bad("cloth rows", spec.rows));
    }
    check_positive("cloth spacing", spec.spacing)?;
    check_positive("cloth point mass", spec.point_mass)?;
    let (w, h) = (spec.columns, spec.rows);
    let count = w.checked_mul(h);
    world.check_room(count.unwrap_or(usize::MAX))?;
    // Storage order within a row: even columns, then odd ones.
    let columns: Vec<usize> = (0..w).step_by(2).chain((1..w).step_by(2)).collect();
    let pts = (0..h)
        .flat_map(|r| columns.iter().map(move |&c| (r, c)))
        .map(|(r, c)| {
            let p = spec.top_left + Vec2::new(c as f32, -(r as f32)) * spec.spacing;
            let pt = Point::new(p).with_mass(spec.point_mass);
            if r == 0 { pt.pinned() } else { pt }
        });
    let pts = gather(world, count, pts, "cloth points")?;
    // Verticals and horizontals, and two diagonals a cell with shear.
    let cells = (w - 1) * (h - 1);
    let link_count = (h - 1) * w + h * (w - 1) + if spec.shear { 2 * cells } else { 0 };
    let mut pairs = reserved(Some(link_count), "cloth links")?;
    let at = |r: usize, c: usize| r * w + cloth_slot(w, c);
    for r in 0..h - 1 {
        for c in 0..w {
            pairs.push((at(r, c), at(r + 1, c)));
        }
    }
    for r in 0..h {
        for c in 0..w - 1 {
            pairs.push((at(r, c), at(r, c + 1)));
        }
    }
    if spec.shear {
        for r in 0..h - 1 {
            for c in 0..w - 1 {
                pairs.push((at(r, c), at(r + 1, c + 1)));
                pairs.push((at(r, c + 1), at(r + 1, c)));
            }
        }
    }
    Ok((pts, pairs))
}

/// Adds a stage of tethers (long-range attachments, [`verlet_constraints::tether`]) for the
/// links of `links`: every point they connect to a pinned point may get no farther from
/// its nearest pin than its rest path length along the links. Build it after the body
/// hangs from its pins; it runs after `links` in each iteration when added after them.
///
/// ```
/// use verlet_world::{World, WorldConfig, scene::{self, ClothSpec}};
/// use verlet_constraints::{DistanceConstraints, Projection};
/// use verlet_core::math::vec2;
///
/// let mut world = World::new(WorldConfig::default())?;
/// let links = world.add_stage(DistanceConstraints::new(Projection::Xpbd))?;
/// let cloth = scene::cloth(&mut world, links, &ClothSpec::new(vec2(0.0, 0.0), 8, 8))?;
/// let tethers = scene::tethers(&mut world, links)?;
/// // Every point below the pinned top row has a tether.
/// assert_eq!(world.stage(tethers)?.len(), cloth.points.len() - 8);
/// # Ok::<(), verlet_world::WorldError>(())
/// ```
#[cfg(feature = "constraints")]
pub fn tethers(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
) -> Result<StageHandle<Tethers>, WorldError> {
    let mut t = Tethers::new();
    t.add_from_links(world.points(), world.stage(links)?)?;
    world.add_stage(t)
}

/// A round pressure body: a ring of points held by links and an area constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobSpec {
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
    /// Initial velocity of every point, in m/s.
    pub velocity: Vec2,
    /// The perimeter links.
    #[cfg(feature = "constraints")]
    pub link: Link,
    /// The area constraint (the target defaults to the ring's area).
    #[cfg(feature = "constraints")]
    pub area: Area,
}

impl BlobSpec {
    /// A blob of `points` points of 0.05 kg on a ring of `radius` m: an incompressible area
    /// inside a slightly stretchy skin (perimeter links of compliance 1e-4 m/N).
    ///
    /// The skin is compliant on purpose: an inextensible ring around an incompressible area
    /// over-constrains the shape (a polygon of fixed sides is round exactly at its area),
    /// so once gravity squashes it the constraints fight each other every substep and the
    /// resting blob never stops trembling.
    pub fn new(centre: Vec2, radius: f32, points: usize) -> Self {
        BlobSpec {
            centre,
            radius,
            points,
            point_mass: 0.05,
            point_radius: 0.0,
            velocity: Vec2::zeros(),
            #[cfg(feature = "constraints")]
            link: Link::rigid().with_compliance(1e-4),
            #[cfg(feature = "constraints")]
            area: Area::incompressible(),
        }
    }
}

/// The indices of a built blob.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Blob {
    /// Its ring of points, counter-clockwise.
    pub points: Range<usize>,
    /// Its perimeter links.
    pub links: Range<usize>,
    /// Its polygon in the area stage.
    pub area: usize,
}

/// Builds a blob: a counter-clockwise ring of points, perimeter links in `links` and one
/// polygon in `areas`.
#[cfg(feature = "constraints")]
pub fn blob(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    areas: StageHandle<AreaConstraints>,
    spec: &BlobSpec,
) -> Result<Blob, WorldError> {
    check_vec("blob centre", spec.centre)?;
    check_vec("blob velocity", spec.velocity)?;
    check_positive("blob radius", spec.radius)?;
    if spec.points < 3 {
        return Err(bad("blob points", spec.points));
    }
    // Check every parameter before anything is added, so nothing is refused halfway.
    world.stage(links)?;
    world.stage(areas)?;
    spec.link.validate()?;
    spec.area.validate()?;
    let pts = ring_points(spec.centre, spec.radius, spec.points).map(|p| {
        p.with_mass(spec.point_mass)
            .with_radius(spec.point_radius)
            .with_velocity(spec.velocity)
    });
    let pts = gather(world, Some(spec.points), pts, "blob points")?;
    let area = spec.area;
    let (points, links, area) = add_ring(world, links, &pts, spec.link, |w, ring| {
        w.edit_stage(areas, |a, p| a.add(p, ring, area))
    })?;
    Ok(Blob {
        points,
        links,
        area,
    })
}

/// `n` points counter-clockwise on a circle of `radius` m about `centre`, the first on
/// the +x side.
#[cfg(feature = "constraints")]
fn ring_points(centre: Vec2, radius: f32, n: usize) -> impl Iterator<Item = Point> {
    (0..n).map(move |k| {
        let a = TAU * k as f32 / n as f32;
        Point::new(centre + Vec2::new(a.cos(), a.sin()) * radius)
    })
}

/// Adds the ring `points`, links between its neighbours in `links`, and then what `inside`
/// adds for the ring (its polygon in a stage of its own) — all of it or, on an error,
/// none. Returns the ring, its links and what `inside` returned.
#[cfg(feature = "constraints")]
fn add_ring<R>(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    points: &[Point],
    link: Link,
    inside: impl FnOnce(&mut World, Range<usize>) -> Result<R, WorldError>,
) -> Result<(Range<usize>, Range<usize>, R), WorldError> {
    let n = points.len();
    let mark = world.points().len();
    let ring = world.add_points(points)?;
    let pairs = (0..n).map(|k| (ring.start + k, ring.start + (k + 1) % n, link));
    let perimeter = match world.edit_stage(links, |d, p| d.add_all(p, pairs)) {
        Ok(l) => l,
        Err(e) => {
            world.truncate_points(mark);
            return Err(e);
        }
    };
    match inside(world, ring.clone()) {
        Ok(r) => Ok((ring, perimeter, r)),
        Err(e) => {
            let undo = perimeter.start;
            world.edit_stage(links, |d, _| {
                d.truncate(undo);
                Ok::<_, WorldError>(())
            })?;
            world.truncate_points(mark);
            Err(e)
        }
    }
}

/// A straight arm of points reaching for a target by CCD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSpec {
    /// The root, in m.
    pub root: Vec2,
    /// The direction the arm starts pointing in (any non-zero length).
    pub direction: Vec2,
    /// Segments (>= 1); the arm has `segments + 1` points.
    pub segments: usize,
    /// The length of each segment, in m.
    pub segment_length: f32,
    /// The mass of each point, in kg.
    pub point_mass: f32,
    /// Whether the root is pinned (a fixed shoulder) or free (a body's moving shoulder).
    pub pin_root: bool,
    /// The initial target, in m.
    pub target: Vec2,
}

impl ArmSpec {
    /// A pinned arm of `segments` segments of `segment_length` m pointing along +x, 0.1 kg
    /// per point, its target at its own tip.
    pub fn new(root: Vec2, segments: usize, segment_length: f32) -> Self {
        ArmSpec {
            root,
            direction: Vec2::x(),
            segments,
            segment_length,
            point_mass: 0.1,
            pin_root: true,
            target: root + Vec2::x() * (segments as f32 * segment_length),
        }
    }
}

/// The indices of a built arm.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Arm {
    /// Its points, root first.
    pub points: Range<usize>,
    /// Its links, root first.
    pub links: Range<usize>,
    /// Its chain in the CCD stage.
    pub chain: usize,
}

/// Builds an arm: a rope of rigid links in `links` and a CCD chain over the same points in
/// `chains`.
#[cfg(all(feature = "constraints", feature = "ik"))]
pub fn arm(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    chains: StageHandle<IkChains>,
    spec: &ArmSpec,
) -> Result<Arm, WorldError> {
    check_vec("arm root", spec.root)?;
    check_vec("arm target", spec.target)?;
    check_positive("arm segment length", spec.segment_length)?;
    let dir = verlet_core::math::try_normalize(spec.direction)
        .ok_or_else(|| bad("arm direction", spec.direction))?;
    world.stage(chains)?;
    let rope_spec = RopeSpec {
        start: spec.root,
        end: spec.root + dir * (spec.segment_length * spec.segments as f32),
        segments: spec.segments,
        point_mass: spec.point_mass,
        radius: 0.0,
        pin_start: spec.pin_root,
        pin_end: false,
        end_mass: None,
        link: Link::rigid(),
    };
    let mark = world.points().len();
    let body = rope(world, links, &rope_spec)?;
    let (range, target) = (body.points.clone(), spec.target);
    match world.edit_stage(chains, |c, p| c.add(p, range, target)) {
        Ok(chain) => Ok(Arm {
            points: body.points,
            links: body.links,
            chain,
        }),
        Err(e) => {
            let undo = body.links.start;
            world.edit_stage(links, |d, _| {
                d.truncate(undo);
                Ok::<_, WorldError>(())
            })?;
            world.truncate_points(mark);
            Err(e)
        }
    }
}

/// One stage of each built-in layer, added to a world in one call: what most scenes start
/// from. Bodies built by the functions of this module go into these stages.
#[cfg(all(feature = "constraints", feature = "collide", feature = "ik"))]
#[derive(Debug, Clone, Copy)]
pub struct Layers {
    /// Distance constraints (links of ropes, cloth, blob skins, arms).
    pub links: StageHandle<DistanceConstraints>,
    /// Area constraints (blobs).
    pub areas: StageHandle<AreaConstraints>,
    /// CCD chains (arms).
    pub chains: StageHandle<IkChains>,
    /// Planes (the ground, walls).
    pub planes: StageHandle<verlet_collide::Planes>,
    /// Contacts between bodies (blobs in a pile, a rope on itself). Empty, it does no
    /// work: a scene whose bodies do not touch pays nothing for it.
    pub bodies: StageHandle<verlet_collide::Bodies>,
}

#[cfg(all(feature = "constraints", feature = "collide", feature = "ik"))]
impl Layers {
    /// Adds an empty stage of each layer to `world`, the constraint stages using
    /// `projection`.
    pub fn add(
        world: &mut World,
        projection: verlet_constraints::Projection,
    ) -> Result<Self, WorldError> {
        Ok(Layers {
            links: world.add_stage(DistanceConstraints::new(projection))?,
            areas: world.add_stage(AreaConstraints::new(projection))?,
            chains: world.add_stage(IkChains::new())?,
            planes: world.add_stage(verlet_collide::Planes::new())?,
            bodies: world.add_stage(verlet_collide::Bodies::new())?,
        })
    }

    /// Builds a blob ([`blob`]) into these layers' links and areas and makes its ring a
    /// closed body of [`Layers::bodies`] with `material`, so it collides with the other
    /// bodies: one of a pile of jelly.
    pub fn add_blob_body(
        &self,
        world: &mut World,
        spec: &BlobSpec,
        material: verlet_collide::Material,
    ) -> Result<Blob, WorldError> {
        let built = blob(world, self.links, self.areas, spec)?;
        // A ring the builder just made is counter-clockwise and in no body: the stage
        // takes it.
        self.add_body(
            world,
            verlet_collide::Outline::Closed,
            built.points.clone(),
            material,
        )?;
        Ok(built)
    }

    /// Makes the points `points` (in outline order) a body that collides with the other
    /// bodies, with `material`; returns its index in [`Layers::bodies`]. A blob is
    /// `Outline::Closed` over `blob.points`, a rope `Outline::Open` over `rope.points`.
    pub fn add_body(
        &self,
        world: &mut World,
        outline: verlet_collide::Outline,
        points: Range<usize>,
        material: verlet_collide::Material,
    ) -> Result<usize, WorldError> {
        world.edit_stage(self.bodies, |b, p| b.add(p, outline, points, material))
    }

    /// Adds the ground `y = height` with `material`; returns the plane's index.
    pub fn add_ground(
        &self,
        world: &mut World,
        height: f32,
        material: verlet_collide::Material,
    ) -> Result<usize, WorldError> {
        let plane = verlet_collide::Plane::ground(height)?;
        world.edit_stage(self.planes, |p, _| {
            Ok::<_, WorldError>(p.add(plane, material))
        })
    }
}

/// A rectangular block of points: a lattice held by links along every edge and both
/// diagonals of every cell, so it keeps its shape like a soft crate. Free, at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockSpec {
    /// The bottom-left point, in m: the corner the block is turned about.
    pub origin: Vec2,
    /// Points per row (>= 2).
    pub columns: usize,
    /// Rows of points (>= 2).
    pub rows: usize,
    /// The distance between neighbours, in m.
    pub spacing: f32,
    /// How far the block is turned about `origin`, in rad, counter-clockwise: the angle of
    /// an incline it is to sit on.
    pub angle: f32,
    /// The mass of each point, in kg.
    pub point_mass: f32,
    /// The collision radius of each point, in m.
    pub point_radius: f32,
    /// The link parameters (rest lengths are the spacings and diagonals).
    #[cfg(feature = "constraints")]
    pub link: Link,
}

impl BlockSpec {
    /// A level block of `columns` x `rows` points, 0.1 m apart, 0.1 kg each, radius 0,
    /// rigid links, its bottom-left point at `origin`.
    pub fn new(origin: Vec2, columns: usize, rows: usize) -> Self {
        BlockSpec {
            origin,
            columns,
            rows,
            spacing: 0.1,
            angle: 0.0,
            point_mass: 0.1,
            point_radius: 0.0,
            #[cfg(feature = "constraints")]
            link: Link::rigid(),
        }
    }
}

/// The indices of a built block: point `(row, column)`, row 0 at the bottom, is
/// `points.start + row * columns + column`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// Its points, row by row from the bottom.
    pub points: Range<usize>,
    /// Its distance constraints.
    pub links: Range<usize>,
}

/// Builds a block: its points, and links in `links` added point by point from the
/// bottom-left: to the right neighbour, to the one above, then the two diagonals of the
/// cell they span.
#[cfg(feature = "constraints")]
pub fn block(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    spec: &BlockSpec,
) -> Result<Block, WorldError> {
    check_vec("block origin", spec.origin)?;
    if spec.columns < 2 {
        return Err(bad("block columns", spec.columns));
    }
    if spec.rows < 2 {
        return Err(bad("block rows", spec.rows));
    }
    check_positive("block spacing", spec.spacing)?;
    check_positive("block point mass", spec.point_mass)?;
    if !(spec.point_radius.is_finite() && spec.point_radius >= 0.0) {
        return Err(bad("block point radius", spec.point_radius));
    }
    if !spec.angle.is_finite() {
        return Err(bad("block angle", spec.angle));
    }
    world.stage(links)?;
    spec.link.validate()?;
    let (w, h) = (spec.columns, spec.rows);
    let (sin, cos) = spec.angle.sin_cos();
    let count = w.checked_mul(h);
    let pts = (0..count.unwrap_or(0)).map(|k| {
        let local = Vec2::new((k % w) as f32, (k / w) as f32) * spec.spacing;
        Point::new(spec.origin + verlet_core::math::rotate(local, cos, sin))
            .with_mass(spec.point_mass)
            .with_radius(spec.point_radius)
    });
    let pts = gather(world, count, pts, "block points")?;
    // Right and up from every point but the last column and row, two diagonals a cell.
    let link_count = (h - 1) * w + h * (w - 1) + 2 * (w - 1) * (h - 1);
    let mut pairs = reserved(Some(link_count), "block links")?;
    for r in 0..h {
        for c in 0..w {
            let at = |r: usize, c: usize| r * w + c;
            let (right, up) = (c + 1 < w, r + 1 < h);
            if right {
                pairs.push((at(r, c), at(r, c + 1)));
            }
            if up {
                pairs.push((at(r, c), at(r + 1, c)));
            }
            if right && up {
                pairs.push((at(r, c), at(r + 1, c + 1)));
                pairs.push((at(r, c + 1), at(r + 1, c)));
            }
        }
    }
    let (points, links) = add_linked(world, links, &pts, &pairs, spec.link)?;
    Ok(Block { points, links })
}

/// Adds `points` and links between them — `pairs` index into `points` — all of them or,
/// on an error, none. Returns the points and the links.
#[cfg(feature = "constraints")]
fn add_linked(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    points: &[Point],
    pairs: &[(usize, usize)],
    link: Link,
) -> Result<(Range<usize>, Range<usize>), WorldError> {
    let mark = world.points().len();
    let added = world.add_points(points)?;
    let triples = pairs
        .iter()
        .map(|&(a, b)| (added.start + a, added.start + b, link));
    match world.edit_stage(links, |d, p| d.add_all(p, triples)) {
        Ok(links) => Ok((added, links)),
        Err(e) => {
            world.truncate_points(mark);
            Err(e)
        }
    }
}

/// A row of `count` arms built from `spec`, the `k`-th with its root and target moved
/// `k * spacing` m along +x: a bed of tentacles, the scene of many chains in one world.
/// Returns the arms in order. `count` and `spacing` (m, finite) are checked before anything
/// is added.
#[cfg(all(feature = "constraints", feature = "ik"))]
pub fn tentacles(
    world: &mut World,
    links: StageHandle<DistanceConstraints>,
    chains: StageHandle<IkChains>,
    spec: &ArmSpec,
    count: usize,
    spacing: f32,
) -> Result<Vec<Arm>, WorldError> {
    if count == 0 {
        return Err(bad("tentacle count", count));
    }
    // Every arm's points, checked before the first arm is built.
    let points = spec
        .segments
        .checked_add(1)
        .and_then(|n| n.checked_mul(count));
    world.check_room(points.unwrap_or(usize::MAX))?;
    let last = Vec2::x() * (spacing * (count - 1) as f32);
    check_vec("tentacle row end", spec.root + last)?;
    check_vec("tentacle row target", spec.target + last)?;
    (0..count)
        .map(|k| {
            let shift = Vec2::x() * (spacing * k as f32);
            let spec = ArmSpec {
                root: spec.root + shift,
                target: spec.target + shift,
                ..*spec
            };
            arm(world, links, chains, &spec)
        })
        .collect()
}

#[cfg(feature = "constraints")]
mod catalogue;
#[cfg(feature = "constraints")]
pub use catalogue::*;
