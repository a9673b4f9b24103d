//! Contacts between soft bodies: the points of each body against the edges of the others,
//! and, where asked, of its own.
//!
//! # Bodies and their edges
//!
//! A body is a set of points the stage knows as one ([`Bodies::add`]), with an
//! [`Outline`]:
//!
//! - [`Outline::Closed`]: a counter-clockwise ring, such as a blob's. Its edges are the
//!   ring's sides, one-sided: a point over a side is pushed out along the side's outward
//!   normal. A point found deep inside is pushed out through the nearest side, never
//!   through the body.
//! - [`Outline::Open`]: a polyline, such as a rope. Its edges are capsules of the radii of
//!   their ends; a point is kept on the side of each edge it was on when the substep began,
//!   so a rope cannot be passed through, however fast it is crossed.
//! - [`Outline::Points`]: loose points, each a disc of its radius: particles, or a cloth
//!   colliding point to point.
//!
//! A point of one body collides with every edge of every other body (a point of a
//! `Points` body with their points), and with the edges of its own body when the body
//! collides with itself ([`Bodies::set_self_collision`]), skipping the edges that touch the
//! point or its neighbours on the outline: those touch it by construction. Contact is at
//! the sum of the radii, `r_p + (1 - t) r_a + t r_b` at the point `q = a + t (b - a)` of the
//! edge nearest the point, and at least the skin.
//!
//! # One contact, three points, momentum kept
//!
//! A contact is the constraint `C = n . (p - q) - R >= 0`, whose gradient is `n` for the
//! point and `-(1 - t) n`, `-t n` for the edge's ends. Its correction is shared by inverse
//! mass as every position-based constraint's is: the relative motion of point and edge
//! behaves as one point of inverse mass `w = w_p + (1 - t)^2 w_a + t^2 w_b`, so the contact
//! finds the correction of that point with the rules of [`crate::contact`] (push-out,
//! Coulomb friction bounded by the substep's normal correction, restitution of the arrival
//! speed) and shares it out: `w_p / w` of it moves the point, `(1 - t) w_a / w` and
//! `t w_b / w` move the ends the other way. The momenta of the three changes sum to zero,
//! so every contact conserves the pair's linear momentum. The two bodies' [`Material`]s
//! mix by [`Material::combine`].
//!
//! # The broadphase: a uniform grid rebuilt each step
//!
//! At the first substep of each step every body point gets the box its disc sweeps until
//! the step ends at its present speed, and goes into a uniform grid, in the cell of its
//! box's centre; a cell is an edge and a mean box wide. The grid is a counting sort into
//! flat arrays, reused from step to step, so it allocates nothing once warm: a bucket a
//! cell, row by row, when the cells over the points number at most four a point, and
//! otherwise buckets by a hash of the cell (a point flung far from the rest would spread a
//! dense grid over empty cells). Each edge then asks the grid for the boxes that overlap
//! its own (its ends' boxes, and the margin) and keeps the points close enough to touch it
//! before the step ends at the speed they close on it. Each pair is found once, and the
//! pairs are sorted by point, so the same scene gives the same pairs in the same order.
//! The cost is linear in the points and edges, whatever the number of bodies. From
//! [`PARALLEL_MIN_EDGES`] edges on (with the `parallel` feature) the edges' queries are
//! shared among the step's threads, each run of edges into a list of its own, joined in
//! order before the sort: the same bits on any number of threads.
//!
//! The edges' queries reach half again a mean box further than the step needs, and the
//! pairs they find are kept, with where each point was. A later step whose points have
//! each moved less than a third of that extra (in position, in displacement over the
//! substeps left, in radius) finds its pairs among the kept ones by the same test,
//! without the grid: a pair's distance less its reach changes by at most the motions of
//! its three points, so no pair can have come into reach from outside them. The few
//! points that moved further are queried again in the grid (each edge they end, and each
//! of them against the edges near it), and once more than one point in eight has, the
//! queries are made afresh. While the points move too fast for that (pairs kept at one
//! step do not last to the next), the queries keep nothing and reach no further than the
//! step's, until a step finds the points calm again. Either way the pairs are those the
//! grid would give, in the same order
//! (`the_kept_pairs_give_the_candidates_a_fresh_query_gives` and the tests after it).
//!
//! Each substep then keeps the pairs within reach of touching during it (the contact
//! radius, the pair's closing motion and the margin), and its iterations resolve those
//! only.
//!
//! A point found inside a closed body with none of that body's edges in reach — two bodies
//! created overlapping, or a crush the solver could not undo — is found with the pairs:
//! each closed body tests the points in its bounding box that have no pair with it for
//! being inside (by ray crossing), and gives each its nearest side, which pushes it out
//! from however deep until it is out.
//!
//! # The substeps it needs
//!
//! Swept by `cargo run --release --example body_sweep` (PBD, XPBD and SHAKE; 1, 2, 4, 8,
//! 16 and 32 substeps of a 60 Hz frame; 1 to 4 iterations), twelve blobs dropped into a box
//! hold from 2 substeps on: no point ends inside another blob. The deepest penetration
//! after the first 2 s falls from up to 0.14 mm at 2 x 1 to under 1 µm at 16 x 2, and the
//! worst blob's area error from up to 6.7 % to 0.04 %, with every added substep and
//! iteration (one exception: PBD at 2 x 3, 0.016 mm against 0.012 at 2 x 2), and from 8
//! starts a little apart the same from 2 x 1 on. At one substep they do not hold: the
//! blobs, falling up to 13 cm a substep against points of 2 cm radius, end in each other at
//! every projection and iteration count (52 to 294 points inside other blobs, areas 38 % to
//! 308 % off; 7 or 8 of the 8 starts at 1 x 4). An 80-link rope heaped on itself is the
//! harder case: from 12 starts (its first point thrown at 0.5 to 1.05 m/s) it passed
//! through itself in some at 2 substeps (all 12 at 2 x 1, 5 or 6 at 2 x 2, 1 at 2 x 3), in
//! 2 with SHAKE at 8 x 1, and in none at 4 x 1, 4 x 2 or 8 x 2. Use at least two substeps
//! for bodies that touch, four for ropes that fold onto themselves; the default is eight.
//!
//! The contacts are swept in order of point, and every other sweep the other way round.
//! A sweep always in one order biases a closed body's skin the way it goes: swept always
//! forwards, frictionless blobs stacked four high in a box kept turning at 13 cm/s after
//! 20 s at 8 x 2, damped at 2/s; now they come to rest (`tests/bodies.rs`). That test
//! colours the blobs' links: a free ring's links swept in insertion order, as by default,
//! have a bias of their own, and still turn the stack at 18 cm/s.
//!
//! # Why it is a stage of the collide layer
//!
//! A body's outline is a list of point indices, the same whether its shape is held by
//! links, an area, shape matching or a user's constraint: the stage needs no constraint to
//! know a body, so it depends on verlet-core alone, as the layering asks, and a scene
//! without body contacts does not build it. It is a contact, with the rules of the other
//! contact stages (one-sided, friction bounded by the normal correction, restitution of the
//! arrival speed, a log a game can query), so it shares their code and their
//! [`Material`], and runs with them in [`Phase::Contact`], last in each iteration.
//!
//! # Sleeping
//!
//! Touching bodies share an island: the stage joins them in the world's couplings
//! ([`Stage::couple`]) and, when a step finds a contact between bodies it had not joined,
//! asks the world to find the islands again ([`Stage::recouple`]). A body at rest on another
//! then sleeps with it; a body reaching a sleeping one wakes it
//! ([`Stage::take_disturbed`]), and until it wakes treats it as immovable.
//!
//! A pile of area-held blobs does not come to a standstill while their kinetic friction is
//! below their static: where a corner of one presses on a side of another, the rigid area
//! pushes the corner out along its own normal every iteration and the contact pushes it
//! back along the side's, so the friction the contact must hold sits at the edge of its
//! static cone, and the contact sticks and slips by a fraction of a millimetre without
//! end, at some 0.05 m/s. Such a pile sleeps by the world's jitter rule (a point within
//! `Sleep::jitter` of one place counts as still at any speed): `examples/pile`, damped,
//! sleeps whole within its 7th second (docs/PERFORMANCE.md, What is left).

use verlet_core::island::{Couplings, Edit, EditLog, SleepMask, Sleeping};
use verlet_core::math::{cross, merge_by_key, try_normalize};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, Held, Phase, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2,
    VelocitiesMut,
};

use crate::contact::{Contact, ContactLog, Contacts, Sliding, Touch};
use crate::error::CollideError;
use crate::grid::{self, Grid};
use crate::material::Material;
use crate::{DEFAULT_MARGIN, DEFAULT_SKIN, check_distance};

/// The default speed (m/s) at which a point found deep inside a body is moved out
/// ([`Bodies::with_push_speed`]).
pub const DEFAULT_PUSH_SPEED: f32 = 3.0;

/// The edges' queries are shared among the step's threads from this many edges on.
#[cfg(feature = "parallel")]
pub const PARALLEL_MIN_EDGES: usize = 4096;

/// A closed side meets a point over its middle when the point's signed distance from the
/// side's line, `s`, is within the contact radius, and elsewhere when the point's distance
/// is. Both come from the same offset `p - q`, whose round-off (a few parts in 10^7 of
/// the distance along the side) is shared by `s` across the side and enters the distance
/// squared only to second order along it: a point more than this factor of the radius
/// squared away (the radius and 0.4 %) is clear of the side, whichever way its contact is
/// formed, for sides up to about 10^5 radii long (a 5 mm ball rests on a side of 1 km,
/// `a_point_rests_on_a_side_a_hundred_thousand_radii_long` in `tests/bodies.rs`).
const CLEAR: f32 = (1.0 + 1.0 / 256.0) * (1.0 + 1.0 / 256.0);

/// No body: the body of a point no body holds.
const NONE: u32 = u32::MAX;

/// What a body's points outline: its edges, and whether it has an inside.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Outline {
    /// A closed counter-clockwise ring (at least 3 points): a blob. Its edges are the
    /// ring's sides; a point found inside is pushed out through the nearest side.
    Closed,
    /// An open polyline (at least 2 points): a rope. Its edges are capsules; a point stays
    /// on the side of each edge it came from.
    Open,
    /// Loose points (at least 1), each a disc of its radius: particles, or a cloth that
    /// collides point to point.
    Points,
}

impl Outline {
    fn min_points(self) -> usize {
        match self {
            Outline::Closed => 3,
            Outline::Open => 2,
            Outline::Points => 1,
        }
    }
}

/// Two bodies touching during the last step, and how hard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touching {
    /// The lower body index.
    pub first: u32,
    /// The higher body index.
    pub second: u32,
    /// The total normal force between them (N), averaged over the step.
    pub force: f32,
    /// How many contacts (point against body) make it up.
    pub contacts: u32,
}

/// A candidate pair of the step: a point and an edge of a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Candidate {
    point: u32,
    edge: u32,
    /// The edge's body.
    body: u32,
}

/// A candidate near enough to touch during this substep, with what its solve reads that
/// the substep does not change, in one place: its three points, their weights and radii.
#[derive(Debug, Clone, Copy)]
struct Live {
    /// The candidate's index.
    j: u32,
    /// The point, and the ends of the edge.
    i: u32,
    a: u32,
    b: u32,
    /// The edge's outline, and whether the edge is the point's way out of a closed body
    /// it was found inside, far from every side, at the start of the step.
    outline: Outline,
    exit: bool,
    /// Whether the contact has touched this substep: until it has, an iteration it is
    /// clear in has no contact state to clear, and reads none.
    touched: bool,
    /// The side of an open edge the point began the substep on (+1 or -1); +1 for the
    /// other outlines.
    side: f32,
    /// The inverse masses the solver gives the three (none while asleep), and their radii.
    w: [f32; 3],
    r: [f32; 3],
    /// The edge parameter of the contact's last resolve.
    t: f32,
}

impl Live {
    #[inline]
    fn ends(&self) -> (usize, usize, usize) {
        (self.i as usize, self.a as usize, self.b as usize)
    }
}

/// What the geometry of a point and an edge is now. Square roots are taken only where
/// they are needed: a contact over a side's middle needs the side's length, one at a
/// corner the point's distance.
#[derive(Debug, Clone, Copy)]
struct Probe {
    /// The parameter of the nearest point `q` of the edge, in [0, 1].
    t: f32,
    /// `p - q` (m).
    delta: Vec2,
    /// `|p - q|^2` (m^2).
    dist2: f32,
    /// `b - a` (m), and its length squared.
    ab: Vec2,
    l2: f32,
}

impl Probe {
    /// `|p - q|` (m).
    #[inline]
    fn dist(&self) -> f32 {
        self.dist2.sqrt()
    }

    /// Whether `q` is inside the edge rather than at an end.
    #[inline]
    fn interior(&self) -> bool {
        self.t > 0.0 && self.t < 1.0
    }

    /// `delta` along the edge's clockwise perpendicular, times the edge's length: the
    /// signed distance from the edge's line (positive on a closed ring's outside), unscaled.
    #[inline]
    fn across(&self) -> f32 {
        self.delta.x * self.ab.y - self.delta.y * self.ab.x
    }

    /// The outward unit normal of the edge as a side of a counter-clockwise ring (the
    /// clockwise perpendicular), or `None` for an edge of no length.
    #[inline]
    fn outward(&self) -> Option<Vec2> {
        (self.l2 > f32::MIN_POSITIVE).then(|| {
            let inv = 1.0 / self.l2.sqrt();
            Vec2::new(self.ab.y * inv, -self.ab.x * inv)
        })
    }

    /// Whether the point is less than `reach` in front of the edge's line, on the side
    /// `side` (+1 outward, -1 inward), or anywhere behind it.
    #[inline]
    fn within_line(&self, side: f32, reach: f32) -> bool {
        let s = side * self.across();
        s < 0.0 || s * s < reach * reach * self.l2
    }
}

/// Relative positions, from the solver's view or from committed slices.
trait Geometry {
    /// `position(to) - position(from)` for each of `to`.
    fn rel(&self, from: usize, to: [usize; 2]) -> [Vec2; 2];
}

impl Geometry for PointsMut<'_> {
    #[inline(always)]
    fn rel(&self, from: usize, to: [usize; 2]) -> [Vec2; 2] {
        self.offsets(from, to)
    }
}

impl Geometry for PointSlices<'_> {
    #[inline(always)]
    fn rel(&self, from: usize, to: [usize; 2]) -> [Vec2; 2] {
        let ([t, u], f) = (to, from);
        [
            Vec2::new(self.x[t] - self.x[f], self.y[t] - self.y[f]),
            Vec2::new(self.x[u] - self.x[f], self.y[u] - self.y[f]),
        ]
    }
}

#[inline(always)]
fn probe(g: &impl Geometry, i: usize, a: usize, b: usize) -> Probe {
    let [ab, ap] = g.rel(a, [b, i]);
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        (ap.dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let delta = ap - ab * t;
    Probe {
        t,
        delta,
        dist2: delta.norm_squared(),
        ab,
        l2,
    }
}

/// Soft bodies colliding with each other (and themselves): one stage for all of them.
///
/// ```
/// use verlet_collide::{Bodies, Material, Outline};
/// use verlet_core::{Damping, Point, Points, PointStorage, PointsMut, Stage, StepContext,
///     VelocitiesMut, integrate, math::vec2};
///
/// // Two free points of 1 kg with radius 0.1 m, one moving at 2 m/s onto the other.
/// let mut points = Points::new();
/// let a = points.add(Point::new(vec2(0.0, 0.0)).with_radius(0.1).with_velocity(vec2(2.0, 0.0)))?;
/// let b = points.add(Point::new(vec2(0.5, 0.0)).with_radius(0.1))?;
/// let mut bodies = Bodies::new();
/// bodies.add(&points, Outline::Points, [a], Material::default())?;
/// bodies.add(&points, Outline::Points, [b], Material::default())?;
///
/// let (h, g) = (1.0 / 60.0, vec2(0.0, 0.0));
/// let ctx = StepContext::new(h, 1, 2, g);
/// for step in 0..60 {
///     integrate::predict(&mut points, h, if step == 0 { 0.0 } else { h }, g, Damping::NONE);
///     let mut view = PointsMut::from_slices(points.slices_mut());
///     bodies.begin_substep(&mut view, &ctx);
///     for k in 0..2 {
///         bodies.solve(&mut view, &ctx.at(0, k));
///     }
///     integrate::commit(&mut points, h);
///     bodies.end_substep(&mut VelocitiesMut::from_slices(points.slices_mut()), &ctx);
/// }
/// // A perfectly inelastic collision of equal masses: they move on together at 1 m/s.
/// let (va, vb) = (points.velocity(a).unwrap(), points.velocity(b).unwrap());
/// assert!((va.x - 1.0).abs() < 1e-4 && (vb.x - 1.0).abs() < 1e-4, "{va:?} {vb:?}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Bodies {
    // ----- the bodies ---------------------------------------------------------------
    outline: Vec<Outline>,
    material: Vec<Material>,
    self_collision: Vec<bool>,
    /// Body `k`'s points are `members[member_start[k]..member_start[k + 1]]`, in outline
    /// order.
    members: Vec<u32>,
    member_start: Vec<u32>,
    /// Body `k`'s edges are `edge_start[k]..edge_start[k + 1]`; edge `e` runs from
    /// `edge_a[e]` to `edge_b[e]` (the same point for a `Points` body).
    edge_start: Vec<u32>,
    edge_a: Vec<u32>,
    edge_b: Vec<u32>,
    edge_body: Vec<u32>,
    /// Per point index: its body ([`NONE`] for none) and its place on the body's outline.
    body_of: Vec<u32>,
    slot: Vec<u32>,
    margin: f32,
    skin: f32,
    push_speed: f32,
    // ----- the step -----------------------------------------------------------------
    grid: Grid,
    /// Per point index: the box its disc sweeps this step (centre, half-extents; m).
    boxes: Vec<(Vec2, Vec2)>,
    candidates: Vec<Candidate>,
    /// Scratch: candidates found inside a closed body, before they join the rest.
    inside: Vec<Candidate>,
    /// Scratch of the candidates' sort: the sorted pairs, and a count or start per point.
    sorted: Vec<Candidate>,
    per_point: Vec<u32>,
    /// Scratch: each thread's candidates, while the edges' queries are shared out.
    #[cfg(feature = "parallel")]
    shards: Vec<(Vec<Candidate>, Vec<Candidate>)>,
    /// The pairs of a wider query, kept from step to step while they hold every candidate;
    /// per point index, whether it has moved too far for them; scratch for the pairs of
    /// those that have.
    kept: Kept,
    moved: Vec<bool>,
    again: Vec<Candidate>,
    /// How the last step found its candidates.
    way: Way,
    /// Per candidate: the material it mixes, whether it touched during the step, and
    /// whether it is the way out of a closed body its point was found inside, far from
    /// every side, at the start of the step.
    materials: Vec<Material>,
    touched: Vec<bool>,
    exit: Vec<bool>,
    /// The candidates near enough to touch during this substep, in order, and each one's
    /// contact state.
    live: Vec<Live>,
    /// Whether the substeps after the first keep to the candidates that may touch during
    /// each (see [`Bodies::reset_touches`]).
    filtering: bool,
    touches: Vec<Touch>,
    /// The live contacts that touched in this substep, once listed after its iterations
    /// (`touched_listed`), for the passes that visit them alone.
    touched_now: Vec<u32>,
    touched_listed: bool,
    sliding: Sliding,
    log: ContactLog,
    pairs: Vec<Touching>,
    // ----- sleeping -----------------------------------------------------------------
    asleep: SleepMask,
    disturbed: Vec<u32>,
    /// The pairs of points (each body's first, or a loose point) the stage joins in the
    /// couplings, sorted.
    joined: Vec<(u32, u32)>,
    /// Scratch for finding them again.
    near: Vec<(u32, u32)>,
    edits: EditLog,
    /// Scratch: the points [`Stage::held_points`] has marked, a bit each, all clear
    /// between calls.
    held_mark: Vec<u64>,
}

impl Default for Bodies {
    fn default() -> Self {
        Bodies {
            outline: Vec::new(),
            material: Vec::new(),
            self_collision: Vec::new(),
            members: Vec::new(),
            member_start: vec![0],
            edge_start: vec![0],
            edge_a: Vec::new(),
            edge_b: Vec::new(),
            edge_body: Vec::new(),
            body_of: Vec::new(),
            slot: Vec::new(),
            margin: DEFAULT_MARGIN,
            skin: DEFAULT_SKIN,
            push_speed: DEFAULT_PUSH_SPEED,
            grid: Grid::default(),
            boxes: Vec::new(),
            candidates: Vec::new(),
            kept: Kept::default(),
            moved: Vec::new(),
            again: Vec::new(),
            way: Way::Plain,
            inside: Vec::new(),
            sorted: Vec::new(),
            per_point: Vec::new(),
            #[cfg(feature = "parallel")]
            shards: Vec::new(),
            materials: Vec::new(),
            touched: Vec::new(),
            exit: Vec::new(),
            live: Vec::new(),
            filtering: true,
            touches: Vec::new(),
            touched_now: Vec::new(),
            touched_listed: false,
            sliding: Sliding::default(),
            log: ContactLog::default(),
            pairs: Vec::new(),
            asleep: SleepMask::default(),
            disturbed: Vec::new(),
            joined: Vec::new(),
            near: Vec::new(),
            edits: EditLog::default(),
            held_mark: Vec::new(),
        }
    }
}

impl Bodies {
    /// No bodies.
    pub fn new() -> Self {
        Self::default()
    }

    /// The same stage with contact margin `margin` (m, >= 0, default 0.01 m): how far
    /// beyond their reach a point and an edge may be at the start of a step and still be
    /// tested during it.
    pub fn with_margin(mut self, margin: f32) -> Result<Self, CollideError> {
        self.margin = check_distance("contact margin", margin)?;
        self.kept.forget();
        Ok(self)
    }

    /// The same stage with skin `skin` (m, >= 0, default [`DEFAULT_SKIN`]): the least
    /// contact distance, so that points of no radius still meet an edge before they are
    /// on it.
    pub fn with_skin(mut self, skin: f32) -> Result<Self, CollideError> {
        self.skin = check_distance("contact skin", skin)?;
        self.kept.forget();
        Ok(self)
    }

    /// The same stage with push speed `speed` (m/s, > 0, default [`DEFAULT_PUSH_SPEED`]):
    /// how fast a point found deep inside a body is moved out of it. Deeper than a substep
    /// of that speed, it takes several substeps to leave, so that leaving does not fling it
    /// (or the body) apart; Box2D caps its push-out the same way.
    pub fn with_push_speed(mut self, speed: f32) -> Result<Self, CollideError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(CollideError::InvalidPushSpeed(speed));
        }
        self.push_speed = speed;
        Ok(self)
    }

    /// The number of bodies.
    pub fn len(&self) -> usize {
        self.outline.len()
    }

    /// Whether there are no bodies.
    pub fn is_empty(&self) -> bool {
        self.outline.is_empty()
    }

    /// Adds a body over `points` (indices into `storage`, in outline order; a closed ring
    /// counter-clockwise) with `material`, and returns its index. It does not collide with
    /// itself until [`set_self_collision`](Self::set_self_collision) says so.
    ///
    /// Rejected, with nothing added: an index out of range, a point named twice or already
    /// in another body, fewer points than the outline needs (3 closed, 2 open, 1), or a
    /// closed ring without positive area.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        storage: &S,
        outline: Outline,
        points: impl IntoIterator<Item = usize>,
        material: Material,
    ) -> Result<usize, CollideError> {
        let len = storage.len();
        let first = self.members.len();
        let body = self.outline.len() as u32;
        if self.body_of.len() < len {
            self.body_of.resize(len, NONE);
            self.slot.resize(len, 0);
        }
        let checked = (|| {
            for index in points {
                if index >= len {
                    return Err(CollideError::PointOutOfRange { index, len });
                }
                // Marked as it is taken, so a point named twice is found at once.
                let held = self.body_of[index];
                if held != NONE {
                    return Err(CollideError::PointInTwoBodies {
                        point: index,
                        body: held as usize,
                    });
                }
                self.body_of[index] = body;
                self.members.push(index as u32);
            }
            let count = self.members.len() - first;
            if count < outline.min_points() {
                return Err(CollideError::BodyTooSmall {
                    outline,
                    points: count,
                });
            }
            if outline == Outline::Closed {
                let s = storage.slices();
                let ring = &self.members[first..];
                let o = ring[0] as usize;
                let rel = |k: usize| {
                    let i = ring[k % ring.len()] as usize;
                    Vec2::new(s.x[i] - s.x[o], s.y[i] - s.y[o])
                };
                let area: f32 = (1..ring.len())
                    .map(|k| cross(rel(k), rel(k + 1)))
                    .sum::<f32>()
                    * 0.5;
                if !(area > 0.0 && area.is_finite()) {
                    return Err(CollideError::NotCounterClockwise(area));
                }
            }
            Ok(())
        })();
        if let Err(e) = checked {
            for &i in &self.members[first..] {
                self.body_of[i as usize] = NONE;
            }
            self.members.truncate(first);
            return Err(e);
        }
        let ring = first..self.members.len();
        let n = ring.len();
        for (k, m) in ring.clone().enumerate() {
            let i = self.members[m] as usize;
            self.body_of[i] = body;
            self.slot[i] = k as u32;
        }
        let edges = match outline {
            Outline::Closed => n,
            Outline::Open => n - 1,
            Outline::Points => n,
        };
        for k in 0..edges {
            let a = self.members[first + k];
            let b = match outline {
                Outline::Points => a,
                _ => self.members[first + (k + 1) % n],
            };
            self.edge_a.push(a);
            self.edge_b.push(b);
            self.edge_body.push(body);
        }
        self.edge_start.push(self.edge_a.len() as u32);
        self.member_start.push(self.members.len() as u32);
        self.outline.push(outline);
        self.material.push(material);
        self.self_collision.push(false);
        self.kept.forget();
        self.edits
            .touch(self.members[ring].iter().map(|&i| i as usize));
        Ok(body as usize)
    }

    fn check(&self, body: usize) -> Result<(), CollideError> {
        if body < self.len() {
            Ok(())
        } else {
            Err(CollideError::BodyOutOfRange {
                index: body,
                len: self.len(),
            })
        }
    }

    fn body_points(&self, body: usize) -> &[u32] {
        &self.members[self.member_start[body] as usize..self.member_start[body + 1] as usize]
    }

    /// The points of body `body`, in outline order.
    pub fn points(&self, body: usize) -> Option<impl ExactSizeIterator<Item = usize> + '_> {
        self.check(body).ok()?;
        Some(self.body_points(body).iter().map(|&i| i as usize))
    }

    /// The outline of body `body`.
    pub fn outline(&self, body: usize) -> Option<Outline> {
        self.outline.get(body).copied()
    }

    /// The body point `point` belongs to, if any.
    pub fn body_of(&self, point: usize) -> Option<usize> {
        self.body_of
            .get(point)
            .filter(|&&b| b != NONE)
            .map(|&b| b as usize)
    }

    /// The material of body `body`.
    pub fn material(&self, body: usize) -> Option<&Material> {
        self.material.get(body)
    }

    /// Replaces the material of body `body`.
    pub fn set_material(&mut self, body: usize, material: Material) -> Result<(), CollideError> {
        self.check(body)?;
        self.material[body] = material;
        self.touch(body);
        Ok(())
    }

    /// Whether body `body` collides with itself.
    pub fn self_collision(&self, body: usize) -> Option<bool> {
        self.self_collision.get(body).copied()
    }

    /// Makes body `body` collide with itself, or stop: a rope that must not pass through
    /// its own coils, a cloth that must not fold through itself. Its points meet its edges
    /// except those of their own neighbours on the outline (the edges that share a point
    /// with the point before, the point itself or the point after); a `Points` body's
    /// points meet each other. A rope's links should be longer than twice its points'
    /// radius, or its straight neighbours touch at rest.
    pub fn set_self_collision(&mut self, body: usize, on: bool) -> Result<(), CollideError> {
        self.check(body)?;
        self.self_collision[body] = on;
        self.kept.forget();
        self.touch(body);
        Ok(())
    }

    fn touch(&mut self, body: usize) {
        let r = self.member_start[body] as usize..self.member_start[body + 1] as usize;
        self.edits
            .touch(self.members[r].iter().map(|&i| i as usize));
    }

    /// Whether `p` (m) is inside closed body `body` in `storage`, by ray crossing; `None`
    /// for a body that is not closed or does not exist, or points out of range.
    pub fn contains<S: PointStorage + ?Sized>(
        &self,
        storage: &S,
        body: usize,
        p: Vec2,
    ) -> Option<bool> {
        if self.outline.get(body) != Some(&Outline::Closed) {
            return None;
        }
        let s = storage.slices();
        let ring = self.body_points(body);
        if ring.iter().any(|&i| i as usize >= s.len()) {
            return None;
        }
        Some(crosses_odd(ring.len(), |k| {
            let i = ring[k] as usize;
            Vec2::new(s.x[i] - p.x, s.y[i] - p.y)
        }))
    }

    /// Every point's contacts with other bodies (and its own, colliding with itself)
    /// during the last step, one entry per point and body (the deepest, with the sum of
    /// the forces), sorted by point then body. [`Contact::collider`] is the index of the
    /// body whose edge the point met; the normal points from that edge to the point. A
    /// sleeping point keeps the contacts it had when it fell asleep.
    pub fn contacts(&self) -> Contacts<'_> {
        self.log.all()
    }

    /// The contacts of point `point` during the last step, by body.
    pub fn contacts_of(&self, point: usize) -> &[Contact] {
        self.log.of(point as u32)
    }

    /// The contacts of other bodies' points with the edges of body `body` during the last
    /// step, by point.
    pub fn contacts_with(&self, body: usize) -> impl Iterator<Item = &Contact> + '_ {
        self.log.with(body as u32)
    }

    /// The pairs of bodies that touched during the last step, each once (`first <
    /// second`; a body touching itself is `first == second`), with the force between
    /// them, sorted.
    pub fn touching(&self) -> &[Touching] {
        &self.pairs
    }

    // ----- the step, in parts ---------------------------------------------------------

    /// Finds the step's candidate pairs, at the first substep: every point and edge that
    /// may touch before the step ends, at the speeds they have now.
    fn find_candidates(&mut self, p: &PointsMut<'_>, ctx: &StepContext) {
        self.candidates.clear();
        self.disturbed.clear();
        // Each point's box: the ground its disc sweeps from the start of this substep to
        // the end of the step, at its speed now.
        self.boxes.clear();
        self.boxes.resize(p.len(), (Vec2::zeros(), Vec2::zeros()));
        let steps = (ctx.substeps - ctx.substep) as f32;
        let mut total = 0.0f32;
        for &i in &self.members {
            let i = i as usize;
            let (d, r) = (p.displacement(i), p.radius(i));
            let centre = p.position(i) + d * (0.5 * steps - 1.0);
            let half = Vec2::new(r + 0.5 * steps * d.x.abs(), r + 0.5 * steps * d.y.abs());
            self.boxes[i] = (centre, half);
            total += half.x + half.y;
        }
        let mut longest = 0.0f32;
        for (a, b) in self.edge_a.iter().zip(&self.edge_b) {
            longest = longest.max(p.offset(*a as usize, *b as usize).norm());
        }
        // Cells an edge and a mean box wide, so a query covers two or three cells a side; a
        // box more than twice the mean is kept apart.
        let slack = self.margin + self.skin;
        let mean = 0.5 * total / self.members.len().max(1) as f32;
        let widest = 2.0 * mean + slack;
        let cell = longest + 2.0 * mean + slack;
        self.grid.clear();
        for &i in &self.members {
            let (centre, half) = self.boxes[i as usize];
            self.grid.enter(i, centre, half);
        }
        self.grid.build(
            if cell.is_finite() && cell > 0.0 {
                cell
            } else {
                1.0
            },
            widest,
        );

        let wider = KEPT_WIDER * mean;
        let kept = self.kept.extra > 0.0;
        let test = if kept { self.kept.extra } else { wider };
        let moved = self
            .kept
            .moved(p, &self.members, steps, test, &mut self.moved);
        let few = |n: usize| n * KEPT_MOVED <= self.members.len();
        let can_keep = wider.is_finite() && wider > 0.0;
        self.way = match moved {
            Some(n) if kept && few(n) => Way::Kept(n),
            // Pairs that did not last a step: the points move too fast to keep any.
            Some(_) if kept && self.kept.young => Way::Plain,
            Some(_) if kept && can_keep => Way::Wide,
            // Calm since the step before, which kept none.
            Some(n) if !kept && few(n) && can_keep => Way::Wide,
            _ => Way::Plain,
        };
        let mut found = std::mem::take(&mut self.candidates);
        match self.way {
            Way::Plain => self.query_edges(p, ctx, steps, None, &mut found),
            Way::Wide => self.query_edges(p, ctx, steps, Some(wider), &mut found),
            Way::Kept(0) => self.keep_reaching(p, steps, None, &mut found),
            Way::Kept(_) => {
                // The kept pairs of points that stayed, and the pairs of those that moved
                // found afresh, merged in order of edge.
                let mut kept = std::mem::take(&mut self.sorted);
                kept.clear();
                self.keep_reaching(p, steps, Some(&self.moved), &mut kept);
                let mut again = std::mem::take(&mut self.again);
                again.clear();
                self.query_moved(p, steps, &mut again);
                again.sort_unstable_by_key(|c| c.edge);
                merge_by_key(&kept, &again, |c| c.edge, &mut found);
                (self.sorted, self.again) = (kept, again);
            }
        }
        if let Way::Kept(_) = self.way {
            self.kept.young = false;
        }
        // In order of edge, so within a point the pairs are in order of edge already: a
        // counting sort by point leaves them sorted by point and edge.
        sort_by_point(&mut found, &mut self.sorted, &mut self.per_point, p.len());
        self.candidates = found;
        if self.asleep.any() {
            self.drop_sleeping();
        }
        self.find_inside(p);
    }

    /// The pairs of the kept wider query that the step's own query would find, in order
    /// of edge; with `moved`, only those none of whose points moved too far.
    fn keep_reaching(
        &self,
        p: &PointsMut<'_>,
        steps: f32,
        moved: Option<&[bool]>,
        out: &mut Vec<Candidate>,
    ) {
        let pairs = &self.kept.pairs;
        let mut k = 0;
        while k < pairs.len() {
            let e = pairs[k].edge as usize;
            let run = k..k + pairs[k..]
                .iter()
                .take_while(|c| c.edge as usize == e)
                .count();
            k = run.end;
            let (a, b) = (self.edge_a[e] as usize, self.edge_b[e] as usize);
            if moved.is_some_and(|m| m[a] || m[b]) {
                continue;
            }
            let q = self.edge_query(p, e, 0.0);
            for &c in &pairs[run] {
                let i = c.point as usize;
                if !moved.is_some_and(|m| m[i]) && self.meets(p, i, &q, steps) {
                    out.push(c);
                }
            }
        }
    }

    /// Whether the step's query of the edge of `q` finds point `i` (admitted by the
    /// edge's rule): its box overlaps the query's, it is not pinned to a pinned edge, and
    /// it is within reach.
    #[inline(always)]
    fn meets(&self, p: &PointsMut<'_>, i: usize, q: &EdgeQuery, steps: f32) -> bool {
        let (at, half) = self.boxes[i];
        grid::overlaps(at, half, q.lo, q.hi)
            && !(q.pinned && p.inv_mass(i) <= 0.0)
            && q.reaches(p, i, steps, 0.0)
    }

    /// The step's candidates that have a point the kept pairs no longer answer for
    /// (`self.moved`), found in the grid: each edge with such an end queried whole, and
    /// each such point against the other edges near it, found by their first ends.
    fn query_moved(&self, p: &PointsMut<'_>, steps: f32, out: &mut Vec<Candidate>) {
        let moved = &self.moved;
        let (body_of, slot, outlines) = (&self.body_of, &self.slot, &self.outline);
        // How far an edge's query box reaches past its first end's box, at most.
        let mut span = Vec2::zeros();
        for (e, (&a, &b)) in self.edge_a.iter().zip(&self.edge_b).enumerate() {
            let ((ca, ha), (cb, hb)) = (self.boxes[a as usize], self.boxes[b as usize]);
            // Coordinate by coordinate with `f32::max`, which passes over a NaN box.
            let (hi, lo) = (((cb + hb) - (ca + ha)).abs(), ((cb - hb) - (ca - ha)).abs());
            span = Vec2::new(span.x.max(hi.x).max(lo.x), span.y.max(hi.y).max(lo.y));
            if moved[a as usize] || moved[b as usize] {
                let q = self.edge_query(p, e, 0.0);
                let rule = self.rule(e);
                self.grid.query(q.lo, q.hi, |entry| {
                    let i = entry.item as usize;
                    if rule.admits(i, body_of, slot, outlines) && self.meets(p, i, &q, steps) {
                        out.push(Candidate {
                            point: i as u32,
                            edge: e as u32,
                            body: rule.body,
                        });
                    }
                });
            }
        }
        let slack = self.margin + self.skin;
        for &i in &self.members {
            let i = i as usize;
            if !moved[i] {
                continue;
            }
            let (at, half) = self.boxes[i];
            // With room for the round-off of the boxes' sums.
            let far = at.x.abs().max(at.y.abs()) + half.x.max(half.y);
            let grow = (span + Vec2::new(slack, slack)) * 1.001 + Vec2::repeat(far * 1e-6);
            self.grid
                .query(at - half - grow, at + half + grow, |entry| {
                    // The edge this point is the first end of, if its ends stayed.
                    let j = entry.item as usize;
                    let body = body_of[j] as usize;
                    let e = (self.edge_start[body] + slot[j]) as usize;
                    if e >= self.edge_start[body + 1] as usize {
                        return;
                    }
                    let (a, b) = (self.edge_a[e] as usize, self.edge_b[e] as usize);
                    if moved[a] || moved[b] {
                        return;
                    }
                    let rule = self.rule(e);
                    if rule.admits(i, body_of, slot, outlines)
                        && self.meets(p, i, &self.edge_query(p, e, 0.0), steps)
                    {
                        out.push(Candidate {
                            point: i as u32,
                            edge: e as u32,
                            body: rule.body,
                        });
                    }
                });
        }
    }

    /// Queries every edge for the step's candidates, into `found` in order of edge, and
    /// notes where the points are. With `wider` (m), keeps the pairs of a query that much
    /// wider too.
    fn query_edges(
        &mut self,
        p: &PointsMut<'_>,
        ctx: &StepContext,
        steps: f32,
        wider: Option<f32>,
        found: &mut Vec<Candidate>,
    ) {
        #[cfg(not(feature = "parallel"))]
        let _ = ctx;
        let mut kept = std::mem::take(&mut self.kept.pairs);
        kept.clear();
        let edges = self.edge_a.len();
        #[cfg(feature = "parallel")]
        if ctx.threads > 1 && edges >= PARALLEL_MIN_EDGES {
            // The edges in as many runs as threads, each run's pairs in lists of its own,
            // joined in order: the same bits on any number of threads.
            use rayon::prelude::*;
            let threads = ctx.threads as usize;
            let mut shards = std::mem::take(&mut self.shards);
            shards.resize_with(threads, Default::default);
            let per = edges.div_ceil(threads);
            let this = &*self;
            shards
                .par_iter_mut()
                .enumerate()
                .for_each(|(m, (wide, exact))| {
                    wide.clear();
                    exact.clear();
                    for e in (m * per).min(edges)..((m + 1) * per).min(edges) {
                        this.query_edge(p, e, steps, wider, wide, exact);
                    }
                });
            for (wide, exact) in &shards {
                kept.extend_from_slice(wide);
                found.extend_from_slice(exact);
            }
            self.shards = shards;
        } else {
            for e in 0..edges {
                self.query_edge(p, e, steps, wider, &mut kept, found);
            }
        }
        #[cfg(not(feature = "parallel"))]
        for e in 0..edges {
            self.query_edge(p, e, steps, wider, &mut kept, found);
        }
        self.kept.pairs = kept;
        self.kept
            .remember(p, &self.members, steps, wider.unwrap_or(0.0));
    }

    /// Adds to `found` the points the step's query of edge `e` finds, `steps` substeps
    /// before the step ends, and with `wider` (m) to `kept` every point that may come
    /// within that of touching it, whatever the pins.
    #[inline]
    fn query_edge(
        &self,
        p: &PointsMut<'_>,
        e: usize,
        steps: f32,
        wider: Option<f32>,
        kept: &mut Vec<Candidate>,
        found: &mut Vec<Candidate>,
    ) {
        let exact = self.edge_query(p, e, 0.0);
        let wide = wider.map(|w| (self.edge_query(p, e, w), w));
        let rule = self.rule(e);
        let (body_of, slot, outlines) = (&self.body_of, &self.slot, &self.outline);
        let (lo, hi) = wide
            .as_ref()
            .map_or((exact.lo, exact.hi), |(q, _)| (q.lo, q.hi));
        self.grid.query(lo, hi, |entry| {
            let i = entry.item as usize;
            if !rule.admits(i, body_of, slot, outlines) {
                return;
            }
            let c = Candidate {
                point: i as u32,
                edge: e as u32,
                body: rule.body,
            };
            if let Some((q, w)) = &wide {
                if !q.reaches(p, i, steps, *w) {
                    return;
                }
                kept.push(c);
            }
            if self.meets(p, i, &exact, steps) {
                found.push(c);
            }
        });
    }

    /// What a query of edge `e` reads of it, its box grown by `wider` (m) on every side.
    #[inline(always)]
    fn edge_query(&self, p: &PointsMut<'_>, e: usize, wider: f32) -> EdgeQuery {
        let slack = self.margin + self.skin;
        let (a, b) = (self.edge_a[e] as usize, self.edge_b[e] as usize);
        let ((ca, ha), (cb, hb)) = (self.boxes[a], self.boxes[b]);
        let s = Vec2::new(slack + wider, slack + wider);
        let ab = p.offset(a, b);
        EdgeQuery {
            a,
            lo: (ca - ha).inf(&(cb - hb)) - s,
            hi: (ca + ha).sup(&(cb + hb)) + s,
            ab,
            da: p.displacement(a),
            db: p.displacement(b),
            ab2: ab.norm_squared(),
            ra: p.radius(a).max(p.radius(b)),
            slack,
            pinned: p.inv_mass(a) <= 0.0 && p.inv_mass(b) <= 0.0,
        }
    }

    /// Which points edge `e` may meet.
    fn rule(&self, e: usize) -> Rule {
        let body = self.edge_body[e];
        let b = body as usize;
        let first = self.edge_start[b];
        let ring = self.member_start[b + 1] - self.member_start[b];
        Rule {
            body,
            a: self.edge_a[e],
            b: self.edge_b[e],
            outline: self.outline[b],
            own: self.self_collision[b],
            slot: e as u32 - first,
            ring,
        }
    }

    /// Gives every point inside a closed body, with none of its edges among its
    /// candidates, the body's nearest edge.
    fn find_inside(&mut self, p: &PointsMut<'_>) {
        self.inside.clear();
        for body in 0..self.len() {
            if self.outline[body] != Outline::Closed {
                continue;
            }
            let ring = &self.members
                [self.member_start[body] as usize..self.member_start[body + 1] as usize];
            let o = ring[0] as usize;
            let origin = p.position(o);
            let (mut lo, mut hi) = (Vec2::zeros(), Vec2::zeros());
            for &i in ring {
                let r = p.offset(o, i as usize);
                lo = lo.inf(&r);
                hi = hi.sup(&r);
            }
            let candidates = &self.candidates;
            let inside = &mut self.inside;
            let (edge_a, edge_b) = (&self.edge_a, &self.edge_b);
            self.grid.query(origin + lo, origin + hi, |entry| {
                let i = entry.item as usize;
                let r = p.offset(o, i);
                if self.body_of[i] == body as u32
                    || r.x < lo.x
                    || r.y < lo.y
                    || r.x > hi.x
                    || r.y > hi.y
                {
                    return;
                }
                // A point with a side of the body within its contact radius is met by that
                // side; one deeper in than that, or with no side in reach, is looked at.
                let from = candidates.partition_point(|c| c.point < i as u32);
                let handled = candidates[from..]
                    .iter()
                    .take_while(|c| c.point == i as u32)
                    .filter(|c| c.body == body as u32)
                    .any(|c| {
                        let (a, b) = (
                            edge_a[c.edge as usize] as usize,
                            edge_b[c.edge as usize] as usize,
                        );
                        let pr = probe(p, i, a, b);
                        let radius = p.radius(i) + p.radius(a).max(p.radius(b));
                        pr.outward().is_none_or(|n| pr.delta.dot(&n) > -radius)
                    });
                if handled || !crosses_odd(ring.len(), |k| p.offset(i, ring[k] as usize)) {
                    return;
                }
                // Inside, and far from every side: its nearest side is its way out.
                let edges = self.edge_start[body] as usize..self.edge_start[body + 1] as usize;
                let nearest = edges
                    .map(|e| {
                        let d = probe(p, i, self.edge_a[e] as usize, self.edge_b[e] as usize).dist2;
                        (d, e)
                    })
                    .min_by(|x, y| x.0.total_cmp(&y.0))
                    .map(|(_, e)| e);
                if let Some(e) = nearest {
                    inside.push(Candidate {
                        point: i as u32,
                        edge: e as u32,
                        body: body as u32,
                    });
                }
            });
        }
        self.exit.clear();
        if !self.inside.is_empty() {
            self.candidates.extend_from_slice(&self.inside);
            self.candidates.sort_unstable_by_key(|c| (c.point, c.edge));
            self.candidates.dedup();
        }
        self.exit.resize(self.candidates.len(), false);
        for c in &self.inside {
            let key = (c.point, c.edge);
            if let Ok(j) = self
                .candidates
                .binary_search_by_key(&key, |c| (c.point, c.edge))
            {
                self.exit[j] = true;
            }
        }
    }

    /// With some points asleep: drops the candidates whose points all sleep, and notes the
    /// sleeping points an awake one reaches, to wake them.
    fn drop_sleeping(&mut self) {
        let (asleep, a, b) = (&self.asleep, &self.edge_a, &self.edge_b);
        let disturbed = &mut self.disturbed;
        self.candidates.retain(|c| {
            let ends = [c.point, a[c.edge as usize], b[c.edge as usize]];
            let sleeping = ends.map(|i| asleep.point(i as usize));
            if sleeping.iter().all(|&s| s) {
                return false;
            }
            if sleeping.iter().any(|&s| s) {
                disturbed.extend(ends.iter().zip(sleeping).filter(|e| e.1).map(|e| *e.0));
            }
            true
        });
    }

    /// Starts every candidate's contact afresh for a substep (its state is made when it
    /// first touches, in [`Bodies::resolve`]), and lists those that may touch during it.
    ///
    /// Whether a candidate may is a probe of its points, as dear as an iteration's test of
    /// it. The first substep of a step asks it of each candidate; when 7 in 8 or more may,
    /// the rest of the step takes them all without asking, and keeps their records from
    /// substep to substep. A candidate that does not touch moves no point, so that changes
    /// only the cost, but for a candidate the probe would have dropped and the iterations
    /// brought into contact after all, which is now met. In the settled pile of
    /// `examples/pile` some 5,080 of 5,083 candidates may at every substep, counted on a
    /// scratch build (the candidates are the contacts and their neighbouring sides).
    fn reset_touches(&mut self, p: &PointsMut<'_>, first: bool) {
        let filter = first || self.filtering;
        if first {
            self.materials.clear();
            for c in &self.candidates {
                let own = self.body_of[c.point as usize] as usize;
                self.materials
                    .push(self.material[own].combine(&self.material[c.body as usize]));
            }
            self.touched.clear();
            self.touched.resize(self.candidates.len(), false);
        }
        if !filter && self.live.len() == self.candidates.len() {
            // Every candidate live already, as the substep before left them: each one's
            // contact starts afresh in place. Its state is made when it first touches.
            for l in &mut self.live {
                if l.outline == Outline::Open {
                    let (i, a, b) = l.ends();
                    l.side = start_side(p, l.outline, i, a, b);
                }
                l.touched = false;
            }
            return;
        }
        self.live.clear();
        for j in 0..self.candidates.len() {
            let c = self.candidates[j];
            let (i, a, b) = self.ends(j);
            let outline = self.outline[c.body as usize];
            let side = start_side(p, outline, i, a, b);
            let mut live = Live {
                j: j as u32,
                i: c.point,
                a: a as u32,
                b: b as u32,
                outline,
                exit: self.exit[j],
                touched: false,
                side,
                w: [0.0; 3],
                r: [p.radius(i), p.radius(a), p.radius(b)],
                t: 0.0,
            };
            // The live candidates: those that may touch, and every way out of a body.
            if !(live.exit || !filter || self.may_touch(p, &live)) {
                continue;
            }
            live.w = [i, a, b].map(|k| self.weight(p, k));
            self.live.push(live);
        }
        // A slot of contact state for each live candidate, made when it first touches
        // (`Bodies::resolve`); until then no pass reads it.
        if self.touches.len() < self.live.len() {
            self.touches
                .resize(self.live.len(), Touch::new(0, 0, 0.0, false));
        }
        if first {
            self.filtering = self.live.len() * 8 < self.candidates.len() * 7;
        }
    }

    /// Lists the live contacts that touched in this substep, in order, if the substep's
    /// iterations have not been listed yet.
    fn list_touched(&mut self) {
        if !self.touched_listed {
            self.touched_now.clear();
            let touched = self.live.iter().enumerate().filter(|(_, l)| l.touched);
            self.touched_now.extend(touched.map(|(k, _)| k as u32));
            self.touched_listed = true;
        }
    }

    /// Whether candidate `l` may touch during this substep: the points are where the
    /// substep's motion takes them, so it may if they are within the contact radius and
    /// the margin of each other, or the point is behind the edge.
    fn may_touch(&self, p: &PointsMut<'_>, l: &Live) -> bool {
        let (i, a, b) = l.ends();
        let pr = probe(p, i, a, b);
        let di = p.displacement(i);
        let closing2 = (di - p.displacement(a))
            .norm_squared()
            .max((di - p.displacement(b)).norm_squared());
        let reach = self.contact_radius(l, pr.t) + closing2.sqrt() + self.margin;
        if pr.dist2 < reach * reach {
            return true;
        }
        let lined = pr.l2 > f32::MIN_POSITIVE;
        match l.outline {
            Outline::Closed => lined && pr.within_line(1.0, reach),
            Outline::Open => lined && pr.interior() && pr.within_line(l.side, reach),
            Outline::Points => false,
        }
    }

    /// The inverse mass the solver gives point `i`: none while it sleeps.
    #[inline]
    fn weight(&self, p: &PointsMut<'_>, i: usize) -> f32 {
        if self.asleep.point(i) {
            0.0
        } else {
            p.inv_mass(i)
        }
    }

    /// Resolves live candidate `k` as a contact of `normal` and `depth` at edge parameter
    /// `t`, shared among its three points by inverse mass.
    #[inline]
    fn resolve(
        &mut self,
        p: &mut PointsMut<'_>,
        k: usize,
        normal: Vec2,
        depth: f32,
        t: f32,
        inv_dt: f32,
    ) {
        let l = &mut self.live[k];
        l.t = t;
        let (i, a, b) = l.ends();
        let [wi, wa, wb] = l.w;
        let material = &self.materials[l.j as usize];
        let (sa, sb) = (1.0 - t, t);
        let w = wi + wa * sa * sa + wb * sb * sb;
        let touch = &mut self.touches[k];
        if !l.touched {
            // The first touch of the substep: its contact starts afresh.
            let edge = self.candidates[l.j as usize].edge;
            *touch = Touch::new(l.i, edge, 0.0, self.sliding.get(i));
        }
        if w <= 0.0 {
            touch.clear();
            return;
        }
        // The three points' displacements, checked in range once.
        let parts = p.parts();
        let n = parts.disp_x.len();
        let (dx, dy) = (&mut parts.disp_x[..n], &mut parts.disp_y[..n]);
        assert!(i < n && a < n && b < n, "a contact's point out of range");
        let at = |dx: &[f32], dy: &[f32], k: usize| Vec2::new(dx[k], dy[k]);
        let rel = at(dx, dy, i) - (at(dx, dy, a) * sa + at(dx, dy, b) * sb);
        touch.weight = w;
        touch.record(normal, depth, normal.dot(&rel), inv_dt);
        l.touched = touch.touched();
        if depth > 0.0 {
            let fix = touch.correction(normal, depth, rel, material) / w;
            let mut translate = |k: usize, d: Vec2| {
                dx[k] += d.x;
                dy[k] += d.y;
            };
            translate(i, fix * wi);
            if a == b {
                translate(a, fix * -wa);
            } else {
                translate(a, fix * (-wa * sa));
                translate(b, fix * (-wb * sb));
            }
        }
    }

    /// Live candidate `k`'s contact found and resolved, in one iteration.
    #[inline]
    fn solve_contact(&mut self, points: &mut PointsMut<'_>, k: usize, ctx: &StepContext) {
        let l = self.live[k];
        match self.meet(&*points, &l) {
            Some((normal, mut depth, t)) => {
                if l.exit {
                    // Out of a body at no more than the push speed.
                    depth = depth.min(self.push_speed * ctx.dt / ctx.iterations as f32);
                }
                self.resolve(points, k, normal, depth, t, ctx.inv_dt)
            }
            None if l.touched => self.touches[k].clear(),
            None => {}
        }
    }

    /// The contact distance of live candidate `l` at edge parameter `t` (m).
    #[inline]
    fn contact_radius(&self, l: &Live, t: f32) -> f32 {
        (l.r[0] + l.r[1] * (1.0 - t) + l.r[2] * t).max(self.skin)
    }

    /// The contact of live candidate `l` now: its normal, depth (> 0 when penetrating) and
    /// edge parameter, or `None` when the point is clear of the edge.
    ///
    /// A side of a closed body is one-sided: a point over its middle is pushed out along
    /// its outward normal, from in front or from less than the contact radius behind (from
    /// anywhere behind when the side is the point's way out); at a corner it is pushed away from the
    /// corner if outside the side's line, and left to the next side if behind it, unless
    /// this side is its way out. An open edge keeps the point on the side it began the
    /// substep on; a loose point is a disc.
    #[inline(always)]
    fn meet(&self, g: &impl Geometry, l: &Live) -> Option<(Vec2, f32, f32)> {
        let (i, a, b) = l.ends();
        let pr = probe(g, i, a, b);
        let radius = self.contact_radius(l, pr.t);
        let outline = l.outline;
        if outline == Outline::Closed && !l.exit && pr.dist2 > radius * radius * CLEAR {
            // Clear of a side that is not the way out, which meets only what lies within
            // the contact radius of it: most candidates, most of the time.
            return None;
        }
        let interior = pr.interior();
        if outline != Outline::Points
            && let Some(n) = pr.outward()
        {
            let side = l.side;
            let s = side * pr.delta.dot(&n);
            if interior {
                // Far behind a closed side that is not the way out is outside the body,
                // past a thin part of it: that side must not pull the point through.
                let near = s < radius && (outline == Outline::Open || l.exit || s > -radius);
                return near.then_some((n * side, radius - s, pr.t));
            }
            if outline == Outline::Closed && s < 0.0 {
                // Behind the side's line, past its end: inside near the corner.
                return l.exit.then(|| {
                    let out = try_normalize(-pr.delta).unwrap_or(n);
                    (out, radius + pr.dist(), pr.t)
                });
            }
        }
        if pr.dist2 >= radius * radius {
            return None;
        }
        let dist = pr.dist();
        let normal = try_normalize(pr.delta)
            .or_else(|| pr.outward().map(|n| n * l.side))
            .unwrap_or(Vec2::new(0.0, 1.0));
        Some((normal, radius - dist, pr.t))
    }

    /// The deepest penetration among the live candidates now, in m.
    fn deepest(&self, g: &impl Geometry) -> f32 {
        self.live
            .iter()
            .filter_map(|l| self.meet(g, l))
            .fold(0.0f32, |worst, (_, depth, _)| worst.max(depth))
    }

    /// The pairs of bodies that touched, from the log, at the end of a step.
    fn list_touching(&mut self) {
        self.pairs.clear();
        for c in self.log.all() {
            let (x, y) = (self.body_of[c.point as usize], c.collider);
            self.pairs.push(Touching {
                first: x.min(y),
                second: x.max(y),
                force: c.force,
                contacts: 1,
            });
        }
        self.pairs.sort_unstable_by_key(|t| (t.first, t.second));
        self.pairs.dedup_by(|later, kept| {
            let same = (later.first, later.second) == (kept.first, kept.second);
            if same {
                kept.force += later.force;
                kept.contacts += later.contacts;
            }
            same
        });
    }

    /// The point that stands for point `i` in the couplings: its body's first point, or
    /// itself if it is loose.
    fn representative(&self, i: u32) -> u32 {
        let b = self.body_of[i as usize] as usize;
        if self.outline[b] == Outline::Points {
            i
        } else {
            self.members[self.member_start[b] as usize]
        }
    }
}

/// What a query of one edge reads of it, once for all the points it looks at.
struct EdgeQuery {
    a: usize,
    /// The box the query covers.
    lo: Vec2,
    hi: Vec2,
    /// `b - a`, its length squared, the ends' displacements this substep, the larger
    /// radius of the two, and the stage's margin and skin (m).
    ab: Vec2,
    ab2: f32,
    da: Vec2,
    db: Vec2,
    ra: f32,
    slack: f32,
    /// Whether both ends are pinned.
    pinned: bool,
}

impl EdgeQuery {
    /// Whether point `i` is close enough to touch the edge before the step ends, `steps`
    /// substeps from now, at the speed it closes on the edge's ends, with `wider` (m) to
    /// spare.
    #[inline(always)]
    fn reaches(&self, p: &PointsMut<'_>, i: usize, steps: f32, wider: f32) -> bool {
        let ap = p.offset(self.a, i);
        let t = if self.ab2 > 0.0 {
            (ap.dot(&self.ab) / self.ab2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let di = p.displacement(i);
        let closing = (di - self.da)
            .norm_squared()
            .max((di - self.db).norm_squared());
        let reach = p.radius(i) + self.ra + closing.sqrt() * steps + (self.slack + wider);
        (ap - self.ab * t).norm_squared() <= reach * reach
    }
}

/// How much wider than the step's own the kept query is: this many times the points'
/// mean box (half its width), at rest half again a point's radius.
const KEPT_WIDER: f32 = 1.5;

/// The kept pairs are found again once more than one point in this many has moved too
/// far for them.
const KEPT_MOVED: usize = 8;

/// How a step found its candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Way {
    /// Each edge queried in the grid, and nothing kept: the points moved too far since
    /// the step before.
    Plain,
    /// Each edge queried in the grid, and the pairs of a wider query kept.
    Wide,
    /// Among the kept pairs, with this many points moved too far for them found in the
    /// grid again.
    Kept(usize),
}

/// The pairs found by a query `extra` (m) wider than a step's own, in every box and every
/// reach, and where the points were then: a step whose points have each moved (their
/// position, their displacement times the substeps left, their radius) less than a third
/// of that since can find its candidates among these pairs instead of in the grid.
///
/// A pair's distance less its reach moves by at most the point's motion and, for each of
/// the edge's three terms (the distance to the segment, the larger radius of the ends,
/// the faster closing on an end), the larger of the two ends' changes in it, which the
/// two ends' motions together bound: a third of the extra for each of the three points
/// keeps it within the extra. A box's face is a bound over one coordinate, which moves
/// by no more than the larger of its ends' motions. So a pair the step's query finds was
/// within `extra` of being found then: it is among the kept pairs, and the step's own
/// test of each kept pair gives exactly the step's candidates, in the same order.
#[derive(Debug, Clone, Default)]
struct Kept {
    /// In order of edge.
    pairs: Vec<Candidate>,
    /// Per point index: its position, displacement and radius then.
    at: Vec<[f32; 5]>,
    steps: f32,
    /// 0 while nothing is kept (`at` is then where the points were at the last step).
    extra: f32,
    /// Whether the pairs were found at the last step.
    young: bool,
}

impl Kept {
    /// Which points have moved more than a third of `extra` (m), less round-off, since
    /// the points were noted for a step as long (`moved`, per point index), and how many;
    /// `None` when they were not.
    fn moved(
        &self,
        p: &PointsMut<'_>,
        members: &[u32],
        steps: f32,
        extra: f32,
        moved: &mut Vec<bool>,
    ) -> Option<usize> {
        if steps != self.steps || self.at.len() != p.len() {
            return None;
        }
        let mut far = 0.0f32;
        for &i in members {
            let q = p.position(i as usize);
            far = far.max(q.x.abs().max(q.y.abs()));
        }
        // A third of the extra, less what round-off could take: a few parts in 10^7 of
        // the distances (a tenth of the third is far more) and of the coordinates.
        let most = 0.3 * extra - far * 1e-6;
        moved.clear();
        moved.resize(p.len(), false);
        let mut count = 0;
        for &i in members {
            let i = i as usize;
            let [x, y, dx, dy, r] = self.at[i];
            let (q, d) = (p.position(i), p.displacement(i));
            let m = (q.x - x).abs()
                + (q.y - y).abs()
                + steps * ((d.x - dx).abs() + (d.y - dy).abs())
                + (p.radius(i) - r).abs();
            // Too far, or not a number.
            if m.is_nan() || m > most {
                moved[i] = true;
                count += 1;
            }
        }
        Some(count)
    }

    /// Notes where the points are, for pairs found by a query `extra` (m) wider (none
    /// kept if 0).
    fn remember(&mut self, p: &PointsMut<'_>, members: &[u32], steps: f32, extra: f32) {
        self.at.clear();
        self.at.resize(p.len(), [0.0; 5]);
        for &i in members {
            let i = i as usize;
            let (q, d) = (p.position(i), p.displacement(i));
            self.at[i] = [q.x, q.y, d.x, d.y, p.radius(i)];
        }
        self.steps = steps;
        self.extra = if extra.is_finite() { extra } else { 0.0 };
        self.young = self.extra > 0.0;
    }

    /// Keeps nothing: the bodies, or which points may meet which edges, changed.
    fn forget(&mut self) {
        self.extra = 0.0;
        self.at.clear();
    }
}

/// Which points an edge may meet.
struct Rule {
    body: u32,
    a: u32,
    b: u32,
    outline: Outline,
    own: bool,
    /// The edge's place on its body's outline, and the outline's length.
    slot: u32,
    ring: u32,
}

impl Rule {
    /// Whether point `i` may meet the edge, given every point's body and place on it and
    /// every body's outline.
    #[inline]
    fn admits(&self, i: usize, body_of: &[u32], slot: &[u32], outlines: &[Outline]) -> bool {
        let (bi, i32_) = (body_of[i], i as u32);
        if i32_ == self.a || i32_ == self.b {
            return false;
        }
        if self.outline == Outline::Points {
            // Two loose points meet once: the lower through the higher's "edge".
            return outlines[bi as usize] == Outline::Points
                && i32_ < self.a
                && (bi != self.body || self.own);
        }
        if bi != self.body {
            return true;
        }
        if !self.own {
            return false;
        }
        // Skip the edges of the point's neighbours: slots slot - 1 ..= slot + 2.
        let s = slot[i];
        let d = if self.outline == Outline::Closed {
            (s + self.ring - self.slot) % self.ring
        } else {
            s.wrapping_sub(self.slot)
        };
        let near = d <= 2
            || (self.outline == Outline::Closed && d == self.ring - 1)
            || (self.outline == Outline::Open && d == u32::MAX);
        !near
    }
}

/// Sorts `pairs`, whose points are below `points` and which are in order of edge within
/// each point, by point and edge: a counting sort by point, stable, through `sorted` and
/// `per_point` (scratch), in time linear in the pairs and the points.
fn sort_by_point(
    pairs: &mut Vec<Candidate>,
    sorted: &mut Vec<Candidate>,
    per_point: &mut Vec<u32>,
    points: usize,
) {
    per_point.clear();
    per_point.resize(points + 1, 0);
    for c in pairs.iter() {
        per_point[c.point as usize + 1] += 1;
    }
    for k in 1..per_point.len() {
        per_point[k] += per_point[k - 1];
    }
    sorted.clear();
    sorted.resize(
        pairs.len(),
        Candidate {
            point: 0,
            edge: 0,
            body: 0,
        },
    );
    for &c in pairs.iter() {
        let at = &mut per_point[c.point as usize];
        sorted[*at as usize] = c;
        *at += 1;
    }
    std::mem::swap(pairs, sorted);
    debug_assert!(pairs.is_sorted_by_key(|c| (c.point, c.edge)));
}

/// The side of the line of open edge `a`-`b` point `i` starts the substep on (+1 or -1);
/// +1 for the other outlines.
#[inline]
fn start_side(p: &PointsMut<'_>, outline: Outline, i: usize, a: usize, b: usize) -> f32 {
    if outline != Outline::Open {
        return 1.0;
    }
    let (ab, ap) = (p.start_offset(a, b), p.start_offset(a, i));
    if ap.x * ab.y - ap.y * ab.x < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Whether a ray from the origin along +x crosses the closed ring of `n` vertices (given
/// relative to the ray's start by `vertex`) an odd number of times.
fn crosses_odd(n: usize, vertex: impl Fn(usize) -> Vec2) -> bool {
    let mut odd = false;
    let mut prev = vertex(n - 1);
    for k in 0..n {
        let v = vertex(k);
        if (v.y > 0.0) != (prev.y > 0.0) {
            // Where the side crosses y = 0.
            let x = prev.x + (v.x - prev.x) * (-prev.y / (v.y - prev.y));
            if x > 0.0 {
                odd = !odd;
            }
        }
        prev = v;
    }
    odd
}

impl Stage for Bodies {
    /// The points of every contact between bodies this substep, with no normal: a body
    /// pressed against another moves with it, and a settling stage leaves its polygon to
    /// the iterations.
    fn held_points(&mut self, held: &mut Vec<Held>) {
        // Each point once, in order: a bit set for each, then the words over the marked
        // range read back, a set bit at a time.
        let mut mark = std::mem::take(&mut self.held_mark);
        mark.resize(self.body_of.len().div_ceil(64), 0);
        let (mut lo, mut hi) = (usize::MAX, 0);
        self.list_touched();
        for &k in &self.touched_now {
            let (i, a, b) = self.live[k as usize].ends();
            for p in [i, a, b] {
                mark[p / 64] |= 1 << (p % 64);
                (lo, hi) = (lo.min(p), hi.max(p));
            }
        }
        for (k, word) in mark.iter_mut().enumerate().take(hi / 64 + 1).skip(lo / 64) {
            let mut bits = std::mem::take(word);
            while bits != 0 {
                held.push(Held {
                    point: (k * 64) as u32 + bits.trailing_zeros(),
                    normal: Vec2::zeros(),
                });
                bits &= bits - 1;
            }
        }
        self.held_mark = mark;
    }

    /// How far points have slid, the contacts and touching pairs of the last step, the pairs of
    /// bodies that met (they share an island) and the sleeping points reached; the bodies
    /// are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.members);
        out.u32s(&self.member_start);
        self.sliding.save_state(out);
        self.log.save_state(out);
        let pairs: Vec<u32> = self
            .pairs
            .iter()
            .flat_map(|p| [p.first, p.second, p.force.to_bits(), p.contacts])
            .collect();
        out.u32s(&pairs);
        let joined: Vec<u32> = self.joined.iter().flat_map(|&(a, b)| [a, b]).collect();
        out.u32s(&joined);
        out.u32s(&self.disturbed);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, points: usize) -> Result<(), CoreError> {
        let bad = |why: &str| CoreError::BadState {
            what: "bodies".into(),
            why: why.into(),
        };
        input.expect_u32s("bodies", &self.members)?;
        input.expect_u32s("bodies", &self.member_start)?;
        let bodies = self.len();
        self.sliding.load_state(input, points)?;
        self.log.load_state(input, points, bodies)?;
        let (mut pairs, mut joined, mut disturbed) = (Vec::new(), Vec::new(), Vec::new());
        let most = bodies.saturating_mul(bodies);
        input.u32s_upto("touching bodies", 4 * most, &mut pairs)?;
        input.u32s_upto(
            "joined bodies",
            2 * points.saturating_mul(points).min(1 << 40),
            &mut joined,
        )?;
        input.u32s_upto("disturbed points", points, &mut disturbed)?;
        let pairs: Vec<Touching> = pairs
            .chunks_exact(4)
            .map(|w| Touching {
                first: w[0],
                second: w[1],
                force: f32::from_bits(w[2]),
                contacts: w[3],
            })
            .collect();
        let joined: Vec<(u32, u32)> = joined.chunks_exact(2).map(|w| (w[0], w[1])).collect();
        let body = |b: u32| (b as usize) < bodies;
        let point = |i: u32| (i as usize) < points;
        if !pairs
            .iter()
            .all(|p| body(p.first) && body(p.second) && p.force.is_finite())
            || !joined.iter().all(|&(a, b)| point(a) && point(b))
            || !joined.windows(2).all(|w| w[0] < w[1])
            || !disturbed.iter().all(|&i| point(i))
        {
            return Err(bad("pairs or points out of range"));
        }
        self.pairs = pairs;
        self.joined = joined;
        self.disturbed = disturbed;
        Ok(())
    }

    fn name(&self) -> &str {
        "bodies"
    }

    fn phase(&self) -> Phase {
        Phase::Contact
    }

    /// Work there is when two bodies could meet, or one could meet itself.
    fn has_work(&self) -> bool {
        self.len() >= 2 || self.self_collision.iter().any(|&s| s)
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        verlet_core::check_indices(
            "bodies",
            self.members.iter().map(|&i| i as usize),
            point_count,
        )
    }

    /// Joins the bodies that touch (each body by its first point; loose points one by
    /// one).
    fn couple(&self, couplings: &mut Couplings) -> bool {
        for &(a, b) in &self.joined {
            couplings.join(a as usize, b as usize);
        }
        true
    }

    fn recouple(&mut self) -> bool {
        let mut grew = false;
        for (j, c) in self.candidates.iter().enumerate() {
            if !self.touched[j] {
                continue;
            }
            let key = self.pair_key(c);
            if self.joined.binary_search(&key).is_err() {
                grew = true;
                break;
            }
        }
        if !grew {
            return false;
        }
        // Joined from now on: every pair near enough to be a candidate, and the pairs of
        // sleeping points, which the step no longer looks at, as they were.
        self.near.clear();
        for c in &self.candidates {
            let key = self.pair_key(c);
            self.near.push(key);
        }
        let asleep = &self.asleep;
        self.near.extend(
            self.joined
                .iter()
                .filter(|(a, b)| asleep.point(*a as usize) && asleep.point(*b as usize)),
        );
        self.near.sort_unstable();
        self.near.dedup();
        std::mem::swap(&mut self.joined, &mut self.near);
        true
    }

    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.asleep.set(sleeping);
        self.log.set_sleeping(&self.asleep);
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn take_disturbed(&mut self, wake: &mut dyn FnMut(usize)) {
        for &i in &self.disturbed {
            wake(i as usize);
        }
        self.disturbed.clear();
    }

    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.log.begin_substep(ctx.substep);
        self.sliding.resize(points.len());
        if self.body_of.len() < points.len() {
            self.body_of.resize(points.len(), NONE);
            self.slot.resize(points.len(), 0);
        }
        self.touched_listed = false;
        let first = ctx.substep == 0 || self.touched.len() != self.candidates.len();
        if first {
            self.find_candidates(points, ctx);
        }
        self.reset_touches(points, first);
    }

    /// The contacts one after another, in order of point, and every other sweep (counted
    /// over the substeps' iterations) the other way round: a sweep always in one order
    /// drives a ring's skin around in that order, as the points it moves first are pushed
    /// again by those it moves after.
    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.touched_listed = false;
        let n = self.live.len();
        let backward = (ctx.substep * ctx.iterations + ctx.iteration) % 2 == 1;
        for step in 0..n {
            self.solve_contact(points, if backward { n - 1 - step } else { step }, ctx);
        }
    }

    fn end_substep(&mut self, v: &mut VelocitiesMut<'_>, ctx: &StepContext) {
        self.list_touched();
        for &k in &self.touched_now {
            let (l, touch) = (&self.live[k as usize], &self.touches[k as usize]);
            let j = l.j as usize;
            self.touched[j] = true;
            let (i, a, b) = l.ends();
            let [wi, wa, wb] = l.w;
            let t = l.t;
            let (sa, sb) = (1.0 - t, t);
            let sum = wi + wa * sa * sa + wb * sb * sb;
            if sum <= 0.0 {
                continue;
            }
            let n = touch.normal();
            let (vi, va, vb) = (v.velocity(i), v.velocity(a), v.velocity(b));
            let vn = n.dot(&(vi - (va * sa + vb * sb)));
            if let Some(dv) = touch.bounce(vn, &self.materials[j]) {
                let fix = n * (dv / sum);
                v.set_velocity(i, vi + fix * wi);
                if a == b {
                    v.set_velocity(a, va - fix * wa);
                } else {
                    v.set_velocity(a, va - fix * (wa * sa));
                    v.set_velocity(b, vb - fix * (wb * sb));
                }
            }
        }
        // What slid and what touched, from the touched contacts alone (the others neither
        // slid nor touched).
        let touched = || self.touched_now.iter().map(|&k| &self.touches[k as usize]);
        self.sliding.update(touched());
        let edge_body = &self.edge_body;
        self.log
            .end_substep(touched(), |e| edge_body[e as usize], ctx.dt, ctx.frame_dt);
        if ctx.substep + 1 == ctx.substeps {
            self.list_touching();
        }
    }

    /// The deepest penetration of a point into another body now, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        Some(self.deepest(points))
    }

    /// The deepest penetration of a point into another body (or its own, colliding with
    /// itself) among the step's candidates, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        Some(self.deepest(points))
    }
}

impl Bodies {
    /// The point of candidate `j` and the two ends of its edge.
    #[inline]
    fn ends(&self, j: usize) -> (usize, usize, usize) {
        let c = self.candidates[j];
        let e = c.edge as usize;
        (
            c.point as usize,
            self.edge_a[e] as usize,
            self.edge_b[e] as usize,
        )
    }

    #[inline]
    fn pair_key(&self, c: &Candidate) -> (u32, u32) {
        let x = self.representative(c.point);
        let y = self.representative(self.edge_a[c.edge as usize]);
        (x.min(y), x.max(y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::math::vec2;
    use verlet_core::{Damping, Mass, Point, Points, integrate};

    /// One step's first substep of `bodies` (predicted at `ctx`, no gravity), and its
    /// candidates beside those a copy that keeps no pairs finds.
    fn kept_and_fresh(
        points: &mut Points,
        bodies: &mut Bodies,
        ctx: &StepContext,
    ) -> (Vec<Candidate>, Vec<Candidate>) {
        integrate::predict(points, ctx.dt, ctx.dt, ctx.gravity, Damping::NONE);
        let mut view = PointsMut::from_slices(points.slices_mut());
        let mut alone = bodies.clone();
        alone.kept.forget();
        alone.begin_substep(&mut view, ctx);
        bodies.begin_substep(&mut view, ctx);
        (bodies.candidates.clone(), alone.candidates.clone())
    }

    /// Two still steps with no candidates: the first has nothing to go by, the second,
    /// calm, keeps the pairs of a query `extra` (m) wider.
    fn keep_pairs(points: &mut Points, bodies: &mut Bodies, ctx: &StepContext, extra: f32) {
        for way in [Way::Plain, Way::Wide] {
            let (kept, alone) = kept_and_fresh(points, bodies, ctx);
            assert!(kept.is_empty() && alone.is_empty(), "{kept:?}");
            assert_eq!(bodies.way, way);
        }
        let kept = bodies.kept.extra;
        assert!((kept - extra).abs() < 1e-6, "{kept}");
    }

    /// The candidates found among the kept pairs, with some points moved too far for them
    /// or none, are those a fresh query finds, in the same order, step after step: rings,
    /// a rope colliding with itself and loose points thrown together, kicked, teleported,
    /// pinned, unpinned and resized as they go.
    #[test]
    fn the_kept_pairs_give_the_candidates_a_fresh_query_gives() {
        let mut next = crate::uniform(11);
        let mut points = Points::new();
        let mut bodies = Bodies::new();
        let m = Material::default();
        // Links that hold the rings' and the rope's shapes, as a distance stage would.
        let mut links = Vec::new();
        for k in 0..12 {
            let c = vec2((k % 4) as f32 * 0.6, (k / 4) as f32 * 0.6);
            let v = -c * 0.1;
            let ring: Vec<usize> = (0..12)
                .map(|j| {
                    let a = j as f32 / 12.0 * std::f32::consts::TAU;
                    let at = c + vec2(a.cos(), a.sin()) * 0.25;
                    points.add(Point::new(at).with_radius(0.02).with_velocity(v))
                })
                .collect::<Result<_, _>>()
                .unwrap();
            for j in 0..12 {
                links.push((ring[j], ring[(j + 1) % 12]));
                links.push((ring[j], ring[(j + 5) % 12]));
            }
            bodies.add(&points, Outline::Closed, ring, m).unwrap();
        }
        let rope: Vec<usize> = (0..20)
            .map(|j| {
                let at = vec2(-0.5 + j as f32 * 0.06, 1.9);
                points.add(
                    Point::new(at)
                        .with_radius(0.02)
                        .with_velocity(vec2(0.0, -1.0)),
                )
            })
            .collect::<Result<_, _>>()
            .unwrap();
        links.extend(rope.windows(2).map(|w| (w[0], w[1])));
        let rope_body = bodies.add(&points, Outline::Open, rope, m).unwrap();
        bodies.set_self_collision(rope_body, true).unwrap();
        for j in 0..10 {
            let i = points
                .add(Point::new(vec2(2.2, j as f32 * 0.1)).with_radius(0.03))
                .unwrap();
            bodies.add(&points, Outline::Points, [i], m).unwrap();
        }
        let n = points.len();
        let links: Vec<(usize, usize, f32)> = links
            .into_iter()
            .map(|(a, b)| {
                let rest = (points.position(b).unwrap() - points.position(a).unwrap()).norm();
                (a, b, rest)
            })
            .collect();

        let (h, substeps) = (1.0 / 240.0, 4);
        let ctx = StepContext::new(h, substeps, 2, vec2(0.0, 0.0));
        let (mut still, mut some, mut wide, mut plain) = (0, 0, 0, 0);
        let damping = Damping::from_rate(3.0).unwrap();
        for step in 0..400 {
            // Kicks, teleports, pins and their release and new radii: many of them for
            // 150 steps, then fewer from a standstill, so that few points move far.
            let wild = step < 150;
            if step == 150 {
                for j in 0..n {
                    points.set_velocity(j, vec2(0.0, 0.0)).unwrap();
                }
            }
            let i = (next() * n as f32) as usize % n;
            match step % 10 {
                1 | 3 => {
                    for _ in 0..if wild { 8 } else { 1 } {
                        let j = (next() * n as f32) as usize % n;
                        let kick = vec2(next() - 0.5, next() - 0.5) * if wild { 4.0 } else { 3.0 };
                        points
                            .set_velocity(j, points.velocity(j).unwrap() + kick)
                            .unwrap();
                    }
                }
                5 if step % 50 == 5 => {
                    let at = points.position(i).unwrap() + vec2(next() - 0.5, next() - 0.5);
                    points.set_position(i, at).unwrap();
                }
                7 => {
                    let mass = if next() < 0.5 {
                        Mass::Pinned
                    } else {
                        Mass::Dynamic(1.0)
                    };
                    points.set_mass(i, mass).unwrap();
                }
                9 => points.set_radius(i, 0.01 + 0.03 * next()).unwrap(),
                _ => {}
            }
            for s in 0..substeps {
                let prev = if step == 0 && s == 0 { 0.0 } else { h };
                integrate::predict(&mut points, h, prev, ctx.gravity, damping);
                let mut view = PointsMut::from_slices(points.slices_mut());
                if s == 0 {
                    let mut alone = bodies.clone();
                    alone.kept.forget();
                    alone.begin_substep(&mut view, &ctx);
                    bodies.begin_substep(&mut view, &ctx);
                    match bodies.way {
                        Way::Kept(0) => still += 1,
                        Way::Kept(_) => some += 1,
                        Way::Wide => wide += 1,
                        Way::Plain => plain += 1,
                    }
                    assert_eq!(bodies.candidates, alone.candidates, "step {step}");
                    assert_eq!(bodies.exit, alone.exit, "step {step}");
                } else {
                    bodies.begin_substep(&mut view, &ctx.at(s, 0));
                }
                for k in 0..2 {
                    for &(a, b, rest) in &links {
                        let (d, w) = (view.offset(a, b), view.inv_mass(a) + view.inv_mass(b));
                        let len = d.norm();
                        if w > 0.0 && len > 0.0 {
                            let fix = d * ((len - rest) / (len * w));
                            view.translate(a, fix * view.inv_mass(a));
                            view.translate(b, fix * -view.inv_mass(b));
                        }
                    }
                    bodies.solve(&mut view, &ctx.at(s, k));
                }
                integrate::commit(&mut points, h);
                let mut v = VelocitiesMut::from_slices(points.slices_mut());
                bodies.end_substep(&mut v, &ctx.at(s, 1));
            }
        }
        // Each way of finding them was taken: all the kept pairs standing (rare here),
        // some points found again, the pairs kept anew, and nothing kept.
        let ways = [still, some, wide, plain];
        assert!(still > 0 && ways[1..].iter().all(|&n| n > 20), "{ways:?}");
    }

    /// Each kind of motion the kept pairs must notice, on two loose points just beyond the
    /// kept query's reach (and thirty more far off, so that the moved points do not send
    /// the stage back to the grid): one speeding up nearly in place (its position moves
    /// by less than the extra, its reach over the substeps by more), one growing, the two
    /// moved towards each other by less than the extra each, and the speed again with a
    /// point far off gone to NaN. Each brings the pair into reach, and each is found.
    #[test]
    fn the_kept_pairs_notice_a_speed_a_radius_and_a_move() {
        let r = 0.02;
        let mut points = Points::new();
        let mut bodies = Bodies::new();
        for k in 0..32 {
            let at = if k < 2 {
                vec2(0.0, 0.0)
            } else {
                vec2(k as f32, 10.0)
            };
            let i = points.add(Point::new(at).with_radius(r)).unwrap();
            bodies
                .add(&points, Outline::Points, [i], Material::default())
                .unwrap();
        }
        let (h, substeps) = (1.0 / 240.0, 4);
        let ctx = StepContext::new(h, substeps, 1, vec2(0.0, 0.0));
        // The kept query reaches a mean box (here the radius) beyond the step's.
        let extra = KEPT_WIDER * r;
        let reach = 2.0 * r + DEFAULT_MARGIN + DEFAULT_SKIN;
        points
            .set_position(1, vec2(reach + extra + 0.002, 0.0))
            .unwrap();
        let find = |points: &mut Points, bodies: &mut Bodies| kept_and_fresh(points, bodies, &ctx);
        keep_pairs(&mut points, &mut bodies, &ctx, extra);
        let speed = 0.4 * extra / h;
        for what in ["speed", "radius", "move", "NaN"] {
            let (mut points, mut bodies) = (points.clone(), bodies.clone());
            match what {
                "speed" => points.set_velocity(0, vec2(speed, 0.0)).unwrap(),
                "radius" => points.set_radius(0, r + 1.5 * extra).unwrap(),
                "move" => {
                    let b = points.position(1).unwrap();
                    points.set_position(0, vec2(0.6 * extra, 0.0)).unwrap();
                    points.set_position(1, b - vec2(0.6 * extra, 0.0)).unwrap();
                }
                _ => {
                    // The speed again, and the last edge gone to NaN: the moved point's
                    // query of the edges near it passes over that edge.
                    points.set_velocity(0, vec2(speed, 0.0)).unwrap();
                    points.slices_mut().x[31] = f32::NAN;
                }
            }
            let (kept, alone) = find(&mut points, &mut bodies);
            let moved = if matches!(what, "move" | "NaN") { 2 } else { 1 };
            assert_eq!(bodies.way, Way::Kept(moved), "{what}");
            assert_eq!(alone.len(), 1, "{what}: {alone:?}");
            assert_eq!(kept, alone, "{what}");
        }
    }

    /// The bound of the kept pairs, tried on one point and one edge of a rope (its ends
    /// each moving alone: the point's distance from the segment, the larger radius and the
    /// faster closing can each come from another end) at random sizes, places, motions,
    /// radii and speeds, each motion up to half again the bound: many pairs come into
    /// reach, and each is found.
    #[test]
    fn the_kept_pairs_hold_for_motions_up_to_their_bound() {
        let mut next = crate::uniform(5);
        let (h, substeps) = (1.0 / 240.0, 4);
        let ctx = StepContext::new(h, substeps, 1, vec2(0.0, 0.0));
        let (mut found, mut moved_none) = (0, 0);
        for _ in 0..20_000 {
            let mut points = Points::new();
            let mut bodies = Bodies::new();
            let m = Material::default();
            let mut radius = || 0.01 + 0.02 * next();
            let (ra, rb, ri) = (radius(), radius(), radius());
            let along = 0.01 + 0.07 * next();
            let angle = next() * std::f32::consts::TAU;
            let a = points
                .add(Point::new(vec2(0.0, 0.0)).with_radius(ra))
                .unwrap();
            let end = vec2(angle.cos(), angle.sin()) * along;
            let b = points.add(Point::new(end).with_radius(rb)).unwrap();
            bodies.add(&points, Outline::Open, [a, b], m).unwrap();
            let at = vec2(next() - 0.5, next() - 0.5) * 0.3;
            let i = points.add(Point::new(at).with_radius(ri)).unwrap();
            bodies.add(&points, Outline::Points, [i], m).unwrap();
            // Far off, so that three moved points do not send the stage to the grid.
            for k in 0..21 {
                let far = vec2(10.0 + k as f32, 10.0);
                let j = points.add(Point::new(far).with_radius(0.02)).unwrap();
                bodies.add(&points, Outline::Points, [j], m).unwrap();
            }
            let find =
                |points: &mut Points, bodies: &mut Bodies| kept_and_fresh(points, bodies, &ctx);
            find(&mut points, &mut bodies);
            find(&mut points, &mut bodies);
            assert_eq!(bodies.way, Way::Wide);
            let before = find(&mut points, &mut bodies).1;
            // Each of the three moves by up to half again the bound, in one of three ways.
            let bound = 0.3 * bodies.kept.extra;
            for j in [a, b, i] {
                let size = 1.5 * bound * next();
                let dir = vec2(next() - 0.5, next() - 0.5);
                let dir = dir / (dir.x.abs() + dir.y.abs()).max(1e-6);
                match (next() * 3.0) as u32 {
                    0 => {
                        let p = points.position(j).unwrap() + dir * size;
                        points.set_position(j, p).unwrap();
                    }
                    1 => {
                        let grown = points.radius(j).unwrap() + size;
                        points.set_radius(j, grown).unwrap();
                    }
                    _ => {
                        let v = dir * (size / (substeps as f32 * h));
                        points.set_velocity(j, v).unwrap();
                    }
                }
            }
            let (kept, alone) = find(&mut points, &mut bodies);
            assert_eq!(kept, alone, "{ra} {rb} {ri} {end:?} {at:?}");
            if before.is_empty() && !alone.is_empty() {
                found += 1;
                moved_none += usize::from(bodies.way == Way::Kept(0));
            }
        }
        // Pairs came into reach, some with no point moved past the bound.
        assert!(found > 300 && moved_none > 30, "{found} {moved_none}");
    }

    /// Why the bound is a third of the extra, not a half: a point off the end of a rope's
    /// edge, on the diagonal and just beyond the kept query's reach, and three motions of
    /// 0.44 of the extra each (the point and the near end closing on each other, the far
    /// end growing, which grows the whole edge's reach) bring it 1.06 of the extra nearer.
    /// Each point moved more than a third, so each is queried again and the pair found.
    #[test]
    fn three_small_motions_bring_a_pair_into_reach_and_it_is_found() {
        let r = 0.02;
        let mut points = Points::new();
        let mut bodies = Bodies::new();
        let m = Material::default();
        let diagonal = vec2(1.0, 1.0) / 2f32.sqrt();
        let extra = KEPT_WIDER * r;
        let reach = 2.0 * r + DEFAULT_MARGIN + DEFAULT_SKIN;
        let a = points
            .add(Point::new(vec2(0.0, 0.0)).with_radius(r))
            .unwrap();
        let b = points
            .add(Point::new(diagonal * 0.1).with_radius(r))
            .unwrap();
        bodies.add(&points, Outline::Open, [a, b], m).unwrap();
        let at = -diagonal * (reach + 1.05 * extra);
        let i = points.add(Point::new(at).with_radius(r)).unwrap();
        bodies.add(&points, Outline::Points, [i], m).unwrap();
        for k in 0..21 {
            let j = points.add(Point::new(vec2(10.0 + k as f32, 10.0)).with_radius(r));
            bodies
                .add(&points, Outline::Points, [j.unwrap()], m)
                .unwrap();
        }
        let (h, substeps) = (1.0 / 240.0, 4);
        let ctx = StepContext::new(h, substeps, 1, vec2(0.0, 0.0));
        let find = |points: &mut Points, bodies: &mut Bodies| kept_and_fresh(points, bodies, &ctx);
        keep_pairs(&mut points, &mut bodies, &ctx, extra);
        // Each motion 0.44 of the extra as the stage measures it: a displacement counts
        // once in the position and once a substep in the reach.
        let step = 0.44 * extra / (5.0 * 2f32.sqrt());
        points.set_velocity(i, diagonal * (step / h)).unwrap();
        points.set_velocity(a, -diagonal * (step / h)).unwrap();
        points.set_radius(b, r + 0.44 * extra).unwrap();
        let (kept, alone) = find(&mut points, &mut bodies);
        assert_eq!(alone.len(), 1, "{alone:?}");
        assert_eq!(kept, alone);
        assert_eq!(bodies.way, Way::Kept(3));
    }
}
