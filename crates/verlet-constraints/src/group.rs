//! Groups of points stored back to back, with the awake ones among them: the polygons of
//! the area and gas stages, the shapes of shape matching, the chains of rods.

use std::ops::Range;

use verlet_core::CoreError;
use verlet_core::island::{Couplings, EditLog, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};

use crate::distance::check_point;
use crate::error::ConstraintError;

/// The groups of a stage: group `k` is `indices[start[k]..start[k + 1]]`. A group's points
/// are tied into one body, so they sleep together: its first point tells.
#[derive(Debug, Clone)]
pub(crate) struct Groups {
    indices: Vec<u32>,
    start: Vec<u32>,
    /// While some points sleep: the groups whose points do not, in order
    /// ([`verlet_core::Stage::set_sleeping`]). `None` while every point is awake.
    awake: Option<Vec<u32>>,
    /// Per group, whether its points are a run of consecutive indices in order, as a
    /// scene's bodies are: such a group is read and written through slices.
    run: Vec<bool>,
}

impl Default for Groups {
    fn default() -> Self {
        Groups {
            indices: Vec::new(),
            start: vec![0],
            awake: None,
            run: Vec::new(),
        }
    }
}

impl Groups {
    /// The number of groups.
    /// Writes the groups' members, for a snapshot to check ([`verlet_core::Stage::save_state`]).
    pub fn save_structure(&self, out: &mut StateWriter) {
        out.u32s(&self.indices);
        out.u32s(&self.start);
    }

    /// Checks that a snapshot's groups are these.
    pub fn check_structure(
        &self,
        what: &str,
        input: &mut StateReader<'_>,
    ) -> Result<(), CoreError> {
        input.expect_u32s(what, &self.indices)?;
        input.expect_u32s(what, &self.start)
    }

    pub fn len(&self) -> usize {
        self.start.len() - 1
    }

    /// Where group `k`'s points are among all the points, for arrays kept per member.
    #[inline]
    pub fn range(&self, k: usize) -> Range<usize> {
        self.start[k] as usize..self.start[k + 1] as usize
    }

    /// The points of group `k`.
    #[inline]
    pub fn members(&self, k: usize) -> &[u32] {
        &self.indices[self.range(k)]
    }

    /// The points of group `k` as a range of indices, if they are consecutive and in order.
    #[inline]
    pub fn run(&self, k: usize) -> Option<Range<usize>> {
        self.run[k].then(|| {
            let first = self.indices[self.start[k] as usize] as usize;
            first..first + self.range(k).len()
        })
    }

    /// Appends the points of a new group after checking each against `point_count`: at
    /// least 3 points, none named twice. The group stays open — [`pending`](Self::pending)
    /// — until [`close`](Self::close) or [`abandon`](Self::abandon); on an error it is
    /// abandoned already.
    pub fn open(
        &mut self,
        points: impl IntoIterator<Item = usize>,
        point_count: usize,
    ) -> Result<(), ConstraintError> {
        let first = self.indices.len();
        for (pos, index) in points.into_iter().enumerate() {
            let checked = check_point(index, point_count).and_then(|i| {
                match self.indices[first..].iter().position(|&j| j == i) {
                    Some(prev) => Err(ConstraintError::RepeatedPoint {
                        index,
                        first: prev,
                        second: pos,
                    }),
                    None => Ok(i),
                }
            });
            match checked {
                Ok(i) => self.indices.push(i),
                Err(e) => {
                    self.abandon();
                    return Err(e);
                }
            }
        }
        let count = self.indices.len() - first;
        if count < 3 {
            self.abandon();
            return Err(ConstraintError::PolygonTooSmall(count));
        }
        Ok(())
    }

    /// The points of the open group.
    pub fn pending(&self) -> &[u32] {
        &self.indices[*self.start.last().expect("start holds 0") as usize..]
    }

    /// Drops the open group.
    pub fn abandon(&mut self) {
        let first = *self.start.last().expect("start holds 0") as usize;
        self.indices.truncate(first);
    }

    /// Closes the open group, records its couplings in `edits` and returns its index. It is
    /// solved from the next substep on, until the world says its points sleep.
    pub fn close(&mut self, edits: &mut EditLog) -> usize {
        edits.couple(self.pending().iter().map(|&i| i as usize));
        let pending = self.pending();
        self.run.push(pending.windows(2).all(|p| p[1] == p[0] + 1));
        self.start.push(self.indices.len() as u32);
        let k = self.len() - 1;
        if let Some(awake) = &mut self.awake {
            awake.push(k as u32);
        }
        k
    }

    /// Removes every group from index `len` on, recording the couplings in `edits`.
    pub fn truncate(&mut self, len: usize, edits: &mut EditLog) {
        if len >= self.len() {
            return;
        }
        self.awake = None;
        let cut = self.start[len] as usize;
        edits.couple(self.indices[cut..].iter().map(|&i| i as usize));
        self.indices.truncate(cut);
        self.start.truncate(len + 1);
        self.run.truncate(len);
    }

    /// Records for the world that group `k`'s parameters changed.
    pub fn touch(&self, k: usize, edits: &mut EditLog) {
        edits.touch(self.members(k).iter().map(|&i| i as usize));
    }

    /// How many groups are solved: the awake ones.
    #[inline]
    pub fn awake_count(&self) -> usize {
        self.awake.as_ref().map_or(self.len(), Vec::len)
    }

    /// The `j`th of the groups solved.
    #[inline]
    pub fn awake(&self, j: usize) -> usize {
        self.awake.as_ref().map_or(j, |a| a[j] as usize)
    }

    /// Leaves out the groups whose points sleep.
    pub fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.awake = sleeping.any().then(|| {
            let first = |k: usize| self.indices[self.start[k] as usize] as usize;
            let awake = (0..self.len()).filter(|&k| !sleeping.point(first(k)));
            awake.map(|k| k as u32).collect()
        });
    }

    /// Ties each group's points into one body.
    pub fn couple(&self, couplings: &mut Couplings) {
        for k in 0..self.len() {
            couplings.join_all(self.members(k).iter().map(|&i| i as usize));
        }
    }

    /// Checks every point index against `point_count`; `what` names the stage.
    pub fn validate(&self, what: &str, point_count: usize) -> Result<(), CoreError> {
        let all = self.indices.iter().map(|&i| i as usize);
        verlet_core::check_indices(what, all, point_count)
    }
}

/// Reads a list of `f32` into `out` (of its length), refusing a value that is not finite,
/// or (`non_negative`) one below 0: a snapshot's parameters, checked as a setter would.
pub(crate) fn load_finite(
    input: &mut StateReader<'_>,
    what: &str,
    out: &mut [f32],
    non_negative: bool,
) -> Result<(), CoreError> {
    input.f32s_into(what, out)?;
    match out
        .iter()
        .find(|v| !v.is_finite() || (non_negative && **v < 0.0))
    {
        Some(v) => Err(CoreError::BadState {
            what: what.to_string(),
            why: format!("{v} is out of range"),
        }),
        None => Ok(()),
    }
}

/// Writes a stage's per-constraint values (rest lengths, angles, targets), multipliers and
/// the last substep's `1 / h^2`: what most stages carry from step to step.
pub(crate) fn save_values(out: &mut StateWriter, values: &[f32], lambda: &[f32], inv_dt2: f32) {
    out.f32s(values);
    out.f32s(lambda);
    out.f32(inv_dt2);
}

/// Reads back what [`save_values`] wrote: `values` values (finite, and `>= 0` when
/// `non_negative`), the multipliers of `constraints` constraints (any value) and `1 / h^2`.
pub(crate) fn load_values(
    input: &mut StateReader<'_>,
    what: &str,
    (values, constraints): (usize, usize),
    non_negative: bool,
) -> Result<(Vec<f32>, Vec<f32>, f32), CoreError> {
    let (mut values, mut lambda) = (vec![0.0; values], vec![0.0; constraints]);
    load_finite(input, what, &mut values, non_negative)?;
    // Multipliers only report forces, and every substep starts them again: whatever a
    // world that blew up holds, its own snapshot restores.
    input.f32s_into(what, &mut lambda)?;
    Ok((values, lambda, load_inv_dt2(input, what)?))
}

/// Reads a substep's `1 / h^2`, refusing one that is not finite and >= 0.
pub(crate) fn load_inv_dt2(input: &mut StateReader<'_>, what: &str) -> Result<f32, CoreError> {
    let v = input.f32(what)?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(CoreError::BadState {
            what: what.to_string(),
            why: format!("{v} is out of range"),
        })
    }
}

/// Reads a list of vectors into `out` (of its length), refusing one that is not finite.
pub(crate) fn load_finite_vec2s(
    input: &mut StateReader<'_>,
    what: &str,
    out: &mut [verlet_core::Vec2],
) -> Result<(), CoreError> {
    input.vec2s_into(what, out)?;
    match out.iter().find(|v| !verlet_core::math::is_finite(**v)) {
        Some(v) => Err(CoreError::BadState {
            what: what.to_string(),
            why: format!("({}, {}) is not finite", v.x, v.y),
        }),
        None => Ok(()),
    }
}
