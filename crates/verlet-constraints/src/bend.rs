//! Bending constraints: the angle between consecutive segments held at a rest angle, for a
//! rope's stiffness, cloth's bending and a creature's spine.
//!
//! A bend joins three points `a`, `b`, `c`: the segments `u = b - a` and `v = c - b` meet
//! at `b` with the signed angle `theta = atan2(u x v, u . v)`, positive counter-clockwise.
//! The constraint is `C = theta - theta_rest`, wrapped into (-pi, pi], with the gradients
//!
//! - `dtheta/da = perp(u) / |u|^2`, `dtheta/dc = perp(v) / |v|^2`,
//! - `dtheta/db = -(dtheta/da + dtheta/dc)`,
//!
//! (`perp(x, y) = (-y, x)`), which sum to zero, so a correction moves no centre of mass.
//! One correction is `dl = (-C - alpha~ lambda) / (sum w_i |grad_i|^2 + alpha~)` along
//! `w_i grad_i`, with `alpha~ = compliance / h^2` (XPBD); PBD scales it by a stiffness
//! instead. SHAKE is taken as XPBD: moving the points along the start-of-substep gradients
//! was measured, and blew a ring of bends up where XPBD holds it (its links strained 2.1e2
//! at 8 x 2 against 2.0e-1, both sweeping forward only; `cargo run --release --example
//! catalogue_sweep -- bends`): an angle's gradient turns with its segments and scales with
//! their inverse length, so the start's says little about where to push.
//!
//! Bends are solved one at a time in insertion order. Where the pairs of outer points of
//! the set's bends close a loop (a ring, a cloth bent along its rows and columns), a
//! substep of one iteration sweeps forward and then back, as the distance set does for
//! loops (see [`crate::mesh`]), and the iterations of a longer substep alternate their
//! direction: two forward sweeps a substep strained the ring's links 2.0e-1 at 8 x 2,
//! alternate ones 2.8e-3. For a rope that bends but does not stretch, whose links and
//! bends must carry a load together, see [`crate::rod`].
//!
//! Where the correction is undefined — a segment of zero length, or all three points
//! pinned — the bend is skipped and the points stay as they are.
//!
//! ```
//! use verlet_constraints::{Bend, BendConstraints, Projection};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let rope = points.add_all(&[
//!     Point::new(vec2(0.0, 0.0)), Point::new(vec2(1.0, 0.0)), Point::new(vec2(2.0, 0.0)),
//!     Point::new(vec2(2.7, 0.7)),
//! ])?;
//! let mut bends = BendConstraints::new(Projection::Xpbd);
//! // Every joint of the polyline at its current angle, with a compliance of 0.01 rad/(N m).
//! let added = bends.add_chain(&points, rope, verlet_constraints::Bend::rigid().with_compliance(0.01))?;
//! assert_eq!(added.len(), 2);
//! assert!((bends.rest_angle(1).unwrap() - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
//! assert!(bends.add(&points, 0, 1, 1, Bend::rigid()).is_err());
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use std::f32::consts::{PI, TAU};
use std::ops::Range;

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::math::{perp, signed_angle};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2};

use crate::Projection;
use crate::chain::ForestCheck;
use crate::distance::{
    MIN_LENGTH, check_compliance, check_constraint, check_point, check_stiffness,
};
use crate::error::ConstraintError;
use crate::group::{load_values, save_values};

/// The parameters of one bend.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct Bend {
    /// The rest angle in rad, in [-pi, pi], counter-clockwise from the first segment to
    /// the second. `None` measures the current angle, so the bend starts satisfied.
    pub rest: Option<f32>,
    /// PBD stiffness in [0, 1], used by [`Projection::Pbd`].
    pub stiffness: f32,
    /// XPBD compliance in rad/(N m) (>= 0), used by [`Projection::Xpbd`] and
    /// [`Projection::Shake`]; 0 is rigid.
    pub compliance: f32,
}

impl Default for Bend {
    fn default() -> Self {
        Bend {
            rest: None,
            stiffness: 1.0,
            compliance: 0.0,
        }
    }
}

impl Bend {
    /// A rigid bend at the current angle.
    pub fn rigid() -> Self {
        Self::default()
    }

    /// The same bend with rest angle `rest` (rad).
    pub fn with_rest(mut self, rest: f32) -> Self {
        self.rest = Some(rest);
        self
    }

    /// The same bend with XPBD compliance `compliance` (rad/(N m)).
    pub fn with_compliance(mut self, compliance: f32) -> Self {
        self.compliance = compliance;
        self
    }

    /// The same bend with PBD stiffness `stiffness` (in [0, 1]).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }

    /// Checks every parameter: a rest angle (if given) in [-pi, pi], stiffness in [0, 1],
    /// compliance finite and >= 0.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        if let Some(rest) = self.rest {
            check_angle(rest)?;
        }
        check_stiffness(self.stiffness)?;
        check_compliance(self.compliance)?;
        Ok(())
    }
}

fn check_angle(angle: f32) -> Result<f32, ConstraintError> {
    if (-PI..=PI).contains(&angle) {
        Ok(angle)
    } else {
        Err(ConstraintError::InvalidAngle(angle))
    }
}

/// `angle` wrapped into (-pi, pi].
#[inline]
pub(crate) fn wrap(angle: f32) -> f32 {
    if angle > PI {
        angle - TAU
    } else if angle <= -PI {
        angle + TAU
    } else {
        angle
    }
}

/// The gradients of the angle at `b` between `u = b - a` and `v = c - b` with respect to
/// `a` and `c` (that of `b` is minus their sum), or `None` for a segment too short to
/// have a direction.
#[inline]
fn gradients(u: Vec2, v: Vec2) -> Option<(Vec2, Vec2)> {
    let (uu, vv) = (u.norm_squared(), v.norm_squared());
    let min = MIN_LENGTH * MIN_LENGTH;
    (uu > min && vv > min).then(|| (perp(u) / uu, perp(v) / vv))
}

/// A set of bends, solved as one stage, in insertion order.
#[derive(Debug, Clone, Default)]
pub struct BendConstraints {
    a: Vec<u32>,
    b: Vec<u32>,
    c: Vec<u32>,
    rest: Vec<f32>,
    stiffness: Vec<f32>,
    compliance: Vec<f32>,
    lambda: Vec<f32>,
    /// Whether the pairs `(a, c)` close a loop, tracked as bends are added.
    forest: ForestCheck,
    loops: bool,
    /// While some points sleep: the bends whose joint does not ([`Stage::set_sleeping`]).
    awake: Option<Vec<u32>>,
    inv_dt2: f32,
    projection: Projection,
    edits: EditLog,
}

impl BendConstraints {
    /// An empty set using `projection`.
    pub fn new(projection: Projection) -> Self {
        BendConstraints {
            projection,
            ..Default::default()
        }
    }

    /// The number of bends.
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

    /// Switches the projection for every bend of the set.
    pub fn set_projection(&mut self, projection: Projection) {
        self.projection = projection;
        self.edits.everything();
    }

    /// Adds a bend at `b` between the segments `a`-`b` and `b`-`c` and returns its index.
    ///
    /// Rejected: an index out of range, a point named twice, a parameter
    /// [`Bend::validate`] refuses, no rest angle given and a segment of zero length (no
    /// angle to measure).
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        a: usize,
        b: usize,
        c: usize,
        bend: Bend,
    ) -> Result<usize, ConstraintError> {
        let n = points.len();
        let (i, j, k) = (check_point(a, n)?, check_point(b, n)?, check_point(c, n)?);
        if i == j || j == k {
            return Err(ConstraintError::SamePoint(b));
        }
        if i == k {
            return Err(ConstraintError::SamePoint(a));
        }
        bend.validate()?;
        let rest = match bend.rest {
            Some(rest) => rest,
            None => {
                let s = points.slices();
                let (pa, pb, pc) = (s.position(a), s.position(b), s.position(c));
                let (u, v) = (pb - pa, pc - pb);
                if gradients(u, v).is_none() {
                    return Err(ConstraintError::DegenerateBend { a, b, c });
                }
                signed_angle(u, v)
            }
        };
        self.a.push(i);
        self.b.push(j);
        self.c.push(k);
        self.rest.push(rest);
        self.stiffness.push(bend.stiffness);
        self.compliance.push(bend.compliance);
        self.lambda.push(0.0);
        self.loops |= self.forest.admit(i, k).is_err();
        let index = self.a.len() - 1;
        if let Some(awake) = &mut self.awake {
            awake.push(index as u32);
        }
        self.edits.couple([a, b, c]);
        Ok(index)
    }

    /// Adds a bend at every inner point of the polyline `chain` (point indices in order):
    /// `(p0, p1, p2)`, `(p1, p2, p3)`, ... all of them or, on an error, none. Returns their
    /// indices; none for a polyline of fewer than three points.
    pub fn add_chain<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        chain: impl IntoIterator<Item = usize>,
        bend: Bend,
    ) -> Result<Range<usize>, ConstraintError> {
        let first = self.len();
        let (mut before, mut at) = (None, None);
        for p in chain {
            if let (Some(a), Some(b)) = (before, at)
                && let Err(e) = self.add(points, a, b, p, bend)
            {
                self.truncate(first);
                return Err(e);
            }
            (before, at) = (at, Some(p));
        }
        Ok(first..self.len())
    }

    /// Removes every bend from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.len() {
            return;
        }
        self.awake = None;
        let removed = self.a[len..]
            .iter()
            .chain(&self.b[len..])
            .chain(&self.c[len..]);
        self.edits.couple(removed.map(|&i| i as usize));
        for v in [&mut self.a, &mut self.b, &mut self.c] {
            v.truncate(len);
        }
        for v in [
            &mut self.rest,
            &mut self.stiffness,
            &mut self.compliance,
            &mut self.lambda,
        ] {
            v.truncate(len);
        }
        self.forest = ForestCheck::default();
        self.loops = false;
        for k in 0..len {
            self.loops |= self.forest.admit(self.a[k], self.c[k]).is_err();
        }
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    /// The points `(a, b, c)` of bend `k`; the joint is `b`.
    pub fn points(&self, k: usize) -> Option<(usize, usize, usize)> {
        self.check(k).ok()?;
        Some((self.a[k] as usize, self.b[k] as usize, self.c[k] as usize))
    }

    /// The rest angle of bend `k`, in rad.
    pub fn rest_angle(&self, k: usize) -> Option<f32> {
        self.rest.get(k).copied()
    }

    /// Sets the rest angle of bend `k` (rad, in [-pi, pi]): a muscle curling a spine.
    pub fn set_rest_angle(&mut self, k: usize, rest: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.rest[k] = check_angle(rest)?;
        self.edited(k);
        Ok(())
    }

    /// Sets the XPBD compliance of bend `k` (rad/(N m), >= 0).
    pub fn set_compliance(&mut self, k: usize, compliance: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.compliance[k] = check_compliance(compliance)?;
        self.edited(k);
        Ok(())
    }

    /// Sets the PBD stiffness of bend `k` (in [0, 1]).
    pub fn set_stiffness(&mut self, k: usize, stiffness: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.stiffness[k] = check_stiffness(stiffness)?;
        self.edited(k);
        Ok(())
    }

    fn edited(&mut self, k: usize) {
        let (a, b, c) = (self.a[k], self.b[k], self.c[k]);
        self.edits.touch([a, b, c].map(|i| i as usize));
    }

    /// The current angle of bend `k` in `points`, in rad (0 for a segment of zero length).
    pub fn angle<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        let (a, b, c) = self.points(k)?;
        let s = points.slices();
        (a.max(b).max(c) < s.len()).then(|| {
            let (pa, pb, pc) = (s.position(a), s.position(b), s.position(c));
            signed_angle(pb - pa, pc - pb)
        })
    }

    /// The torque bend `k` pushed its joint with over the last substep, in N m, positive
    /// counter-clockwise (turning the second segment toward a larger angle).
    pub fn torque(&self, k: usize) -> Option<f32> {
        Some(*self.lambda.get(k)? * self.inv_dt2)
    }

    #[inline]
    fn awake_count(&self) -> usize {
        self.awake.as_ref().map_or(self.len(), Vec::len)
    }

    #[inline]
    fn awake_bend(&self, j: usize) -> usize {
        self.awake.as_ref().map_or(j, |a| a[j] as usize)
    }

    /// The angle error of bend `k` at the solver's current positions, in rad.
    #[inline]
    fn error(&self, points: &PointsMut<'_>, k: usize) -> f32 {
        let (a, b, c) = (self.a[k] as usize, self.b[k] as usize, self.c[k] as usize);
        wrap(signed_angle(points.offset(a, b), points.offset(b, c)) - self.rest[k])
    }
}

impl BendConstraints {
    /// One sweep in insertion order, first bend to last or (`back`) last to first.
    fn sweep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext, back: bool) {
        let n = self.awake_count();
        for step in 0..n {
            let k = self.awake_bend(if back { n - 1 - step } else { step });
            let (a, b, c) = (self.a[k] as usize, self.b[k] as usize, self.c[k] as usize);
            let (u, v) = (points.offset(a, b), points.offset(b, c));
            let Some((ga, gc)) = gradients(u, v) else {
                continue;
            };
            let gb = -(ga + gc);
            let (wa, wb, wc) = (points.inv_mass(a), points.inv_mass(b), points.inv_mass(c));
            let square = wa * ga.norm_squared() + wb * gb.norm_squared() + wc * gc.norm_squared();
            let (alpha, scale) = match self.projection {
                Projection::Pbd => (0.0, self.stiffness[k]),
                Projection::Xpbd | Projection::Shake => (self.compliance[k] * ctx.inv_dt2, 1.0),
            };
            let d = square + alpha;
            if !(d > f32::MIN_POSITIVE && d.is_finite()) {
                continue; // every point pinned
            }
            let cval = wrap(signed_angle(u, v) - self.rest[k]);
            let dl = scale * (-cval - alpha * self.lambda[k]) / d;
            if !dl.is_finite() {
                continue;
            }
            self.lambda[k] += dl;
            points.translate(a, ga * (wa * dl));
            points.translate(b, gb * (wb * dl));
            points.translate(c, gc * (wc * dl));
        }
    }
}

impl Stage for BendConstraints {
    /// The rest angles and the multipliers of the last substep; the bends are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        for v in [&self.a, &self.b, &self.c] {
            out.u32s(v);
        }
        save_values(out, &self.rest, &self.lambda, self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        for v in [&self.a, &self.b, &self.c] {
            input.expect_u32s("bends", v)?;
        }
        (self.rest, self.lambda, self.inv_dt2) =
            load_values(input, "bend rest angles", (self.len(), self.len()), false)?;
        Ok(())
    }

    fn name(&self) -> &str {
        "bend"
    }

    fn has_work(&self) -> bool {
        self.awake_count() > 0
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        let all = self.a.iter().chain(&self.b).chain(&self.c);
        verlet_core::check_indices("bend constraints", all.map(|&i| i as usize), point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        for k in 0..self.len() {
            couplings.join(self.a[k] as usize, self.b[k] as usize);
            couplings.join(self.b[k] as usize, self.c[k] as usize);
        }
        true
    }

    /// A bend whose joint sleeps is skipped: its three points are on one island.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.awake = sleeping.any().then(|| {
            let awake = (0..self.len()).filter(|&k| !sleeping.point(self.b[k] as usize));
            awake.map(|k| k as u32).collect()
        });
    }

    fn begin_substep(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        self.inv_dt2 = ctx.inv_dt2;
        for j in 0..self.awake_count() {
            let k = self.awake_bend(j);
            self.lambda[k] = 0.0;
        }
    }

    /// Forward, or where the bends close a loop forward then back at one iteration and in
    /// alternate directions at more.
    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        if !self.loops {
            self.sweep(points, ctx, false);
        } else if ctx.iterations == 1 {
            self.sweep(points, ctx, false);
            self.sweep(points, ctx, true);
        } else {
            self.sweep(points, ctx, ctx.iteration % 2 == 1);
        }
    }

    /// The largest angle error times the shorter segment, in m: how far a segment's end is
    /// from where the rest angle would put it.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = (0..self.awake_count()).map(|j| {
            let k = self.awake_bend(j);
            let (a, b, c) = (self.a[k] as usize, self.b[k] as usize, self.c[k] as usize);
            let arm = points.offset(a, b).norm().min(points.offset(b, c).norm());
            self.error(points, k).abs() * arm
        });
        Some(worst.fold(0.0, f32::max))
    }

    /// The largest angle error on the committed state, in rad.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len()).map(|k| {
            let (a, b, c) = (self.a[k] as usize, self.b[k] as usize, self.c[k] as usize);
            let (pa, pb, pc) = (points.position(a), points.position(b), points.position(c));
            wrap(signed_angle(pb - pa, pc - pb) - self.rest[k]).abs()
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
    fn the_angle_gradient_matches_finite_differences() {
        let p = [vec2(0.1, -0.2), vec2(1.0, 0.3), vec2(1.4, 1.5)];
        let angle = |p: &[Vec2; 3]| signed_angle(p[1] - p[0], p[2] - p[1]) as f64;
        let (ga, gc) = gradients(p[1] - p[0], p[2] - p[1]).unwrap();
        let grads = [ga, -(ga + gc), gc];
        let eps = 1e-3;
        for (i, g) in grads.iter().enumerate() {
            for axis in 0..2 {
                let (mut up, mut down) = (p, p);
                up[i][axis] += eps;
                down[i][axis] -= eps;
                let numeric = (angle(&up) - angle(&down)) / (2.0 * eps as f64);
                assert!(
                    (numeric - g[axis] as f64).abs() < 1e-3,
                    "point {i} axis {axis}: {numeric} against {}",
                    g[axis]
                );
            }
        }
    }

    #[test]
    fn a_rigid_bend_restores_its_angle_in_one_projection_when_small() {
        for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
            let mut points = Points::new();
            points
                .add_all(&[
                    Point::new(vec2(0.0, 0.0)).pinned(),
                    Point::new(vec2(1.0, 0.0)).pinned(),
                    Point::new(vec2(2.0, 0.02)),
                ])
                .unwrap();
            let mut bends = BendConstraints::new(projection);
            bends
                .add(&points, 0, 1, 2, Bend::rigid().with_rest(0.0))
                .unwrap();
            let ctx = StepContext::new(0.01, 1, 1, vec2(0.0, 0.0));
            let mut view = PointsMut::from_slices(points.slices_mut());
            bends.begin_substep(&mut view, &ctx);
            for it in 0..4 {
                bends.solve(&mut view, &ctx.at(0, it));
            }
            assert!(
                view.position(2).y.abs() < 1e-5,
                "{projection:?}: {:?}",
                view.position(2)
            );
        }
    }

    #[test]
    fn bad_bends_are_refused_and_change_nothing() {
        let mut points = Points::new();
        points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)),
                Point::new(vec2(0.0, 0.0)),
                Point::new(vec2(1.0, 0.0)),
            ])
            .unwrap();
        let mut bends = BendConstraints::new(Projection::Xpbd);
        assert_eq!(
            bends.add(&points, 0, 1, 2, Bend::rigid()),
            Err(ConstraintError::DegenerateBend { a: 0, b: 1, c: 2 })
        );
        assert_eq!(
            bends.add(&points, 0, 1, 2, Bend::rigid().with_rest(4.0)),
            Err(ConstraintError::InvalidAngle(4.0))
        );
        assert!(
            bends
                .add(&points, 0, 1, 3, Bend::rigid().with_rest(0.0))
                .is_err()
        );
        assert!(
            bends
                .add_chain(&points, [0, 1, 2, 7], Bend::rigid())
                .is_err()
        );
        assert!(bends.is_empty());
        let k = bends
            .add(&points, 0, 1, 2, Bend::rigid().with_rest(0.5))
            .unwrap();
        assert!(bends.set_rest_angle(k, f32::NAN).is_err());
        assert_eq!(bends.rest_angle(k), Some(0.5));
    }
}
