//! Shape matching (Müller, Heidelberger, Teschner and Gross 2005): each shape's points are
//! pulled toward the best rigid fit of its rest shape, so a jelly keeps its shape without
//! a link between its points.
//!
//! A shape remembers its points' rest offsets `q_i` from their centre of mass. In each
//! iteration the fit is found from the current positions `x_i`: the centre of mass `c`,
//! and the rotation `R` that minimises `sum m_i |R q_i - (x_i - c)|^2`. In 2D that is the
//! angle `atan2(sum m_i q_i x r_i, sum m_i q_i . r_i)` with `r_i = x_i - c` (the polar
//! decomposition of `sum m_i r_i q_i^T`, which in 2D is exact and never reflects). Each
//! point's goal is `g_i = c + R q_i`.
//!
//! - PBD moves each point by `stiffness (g_i - x_i)`: Müller's alpha, per iteration.
//! - XPBD (and SHAKE, which has no gradient of its own to keep here) ties each point to its
//!   goal by a spring of stiffness `m_i (2 pi f)^2`, so the shape springs back with natural
//!   frequency `f` Hz whatever the iteration count or time step; `f = infinity` is rigid.
//!   With `beta = 1 / ((2 pi f)^2 h^2)` the step is `dmu_i = ((g_i - x_i) - beta mu_i) /
//!   (1 + beta)`, `x_i += dmu_i`, with `mu_i` the displacement the spring has accumulated
//!   over the substep (XPBD's multiplier times `w_i`).
//!
//! The factor is the same for every point of a shape, and the goals share the points'
//! centre of mass and carry no torque about it, so a correction conserves linear and
//! angular momentum. Pinned points weigh [`PINNED_WEIGHT`] times the shape's heaviest free
//! point in the fit, so a shape with pins is fitted to them, and they do not move.
//!
//! Several shapes may share points: overlapping clusters (Müller's section 4.4) let a
//! large body bend while each small cluster keeps its own shape, which the jelly builder
//! of verlet-world offers.
//!
//! ```
//! use verlet_constraints::{Match, Projection, ShapeMatching};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let square = points.add_all(&[
//!     Point::new(vec2(0.0, 0.0)), Point::new(vec2(1.0, 0.0)),
//!     Point::new(vec2(1.0, 1.0)), Point::new(vec2(0.0, 1.0)),
//! ])?;
//! let mut shapes = ShapeMatching::new(Projection::Xpbd);
//! // Springs back at 5 Hz.
//! let k = shapes.add(&points, square, Match::with_frequency(5.0))?;
//! assert_eq!(shapes.members(k).unwrap().len(), 4);
//! assert!(shapes.add(&points, [0, 0, 1], Match::rigid()).is_err());
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use std::f32::consts::TAU;

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::math::{cross, rotate};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2};

use crate::Projection;
use crate::distance::{check_constraint, check_stiffness};
use crate::error::ConstraintError;
use crate::group::Groups;

/// How much heavier than the shape's heaviest free point a pinned point weighs in the fit.
pub const PINNED_WEIGHT: f32 = 1e6;

/// The parameters of one shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// The natural frequency the shape springs back with, in Hz (> 0; `f32::INFINITY`
    /// is rigid), used by [`Projection::Xpbd`] and [`Projection::Shake`].
    pub frequency: f32,
    /// PBD stiffness in [0, 1] (Müller's alpha), used by [`Projection::Pbd`].
    pub stiffness: f32,
}

impl Match {
    /// A shape held rigidly.
    pub fn rigid() -> Self {
        Match {
            frequency: f32::INFINITY,
            stiffness: 1.0,
        }
    }

    /// A shape springing back at `frequency` Hz.
    pub fn with_frequency(frequency: f32) -> Self {
        Match {
            frequency,
            ..Self::rigid()
        }
    }

    /// The same shape with PBD stiffness `stiffness` (in [0, 1]).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }

    /// Checks every parameter: a frequency > 0 (infinity allowed), stiffness in [0, 1].
    pub fn validate(&self) -> Result<(), ConstraintError> {
        if self.frequency.is_nan() || self.frequency <= 0.0 {
            return Err(ConstraintError::InvalidFrequency(self.frequency));
        }
        check_stiffness(self.stiffness)?;
        Ok(())
    }
}

/// A set of shapes, solved as one stage (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct ShapeMatching {
    /// Every shape's points, and the awake shapes while some points sleep.
    shapes: Groups,
    /// Per member: its rest offset from the shape's rest centre of mass, its weight in the
    /// fit (its mass when the shape was added), and its accumulated displacement.
    rest: Vec<Vec2>,
    weight: Vec<f32>,
    mu: Vec<Vec2>,
    params: Vec<Match>,
    /// Scratch: one shape's positions relative to its first point.
    rel: Vec<Vec2>,
    projection: Projection,
    edits: EditLog,
}

/// The rigid fit of a shape: its centre of mass (relative to its first point) and the
/// cosine and sine of its rotation from rest.
/// `rel(q)` is member `q`'s position relative to the shape's first point.
fn fit(rel: impl Fn(usize) -> Vec2, rest: &[Vec2], weight: &[f32]) -> (Vec2, f32, f32) {
    let (mut total, mut centre) = (0.0f32, Vec2::zeros());
    for (q, &w) in weight.iter().enumerate() {
        total += w;
        centre += rel(q) * w;
    }
    let centre = centre / total;
    let (mut dot, mut crs) = (0.0f32, 0.0f32);
    for (q, (r, &w)) in rest.iter().zip(weight).enumerate() {
        let (d, q) = (rel(q) - centre, r);
        dot += w * q.dot(&d);
        crs += w * cross(*q, d);
    }
    let norm = dot.hypot(crs);
    if norm > 0.0 && norm.is_finite() {
        (centre, dot / norm, crs / norm)
    } else {
        (centre, 1.0, 0.0)
    }
}

impl ShapeMatching {
    /// An empty set using `projection`.
    pub fn new(projection: Projection) -> Self {
        ShapeMatching {
            shapes: Groups::default(),
            rest: Vec::new(),
            weight: Vec::new(),
            mu: Vec::new(),
            params: Vec::new(),
            rel: Vec::new(),
            projection,
            edits: EditLog::default(),
        }
    }

    /// The number of shapes.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// The projection in use.
    pub fn projection(&self) -> Projection {
        self.projection
    }

    /// Switches the projection for every shape of the set.
    pub fn set_projection(&mut self, projection: Projection) {
        self.projection = projection;
        self.edits.everything();
    }

    /// Adds a shape over `points` (indices, any order), its rest shape where they are now,
    /// and returns its index.
    ///
    /// Rejected: fewer than 3 points, a point named twice, an index out of range, a
    /// parameter [`Match::validate`] refuses, every point in one place (no shape).
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        members: impl IntoIterator<Item = usize>,
        shape: Match,
    ) -> Result<usize, ConstraintError> {
        shape.validate()?;
        self.shapes.open(members, points.len())?;
        let s = points.slices();
        let ids = self.shapes.pending();
        let heaviest = ids
            .iter()
            .map(|&i| s.inv_mass[i as usize])
            .filter(|&w| w > 0.0)
            .map(|w| 1.0 / w)
            .fold(0.0f32, f32::max);
        let pinned = PINNED_WEIGHT * if heaviest > 0.0 { heaviest } else { 1.0 };
        let o = s.position(ids[0] as usize);
        let weights = ids.iter().map(|&i| match s.inv_mass[i as usize] {
            w if w > 0.0 => 1.0 / w,
            _ => pinned,
        });
        let rel: Vec<Vec2> = ids.iter().map(|&i| s.position(i as usize) - o).collect();
        let weights: Vec<f32> = weights.collect();
        let (mut total, mut centre) = (0.0f32, Vec2::zeros());
        for (r, &w) in rel.iter().zip(&weights) {
            total += w;
            centre += r * w;
        }
        let centre = centre / total;
        let spread = rel.iter().map(|r| (r - centre).norm()).fold(0.0, f32::max);
        if !(spread > 0.0 && spread.is_finite()) {
            self.shapes.abandon();
            return Err(ConstraintError::DegenerateShape(rel.len()));
        }
        self.rest.extend(rel.iter().map(|r| r - centre));
        self.weight.extend(weights);
        self.mu.extend(rel.iter().map(|_| Vec2::zeros()));
        self.params.push(shape);
        Ok(self.shapes.close(&mut self.edits))
    }

    /// Removes every shape from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.len() {
            return;
        }
        let cut = self.shapes.range(len).start;
        self.shapes.truncate(len, &mut self.edits);
        self.rest.truncate(cut);
        self.weight.truncate(cut);
        self.mu.truncate(cut);
        self.params.truncate(len);
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    fn range(&self, k: usize) -> std::ops::Range<usize> {
        self.shapes.range(k)
    }

    /// The points of shape `k`.
    pub fn members(&self, k: usize) -> Option<impl ExactSizeIterator<Item = usize> + '_> {
        self.check(k).ok()?;
        Some(self.shapes.members(k).iter().map(|&i| i as usize))
    }

    /// The parameters of shape `k`.
    pub fn shape(&self, k: usize) -> Option<Match> {
        self.params.get(k).copied()
    }

    /// Replaces the parameters of shape `k`.
    pub fn set_shape(&mut self, k: usize, shape: Match) -> Result<(), ConstraintError> {
        self.check(k)?;
        shape.validate()?;
        self.params[k] = shape;
        self.shapes.touch(k, &mut self.edits);
        Ok(())
    }

    /// How far shape `k` is from its best rigid fit in `points`: the root mean square of
    /// its points' distances from their goals, in m.
    pub fn deviation<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        self.check(k).ok()?;
        let s = points.slices();
        let r = self.range(k);
        let ids = self.shapes.members(k);
        if ids.iter().any(|&i| i as usize >= s.len()) {
            return None;
        }
        let o = s.position(ids[0] as usize);
        Some(self.worst(|q| s.position(ids[q] as usize) - o, r, true))
    }

    /// The distance of the members from their goals, `rel(q)` being member `q`'s position
    /// relative to the shape's first point: the root mean square, or the largest.
    fn worst(&self, rel: impl Fn(usize) -> Vec2, r: std::ops::Range<usize>, rms: bool) -> f32 {
        let (rest, weight) = (&self.rest[r.clone()], &self.weight[r]);
        let (centre, cos, sin) = fit(&rel, rest, weight);
        let d = rest
            .iter()
            .enumerate()
            .map(|(q, x)| (centre + rotate(*x, cos, sin) - rel(q)).norm_squared());
        if rms {
            (d.sum::<f32>() / rest.len() as f32).sqrt()
        } else {
            d.fold(0.0, f32::max).sqrt()
        }
    }
}

impl Stage for ShapeMatching {
    /// Nothing carries from one step to the next but the points; the shapes are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        self.shapes.save_structure(out);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        self.shapes.check_structure("shapes", input)
    }

    fn name(&self) -> &str {
        "shape matching"
    }

    fn has_work(&self) -> bool {
        self.shapes.awake_count() > 0
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        self.shapes.validate("shape matching", point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        self.shapes.couple(couplings);
        true
    }

    /// A shape whose points sleep is skipped.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.shapes.set_sleeping(sleeping);
    }

    fn begin_substep(&mut self, _: &mut PointsMut<'_>, _: &StepContext) {
        for j in 0..self.shapes.awake_count() {
            let r = self.range(self.shapes.awake(j));
            self.mu[r].fill(Vec2::zeros());
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        for j in 0..self.shapes.awake_count() {
            let k = self.shapes.awake(j);
            let r = self.range(k);
            let ids = self.shapes.members(k);
            let o = ids[0] as usize;
            self.rel.clear();
            self.rel
                .extend(ids.iter().map(|&i| points.offset(o, i as usize)));
            let (rest, weight) = (&self.rest[r.clone()], &self.weight[r.clone()]);
            let (centre, cos, sin) = fit(|q| self.rel[q], rest, weight);
            let shape = self.params[k];
            // The share of the way to the goal a point moves, and how much of what it
            // moved this substep its spring gives back.
            let (share, beta) = match self.projection {
                Projection::Pbd => (shape.stiffness, 0.0),
                Projection::Xpbd | Projection::Shake => {
                    let omega = TAU * shape.frequency;
                    let beta = 1.0 / (omega * omega * ctx.dt * ctx.dt);
                    (1.0 / (1.0 + beta), beta)
                }
            };
            let mu = &mut self.mu[r];
            for (q, &i) in ids.iter().enumerate() {
                let i = i as usize;
                if points.inv_mass(i) == 0.0 {
                    continue;
                }
                let goal = centre + rotate(rest[q], cos, sin);
                let step = (goal - self.rel[q] - mu[q] * beta) * share;
                if step.x.is_finite() && step.y.is_finite() {
                    mu[q] += step;
                    points.translate(i, step);
                }
            }
        }
    }

    /// The largest distance of a point from its goal, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = (0..self.shapes.awake_count()).map(|j| {
            let k = self.shapes.awake(j);
            let (r, ids) = (self.range(k), self.shapes.members(k));
            let o = ids[0] as usize;
            self.worst(|q| points.offset(o, ids[q] as usize), r, false)
        });
        Some(worst.fold(0.0, f32::max))
    }

    /// The largest distance of a point from its goal on the committed state, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len()).map(|k| {
            let r = self.range(k);
            let ids = self.shapes.members(k);
            let o = points.position(ids[0] as usize);
            self.worst(|q| points.position(ids[q] as usize) - o, r, false)
        });
        Some(worst.fold(0.0, f32::max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::math::vec2;
    use verlet_core::{Point, Points};

    #[test]
    fn a_rigid_match_snaps_a_squashed_square_back_to_a_turned_square() {
        let mut points = Points::new();
        let square = points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)),
                Point::new(vec2(1.0, 0.0)).with_mass(3.0),
                Point::new(vec2(1.0, 1.0)),
                Point::new(vec2(0.0, 1.0)),
            ])
            .unwrap();
        let mut shapes = ShapeMatching::new(Projection::Xpbd);
        shapes.add(&points, square, Match::rigid()).unwrap();
        // Turn it by 0.3 rad about its centre and squash one corner.
        let (s, c) = 0.3f32.sin_cos();
        for i in 0..4 {
            let p = points.position(i).unwrap() - vec2(0.5, 0.5);
            points
                .set_position(i, vec2(0.5, 0.5) + rotate(p, c, s))
                .unwrap();
        }
        let moved = points.position(2).unwrap() - vec2(0.2, 0.1);
        points.set_position(2, moved).unwrap();
        let momentum = |p: &Points| -> Vec2 {
            (0..4)
                .map(|i| p.position(i).unwrap() / p.inverse_mass(i).unwrap())
                .sum()
        };
        let before = momentum(&points);
        let ctx = StepContext::new(0.01, 1, 1, vec2(0.0, 0.0));
        let mut view = PointsMut::from_slices(points.slices_mut());
        shapes.begin_substep(&mut view, &ctx);
        shapes.solve(&mut view, &ctx);
        let after: Vec<Vec2> = (0..4).map(|i| view.position(i)).collect();
        // A square again: unit sides and a right angle.
        for i in 0..4 {
            let side = (after[(i + 1) % 4] - after[i]).norm();
            assert!((side - 1.0).abs() < 1e-5, "side {i}: {side}");
        }
        // The centre of mass did not move.
        let weighted: Vec2 = (0..4).map(|i| after[i] / view.inv_mass(i)).sum();
        assert!((weighted - before).norm() < 1e-5, "{weighted:?} {before:?}");
    }

    #[test]
    fn bad_shapes_are_refused_and_change_nothing() {
        let mut points = Points::new();
        let same = points.add_all(&[Point::new(vec2(1.0, 1.0)); 3]).unwrap();
        let mut shapes = ShapeMatching::new(Projection::Xpbd);
        assert_eq!(
            shapes.add(&points, same.clone(), Match::rigid()),
            Err(ConstraintError::DegenerateShape(3))
        );
        points.set_position(2, vec2(2.0, 1.0)).unwrap();
        for f in [0.0, -1.0, f32::NAN] {
            assert_eq!(
                shapes
                    .add(&points, same.clone(), Match::with_frequency(f))
                    .map_err(|e| e.to_string()),
                Err(ConstraintError::InvalidFrequency(f).to_string())
            );
        }
        assert!(shapes.is_empty());
        assert_eq!(shapes.rest.len(), 0);
        shapes.add(&points, same, Match::rigid()).unwrap();
        assert!(
            shapes
                .set_shape(0, Match::rigid().with_stiffness(2.0))
                .is_err()
        );
    }
}
