//! Distance constraints: pairs of points held at a rest length.
//!
//! A set is plain arrays (`a`, `b`, rest length, PBD stiffness, XPBD compliance and the
//! accumulated multiplier), solved by the [`Solver`] it names. The default,
//! [`Solver::Auto`], solves chains and trees exactly ([`Solver::Direct`]) and sets with
//! loops by the mesh solver ([`Solver::Mesh`]: a spanning forest exactly, the other links by
//! colour), and chooses again after every structural edit. [`Solver::GaussSeidel`] solves
//! in insertion order, each constraint seeing the corrections of the ones before it in the
//! same iteration.
//!
//! For one constraint between `a` and `b`, with `d = p_b - p_a`, `C = |d| - rest`,
//! `n = d / |d|` and inverse masses `w_a`, `w_b`:
//!
//! - XPBD: `dl = (-C - alpha~ lambda) / (w_a + w_b + alpha~)` with `alpha~ = compliance / h^2`;
//!   `lambda += dl`; `p_a -= w_a dl n`, `p_b += w_b dl n`.
//! - PBD: the same with `alpha~ = 0` and the correction scaled by the stiffness.
//! - SHAKE: the XPBD update with the correction taken along the link's direction at the
//!   *start* of the substep, `n0`, and the denominator `(w_a + w_b) n . n0 + alpha~`
//!   (the constraint's gradient now, dotted with the direction it is moved along). Repeated
//!   over the iterations this converges to the point where the constraint holds with every
//!   correction along `n0`: the SHAKE condition that keeps position Verlet symplectic.
//!
//! The weights make the correction move the lighter point more and leave a pinned point
//! where it is. Where the correction is undefined, the constraint is skipped and the points
//! stay as they are: both ends pinned (`w_a + w_b = 0`), or the points coincident (no
//! direction to push along).

use std::ops::Range;

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::math::solve_tridiagonal;
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, PointSlices, PointStorage, PointsMut, PointsParts, Stage, StepContext, Vec2,
};

use crate::Projection;
use crate::chain::{CHAIN_LANES, ForestCheck, Solver, TreeLayout, TreeLink, layout};
use crate::colour::{ColourLayout, Param};
use crate::error::ConstraintError;
use crate::group::{load_values, save_values};
use crate::lanes::{F4, M4};

/// Below this length (m) two points are treated as coincident: no direction, no correction.
pub(crate) const MIN_LENGTH: f32 = 1e-9;

/// The parameters of one distance constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct Link {
    /// Rest length in m (>= 0). `None` measures the current distance, so the constraint
    /// starts satisfied.
    pub rest: Option<f32>,
    /// PBD stiffness in [0, 1], used by [`Projection::Pbd`]. 1 corrects fully.
    pub stiffness: f32,
    /// XPBD compliance in m/N (the inverse of a spring constant; >= 0), used by
    /// [`Projection::Xpbd`]. 0 is inextensible.
    pub compliance: f32,
}

impl Default for Link {
    fn default() -> Self {
        Link {
            rest: None,
            stiffness: 1.0,
            compliance: 0.0,
        }
    }
}

impl Link {
    /// A rigid link at the points' current distance.
    pub fn rigid() -> Self {
        Self::default()
    }

    /// The same link with rest length `rest` (m).
    pub fn with_rest(mut self, rest: f32) -> Self {
        self.rest = Some(rest);
        self
    }

    /// The same link with XPBD compliance `compliance` (m/N).
    pub fn with_compliance(mut self, compliance: f32) -> Self {
        self.compliance = compliance;
        self
    }

    /// The same link with PBD stiffness `stiffness` (in [0, 1]).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }

    /// Checks every parameter: a rest length (if given) finite and >= 0, stiffness in
    /// [0, 1], compliance finite and >= 0.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        if let Some(rest) = self.rest {
            check_rest(rest)?;
        }
        check_stiffness(self.stiffness)?;
        check_compliance(self.compliance)?;
        Ok(())
    }
}

pub(crate) fn check_rest(rest: f32) -> Result<f32, ConstraintError> {
    if rest.is_finite() && rest >= 0.0 {
        Ok(rest)
    } else {
        Err(ConstraintError::InvalidRestLength(rest))
    }
}

pub(crate) fn check_stiffness(k: f32) -> Result<f32, ConstraintError> {
    if (0.0..=1.0).contains(&k) {
        Ok(k)
    } else {
        Err(ConstraintError::InvalidStiffness(k))
    }
}

pub(crate) fn check_compliance(c: f32) -> Result<f32, ConstraintError> {
    if c.is_finite() && c >= 0.0 {
        Ok(c)
    } else {
        Err(ConstraintError::InvalidCompliance(c))
    }
}

/// Checks that `k` names one of a set's `len` constraints.
pub(crate) fn check_constraint(k: usize, len: usize) -> Result<(), ConstraintError> {
    if k < len {
        Ok(())
    } else {
        Err(ConstraintError::ConstraintOutOfRange { index: k, len })
    }
}

pub(crate) fn check_point(index: usize, len: usize) -> Result<u32, ConstraintError> {
    if index < len {
        Ok(index as u32)
    } else {
        Err(ConstraintError::PointOutOfRange { index, len })
    }
}

/// A set of distance constraints, solved as one stage.
///
/// ```
/// use verlet_constraints::{DistanceConstraints, Link, Projection};
/// use verlet_core::{Point, Points, math::vec2};
///
/// let mut points = Points::new();
/// let a = points.add(Point::new(vec2(0.0, 0.0)).pinned())?;
/// let b = points.add(Point::new(vec2(0.5, 0.0)))?;
/// let mut links = DistanceConstraints::new(Projection::Xpbd);
/// let k = links.add(&points, a, b, Link::rigid())?;
/// assert_eq!(links.rest_length(k), Some(0.5));
/// assert!(links.add(&points, a, 7, Link::rigid()).is_err());
/// # Ok::<(), verlet_constraints::ConstraintError>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct DistanceConstraints {
    a: Vec<u32>,
    b: Vec<u32>,
    rest: Vec<f32>,
    stiffness: Vec<f32>,
    compliance: Vec<f32>,
    lambda: Vec<f32>,
    /// SHAKE only: each constraint's unit gradient at the start of the substep.
    grad0: Vec<[f32; 2]>,
    /// The solver asked for ([`Solver::Auto`] by default) and the one that runs.
    requested: Solver,
    solver: InUse,
    /// Direct solver (and `Auto` while the set is a forest): the loop check, the chains,
    /// and per-link scratch.
    forest: ForestCheck,
    direct: Option<Box<Direct>>,
    trees_dirty: bool,
    /// Mesh solver only: the spanning forest and the other links as sets of their own,
    /// built at the first substep after a structural edit or a change of pins.
    mesh: Option<Box<MeshParts>>,
    mesh_dirty: bool,
    /// Coloured solver only: the set in solver order, rebuilt after every structural edit.
    colours: ColourLayout,
    colours_dirty: bool,
    /// Whether some links close a loop, once found (`None` after a structural edit).
    loops: Option<bool>,
    /// Whether forces are reported; see [`DistanceConstraints::set_forces`].
    forces: bool,
    /// 1 / h^2 of the last substep, to turn multipliers into forces.
    inv_dt2: f32,
    projection: Projection,
    /// While some of the points sleep: the links between awake points, which the set
    /// solves instead of all of them ([`Stage::set_sleeping`]).
    awake: Option<Box<AwakeLinks>>,
    /// What the edits since the world last asked touched ([`Stage::take_edit`]).
    edits: EditLog,
    /// The multipliers a snapshot restored, which [`force`](Self::force) reports until the
    /// next substep finds its own (the solver's layouts are built at the first substep).
    restored: Option<Vec<f32>>,
    /// A mesh's free block only: where each of its connected parts starts among its links
    /// (and the end), each part's links in insertion order; empty for one part or unknown.
    /// The parts share no point, so an insertion-order sweep may take them side by side.
    parts: Vec<u32>,
}

/// The solver a set runs: what [`Solver::Auto`] resolves to, or the one asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum InUse {
    GaussSeidel,
    Coloured,
    /// An empty set is a forest.
    #[default]
    Direct,
    Mesh,
}

impl InUse {
    fn public(self) -> Solver {
        match self {
            InUse::GaussSeidel => Solver::GaussSeidel,
            InUse::Coloured => Solver::Coloured,
            InUse::Direct => Solver::Direct,
            InUse::Mesh => Solver::Mesh,
        }
    }
}

/// The blocks of the mesh solver, each a set of its own (see [`crate::mesh`]).
#[derive(Debug, Clone, Default)]
struct MeshParts {
    /// The spanning forest grown from the pins, solved by the direct solver.
    forest: DistanceConstraints,
    /// The links that close its loops, solved by colour.
    others: DistanceConstraints,
    /// The links of the parts without a pin, solved in insertion order.
    free: DistanceConstraints,
    /// Per link of the whole set: its block (in the top two bits: 0 the forest, 1 the
    /// others, 2 the free links) and its index there.
    place: Vec<u32>,
    /// The set's points, and the pins among them the forest was grown from.
    nodes: Vec<u32>,
    pins: PinKey,
}

/// Where [`MeshParts::place`] keeps a link's block.
const BLOCK_SHIFT: u32 = 30;

impl MeshParts {
    fn part(&self, k: usize) -> (&DistanceConstraints, usize) {
        let p = self.place[k];
        let j = (p & ((1 << BLOCK_SHIFT) - 1)) as usize;
        match p >> BLOCK_SHIFT {
            0 => (&self.forest, j),
            1 => (&self.others, j),
            _ => (&self.free, j),
        }
    }

    fn part_mut(&mut self, k: usize) -> (&mut DistanceConstraints, usize) {
        let p = self.place[k];
        let j = (p & ((1 << BLOCK_SHIFT) - 1)) as usize;
        match p >> BLOCK_SHIFT {
            0 => (&mut self.forest, j),
            1 => (&mut self.others, j),
            _ => (&mut self.free, j),
        }
    }

    fn blocks_mut(&mut self) -> [&mut DistanceConstraints; 3] {
        [&mut self.forest, &mut self.others, &mut self.free]
    }
}

/// Which of a set's points are pinned, in a few bytes: how many, and a hash of which.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct PinKey {
    count: u32,
    hash: u64,
}

impl PinKey {
    /// The key of the pinned points among `nodes`.
    fn of(nodes: &[u32], points: &PointsMut<'_>) -> PinKey {
        let mut key = PinKey::default();
        for &p in nodes {
            let pinned = points.inv_mass(p as usize) == 0.0;
            key.count += pinned as u32;
            let mix = (p as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            key.hash = key.hash.wrapping_add(if pinned { mix } else { 0 });
        }
        key
    }
}

/// The awake part of a set whose other points sleep.
#[derive(Debug, Clone, Default)]
struct AwakeLinks {
    /// The awake links, as a set of their own with the same solver and projection.
    links: DistanceConstraints,
    /// Per link of the whole set: its index in `links`, or `u32::MAX` while it sleeps.
    index: Vec<u32>,
}

impl DistanceConstraints {
    /// An empty set using `projection` and [`Solver::Auto`] (exact for chains and trees,
    /// the mesh solver for sets with loops), without force output (see
    /// [`with_forces`](Self::with_forces)).
    pub fn new(projection: Projection) -> Self {
        DistanceConstraints {
            projection,
            ..Default::default()
        }
    }

    /// The set with force output on or off ([`set_forces`](Self::set_forces)).
    pub fn with_forces(mut self, on: bool) -> Self {
        self.forces = on;
        self
    }

    /// The number of constraints.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// The projection in use.
    pub fn projection(&self) -> Projection {
        self.projection
    }

    /// Switches the projection for every constraint of the set.
    pub fn set_projection(&mut self, projection: Projection) {
        self.fold_awake();
        self.edits.everything();
        self.projection = projection;
        self.mesh_dirty = true;
    }

    /// Adds a constraint between points `a` and `b` of `points` and returns its index.
    /// Constraint indices are stable: they are never reused or renumbered.
    ///
    /// Rejected: an index out of range, `a == b`, a rest length that is negative or not
    /// finite, a stiffness outside [0, 1], a negative or non-finite compliance.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        a: usize,
        b: usize,
        link: Link,
    ) -> Result<usize, ConstraintError> {
        let n = points.len();
        let (ia, ib) = (check_point(a, n)?, check_point(b, n)?);
        if a == b {
            return Err(ConstraintError::SamePoint(a));
        }
        let rest = match link.rest {
            Some(r) => r,
            None => {
                let s = points.slices();
                (s.position(b) - s.position(a)).norm()
            }
        };
        let rest = check_rest(rest)?;
        let stiffness = check_stiffness(link.stiffness)?;
        let compliance = check_compliance(link.compliance)?;
        if self.solver == InUse::Direct {
            match self.forest.admit(ia, ib) {
                Ok(()) => self.trees_dirty = true,
                Err(e) if self.requested == Solver::Direct => return Err(e),
                // Auto: the first loop moves the set to the mesh solver.
                Err(_) => self.use_solver(InUse::Mesh),
            }
        }
        self.try_reserve(1)?;
        self.fold_awake();
        self.edits.couple([a, b]);
        self.push(ia, ib, rest, stiffness, compliance);
        Ok(self.a.len() - 1)
    }

    /// Reserves room for `additional` more constraints, or returns
    /// [`CoreError::OutOfMemory`] when the allocator
    /// cannot give it; the constraints are unchanged either way.
    pub fn try_reserve(&mut self, additional: usize) -> Result<(), ConstraintError> {
        let refused = |_| verlet_core::CoreError::OutOfMemory {
            what: "distance constraints",
            count: additional,
        };
        self.a.try_reserve(additional).map_err(refused)?;
        self.b.try_reserve(additional).map_err(refused)?;
        self.rest.try_reserve(additional).map_err(refused)?;
        self.stiffness.try_reserve(additional).map_err(refused)?;
        self.compliance.try_reserve(additional).map_err(refused)?;
        self.lambda.try_reserve(additional).map_err(refused)?;
        Ok(())
    }

    /// Appends a checked link.
    fn push(&mut self, ia: u32, ib: u32, rest: f32, stiffness: f32, compliance: f32) {
        self.restored = None;
        self.loops = None;
        self.colours_dirty = true;
        self.mesh_dirty = true;
        self.trees_dirty = true;
        self.a.push(ia);
        self.b.push(ib);
        self.rest.push(rest);
        self.stiffness.push(stiffness);
        self.compliance.push(compliance);
        self.lambda.push(0.0);
    }

    /// Adds every `(a, b, link)` of `links`, or none of them: on the first invalid one the
    /// set is left as it was. Returns the indices given to the new constraints. Room for
    /// as many as the iterator says it holds at least is reserved first, so a request the
    /// allocator cannot meet is refused before any is added.
    pub fn add_all<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        links: impl IntoIterator<Item = (usize, usize, Link)>,
    ) -> Result<Range<usize>, ConstraintError> {
        let first = self.len();
        let links = links.into_iter();
        self.try_reserve(links.size_hint().0)?;
        for (a, b, link) in links {
            if let Err(e) = self.add(points, a, b, link) {
                self.truncate(first);
                return Err(e);
            }
        }
        Ok(first..self.len())
    }

    /// Removes every constraint from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        self.restored = None;
        self.fold_awake();
        let removed = len.min(self.len())..self.len();
        let ends = removed.flat_map(|k| [self.a[k] as usize, self.b[k] as usize]);
        self.edits.couple(ends);
        for v in [
            &mut self.rest,
            &mut self.stiffness,
            &mut self.compliance,
            &mut self.lambda,
        ] {
            v.truncate(len);
        }
        self.a.truncate(len);
        self.b.truncate(len);
        self.loops = None;
        self.colours_dirty = true;
        self.mesh_dirty = true;
        if self.requested == Solver::Auto || self.solver == InUse::Direct {
            // Part of a forest is a forest; part of a mesh may be one again.
            let in_use = self
                .resolve(self.requested)
                .expect("only Direct is refused");
            self.use_solver(in_use);
        }
    }

    /// The solver asked for ([`Solver::Auto`] unless [`set_solver`](Self::set_solver)
    /// named another).
    pub fn solver(&self) -> Solver {
        self.requested
    }

    /// The solver that runs: what [`Solver::Auto`] chose from the links (never `Auto`
    /// itself), or the one asked for.
    pub fn solver_in_use(&self) -> Solver {
        self.solver.public()
    }

    /// Switches the solver. [`Solver::Direct`] is refused, and nothing changed, unless the
    /// set is a forest (chains and trees of links, no loops); while it is in use, a link that
    /// would close a loop is refused too. [`Solver::Auto`] picks the direct solver for a
    /// forest and the mesh solver otherwise, and picks again whenever links are added or
    /// removed.
    pub fn set_solver(&mut self, solver: Solver) -> Result<(), ConstraintError> {
        let in_use = self.resolve(solver)?;
        self.fold_awake();
        self.edits.everything();
        self.requested = solver;
        self.use_solver(in_use);
        Ok(())
    }

    /// The solver `solver` runs on the set as it is: Direct's forest check on the way for
    /// `Direct` and `Auto` (kept in `self.forest` when it passes).
    fn resolve(&mut self, solver: Solver) -> Result<InUse, ConstraintError> {
        Ok(match solver {
            Solver::GaussSeidel => InUse::GaussSeidel,
            Solver::Coloured => InUse::Coloured,
            Solver::Mesh => InUse::Mesh,
            Solver::Direct | Solver::Auto => {
                let mut forest = ForestCheck::default();
                let check = self
                    .a
                    .iter()
                    .zip(&self.b)
                    .try_for_each(|(&a, &b)| forest.admit(a, b));
                match check {
                    Ok(()) => {
                        self.forest = forest;
                        InUse::Direct
                    }
                    Err(e) if solver == Solver::Direct => return Err(e),
                    Err(_) => InUse::Mesh,
                }
            }
        })
    }

    /// Runs `in_use` from the next substep on, dropping what the others kept.
    fn use_solver(&mut self, in_use: InUse) {
        if in_use != InUse::Direct {
            self.forest = ForestCheck::default();
            self.direct = None;
        }
        if in_use != InUse::Coloured {
            self.colours = ColourLayout::default();
        }
        if in_use != InUse::Mesh {
            self.mesh = None;
        }
        self.trees_dirty = true;
        self.colours_dirty = true;
        self.mesh_dirty = true;
        self.solver = in_use;
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    /// The two points of constraint `k`.
    pub fn points(&self, k: usize) -> Option<(usize, usize)> {
        Some((*self.a.get(k)? as usize, self.b[k] as usize))
    }

    /// The rest length of constraint `k`, in m.
    pub fn rest_length(&self, k: usize) -> Option<f32> {
        self.rest.get(k).copied()
    }

    /// Sets the rest length of constraint `k` (m, finite, >= 0).
    pub fn set_rest_length(&mut self, k: usize, rest: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        let value = check_rest(rest)?;
        self.rest[k] = value;
        self.set_coloured(k, Param::Rest, value);
        self.edited(k, |links, j| links.set_rest_length(j, value));
        Ok(())
    }

    /// Sets the XPBD compliance of constraint `k` (m/N, >= 0).
    pub fn set_compliance(&mut self, k: usize, compliance: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        let value = check_compliance(compliance)?;
        self.compliance[k] = value;
        self.set_coloured(k, Param::Compliance, value);
        self.edited(k, |links, j| links.set_compliance(j, value));
        Ok(())
    }

    /// Sets the PBD stiffness of constraint `k` (in [0, 1]).
    pub fn set_stiffness(&mut self, k: usize, stiffness: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        let value = check_stiffness(stiffness)?;
        self.stiffness[k] = value;
        self.set_coloured(k, Param::Stiffness, value);
        self.edited(k, |links, j| links.set_stiffness(j, value));
        Ok(())
    }

    /// The tension constraint `k` applied over the last substep, in N: positive when the
    /// link pulls its points together, negative when it pushes them apart. Read from the
    /// accumulated multiplier, `-lambda / h^2`. `None` for a constraint that does not exist,
    /// or when force output is off ([`set_forces`](Self::set_forces)).
    pub fn force(&self, k: usize) -> Option<f32> {
        self.check(k).ok()?;
        if !self.forces {
            return None;
        }
        // A sleeping link reports the force it held when it fell asleep.
        if let Some(awake) = &self.awake
            && let Some(&j) = awake.index.get(k).filter(|&&j| j != u32::MAX)
        {
            return awake.links.force(j as usize);
        }
        Some(-self.multiplier(k) * self.inv_dt2)
    }

    /// The multiplier constraint `k` accumulated over the last substep.
    fn multiplier(&self, k: usize) -> f32 {
        if let Some(m) = &self.restored {
            return m[k];
        }
        match self.coloured_slot(k) {
            Some(s) => self.colours.lambda[s],
            None if self.solver == InUse::Coloured => 0.0, // added since the last substep
            None => match self.mesh_parts() {
                Some(m) => {
                    let (part, j) = m.part(k);
                    part.multiplier(j)
                }
                None => self.lambda[k],
            },
        }
    }

    /// The mesh solver's blocks, if they are current.
    fn mesh_parts(&self) -> Option<&MeshParts> {
        let current = self.solver == InUse::Mesh && !self.mesh_dirty;
        current.then_some(self.mesh.as_deref()).flatten()
    }

    /// Sets the multiplier constraint `k` reports its force from.
    fn set_multiplier(&mut self, k: usize, lambda: f32) {
        match self.coloured_slot(k) {
            Some(s) => self.colours.lambda[s] = lambda,
            None if self.mesh_parts().is_some() => {
                let (part, j) = self.mesh.as_mut().expect("current").part_mut(k);
                part.set_multiplier(j, lambda);
            }
            None => self.lambda[k] = lambda,
        }
    }

    /// After a parameter of link `k` changed: records its ends for the world, and passes
    /// the change on (`apply`, with the link's index there) to the mesh solver's block that
    /// holds it and to the awake set if the link is in it. A sleeping link's ends wake, and
    /// the awake set is built again then.
    fn edited(
        &mut self,
        k: usize,
        apply: impl Fn(&mut DistanceConstraints, usize) -> Result<(), ConstraintError>,
    ) {
        self.edits.touch([self.a[k] as usize, self.b[k] as usize]);
        if self.mesh_parts().is_some() {
            let (part, j) = self.mesh.as_mut().expect("current").part_mut(k);
            apply(part, j).expect("the value was checked");
        }
        if let Some(awake) = &mut self.awake
            && let Some(&j) = awake.index.get(k).filter(|&&j| j != u32::MAX)
        {
            apply(&mut awake.links, j as usize).expect("the value was checked");
        }
    }

    /// Goes back to solving every link: the awake links' multipliers return to the whole
    /// set, so that each link keeps reporting its force.
    fn fold_awake(&mut self) {
        let Some(awake) = self.awake.take() else {
            return;
        };
        for (k, &j) in awake.index.iter().enumerate() {
            if j != u32::MAX {
                self.set_multiplier(k, awake.links.multiplier(j as usize));
            }
        }
        self.inv_dt2 = awake.links.inv_dt2;
    }

    /// Solves only the links whose points are awake, as a set of their own, until the next
    /// call or edit.
    fn split_awake(&mut self, sleeping: &Sleeping<'_>) {
        let mut links = DistanceConstraints {
            projection: self.projection,
            forces: self.forces,
            requested: self.requested,
            solver: self.solver,
            inv_dt2: self.inv_dt2,
            ..Default::default()
        };
        let mut index = vec![u32::MAX; self.len()];
        for (k, slot) in index.iter_mut().enumerate() {
            // Both ends of a link are on one island: one end tells.
            let (a, b) = (self.a[k], self.b[k]);
            if sleeping.point(a as usize) {
                continue;
            }
            *slot = links.len() as u32;
            if links.solver == InUse::Direct {
                links
                    .forest
                    .admit(a, b)
                    .expect("part of a forest is a forest");
            }
            links.push(a, b, self.rest[k], self.stiffness[k], self.compliance[k]);
        }
        links.trees_dirty = true;
        if self.solver == InUse::Coloured && !self.colours_dirty {
            // Filtered from the whole set's layout: the layout they would get alone,
            // without colouring them again.
            links.colours = self.colours.subset(&index);
            links.colours_dirty = false;
        }
        self.awake = Some(Box::new(AwakeLinks { links, index }));
    }

    /// Whether the set reports forces ([`force`](Self::force)); off by default.
    pub fn forces(&self) -> bool {
        self.forces
    }

    /// Turns force output on or off (off by default: a scene pays only for what it reads).
    /// Off, [`force`](Self::force) returns `None`, and the coloured solver keeps no
    /// multipliers for rigid links (XPBD needs them only for compliant ones): on a cloth
    /// that is a quarter of the memory it streams per projection.
    pub fn set_forces(&mut self, on: bool) {
        self.forces = on;
        if let Some(awake) = &mut self.awake {
            awake.links.set_forces(on);
        }
        if let Some(mesh) = &mut self.mesh {
            for block in mesh.blocks_mut() {
                block.set_forces(on);
            }
        }
    }

    /// Passes a parameter edit to the coloured layout: in place when it is current, so an
    /// edit every frame (a drag handle, a muscle) neither allocates nor re-sorts.
    fn set_coloured(&mut self, k: usize, param: Param, value: f32) {
        match self.coloured_slot(k) {
            Some(s) => self.colours.set_param(s, param, value),
            None => self.colours_dirty = true,
        }
    }

    /// The slot of constraint `k` in the coloured layout, if that layout is current.
    fn coloured_slot(&self, k: usize) -> Option<usize> {
        let current = self.solver == InUse::Coloured && !self.colours_dirty;
        current
            .then(|| self.colours.slot_of.get(k).map(|&s| s as usize))
            .flatten()
    }

    /// For the coloured solver: how many colours the set splits into and how many of its
    /// constraints lie in runs the vector path covers (the rest are gathered one by one).
    /// `None` for the other solvers, or before the first step after an edit.
    pub fn colouring(&self) -> Option<(usize, usize)> {
        let current = self.solver == InUse::Coloured && !self.colours_dirty;
        current.then(|| (self.colours.batches.len(), self.colours.run_slots()))
    }

    /// The current length of constraint `k` in `points`, in m.
    pub fn length<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        let (a, b) = self.points(k)?;
        let s = points.slices();
        (a < s.len() && b < s.len()).then(|| (s.position(b) - s.position(a)).norm())
    }
}

use crate::kernel::{PBD, SHAKE, XPBD, project};

/// Below this cosine between the current and the start-of-substep gradient, SHAKE falls
/// back to the current gradient for that constraint: the link turned by more than 26
/// degrees within one substep, and the start direction no longer says where to push.
///
/// A correction along a direction turned by `theta` from the current one must be
/// `1 / cos(theta)` times longer to restore the length, and moves the link's ends sideways
/// by `tan(theta)` times the error, which its neighbours then have to undo. With the
/// threshold at 60 degrees (cos 0.5), that sideways push made more iterations worse: on a
/// 128-link chain swinging at one substep, Gauss-Seidel stretched it 16 times its length
/// at one iteration and 63 times at two (`cargo run --release --example sweep -- chain`,
/// run with the old threshold). At 0.9 it strains less at every added iteration there
/// (`more_iterations_never_stretch_a_chain_more`).
pub(crate) const SHAKE_MIN_COS: f32 = 0.9;

/// [`SHAKE_MIN_COS`] for the direct solver, which keeps start directions up to 60 degrees:
/// it takes back any SHAKE step that leaves the tree's worst residual larger, so a step
/// along directions turned too far cannot pile up. At 0.9 too, the swinging rope of
/// `docs/ACCURACY.md` with SHAKE at one substep was 3.1e-2 m RMS from the converged run
/// against 1.2e-2 m at 0.5 (`cargo bench --bench accuracy`), and at either no setting of
/// the sweep more than doubled its strain with an added iteration.
const DIRECT_SHAKE_MIN_COS: f32 = 0.5;

impl DistanceConstraints {
    /// One Gauss-Seidel sweep in insertion order, for one projection. A set in parts that
    /// share no point (a mesh's free blobs) is swept [`PART_LANES`] parts side by side, a
    /// link of each in turn: each part's projections wait on one another, the parts' do not,
    /// so their chains of dependent projections overlap. Each part's links go in the order
    /// they would alone, so the bits are those of one sweep through the whole set.
    fn sweep<const MODE: u8, const BACK: bool>(
        &mut self,
        points: &mut PointsMut<'_>,
        inv_dt2: f32,
    ) {
        let n = self.a.len();
        let mut s = InOrder {
            p: points.parts(),
            a: &self.a[..n],
            b: &self.b[..n],
            rest: &self.rest[..n],
            stiffness: &self.stiffness[..n],
            compliance: &self.compliance[..n],
            lambda: &mut self.lambda[..n],
            grad0: if MODE == SHAKE {
                &self.grad0[..n]
            } else {
                &[][..]
            },
            inv_dt2,
        };
        let order = |from: u32, to: u32, step: usize| {
            if BACK {
                to as usize - 1 - step
            } else {
                from as usize + step
            }
        };
        if self.parts.len() < 3 {
            let mut last = NO_LINK;
            for step in 0..n {
                s.link::<MODE, BACK>(order(0, n as u32, step), &mut last);
            }
            return;
        }
        let parts = &self.parts;
        let mut first = 0;
        while first + 1 < parts.len() {
            let lanes = (parts.len() - 1 - first).min(PART_LANES);
            let mut ends = [(0u32, 0u32); PART_LANES];
            for (l, end) in ends.iter_mut().enumerate().take(lanes) {
                *end = (parts[first + l], parts[first + l + 1]);
            }
            let longest = ends.iter().map(|&(from, to)| to - from).max().unwrap_or(0);
            let mut last = [NO_LINK; PART_LANES];
            for step in 0..longest as usize {
                for (&(from, to), last) in ends.iter().zip(&mut last) {
                    if step < (to - from) as usize {
                        s.link::<MODE, BACK>(order(from, to, step), last);
                    }
                }
            }
            first += lanes;
        }
    }
}

/// How many parts of a set [`DistanceConstraints::sweep`] takes side by side.
const PART_LANES: usize = 4;

/// No link before: the first of a sweep, or of a part.
const NO_LINK: (usize, f32, f32) = (usize::MAX, 0.0, 0.0);

/// The arrays an insertion-order sweep reads and writes.
struct InOrder<'a> {
    p: PointsParts<'a>,
    a: &'a [u32],
    b: &'a [u32],
    rest: &'a [f32],
    stiffness: &'a [f32],
    compliance: &'a [f32],
    lambda: &'a mut [f32],
    grad0: &'a [[f32; 2]],
    inv_dt2: f32,
}

impl InOrder<'_> {
    /// Projects link `k` and moves its ends. `last` is the `b` end of the link projected
    /// before it in the same chain of dependent projections, and its displacement, kept in
    /// registers: along a chain it is this link's `a` end, and reading it back from memory
    /// would put a store-to-load round trip on the chain.
    #[inline(always)]
    fn link<const MODE: u8, const BACK: bool>(&mut self, k: usize, last: &mut (usize, f32, f32)) {
        let (i, j) = (self.a[k] as usize, self.b[k] as usize);
        let p = &mut self.p;
        let (dxi, dyi) = if !BACK && i == last.0 {
            (last.1, last.2)
        } else {
            (p.disp_x[i], p.disp_y[i])
        };
        let ex = (p.start_x[j] - p.start_x[i]) + (p.disp_x[j] - dxi);
        let ey = (p.start_y[j] - p.start_y[i]) + (p.disp_y[j] - dyi);
        let g = if MODE == SHAKE {
            self.grad0[k]
        } else {
            [0.0; 2]
        };
        let (dl, cx, cy) = project::<MODE, false, false>(
            ex,
            ey,
            p.inv_mass[i],
            p.inv_mass[j],
            self.rest[k],
            self.compliance[k],
            self.stiffness[k],
            self.lambda[k],
            g,
            self.inv_dt2,
        );
        self.lambda[k] += dl;
        p.disp_x[i] = dxi - p.inv_mass[i] * cx;
        p.disp_y[i] = dyi - p.inv_mass[i] * cy;
        let (dxj, dyj) = (
            p.disp_x[j] + p.inv_mass[j] * cx,
            p.disp_y[j] + p.inv_mass[j] * cy,
        );
        p.disp_x[j] = dxj;
        p.disp_y[j] = dyj;
        *last = (j, dxj, dyj);
    }
}

impl DistanceConstraints {
    /// One insertion-order sweep, first link to last or (`back`) last to first.
    fn sweep_in_order(&mut self, points: &mut PointsMut<'_>, p: Projection, h2: f32, back: bool) {
        match (p, back) {
            (Projection::Pbd, false) => self.sweep::<PBD, false>(points, h2),
            (Projection::Xpbd, false) => self.sweep::<XPBD, false>(points, h2),
            (Projection::Shake, false) => self.sweep::<SHAKE, false>(points, h2),
            (Projection::Pbd, true) => self.sweep::<PBD, true>(points, h2),
            (Projection::Xpbd, true) => self.sweep::<XPBD, true>(points, h2),
            (Projection::Shake, true) => self.sweep::<SHAKE, true>(points, h2),
        }
    }

    /// Whether some links close a loop, found once after each structural edit.
    fn has_loops(&mut self) -> bool {
        *self.loops.get_or_insert_with(|| {
            let mut forest = ForestCheck::default();
            let (a, b) = (&self.a, &self.b);
            a.iter().zip(b).any(|(&a, &b)| forest.admit(a, b).is_err())
        })
    }

    /// The direct solver's elimination order, after a structural edit.
    fn lay_out_trees(&mut self) {
        let mut direct = self.direct.take().unwrap_or_default();
        direct.trees = layout(&self.a, &self.b);
        direct.scratch.resize(&direct.trees);
        direct.settled = false;
        self.direct = Some(direct);
        self.trees_dirty = false;
    }

    /// The mesh solver's blocks, grown again from the pins after a structural edit or when
    /// the pins changed (only then does it allocate).
    /// `check_pins` looks at the pins too (once a substep; `solve` does not).
    fn current_mesh(&mut self, points: &PointsMut<'_>, check_pins: bool) -> &mut MeshParts {
        let stale = match &self.mesh {
            Some(m) if !self.mesh_dirty => check_pins && PinKey::of(&m.nodes, points) != m.pins,
            _ => true,
        };
        if stale {
            let mesh = self.grow_mesh(points);
            self.mesh = Some(Box::new(mesh));
            self.mesh_dirty = false;
        }
        self.mesh.as_mut().expect("just built")
    }

    /// Splits the set into a breadth-first spanning forest grown from the pinned points,
    /// the links that close its loops and the parts without a pin ([`crate::mesh::blocks`]).
    fn grow_mesh(&self, points: &PointsMut<'_>) -> MeshParts {
        use crate::mesh::Block;
        let pinned = |p: usize| points.inv_mass(p) == 0.0;
        let (blocks, nodes) = crate::mesh::blocks(&self.a, &self.b, pinned);
        let block = |solver: Solver, in_use: InUse| DistanceConstraints {
            projection: self.projection,
            forces: self.forces,
            inv_dt2: self.inv_dt2,
            requested: solver,
            solver: in_use,
            ..Default::default()
        };
        let mut mesh = MeshParts {
            forest: block(Solver::Direct, InUse::Direct),
            others: block(Solver::Coloured, InUse::Coloured),
            free: block(Solver::GaussSeidel, InUse::GaussSeidel),
            place: Vec::with_capacity(self.len()),
            pins: PinKey::of(&nodes, points),
            nodes,
        };
        let mut free = Vec::new();
        for (k, &block) in blocks.iter().enumerate() {
            let (a, b) = (self.a[k], self.b[k]);
            let (part, tag) = match block {
                Block::Forest => (&mut mesh.forest, 0),
                Block::Loop => (&mut mesh.others, 1),
                Block::Free => {
                    free.push(k as u32);
                    mesh.place.push(u32::MAX); // placed below
                    continue;
                }
            };
            mesh.place.push(part.len() as u32 | tag << BLOCK_SHIFT);
            if block == Block::Forest {
                part.forest
                    .admit(a, b)
                    .expect("a spanning forest is a forest");
            }
            part.push(a, b, self.rest[k], self.stiffness[k], self.compliance[k]);
        }
        // The free links part by part, each part's in insertion order: the parts share no
        // point, so the sweep's bits are those of insertion order.
        let (order, parts) = connected_parts(&free, &self.a, &self.b, points.len());
        for &k in &order {
            let k = k as usize;
            mesh.place[k] = mesh.free.len() as u32 | 2 << BLOCK_SHIFT;
            let (a, b) = (self.a[k], self.b[k]);
            mesh.free
                .push(a, b, self.rest[k], self.stiffness[k], self.compliance[k]);
        }
        if parts.len() > 2 {
            mesh.free.parts = parts;
        }
        mesh
    }
}

/// The links `links` (indices into `a` and `b`, in insertion order) grouped by connected
/// part, the parts in the order of their first link and each part's links in insertion
/// order, and where each part starts among them (and the end). Allocates: run after a
/// structural edit only.
fn connected_parts(links: &[u32], a: &[u32], b: &[u32], points: usize) -> (Vec<u32>, Vec<u32>) {
    let mut joined = Couplings::new(points);
    for &k in links {
        joined.join(a[k as usize] as usize, b[k as usize] as usize);
    }
    // Each part numbered by its first link; a stable sort by part keeps each part's links
    // in insertion order.
    let (mut number, mut parts) = (vec![u32::MAX; points], 0u32);
    let mut order: Vec<(u32, u32)> = links
        .iter()
        .map(|&k| {
            let root = joined
                .root(a[k as usize] as usize)
                .expect("a checked point");
            if number[root] == u32::MAX {
                (number[root], parts) = (parts, parts + 1);
            }
            (number[root], k)
        })
        .collect();
    order.sort_by_key(|&(part, _)| part);
    let mut starts = vec![0u32];
    for (q, pair) in order.windows(2).enumerate() {
        if pair[0].0 != pair[1].0 {
            starts.push(q as u32 + 1);
        }
    }
    if !order.is_empty() {
        starts.push(order.len() as u32);
    }
    (order.into_iter().map(|(_, k)| k).collect(), starts)
}

/// The most Newton steps the direct solver takes on one tree per solver iteration.
///
/// Newton converges quadratically only once the residual is within about
/// `1 / (|J^+| |C''|)`, and on a long chain that radius is small: the pseudo-inverse grows
/// with the number of links and the curvature of a link is `1 / rest`. The 127-link chains
/// of a curtain swinging at one 60 Hz substep start each substep far outside it, where the
/// residual falls only three- to fivefold per step; capped at 4 steps the curtain ended
/// stretched 31 times its links' length, at 16 it holds to 2.7 %
/// (`cargo run --release --example curtain`). Steps stop as soon as the tree holds, so a
/// chain near rest still takes one or two.
const MAX_NEWTON_STEPS: usize = 16;

/// The direct solver stops stepping a tree once every link is within this fraction of its
/// rest length (the XPBD residual `C + alpha~ lambda`, for compliant links).
const DIRECT_TOLERANCE: f32 = 1e-6;

/// The residual (m) below which the direct solver counts a link of rest length `rest`, one
/// of whose ends is at `(at_x, at_y)`, as holding, lane by lane: [`DIRECT_TOLERANCE`] of
/// its length, or a few ulps of the coordinates, below which a residual is rounding, not
/// error.
#[inline(always)]
fn holds_within(rest: F4, at_x: F4, at_y: F4) -> F4 {
    let scale = at_x.abs().max(at_y.abs()).max(rest);
    F4::splat(DIRECT_TOLERANCE) * rest.max(F4::splat(MIN_LENGTH))
        + F4::splat(8.0 * f32::EPSILON) * scale
}

/// [`holds_within`] of one lane, in plain `f32`: the same operations, so the same bits.
#[inline(always)]
fn holds_within_scalar(rest: f32, at_x: f32, at_y: f32) -> f32 {
    let scale = at_x.abs().max(at_y.abs()).max(rest);
    DIRECT_TOLERANCE * rest.max(MIN_LENGTH) + 8.0 * f32::EPSILON * scale
}

/// What a lone chain's Newton step moves ([`DistanceConstraints::step_chain`]): the points'
/// inverse masses and displacements, the links' multipliers and stiffnesses, whole or cut
/// to the chain.
struct StepArrays<'a> {
    w: &'a [f32],
    dx: &'a mut [f32],
    dy: &'a mut [f32],
    lambda: &'a mut [f32],
    stiffness: &'a [f32],
}

/// What a lone chain is measured from ([`DistanceConstraints::measure_chain`]): the point
/// arrays and the link arrays, whole or cut to the chain.
#[derive(Clone, Copy)]
struct ChainArrays<'a> {
    sx: &'a [f32],
    sy: &'a [f32],
    dx: &'a [f32],
    dy: &'a [f32],
    w: &'a [f32],
    rest: &'a [f32],
    lambda: &'a [f32],
    compliance: &'a [f32],
}

impl<'a> ChainArrays<'a> {
    /// The points `points` and the links `links`, indexed from 0.
    fn cut(self, points: std::ops::Range<usize>, links: std::ops::Range<usize>) -> Self {
        let p = |v: &'a [f32]| &v[points.clone()];
        let l = |v: &'a [f32]| &v[links.clone()];
        ChainArrays {
            sx: p(self.sx),
            sy: p(self.sy),
            dx: p(self.dx),
            dy: p(self.dy),
            w: p(self.w),
            rest: l(self.rest),
            lambda: l(self.lambda),
            compliance: l(self.compliance),
        }
    }
}

/// The direct solver's state: the trees' elimination order and the scratch they are
/// solved in, boxed so that a solve takes it out of the set by moving a pointer.
#[derive(Debug, Clone, Default)]
struct Direct {
    trees: TreeLayout,
    scratch: TreeScratch,
    /// Whether the last solve left every tree so that a solve that follows, with no point
    /// moved in between, would change nothing: each measured to hold after its last step,
    /// or, in lanes, stopped so or left as it is, degenerate; none a soft PBD tree.
    settled: bool,
}

/// Scratch of the direct solver, sized once per edit.
#[derive(Debug, Clone, Default)]
struct TreeScratch {
    /// Per link of a tree: the diagonal, then its pivot; the right-hand side, then the
    /// solution.
    diag: Vec<f32>,
    rhs: Vec<f32>,
    /// Current offset `b - a` and length (0 marks a row that solves to zero).
    offset: Vec<[f32; 2]>,
    len: Vec<f32>,
    /// Its current unit direction `a -> b` (zero for a row that solves to zero).
    unit: Vec<[f32; 2]>,
    /// The direction its correction is applied along.
    along: Vec<[f32; 2]>,
    /// The couplings, one `d x d` block per point where `d` links meet.
    block: Vec<f32>,
    /// For a chain: link `q`'s couplings to link `q + 1` (its row) and back (its column).
    upper: Vec<f32>,
    lower: Vec<f32>,
    /// The chain kernel's rows: point `q` and link `q` of chains side by side.
    chains: Vec<ChainRow>,
}

/// Point `q` and link `q` (from point `q` to point `q + 1`) of up to [`CHAIN_LANES`]
/// chains solved side by side, one chain per lane ([`DistanceConstraints::chain_newton`]).
#[derive(Debug, Clone, Copy, Default)]
struct ChainRow {
    /// The point: start, displacement, inverse mass, and the lanes that have one.
    sx: F4,
    sy: F4,
    dx: F4,
    dy: F4,
    w: F4,
    point: M4,
    /// The link: rest length, compliance over `h^2`, multiplier, PBD stiffness, and the
    /// lanes that have one.
    rest: F4,
    alpha: F4,
    lambda: F4,
    stiffness: F4,
    link: M4,
    /// Per Newton step: its unit direction, its coupling to link `q - 1`, its inverse
    /// pivot, and its right-hand side, then its solution.
    ux: F4,
    uy: F4,
    off: F4,
    inv: F4,
    rhs: F4,
}

impl TreeScratch {
    fn resize(&mut self, trees: &TreeLayout) {
        let links = trees.max_links();
        for v in [
            &mut self.diag,
            &mut self.rhs,
            &mut self.len,
            &mut self.upper,
            &mut self.lower,
        ] {
            v.resize(links, 0.0);
        }
        self.offset.resize(links, [0.0; 2]);
        self.unit.resize(links, [0.0; 2]);
        self.along.resize(links, [0.0; 2]);
        self.block.resize(trees.blocks(), 0.0);
        // Rows for the chains solved side by side; a chain alone in its group is solved in
        // place and needs none (the longest chain of a group is its first).
        let rows = (trees.chain_groups.iter())
            .filter(|g| g[1] != u32::MAX)
            .map(|g| trees.tree_links(g[0] as usize).len() + 1)
            .max()
            .unwrap_or(0);
        self.chains.resize(rows, ChainRow::default());
    }
}

#[inline]
fn dot(x: [f32; 2], y: [f32; 2]) -> f32 {
    x[0] * y[0] + x[1] * y[1]
}

impl DistanceConstraints {
    /// Newton steps on every chain and tree at once (see [`crate::chain`]).
    ///
    /// XPBD, SHAKE and rigid PBD (every link of stiffness 1) take steps until the tree
    /// holds, [`MAX_NEWTON_STEPS`] at most: a light skeleton carrying heavy weights is
    /// stiff, and left half-solved it gains energy. A softer PBD tree takes one step per
    /// iteration, its stiffness being defined per step.
    ///
    /// SHAKE steps along the start-of-substep directions. When links turn far within one
    /// substep that system may have no solution near the current positions and Newton would
    /// run away, so a SHAKE step that leaves the worst residual larger than it found it is
    /// taken back and replaced by the symmetric XPBD step along the current directions.
    /// The check rides on the next step's measurement, so it costs nothing when it passes.
    fn direct<const MODE: u8>(&mut self, points: &mut PointsMut<'_>, inv_dt2: f32) {
        // Out of the set while it is solved: a pointer moved, the trees and scratch not.
        let Some(mut direct) = self.direct.take() else {
            return; // laid out at the latest by the first solve
        };
        let Direct {
            trees,
            scratch: sc,
            settled,
        } = &mut *direct;
        let trees = &*trees;
        // Whether every tree is left so that another solve would change nothing.
        let mut held = true;
        if MODE != SHAKE {
            for group in &trees.chain_groups {
                held &= if group[1] == u32::MAX {
                    let t = group[0] as usize;
                    self.lone_chain_newton::<MODE>(sc, trees, t, points, inv_dt2)
                } else {
                    self.chain_newton::<MODE>(&mut sc.chains, trees, group, points, inv_dt2)
                };
            }
        }
        for t in 0..trees.start.len() - 1 {
            if MODE != SHAKE && trees.path[t] {
                continue; // solved above
            }
            let converge = MODE != PBD || self.rigid_tree(trees, t);
            let steps = if converge { MAX_NEWTON_STEPS } else { 1 };
            // The worst residual before the last step, if that step was along the start
            // directions and so still has to prove itself.
            let mut unproven: Option<f32> = None;
            let mut taken = 0;
            let mut tree_held = false;
            loop {
                if taken == steps && unproven.is_none() {
                    break;
                }
                let (worst, holds) = self.measure::<MODE>(sc, trees, t, points, inv_dt2);
                let holds = holds && converge;
                let mut start_dirs = MODE == SHAKE;
                if let Some(before) = unproven.take() {
                    if worst > before {
                        self.apply::<MODE>(sc, trees, t, points, -1.0);
                        self.measure::<MODE>(sc, trees, t, points, inv_dt2);
                        start_dirs = false;
                        taken -= 1;
                    } else if holds || taken == steps {
                        tree_held = holds;
                        break;
                    }
                } else if holds {
                    tree_held = true;
                    break;
                }
                if !self.newton_step::<MODE>(sc, trees, t, points, inv_dt2, start_dirs) {
                    break; // a degenerate tree is left as it is
                }
                taken += 1;
                unproven = start_dirs.then_some(worst);
            }
            held &= tree_held;
        }
        *settled = held;
        self.direct = Some(direct);
    }

    /// Up to [`MAX_NEWTON_STEPS`] Newton steps on each of the chains `group` names (PBD or
    /// XPBD; up to [`CHAIN_LANES`] trees, `u32::MAX` for an empty lane; a soft PBD chain
    /// takes one), each step two passes along a
    /// chain: the first measures every link and eliminates as it goes (the Thomas
    /// algorithm on the symmetric tridiagonal system, the coupling of links `q - 1` and `q`
    /// being `-w (n_(q-1) . n_q)` at the point they share), the second substitutes back and
    /// moves each point once. A chain stops, as the general path does, once it holds, and
    /// is left as it is if a pivot vanished or its step is not finite. Returns whether
    /// the group was left so that another call on the same points would change nothing.
    ///
    /// The chains are copied into `rows` first, link `q` of each chain side by side in row
    /// `q`, stepped there in the four lanes of [`F4`] and copied back: the steps then run
    /// on a few kilobytes of contiguous memory, however the chains' points are scattered,
    /// and the chains' serial runs of divisions go through the divider together. Each
    /// lane's arithmetic is what one chain's would be alone, so the bits do not depend on
    /// which chains share a group.
    fn chain_newton<const MODE: u8>(
        &mut self,
        rows: &mut [ChainRow],
        trees: &TreeLayout,
        group: &[u32; CHAIN_LANES],
        points: &mut PointsMut<'_>,
        inv_dt2: f32,
    ) -> bool {
        let p = points.parts();
        let (mut n, mut links, mut chain) = ([0usize; 4], [&[][..]; 4], [&[][..]; 4]);
        for (l, &t) in group.iter().enumerate() {
            if t != u32::MAX {
                links[l] = trees.tree_links(t as usize);
                chain[l] = trees.chain(t as usize);
                n[l] = links[l].len();
            }
        }
        let longest = n.iter().copied().max().unwrap_or(0);
        let rows = &mut rows[..=longest];
        let mut rigid = [MODE != PBD; 4];
        // Which lanes hold point q and link q. A lane's rows past its chain keep whatever
        // an earlier group left there: the masks keep it out of every result.
        for (q, row) in rows.iter_mut().enumerate() {
            row.point = M4::from_bools(n.map(|n| n > 0 && q <= n));
            row.link = M4::from_bools(n.map(|n| q < n));
        }
        for l in (0..4).filter(|&l| n[l] > 0) {
            for (q, row) in rows[..=n[l]].iter_mut().enumerate() {
                let i = chain[l][q] as usize;
                row.sx.0[l] = p.start_x[i];
                row.sy.0[l] = p.start_y[i];
                row.dx.0[l] = p.disp_x[i];
                row.dy.0[l] = p.disp_y[i];
                row.w.0[l] = p.inv_mass[i];
                if q == n[l] {
                    break;
                }
                let k = links[l][q].constraint as usize;
                row.rest.0[l] = self.rest[k];
                row.lambda.0[l] = self.lambda[k];
                row.stiffness.0[l] = self.stiffness[k];
                row.alpha.0[l] = if MODE == PBD {
                    0.0
                } else {
                    self.compliance[k] * inv_dt2
                };
            }
            if MODE == PBD {
                rigid[l] = self.rigid_tree(trees, group[l] as usize);
            }
        }
        let zero = F4::splat(0.0);
        let mut active = M4::from_bools(n.map(|n| n > 0));
        // The lanes that step until they hold: all for XPBD, the rigid chains for PBD (a
        // softer PBD chain takes one step, its stiffness being defined per step).
        let converge = M4::from_bools(rigid);
        // Left so that a call on the same points would change nothing: every lane stopped
        // (held, or left as it is, degenerate) before the steps ran out, and none of them
        // is a soft PBD chain, which takes a step every call.
        let settles = (n.iter().zip(&rigid)).all(|(&n, &rigid)| n == 0 || rigid);
        let mut stopped = false;
        for _ in 0..MAX_NEWTON_STEPS {
            let mut holds = converge;
            let mut regular = M4::from_bools([true; 4]);
            let (mut prev_x, mut prev_y, mut prev_inv, mut prev_r) = (zero, zero, zero, zero);
            for q in 0..longest {
                let (head, tail) = rows.split_at_mut(q + 1);
                let (a, b) = (&mut head[q], &tail[0]);
                let ex = (b.sx - a.sx) + (b.dx - a.dx);
                let ey = (b.sy - a.sy) + (b.dy - a.dy);
                let len = (ex * ex + ey * ey).sqrt();
                let live = a.link & (a.w + b.w).gt(zero) & len.gt(F4::splat(MIN_LENGTH));
                let c = len - a.rest;
                let residual = c + a.alpha * a.lambda;
                let within = holds_within(a.rest, a.sx + a.dx, a.sy + a.dy);
                holds = holds & (!live | residual.abs().le(within));
                let inv_len = F4::splat(1.0) / len;
                // A dead row solves to zero.
                let nx = F4::select(live, ex * inv_len, zero);
                let ny = F4::select(live, ey * inv_len, zero);
                let diag = F4::select(live, a.w + b.w + a.alpha, F4::splat(1.0));
                let r = F4::select(live, -c - a.alpha * a.lambda, zero);
                let o = -a.w * (prev_x * nx + prev_y * ny);
                let pivot = diag - o * o * prev_inv;
                let r = r - o * prev_inv * prev_r;
                // False for NaN too.
                regular = regular & (!a.link | pivot.abs().gt(F4::splat(f32::MIN_POSITIVE)));
                let inv = F4::splat(1.0) / pivot;
                (a.ux, a.uy, a.off, a.inv, a.rhs) = (nx, ny, o, inv, r);
                (prev_x, prev_y, prev_inv, prev_r) = (nx, ny, inv, r);
            }
            active = active & !holds & regular;
            if !active.any() {
                stopped = true;
                break;
            }
            let (mut next, mut finite) = (zero, M4::from_bools([true; 4]));
            for q in (0..longest).rev() {
                let coupling = F4::select(rows[q + 1].link, rows[q + 1].off * next, zero);
                let row = &mut rows[q];
                next = F4::select(row.link, (row.rhs - coupling) * row.inv, zero);
                row.rhs = next;
                finite = finite & (!row.link | F4::splat(f32::INFINITY).gt(next.abs()));
            }
            active = active & finite;
            // Point q takes link q - 1's correction and gives link q's.
            let (mut prev_x, mut prev_y) = (zero, zero);
            for row in rows.iter_mut() {
                let (link, point) = (row.link & active, row.point & active);
                let dl = if MODE == PBD {
                    row.stiffness * row.rhs
                } else {
                    row.rhs
                };
                row.lambda = F4::select(link, row.lambda + dl, row.lambda);
                let (cur_x, cur_y) = (
                    F4::select(link, row.ux * dl, zero),
                    F4::select(link, row.uy * dl, zero),
                );
                row.dx = F4::select(point, row.dx + row.w * (prev_x - cur_x), row.dx);
                row.dy = F4::select(point, row.dy + row.w * (prev_y - cur_y), row.dy);
                (prev_x, prev_y) = (cur_x, cur_y);
            }
            // A chain that does not converge took its one step.
            active = active & converge;
        }
        for l in (0..4).filter(|&l| n[l] > 0) {
            for (q, row) in rows[..=n[l]].iter().enumerate() {
                let i = chain[l][q] as usize;
                (p.disp_x[i], p.disp_y[i]) = (row.dx.0[l], row.dy.0[l]);
                if q < n[l] {
                    self.lambda[links[l][q].constraint as usize] = row.lambda.0[l];
                }
            }
        }
        stopped && settles
    }

    /// The measuring pass of [`lone_chain_newton`](Self::lone_chain_newton): every link's
    /// offset (in `sc.unit`, made a unit vector by the elimination), length, diagonal and
    /// right-hand side into `sc`, and whether the chain holds (never, unless it
    /// `converge`s). Link `q` is link `link(q)` of `at`, from its point `point(q)` to
    /// `point(q + 1)`. The links do not wait on one another here, so their square roots
    /// overlap; the division by each length waits for the elimination, off this loop.
    #[inline(always)]
    fn measure_chain<const MODE: u8>(
        at: ChainArrays<'_>,
        n: usize,
        (point, link): (impl Fn(usize) -> usize, impl Fn(usize) -> usize),
        converge: bool,
        sc: &mut TreeScratch,
        inv_dt2: f32,
    ) -> bool {
        let ChainArrays {
            sx,
            sy,
            dx,
            dy,
            w,
            rest,
            lambda,
            compliance,
        } = at;
        let (unit, lens) = (&mut sc.unit[..n], &mut sc.len[..n]);
        let (pivots, rhs) = (&mut sc.diag[..n], &mut sc.rhs[..n]);
        let mut holds = converge;
        for q in 0..n {
            let (i, j, k) = (point(q), point(q + 1), link(q));
            let ex = (sx[j] - sx[i]) + (dx[j] - dx[i]);
            let ey = (sy[j] - sy[i]) + (dy[j] - dy[i]);
            let len = (ex * ex + ey * ey).sqrt();
            let wsum = w[i] + w[j];
            let alpha = if MODE == PBD {
                0.0
            } else {
                compliance[k] * inv_dt2
            };
            let live = (wsum > 0.0) & (len > MIN_LENGTH);
            let c = len - rest[k];
            let within = holds_within_scalar(rest[k], sx[i] + dx[i], sy[i] + dy[i]);
            holds &= !live | ((c + alpha * lambda[k]).abs() <= within);
            // A dead row solves to zero.
            (unit[q], lens[q]) = if live {
                ([ex, ey], len)
            } else {
                ([0.0; 2], 1.0)
            };
            pivots[q] = if live { wsum + alpha } else { 1.0 };
            rhs[q] = if live { -c - alpha * lambda[k] } else { 0.0 };
        }
        holds
    }

    /// [`chain_newton`](Self::chain_newton) for a chain with no other in its group, in
    /// place and one lane wide: the same arithmetic in the same order, so the same bits,
    /// without copying the chain into rows and back or carrying three empty lanes, which on
    /// a lone 63-link rope cost more than the steps themselves. Returns whether the chain
    /// was left measured to hold.
    fn lone_chain_newton<const MODE: u8>(
        &mut self,
        sc: &mut TreeScratch,
        trees: &TreeLayout,
        t: usize,
        points: &mut PointsMut<'_>,
        inv_dt2: f32,
    ) -> bool {
        let converge = MODE != PBD || self.rigid_tree(trees, t);
        let steps = if converge { MAX_NEWTON_STEPS } else { 1 };
        let links = trees.tree_links(t);
        let chain = trees.chain(t);
        let n = links.len();
        for _ in 0..steps {
            // Measure every link: its offset, length, diagonal and right-hand side, and
            // whether the chain holds. The links do not wait on one another there, so
            // their square roots overlap; the elimination below, which must take them in
            // turn, is only paid for a chain that does not hold yet.
            let holds = {
                let p = points.parts();
                let all = ChainArrays {
                    sx: p.start_x,
                    sy: p.start_y,
                    dx: p.disp_x,
                    dy: p.disp_y,
                    w: p.inv_mass,
                    rest: &self.rest,
                    lambda: &self.lambda,
                    compliance: &self.compliance,
                };
                if trees.run[t] {
                    // Cut to the chain: the loop then reads slices, with no bound to check.
                    let (p0, k0) = (chain[0] as usize, links[0].constraint as usize);
                    let run = all.cut(p0..p0 + n + 1, k0..k0 + n);
                    Self::measure_chain::<MODE>(run, n, (|q| q, |q| q), converge, sc, inv_dt2)
                } else {
                    let point = |q: usize| chain[q] as usize;
                    let link = |q: usize| links[q].constraint as usize;
                    Self::measure_chain::<MODE>(all, n, (point, link), converge, sc, inv_dt2)
                }
            };
            if holds {
                return true;
            }
            let p = points.parts();
            let stepped = if trees.run[t] {
                // Cut to the chain, as the measurement is.
                let (p0, k0) = (chain[0] as usize, links[0].constraint as usize);
                let (pr, kr) = (p0..p0 + n + 1, k0..k0 + n);
                let arrays = StepArrays {
                    w: &p.inv_mass[pr.clone()],
                    dx: &mut p.disp_x[pr.clone()],
                    dy: &mut p.disp_y[pr],
                    lambda: &mut self.lambda[kr.clone()],
                    stiffness: &self.stiffness[kr],
                };
                Self::step_chain::<MODE>(arrays, n, (|q| q, |q| q), sc)
            } else {
                let arrays = StepArrays {
                    w: p.inv_mass,
                    dx: p.disp_x,
                    dy: p.disp_y,
                    lambda: &mut self.lambda,
                    stiffness: &self.stiffness,
                };
                let point = |q: usize| chain[q] as usize;
                let link = |q: usize| links[q].constraint as usize;
                Self::step_chain::<MODE>(arrays, n, (point, link), sc)
            };
            if !stepped {
                return false;
            }
        }
        false
    }

    /// The Newton step of [`lone_chain_newton`](Self::lone_chain_newton) on a measured
    /// chain (`sc` as [`measure_chain`](Self::measure_chain) left it): eliminate, substitute
    /// back, and move the points and multipliers of `at`, point `point(q)` and link
    /// `link(q)` being the chain's `q`-th. Returns `false`, with nothing moved, if a pivot
    /// vanished or the step is not finite.
    #[inline(always)]
    fn step_chain<const MODE: u8>(
        at: StepArrays<'_>,
        n: usize,
        (point, link): (impl Fn(usize) -> usize, impl Fn(usize) -> usize),
        sc: &mut TreeScratch,
    ) -> bool {
        let StepArrays {
            w,
            dx,
            dy,
            lambda,
            stiffness,
        } = at;
        let (unit, off, lens) = (&mut sc.unit[..n], &mut sc.upper[..n], &sc.len[..n]);
        let (pivots, rhs) = (&mut sc.diag[..n], &mut sc.rhs[..n]);
        // Eliminate: each diagonal becomes its inverse pivot, each right-hand side takes
        // the previous link's share.
        let mut regular = true;
        let (mut prev_n, mut prev_inv, mut prev_r) = ([0.0f32; 2], 0.0f32, 0.0f32);
        for q in 0..n {
            // The direction: the offset over its length, a division off the chain of
            // pivots (and 0 / 1 for a dead row).
            let inv_len = 1.0 / lens[q];
            let nq = [unit[q][0] * inv_len, unit[q][1] * inv_len];
            unit[q] = nq;
            let o = -w[point(q)] * dot(prev_n, nq);
            let pivot = pivots[q] - o * o * prev_inv;
            let r = rhs[q] - o * prev_inv * prev_r;
            regular &= pivot.abs() > f32::MIN_POSITIVE; // false for NaN too
            let inv = 1.0 / pivot;
            (off[q], pivots[q], rhs[q]) = (o, inv, r);
            (prev_n, prev_inv, prev_r) = (nq, inv, r);
        }
        if !regular {
            return false;
        }
        let (mut next, mut finite) = (0.0f32, true);
        for q in (0..n).rev() {
            let coupling = if q + 1 < n { off[q + 1] * next } else { 0.0 };
            next = (rhs[q] - coupling) * pivots[q];
            rhs[q] = next;
            finite &= next.is_finite();
        }
        if !finite {
            return false;
        }
        // Point q takes link q - 1's correction and gives link q's.
        let mut prev = [0.0f32; 2];
        for q in 0..=n {
            let cur = if q < n {
                let k = link(q);
                let dl = if MODE == PBD {
                    stiffness[k] * rhs[q]
                } else {
                    rhs[q]
                };
                lambda[k] += dl;
                [unit[q][0] * dl, unit[q][1] * dl]
            } else {
                [0.0; 2]
            };
            let i = point(q);
            dx[i] += w[i] * (prev[0] - cur[0]);
            dy[i] += w[i] * (prev[1] - cur[1]);
            prev = cur;
        }
        true
    }

    /// Whether every link of tree `t` has PBD stiffness 1: a rigid PBD tree is stepped
    /// until it holds, as XPBD is.
    fn rigid_tree(&self, trees: &TreeLayout, t: usize) -> bool {
        let links = trees.tree_links(t);
        links
            .iter()
            .all(|e| self.stiffness[e.constraint as usize] == 1.0)
    }

    /// Measures tree `t`: fills the offsets and lengths of `sc`, and returns the worst
    /// residual `|len - rest|` and whether the tree holds: every residual
    /// `C + alpha~ lambda` (`C` for PBD) within [`DIRECT_TOLERANCE`] of its rest length, or
    /// at the `f32` rounding floor of its coordinates.
    fn measure<const MODE: u8>(
        &self,
        sc: &mut TreeScratch,
        trees: &TreeLayout,
        t: usize,
        points: &PointsMut<'_>,
        inv_dt2: f32,
    ) -> (f32, bool) {
        let links = trees.tree_links(t);
        let (mut worst, mut holds) = (0.0f32, true);
        for (q, l) in links.iter().enumerate() {
            let k = l.constraint as usize;
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let e = points.offset(a, b);
            let len = e.norm();
            let live = points.inv_mass(a) + points.inv_mass(b) > 0.0 && len > MIN_LENGTH;
            sc.offset[q] = [e.x, e.y];
            sc.len[q] = if live { len } else { 0.0 };
            if live {
                let c = len - self.rest[k];
                worst = worst.max(if c.is_finite() {
                    c.abs()
                } else {
                    f32::INFINITY
                });
                let alpha = if MODE == PBD {
                    0.0
                } else {
                    self.compliance[k] * inv_dt2
                };
                let residual = (c + alpha * self.lambda[k]).abs();
                let at = points.position(a);
                holds &= residual <= holds_within_scalar(self.rest[k], at.x, at.y);
            }
        }
        (worst, holds)
    }

    /// One Newton step on tree `t` from the measurement in `sc`, along the start-of-substep
    /// directions if `start_dirs`. Returns `false`, moving nothing, if the tree is
    /// degenerate.
    fn newton_step<const MODE: u8>(
        &mut self,
        sc: &mut TreeScratch,
        trees: &TreeLayout,
        t: usize,
        points: &mut PointsMut<'_>,
        inv_dt2: f32,
        start_dirs: bool,
    ) -> bool {
        self.assemble_rows::<MODE>(sc, trees, t, points, inv_dt2, start_dirs);
        let solved = if trees.path[t] {
            solve_chain(sc, trees, t, points)
        } else {
            assemble_blocks(sc, trees, t, points);
            eliminate(sc, trees, t)
        };
        let links = trees.tree_links(t).len();
        if !(solved && sc.rhs[..links].iter().all(|x| x.is_finite())) {
            return false;
        }
        self.apply::<MODE>(sc, trees, t, points, 1.0);
        true
    }

    /// Applies the solved step in `sc` to tree `t`'s multipliers and points, `sign` times
    /// (-1 takes it back).
    fn apply<const MODE: u8>(
        &mut self,
        sc: &TreeScratch,
        trees: &TreeLayout,
        t: usize,
        points: &mut PointsMut<'_>,
        sign: f32,
    ) {
        let links = trees.tree_links(t);
        for (q, l) in links.iter().enumerate() {
            let k = l.constraint as usize;
            let dl = sign
                * if MODE == PBD {
                    self.stiffness[k] * sc.rhs[q]
                } else {
                    sc.rhs[q]
                };
            // lambda belongs to C = |p_b - p_a| - rest, the same either way round.
            self.lambda[k] += dl;
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let corr = Vec2::new(sc.along[q][0], sc.along[q][1]) * dl;
            points.translate(a, -corr * points.inv_mass(a));
            points.translate(b, corr * points.inv_mass(b));
        }
    }

    /// Fills the rows of tree `t`'s system from the measured offsets: the unit directions,
    /// the correction directions (the start-of-substep ones for SHAKE, link by link where
    /// they still agree with the current ones), the diagonal and the right-hand side.
    fn assemble_rows<const MODE: u8>(
        &self,
        sc: &mut TreeScratch,
        trees: &TreeLayout,
        t: usize,
        points: &PointsMut<'_>,
        inv_dt2: f32,
        start_dirs: bool,
    ) {
        let links = trees.tree_links(t);
        for (q, l) in links.iter().enumerate() {
            let k = l.constraint as usize;
            let len = sc.len[q];
            if len == 0.0 {
                (sc.unit[q], sc.along[q], sc.diag[q], sc.rhs[q]) = ([0.0; 2], [0.0; 2], 1.0, 0.0);
                continue;
            }
            let n = [sc.offset[q][0] / len, sc.offset[q][1] / len];
            sc.unit[q] = n;
            let (mut along, mut cos) = (n, 1.0);
            if start_dirs {
                let g = self.grad0[k];
                let c0 = dot(n, g);
                if c0 >= DIRECT_SHAKE_MIN_COS {
                    (along, cos) = (g, c0);
                }
            }
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let wsum = points.inv_mass(a) + points.inv_mass(b);
            let alpha = if MODE == PBD {
                0.0
            } else {
                self.compliance[k] * inv_dt2
            };
            sc.along[q] = along;
            sc.diag[q] = wsum * cos + alpha;
            sc.rhs[q] = -(len - self.rest[k]) - alpha * self.lambda[k];
        }
    }
}

/// The sign of link `l` at its local point `p`: +1 if `p` is its `b`, -1 if its `a`.
#[inline]
fn side(l: &TreeLink, p: usize) -> f32 {
    if l.ends[1] as usize == p { 1.0 } else { -1.0 }
}

/// Fills every point's block of couplings of tree `t` from the rows:
/// `A_ef = s_e s_f w_p (n_e . m_f)` for the links `e`, `f` that meet at `p`.
fn assemble_blocks(sc: &mut TreeScratch, trees: &TreeLayout, t: usize, points: &PointsMut<'_>) {
    let links = trees.tree_links(t);
    let first = trees.pstart[t] as usize;
    for (lp, &p) in trees.tree_points(t).iter().enumerate() {
        let (star, base) = trees.star(first + lp);
        let d = star.len();
        let w = points.inv_mass(p as usize);
        for (i, &e) in star.iter().enumerate() {
            let ne = sc.unit[e as usize];
            let se = side(&links[e as usize], lp);
            for (j, &f) in star.iter().enumerate() {
                sc.block[base + i * d + j] = if i == j {
                    0.0
                } else {
                    se * side(&links[f as usize], lp) * w * dot(ne, sc.along[f as usize])
                };
            }
        }
    }
}

/// Solves chain `t`'s tridiagonal system in place by the Thomas algorithm, the couplings of
/// link `q` and `q + 1` taken at the point they share: on return `sc.rhs` holds the step.
/// False if a pivot vanished.
fn solve_chain(sc: &mut TreeScratch, trees: &TreeLayout, t: usize, points: &PointsMut<'_>) -> bool {
    let links = trees.tree_links(t);
    let pts = trees.tree_points(t);
    let n = links.len();
    for (q, pair) in links.windows(2).enumerate() {
        let p = pair[0].pivot as usize;
        let s = side(&pair[0], p) * side(&pair[1], p) * points.inv_mass(pts[p] as usize);
        sc.upper[q] = s * dot(sc.unit[q], sc.along[q + 1]);
        sc.lower[q] = s * dot(sc.unit[q + 1], sc.along[q]);
    }
    solve_tridiagonal(&mut sc.diag[..n], &sc.lower, &sc.upper, &mut sc.rhs[..n])
}

/// Solves tree `t`'s system in place by leaf-first elimination (no fill; see
/// [`crate::chain`]): on return `sc.rhs` holds the step. False if a pivot vanished.
fn eliminate(sc: &mut TreeScratch, trees: &TreeLayout, t: usize) -> bool {
    let links = trees.tree_links(t);
    let first = trees.pstart[t] as usize;
    let star_of = |p: u32| trees.star(first + p as usize);
    for (q, l) in links.iter().enumerate() {
        let pivot = sc.diag[q];
        if pivot.is_nan() || pivot.abs() <= f32::MIN_POSITIVE {
            return false;
        }
        if l.pivot == u32::MAX {
            continue;
        }
        let (star, base) = star_of(l.pivot);
        let (d, i) = (star.len(), l.pivot_at as usize);
        // The links after q in the star are its later neighbours (the star is in order).
        for (jf, &f) in star.iter().enumerate().skip(i + 1) {
            let f = f as usize;
            let factor = sc.block[base + jf * d + i] / pivot;
            if factor == 0.0 {
                continue;
            }
            sc.diag[f] -= factor * sc.block[base + i * d + jf];
            for jg in i + 1..d {
                if jg != jf {
                    sc.block[base + jf * d + jg] -= factor * sc.block[base + i * d + jg];
                }
            }
            sc.rhs[f] -= factor * sc.rhs[q];
        }
    }
    for (q, l) in links.iter().enumerate().rev() {
        let mut x = sc.rhs[q];
        if l.pivot != u32::MAX {
            let (star, base) = star_of(l.pivot);
            let (d, i) = (star.len(), l.pivot_at as usize);
            for (jg, &g) in star.iter().enumerate().skip(i + 1) {
                x -= sc.block[base + i * d + jg] * sc.rhs[g as usize];
            }
        }
        sc.rhs[q] = x / sc.diag[q];
    }
    true
}

impl Stage for DistanceConstraints {
    /// The rest lengths (which muscles edit) and the multipliers of the last substep;
    /// the links themselves are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.a);
        out.u32s(&self.b);
        let multipliers: Vec<f32> = (0..self.len()).map(|k| self.multiplier(k)).collect();
        save_values(out, &self.rest, &multipliers, self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        input.expect_u32s("distance constraints", &self.a)?;
        input.expect_u32s("distance constraints", &self.b)?;
        let (rest, multipliers, inv_dt2) = load_values(
            input,
            "distance rest lengths",
            (self.len(), self.len()),
            true,
        )?;
        for (k, &r) in rest.iter().enumerate() {
            if r.to_bits() != self.rest[k].to_bits() {
                self.set_rest_length(k, r)
                    .map_err(|e| CoreError::BadState {
                        what: "distance rest lengths".into(),
                        why: e.to_string(),
                    })?;
            }
        }
        // A restore is not an edit: nothing wakes for it.
        self.edits = EditLog::default();
        self.inv_dt2 = inv_dt2;
        self.restored = Some(multipliers);
        Ok(())
    }

    fn name(&self) -> &str {
        "distance"
    }

    /// Links to solve: all of them, or while some points sleep the awake ones.
    fn has_work(&self) -> bool {
        match &self.awake {
            Some(awake) => !awake.links.is_empty(),
            None => !self.is_empty(),
        }
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        let all = self.a.iter().chain(&self.b).map(|&i| i as usize);
        verlet_core::check_indices("distance constraints", all, point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        for (&a, &b) in self.a.iter().zip(&self.b) {
            couplings.join(a as usize, b as usize);
        }
        true
    }

    /// Links whose points sleep are left out: the awake ones are solved as a set of their
    /// own, built anew at each change (for the coloured solver, filtered from the whole
    /// set's layout, which they would get alone too).
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.fold_awake();
        if sleeping.any() {
            self.split_awake(sleeping);
        }
    }

    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.inv_dt2 = ctx.inv_dt2;
        self.restored = None;
        if let Some(awake) = &mut self.awake {
            return awake.links.begin_substep(points, ctx);
        }
        if self.solver == InUse::Mesh {
            for block in self.current_mesh(points, true).blocks_mut() {
                if block.has_work() {
                    block.begin_substep(points, ctx);
                }
            }
            return;
        }
        if self.solver == InUse::Coloured {
            if self.colours_dirty {
                // Only after an edit: steady stepping allocates nothing.
                self.colours = ColourLayout::build(
                    &self.a,
                    &self.b,
                    &self.rest,
                    &self.compliance,
                    &self.stiffness,
                );
                self.colours_dirty = false;
            }
            let shake = self.projection == Projection::Shake;
            self.colours.begin_substep(points, shake);
            return;
        }
        self.lambda.fill(0.0);
        if self.solver == InUse::Direct && self.trees_dirty {
            self.lay_out_trees();
        }
        if self.projection == Projection::Shake {
            // SHAKE corrects along the gradients at the start of the substep.
            self.grad0.clear();
            self.grad0
                .extend(self.a.iter().zip(&self.b).map(|(&i, &j)| {
                    let g = points.start_offset(i as usize, j as usize);
                    let len = g.norm();
                    if len > MIN_LENGTH {
                        [g.x / len, g.y / len]
                    } else {
                        [0.0, 0.0]
                    }
                }));
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        if let Some(awake) = &mut self.awake {
            return awake.links.solve(points, ctx);
        }
        let h2 = ctx.inv_dt2;
        if self.solver == InUse::Direct && self.trees_dirty {
            self.lay_out_trees(); // solved before any substep began
        }
        match (self.solver, self.projection) {
            (InUse::GaussSeidel, projection) => {
                self.sweep_in_order(points, projection, h2, false);
                // One sweep a substep over a graph with loops can diverge (see
                // `crate::mesh`); forward then back cannot.
                if ctx.iterations == 1 && self.has_loops() {
                    self.sweep_in_order(points, projection, h2, true);
                }
            }
            (InUse::Direct, Projection::Pbd) => self.direct::<PBD>(points, h2),
            (InUse::Direct, Projection::Xpbd) => self.direct::<XPBD>(points, h2),
            (InUse::Direct, Projection::Shake) => self.direct::<SHAKE>(points, h2),
            (InUse::Coloured, p) => self.colours.sweep(points, p, ctx, self.forces, 1),
            (InUse::Mesh, _) => {
                // The forest, which carries the load to the pins, then the links that close
                // loops (see `crate::mesh` for why in this order), then the free parts.
                for block in self.current_mesh(points, false).blocks_mut() {
                    if block.has_work() {
                        block.solve(points, ctx);
                    }
                }
            }
        }
    }

    /// The coloured solver carries all the iterations on one frontier through a set large
    /// enough to be swept by frontier; the other solvers iterate as `solve` does.
    fn solve_iterations(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext, iterations: u32) {
        if let Some(awake) = &mut self.awake {
            return awake.links.solve_iterations(points, ctx, iterations);
        }
        if self.solver != InUse::Coloured {
            for k in 0..iterations {
                self.solve(points, &ctx.at(ctx.substep, ctx.iteration + k));
                // Every tree measured to hold, and no other stage to move a point before
                // the next iteration: it would measure them again and change nothing.
                if self.solver == InUse::Direct && self.direct.as_ref().is_some_and(|d| d.settled) {
                    break;
                }
            }
            return;
        }
        let (p, forces) = (self.projection, self.forces);
        self.colours.sweep(points, p, ctx, forces, iterations);
    }

    /// The largest `|length - rest|` over the awake links, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        if let Some(awake) = &self.awake {
            return awake.links.residual(points);
        }
        let worst = (0..self.len())
            .map(|k| {
                let (i, j) = (self.a[k] as usize, self.b[k] as usize);
                (points.offset(i, j).norm() - self.rest[k]).abs()
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }

    /// The largest `|length - rest|` over the set, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len())
            .map(|k| {
                let (i, j) = (self.a[k] as usize, self.b[k] as usize);
                ((points.position(j) - points.position(i)).norm() - self.rest[k]).abs()
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }

    /// A link's length over its rest length.
    fn strained(&self, points: &PointSlices<'_>, factor: f32, report: &mut dyn FnMut(usize, f32)) {
        for k in 0..self.len() {
            let rest = self.rest[k];
            if rest > 0.0 {
                let (i, j) = (self.a[k] as usize, self.b[k] as usize);
                let ratio = (points.position(j) - points.position(i)).norm() / rest;
                if verlet_core::stage::beyond(ratio, factor) {
                    report(k, ratio);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::{Point, Points, Vec2, integrate};

    /// One projection of one constraint, on points displaced by `disp` from their start.
    fn project(projection: Projection, masses: [f32; 2], disp: [Vec2; 2]) -> Points {
        let mut points = Points::new();
        points
            .add(Point::new(Vec2::new(0.0, 0.0)).with_mass(masses[0]))
            .unwrap();
        points
            .add(Point::new(Vec2::new(1.0, 0.0)).with_mass(masses[1]))
            .unwrap();
        let mut links = DistanceConstraints::new(projection);
        links.add(&points, 0, 1, Link::rigid()).unwrap();
        let ctx = StepContext::new(0.01, 1, 1, Vec2::zeros());
        integrate::predict(&mut points, 0.01, 0.0, Vec2::zeros(), Default::default());
        let mut view = PointsMut::from_slices(points.slices_mut());
        view.set_displacement(0, disp[0]);
        view.set_displacement(1, disp[1]);
        links.begin_substep(&mut view, &ctx);
        links.solve(&mut view, &ctx);
        integrate::commit(&mut points, 0.01);
        points
    }

    #[test]
    fn a_rigid_projection_restores_the_length_and_conserves_momentum() {
        for projection in [Projection::Pbd, Projection::Xpbd] {
            let disp = [Vec2::new(-0.1, 0.05), Vec2::new(0.2, 0.1)];
            let p = project(projection, [1.0, 3.0], disp);
            let (a, b) = (p.position(0).unwrap(), p.position(1).unwrap());
            assert!(
                ((b - a).norm() - 1.0).abs() < 1e-6,
                "{projection:?}: length {}",
                (b - a).norm()
            );
            // The correction moves the points along the link, weighted by inverse mass.
            let (ca, cb) = (a - disp[0], b - Vec2::new(1.0, 0.0) - disp[1]);
            assert!(
                (ca * 1.0 + cb * 3.0).norm() < 1e-6,
                "{projection:?}: momentum {ca:?} {cb:?}"
            );
        }
    }

    #[test]
    fn a_pinned_end_takes_none_of_the_correction() {
        let mut points = Points::new();
        points
            .add(Point::new(Vec2::new(0.0, 0.0)).pinned())
            .unwrap();
        points.add(Point::new(Vec2::new(0.0, -1.0))).unwrap();
        let mut links = DistanceConstraints::new(Projection::Xpbd);
        links.add(&points, 0, 1, Link::rigid()).unwrap();
        let ctx = StepContext::new(0.01, 1, 1, Vec2::zeros());
        let mut view = PointsMut::from_slices(points.slices_mut());
        view.set_displacement(1, Vec2::new(0.0, -0.5));
        links.solve(&mut view, &ctx);
        assert_eq!(view.position(0), Vec2::zeros());
        assert!((view.position(1).y + 1.0).abs() < 1e-6);
    }
}

#[cfg(test)]
mod eliminate_tests {
    use super::*;
    use crate::chain::layout;
    use verlet_core::{Damping, Point, Points, integrate};

    #[test]
    fn chains_solved_side_by_side_give_the_bits_each_gives_alone() {
        // Five chains of 5 to 9 links hung from pins and started sideways, so that they
        // swing and whip: one set solves four of them as one group of lanes and the fifth
        // alone, five sets each alone (in place, one lane wide). One substep of a 60 Hz
        // frame, so the Newton steps have work to do.
        let lengths = [5usize, 9, 2, 7, 4];
        let mut points = Points::new();
        let mut chains = Vec::new();
        for (c, &n) in lengths.iter().enumerate() {
            let first = points.len();
            for i in 0..=n {
                let p = Point::new(Vec2::new(0.1 * i as f32, -(c as f32)));
                let p = if i == 0 {
                    p.pinned()
                } else {
                    p.with_mass(0.1 * i as f32)
                };
                points.add(p).unwrap();
            }
            chains.push(
                (first..first + n)
                    .map(|i| (i, i + 1, Link::rigid()))
                    .collect::<Vec<_>>(),
            );
        }
        let mut together = DistanceConstraints::new(Projection::Xpbd);
        together.set_solver(Solver::Direct).unwrap();
        let mut apart: Vec<DistanceConstraints> = (0..lengths.len())
            .map(|_| {
                let mut d = DistanceConstraints::new(Projection::Xpbd);
                d.set_solver(Solver::Direct).unwrap();
                d
            })
            .collect();
        for (c, links) in chains.iter().enumerate() {
            together.add_all(&points, links.iter().copied()).unwrap();
            apart[c].add_all(&points, links.iter().copied()).unwrap();
        }
        let swing = |sets: &mut [DistanceConstraints]| {
            let mut p = points.clone();
            let (h, g) = (1.0 / 60.0, Vec2::new(0.0, -9.81));
            let ctx = StepContext::new(h, 1, 1, g);
            for step in 0..120 {
                integrate::predict(&mut p, h, if step == 0 { 0.0 } else { h }, g, Damping::NONE);
                let mut view = PointsMut::from_slices(p.slices_mut());
                for set in sets.iter_mut() {
                    set.begin_substep(&mut view, &ctx);
                    set.solve(&mut view, &ctx);
                }
                integrate::commit(&mut p, h);
            }
            p
        };
        let (one, three) = (
            swing(std::slice::from_mut(&mut together)),
            swing(&mut apart),
        );
        for i in 0..points.len() {
            let (x, y) = (one.position(i).unwrap(), three.position(i).unwrap());
            assert_eq!(
                (x.x.to_bits(), x.y.to_bits()),
                (y.x.to_bits(), y.y.to_bits()),
                "point {i}"
            );
        }
        // And they held.
        for k in 0..together.len() {
            let stretch = together.length(&one, k).unwrap() - together.rest_length(k).unwrap();
            assert!(stretch.abs() < 1e-4, "link {k}: {stretch} m");
        }
    }

    #[test]
    fn free_parts_swept_side_by_side_give_the_bits_of_insertion_order() {
        // Six free rings of 3 to 11 links (more parts than one group of lanes), their
        // links added in turn, one of each ring at a time, so that the mesh's free block
        // reorders them part by part: at one iteration (a forward and a back sweep, the
        // rings closing loops) and at two, under gravity with the points started apart
        // from rest, the mesh solver gives the bits of one insertion-order sweep.
        let sizes = [5usize, 11, 3, 8, 6, 4];
        let mut points = Points::new();
        let mut rings = Vec::new();
        for (r, &n) in sizes.iter().enumerate() {
            let first = points.len();
            for q in 0..n {
                let t = q as f32 / n as f32 * std::f32::consts::TAU;
                let at = Vec2::new(3.0 * r as f32 + t.cos(), (1.3 * t).sin());
                points
                    .add(Point::new(at).with_mass(0.5 + q as f32 * 0.1))
                    .unwrap();
            }
            rings.push(
                (0..n)
                    .map(move |q| (first + q, first + (q + 1) % n))
                    .collect::<Vec<_>>(),
            );
        }
        let longest = sizes.iter().copied().max().unwrap();
        let mut links = Vec::new();
        for q in 0..longest {
            for ring in &rings {
                if let Some(&(a, b)) = ring.get(q) {
                    links.push((a, b, Link::rigid().with_rest(0.8)));
                }
            }
        }
        for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
            for iterations in [1, 2] {
                let run = |solver: Solver| {
                    let mut set = DistanceConstraints::new(projection);
                    set.set_solver(solver).unwrap();
                    set.add_all(&points, links.iter().copied()).unwrap();
                    let mut p = points.clone();
                    let (h, g) = (1.0 / 240.0, Vec2::new(0.0, -9.81));
                    let ctx = StepContext::new(h, 1, iterations, g);
                    for step in 0..40 {
                        integrate::predict(
                            &mut p,
                            h,
                            if step == 0 { 0.0 } else { h },
                            g,
                            Damping::NONE,
                        );
                        let mut view = PointsMut::from_slices(p.slices_mut());
                        set.begin_substep(&mut view, &ctx);
                        for k in 0..iterations {
                            set.solve(&mut view, &ctx.at(0, k));
                        }
                        integrate::commit(&mut p, h);
                    }
                    let parts = set.mesh.as_ref().map_or(0, |m| m.free.parts.len());
                    let bits: Vec<u32> = (0..p.len())
                        .flat_map(|i| {
                            let x = p.position(i).unwrap();
                            [x.x.to_bits(), x.y.to_bits()]
                        })
                        .collect();
                    (bits, parts)
                };
                let (mesh, parts) = run(Solver::Mesh);
                assert_eq!(parts, sizes.len() + 1, "the free block knows its parts");
                let (in_order, _) = run(Solver::GaussSeidel);
                assert!(mesh == in_order, "{projection:?}, {iterations} iterations");
            }
        }
    }

    #[test]
    fn the_chain_kernel_solves_the_system_the_general_elimination_does() {
        // A zigzag chain of six links, its ends pointing either way, with unequal masses.
        let (a, b) = ([1u32, 1, 3, 3, 4, 6], [0u32, 2, 2, 4, 5, 5]);
        let trees = layout(&a, &b);
        assert_eq!(trees.path, vec![true]);
        let mut points = Points::new();
        for i in 0..7 {
            let p = Point::new(Vec2::new(i as f32, if i % 2 == 0 { 0.0 } else { 0.7 }));
            points.add(p.with_mass(1.0 + i as f32)).unwrap();
        }
        let view = PointsMut::from_slices(points.slices_mut());
        let mut sc = TreeScratch::default();
        sc.resize(&trees);
        let fill = |sc: &mut TreeScratch| {
            for (q, l) in trees.links.iter().enumerate() {
                let e = view.offset(
                    a[l.constraint as usize] as usize,
                    b[l.constraint as usize] as usize,
                );
                let n = e / e.norm();
                sc.unit[q] = [n.x, n.y];
                // Correction directions turned a little off the current ones, as SHAKE's are,
                // so the system is not symmetric.
                let m = Vec2::new(n.x - 0.1 * n.y, n.y + 0.1 * n.x).normalize();
                sc.along[q] = [m.x, m.y];
                sc.diag[q] = 2.0 + 0.25 * q as f32;
                sc.rhs[q] = 0.1 * (q as f32 - 2.5);
            }
        };
        fill(&mut sc);
        assemble_blocks(&mut sc, &trees, 0, &view);
        assert!(eliminate(&mut sc, &trees, 0));
        let general = sc.rhs.clone();
        fill(&mut sc);
        assert!(solve_chain(&mut sc, &trees, 0, &view));
        for (q, (&x, &g)) in sc.rhs.iter().zip(&general).enumerate() {
            assert!(
                (x - g).abs() <= 1e-6 * g.abs().max(1.0),
                "link {q}: {x} against {g}"
            );
            assert_ne!(g, 0.0);
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // a textbook dense elimination reads best indexed
    fn leaf_first_elimination_matches_a_dense_solve() {
        // A star: point 0 joined to 1, 2, 3; 3 joined to 4.
        let (a, b) = ([0u32, 0, 0, 3], [1u32, 2, 3, 4]);
        let trees = layout(&a, &b);
        let mut sc = TreeScratch::default();
        sc.resize(&trees);
        let m = 4;
        // An arbitrary diagonally dominant system in the layout's order.
        for q in 0..m {
            sc.diag[q] = 4.0 + q as f32;
            sc.rhs[q] = 1.0 + 0.5 * q as f32;
        }
        let mut dense = vec![vec![0.0f64; m]; m];
        for (q, row) in dense.iter_mut().enumerate() {
            row[q] = sc.diag[q] as f64;
        }
        for s in 0..trees.star_start.len() - 1 {
            let (star, base) = trees.star(s);
            let d = star.len();
            for i in 0..d {
                for j in 0..d {
                    if i != j {
                        let v = 0.3 + 0.1 * (i * d + j) as f32 + 0.05 * s as f32;
                        sc.block[base + i * d + j] = v;
                        dense[star[i] as usize][star[j] as usize] = v as f64;
                    }
                }
            }
        }
        let mut rhs: Vec<f64> = sc.rhs[..m].iter().map(|&x| x as f64).collect();
        // Dense Gaussian elimination.
        let mut a2 = dense.clone();
        for k in 0..m {
            for r in k + 1..m {
                let f = a2[r][k] / a2[k][k];
                for c in k..m {
                    a2[r][c] -= f * a2[k][c];
                }
                rhs[r] -= f * rhs[k];
            }
        }
        let mut x = vec![0.0f64; m];
        for k in (0..m).rev() {
            let mut v = rhs[k];
            for c in k + 1..m {
                v -= a2[k][c] * x[c];
            }
            x[k] = v / a2[k][k];
        }
        assert!(eliminate(&mut sc, &trees, 0));
        for q in 0..m {
            assert!(
                (sc.rhs[q] as f64 - x[q]).abs() < 1e-5,
                "link {q}: {} against {}",
                sc.rhs[q],
                x[q]
            );
        }
    }
}
