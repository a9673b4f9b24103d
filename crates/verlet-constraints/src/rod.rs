//! Rods: ropes that bend but do not stretch, each solved whole, its links and bends at once.
//!
//! A stiff rope of links ([`crate::DistanceConstraints`]) with bends at its joints
//! ([`crate::BendConstraints`]) solved one constraint at a time passes a load down the rope
//! one joint per sweep, and a bend moves only its three points: turning a joint by a bend
//! stretches the links beside it, which the links undo in the next sweep. A cantilever of
//! 20 points then sags 53 times its Euler-Bernoulli deflection at 8 substeps of 2
//! iterations, and needs 64 x 16 to come within 1 %, where as one rod it is within 0.4 % at
//! every setting from 1 x 1 up (`reference::cantilever` in `cargo bench --bench accuracy`,
//! `docs/ACCURACY.md`). The cure is the one the direct distance solver uses (Deul et al.
//! 2018, "Direct position-based solver for stiff rods"): solve for every multiplier of the
//! rod at once, each iteration a Newton step
//!
//! `(J W J^T + alpha~) dl = -C - alpha~ lambda`, then `dx = W J^T dl`,
//!
//! over the rod's `m` links and `m - 1` bends. Ordered along the rod — link 0, then link
//! `e` and the bend at point `e` for `e = 1 .. m` — each constraint shares points only with
//! the five after it, so the system is banded and its `LDL^T` factorisation costs
//! `O(m)`: about 25 multiply-adds a constraint.
//!
//! Links and bends are those of [`crate::distance`] and [`crate::bend`]: a link's
//! `C = |x_{e+1} - x_e| - rest` (compliance in m/N), a bend's `C = theta - theta_rest`
//! (compliance in rad/(N m)). A rod with bends of compliance `alpha` on segments `s` m long
//! bends like a beam of `EI = s / alpha` N m^2.
//!
//! PBD takes the step with `alpha~ = 0`, each row asking for its stiffness's share of its
//! violation (`-k C` on the right); SHAKE is taken as
//! XPBD here, its start-of-substep directions making the system unsymmetric. A constraint
//! whose points are all pinned, or that depends on the others (a pivot below `1e-9` of its
//! diagonal), is left out of the step.
//!
//! ```
//! use verlet_constraints::{Bend, Link, Projection, Rods};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let rope = points.add_all(&[
//!     Point::new(vec2(0.0, 0.0)).pinned(), Point::new(vec2(0.1, 0.0)).pinned(),
//!     Point::new(vec2(0.2, 0.0)), Point::new(vec2(0.3, 0.0)),
//! ])?;
//! let mut rods = Rods::new(Projection::Xpbd);
//! // Inextensible, bending 0.01 rad per N m at each joint.
//! let k = rods.add(&points, rope, Link::rigid(), Bend::rigid().with_compliance(0.01))?;
//! assert_eq!(rods.joints(k), Some(2));
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::math::{perp, signed_angle};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2};

use crate::Projection;
use crate::bend::{Bend, wrap};
use crate::distance::{Link, MIN_LENGTH, check_constraint};
use crate::error::ConstraintError;
use crate::group::{Groups, load_values, save_values};

/// How many constraints after it one constraint of a rod shares points with.
const BAND: usize = 5;

/// Below this share of its diagonal a pivot counts as zero: the constraint depends on the
/// others, or moves no free point.
const MIN_PIVOT: f32 = 1e-9;

/// A set of rods, solved as one stage (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct Rods {
    /// Every rod's points, and the awake rods while some points sleep.
    chains: Groups,
    /// Per constraint, in rod order (see [`Rods::constraint_range`]): its rest length
    /// (m) or angle (rad), compliance, PBD stiffness and multiplier.
    rest: Vec<f32>,
    compliance: Vec<f32>,
    stiffness: Vec<f32>,
    lambda: Vec<f32>,
    /// Scratch for one rod: positions relative to its first point, inverse masses, each
    /// constraint's value and gradients, the band and the right-hand side.
    rel: Vec<Vec2>,
    weights: Vec<f32>,
    grads: Vec<[Vec2; 3]>,
    band: Vec<[f32; BAND + 1]>,
    rhs: Vec<f32>,
    inv_dt2: f32,
    projection: Projection,
    edits: EditLog,
}

/// The first point (in the rod) of constraint `j` and how many it has: link 0 joins
/// points 0 and 1; odd `j = 2e - 1` is link `e` (points `e`, `e + 1`); even `j = 2p` the
/// bend at point `p` (points `p - 1`, `p`, `p + 1`).
#[inline]
fn span(j: usize) -> (usize, usize) {
    if j == 0 {
        (0, 2)
    } else if j % 2 == 1 {
        (j.div_ceil(2), 2)
    } else {
        (j / 2 - 1, 3)
    }
}

impl Rods {
    /// An empty set using `projection`.
    pub fn new(projection: Projection) -> Self {
        Rods {
            chains: Groups::default(),
            rest: Vec::new(),
            compliance: Vec::new(),
            stiffness: Vec::new(),
            lambda: Vec::new(),
            rel: Vec::new(),
            weights: Vec::new(),
            grads: Vec::new(),
            band: Vec::new(),
            rhs: Vec::new(),
            inv_dt2: 0.0,
            projection,
            edits: EditLog::default(),
        }
    }

    /// The number of rods.
    pub fn len(&self) -> usize {
        self.chains.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The projection in use.
    pub fn projection(&self) -> Projection {
        self.projection
    }

    /// Switches the projection for every rod of the set.
    pub fn set_projection(&mut self, projection: Projection) {
        self.projection = projection;
        self.edits.everything();
    }

    /// Adds a rod along `chain` (point indices in order, at least 3) with `link` between
    /// neighbours and `bend` at every inner point, and returns its index. A rest length or
    /// angle not given is measured where the points are.
    ///
    /// Rejected: fewer than 3 points, a point named twice, an index out of range, a
    /// parameter [`Link::validate`] or [`Bend::validate`] refuses, and, where a rest angle
    /// is to be measured, a segment of zero length.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        chain: impl IntoIterator<Item = usize>,
        link: Link,
        bend: Bend,
    ) -> Result<usize, ConstraintError> {
        link.validate()?;
        bend.validate()?;
        self.chains.open(chain, points.len())?;
        let s = points.slices();
        let ids: Vec<usize> = self.chains.pending().iter().map(|&i| i as usize).collect();
        let at = |q: usize| s.position(ids[q]);
        let mut rest = Vec::with_capacity(2 * ids.len() - 3);
        for j in 0..2 * ids.len() - 3 {
            let (q, count) = span(j);
            rest.push(if count == 2 {
                link.rest.unwrap_or_else(|| (at(q + 1) - at(q)).norm())
            } else if let Some(r) = bend.rest {
                r
            } else {
                let (u, v) = (at(q + 1) - at(q), at(q + 2) - at(q + 1));
                if u.norm() <= MIN_LENGTH || v.norm() <= MIN_LENGTH {
                    self.chains.abandon();
                    return Err(ConstraintError::DegenerateBend {
                        a: ids[q],
                        b: ids[q + 1],
                        c: ids[q + 2],
                    });
                }
                signed_angle(u, v)
            });
        }
        let kinds = (0..rest.len()).map(|j| span(j).1 == 2);
        for is_link in kinds {
            let (c, k) = if is_link {
                (link.compliance, link.stiffness)
            } else {
                (bend.compliance, bend.stiffness)
            };
            self.compliance.push(c);
            self.stiffness.push(k);
            self.lambda.push(0.0);
        }
        self.rest.extend(rest);
        Ok(self.chains.close(&mut self.edits))
    }

    /// Removes every rod from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.len() {
            return;
        }
        let constraints = self.constraint_range(len).start;
        self.chains.truncate(len, &mut self.edits);
        for v in [
            &mut self.rest,
            &mut self.compliance,
            &mut self.stiffness,
            &mut self.lambda,
        ] {
            v.truncate(constraints);
        }
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    /// Where rod `k`'s constraints are: a rod of `n` points has `2 n - 3`, and the rods
    /// before it `2 n_i - 3` each.
    fn constraint_range(&self, k: usize) -> std::ops::Range<usize> {
        let r = self.chains.range(k);
        let (a, b) = (r.start, r.end);
        // Every earlier rod has start[i + 1] - start[i] points and 3 fewer constraints
        // than twice that.
        let first = 2 * a - 3 * k;
        first..first + 2 * (b - a) - 3
    }

    /// The points of rod `k`, in order.
    pub fn chain(&self, k: usize) -> Option<impl ExactSizeIterator<Item = usize> + '_> {
        self.check(k).ok()?;
        Some(self.chains.members(k).iter().map(|&i| i as usize))
    }

    /// The number of joints (bends) of rod `k`: its points less two.
    pub fn joints(&self, k: usize) -> Option<usize> {
        self.check(k).ok()?;
        Some(self.chains.members(k).len() - 2)
    }

    /// The index among the set's constraints of joint `joint` of rod `k`.
    fn joint(&self, k: usize, joint: usize) -> Result<usize, ConstraintError> {
        self.check(k)?;
        check_constraint(joint, self.chains.members(k).len() - 2)?;
        Ok(self.constraint_range(k).start + 2 * (joint + 1))
    }

    /// The rest angle of joint `joint` (from 0, at the rod's second point) of rod `k`.
    pub fn rest_angle(&self, k: usize, joint: usize) -> Option<f32> {
        Some(self.rest[self.joint(k, joint).ok()?])
    }

    /// Sets the rest angle of joint `joint` of rod `k` (rad, in [-pi, pi]).
    pub fn set_rest_angle(
        &mut self,
        k: usize,
        joint: usize,
        rest: f32,
    ) -> Result<(), ConstraintError> {
        let j = self.joint(k, joint)?;
        Bend::rigid().with_rest(rest).validate()?;
        self.rest[j] = rest;
        self.edited(k);
        Ok(())
    }

    /// Sets the bending compliance of joint `joint` of rod `k` (rad/(N m), >= 0): a
    /// clamped end, whose joint stands for half a segment of beam, takes half the rest's.
    pub fn set_bend_compliance(
        &mut self,
        k: usize,
        joint: usize,
        compliance: f32,
    ) -> Result<(), ConstraintError> {
        let j = self.joint(k, joint)?;
        Bend::rigid().with_compliance(compliance).validate()?;
        self.compliance[j] = compliance;
        self.edited(k);
        Ok(())
    }

    fn edited(&mut self, k: usize) {
        self.chains.touch(k, &mut self.edits);
    }

    /// The current angle of joint `joint` of rod `k` in `points`, in rad.
    pub fn angle<S: PointStorage + ?Sized>(
        &self,
        points: &S,
        k: usize,
        joint: usize,
    ) -> Option<f32> {
        self.joint(k, joint).ok()?;
        let s = points.slices();
        let ids = &self.chains.members(k)[joint..joint + 3];
        if ids.iter().any(|&i| i as usize >= s.len()) {
            return None;
        }
        let p: [Vec2; 3] = std::array::from_fn(|q| s.position(ids[q] as usize));
        Some(signed_angle(p[1] - p[0], p[2] - p[1]))
    }

    /// The torque joint `joint` of rod `k` held over the last substep, in N m.
    pub fn torque(&self, k: usize, joint: usize) -> Option<f32> {
        Some(self.lambda[self.joint(k, joint).ok()?] * self.inv_dt2)
    }

    /// One Newton step on every multiplier of rod `k`.
    fn step_rod(&mut self, points: &mut PointsMut<'_>, k: usize, inv_dt2: f32) {
        let cons = self.constraint_range(k);
        let Rods {
            chains,
            rest,
            compliance,
            stiffness,
            lambda,
            rel,
            weights,
            grads,
            band,
            rhs,
            projection,
            ..
        } = self;
        let ids = chains.members(k);
        let (n, m) = (ids.len(), cons.len());
        let (rest, compliance) = (&rest[cons.clone()], &compliance[cons.clone()]);
        let (stiffness, lambda) = (&stiffness[cons.clone()], &mut lambda[cons]);
        let o = ids[0] as usize;
        rel.clear();
        rel.extend(ids.iter().map(|&i| points.offset(o, i as usize)));
        weights.clear();
        weights.extend(ids.iter().map(|&i| points.inv_mass(i as usize)));
        let (rel, w) = (&rel[..n], &weights[..n]);
        grads.resize(m, [Vec2::zeros(); 3]);
        band.resize(m, [0.0; BAND + 1]);
        rhs.resize(m, 0.0);
        let (grads, band, rhs) = (&mut grads[..m], &mut band[..m], &mut rhs[..m]);
        let pbd = *projection == Projection::Pbd;
        // Values and gradients, the right-hand side and the compliance on the diagonal.
        for j in 0..m {
            let (q, count) = span(j);
            let (value, g) = if count == 2 {
                let d = rel[q + 1] - rel[q];
                let len = d.norm();
                let dir = if len > MIN_LENGTH {
                    d / len
                } else {
                    Vec2::zeros()
                };
                (len - rest[j], [-dir, dir, Vec2::zeros()])
            } else {
                let (u, v) = (rel[q + 1] - rel[q], rel[q + 2] - rel[q + 1]);
                let (uu, vv) = (u.norm_squared(), v.norm_squared());
                if uu > MIN_LENGTH * MIN_LENGTH && vv > MIN_LENGTH * MIN_LENGTH {
                    let (ga, gc) = (perp(u) / uu, perp(v) / vv);
                    (wrap(signed_angle(u, v) - rest[j]), [ga, -(ga + gc), gc])
                } else {
                    (0.0, [Vec2::zeros(); 3])
                }
            };
            grads[j] = g;
            // PBD asks each row to remove its stiffness's share of its violation, so the
            // rows still agree: scaling each row's step instead pulls the step off the
            // Newton direction, and a rod of rigid links and half-stiff bends diverged so.
            let (alpha, target) = if pbd {
                (0.0, -value * stiffness[j])
            } else {
                (compliance[j] * inv_dt2, -value)
            };
            rhs[j] = target - alpha * lambda[j];
            band[j] = [0.0; BAND + 1];
            band[j][0] = alpha;
        }
        // J W J^T: constraint j against itself and the BAND after it, over shared points.
        for j in 0..m {
            let (qj, cj) = span(j);
            for off in 0..=BAND.min(m - 1 - j) {
                let (qi, ci) = span(j + off);
                let mut sum = 0.0f32;
                for a in 0..cj {
                    let p = qj + a;
                    if p >= qi && p < qi + ci {
                        sum += w[p] * grads[j][a].dot(&grads[j + off][p - qi]);
                    }
                }
                band[j][off] += sum;
            }
        }
        // LDL^T in place: band[j][0] becomes d_j, band[j][off] the factor L_(j + off, j).
        // A pivot that vanishes leaves its constraint out: its row and column are cleared
        // and its step is 0.
        for j in 0..m {
            let diag = band[j][0];
            let mut d = diag;
            for back in 1..=BAND.min(j) {
                let r = &band[j - back];
                d -= r[back] * r[back] * r[0];
            }
            if !(d > MIN_PIVOT * diag && d.is_finite()) {
                for back in 1..=BAND.min(j) {
                    band[j - back][back] = 0.0;
                }
                band[j] = [0.0; BAND + 1];
                band[j][0] = 1.0;
                rhs[j] = 0.0;
                continue;
            }
            band[j][0] = d;
            let inv = 1.0 / d;
            for off in 1..=BAND.min(m - 1 - j) {
                // L_(j + off, j) = (A_(j + off, j) - sum_k L_(j + off, k) L_(j, k) d_k) over
                // the rows k above j that reach both.
                let mut s = band[j][off];
                for back in 1..=BAND.min(j).min(BAND - off) {
                    let r = &band[j - back];
                    s -= r[back + off] * r[back] * r[0];
                }
                band[j][off] = s * inv;
            }
        }
        // Forward, diagonal and back substitution.
        for j in 0..m {
            let mut s = rhs[j];
            for back in 1..=BAND.min(j) {
                s -= band[j - back][back] * rhs[j - back];
            }
            rhs[j] = s;
        }
        for j in 0..m {
            rhs[j] /= band[j][0];
        }
        for j in (0..m).rev() {
            let mut s = rhs[j];
            for off in 1..=BAND.min(m - 1 - j) {
                s -= band[j][off] * rhs[j + off];
            }
            rhs[j] = s;
        }
        // The step: every multiplier, then every point.
        for j in 0..m {
            let dl = rhs[j];
            if !dl.is_finite() {
                continue;
            }
            lambda[j] += dl;
            let (q, count) = span(j);
            for (a, g) in grads[j][..count].iter().enumerate() {
                let p = q + a;
                if w[p] > 0.0 {
                    points.translate(ids[p] as usize, g * (w[p] * dl));
                }
            }
        }
    }
}

impl Stage for Rods {
    /// The rest lengths and angles and the multipliers of the last substep; the rods are
    /// checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        self.chains.save_structure(out);
        save_values(out, &self.rest, &self.lambda, self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        self.chains.check_structure("rods", input)?;
        (self.rest, self.lambda, self.inv_dt2) = load_values(
            input,
            "rod rest values",
            (self.rest.len(), self.rest.len()),
            false,
        )?;
        Ok(())
    }

    fn name(&self) -> &str {
        "rods"
    }

    fn has_work(&self) -> bool {
        self.chains.awake_count() > 0
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        self.chains.validate("rods", point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        self.chains.couple(couplings);
        true
    }

    /// A rod whose points sleep is skipped.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.chains.set_sleeping(sleeping);
    }

    fn begin_substep(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        self.inv_dt2 = ctx.inv_dt2;
        for j in 0..self.chains.awake_count() {
            let r = self.constraint_range(self.chains.awake(j));
            self.lambda[r].fill(0.0);
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        for j in 0..self.chains.awake_count() {
            let k = self.chains.awake(j);
            self.step_rod(points, k, ctx.inv_dt2);
        }
    }

    /// The largest link error or joint error times its shorter segment, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = (0..self.chains.awake_count()).map(|j| {
            let k = self.chains.awake(j);
            let ids = self.chains.members(k);
            self.worst(k, |q| points.offset(ids[0] as usize, ids[q] as usize))
        });
        Some(worst.fold(0.0, f32::max))
    }

    /// The largest link error or joint error times its shorter segment on the committed
    /// state, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len()).map(|k| {
            let ids = self.chains.members(k);
            let o = points.position(ids[0] as usize);
            self.worst(k, |q| points.position(ids[q] as usize) - o)
        });
        Some(worst.fold(0.0, f32::max))
    }
}

impl Rods {
    /// The worst error of rod `k` in m, `at(q)` being its point `q` relative to its first.
    fn worst(&self, k: usize, at: impl Fn(usize) -> Vec2) -> f32 {
        let cons = self.constraint_range(k);
        (0..cons.len())
            .map(|j| {
                let (q, count) = span(j);
                let rest = self.rest[cons.start + j];
                if count == 2 {
                    ((at(q + 1) - at(q)).norm() - rest).abs()
                } else {
                    let (u, v) = (at(q + 1) - at(q), at(q + 2) - at(q + 1));
                    wrap(signed_angle(u, v) - rest).abs() * u.norm().min(v.norm())
                }
            })
            .fold(0.0, f32::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::math::vec2;
    use verlet_core::{Point, Points};

    #[test]
    fn the_constraint_order_keeps_every_coupling_within_the_band() {
        for n in 3..12 {
            let m = 2 * n - 3;
            for j in 0..m {
                for i in j + 1..m {
                    let ((qj, cj), (qi, ci)) = (span(j), span(i));
                    let shares = (qj..qj + cj).any(|p| (qi..qi + ci).contains(&p));
                    assert!(!shares || i - j <= BAND, "n {n}: {j} and {i}");
                }
            }
            // Every link and bend appears once.
            let links = (0..m).filter(|&j| span(j).1 == 2).count();
            assert_eq!(links, n - 1);
        }
    }

    #[test]
    fn one_newton_step_straightens_a_rigid_rod_near_its_rest_shape() {
        let mut points = Points::new();
        let ids = points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)).pinned(),
                Point::new(vec2(1.0, 0.0)).pinned(),
                Point::new(vec2(2.0, 0.0)),
                Point::new(vec2(3.0, 0.0)),
                Point::new(vec2(4.0, 0.0)),
            ])
            .unwrap();
        let mut rods = Rods::new(Projection::Xpbd);
        rods.add(&points, ids, Link::rigid(), Bend::rigid())
            .unwrap();
        // Bend it a little out of line, then solve: back straight, every length kept.
        for (i, y) in [(2, 0.01), (3, -0.02), (4, 0.015)] {
            let p = points.position(i).unwrap();
            points.set_position(i, p + vec2(0.0, y)).unwrap();
        }
        let ctx = StepContext::new(0.01, 1, 3, vec2(0.0, 0.0));
        let mut view = PointsMut::from_slices(points.slices_mut());
        rods.begin_substep(&mut view, &ctx);
        for it in 0..3 {
            rods.solve(&mut view, &ctx.at(0, it));
        }
        for i in 2..5 {
            let p = view.position(i);
            assert!(
                p.y.abs() < 1e-4 && (p.x - i as f32).abs() < 1e-4,
                "{i}: {p:?}"
            );
        }
    }
}
