//! Collision of points against parry2d shapes: static level geometry and kinematic
//! colliders that move by a velocity.
//!
//! # What a collider is
//!
//! Any parry2d [`SharedShape`] at an [`Isometry2`]: ball, cuboid, capsule, segment,
//! triangle, convex polygon, polyline, heightfield, compound, and the rounded variants. A
//! point of radius `r` is pushed out along parry's point projection until its centre is `r`
//! from the surface. Shapes with an interior (everything but segments, polylines and
//! heightfields) push a point inside them out through the nearest boundary. Segments,
//! polylines and heightfields are curves in 2D, with no inside: a point is kept on the side
//! it came from. A compound is split into its parts when it is added, so each part gets its
//! own leaf in the broadphase and a point inside two overlapping parts is pushed out of
//! both; contacts still name the compound. A heightfield is turned into the polyline of its
//! cells when it is added: parry 0.25's 2D heightfield projects a point by visiting every
//! cell, and its ray cast misses a ray through the vertex between two cells (a vertical ray
//! onto a valley vertex returns no hit) and reports downward normals for hits from above,
//! where the polyline answers through its BVH, hits the vertex, and faces its normals.
//!
//! A point deep inside two solids that share a face, nearer that face than any other, is
//! pushed by each into the other and stays: the solids' union is not known to either. Level
//! geometry should not bury points; a point resting or sliding on a seam between two
//! solids is fine (its nearest boundary is the top).
//!
//! # The broadphase: two parry BVHs, queried once per substep
//!
//! Colliders in a level differ in size by orders of magnitude — a terrain polyline of
//! 100 m next to pegs of 5 cm — which is what a bounding-volume hierarchy handles and a
//! uniform grid does not (no one cell size fits both). So the stage keeps parry's [`Bvh`]:
//! one over the static parts, rebuilt (binned SAH) only when colliders are added or moved
//! by hand, and a small one over the kinematic parts, refitted each substep to their swept
//! bounds. At the start of each substep every dynamic point queries both trees once with
//! the box swept by its centre over the substep, grown by its radius, its displacement
//! and the contact margin; the candidate pairs found are the only ones the iterations
//! look at. The per-point cost is then a tree descent, logarithmic in the number of
//! colliders, plus the few shapes actually near the point. On the benchmark's floor of
//! tiles (`cargo bench --bench collide`, 100,000 resting points, 8 substeps x 2
//! iterations, on the 2-core development machine) a step took 115 ms with 1 tile, 137 ms
//! with 10 and 221 ms with 1,000: a hundred times the colliders for 1.6 times the cost,
//! part of it the narrowphase of the 40 % of points that sit within reach of two of the
//! 10 cm tiles. Parry's dynamic dispatch on the shape type happens per candidate pair,
//! never per point against every collider.
//!
//! # No tunnelling: the centre's path is a ray
//!
//! A point fast enough to cross a thin shape in one substep (20 m/s at 60 Hz and one
//! substep is 33 cm, through a segment of no thickness) would end on the far side, and the
//! projection would push it further through. So each iteration first casts the path of the
//! point's centre during the substep — from its start to its current position, both in the
//! collider's frame, so a moving collider's own motion counts — as a ray against the shape.
//! If the path enters the shape, the contact is the tangent line at the entry point: the
//! point is put back on the side it came from, at its radius from that line, keeping its
//! motion along the line (friction then acts on that motion as on any contact). Only a path
//! longer than half the point's radius can cross a surface it started clear of, so slow and
//! resting points skip the ray and pay for the projection alone.
//!
//! A point with no radius resting on a segment sits exactly on it, and one rounding error
//! would put it on the far side, where the next substep would push it through. So points
//! collide with colliders with a radius of at least the *skin* (default 0.1 mm, settable):
//! it must exceed the `f32` rounding of positions at the scene's coordinates, about
//! `6e-8 |x|`, which the default does within 1.6 km of the origin.
//!
//! # Kinematic colliders
//!
//! A kinematic collider moves by a linear velocity (m/s) and an angular velocity (rad/s)
//! about its origin, advanced at the start of each substep. Its points see it at its new
//! pose, and friction acts on their motion relative to its surface over the substep, so a
//! platform carries the points resting on it (accelerating them at up to `mu g` until they
//! move with it) and restitution bounces off it in its own frame. Setting a pose by hand is
//! a teleport: it carries nothing.
//!
//! All geometry is in the collider's frame; the vector from a collider's origin to a point
//! is taken before the point's small displacement is added, so points and colliders far
//! from the world origin keep their precision.

use parry2d::bounding_volume::{Aabb, BoundingVolume};
use parry2d::partitioning::{Bvh, BvhBuildStrategy, TraversalAction};
use parry2d::query::Ray;
use parry2d::shape::{ShapeType, SharedShape};
use verlet_core::island::{Couplings, Edit, EditLog, SleepMask, Sleeping};
use verlet_core::math::{Isometry2, Point2, is_finite, perp, try_normalize};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, Held, Phase, PointSlices, PointsMut, Stage, StepContext, Vec2, VelocitiesMut,
};

use crate::contact::{Contact, ContactLog, Contacts, Sliding, TOUCH_SLOP, Touch};
use crate::error::{CollideError, first_non_finite};
use crate::material::Material;
use crate::{DEFAULT_MARGIN, check_distance};

/// The default contact skin (m): the smallest radius a point collides with.
pub const DEFAULT_SKIN: f32 = 1e-4;

/// How a collider moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// It stays where it is put.
    Static,
    /// It moves by a velocity, advanced every substep.
    Kinematic {
        /// Linear velocity of its origin, in m/s.
        linear: Vec2,
        /// Angular velocity about its origin, in rad/s (counter-clockwise positive).
        angular: f32,
    },
}

/// A parry2d shape at a pose, with a material and a motion: one collider.
///
/// ```
/// use verlet_collide::{Collider, Material, parry::shape::SharedShape};
/// use verlet_core::math::{Isometry2, vec2};
/// let ground = Collider::new(SharedShape::cuboid(10.0, 0.5), Isometry2::new(vec2(0.0, -0.5), 0.0))?
///     .with_material(Material::default().with_friction(0.8, 0.6)?);
/// let lift = Collider::kinematic(SharedShape::cuboid(1.0, 0.1), Isometry2::translation(3.0, 0.0),
///     vec2(0.0, 0.5), 0.0)?; // rises at 0.5 m/s
/// assert!(Collider::new(SharedShape::ball(f32::NAN), Isometry2::identity()).is_err());
/// # let _ = (ground, lift);
/// # Ok::<(), verlet_collide::CollideError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Collider {
    shape: SharedShape,
    pose: Isometry2,
    motion: Motion,
    material: Material,
}

impl Collider {
    /// A static collider: `shape` at `pose` (translation in m, rotation counter-clockwise),
    /// with the default material (no friction, no bounce).
    ///
    /// Rejected: a pose with a non-finite translation or a rotation that is not a finite
    /// unit complex number ([`CollideError::InvalidPose`]), a shape whose bounds are not
    /// finite ([`CollideError::InvalidShape`]).
    pub fn new(shape: SharedShape, pose: Isometry2) -> Result<Self, CollideError> {
        check_pose(&pose)?;
        check_shape(&shape)?;
        Ok(Collider {
            shape,
            pose,
            motion: Motion::Static,
            material: Material::default(),
        })
    }

    /// A kinematic collider: `shape` starting at `pose`, moving at `linear` m/s and turning
    /// at `angular` rad/s about its origin. Rejected as [`Collider::new`], and for a
    /// non-finite velocity ([`CollideError::NonFinite`]).
    pub fn kinematic(
        shape: SharedShape,
        pose: Isometry2,
        linear: Vec2,
        angular: f32,
    ) -> Result<Self, CollideError> {
        check_velocity(linear, angular)?;
        let mut c = Collider::new(shape, pose)?;
        c.motion = Motion::Kinematic { linear, angular };
        Ok(c)
    }

    /// The same collider with `material`.
    pub fn with_material(mut self, material: Material) -> Self {
        self.material = material;
        self
    }

    /// The shape, in the collider's frame.
    pub fn shape(&self) -> &SharedShape {
        &self.shape
    }

    /// The pose: where the collider's origin is (m) and how it is turned.
    pub fn pose(&self) -> &Isometry2 {
        &self.pose
    }

    /// How it moves.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// Its material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// The velocity (m/s) of the collider's material at world point `p` (m): zero for a
    /// static collider.
    pub fn velocity_at(&self, p: Vec2) -> Vec2 {
        match self.motion {
            Motion::Static => Vec2::zeros(),
            Motion::Kinematic { linear, angular } => {
                linear + perp(p - self.pose.translation.vector) * angular
            }
        }
    }
}

fn check_pose(pose: &Isometry2) -> Result<(), CollideError> {
    let t = pose.translation.vector;
    let (re, im) = (pose.rotation.re, pose.rotation.im);
    let unit = (re * re + im * im - 1.0).abs() < 1e-4;
    if is_finite(t) && re.is_finite() && im.is_finite() && unit {
        Ok(())
    } else {
        Err(CollideError::InvalidPose {
            x: t.x,
            y: t.y,
            re,
            im,
        })
    }
}

fn check_shape(shape: &SharedShape) -> Result<(), CollideError> {
    let aabb = shape.compute_local_aabb();
    if is_finite(aabb.mins.coords) && is_finite(aabb.maxs.coords) {
        Ok(())
    } else {
        Err(CollideError::InvalidShape {
            kind: format!("{:?}", shape.shape_type()),
            min_x: aabb.mins.x,
            min_y: aabb.mins.y,
            max_x: aabb.maxs.x,
            max_y: aabb.maxs.y,
        })
    }
}

fn check_velocity(linear: Vec2, angular: f32) -> Result<(), CollideError> {
    if !is_finite(linear) {
        return Err(CollideError::NonFinite {
            what: "collider linear velocity",
            value: first_non_finite(linear.x, linear.y),
        });
    }
    if !angular.is_finite() {
        return Err(CollideError::NonFinite {
            what: "collider angular velocity",
            value: angular,
        });
    }
    Ok(())
}

/// How a part's surface is queried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Has an interior: a point inside is pushed out through the nearest boundary.
    Solid,
    /// A curve (segment, polyline, heightfield): a point is kept on its side.
    Curve,
}

/// One leaf of the broadphase: a collider, or one part of a compound collider.
#[derive(Debug, Clone)]
struct Part {
    shape: SharedShape,
    /// The part's pose in its collider's frame.
    offset: Isometry2,
    collider: u32,
    kind: Kind,
    /// Whether it belongs to a kinematic collider (and so to the moving tree).
    moving: bool,
    /// Its leaf in its tree.
    leaf: u32,
    /// World pose at the end of the current substep.
    pose: Isometry2,
    /// World pose at its start.
    prev: Isometry2,
}

impl Part {
    fn aabb(&self) -> Aabb {
        self.shape.compute_aabb(&self.pose)
    }

    fn swept_aabb(&self) -> Aabb {
        self.shape.compute_swept_aabb(&self.prev, &self.pose)
    }

    /// The signed distance (m) from the surface to local point `p`, negative inside a
    /// solid, and the unit normal out of the surface toward `p` where it is defined; `None`
    /// when `p` is certainly `reach` or more from the surface.
    fn distance(&self, p: Point2, reach: f32) -> Option<(f32, Option<Vec2>)> {
        let mut proj = self.shape.project_local_point(&p, false);
        if !is_finite(proj.point.coords) {
            // The projection is undefined at one point of some shapes (a ball's centre):
            // query a hair away from it instead.
            proj = self
                .shape
                .project_local_point(&(p + Vec2::new(0.0, NUDGE)), false);
        }
        let delta = p - proj.point;
        let dist = delta.norm();
        let inside = proj.is_inside && self.kind == Kind::Solid;
        let signed = if inside { -dist } else { dist };
        if signed.is_nan() || signed >= reach {
            return None;
        }
        let out = if inside { -delta } else { delta };
        let normal = (dist > 0.0)
            .then(|| out / dist)
            .filter(|n| is_finite(*n))
            .or_else(|| self.face_normal(p));
        Some((signed, normal))
    }

    /// The outward normal of the face `p` lies on, for a solid (where the projection of a
    /// point on the boundary gives no direction).
    fn face_normal(&self, p: Point2) -> Option<Vec2> {
        if self.kind != Kind::Solid {
            return None;
        }
        let (proj, feature) = self.shape.project_local_point_and_get_feature(&p);
        let n = self.shape.feature_normal_at_point(feature, &proj.point)?;
        is_finite(*n).then_some(*n)
    }

    /// The contact of a point of radius `r` that started the substep at `start` and has
    /// since moved by `rel`, both in this part's frame: the unit normal and the signed
    /// depth (m, > 0 when penetrating), or `None` when it is clear of the surface.
    fn probe(&self, start: Vec2, rel: Vec2, r: f32) -> Option<(Vec2, f32)> {
        let p = start + rel;
        if rel.norm_squared() > 0.25 * r * r {
            if let Some(hit) = self.crossing(start, rel, r) {
                return Some(hit);
            }
        }
        let (signed, n) = self.distance(Point2::from(p), r + TOUCH_SLOP)?;
        let n = n.or_else(|| try_normalize(-rel)).unwrap_or_else(Vec2::y);
        Some((n, r - signed))
    }

    /// Where the path from `start` by `rel` enters the surface: the entry's normal (facing
    /// `start`) and the depth (m) of a point of radius `r` below the tangent line there.
    fn crossing(&self, start: Vec2, rel: Vec2, r: f32) -> Option<(Vec2, f32)> {
        let ray = Ray::new(Point2::from(start), rel);
        let hit = self.shape.cast_local_ray_and_get_normal(&ray, 1.0, true)?;
        // A solid hit at 0 means the path starts inside (or on) the solid: the projection
        // handles that. A curve has no inside: a hit at 0 is a start on the curve.
        if hit.time_of_impact <= 0.0 && self.kind == Kind::Solid {
            return None;
        }
        let mut n = hit.normal;
        if n.dot(&rel) > 0.0 {
            n = -n; // curves report either side's normal
        }
        if !(is_finite(n) && n.norm_squared() > 0.25 && n.dot(&rel) < 0.0) {
            return None;
        }
        let beyond = rel * (1.0 - hit.time_of_impact);
        Some((n, r - n.dot(&beyond)))
    }
}

/// The polyline of a heightfield's segments. A 2D heightfield is a polyline over evenly
/// spaced x; as a polyline it is queried through parry's BVH (its own point projection
/// visits every cell) and its ray casts report consistent normals.
fn field_as_polyline(shape: &SharedShape) -> Option<SharedShape> {
    let field = shape.as_heightfield()?;
    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for segment in field.segments() {
        let k = vertices.len() as u32;
        vertices.extend([segment.a, segment.b]);
        indices.push([k, k + 1]);
    }
    (!indices.is_empty()).then(|| SharedShape::polyline(vertices, Some(indices)))
}

/// How far (m) a degenerate projection query is moved to make it defined.
const NUDGE: f32 = 1e-5;

/// A BVH over some of the parts. Leaves are numbered densely from 0 in the order the
/// parts were added (parry 0.25 builds a tree of one or two leaves assuming leaf ids 0 and
/// 1), and `parts` maps a leaf back to its part.
#[derive(Debug, Clone, Default)]
struct Tree {
    bvh: Bvh,
    parts: Vec<u32>,
}

impl Tree {
    /// Adds part `part` with bounds `aabb`; returns its leaf.
    fn insert(&mut self, part: u32, aabb: Aabb) -> u32 {
        let leaf = self.parts.len() as u32;
        self.parts.push(part);
        self.bvh.insert(aabb, leaf);
        leaf
    }

    /// Builds the tree whole (binned SAH) from the bounds `aabb` gives each part.
    fn rebuild(&mut self, aabb: impl Fn(u32) -> Aabb) {
        let leaves = self
            .parts
            .iter()
            .enumerate()
            .map(|(leaf, &j)| (leaf, aabb(j)));
        self.bvh = Bvh::from_iter(BvhBuildStrategy::Binned, leaves);
    }

    /// Calls `found` with every part whose box overlaps `aabb`, depth first.
    #[inline]
    fn overlapping(&self, aabb: &Aabb, mut found: impl FnMut(u32)) {
        self.bvh.traverse(|node| {
            let (lo, hi) = (node.mins(), node.maxs());
            let apart = lo.x > aabb.maxs.x
                || lo.y > aabb.maxs.y
                || hi.x < aabb.mins.x
                || hi.y < aabb.mins.y;
            if apart {
                return TraversalAction::Prune;
            }
            if let Some(leaf) = node.leaf_data() {
                found(self.parts[leaf as usize]);
            }
            TraversalAction::Continue
        });
    }
}

/// A candidate pair's geometry, fixed for the substep: the point's start in the part's
/// frame at the substep's start, and how far the part's own motion moves it in that frame.
#[derive(Debug, Clone, Copy)]
struct Frame {
    start: Vec2,
    shift: Vec2,
}

/// Parry2d colliders, static and kinematic, that every point collides with: one stage.
///
/// ```
/// use verlet_collide::{Collider, Colliders, Material, parry::shape::SharedShape};
/// use verlet_core::math::{Isometry2, Point2, vec2};
///
/// let mut level = Colliders::new();
/// let hill = level.add(Collider::new(
///     SharedShape::polyline(vec![Point2::new(-5.0, 0.0), Point2::new(0.0, 1.0), Point2::new(5.0, 0.0)], None),
///     Isometry2::identity(),
/// )?);
/// let rock = level.add(Collider::new(SharedShape::ball(0.5), Isometry2::translation(2.0, 1.0))?);
/// assert_eq!((hill, rock, level.len()), (0, 1, 2));
/// assert!(level.set_pose(7, Isometry2::identity()).is_err());
/// # Ok::<(), verlet_collide::CollideError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Colliders {
    colliders: Vec<Collider>,
    parts: Vec<Part>,
    /// The parts of static colliders.
    fixed: Tree,
    /// The parts of kinematic colliders.
    moving: Tree,
    /// Whether the trees were patched by insertion since they were last built whole.
    stale: bool,
    margin: f32,
    skin: f32,
    touches: Vec<Touch>,
    frames: Vec<Frame>,
    sliding: Sliding,
    log: ContactLog,
    /// The points that sleep ([`Stage::set_sleeping`]): left out of the contact tests.
    asleep: SleepMask,
    /// Sleeping points a kinematic collider reached since the world last asked
    /// ([`Stage::take_disturbed`]).
    disturbed: Vec<u32>,
    /// The sleeping points in chunks of consecutive ones, for the moving colliders to look
    /// for; found again after each change of what sleeps.
    sleepers: Vec<Sleepers>,
    sleepers_stale: bool,
    /// Whether an edit since the world last asked moved or changed a collider, which may
    /// now touch any point ([`Stage::take_edit`]).
    edits: EditLog,
}

impl Default for Colliders {
    fn default() -> Self {
        Colliders {
            colliders: Vec::new(),
            parts: Vec::new(),
            fixed: Tree::default(),
            moving: Tree::default(),
            stale: false,
            margin: DEFAULT_MARGIN,
            skin: DEFAULT_SKIN,
            touches: Vec::new(),
            frames: Vec::new(),
            sliding: Sliding::default(),
            log: ContactLog::default(),
            asleep: SleepMask::default(),
            disturbed: Vec::new(),
            sleepers: Vec::new(),
            sleepers_stale: false,
            edits: EditLog::default(),
        }
    }
}

impl Colliders {
    /// No colliders.
    pub fn new() -> Self {
        Self::default()
    }

    /// The same stage with contact margin `margin` (m, >= 0, default 0.01 m): how far a
    /// constraint may move a point during a substep, beyond the point's own displacement,
    /// and still have its contacts found in that substep rather than the next.
    pub fn with_margin(mut self, margin: f32) -> Result<Self, CollideError> {
        self.margin = check_distance("contact margin", margin)?;
        Ok(self)
    }

    /// The same stage with contact skin `skin` (m, >= 0, default [`DEFAULT_SKIN`]): points
    /// collide with a radius of at least this, so rounding cannot put a point resting on a
    /// curve onto its far side (see the module docs).
    pub fn with_skin(mut self, skin: f32) -> Result<Self, CollideError> {
        self.skin = check_distance("contact skin", skin)?;
        Ok(self)
    }

    /// The contact margin, in m.
    pub fn margin(&self) -> f32 {
        self.margin
    }

    /// The contact skin, in m.
    pub fn skin(&self) -> f32 {
        self.skin
    }

    /// The number of colliders.
    pub fn len(&self) -> usize {
        self.colliders.len()
    }

    /// Whether there are no colliders.
    pub fn is_empty(&self) -> bool {
        self.colliders.is_empty()
    }

    /// Adds a collider (validated when it was made) and returns its index.
    pub fn add(&mut self, collider: Collider) -> usize {
        self.edits.everything();
        let k = self.colliders.len();
        let moving = matches!(collider.motion, Motion::Kinematic { .. });
        let mut push = |shape: &SharedShape, offset: Isometry2| {
            let (shape, kind) = match shape.shape_type() {
                ShapeType::Segment | ShapeType::Polyline => (shape.clone(), Kind::Curve),
                ShapeType::HeightField => match field_as_polyline(shape) {
                    Some(polyline) => (polyline, Kind::Curve),
                    None => return, // every cell removed: nothing to collide with
                },
                _ => (shape.clone(), Kind::Solid),
            };
            let pose = collider.pose * offset;
            let j = self.parts.len() as u32;
            self.parts.push(Part {
                shape,
                offset,
                collider: k as u32,
                kind,
                moving,
                leaf: 0,
                pose,
                prev: pose,
            });
            let part = &mut self.parts[j as usize];
            let tree = if moving {
                &mut self.moving
            } else {
                &mut self.fixed
            };
            part.leaf = tree.insert(j, part.aabb());
        };
        match collider.shape.as_compound() {
            Some(compound) => {
                for (offset, part) in compound.shapes() {
                    push(part, *offset);
                }
            }
            None => push(&collider.shape, Isometry2::identity()),
        }
        self.colliders.push(collider);
        self.stale = true;
        k
    }

    /// Collider `k`.
    pub fn collider(&self, k: usize) -> Option<&Collider> {
        self.colliders.get(k)
    }

    fn index(&self, k: usize) -> Result<usize, CollideError> {
        if k < self.colliders.len() {
            Ok(k)
        } else {
            Err(CollideError::ColliderOutOfRange {
                index: k,
                len: self.colliders.len(),
            })
        }
    }

    /// Moves collider `k` to `pose` at once. This is a teleport: the points on it are not
    /// carried (give a kinematic collider a velocity for that). Rejected, with nothing
    /// changed, for an unknown collider or a pose that is not a finite isometry.
    pub fn set_pose(&mut self, k: usize, pose: Isometry2) -> Result<(), CollideError> {
        let k = self.index(k)?;
        check_pose(&pose)?;
        self.edits.everything();
        self.colliders[k].pose = pose;
        for part in &mut self.parts {
            if part.collider as usize == k {
                part.pose = pose * part.offset;
                part.prev = part.pose;
                let tree = if part.moving {
                    &mut self.moving
                } else {
                    &mut self.fixed
                };
                tree.bvh.insert(part.aabb(), part.leaf);
            }
        }
        self.stale = true;
        Ok(())
    }

    /// Sets the velocity of kinematic collider `k`: `linear` in m/s, `angular` in rad/s
    /// about its origin. Rejected, with nothing changed, for an unknown or static collider
    /// or a non-finite velocity. In a world whose bodies sleep apart this wakes none of
    /// them: the collider wakes those it reaches as it moves.
    pub fn set_velocity(
        &mut self,
        k: usize,
        linear: Vec2,
        angular: f32,
    ) -> Result<(), CollideError> {
        let k = self.index(k)?;
        check_velocity(linear, angular)?;
        let c = &mut self.colliders[k];
        match &mut c.motion {
            Motion::Static => Err(CollideError::NotKinematic { index: k }),
            m => {
                *m = Motion::Kinematic { linear, angular };
                Ok(())
            }
        }
    }

    /// Replaces the material of collider `k`.
    pub fn set_material(&mut self, k: usize, material: Material) -> Result<(), CollideError> {
        let k = self.index(k)?;
        self.colliders[k].material = material;
        self.edits.everything();
        Ok(())
    }

    /// The points that touched a collider during the last step, one entry per point and
    /// collider (its deepest), sorted by point then collider. A sleeping point keeps the
    /// contacts it had when it fell asleep.
    pub fn contacts(&self) -> Contacts<'_> {
        self.log.all()
    }

    /// The points that touched collider `k` during the last step, by point.
    pub fn contacts_with(&self, k: usize) -> impl Iterator<Item = &Contact> + '_ {
        self.log.with(k as u32)
    }

    /// The colliders point `i` touched during the last step, by collider.
    pub fn contacts_of(&self, i: usize) -> &[Contact] {
        self.log.of(i as u32)
    }

    /// The depth (m) by which a point of radius `radius` (m) at `p` (m) penetrates the
    /// colliders, the deepest over all of them; 0 or less when it touches none.
    pub fn penetration(&self, p: Vec2, radius: f32) -> f32 {
        let reach = radius.max(self.skin) + TOUCH_SLOP;
        let aabb = Aabb::new(Point2::from(p), Point2::from(p)).loosened(reach);
        let mut worst = f32::NEG_INFINITY;
        for tree in [&self.fixed, &self.moving] {
            tree.overlapping(&aabb, |j| {
                let part = &self.parts[j as usize];
                let local = part.pose.inverse_transform_point(&Point2::from(p));
                if let Some((signed, _)) = part.distance(local, reach) {
                    worst = worst.max(radius - signed);
                }
            });
        }
        worst
    }

    /// Builds both trees whole from the parts' current bounds.
    fn rebuild(&mut self) {
        let parts = &self.parts;
        self.fixed.rebuild(|j| parts[j as usize].aabb());
        self.moving.rebuild(|j| parts[j as usize].swept_aabb());
        self.stale = false;
    }

    /// Advances every kinematic collider by one substep of `h` s and refits its tree.
    fn advance(&mut self, h: f32) {
        for c in &mut self.colliders {
            if let Motion::Kinematic { linear, angular } = c.motion {
                let mut rotation = parry2d::na::UnitComplex::new(angular * h) * c.pose.rotation;
                rotation.renormalize();
                c.pose = Isometry2::from_parts(
                    (c.pose.translation.vector + linear * h).into(),
                    rotation,
                );
            }
        }
        for &j in &self.moving.parts {
            let part = &mut self.parts[j as usize];
            part.prev = part.pose;
            part.pose = self.colliders[part.collider as usize].pose * part.offset;
            self.moving
                .bvh
                .insert_or_update_partially(part.swept_aabb(), part.leaf, 0.0);
        }
        self.moving.bvh.refit_without_opt();
    }
}

/// Sorts one point's `touches` (and their `frames`) by part, by insertion: a point
/// touches a handful of parts at most.
fn in_part_order(touches: &mut [Touch], frames: &mut [Frame]) {
    for k in 1..touches.len() {
        let mut j = k;
        while j > 0 && touches[j - 1].target > touches[j].target {
            touches.swap(j - 1, j);
            frames.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// The most consecutive sleeping points one query of the moving colliders covers.
const SLEEP_CHUNK: u32 = 16;

/// Up to [`SLEEP_CHUNK`] consecutive sleeping points, and their bounds grown by their
/// reach. Sleeping points do not move, so the bounds hold until what sleeps changes.
#[derive(Debug, Clone)]
struct Sleepers {
    aabb: Aabb,
    start: u32,
    end: u32,
}

impl Sleepers {
    /// Fills `chunks` with the points among `0..points` that are `asleep`, each point's
    /// bounds given by `reach`.
    fn find(
        chunks: &mut Vec<Sleepers>,
        points: usize,
        asleep: impl Fn(usize) -> bool,
        reach: impl Fn(usize) -> Aabb,
    ) {
        chunks.clear();
        for i in (0..points).filter(|&i| asleep(i)) {
            let at = i as u32;
            match chunks.last_mut() {
                Some(c) if c.end == at && c.end - c.start < SLEEP_CHUNK => {
                    c.aabb.merge(&reach(i));
                    c.end += 1;
                }
                _ => chunks.push(Sleepers {
                    aabb: reach(i),
                    start: at,
                    end: at + 1,
                }),
            }
        }
    }
}

impl Stage for Colliders {
    /// Every point that touched a collider this substep, with the normal it touched along
    /// (a point only within reach has no normal yet).
    fn held_points(&mut self, held: &mut Vec<Held>) {
        let touched = self.touches.iter().filter(|t| t.touched());
        held.extend(touched.map(|t| Held {
            point: t.point,
            normal: t.normal(),
        }));
    }

    /// Where each collider is and how it moves (both change at run time, and kinematic
    /// colliders move as they step), how far points have slid, the contacts of the last step and
    /// the sleeping points a collider reached.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        let pose = |p: &Isometry2| {
            let t = p.translation.vector;
            [t.x, t.y, p.rotation.re, p.rotation.im]
        };
        let mut v: Vec<f32> = Vec::with_capacity(8 * self.colliders.len());
        for c in &self.colliders {
            v.extend(pose(&c.pose));
            match c.motion {
                Motion::Static => v.extend([0.0, 0.0, 0.0, 0.0]),
                Motion::Kinematic { linear, angular } => {
                    v.extend([1.0, linear.x, linear.y, angular])
                }
            }
        }
        out.f32s(&v);
        let parts: Vec<f32> = self
            .parts
            .iter()
            .flat_map(|p| pose(&p.pose).into_iter().chain(pose(&p.prev)))
            .collect();
        out.f32s(&parts);
        self.sliding.save_state(out);
        self.log.save_state(out);
        out.u32s(&self.disturbed);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, points: usize) -> Result<(), CoreError> {
        let bad = |why: &str| CoreError::BadState {
            what: "colliders".into(),
            why: why.into(),
        };
        let pose = |p: &[f32]| -> Result<Isometry2, CoreError> {
            let rotation =
                parry2d::na::UnitComplex::new_unchecked(parry2d::na::Complex::new(p[2], p[3]));
            let pose = Isometry2::from_parts(Vec2::new(p[0], p[1]).into(), rotation);
            check_pose(&pose).map_err(|e| CoreError::BadState {
                what: "collider poses".into(),
                why: e.to_string(),
            })?;
            Ok(pose)
        };
        let mut v = vec![0.0; 8 * self.colliders.len()];
        input.f32s_into("colliders", &mut v)?;
        let mut moved = Vec::with_capacity(self.colliders.len());
        for (c, w) in self.colliders.iter().zip(v.chunks_exact(8)) {
            let kinematic = matches!(c.motion, Motion::Kinematic { .. });
            if kinematic != (w[4] == 1.0) || !(w[4] == 0.0 || w[4] == 1.0) {
                return Err(bad(
                    "a static collider where the world has a kinematic one, or the other way",
                ));
            }
            let motion = if kinematic {
                let (linear, angular) = (Vec2::new(w[5], w[6]), w[7]);
                check_velocity(linear, angular).map_err(|e| bad(&e.to_string()))?;
                Motion::Kinematic { linear, angular }
            } else {
                Motion::Static
            };
            moved.push((pose(&w[..4])?, motion));
        }
        let mut p = vec![0.0; 8 * self.parts.len()];
        input.f32s_into("collider parts", &mut p)?;
        let parts = p
            .chunks_exact(8)
            .map(|w| Ok((pose(&w[..4])?, pose(&w[4..])?)))
            .collect::<Result<Vec<_>, CoreError>>()?;
        self.sliding.load_state(input, points)?;
        self.log.load_state(input, points, self.colliders.len())?;
        let mut disturbed = Vec::new();
        input.u32s_upto("disturbed points", points, &mut disturbed)?;
        if disturbed.iter().any(|&i| i as usize >= points) {
            return Err(bad("a disturbed point out of range"));
        }
        for (c, (pose, motion)) in self.colliders.iter_mut().zip(moved) {
            (c.pose, c.motion) = (pose, motion);
        }
        for (part, (pose, prev)) in self.parts.iter_mut().zip(parts) {
            (part.pose, part.prev) = (pose, prev);
        }
        self.disturbed = disturbed;
        // The trees are built again from the parts' bounds; the contacts each point finds
        // come in the parts' order whatever the trees' shape (see `begin_substep`).
        self.stale = true;
        self.sleepers_stale = true;
        Ok(())
    }

    fn name(&self) -> &str {
        "colliders"
    }

    fn phase(&self) -> Phase {
        Phase::Contact
    }

    fn has_work(&self) -> bool {
        !self.colliders.is_empty()
    }

    fn validate(&self, _point_count: usize) -> Result<(), CoreError> {
        Ok(())
    }

    /// Contacts are with fixed or user-driven geometry: a point is tied to no other.
    fn couple(&self, _: &mut Couplings) -> bool {
        true
    }

    /// Sleeping points are not tested against the fixed colliders, and keep the contacts
    /// they had when they fell asleep ([`Colliders::contacts`]); the moving kinematic
    /// colliders look for them only to wake them ([`Stage::take_disturbed`]). An edit that
    /// adds, moves or changes a collider wakes every body; a new velocity wakes none
    /// ([`Colliders::set_velocity`]).
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.asleep.set(sleeping);
        self.log.set_sleeping(&self.asleep);
        self.sleepers_stale = true;
    }

    /// A new velocity wakes nothing (the collider wakes what it reaches); anything else
    /// may have put a collider anywhere, and wakes every body.
    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    /// Whether a kinematic collider has a velocity.
    fn keeps_moving(&self) -> bool {
        self.colliders.iter().any(|c| match c.motion {
            Motion::Static => false,
            Motion::Kinematic { linear, angular } => linear != Vec2::zeros() || angular != 0.0,
        })
    }

    /// The sleeping points a moving kinematic collider came within reach of.
    fn take_disturbed(&mut self, wake: &mut dyn FnMut(usize)) {
        for i in self.disturbed.drain(..) {
            wake(i as usize);
        }
    }

    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.log.begin_substep(ctx.substep);
        if self.stale {
            self.rebuild();
        }
        if !self.moving.parts.is_empty() {
            self.advance(ctx.dt);
        }
        self.touches.clear();
        self.frames.clear();
        self.sliding.resize(points.len());
        let (skin, margin) = (self.skin, self.margin);
        let Colliders {
            parts,
            fixed,
            moving,
            touches,
            frames,
            sliding,
            asleep,
            disturbed,
            sleepers,
            sleepers_stale,
            ..
        } = self;
        // A sleeping point is only looked for, once a step, by the kinematic colliders
        // that move: one that reaches it wakes its body. They look a chunk of sleeping
        // points at a time, and point by point only in a chunk they reach.
        if asleep.any() && ctx.substep == 0 && !moving.parts.is_empty() {
            let reach = |i: usize| {
                let p = Point2::from(points.position(i));
                Aabb::new(p, p).loosened(points.radius(i).max(skin) + margin)
            };
            if std::mem::take(sleepers_stale) {
                Sleepers::find(sleepers, points.len(), |i| asleep.point(i), reach);
            }
            let moved = |aabb: &Aabb| {
                let mut reached = false;
                moving.overlapping(aabb, |j| {
                    let part = &parts[j as usize];
                    reached |= part.pose != part.prev;
                });
                reached
            };
            for chunk in sleepers.iter().filter(|c| moved(&c.aabb)) {
                let reached = (chunk.start..chunk.end).filter(|&i| moved(&reach(i as usize)));
                disturbed.extend(reached);
            }
        }
        for run in asleep.awake(points.len()) {
            for i in run {
                if points.inv_mass(i) <= 0.0 {
                    continue;
                }
                let (s, d) = (points.start(i), points.displacement(i));
                let grow = points.radius(i).max(skin) + d.norm() + margin;
                let (a, b) = (Point2::from(s), Point2::from(points.position(i)));
                let aabb = Aabb::new(a.inf(&b), a.sup(&b)).loosened(grow);
                let found = touches.len();
                for tree in [&*fixed, &*moving] {
                    tree.overlapping(&aabb, |j| {
                        let part = &parts[j as usize];
                        let at_end = part
                            .pose
                            .rotation
                            .inverse_transform_vector(&(s - part.pose.translation.vector));
                        let at_start = part
                            .prev
                            .rotation
                            .inverse_transform_vector(&(s - part.prev.translation.vector));
                        touches.push(Touch::new(i as u32, j, points.inv_mass(i), sliding.get(i)));
                        frames.push(Frame {
                            start: at_start,
                            shift: at_end - at_start,
                        });
                    });
                }
                // The point's contacts in the parts' order, not the order the trees give:
                // a tree's shape depends on how it was built and patched, and the contacts
                // of one point are solved in turn, so the same scene gives the same bits
                // however its trees came about (a snapshot restored builds them anew).
                in_part_order(&mut touches[found..], &mut frames[found..]);
            }
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        for (t, f) in self.touches.iter_mut().zip(&self.frames) {
            let i = t.point as usize;
            let part = &self.parts[t.target as usize];
            let rotation = part.pose.rotation;
            let rel = f.shift + rotation.inverse_transform_vector(&points.displacement(i));
            let r = points.radius(i).max(self.skin);
            let Some((n, depth)) = part.probe(f.start, rel, r) else {
                t.clear();
                continue;
            };
            t.record(rotation * n, depth, n.dot(&rel), ctx.inv_dt);
            if depth > 0.0 {
                let material = &self.colliders[part.collider as usize].material;
                points.translate(i, rotation * t.correction(n, depth, rel, material));
            }
        }
    }

    fn end_substep(&mut self, points: &mut VelocitiesMut<'_>, ctx: &StepContext) {
        for t in &self.touches {
            let c = &self.colliders[self.parts[t.target as usize].collider as usize];
            let surface = c.velocity_at(points.position(t.point as usize));
            t.restitute(points, &c.material, surface);
        }
        self.sliding.update(&self.touches);
        let parts = &self.parts;
        self.log.end_substep(
            &self.touches,
            |j| parts[j as usize].collider,
            ctx.dt,
            ctx.frame_dt,
        );
    }

    /// The deepest penetration of any dynamic point into any collider, in m (0 when none
    /// touches).
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let mut worst = 0.0f32;
        for i in 0..points.len() {
            if points.inv_mass[i] > 0.0 {
                worst = worst.max(self.penetration(points.position(i), points.radius[i]));
            }
        }
        Some(worst)
    }
}
