//! Limit links: pairs of points held between a shortest and a longest distance, which
//! may tear.
//!
//! A [`Limit`] keeps the distance between its two points in `[min, max]`:
//!
//! - [`Limit::max`] is a rope with slack: it exerts no force while shorter than its
//!   length, and holds like a rigid link once taut;
//! - [`Limit::min`] is a spacer: it resists only compression;
//! - [`Limit::between`] allows any length in a range, and [`Limit::exact`] one length,
//!   as a distance constraint does.
//!
//! Each link is projected as a distance constraint toward the nearest end of its range
//! (with the [`Projection`]s and the arithmetic of [`crate::distance`]), and its
//! accumulated multiplier is clamped to the side that limit may pull or push from: a rope
//! never pushes, a spacer never pulls. In the range, a link does nothing.
//!
//! # Tearing
//!
//! A link made with [`Limit::breaking_at`] breaks once the force it holds with exceeds its
//! threshold, in N: its multiplier over `h^2` at the end of a substep, the tension (or
//! compression) that substep's solve needed. A broken link leaves the set's solve list at
//! once, keeps its index (so the other links keep theirs), is reported as a [`Broken`]
//! event that [`LimitLinks::broken`] lists after the step, and no longer ties its points
//! into one body for sleeping. Nothing is allocated: the list shrinks in place, and the
//! events' room is reserved as breakable links are added.
//!
//! # Why a set of its own
//!
//! The distance set ([`crate::DistanceConstraints`]) lays its links out for its solvers
//! (chains for the direct solver, a spanning forest for the mesh solver, colours), and a
//! link that goes slack or breaks would invalidate those layouts mid-step. Limit links are
//! solved one at a time in insertion order, so a link that is slack costs a length and a
//! comparison, and one that breaks is dropped from a list. As in the distance set, a set
//! whose links close a loop, solved at one iteration a substep, sweeps forward and then
//! back, since one sweep in one direction can diverge there (see [`crate::mesh`]).
//!
//! The price is the insertion-order sweep's: a load crosses a chain one link per sweep. A
//! chain of 64 exact limit links released 60 degrees from the vertical stretched 14.5 % at
//! 8 x 2 and 1.8 % at 32 x 1, never diverging and never worse for more work
//! (`cargo run --release --example catalogue_sweep -- limits`), where the distance set's
//! direct solver holds such a chain exactly. Use limit links where links go slack or
//! tear, and distance constraints for ropes and cloth that do neither.
//!
//! ```
//! use verlet_constraints::{Limit, LimitLinks, Projection};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let anchor = points.add(Point::new(vec2(0.0, 0.0)).pinned())?;
//! let weight = points.add(Point::new(vec2(0.0, -0.5)))?;
//! let mut links = LimitLinks::new(Projection::Xpbd);
//! // A 1 m rope, slack at 0.5 m, that tears above 50 N.
//! let rope = links.add(&points, anchor, weight, Limit::max(1.0).breaking_at(50.0))?;
//! assert_eq!(links.limit(rope).map(|l| l.max), Some(1.0));
//! assert!(links.add(&points, anchor, weight, Limit::between(2.0, 1.0)).is_err());
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext, VelocitiesMut,
};

use crate::Projection;
use crate::chain::ForestCheck;
use crate::distance::{
    MIN_LENGTH, SHAKE_MIN_COS, check_compliance, check_constraint, check_point, check_stiffness,
};
use crate::error::ConstraintError;
use crate::group::load_inv_dt2;
use crate::kernel::{PBD, SHAKE, XPBD};

/// The parameters of one limit link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// The shortest distance allowed, in m (finite, >= 0).
    pub min: f32,
    /// The longest distance allowed, in m (>= `min`; `f32::INFINITY` for none).
    pub max: f32,
    /// PBD stiffness in [0, 1], used by [`Projection::Pbd`].
    pub stiffness: f32,
    /// XPBD compliance in m/N (>= 0), used by [`Projection::Xpbd`] and
    /// [`Projection::Shake`]; 0 is rigid at the limits.
    pub compliance: f32,
    /// The force in N (> 0) above which the link breaks; `None` never breaks.
    pub break_force: Option<f32>,
}

impl Limit {
    /// Any length in `[min, max]` (m).
    pub fn between(min: f32, max: f32) -> Self {
        Limit {
            min,
            max,
            stiffness: 1.0,
            compliance: 0.0,
            break_force: None,
        }
    }

    /// A rope with slack: at most `length` m apart, never pushed apart.
    pub fn max(length: f32) -> Self {
        Self::between(0.0, length)
    }

    /// A spacer: at least `length` m apart, never pulled together.
    pub fn min(length: f32) -> Self {
        Self::between(length, f32::INFINITY)
    }

    /// Exactly `length` m apart, as a distance constraint: a link that may tear.
    pub fn exact(length: f32) -> Self {
        Self::between(length, length)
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

    /// The same link, breaking once it holds more than `force` N.
    pub fn breaking_at(mut self, force: f32) -> Self {
        self.break_force = Some(force);
        self
    }

    /// Checks every parameter: `0 <= min <= max`, `min` finite, `max` not NaN, stiffness
    /// in [0, 1], compliance finite and >= 0, a break force (if any) finite and > 0.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        let (min, max) = (self.min, self.max);
        if !(min.is_finite() && min >= 0.0 && max >= min) {
            return Err(ConstraintError::InvalidLimits { min, max });
        }
        check_stiffness(self.stiffness)?;
        check_compliance(self.compliance)?;
        if let Some(f) = self.break_force
            && !(f.is_finite() && f > 0.0)
        {
            return Err(ConstraintError::InvalidBreakForce(f));
        }
        Ok(())
    }
}

/// A link that broke, as [`LimitLinks::broken`] reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Broken {
    /// The link's index in its set.
    pub link: usize,
    /// Its first point.
    pub a: usize,
    /// Its second point.
    pub b: usize,
    /// The force it held with when it broke, in N (positive in tension).
    pub force: f32,
}

/// A set of limit links, solved as one stage (see the [module docs](self)).
#[derive(Debug, Clone, Default)]
pub struct LimitLinks {
    a: Vec<u32>,
    b: Vec<u32>,
    min: Vec<f32>,
    max: Vec<f32>,
    stiffness: Vec<f32>,
    compliance: Vec<f32>,
    /// The break force, `f32::INFINITY` for a link that never breaks.
    break_force: Vec<f32>,
    lambda: Vec<f32>,
    /// SHAKE only: each link's unit direction at the start of the substep.
    grad0: Vec<[f32; 2]>,
    broken_flag: Vec<bool>,
    /// The links solved, in insertion order: the unbroken ones whose points are awake.
    order: Vec<u32>,
    /// Whether a sleeping point leaves links out of `order`.
    some_asleep: bool,
    /// How many unbroken links can still break.
    breakable: usize,
    /// The links broken in the last step.
    events: Vec<Broken>,
    /// Whether a link broke since the world last asked ([`Stage::recouple`]).
    torn: bool,
    /// Whether links close a loop, tracked as they are added.
    forest: ForestCheck,
    loops: bool,
    inv_dt2: f32,
    projection: Projection,
    edits: EditLog,
}

impl LimitLinks {
    /// An empty set using `projection`.
    pub fn new(projection: Projection) -> Self {
        LimitLinks {
            projection,
            ..Default::default()
        }
    }

    /// The number of links, broken ones included.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// Whether the set has no links.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// The projection in use.
    pub fn projection(&self) -> Projection {
        self.projection
    }

    /// Switches the projection for every link of the set.
    pub fn set_projection(&mut self, projection: Projection) {
        self.projection = projection;
        self.edits.everything();
    }

    /// Adds a link between points `a` and `b` of `points` and returns its index. Indices
    /// are stable: a broken link keeps its own.
    ///
    /// Rejected: an index out of range, `a == b`, a parameter [`Limit::validate`] refuses.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        a: usize,
        b: usize,
        limit: Limit,
    ) -> Result<usize, ConstraintError> {
        let n = points.len();
        let (i, j) = (check_point(a, n)?, check_point(b, n)?);
        if i == j {
            return Err(ConstraintError::SamePoint(a));
        }
        limit.validate()?;
        let breaks = limit.break_force.is_some();
        if breaks {
            self.reserve_event()?;
        }
        self.a.push(i);
        self.b.push(j);
        self.min.push(limit.min);
        self.max.push(limit.max);
        self.stiffness.push(limit.stiffness);
        self.compliance.push(limit.compliance);
        self.break_force
            .push(limit.break_force.unwrap_or(f32::INFINITY));
        self.lambda.push(0.0);
        self.broken_flag.push(false);
        self.breakable += breaks as usize;
        self.loops |= self.forest.admit(i, j).is_err();
        // Solved from the next substep on, until the world says its points sleep.
        self.order.push(self.a.len() as u32 - 1);
        self.edits.couple([a, b]);
        Ok(self.a.len() - 1)
    }

    /// Makes room for the event of one more breakable link, so that a step in which every
    /// breakable link breaks allocates nothing.
    fn reserve_event(&mut self) -> Result<(), ConstraintError> {
        let count = self.breakable + 1;
        self.events
            .try_reserve(count)
            .map_err(|_| CoreError::OutOfMemory {
                what: "tear events",
                count,
            })?;
        Ok(())
    }

    /// Adds every link of `links` (`(a, b, limit)`), all of them or, on an error, none.
    /// Returns their indices.
    pub fn add_all<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        links: impl IntoIterator<Item = (usize, usize, Limit)>,
    ) -> Result<std::ops::Range<usize>, ConstraintError> {
        let first = self.len();
        for (a, b, limit) in links {
            if let Err(e) = self.add(points, a, b, limit) {
                self.truncate(first);
                return Err(e);
            }
        }
        Ok(first..self.len())
    }

    /// Removes every link from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.len() {
            return;
        }
        let removed = self.a[len..].iter().chain(&self.b[len..]);
        self.edits.couple(removed.map(|&i| i as usize));
        for v in [&mut self.a, &mut self.b] {
            v.truncate(len);
        }
        for v in [
            &mut self.min,
            &mut self.max,
            &mut self.stiffness,
            &mut self.compliance,
            &mut self.break_force,
            &mut self.lambda,
        ] {
            v.truncate(len);
        }
        self.broken_flag.truncate(len);
        self.order.retain(|&k| (k as usize) < len);
        self.events.retain(|e| e.link < len);
        self.breakable = (0..len)
            .filter(|&k| !self.broken_flag[k] && self.break_force[k].is_finite())
            .count();
        self.forest = ForestCheck::default();
        self.loops = false;
        for k in 0..len {
            self.loops |= self.forest.admit(self.a[k], self.b[k]).is_err();
        }
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    /// The points of link `k`.
    pub fn points(&self, k: usize) -> Option<(usize, usize)> {
        self.check(k).ok()?;
        Some((self.a[k] as usize, self.b[k] as usize))
    }

    /// The parameters of link `k`.
    pub fn limit(&self, k: usize) -> Option<Limit> {
        self.check(k).ok()?;
        Some(Limit {
            min: self.min[k],
            max: self.max[k],
            stiffness: self.stiffness[k],
            compliance: self.compliance[k],
            break_force: self.break_force[k]
                .is_finite()
                .then_some(self.break_force[k]),
        })
    }

    /// Replaces the parameters of link `k` (a broken link stays broken). Rejected, with
    /// nothing changed: `k` out of range, a parameter [`Limit::validate`] refuses.
    pub fn set_limit(&mut self, k: usize, limit: Limit) -> Result<(), ConstraintError> {
        self.check(k)?;
        limit.validate()?;
        let was = !self.broken_flag[k] && self.break_force[k].is_finite();
        let now = !self.broken_flag[k] && limit.break_force.is_some();
        if now && !was {
            self.reserve_event()?;
        }
        self.breakable = self.breakable + now as usize - was as usize;
        self.min[k] = limit.min;
        self.max[k] = limit.max;
        self.stiffness[k] = limit.stiffness;
        self.compliance[k] = limit.compliance;
        self.break_force[k] = limit.break_force.unwrap_or(f32::INFINITY);
        self.edits.touch([self.a[k] as usize, self.b[k] as usize]);
        Ok(())
    }

    /// Whether link `k` has broken.
    pub fn is_broken(&self, k: usize) -> Option<bool> {
        self.broken_flag.get(k).copied()
    }

    /// How many links have broken.
    pub fn broken_count(&self) -> usize {
        self.broken_flag.iter().filter(|&&b| b).count()
    }

    /// The links that broke in the last step, in the order they broke.
    pub fn broken(&self) -> &[Broken] {
        &self.events
    }

    /// The force link `k` held with over the last substep, in N: positive in tension,
    /// negative in compression, 0 while within its range or broken.
    pub fn force(&self, k: usize) -> Option<f32> {
        self.check(k).ok()?;
        Some(-self.lambda[k] * self.inv_dt2)
    }

    /// The current distance between the points of link `k`, in m.
    pub fn length<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        let (a, b) = self.points(k)?;
        let s = points.slices();
        (a < s.len() && b < s.len()).then(|| (s.position(b) - s.position(a)).norm())
    }

    /// How far link `k`, of length `len`, is outside its range (m; negative when short).
    #[inline]
    fn violation(&self, k: usize, len: f32) -> f32 {
        len - len.clamp(self.min[k], self.max[k])
    }

    /// One sweep in insertion order, first link to last or (`BACK`) last to first. The
    /// projection is that of [`crate::kernel::project`], spelt out to share its square
    /// root with the range test.
    fn sweep<const MODE: u8, const BACK: bool>(&mut self, points: &mut PointsMut<'_>) {
        let inv_dt2 = self.inv_dt2;
        let p = points.parts();
        let (sx, sy, w) = (p.start_x, p.start_y, p.inv_mass);
        let (dx, dy) = (p.disp_x, p.disp_y);
        let m = self.a.len();
        let (a, b, lo, hi) = (&self.a[..m], &self.b[..m], &self.min[..m], &self.max[..m]);
        let (compliance, stiffness) = (&self.compliance[..m], &self.stiffness[..m]);
        let lambdas = &mut self.lambda[..m];
        let grad0 = if MODE == SHAKE {
            &self.grad0[..m]
        } else {
            &[][..]
        };
        let n = self.order.len();
        for step in 0..n {
            let k = self.order[if BACK { n - 1 - step } else { step }] as usize;
            let (i, j) = (a[k] as usize, b[k] as usize);
            let ex = (sx[j] - sx[i]) + (dx[j] - dx[i]);
            let ey = (sy[j] - sy[i]) + (dy[j] - dy[i]);
            let len = (ex * ex + ey * ey).sqrt();
            // The end of the range the link is nearest: the length it is projected to.
            let (min, max) = (lo[k], hi[k]);
            let rest = len.clamp(min, max);
            let lambda = lambdas[k];
            if rest == len && lambda == 0.0 {
                continue; // in range, and holding nothing
            }
            let (wi, wj) = (w[i], w[j]);
            let wsum = wi + wj;
            if !(len > MIN_LENGTH && wsum > 0.0) {
                continue; // no direction to push along, or nothing can move
            }
            let alpha = if MODE == PBD {
                0.0
            } else {
                compliance[k] * inv_dt2
            };
            // The direction the correction moves the points along: the link's now, or for
            // SHAKE its direction at the start of the substep while the two agree.
            let (mut nx, mut ny, mut cos) = (ex / len, ey / len, 1.0);
            if MODE == SHAKE {
                let g = grad0[k];
                let c = nx * g[0] + ny * g[1];
                if c >= SHAKE_MIN_COS {
                    (nx, ny, cos) = (g[0], g[1], c);
                }
            }
            let mut dl = (rest - len - alpha * lambda) / (wsum * cos + alpha);
            if MODE == PBD {
                dl *= stiffness[k];
            }
            // A link past its longest length may only pull (a negative multiplier), one
            // short of its shortest only push, one back in its range only let go of what
            // it held; an exact link either way.
            let total = lambda + dl;
            let clamped = if min == max {
                total
            } else if len > max || (len >= min && lambda < 0.0) {
                total.min(0.0)
            } else {
                total.max(0.0)
            };
            let dl = clamped - lambda;
            lambdas[k] = clamped;
            dx[i] -= wi * dl * nx;
            dy[i] -= wi * dl * ny;
            dx[j] += wj * dl * nx;
            dy[j] += wj * dl * ny;
        }
    }

    fn sweep_in_order(&mut self, points: &mut PointsMut<'_>, back: bool) {
        match (self.projection, back) {
            (Projection::Pbd, false) => self.sweep::<PBD, false>(points),
            (Projection::Xpbd, false) => self.sweep::<XPBD, false>(points),
            (Projection::Shake, false) => self.sweep::<SHAKE, false>(points),
            (Projection::Pbd, true) => self.sweep::<PBD, true>(points),
            (Projection::Xpbd, true) => self.sweep::<XPBD, true>(points),
            (Projection::Shake, true) => self.sweep::<SHAKE, true>(points),
        }
    }
}

impl Stage for LimitLinks {
    /// Which links broke, the breaks of the last step and the multipliers of its last
    /// substep; the links are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.a);
        out.u32s(&self.b);
        out.bools(&self.broken_flag);
        out.f32s(&self.lambda);
        out.f32(self.inv_dt2);
        let events: Vec<u32> = self
            .events
            .iter()
            .flat_map(|e| [e.link as u32, e.a as u32, e.b as u32, e.force.to_bits()])
            .collect();
        out.u32s(&events);
        out.bool(self.torn);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        input.expect_u32s("limit links", &self.a)?;
        input.expect_u32s("limit links", &self.b)?;
        let n = self.len();
        let (mut broken, mut lambda) = (vec![false; n], vec![0.0; n]);
        input.bools_into("broken links", &mut broken)?;
        input.f32s_into("limit multipliers", &mut lambda)?;
        let inv_dt2 = load_inv_dt2(input, "limit substep")?;
        let mut words = Vec::new();
        input.u32s_upto("breaks", 4 * n, &mut words)?;
        let events: Vec<Broken> = words
            .chunks_exact(4)
            .map(|w| Broken {
                link: w[0] as usize,
                a: w[1] as usize,
                b: w[2] as usize,
                force: f32::from_bits(w[3]),
            })
            .collect();
        let torn = input.bool("tear")?;
        let fits = |e: &Broken| {
            e.link < n
                && broken[e.link]
                && (e.a, e.b) == (self.a[e.link] as usize, self.b[e.link] as usize)
                && e.force.is_finite()
        };
        if words.len() % 4 != 0 || !events.iter().all(fits) {
            return Err(CoreError::BadState {
                what: "breaks".into(),
                why: "a break of a link that is not broken".into(),
            });
        }
        self.broken_flag = broken;
        self.lambda = lambda;
        self.inv_dt2 = inv_dt2;
        self.events.clear();
        self.events.extend(events);
        self.torn = torn;
        self.breakable = (0..n)
            .filter(|&k| !self.broken_flag[k] && self.break_force[k].is_finite())
            .count();
        self.some_asleep = false;
        self.order.clear();
        self.order
            .extend((0..n as u32).filter(|&k| !self.broken_flag[k as usize]));
        Ok(())
    }

    fn name(&self) -> &str {
        "limits"
    }

    fn has_work(&self) -> bool {
        !self.order.is_empty()
    }

    /// Only links that can break need the end of the substep, to be checked.
    fn has_velocity_work(&self) -> bool {
        self.breakable > 0
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        let all = self.a.iter().chain(&self.b).map(|&i| i as usize);
        verlet_core::check_indices("limit links", all, point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        for k in 0..self.len() {
            if !self.broken_flag[k] {
                couplings.join(self.a[k] as usize, self.b[k] as usize);
            }
        }
        true
    }

    fn recouple(&mut self) -> bool {
        std::mem::take(&mut self.torn)
    }

    /// A link whose points sleep is left out of the solve list (both its points are on
    /// one island).
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.some_asleep = sleeping.any();
        self.order.clear();
        let live = (0..self.len()).filter(|&k| {
            !(self.broken_flag[k] || self.some_asleep && sleeping.point(self.a[k] as usize))
        });
        self.order.extend(live.map(|k| k as u32));
    }

    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        if ctx.substep == 0 {
            self.events.clear();
        }
        self.inv_dt2 = ctx.inv_dt2;
        for &k in &self.order {
            self.lambda[k as usize] = 0.0;
        }
        if self.projection == Projection::Shake {
            self.grad0.resize(self.len(), [0.0; 2]);
            for &k in &self.order {
                let k = k as usize;
                let g = points.start_offset(self.a[k] as usize, self.b[k] as usize);
                let len = g.norm();
                self.grad0[k] = if len > MIN_LENGTH {
                    [g.x / len, g.y / len]
                } else {
                    [0.0; 2]
                };
            }
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.sweep_in_order(points, false);
        if ctx.iterations == 1 && self.loops {
            self.sweep_in_order(points, true);
        }
    }

    /// Breaks every link whose force over the substep exceeded its threshold.
    fn end_substep(&mut self, _: &mut VelocitiesMut<'_>, _: &StepContext) {
        let mut torn = 0;
        for &k in &self.order {
            let k = k as usize;
            let force = -self.lambda[k] * self.inv_dt2;
            if force.abs() > self.break_force[k] {
                self.broken_flag[k] = true;
                self.lambda[k] = 0.0;
                self.events.push(Broken {
                    link: k,
                    a: self.a[k] as usize,
                    b: self.b[k] as usize,
                    force,
                });
                torn += 1;
            }
        }
        if torn > 0 {
            let flags = &self.broken_flag;
            self.order.retain(|&k| !flags[k as usize]);
            // Only a breakable link breaks: a finite threshold was exceeded.
            self.breakable -= torn;
            self.torn = true;
        }
    }

    /// The largest distance a link is outside its range, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = self.order.iter().map(|&k| {
            let k = k as usize;
            let len = points.offset(self.a[k] as usize, self.b[k] as usize).norm();
            self.violation(k, len).abs()
        });
        Some(worst.fold(0.0, f32::max))
    }

    /// The largest distance an unbroken link is outside its range on the committed
    /// state, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len()).filter(|&k| !self.broken_flag[k]).map(|k| {
            let (i, j) = (self.a[k] as usize, self.b[k] as usize);
            let len = (points.position(j) - points.position(i)).norm();
            self.violation(k, len).abs()
        });
        Some(worst.fold(0.0, f32::max))
    }

    /// A link's length over the end of its range it is beyond.
    fn strained(&self, points: &PointSlices<'_>, factor: f32, report: &mut dyn FnMut(usize, f32)) {
        for k in (0..self.len()).filter(|&k| !self.broken_flag[k]) {
            let (i, j) = (self.a[k] as usize, self.b[k] as usize);
            let len = (points.position(j) - points.position(i)).norm();
            let end = len.clamp(self.min[k], self.max[k]);
            if end > 0.0 && verlet_core::stage::beyond(len / end, factor) {
                report(k, len / end);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::math::vec2;
    use verlet_core::{Point, Points};

    fn pair(distance: f32) -> Points {
        let mut points = Points::new();
        points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)).pinned(),
                Point::new(vec2(distance, 0.0)),
            ])
            .unwrap();
        points
    }

    fn solve_once(links: &mut LimitLinks, points: &mut Points) -> f32 {
        let ctx = StepContext::new(0.01, 1, 1, vec2(0.0, 0.0));
        let mut view = PointsMut::from_slices(points.slices_mut());
        links.begin_substep(&mut view, &ctx);
        links.solve(&mut view, &ctx);
        view.position(1).x
    }

    #[test]
    fn a_rope_only_pulls_and_a_spacer_only_pushes() {
        for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
            for (start, limit, end) in [
                (0.5, Limit::max(1.0), 0.5),
                (1.5, Limit::max(1.0), 1.0),
                (0.5, Limit::min(1.0), 1.0),
                (1.5, Limit::min(1.0), 1.5),
                (0.2, Limit::between(0.5, 1.0), 0.5),
                (0.7, Limit::between(0.5, 1.0), 0.7),
                (1.2, Limit::between(0.5, 1.0), 1.0),
                (0.7, Limit::exact(1.0), 1.0),
            ] {
                let mut points = pair(start);
                let mut links = LimitLinks::new(projection);
                links.add(&points, 0, 1, limit).unwrap();
                let x = solve_once(&mut links, &mut points);
                assert!(
                    (x - end).abs() < 1e-6,
                    "{projection:?} {limit:?} from {start}: {x}"
                );
            }
        }
    }

    #[test]
    fn bad_limits_are_refused_and_change_nothing() {
        let points = pair(1.0);
        let mut links = LimitLinks::new(Projection::Xpbd);
        for (limit, err) in [
            (
                Limit::between(1.0, 0.5),
                ConstraintError::InvalidLimits { min: 1.0, max: 0.5 },
            ),
            (
                Limit::between(-1.0, 0.5),
                ConstraintError::InvalidLimits {
                    min: -1.0,
                    max: 0.5,
                },
            ),
            (
                Limit::max(1.0).breaking_at(0.0),
                ConstraintError::InvalidBreakForce(0.0),
            ),
            (
                Limit::max(1.0).with_compliance(-1.0),
                ConstraintError::InvalidCompliance(-1.0),
            ),
        ] {
            assert_eq!(links.add(&points, 0, 1, limit), Err(err));
        }
        assert!(links.add(&points, 0, 1, Limit::max(f32::NAN)).is_err());
        assert_eq!(
            links.add(&points, 1, 1, Limit::max(1.0)),
            Err(ConstraintError::SamePoint(1))
        );
        assert!(links.is_empty());
        let k = links.add(&points, 0, 1, Limit::max(1.0)).unwrap();
        assert!(links.set_limit(k, Limit::between(2.0, 1.0)).is_err());
        assert_eq!(links.limit(k), Some(Limit::max(1.0)));
    }

    #[test]
    fn a_link_over_its_threshold_breaks_once_and_is_reported() {
        let mut points = pair(1.1);
        let mut links = LimitLinks::new(Projection::Xpbd);
        links
            .add(&points, 0, 1, Limit::exact(1.0).breaking_at(5.0))
            .unwrap();
        let ctx = StepContext::new(0.01, 1, 1, vec2(0.0, 0.0));
        {
            let mut view = PointsMut::from_slices(points.slices_mut());
            links.begin_substep(&mut view, &ctx);
            links.solve(&mut view, &ctx);
        }
        // Pulling 1 kg back 0.1 m in one 10 ms substep takes 1000 N.
        assert!((links.force(0).unwrap() - 1000.0).abs() < 1.0);
        let mut v = VelocitiesMut::from_slices(points.slices_mut());
        links.end_substep(&mut v, &ctx);
        assert_eq!(links.broken().len(), 1);
        assert_eq!(links.is_broken(0), Some(true));
        assert!(links.recouple());
        assert!(!links.recouple());
        assert!(!links.has_work());
        assert!(!links.has_velocity_work());
    }
}
