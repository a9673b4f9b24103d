//! Area constraints: closed polygons that keep (or inflate to, or deflate to) a target area.
//! The pressure that holds a jelly blob up.
//!
//! A polygon of `n` points has the shoelace area `A = 1/2 sum cross(p_i, p_{i+1})`, positive
//! when wound counter-clockwise (taken relative to its first point, which keeps precision far
//! from the origin). The constraint `C = A - A_target` has the gradient
//! `dA/dp_i = 1/2 perp(p_{i+1} - p_{i-1})` with `perp(x, y) = (y, -x)`: each point moves
//! along the outward normal of the chord between its neighbours. One correction
//! `dl = (-C - alpha~ lambda) / (sum w_i |dA/dp_i|^2 + alpha~)` moves every point by
//! `w_i dl dA/dp_i` (XPBD, `alpha~ = compliance / h^2`; PBD scales by stiffness instead).
//!
//! SHAKE moves every point along the gradient at the start of the substep instead, with the
//! denominator `sum w_i dA/dp_i . dA0/dp_i + alpha~`.
//!
//! `lambda / h^2` is the 2D pressure the polygon pushed with, in N/m (force per metre of
//! boundary). The compliance is in m^3/N: area change per unit of that pressure.
//!
//! Degenerate polygons stay finite: when every gradient vanishes (all points coincident)
//! or every point is pinned, the polygon is left as it is. Pressure acts on the enclosed
//! area whatever the winding, so a polygon squashed inside out (negative signed area) keeps
//! its size, mirrored, rather than being dragged through zero area: the constraint is
//! `|A| - A_target` with gradient `sign(A) dA/dp_i`. A flat polygon (zero area) opens
//! counter-clockwise.

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, Held, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2,
};

use crate::Projection;
use crate::distance::{SHAKE_MIN_COS, check_compliance, check_constraint, check_stiffness};
use crate::error::ConstraintError;
use crate::group::{Groups, load_values, save_values};

/// The parameters of one area constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct Area {
    /// Target area in m^2 (>= 0). `None` measures the polygon as it is, which must then be
    /// wound counter-clockwise with positive area.
    pub target: Option<f32>,
    /// PBD stiffness in [0, 1], used by [`Projection::Pbd`].
    pub stiffness: f32,
    /// XPBD compliance in m^3/N (>= 0), used by [`Projection::Xpbd`]; 0 is incompressible.
    pub compliance: f32,
}

impl Default for Area {
    fn default() -> Self {
        Area {
            target: None,
            stiffness: 1.0,
            compliance: 0.0,
        }
    }
}

impl Area {
    /// An incompressible polygon at its current area.
    pub fn incompressible() -> Self {
        Self::default()
    }

    /// The same constraint with target area `target` (m^2).
    pub fn with_target(mut self, target: f32) -> Self {
        self.target = Some(target);
        self
    }

    /// The same constraint with XPBD compliance `compliance` (m^3/N).
    pub fn with_compliance(mut self, compliance: f32) -> Self {
        self.compliance = compliance;
        self
    }

    /// The same constraint with PBD stiffness `stiffness` (in [0, 1]).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }

    /// Checks every parameter: a target (if given) finite and >= 0, stiffness in [0, 1],
    /// compliance finite and >= 0.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        if let Some(t) = self.target {
            check_area(t)?;
        }
        check_stiffness(self.stiffness)?;
        check_compliance(self.compliance)?;
        Ok(())
    }
}

fn check_area(t: f32) -> Result<f32, ConstraintError> {
    if t.is_finite() && t >= 0.0 {
        Ok(t)
    } else {
        Err(ConstraintError::InvalidArea(t))
    }
}

/// A set of area-preserving polygons, solved as one stage.
///
/// ```
/// use verlet_constraints::{Area, AreaConstraints, Projection};
/// use verlet_core::{Point, Points, math::vec2};
///
/// let mut points = Points::new();
/// let square = points.add_all(&[
///     Point::new(vec2(0.0, 0.0)), Point::new(vec2(1.0, 0.0)),
///     Point::new(vec2(1.0, 1.0)), Point::new(vec2(0.0, 1.0)),
/// ])?;
/// let mut areas = AreaConstraints::new(Projection::Xpbd);
/// let body = areas.add(&points, square, Area::incompressible())?;
/// assert_eq!(areas.target_area(body), Some(1.0));
/// areas.set_target_area(body, 1.5)?; // inflate by half
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct AreaConstraints {
    /// Every polygon's points, and the awake polygons while some points sleep.
    polygons: Groups,
    target: Vec<f32>,
    stiffness: Vec<f32>,
    compliance: Vec<f32>,
    lambda: Vec<f32>,
    inv_dt2: f32,
    projection: Projection,
    /// Scratch for the polygon being solved, reused every call.
    ring: Ring,
    /// Scratch for settling: the surface each point of the polygon is held against.
    held: Vec<Option<Vec2>>,
    /// What the edits since the world last asked touched ([`Stage::take_edit`]).
    edits: EditLog,
}

impl AreaConstraints {
    /// An empty set using `projection`.
    pub fn new(projection: Projection) -> Self {
        AreaConstraints {
            projection,
            ..Default::default()
        }
    }

    /// The number of polygons.
    pub fn len(&self) -> usize {
        self.target.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.target.is_empty()
    }

    /// The projection in use.
    pub fn projection(&self) -> Projection {
        self.projection
    }

    /// Switches the projection for every polygon of the set.
    pub fn set_projection(&mut self, projection: Projection) {
        self.projection = projection;
        self.edits.everything();
    }

    /// Adds a closed polygon over `polygon` (point indices, counter-clockwise) and returns
    /// its index.
    ///
    /// Rejected: fewer than 3 points, a point named twice, an index out of range, a polygon
    /// with no positive area when no target is given, a negative or non-finite target,
    /// stiffness or compliance out of range.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        polygon: impl IntoIterator<Item = usize>,
        area: Area,
    ) -> Result<usize, ConstraintError> {
        self.polygons.open(polygon, points.len())?;
        let target = match area.target {
            Some(t) => check_area(t),
            None => {
                let a = shoelace(self.polygons.pending(), &points.slices());
                if a > 0.0 && a.is_finite() {
                    Ok(a)
                } else {
                    Err(ConstraintError::NotCounterClockwise(a))
                }
            }
        };
        let params = target.and_then(|t| {
            let k = check_stiffness(area.stiffness)?;
            Ok((t, k, check_compliance(area.compliance)?))
        });
        match params {
            Ok((target, stiffness, compliance)) => {
                self.target.push(target);
                self.stiffness.push(stiffness);
                self.compliance.push(compliance);
                self.lambda.push(0.0);
                Ok(self.polygons.close(&mut self.edits))
            }
            Err(e) => {
                self.polygons.abandon();
                Err(e)
            }
        }
    }

    /// Removes every polygon from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len < self.len() {
            self.polygons.truncate(len, &mut self.edits);
            for v in [
                &mut self.target,
                &mut self.stiffness,
                &mut self.compliance,
                &mut self.lambda,
            ] {
                v.truncate(len);
            }
        }
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    /// The point indices of polygon `k`, in order.
    pub fn polygon(&self, k: usize) -> Option<impl ExactSizeIterator<Item = usize> + '_> {
        self.check(k).ok()?;
        Some(self.polygons.members(k).iter().map(|&i| i as usize))
    }

    /// The target area of polygon `k`, in m^2.
    pub fn target_area(&self, k: usize) -> Option<f32> {
        self.target.get(k).copied()
    }

    /// Sets the target area of polygon `k` (m^2, finite, >= 0): raise it to inflate, lower
    /// it to deflate. Takes effect from the next step.
    pub fn set_target_area(&mut self, k: usize, target: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.target[k] = check_area(target)?;
        self.edited(k);
        Ok(())
    }

    /// Sets the XPBD compliance of polygon `k` (m^3/N, >= 0).
    pub fn set_compliance(&mut self, k: usize, compliance: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.compliance[k] = check_compliance(compliance)?;
        self.edited(k);
        Ok(())
    }

    /// Sets the PBD stiffness of polygon `k` (in [0, 1]).
    pub fn set_stiffness(&mut self, k: usize, stiffness: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.stiffness[k] = check_stiffness(stiffness)?;
        self.edited(k);
        Ok(())
    }

    /// The current signed area of polygon `k` in `points`, in m^2.
    pub fn area<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        self.check(k).ok()?;
        let poly = self.polygons.members(k);
        let s = points.slices();
        poly.iter()
            .all(|&i| (i as usize) < s.len())
            .then(|| shoelace(poly, &s))
    }

    /// Records for the world that polygon `k`'s parameters changed.
    fn edited(&mut self, k: usize) {
        self.polygons.touch(k, &mut self.edits);
    }

    /// The 2D pressure polygon `k` pushed outward with over the last substep, in N/m.
    pub fn pressure(&self, k: usize) -> Option<f32> {
        Some(*self.lambda.get(k)? * self.inv_dt2)
    }
}

impl AreaConstraints {
    /// Fills the scratch for polygon `k`: each point relative to the first (small numbers,
    /// exact far from the origin) and its inverse mass. Returns the polygon's point count.
    fn gather(&mut self, points: &mut PointsMut<'_>, k: usize) -> usize {
        let poly = self.polygons.members(k);
        let (m, o) = (poly.len(), poly[0] as usize);
        let r = &mut self.ring;
        r.resize(m);
        let (x, y, weights) = (&mut r.x[1..=m], &mut r.y[1..=m], &mut r.w[..m]);
        if let Some(run) = self.polygons.run(k) {
            // The same offsets, read through slices with no bound to check.
            let p = points.parts();
            let (sx, sy) = (&p.start_x[run.clone()], &p.start_y[run.clone()]);
            let (dx, dy, w) = (
                &p.disp_x[run.clone()],
                &p.disp_y[run.clone()],
                &p.inv_mass[run],
            );
            // One array at a time, each loop a few vector instructions.
            let offsets = |out: &mut [f32], s: &[f32], d: &[f32]| {
                let (s0, d0) = (s[0], d[0]);
                for ((o, &s), &d) in out.iter_mut().zip(s).zip(d) {
                    *o = (s - s0) + (d - d0);
                }
            };
            offsets(x, sx, dx);
            offsets(y, sy, dy);
            weights.copy_from_slice(w);
        } else {
            for (q, &i) in poly.iter().enumerate() {
                let (rel, i) = (points.offset(o, i as usize), i as usize);
                (x[q], y[q], weights[q]) = (rel.x, rel.y, points.inv_mass(i));
            }
        }
        r.close(m);
        m
    }

    /// Polygon `k`'s compliance term and step scale, in a substep of `1 / h^2 = inv_dt2`:
    /// PBD scales the step by the stiffness, XPBD and SHAKE add `alpha / h^2`.
    fn factors(&self, k: usize, inv_dt2: f32) -> (f32, f32) {
        match self.projection {
            Projection::Pbd => (0.0, self.stiffness[k]),
            Projection::Xpbd | Projection::Shake => (self.compliance[k] * inv_dt2, 1.0),
        }
    }

    /// One projection of polygon `k` along its area's gradient (for `SHAKE`, along the
    /// gradient at the start of the substep where it agrees with the current one).
    #[inline]
    fn project<const SHAKE: bool>(&mut self, points: &mut PointsMut<'_>, k: usize, inv_dt2: f32) {
        // Every point relative to the first, then the area and, per point, the chord from
        // its previous to its next neighbour, whose quarter turn is twice the gradient.
        let m = self.gather(points, k);
        let (alpha, scale) = self.factors(k, inv_dt2);
        let poly = self.polygons.members(k);
        let r = &mut self.ring;
        if SHAKE {
            if let Some(run) = self.polygons.run(k) {
                let p = points.parts();
                let (sx, rx) = (&p.start_x[run.clone()], &p.resid_x[run.clone()]);
                let (sy, ry) = (&p.start_y[run.clone()], &p.resid_y[run]);
                start_chords(&mut r.start_x[..m], sx, rx);
                start_chords(&mut r.start_y[..m], sy, ry);
            } else {
                for q in 0..m {
                    let (before, after) = (
                        if q == 0 { m - 1 } else { q - 1 },
                        if q + 1 == m { 0 } else { q + 1 },
                    );
                    let start = points.start_offset(poly[before] as usize, poly[after] as usize);
                    (r.start_x[q], r.start_y[q]) = (start.x, start.y);
                }
            }
        }
        let (x, y, weights) = (&r.x[..m + 2], &r.y[..m + 2], &r.w[..m]);
        let (now_x, now_y) = (&mut r.now_x[..m], &mut r.now_y[..m]);
        let (start_x, start_y) = (&r.start_x[..m], &r.start_y[..m]);
        // One pass for the area, the chords and the denominators: sum w |grad|^2 for PBD
        // and XPBD; sum w grad . grad0 for SHAKE, which falls back to the current gradient
        // when the two disagree (a violent substep).
        let (mut twice, mut square, mut mixed) = (0.0f32, 0.0f32, 0.0f32);
        for q in 0..m {
            twice += x[q + 1] * y[q + 2] - y[q + 1] * x[q + 2];
            let now = Vec2::new(x[q + 2] - x[q], y[q + 2] - y[q]);
            (now_x[q], now_y[q]) = (now.x, now.y);
            let w = weights[q] * 0.25;
            square += w * now.norm_squared();
            if SHAKE {
                mixed += w * now.dot(&Vec2::new(start_x[q], start_y[q]));
            }
        }
        // The largest inverse mass by a plain comparison: the masses are never NaN, and
        // `f32::max`'s care for NaN made this a longer chain of instructions.
        let heaviest = weights
            .iter()
            .fold(0.0f32, |h, &w| if w > h { w } else { h });
        // Pressure acts on the enclosed area whatever the winding: a polygon turned inside
        // out (negative area) is held at the target size, mirrored, instead of being pulled
        // through zero.
        let area = 0.5 * twice;
        let sign = if area < 0.0 { -1.0 } else { 1.0 };
        let c = sign * area - self.target[k];
        let along_start = SHAKE && mixed >= SHAKE_MIN_COS * square;
        let denom = if along_start { mixed } else { square };
        let d = denom + alpha;
        if !(d.is_finite() && d > f32::MIN_POSITIVE) {
            return;
        }
        let (gx, gy) = if along_start {
            (start_x, start_y)
        } else {
            (&*now_x, &*now_y)
        };
        let rhs = c + alpha * self.lambda[k];
        let dl = scale * step(rhs, d, heaviest, || sign * 0.125 * curve(gx, gy, weights));
        if !dl.is_finite() {
            return;
        }
        self.lambda[k] += dl;
        let share = |q: usize| weights[q] * dl * 0.5 * sign;
        let run = self.polygons.run(k);
        translate_polygon(points, run, poly, |q| {
            let s = share(q);
            Vec2::new(gy[q] * s, -gx[q] * s)
        });
    }
}

/// Shoelace area of a polygon over committed positions, relative to its first point.
pub(crate) fn shoelace(poly: &[u32], s: &PointSlices<'_>) -> f32 {
    let o = s.position(poly[0] as usize);
    let mut twice = 0.0;
    let mut prev = Vec2::zeros();
    for &i in &poly[1..] {
        let p = s.position(i as usize) - o;
        twice += prev.x * p.y - prev.y * p.x;
        prev = p;
    }
    0.5 * twice
}

/// How far below its own size the curvature term of a step must stay for the linear step
/// to stand: a bound on the fraction of the violation the linear step leaves (see [`step`]).
/// At 1e-4 the 100 blobs of `cargo bench --bench step` took the second pass so often that a
/// frame cost 17-21 % more; at 1e-2 it costs 2 % more at 8 x 2 and 6.5 % at 1 x 7, and a
/// round polygon's true leftover is about a tenth of the bound (the bound counts the
/// corrections' shoelace at its largest; a regular `n`-gon's is `pi / n` of that).
const CURVED: f32 = 1e-2;

/// The multiplier step of one area projection: `rhs` is `c + alpha lambda`, `d` the
/// denominator `sum w |grad|^2 + alpha`, `heaviest` the largest inverse mass of the
/// polygon, and `curve()` the area's curvature along the correction.
///
/// The shoelace is a quadratic form, so moving every point by `dl` times its correction
/// changes the area by exactly `dl sum w |grad|^2 + dl^2 curve`: the step that meets the
/// target as far as compliance lets it is the root nearest zero of
/// `curve dl^2 + d dl + rhs = 0`. The linear step `-rhs / d` drops the square, and
/// overshoots once the polygon is far from its target; overshooting by more than the
/// violation made the error grow (a clockwise triangle of 0.7 m^2 asked for 3.1 went from
/// 3.8 m^2 off to 6.8; `tests/properties.rs` found it). Since `|curve| <= heaviest
/// sum w |grad|^2 / 2`, the linear step leaves at most `heaviest |rhs| / (2 d)` of the
/// violation: below [`CURVED`] it is taken as it is (every polygon near its target, with
/// the bits of the linear step, as every polygon of `tests/determinism.rs` is), and only
/// beyond it is the curvature measured, in a second pass. Without a real root, the step
/// that brings the error lowest is taken.
#[inline]
fn step(rhs: f32, d: f32, heaviest: f32, curve: impl FnOnce() -> f32) -> f32 {
    if heaviest * rhs.abs() <= CURVED * 2.0 * d {
        return -rhs / d;
    }
    let curve = curve();
    let disc = d * d - 4.0 * curve * rhs;
    if disc >= 0.0 {
        -2.0 * rhs / (d + disc.sqrt())
    } else {
        -d / (2.0 * curve)
    }
}

/// Twice the shoelace of the points' weighted corrections before the update's factor of
/// 1/2: `w_q` times a quarter turn of each point's chord `(gx[q], gy[q])`.
fn curve(gx: &[f32], gy: &[f32], weights: &[f32]) -> f32 {
    let d = |q: usize| Vec2::new(gy[q], -gx[q]) * weights[q];
    let m = weights.len();
    (0..m)
        .map(|q| {
            let (a, b) = (d(q), d(if q + 1 == m { 0 } else { q + 1 }));
            a.x * b.y - a.y * b.x
        })
        .sum()
}

/// Moves point `q` of polygon `poly` by `by(q)`: through slices cut to `run` when its
/// points are that run of indices in order, else one by one.
#[inline(always)]
fn translate_polygon(
    points: &mut PointsMut<'_>,
    run: Option<std::ops::Range<usize>>,
    poly: &[u32],
    by: impl Fn(usize) -> Vec2,
) {
    if let Some(run) = run {
        let p = points.parts();
        let (dx, dy) = (&mut p.disp_x[run.clone()], &mut p.disp_y[run]);
        for (q, (dx, dy)) in dx.iter_mut().zip(dy).enumerate() {
            let by = by(q);
            *dx += by.x;
            *dy += by.y;
        }
    } else {
        for (q, &i) in poly.iter().enumerate() {
            points.translate(i as usize, by(q));
        }
    }
}

/// One coordinate of each point's chord at the start of the substep, from its previous
/// neighbour to its next, for a polygon over a run of indices whose start coordinates and
/// their residuals are `s` and `r`: as [`PointsMut::start_offset`] forms it.
fn start_chords(out: &mut [f32], s: &[f32], r: &[f32]) {
    let m = out.len();
    let at = |a: usize, b: usize| (s[a] - s[b]) + (r[a] - r[b]);
    out[0] = at(1, m - 1);
    for ((o, s), r) in out[1..m - 1].iter_mut().zip(s.windows(3)).zip(r.windows(3)) {
        *o = (s[2] - s[0]) + (r[2] - r[0]);
    }
    out[m - 1] = at(0, m - 2);
}

/// The scratch of the polygon being solved, in flat arrays, sized once (after the first
/// substep it allocates nothing).
#[derive(Debug, Clone, Default)]
struct Ring {
    /// Point `q` relative to the polygon's first point is `(x[q + 1], y[q + 1])`; `x[0]`
    /// repeats the last point and `x[m + 1]` the first, so that point `q`'s neighbours are
    /// at `q` and `q + 2` without a wrap to test.
    x: Vec<f32>,
    y: Vec<f32>,
    /// Each point's inverse mass.
    w: Vec<f32>,
    /// Each point's chord from its previous neighbour to its next, whose quarter turn is
    /// twice the area's gradient there: now, and for SHAKE at the start of the substep.
    now_x: Vec<f32>,
    now_y: Vec<f32>,
    start_x: Vec<f32>,
    start_y: Vec<f32>,
}

impl Ring {
    /// Makes room for a polygon of `m` points (the arrays only grow; a polygon uses the
    /// front of each).
    #[inline]
    fn resize(&mut self, m: usize) {
        if self.w.len() >= m {
            return;
        }
        self.x.resize(m + 2, 0.0);
        self.y.resize(m + 2, 0.0);
        for v in [
            &mut self.w,
            &mut self.now_x,
            &mut self.now_y,
            &mut self.start_x,
            &mut self.start_y,
        ] {
            v.resize(m, 0.0);
        }
    }

    /// Copies the last of the `m` points before the first and the first after the last.
    fn close(&mut self, m: usize) {
        (self.x[0], self.y[0]) = (self.x[m], self.y[m]);
        (self.x[m + 1], self.y[m + 1]) = (self.x[1], self.y[1]);
    }
}

impl Stage for AreaConstraints {
    /// Corrected at once along its gradient: the world gives it the last word after the
    /// contacts.
    fn settles_on_contacts(&self) -> bool {
        true
    }

    /// One more correction of every polygon with a point on fixed geometry, along
    /// the area's gradient with each held point's share into its surface taken out (it may
    /// still slide along it): the linearised step to the target of the area as a function
    /// of the moves left. The momentum it adds is along the surfaces' normals only, as a
    /// frictionless surface's push would be.
    fn settle(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext, held: &[Held]) {
        for j in 0..self.polygons.awake_count() {
            let k = self.polygons.awake(j);
            let poly = self.polygons.members(k);
            // The held points between the polygon's lowest and highest index, found by one
            // search: none for most polygons, which cost no more than this.
            let in_order = self.polygons.run(k);
            let (lo, hi) = match &in_order {
                Some(run) => (run.start as u32, run.end as u32 - 1),
                None => poly
                    .iter()
                    .fold((u32::MAX, 0), |(lo, hi), &i| (lo.min(i), hi.max(i))),
            };
            let first = held.partition_point(|h| h.point < lo);
            let near = &held[first..first + held[first..].partition_point(|h| h.point <= hi)];
            if near.is_empty() {
                continue;
            }
            // Only a polygon on fixed geometry, and touching no other body, settles: one
            // pressed against another body moves with it, and is left to the iterations.
            // A polygon over a run of indices, as most are, holds every point in its range.
            let run = (hi - lo) as usize + 1 == poly.len();
            let member = |h: &&Held| run || poly.contains(&h.point);
            if near
                .iter()
                .filter(member)
                .any(|h| h.normal == Vec2::zeros())
            {
                continue;
            }
            if !near.iter().any(|h| member(&h)) {
                continue;
            }
            // Each member's surface: the first normal it is held along. Over a run in
            // order, in one walk of the held points (sorted by point, as `near` is); else
            // by a search for each member.
            self.held.clear();
            if in_order.is_some() {
                self.held.resize(poly.len(), None);
                for h in near {
                    self.held[(h.point - lo) as usize].get_or_insert(h.normal);
                }
            } else {
                self.held.extend(poly.iter().map(|&i| {
                    let at = near.partition_point(|h| h.point < i);
                    near.get(at).filter(|h| h.point == i).map(|h| h.normal)
                }));
            }
            let m = self.gather(points, k);
            let (alpha, scale) = self.factors(k, ctx.inv_dt2);
            let poly = self.polygons.members(k);
            let r = &mut self.ring;
            let (x, y, weights) = (&r.x[..m + 2], &r.y[..m + 2], &r.w[..m]);
            let mut twice = 0.0f32;
            for q in 0..m {
                twice += x[q + 1] * y[q + 2] - y[q + 1] * x[q + 2];
            }
            let area = 0.5 * twice;
            let sign = if area < 0.0 { -1.0 } else { 1.0 };
            let rhs = sign * area - self.target[k] + alpha * self.lambda[k];
            // The way the points move: along the gradient for a deficit, against it for an
            // excess. A held point keeps no share into its surface.
            let way = if rhs < 0.0 { 1.0 } else { -1.0 };
            let (gx, gy) = (&mut r.now_x[..m], &mut r.now_y[..m]);
            let held = &self.held[..m];
            let mut square = 0.0f32;
            for q in 0..m {
                let chord = Vec2::new(x[q + 2] - x[q], y[q + 2] - y[q]);
                let mut g = Vec2::new(chord.y, -chord.x) * (0.5 * sign);
                if let Some(n) = held[q]
                    && way * g.dot(&n) < 0.0
                {
                    g -= n * g.dot(&n);
                }
                (gx[q], gy[q]) = (g.x, g.y);
                square += weights[q] * g.norm_squared();
            }
            let d = square + alpha;
            if !(d.is_finite() && d > f32::MIN_POSITIVE) {
                continue;
            }
            let dl = -scale * rhs / d;
            if !dl.is_finite() {
                continue;
            }
            self.lambda[k] += dl;
            translate_polygon(points, in_order, poly, |q| {
                Vec2::new(gx[q], gy[q]) * (weights[q] * dl)
            });
        }
    }

    /// The target areas and the multipliers of the last substep; the polygons are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        self.polygons.save_structure(out);
        save_values(out, &self.target, &self.lambda, self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        self.polygons.check_structure("area polygons", input)?;
        (self.target, self.lambda, self.inv_dt2) = load_values(
            input,
            "area targets",
            (self.target.len(), self.target.len()),
            true,
        )?;
        Ok(())
    }

    fn name(&self) -> &str {
        "area"
    }

    fn has_work(&self) -> bool {
        !self.is_empty()
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        self.polygons.validate("area constraints", point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        self.polygons.couple(couplings);
        true
    }

    /// A polygon whose points sleep is skipped, and keeps reporting the pressure it held.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.polygons.set_sleeping(sleeping);
    }

    fn begin_substep(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        for j in 0..self.polygons.awake_count() {
            self.lambda[self.polygons.awake(j)] = 0.0;
        }
        self.inv_dt2 = ctx.inv_dt2;
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        let shake = self.projection == Projection::Shake;
        for j in 0..self.polygons.awake_count() {
            let k = self.polygons.awake(j);
            if shake {
                self.project::<true>(points, k, ctx.inv_dt2);
            } else {
                self.project::<false>(points, k, ctx.inv_dt2);
            }
        }
    }

    /// The largest `|area - target| / perimeter` over the set, in m: how far the boundary
    /// would have to move along its normal to close the gap.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = (0..self.polygons.awake_count())
            .map(|j| self.polygons.awake(j))
            .map(|k| {
                let poly = self.polygons.members(k);
                let (o, m) = (poly[0] as usize, poly.len());
                let (mut twice, mut perimeter) = (0.0f32, 0.0f32);
                for q in 0..m {
                    let (cur, next) = (poly[q] as usize, poly[(q + 1) % m] as usize);
                    let (r0, r1) = (points.offset(o, cur), points.offset(o, next));
                    twice += r0.x * r1.y - r0.y * r1.x;
                    perimeter += points.offset(cur, next).norm();
                }
                let gap = (0.5 * twice.abs() - self.target[k]).abs();
                if perimeter > 0.0 {
                    gap / perimeter
                } else {
                    0.0
                }
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }

    /// The largest `|area - target|` over the set, in m^2.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len())
            .map(|k| {
                let poly = self.polygons.members(k);
                (shoelace(poly, points) - self.target[k]).abs()
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }

    /// A polygon's area over its target: below `1 / factor` for a collapsed or inverted
    /// one (an inverted polygon's area is negative).
    fn strained(&self, points: &PointSlices<'_>, factor: f32, report: &mut dyn FnMut(usize, f32)) {
        for k in 0..self.len() {
            let target = self.target[k];
            if target > 0.0 {
                let poly = self.polygons.members(k);
                let ratio = shoelace(poly, points) / target;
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
    use verlet_core::{Point, Points};

    fn area_of(p: &[Vec2]) -> f64 {
        let n = p.len();
        0.5 * (0..n)
            .map(|i| {
                let (a, b) = (p[i], p[(i + 1) % n]);
                a.x as f64 * b.y as f64 - b.x as f64 * a.y as f64
            })
            .sum::<f64>()
    }

    #[test]
    fn the_area_gradient_matches_finite_differences() {
        // An irregular pentagon, one small XPBD step: each point's move is w dl grad_i, so
        // the move direction must match the numerical gradient of the shoelace area.
        let corners = [(0.0, 0.0), (1.2, -0.1), (1.5, 0.9), (0.4, 1.4), (-0.3, 0.6)]
            .map(|(x, y)| Vec2::new(x, y));
        let mut points = Points::new();
        let poly = points.add_all(&corners.map(Point::new)).unwrap();
        let mut areas = AreaConstraints::new(Projection::Xpbd);
        let a0 = area_of(&corners) as f32;
        areas
            .add(
                &points,
                poly,
                Area::incompressible().with_target(a0 * 1.001),
            )
            .unwrap();
        let ctx = StepContext::new(0.01, 1, 1, Vec2::zeros());
        let mut view = PointsMut::from_slices(points.slices_mut());
        areas.solve(&mut view, &ctx);
        let eps = 1e-4;
        for i in 0..5 {
            let mut plus = corners;
            let mut grad = [0.0f64; 2];
            for (axis, g) in grad.iter_mut().enumerate() {
                plus[i][axis] += eps;
                let up = area_of(&plus);
                plus[i][axis] -= 2.0 * eps;
                let down = area_of(&plus);
                plus[i][axis] += eps;
                *g = (up - down) / (2.0 * eps as f64);
            }
            let moved = view.displacement(i);
            let cos = (moved.x as f64 * grad[0] + moved.y as f64 * grad[1])
                / (moved.norm() as f64 * grad[0].hypot(grad[1]));
            assert!(
                cos > 1.0 - 1e-6,
                "point {i}: moved {moved:?}, gradient {grad:?}"
            );
        }
        let after: Vec<Vec2> = (0..5).map(|i| view.position(i)).collect();
        assert!((area_of(&after) / (a0 as f64 * 1.001) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_polygon_over_a_run_of_indices_gets_the_bits_of_one_over_scattered_indices() {
        // The same heptagon, its points stored in order (a run, read through slices) and
        // shuffled among others (read point by point): every projection moves each corner
        // by the same bits, through a settle-free solve of several iterations, the second
        // pass of the step included (the target is far off).
        let corners = [
            (0.0, 0.0),
            (1.2, -0.1),
            (1.9, 0.5),
            (1.5, 0.9),
            (0.8, 1.6),
            (0.4, 1.4),
            (-0.3, 0.6),
        ];
        let masses = [1.0, 2.0, 0.5, 1.0, 3.0, 1.5, 0.0];
        let order = [5, 2, 6, 0, 3, 1, 4]; // where corner q is stored in the shuffled set
        for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
            let run = |shuffled: bool| {
                let mut points = Points::new();
                let slots = if shuffled {
                    order.len() + 2
                } else {
                    order.len()
                };
                let at = |q: usize| if shuffled { order[q] + 1 } else { q };
                let corner = |i: usize| (0..7).find(|&q| at(q) == i);
                for i in 0..slots {
                    let p = match corner(i) {
                        Some(q) if masses[q] > 0.0 => {
                            Point::new(Vec2::new(corners[q].0, corners[q].1)).with_mass(masses[q])
                        }
                        Some(q) => Point::new(Vec2::new(corners[q].0, corners[q].1)).pinned(),
                        None => Point::new(Vec2::new(9.0, 9.0)),
                    };
                    points.add(p).unwrap();
                }
                let mut areas = AreaConstraints::new(projection);
                let target = Area::incompressible()
                    .with_target(4.0)
                    .with_compliance(1e-4);
                areas.add(&points, (0..7).map(at), target).unwrap();
                assert_eq!(areas.polygons.run(0).is_some(), !shuffled);
                let ctx = StepContext::new(0.01, 1, 4, Vec2::zeros());
                let mut view = PointsMut::from_slices(points.slices_mut());
                for q in 0..7 {
                    view.translate(at(q), Vec2::new(0.01 * q as f32, -0.02));
                }
                areas.begin_substep(&mut view, &ctx);
                for _ in 0..4 {
                    areas.solve(&mut view, &ctx);
                }
                let moved: Vec<[u32; 2]> = (0..7)
                    .map(|q| view.displacement(at(q)).map(f32::to_bits).into())
                    .collect();
                (moved, areas.lambda[0].to_bits())
            };
            assert_eq!(run(false), run(true), "{projection:?}");
        }
    }
}
