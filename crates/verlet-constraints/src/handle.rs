//! Drag handles: a point pulled toward a moving target by a spring of given compliance — a
//! mouse dragging cloth, a hand holding a rope.
//!
//! A handle is a zero-length XPBD constraint `C = x - t` between its point and its target,
//! which is not a point and has no mass: `dl = (-C - alpha~ lambda) / (w + alpha~)` along
//! each axis, with `alpha~ = compliance / h^2` (compliance in m/N). PBD moves the point
//! `stiffness` of the way instead; SHAKE is XPBD here, the constraint having the same
//! direction at the start of the substep as now. `lambda / h^2` is the force the handle
//! pulled with, which [`Handles::force`] reports.
//!
//! A target set once a frame is reached smoothly: within a step, substep `s` of `S` aims
//! at the point `(s + 1) / S` of the way from the last target to the new one, so a hand
//! moving 10 cm a frame does not yank the point 10 cm in the first substep.
//!
//! The stage runs in [`Phase::Drive`], before the constraints and contacts, which have the
//! last word in each iteration: a handle drags a cloth, the cloth's links hold it together,
//! and the ground keeps it out. Moving a handle wakes its point's body.
//!
//! ```
//! use verlet_constraints::{Handle, Handles, Projection};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let p = points.add(Point::new(vec2(0.0, 0.0)))?;
//! let mut handles = Handles::new(Projection::Xpbd);
//! let grab = handles.grab(&points, p, vec2(0.0, 0.0), Handle::with_compliance(1e-3))?;
//! handles.set_target(grab, vec2(0.5, 0.2))?; // the mouse moved
//! handles.release(grab)?;
//! assert!(handles.set_target(grab, vec2(0.0, 0.0)).is_err());
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::math::is_finite;
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointStorage, PointsMut, Stage, StepContext, Vec2, stage::Phase};

use crate::Projection;
use crate::distance::{check_compliance, check_point, check_stiffness};
use crate::error::ConstraintError;
use crate::group::{load_finite_vec2s, load_inv_dt2};

/// The parameters of one handle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Handle {
    /// XPBD compliance in m/N (>= 0), used by [`Projection::Xpbd`] and
    /// [`Projection::Shake`]: 0 holds the point on the target.
    pub compliance: f32,
    /// PBD stiffness in [0, 1], used by [`Projection::Pbd`].
    pub stiffness: f32,
}

impl Handle {
    /// A handle that holds its point on the target.
    pub fn rigid() -> Self {
        Handle {
            compliance: 0.0,
            stiffness: 1.0,
        }
    }

    /// A handle pulling with a spring of `compliance` m/N.
    pub fn with_compliance(compliance: f32) -> Self {
        Handle {
            compliance,
            ..Self::rigid()
        }
    }

    /// The same handle with PBD stiffness `stiffness` (in [0, 1]).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }

    /// Checks every parameter: compliance finite and >= 0, stiffness in [0, 1].
    pub fn validate(&self) -> Result<(), ConstraintError> {
        check_compliance(self.compliance)?;
        check_stiffness(self.stiffness)?;
        Ok(())
    }
}

/// A set of drag handles, solved as one stage in the drive phase (see the
/// [module docs](self)).
#[derive(Debug, Clone, Default)]
pub struct Handles {
    point: Vec<u32>,
    params: Vec<Handle>,
    /// The target set by the user, and the one the last step reached.
    target: Vec<Vec2>,
    reached: Vec<Vec2>,
    /// Where this substep aims, between the two.
    aim: Vec<Vec2>,
    lambda: Vec<Vec2>,
    held: Vec<bool>,
    /// The handles solved: the held ones whose point is awake.
    order: Vec<u32>,
    inv_dt2: f32,
    projection: Projection,
    edits: EditLog,
}

impl Handles {
    /// An empty set using `projection`.
    pub fn new(projection: Projection) -> Self {
        Handles {
            projection,
            ..Default::default()
        }
    }

    /// How many handles hold a point.
    pub fn len(&self) -> usize {
        self.held.iter().filter(|&&h| h).count()
    }

    /// Whether no handle holds a point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Grabs point `point` of `points` with a handle whose target starts at `target` (m),
    /// and returns the handle's index. The index of a released handle may be given to a
    /// later grab.
    ///
    /// Rejected: an index out of range, a non-finite target, a parameter
    /// [`Handle::validate`] refuses.
    pub fn grab<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        point: usize,
        target: Vec2,
        handle: Handle,
    ) -> Result<usize, ConstraintError> {
        let p = check_point(point, points.len())?;
        check_target(target)?;
        handle.validate()?;
        let k = match self.held.iter().position(|&h| !h) {
            Some(k) => k,
            None => {
                self.point.push(0);
                self.params.push(handle);
                self.target.push(target);
                self.reached.push(target);
                self.aim.push(target);
                self.lambda.push(Vec2::zeros());
                self.held.push(false);
                self.held.len() - 1
            }
        };
        self.point[k] = p;
        self.params[k] = handle;
        self.target[k] = target;
        self.reached[k] = target;
        self.aim[k] = target;
        self.lambda[k] = Vec2::zeros();
        self.held[k] = true;
        self.order.push(k as u32);
        self.edits.touch([point]);
        Ok(k)
    }

    /// Lets go of the point handle `k` holds.
    pub fn release(&mut self, k: usize) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.held[k] = false;
        self.lambda[k] = Vec2::zeros();
        self.order.retain(|&j| j as usize != k);
        self.edits.touch([self.point[k] as usize]);
        Ok(())
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        if self.held.get(k) == Some(&true) {
            Ok(())
        } else {
            Err(ConstraintError::NotHeld(k))
        }
    }

    /// Moves the target of handle `k` (m). The point follows over the next step.
    pub fn set_target(&mut self, k: usize, target: Vec2) -> Result<(), ConstraintError> {
        self.check(k)?;
        check_target(target)?;
        self.target[k] = target;
        self.edits.touch([self.point[k] as usize]);
        Ok(())
    }

    /// The target of handle `k`, in m.
    pub fn target(&self, k: usize) -> Option<Vec2> {
        self.check(k).ok()?;
        Some(self.target[k])
    }

    /// The point handle `k` holds.
    pub fn point(&self, k: usize) -> Option<usize> {
        self.check(k).ok()?;
        Some(self.point[k] as usize)
    }

    /// The force handle `k` pulled its point with over the last substep, in N.
    pub fn force(&self, k: usize) -> Option<Vec2> {
        self.check(k).ok()?;
        Some(self.lambda[k] * self.inv_dt2)
    }
}

fn check_target(target: Vec2) -> Result<(), ConstraintError> {
    if is_finite(target) {
        Ok(())
    } else {
        Err(ConstraintError::InvalidTarget {
            x: target.x,
            y: target.y,
        })
    }
}

impl Stage for Handles {
    /// Which handles hold, their targets, where the last step left them and the
    /// multipliers of its last substep; the points they hold are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.point);
        out.bools(&self.held);
        for v in [&self.target, &self.reached, &self.aim, &self.lambda] {
            out.vec2s(v);
        }
        out.f32(self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        input.expect_u32s("handles", &self.point)?;
        let n = self.point.len();
        let mut held = vec![false; n];
        input.bools_into("held handles", &mut held)?;
        let mut v = [(); 4].map(|_| vec![Vec2::zeros(); n]);
        for (name, list) in ["targets", "reached", "aims", "multipliers"]
            .iter()
            .zip(&mut v)
        {
            load_finite_vec2s(input, &format!("handle {name}"), list)?;
        }
        self.inv_dt2 = load_inv_dt2(input, "handle substep")?;
        let [target, reached, aim, lambda] = v;
        (self.target, self.reached, self.aim, self.lambda) = (target, reached, aim, lambda);
        self.held = held;
        self.order.clear();
        self.order
            .extend((0..n as u32).filter(|&k| self.held[k as usize]));
        Ok(())
    }

    fn name(&self) -> &str {
        "handles"
    }

    fn phase(&self) -> Phase {
        Phase::Drive
    }

    fn has_work(&self) -> bool {
        !self.order.is_empty()
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        let held = (0..self.held.len()).filter(|&k| self.held[k]);
        verlet_core::check_indices("handles", held.map(|k| self.point[k] as usize), point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    /// A handle ties its point to the world, not to another point.
    fn couple(&self, _: &mut Couplings) -> bool {
        true
    }

    /// A handle whose point sleeps is skipped; moving its target wakes the point.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.order.clear();
        for k in 0..self.held.len() {
            if self.held[k] && !sleeping.point(self.point[k] as usize) {
                self.order.push(k as u32);
            }
        }
    }

    fn begin_substep(&mut self, _: &mut PointsMut<'_>, ctx: &StepContext) {
        self.inv_dt2 = ctx.inv_dt2;
        let along = (ctx.substep + 1) as f32 / ctx.substeps as f32;
        let last = ctx.substep + 1 == ctx.substeps;
        for &k in &self.order {
            let k = k as usize;
            let (from, to) = (self.reached[k], self.target[k]);
            self.aim[k] = if last { to } else { from + (to - from) * along };
            if last {
                self.reached[k] = to;
            }
            self.lambda[k] = Vec2::zeros();
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        for &k in &self.order {
            let k = k as usize;
            let i = self.point[k] as usize;
            let w = points.inv_mass(i);
            if w == 0.0 {
                continue;
            }
            let c = points.position(i) - self.aim[k];
            let step = match self.projection {
                Projection::Pbd => -c * (self.params[k].stiffness / w),
                Projection::Xpbd | Projection::Shake => {
                    let alpha = self.params[k].compliance * ctx.inv_dt2;
                    (-c - self.lambda[k] * alpha) / (w + alpha)
                }
            };
            self.lambda[k] += step;
            points.translate(i, step * w);
        }
    }

    /// The largest distance of a held point from where its handle aims, in m (0 for a
    /// compliant handle, which is meant to lag).
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = self.order.iter().map(|&k| {
            let k = k as usize;
            if self.params[k].compliance > 0.0 {
                0.0
            } else {
                (points.position(self.point[k] as usize) - self.aim[k]).norm()
            }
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
    fn a_rigid_handle_reaches_its_target_by_the_last_substep() {
        let mut points = Points::new();
        points.add(Point::new(vec2(0.0, 0.0))).unwrap();
        let mut handles = Handles::new(Projection::Xpbd);
        let k = handles
            .grab(&points, 0, vec2(0.0, 0.0), Handle::rigid())
            .unwrap();
        handles.set_target(k, vec2(1.0, 0.0)).unwrap();
        let ctx = StepContext::new(0.01, 4, 1, vec2(0.0, 0.0));
        let mut view = PointsMut::from_slices(points.slices_mut());
        for s in 0..4 {
            handles.begin_substep(&mut view, &ctx.at(s, 0));
            handles.solve(&mut view, &ctx.at(s, 0));
            let x = view.position(0).x;
            assert!((x - 0.25 * (s + 1) as f32).abs() < 1e-6, "substep {s}: {x}");
        }
    }

    #[test]
    fn bad_handles_are_refused_and_a_released_slot_is_reused() {
        let mut points = Points::new();
        points.add(Point::new(vec2(0.0, 0.0))).unwrap();
        let mut handles = Handles::new(Projection::Xpbd);
        let nan = vec2(f32::NAN, 0.0);
        assert!(
            handles
                .grab(&points, 3, vec2(0.0, 0.0), Handle::rigid())
                .is_err()
        );
        assert!(handles.grab(&points, 0, nan, Handle::rigid()).is_err());
        assert!(
            handles
                .grab(&points, 0, vec2(0.0, 0.0), Handle::with_compliance(-1.0))
                .is_err()
        );
        assert!(handles.is_empty());
        let k = handles
            .grab(&points, 0, vec2(0.0, 0.0), Handle::rigid())
            .unwrap();
        assert!(handles.set_target(k, nan).is_err());
        assert_eq!(handles.target(k), Some(vec2(0.0, 0.0)));
        handles.release(k).unwrap();
        assert_eq!(handles.release(k), Err(ConstraintError::NotHeld(k)));
        assert!(!handles.has_work());
        assert_eq!(
            handles.grab(&points, 0, vec2(1.0, 0.0), Handle::rigid()),
            Ok(k)
        );
    }
}
