//! The IK stage: many chains over the shared points, each solved by CCD or FABRIK.
//!
//! Chains are stored back to back: one array of point indices and one of joints, cut into
//! chains by an array of offsets, and one record of settings per chain. A solve call walks
//! the chains in order; for each it copies the points into a pose in the root's frame,
//! runs the chain's solver for up to its iteration cap, brings the segments back to their
//! lengths, blends, puts limits back, and writes the difference back as displacements.
//! The scratch the poses live in grows when a longer chain is added, never during a step.
//!
//! The segment lengths a chain holds are measured when it is added. The world's prediction
//! stretches a moving chain (each point flies straight on); left to the distance
//! constraints, that stretch would be taken out of both ends of each link, the root's
//! included, so every fast IK motion would drag a free root (a body's shoulder) after the
//! chain, and push the body it belongs to around. So the stage takes it out itself: the
//! smallest move of the chain's points, the root held still and the others weighted
//! equally, that puts every segment back at its length (Newton steps on the chain's
//! tridiagonal system; see `Pose::restore_lengths`). Eight Gauss-Seidel passes of the same
//! projection came first; they left up to 1e-3 of a segment's stretch in the `arm 8` bench
//! scene and cost half its step. Exact follow-the-leader placement (one pass moving only
//! the outer point of each segment) was tried and rejected: it turns a sag at the root
//! into a swing at the tip, and CCD under gravity wandered by centimetres with it.

use verlet_core::island::{Couplings, Edit, EditLog, SleepMask, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, Phase, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2,
    math::{is_finite, signed_angle, try_normalize},
};

use crate::error::IkError;
use crate::joint::Joint;
use crate::pose::{LengthScratch, Pose, parent_direction};
use crate::{ccd, fabrik};

/// The largest iteration cap a chain accepts.
pub const MAX_ITERATIONS: u32 = 1024;

/// The algorithm that solves a chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Solver {
    /// Cyclic coordinate descent: one joint at a time, tip to root (see [`crate::ccd`]).
    #[default]
    Ccd,
    /// Forward and backward reaching IK: the whole chain per pass (see [`crate::fabrik`]).
    Fabrik,
}

/// What the root joint's angle (and so its limits) is measured from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RootFrame {
    /// A fixed world direction, given as its angle in rad counter-clockwise from +x: for
    /// a chain on a fixed base (a crane on the ground, a tentacle on a wall).
    Fixed(f32),
    /// The direction from this point to the root: for a chain whose root is a point of a
    /// body that moves and turns (a shoulder, measured from the body's centre or its
    /// neck), so the limits turn with the body. Must not be a point of the chain itself.
    /// Where the point coincides with the root, +x is used.
    Point(usize),
}

impl Default for RootFrame {
    /// `Fixed(0.0)`: +x.
    fn default() -> Self {
        RootFrame::Fixed(0.0)
    }
}

/// The settings of one chain, for [`IkChains::add_chain`].
///
/// ```
/// use verlet_ik::{ChainSpec, Joint, RootFrame, Solver};
/// use verlet_core::math::vec2;
/// let leg = ChainSpec {
///     solver: Solver::Fabrik,
///     joint: Joint::limited(-2.0, 0.0),             // knees bend one way
///     root_frame: RootFrame::Fixed(-std::f32::consts::FRAC_PI_2), // angles from straight down
///     ..ChainSpec::new(vec2(0.3, 0.0))
/// };
/// assert!(leg.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainSpec {
    /// The point the tip reaches for, in m.
    pub target: Vec2,
    /// The solver.
    pub solver: Solver,
    /// The distance (m, finite, >= 0) under which the tip counts as on its target: the chain
    /// stops iterating there. Default 1e-3.
    pub tolerance: f32,
    /// The iteration cap: at most this many IK iterations (a CCD sweep, or a FABRIK pair of
    /// passes) per call of the stage's `solve`, that is per solver iteration of the world
    /// (1..=[`MAX_ITERATIONS`]). Default 1: the physics gets a say between iterations.
    pub max_iterations: u32,
    /// How much of the IK the chain takes, in [0, 1]: 0 is pure physics (the chain is left
    /// alone), 1 is pure IK (each call ends on the solver's pose), in between each call
    /// moves the chain that fraction of the way from where the physics left it to the
    /// solver's pose. Default 1.
    pub blend: f32,
    /// What the root joint is measured from. Default [`RootFrame::Fixed`]`(0.0)`, +x.
    pub root_frame: RootFrame,
    /// The joint every joint of the chain starts as (change one with
    /// [`IkChains::set_joint`]). Default [`Joint::FREE`].
    pub joint: Joint,
}

impl ChainSpec {
    /// A CCD chain reaching for `target` (m) with the defaults listed on each field.
    pub fn new(target: Vec2) -> Self {
        ChainSpec {
            target,
            solver: Solver::Ccd,
            tolerance: 1e-3,
            max_iterations: 1,
            blend: 1.0,
            root_frame: RootFrame::default(),
            joint: Joint::FREE,
        }
    }

    /// Checks every field but the root frame's point index (which needs the points; the
    /// chain checks it when the spec is given to it).
    pub fn validate(&self) -> Result<(), IkError> {
        check_target(self.target)?;
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(IkError::InvalidTolerance(self.tolerance));
        }
        if !(1..=MAX_ITERATIONS).contains(&self.max_iterations) {
            return Err(IkError::InvalidIterations {
                value: self.max_iterations,
                max: MAX_ITERATIONS,
            });
        }
        check_blend(self.blend)?;
        if let RootFrame::Fixed(angle) = self.root_frame {
            if !angle.is_finite() {
                return Err(IkError::NonFiniteAngle(angle));
            }
        }
        self.joint.validate()
    }
}

/// A set of IK chains, solved as one stage in the [`Phase::Drive`] phase.
///
/// ```
/// use verlet_ik::{IkChains, Solver};
/// use verlet_core::{Point, Points, math::vec2};
/// let mut points = Points::new();
/// let arm = points.add_all(&[
///     Point::new(vec2(0.0, 0.0)).pinned(),
///     Point::new(vec2(1.0, 0.0)),
///     Point::new(vec2(2.0, 0.0)),
/// ])?;
/// let mut ik = IkChains::new();
/// let chain = ik.add(&points, arm.clone(), vec2(1.0, 1.0))?;
/// ik.set_solver(chain, Solver::Fabrik)?;
/// assert_eq!(ik.target(chain), Some(vec2(1.0, 1.0)));
/// assert!(ik.add(&points, [0, 1, 0], vec2(1.0, 1.0)).is_err()); // point 0 twice
/// assert_eq!(ik.len(), 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Holding still
///
/// A chain only ever aims its tip; the rest of its points have a one- or more-dimensional
/// family of poses to choose from that all reach. Left there, the motion of the reach (IK
/// moves displacement, and the commit turns displacement into velocity) kept swinging
/// through that family with nothing to damp it, and gravity sagged the tip out of its
/// tolerance and the solver snapped it back, a cycle of its own: a 4-segment arm holding a
/// target kept its joints moving at 29 m/s at 8 substeps, and never slept. So a chain
/// whose tip is within its tolerance after a solve call keeps that pose: every later call
/// puts the chain back in it (carried along by the root and turned with the root frame),
/// which undoes each substep's sag before it becomes velocity, so the chain comes to rest
/// and can sleep. It lets go as soon as the held pose misses the target by more than the
/// tolerance (the root moved, or the physics pushed the chain away for good) and whenever
/// the chain is edited (a new target, solver, blend, spec or joint), and solves again from
/// wherever the chain then is.
#[derive(Debug, Clone)]
pub struct IkChains {
    /// Point indices of every chain, root first, back to back.
    indices: Vec<u32>,
    /// Chain `k` is `indices[start[k]..start[k + 1]]`.
    start: Vec<u32>,
    /// Joints, back to back: chain `k` has `n - 1`, from `start[k] - k`.
    joints: Vec<Joint>,
    /// Segment lengths (m), measured when each chain was added; indexed as `joints`.
    rest: Vec<f32>,
    specs: Vec<ChainSpec>,
    /// IK iterations each chain took in the last solve call.
    iterations: Vec<u32>,
    /// The pose each chain holds once it has reached its target, as offsets from its root
    /// in its root frame's coordinates; indexed as `indices`. Meaningful where `holding`.
    hold: Vec<Vec2>,
    /// Whether each chain holds its pose (see [`IkChains`]'s "Holding still").
    holding: Vec<bool>,
    scratch: Scratch,
    /// The points that sleep ([`Stage::set_sleeping`]): a chain whose root does is left alone.
    asleep: SleepMask,
    /// What the edits since the world last asked touched ([`Stage::take_edit`]).
    edits: EditLog,
}

/// Room for the longest chain, reused by every solve call.
#[derive(Debug, Clone, Default)]
struct Scratch {
    pose: Vec<Vec2>,
    before: Vec<Vec2>,
    forward: Vec<Vec2>,
    lengths: LengthScratch,
}

/// The name the foundation gave the stage: the same type, whose chains default to CCD.
pub type CcdChains = IkChains;

impl Default for IkChains {
    fn default() -> Self {
        Self::new()
    }
}

impl IkChains {
    /// No chains.
    pub fn new() -> Self {
        IkChains {
            indices: Vec::new(),
            start: vec![0],
            joints: Vec::new(),
            rest: Vec::new(),
            specs: Vec::new(),
            iterations: Vec::new(),
            hold: Vec::new(),
            holding: Vec::new(),
            scratch: Scratch::default(),
            asleep: SleepMask::default(),
            edits: EditLog::default(),
        }
    }

    /// The number of chains.
    pub fn len(&self) -> usize {
        self.specs.len()
    }

    /// Whether there are no chains.
    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// Adds a CCD chain over `chain` (point indices from root to tip) reaching for `target`
    /// (m) with the defaults of [`ChainSpec::new`], and returns its index.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        chain: impl IntoIterator<Item = usize>,
        target: Vec2,
    ) -> Result<usize, IkError> {
        self.add_chain(points, chain, &ChainSpec::new(target))
    }

    /// Adds a chain over `chain` (point indices from root to tip) with the settings `spec`,
    /// and returns its index. Every joint starts as `spec.joint`.
    ///
    /// Rejected, with nothing added: fewer than 2 points, a point named twice, an index out
    /// of range, any field of `spec` out of range ([`ChainSpec::validate`]), a root frame
    /// point out of range or in the chain.
    pub fn add_chain<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        chain: impl IntoIterator<Item = usize>,
        spec: &ChainSpec,
    ) -> Result<usize, IkError> {
        spec.validate()?;
        let (n, first) = (points.len(), self.indices.len());
        let result = (|| {
            for (pos, index) in chain.into_iter().enumerate() {
                if index >= n {
                    return Err(IkError::PointOutOfRange { index, len: n });
                }
                let i = index as u32;
                if let Some(prev) = self.indices[first..].iter().position(|&j| j == i) {
                    return Err(IkError::RepeatedPoint {
                        index,
                        first: prev,
                        second: pos,
                    });
                }
                self.indices.push(i);
            }
            let count = self.indices.len() - first;
            if count < 2 {
                return Err(IkError::ChainTooShort(count));
            }
            check_frame(&self.indices[first..], spec.root_frame, n)
        })();
        if let Err(e) = result {
            self.indices.truncate(first);
            return Err(e);
        }
        let count = self.indices.len() - first;
        let s = points.slices();
        let at = |k: usize| s.position(self.indices[first + k] as usize);
        self.rest
            .extend((0..count - 1).map(|k| ((at(k + 1) - at(0)) - (at(k) - at(0))).norm()));
        self.start.push(self.indices.len() as u32);
        self.joints
            .extend(std::iter::repeat_n(spec.joint, count - 1));
        self.specs.push(*spec);
        self.iterations.push(0);
        self.hold.resize(self.indices.len(), Vec2::zeros());
        self.holding.push(false);
        self.note(self.specs.len() - 1, true);
        if count > self.scratch.pose.len() {
            let s = &mut self.scratch;
            s.pose.resize(count, Vec2::zeros());
            s.before.resize(count, Vec2::zeros());
            s.forward.resize(count, Vec2::zeros());
            s.lengths.resize(count);
        }
        Ok(self.len() - 1)
    }

    /// Removes every chain from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len < self.len() {
            for k in len..self.len() {
                self.note(k, true);
            }
            let end = self.start[len] as usize;
            self.indices.truncate(end);
            self.joints.truncate(end - len);
            self.rest.truncate(end - len);
            self.start.truncate(len + 1);
            self.specs.truncate(len);
            self.iterations.truncate(len);
            self.hold.truncate(end);
            self.holding.truncate(len);
        }
    }

    fn check_chain(&self, k: usize) -> Result<(), IkError> {
        if k < self.len() {
            Ok(())
        } else {
            Err(IkError::ChainOutOfRange {
                index: k,
                len: self.len(),
            })
        }
    }

    fn chain_slice(&self, k: usize) -> &[u32] {
        &self.indices[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// Records for the world that chain `k` changed: its couplings too when `couples`. An
    /// edit also lets go of the pose the chain held.
    fn note(&mut self, k: usize, couples: bool) {
        self.holding[k] = false;
        let mut edits = std::mem::take(&mut self.edits);
        if couples {
            edits.couple(self.ties(k));
        } else {
            edits.touch(self.ties(k));
        }
        self.edits = edits;
    }

    /// The points chain `k` ties together: its own, and the point its root frame turns
    /// with.
    fn ties(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let frame = match self.specs[k].root_frame {
            RootFrame::Point(p) => Some(p),
            RootFrame::Fixed(_) => None,
        };
        self.chain_slice(k).iter().map(|&i| i as usize).chain(frame)
    }

    fn joint_range(&self, k: usize) -> std::ops::Range<usize> {
        self.start[k] as usize - k..self.start[k + 1] as usize - k - 1
    }

    /// The point indices of chain `k`, root first.
    pub fn chain(&self, k: usize) -> Option<impl ExactSizeIterator<Item = usize> + '_> {
        (k < self.len()).then(|| self.chain_slice(k).iter().map(|&i| i as usize))
    }

    /// The settings of chain `k`.
    pub fn spec(&self, k: usize) -> Option<&ChainSpec> {
        self.specs.get(k)
    }

    /// The target of chain `k`, in m.
    pub fn target(&self, k: usize) -> Option<Vec2> {
        self.specs.get(k).map(|s| s.target)
    }

    /// Moves the target of chain `k` (m, finite).
    pub fn set_target(&mut self, k: usize, target: Vec2) -> Result<(), IkError> {
        check_target(target)?;
        self.check_chain(k)?;
        self.specs[k].target = target;
        self.note(k, false);
        Ok(())
    }

    /// Switches chain `k` to `solver`.
    pub fn set_solver(&mut self, k: usize, solver: Solver) -> Result<(), IkError> {
        self.check_chain(k)?;
        self.specs[k].solver = solver;
        self.note(k, false);
        Ok(())
    }

    /// Sets the blend of chain `k` (in [0, 1]; see [`ChainSpec::blend`]).
    pub fn set_blend(&mut self, k: usize, blend: f32) -> Result<(), IkError> {
        check_blend(blend)?;
        self.check_chain(k)?;
        self.specs[k].blend = blend;
        self.note(k, false);
        Ok(())
    }

    /// Replaces every setting of chain `k` but its joints (`spec.joint` is ignored: set
    /// joints with [`set_joint`](Self::set_joint) or [`set_joints`](Self::set_joints)).
    /// Rejected as [`add_chain`](Self::add_chain) rejects a spec.
    pub fn set_spec<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        k: usize,
        spec: &ChainSpec,
    ) -> Result<(), IkError> {
        self.check_chain(k)?;
        ChainSpec {
            joint: Joint::FREE,
            ..*spec
        }
        .validate()?;
        check_frame(self.chain_slice(k), spec.root_frame, points.len())?;
        // The root frame may tie the chain to another point: before and after.
        self.note(k, true);
        self.specs[k] = ChainSpec {
            joint: self.specs[k].joint,
            ..*spec
        };
        self.note(k, true);
        Ok(())
    }

    /// The number of joints of chain `k`: one per segment, its points minus one.
    pub fn joint_count(&self, k: usize) -> Option<usize> {
        (k < self.len()).then(|| self.joint_range(k).len())
    }

    /// Joint `j` of chain `k` (joint `j` turns segment `j`, from point `j` to `j + 1`).
    pub fn joint(&self, k: usize, j: usize) -> Option<Joint> {
        self.joint_count(k)
            .filter(|&n| j < n)
            .map(|_| self.joints[self.joint_range(k).start + j])
    }

    /// Sets joint `j` of chain `k`. Rejected: no such joint, limits not finite, outside
    /// [-pi, pi] or with min > max, a weight outside [0, 1].
    pub fn set_joint(&mut self, k: usize, j: usize, joint: Joint) -> Result<(), IkError> {
        joint.validate()?;
        self.check_chain(k)?;
        let range = self.joint_range(k);
        if j >= range.len() {
            return Err(IkError::JointOutOfRange {
                chain: k,
                index: j,
                len: range.len(),
            });
        }
        self.joints[range.start + j] = joint;
        self.note(k, false);
        Ok(())
    }

    /// Sets every joint of chain `k` to `joint`, rejected as [`set_joint`](Self::set_joint).
    pub fn set_joints(&mut self, k: usize, joint: Joint) -> Result<(), IkError> {
        joint.validate()?;
        self.check_chain(k)?;
        let range = self.joint_range(k);
        self.joints[range].fill(joint);
        self.specs[k].joint = joint;
        self.note(k, false);
        Ok(())
    }

    /// How many IK iterations chain `k` took in the last solve call: 0 when its tip was
    /// already within tolerance (or its blend is 0), its cap when it did not get there.
    pub fn last_iterations(&self, k: usize) -> Option<u32> {
        self.iterations.get(k).copied()
    }

    /// The distance from the tip of chain `k` to its target in `points`, in m.
    pub fn tip_error<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        if k >= self.len() {
            return None;
        }
        let tip = *self.chain_slice(k).last()? as usize;
        let s = points.slices();
        (tip < s.len()).then(|| (s.position(tip) - self.specs[k].target).norm())
    }

    /// The angle of joint `j` of chain `k` in `points` (rad, in (-pi, pi]): the angle from
    /// the parent direction to segment `j` that its limits bound (see [`crate::joint`]).
    pub fn joint_angle<S: PointStorage + ?Sized>(
        &self,
        points: &S,
        k: usize,
        j: usize,
    ) -> Option<f32> {
        self.joint(k, j)?;
        let s = points.slices();
        let chain = self.chain_slice(k);
        if chain.iter().any(|&i| i as usize >= s.len()) {
            return None;
        }
        let at = |i: usize| s.position(chain[i] as usize);
        let segment = |i: usize| (at(i + 1) - at(0)) - (at(i) - at(0));
        let frame = match self.specs[k].root_frame {
            RootFrame::Fixed(angle) => Vec2::new(angle.cos(), angle.sin()),
            RootFrame::Point(p) if p < s.len() => {
                try_normalize(at(0) - s.position(p)).unwrap_or(Vec2::x())
            }
            RootFrame::Point(_) => return None,
        };
        Some(signed_angle(
            parent_direction(segment, j, frame),
            segment(j),
        ))
    }
}

/// `v` in the coordinates of the unit `frame` (along it, and a quarter turn to its left).
fn to_frame(frame: Vec2, v: Vec2) -> Vec2 {
    Vec2::new(frame.dot(&v), frame.perp(&v))
}

/// The inverse of [`to_frame`].
fn from_frame(frame: Vec2, v: Vec2) -> Vec2 {
    Vec2::new(frame.x * v.x - frame.y * v.y, frame.y * v.x + frame.x * v.y)
}

fn check_target(t: Vec2) -> Result<(), IkError> {
    if is_finite(t) {
        Ok(())
    } else {
        Err(IkError::NonFiniteTarget { x: t.x, y: t.y })
    }
}

fn check_blend(blend: f32) -> Result<(), IkError> {
    if (0.0..=1.0).contains(&blend) {
        Ok(())
    } else {
        Err(IkError::InvalidBlend(blend))
    }
}

/// Checks a root frame's point against the chain's points and the point count.
fn check_frame(chain: &[u32], frame: RootFrame, point_count: usize) -> Result<(), IkError> {
    let RootFrame::Point(index) = frame else {
        return Ok(());
    };
    if index >= point_count {
        return Err(IkError::PointOutOfRange {
            index,
            len: point_count,
        });
    }
    match chain.iter().position(|&i| i as usize == index) {
        Some(position) => Err(IkError::FramePointInChain { index, position }),
        None => Ok(()),
    }
}

impl Stage for IkChains {
    /// The targets (set every frame), the poses chains hold and their iterations; the
    /// chains are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.indices);
        out.u32s(&self.start);
        let targets: Vec<Vec2> = self.specs.iter().map(|s| s.target).collect();
        out.vec2s(&targets);
        out.vec2s(&self.hold);
        out.bools(&self.holding);
        out.u32s(&self.iterations);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        input.expect_u32s("IK chains", &self.indices)?;
        input.expect_u32s("IK chains", &self.start)?;
        let (chains, n) = (self.specs.len(), self.indices.len());
        let (mut targets, mut hold) = (vec![Vec2::zeros(); chains], vec![Vec2::zeros(); n]);
        let (mut holding, mut iterations) = (vec![false; chains], vec![0u32; chains]);
        input.vec2s_into("IK targets", &mut targets)?;
        input.vec2s_into("IK poses", &mut hold)?;
        input.bools_into("IK holding", &mut holding)?;
        input.u32s_into("IK iterations", &mut iterations)?;
        if !targets
            .iter()
            .chain(&hold)
            .all(|v| v.x.is_finite() && v.y.is_finite())
        {
            return Err(CoreError::BadState {
                what: "IK chains".into(),
                why: "a target or pose that is not finite".into(),
            });
        }
        for (s, t) in self.specs.iter_mut().zip(targets) {
            s.target = t;
        }
        (self.hold, self.holding, self.iterations) = (hold, holding, iterations);
        Ok(())
    }

    fn name(&self) -> &str {
        "ik"
    }

    fn phase(&self) -> Phase {
        Phase::Drive
    }

    fn has_work(&self) -> bool {
        !self.is_empty()
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        let frames = self.specs.iter().filter_map(|s| match s.root_frame {
            RootFrame::Point(p) => Some(p),
            RootFrame::Fixed(_) => None,
        });
        verlet_core::check_indices(
            "ik chains",
            self.indices.iter().map(|&i| i as usize).chain(frames),
            point_count,
        )
    }

    /// A chain ties its points together, and to the point its root frame turns with.
    fn couple(&self, couplings: &mut Couplings) -> bool {
        for k in 0..self.len() {
            couplings.join_all(self.ties(k));
        }
        true
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    /// A chain whose points sleep is not solved; a new target is an edit, which wakes it.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.asleep.set(sleeping);
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, _: &StepContext) {
        let IkChains {
            indices,
            start,
            joints,
            rest,
            specs,
            iterations,
            hold,
            holding,
            scratch,
            asleep,
            ..
        } = self;
        for (k, spec) in specs.iter().enumerate() {
            iterations[k] = 0;
            let chain = &indices[start[k] as usize..start[k + 1] as usize];
            if spec.blend == 0.0 || asleep.point(chain[0] as usize) {
                continue;
            }
            let n = chain.len();
            let root = chain[0] as usize;
            let before = &mut scratch.before[..n];
            for (b, &q) in before.iter_mut().zip(chain) {
                *b = points.offset(root, q as usize);
            }
            scratch.pose[..n].copy_from_slice(before);
            let frame = match spec.root_frame {
                RootFrame::Fixed(angle) => Vec2::new(angle.cos(), angle.sin()),
                RootFrame::Point(p) => try_normalize(points.offset(p, root)).unwrap_or(Vec2::x()),
            };
            let segments = start[k] as usize - k..start[k + 1] as usize - k - 1;
            let mut pose = Pose {
                points: &mut scratch.pose[..n],
                joints: &joints[segments.clone()],
                lengths: &rest[segments],
                frame,
                target: (spec.target - points.start(root)) - points.displacement(root),
            };

            // A chain that reached its target holds the pose it reached it in, carried
            // along by its root and frame, for as long as that pose still reaches.
            let held = &mut hold[start[k] as usize..start[k + 1] as usize];
            if holding[k] {
                for (p, &h) in pose.points.iter_mut().zip(held.iter()) {
                    *p = from_frame(frame, h);
                }
                if pose.tip_error() > spec.tolerance {
                    holding[k] = false;
                    pose.points.copy_from_slice(&scratch.before[..n]);
                }
            }
            if !holding[k] {
                let mut error = pose.tip_error();
                let mut done = 0;
                while error > spec.tolerance && done < spec.max_iterations {
                    match spec.solver {
                        Solver::Ccd => ccd::iterate(&mut pose),
                        Solver::Fabrik => fabrik::iterate(&mut pose, &mut scratch.forward[..n]),
                    }
                    done += 1;
                    let mut now = pose.tip_error();
                    if now >= error && now > spec.tolerance && pose.on_saddle(spec.tolerance) {
                        pose.kick();
                        now = pose.tip_error();
                    }
                    error = now;
                }
                iterations[k] = done;
                pose.restore_lengths(&mut scratch.lengths);
            }
            let limited = pose.limited();
            if spec.blend < 1.0 {
                pose.blend_from(&scratch.before[..n], spec.blend);
            }
            if limited {
                pose.restore_limits();
            }
            if !holding[k] && pose.tip_error() <= spec.tolerance {
                for (h, &p) in held.iter_mut().zip(pose.points.iter()) {
                    *h = to_frame(frame, p);
                }
                holding[k] = true;
            }

            for ((&q, &new), &old) in chain
                .iter()
                .zip(&scratch.pose[..n])
                .zip(&scratch.before[..n])
                .skip(1)
            {
                let q = q as usize;
                if points.inv_mass(q) > 0.0 {
                    points.translate(q, new - old);
                }
            }
        }
    }

    /// The largest distance from a tip to its target, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len())
            .map(|k| {
                let tip = *self.chain_slice(k).last().unwrap_or(&0) as usize;
                (points.position(tip) - self.specs[k].target).norm()
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }
}
