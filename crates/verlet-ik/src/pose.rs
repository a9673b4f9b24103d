//! A chain's pose during one solve call: the working copy both solvers iterate on.
//!
//! The stage copies a chain's points into this pose in the frame of its root (root at the
//! origin, every point taken with `PointsMut::offset`, so a chain far from the world origin
//! loses no precision), lets the chosen solver iterate on it, and writes back only the
//! difference. Working on a copy also lets the blend compare the pose before and after.

use verlet_core::{
    Vec2,
    math::{cross, rotate, signed_angle, solve_tridiagonal, try_normalize},
};

use crate::joint::Joint;

/// The turn (rad) that bends a chain out of a saddle (see [`Pose::kick`]).
const KICK: f32 = 0.1;

/// How far from collinear (the sine of the angle, relative) a pose may be and still count
/// as a saddle.
const COLLINEAR: f32 = 1e-6;

/// A segment within this fraction of its length (about eight rounding steps of an `f32`)
/// needs no more Newton steps.
const LENGTH_TOLERANCE: f32 = 1e-6;

/// The most Newton steps [`Pose::restore_lengths`] takes: the error squares with each, so
/// even a chain stretched by a tenth is within the tolerance after three.
const MAX_LENGTH_STEPS: usize = 4;

/// Scratch of the length solve, one entry per segment: its unit direction, the diagonal,
/// its coupling to the next segment, and the right-hand side (the length error, then the
/// solved multiplier).
#[derive(Debug, Clone, Default)]
pub(crate) struct LengthScratch {
    dir: Vec<Vec2>,
    diag: Vec<f32>,
    coupling: Vec<f32>,
    rhs: Vec<f32>,
}

impl LengthScratch {
    /// Room for chains of up to `segments` segments.
    pub fn resize(&mut self, segments: usize) {
        self.dir.resize(segments, Vec2::zeros());
        for v in [&mut self.diag, &mut self.coupling, &mut self.rhs] {
            v.resize(segments, 0.0);
        }
    }
}

/// One chain, in its root's frame.
pub(crate) struct Pose<'a> {
    /// The chain's points, root first; the root stays at the origin.
    pub points: &'a mut [Vec2],
    /// The joints, one per segment.
    pub joints: &'a [Joint],
    /// The length each segment is held at, in m: its length when the chain was added.
    pub lengths: &'a [f32],
    /// The unit direction the root joint is measured from.
    pub frame: Vec2,
    /// The target, in m from the root.
    pub target: Vec2,
}

/// The direction joint `j` is measured from: the nearest segment before it of non-zero
/// length, or `frame` for the root joint. `segment(i)` is the vector of segment `i`.
#[inline]
pub(crate) fn parent_direction(segment: impl Fn(usize) -> Vec2, j: usize, frame: Vec2) -> Vec2 {
    (0..j)
        .rev()
        .map(segment)
        .find(|s| s.x != 0.0 || s.y != 0.0)
        .unwrap_or(frame)
}

impl Pose<'_> {
    /// The number of points.
    #[inline]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// The vector of segment `i`.
    #[inline]
    pub fn segment(&self, i: usize) -> Vec2 {
        self.points[i + 1] - self.points[i]
    }

    /// The distance from the tip to the target, in m.
    #[inline]
    pub fn tip_error(&self) -> f32 {
        (self.target - self.points[self.len() - 1]).norm()
    }

    /// The angle of joint `j` (rad, in (-pi, pi]).
    #[inline]
    pub fn angle(&self, j: usize) -> f32 {
        let parent = parent_direction(|i| self.segment(i), j, self.frame);
        signed_angle(parent, self.segment(j))
    }

    /// Turns every point beyond point `j` about it by `angle` (rad).
    #[inline]
    pub fn turn_beyond(&mut self, j: usize, angle: f32) {
        self.turn_beyond_by(j, angle.cos(), angle.sin());
    }

    /// Turns every point beyond point `j` about it by the angle whose cosine and sine are
    /// given.
    #[inline]
    pub fn turn_beyond_by(&mut self, j: usize, cos: f32, sin: f32) {
        let (head, tail) = self.points.split_at_mut(j + 1);
        let pivot = head[j];
        for p in tail {
            *p = pivot + rotate(*p - pivot, cos, sin);
        }
    }

    /// Brings every segment back to its length, the root held still and every other point
    /// given the same weight: the smallest such move, found by Newton steps on the chain's
    /// length constraints. Each step solves the tridiagonal system `J W J^T dl = -C`
    /// exactly ([`solve_tridiagonal`], as the distance constraints' direct solver does for
    /// a chain) and moves the points by `W J^T dl`; it stops once every segment is within
    /// [`LENGTH_TOLERANCE`] of its length, which a pose the solver only turned (CCD turns
    /// segments rigidly) already is.
    pub fn restore_lengths(&mut self, scratch: &mut LengthScratch) {
        let m = self.len() - 1;
        let LengthScratch {
            dir,
            diag,
            coupling,
            rhs,
        } = scratch;
        let (dir, diag, coupling, rhs) = (
            &mut dir[..m],
            &mut diag[..m],
            &mut coupling[..m],
            &mut rhs[..m],
        );
        // The inverse weight of point i: the root's 0, every other point's 1.
        let w = |i: usize| if i == 0 { 0.0 } else { 1.0 };
        for _ in 0..MAX_LENGTH_STEPS {
            let mut worst = 0.0f32;
            for j in 0..m {
                let d = self.points[j + 1] - self.points[j];
                let len = d.norm();
                let rest = self.lengths[j];
                if len <= f32::MIN_POSITIVE {
                    // No direction to correct along: this row solves to zero.
                    (dir[j], diag[j], rhs[j]) = (Vec2::zeros(), 1.0, 0.0);
                    continue;
                }
                worst = worst.max((len - rest).abs() / rest.max(f32::MIN_POSITIVE));
                (dir[j], diag[j], rhs[j]) = (d / len, w(j) + w(j + 1), rest - len);
            }
            if worst <= LENGTH_TOLERANCE {
                return;
            }
            // Segments j and j + 1 couple through point j + 1; the system is symmetric.
            for j in 0..m.saturating_sub(1) {
                coupling[j] = -w(j + 1) * dir[j].dot(&dir[j + 1]);
            }
            // Every pivot is at least 1: the diagonal is 1 or 2 and |coupling| <= 1.
            solve_tridiagonal(diag, coupling, coupling, rhs);
            for j in 0..m {
                let push = dir[j] * rhs[j];
                self.points[j] -= push * w(j);
                self.points[j + 1] += push * w(j + 1);
            }
        }
    }

    /// Whether any joint has limits.
    pub fn limited(&self) -> bool {
        self.joints.iter().any(|j| !j.is_free())
    }

    /// Puts every joint outside its limits back on the nearer limit.
    pub fn restore_limits(&mut self) {
        for j in 0..self.len() - 1 {
            let joint = self.joints[j];
            if joint.is_free() {
                continue;
            }
            let now = self.angle(j);
            let turn = joint.turn(now, now);
            if turn != 0.0 {
                self.turn_beyond(j, turn);
            }
        }
    }

    /// Whether the pose sits on a saddle no solver iteration leaves: every point on the line
    /// through the root and a target that is in reach but not reached. CCD sees a zero
    /// angle at every pivot there, and FABRIK's passes put every point back on the line.
    pub fn on_saddle(&self, tolerance: f32) -> bool {
        let t = self.target;
        let reach: f32 = self.lengths.iter().sum();
        let distance = t.norm();
        distance < reach - tolerance
            && self.points[1..]
                .iter()
                .all(|&p| cross(p, t).abs() <= COLLINEAR * p.norm() * distance)
    }

    /// Bends the chain out of a saddle: turns the joint nearest the root that can turn by
    /// [`KICK`] (counter-clockwise if its limits and weight let it, else clockwise). The
    /// root end, because CCD's next sweep starts at the tip and would turn a bend there
    /// straight back; a turned root leaves every pivot beyond it off the target's line.
    pub fn kick(&mut self) {
        for j in 0..self.len() - 1 {
            let joint = self.joints[j];
            let now = self.angle(j);
            for kick in [KICK, -KICK] {
                let turn = joint.turn(now, now + kick);
                if turn != 0.0 {
                    self.turn_beyond(j, turn);
                    return;
                }
            }
        }
    }

    /// Moves the pose back toward `before` (the pose at the start of the call), keeping the
    /// fraction `blend` of the way: each segment turned by `blend` times its own turn, its
    /// length interpolated, the chain rebuilt from the root.
    pub fn blend_from(&mut self, before: &[Vec2], blend: f32) {
        let mut solved = self.points[0];
        for j in 0..self.len() - 1 {
            let old = before[j + 1] - before[j];
            let new = self.points[j + 1] - solved;
            let (old_len, new_len) = (old.norm(), new.norm());
            let len = old_len + blend * (new_len - old_len);
            let angle = blend * signed_angle(old, new);
            let dir = try_normalize(rotate(old, angle.cos(), angle.sin()))
                .or_else(|| try_normalize(new))
                .unwrap_or(Vec2::zeros());
            solved = self.points[j + 1];
            self.points[j + 1] = self.points[j] + dir * len;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn restored(mut points: Vec<Vec2>, lengths: &[f32]) -> Vec<Vec2> {
        let joints = vec![Joint::default(); lengths.len()];
        let mut scratch = LengthScratch::default();
        scratch.resize(lengths.len());
        let mut pose = Pose {
            points: &mut points,
            joints: &joints,
            lengths,
            frame: Vec2::x(),
            target: Vec2::zeros(),
        };
        pose.restore_lengths(&mut scratch);
        points
    }

    #[test]
    fn a_stretched_and_bent_chain_gets_its_lengths_back_with_the_root_still() {
        // Eight segments of 0.15 m, each stretched or squeezed by up to 10 %, zig-zagging.
        let lengths = [0.15f32; 8];
        let mut points = vec![Vec2::zeros()];
        for k in 0..8 {
            let a = if k % 2 == 0 { 0.4f32 } else { -0.3 };
            let scale = 1.0 + 0.1 * ((k as f32) * 1.7).sin();
            let last = *points.last().unwrap();
            points.push(last + Vec2::new(a.cos(), a.sin()) * (0.15 * scale));
        }
        let out = restored(points, &lengths);
        assert_eq!(out[0], Vec2::zeros());
        for j in 0..8 {
            let len = (out[j + 1] - out[j]).norm();
            assert!((len / 0.15 - 1.0).abs() < 2e-6, "segment {j}: {len}");
        }
    }

    #[test]
    fn coincident_points_stay_finite() {
        let lengths = [0.1f32, 0.1, 0.1];
        let points = vec![
            Vec2::zeros(),
            Vec2::zeros(),
            Vec2::new(0.05, 0.0),
            Vec2::new(0.05, 0.0),
        ];
        let out = restored(points, &lengths);
        assert!(
            out.iter().all(|p| p.x.is_finite() && p.y.is_finite()),
            "{out:?}"
        );
        assert_eq!(out[0], Vec2::zeros());
    }
}
