//! Tethers (long-range attachments, Kim, Chentanez & Müller 2012): each point of a hanging
//! body may get no farther from a pinned point than the length of the shortest path of
//! links between them at rest.
//!
//! A Gauss-Seidel or block solver passes a pin's pull down a tall mesh one link per sweep,
//! so a curtain stretches most far from its pins, where the load has had least time to
//! arrive. A tether reaches straight from the pin to the point: it is slack while the mesh
//! is no longer than at rest along the path, and once the point drifts past that length
//! it is pulled straight back, in one projection, whatever lies between. Tethers are
//! unilateral (they never push), rigid, and cost one projection per point; they stop the
//! stretch a solver has not yet removed from accumulating, and the distance constraints
//! still shape the mesh within that bound.
//!
//! [`Tethers::add_from_links`] builds them for every point a set of links connects to a
//! pin: a multi-source Dijkstra search from every pinned point over the links' rest
//! lengths finds, for each point, its nearest pin by path and that path's length. Add the
//! tether stage to a world after the links it was built from: it then runs after them in
//! each iteration.
//!
//! ```
//! use verlet_constraints::{DistanceConstraints, Link, Projection, Tethers};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! // A rope of three 1 m links hung from a pin.
//! let mut points = Points::new();
//! let pin = points.add(Point::new(vec2(0.0, 0.0)).pinned())?;
//! let rope = points.add_all(&[
//!     Point::new(vec2(0.0, -1.0)), Point::new(vec2(0.0, -2.0)), Point::new(vec2(0.0, -3.0)),
//! ])?;
//! let mut links = DistanceConstraints::new(Projection::Xpbd);
//! links.add_all(&points, [(pin, 1, Link::rigid()), (1, 2, Link::rigid()), (2, 3, Link::rigid())])?;
//!
//! let mut tethers = Tethers::new();
//! let added = tethers.add_from_links(&points, &links)?;
//! assert_eq!(added.len(), 3);
//! // The rope's end may get no farther than 3 m from the pin.
//! assert_eq!(tethers.tether(added.end - 1), Some((rope.end - 1, pin, 3.0)));
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::ops::Range;

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext};

use crate::DistanceConstraints;
use crate::distance::{MIN_LENGTH, check_point, check_rest};
use crate::error::ConstraintError;
use crate::group::load_finite;

/// A set of tethers, solved as one stage: each holds a point within a maximum distance of
/// an anchor (usually a pinned point).
///
/// A tether is projected only when it is taut. Its point and anchor move by their inverse
/// mass weights, so a tether to a pinned anchor moves the point alone, and one whose
/// anchor was unpinned still conserves momentum.
#[derive(Debug, Clone, Default)]
pub struct Tethers {
    point: Vec<u32>,
    anchor: Vec<u32>,
    max: Vec<f32>,
    /// While some points sleep: the tethers whose point does not, in order
    /// ([`Stage::set_sleeping`]). `None` while every point is awake.
    awake: Option<Vec<u32>>,
    /// What the edits since the world last asked touched ([`Stage::take_edit`]).
    edits: EditLog,
}

impl Tethers {
    /// An empty set.
    pub fn new() -> Self {
        Tethers::default()
    }

    /// The number of tethers.
    pub fn len(&self) -> usize {
        self.point.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.point.is_empty()
    }

    /// Holds `point` within `max_length` (m, finite, >= 0) of `anchor` and returns the
    /// tether's index.
    ///
    /// Rejected: an index out of range, `point == anchor`, a negative or non-finite length.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        point: usize,
        anchor: usize,
        max_length: f32,
    ) -> Result<usize, ConstraintError> {
        let n = points.len();
        let (p, a) = (check_point(point, n)?, check_point(anchor, n)?);
        if p == a {
            return Err(ConstraintError::SamePoint(point));
        }
        let max = check_rest(max_length)?;
        self.push(p, a, max);
        Ok(self.len() - 1)
    }

    fn push(&mut self, point: u32, anchor: u32, max: f32) {
        self.point.push(point);
        self.anchor.push(anchor);
        self.max.push(max);
        self.edits.couple([point as usize, anchor as usize]);
        let k = self.point.len() as u32 - 1;
        if let Some(awake) = &mut self.awake {
            // Solved until the world says its point sleeps.
            awake.push(k);
        }
    }

    /// Tethers every point that the links of `links` connect to a pinned point (inverse
    /// mass 0 in `points`) to its nearest pinned point along the links, with that path's
    /// rest length as the maximum. Returns the indices of the tethers added, in the order
    /// of their points; none for a set without pins. See [`add_from_paths`](Self::add_from_paths).
    pub fn add_from_links<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        links: &DistanceConstraints,
    ) -> Result<Range<usize>, ConstraintError> {
        let edges = (0..links.len()).filter_map(|k| {
            let (a, b) = links.points(k)?;
            Some((a, b, links.rest_length(k)?))
        });
        self.add_from_paths(points, edges)
    }

    /// [`add_from_links`](Self::add_from_links) over any graph: `edges` are (point, point,
    /// length in m) triples, such as a user's own constraints. A point's path length is
    /// the least sum of edge lengths from any pinned point; ties go to the pin with the
    /// lower index, so the result depends on nothing but the graph.
    ///
    /// Rejected, adding nothing: an index out of range, an edge from a point to itself, a
    /// negative or non-finite length.
    pub fn add_from_paths<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        edges: impl IntoIterator<Item = (usize, usize, f32)>,
    ) -> Result<Range<usize>, ConstraintError> {
        let n = points.len();
        let mut list = Vec::new();
        for (a, b, length) in edges {
            let (a, b) = (check_point(a, n)?, check_point(b, n)?);
            if a == b {
                return Err(ConstraintError::SamePoint(a as usize));
            }
            list.push((a, b, check_rest(length)?));
        }
        // Adjacency, compressed: the edges at point i are next[start[i]..start[i + 1]].
        let mut start = vec![0u32; n + 1];
        for &(a, b, _) in &list {
            start[a as usize + 1] += 1;
            start[b as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut next = vec![(0u32, 0f64); 2 * list.len()];
        for &(a, b, length) in &list {
            for (from, to) in [(a, b), (b, a)] {
                next[fill[from as usize] as usize] = (to, f64::from(length));
                fill[from as usize] += 1;
            }
        }
        // Dijkstra from every pin at once, in f64 so that a long path sums exactly enough.
        // A non-negative f64's bits order as the number does, which makes the heap's key
        // a plain integer: (distance, pin, point) settles ties by pin, then point.
        let inv_mass = points.slices().inv_mass;
        let mut dist = vec![f64::INFINITY; n];
        let mut nearest = vec![u32::MAX; n];
        let mut heap = BinaryHeap::new();
        for i in 0..n {
            if inv_mass[i] == 0.0 && start[i] < start[i + 1] {
                dist[i] = 0.0;
                nearest[i] = i as u32;
                heap.push(Reverse((0u64, i as u32, i as u32)));
            }
        }
        let mut done = vec![false; n];
        while let Some(Reverse((bits, pin, i))) = heap.pop() {
            let i = i as usize;
            if done[i] {
                continue;
            }
            done[i] = true;
            let d = f64::from_bits(bits);
            for &(j, length) in &next[start[i] as usize..start[i + 1] as usize] {
                let j = j as usize;
                let through = d + length;
                let better = through < dist[j] || (through == dist[j] && pin < nearest[j]);
                if !done[j] && better {
                    dist[j] = through;
                    nearest[j] = pin;
                    heap.push(Reverse((through.to_bits(), pin, j as u32)));
                }
            }
        }
        let first = self.len();
        for i in 0..n {
            if nearest[i] != u32::MAX && inv_mass[i] > 0.0 {
                self.push(i as u32, nearest[i], dist[i] as f32);
            }
        }
        Ok(first..self.len())
    }

    /// Removes every tether from index `len` on.
    pub fn truncate(&mut self, len: usize) {
        if len < self.len() {
            self.awake = None;
            self.edits.everything();
            for v in [&mut self.point, &mut self.anchor] {
                v.truncate(len);
            }
            self.max.truncate(len);
        }
    }

    /// Tether `k` as (point, anchor, maximum length in m).
    pub fn tether(&self, k: usize) -> Option<(usize, usize, f32)> {
        Some((
            *self.point.get(k)? as usize,
            self.anchor[k] as usize,
            self.max[k],
        ))
    }

    /// Sets the maximum length of tether `k` (m, finite, >= 0).
    pub fn set_max_length(&mut self, k: usize, max_length: f32) -> Result<(), ConstraintError> {
        if k >= self.len() {
            return Err(ConstraintError::ConstraintOutOfRange {
                index: k,
                len: self.len(),
            });
        }
        self.max[k] = check_rest(max_length)?;
        self.edits
            .touch([self.point[k] as usize, self.anchor[k] as usize]);
        Ok(())
    }

    /// Scales every maximum length by `factor` (finite, >= 0): 1.05 lets each point go 5 %
    /// past its rest path before its tether pulls.
    pub fn scale_max_lengths(&mut self, factor: f32) -> Result<(), ConstraintError> {
        check_rest(factor)?;
        // Checked first, so that a factor overflowing some length changes nothing.
        if let Some(&bad) = self.max.iter().find(|&&m| !(m * factor).is_finite()) {
            return Err(ConstraintError::InvalidRestLength(bad * factor));
        }
        self.max.iter_mut().for_each(|m| *m *= factor);
        self.edits.everything();
        Ok(())
    }

    /// How many tethers are solved: the awake ones.
    #[inline]
    fn awake_count(&self) -> usize {
        self.awake.as_ref().map_or(self.len(), Vec::len)
    }

    /// The `j`th of the tethers solved.
    #[inline]
    fn awake_tether(&self, j: usize) -> usize {
        self.awake.as_ref().map_or(j, |a| a[j] as usize)
    }

    /// How far tether `k` is past its maximum length (0 while slack), in m.
    #[inline]
    fn excess(&self, k: usize, length: f32) -> f32 {
        (length - self.max[k]).max(0.0)
    }
}

impl Stage for Tethers {
    /// The longest each tether lets its point go (set at run time); the tethers are
    /// checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        out.u32s(&self.point);
        out.u32s(&self.anchor);
        out.f32s(&self.max);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        input.expect_u32s("tethers", &self.point)?;
        input.expect_u32s("tethers", &self.anchor)?;
        let mut max = vec![0.0; self.max.len()];
        load_finite(input, "tether lengths", &mut max, true)?;
        self.max = max;
        Ok(())
    }

    fn name(&self) -> &str {
        "tethers"
    }

    fn has_work(&self) -> bool {
        self.awake_count() > 0
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        let ends = self.point.iter().chain(&self.anchor);
        verlet_core::check_indices("tethers", ends.map(|&i| i as usize), point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        for (&p, &a) in self.point.iter().zip(&self.anchor) {
            couplings.join(p as usize, a as usize);
        }
        true
    }

    /// A tether whose point sleeps is skipped: its anchor is on the same island, so it
    /// sleeps too.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.awake = sleeping.any().then(|| {
            let awake = (0..self.len()).filter(|&k| !sleeping.point(self.point[k] as usize));
            awake.map(|k| k as u32).collect()
        });
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, _: &StepContext) {
        for j in 0..self.awake_count() {
            let k = self.awake_tether(j);
            let (p, a) = (self.point[k] as usize, self.anchor[k] as usize);
            let d = points.offset(a, p);
            let length = d.norm();
            let excess = self.excess(k, length);
            let (wp, wa) = (points.inv_mass(p), points.inv_mass(a));
            let w = wp + wa;
            // Slack, or nothing can move, or no direction to pull along.
            if excess <= 0.0 || w <= 0.0 || length < MIN_LENGTH {
                continue;
            }
            let pull = d * (excess / (length * w));
            points.translate(p, -pull * wp);
            points.translate(a, pull * wa);
        }
    }

    /// The largest distance a tether is past its maximum, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let worst = (0..self.awake_count())
            .map(|j| self.awake_tether(j))
            .map(|k| {
                let (p, a) = (self.point[k] as usize, self.anchor[k] as usize);
                self.excess(k, points.offset(a, p).norm())
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }

    /// The largest distance a tether is past its maximum on the committed state, in m.
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let worst = (0..self.len())
            .map(|k| {
                let (p, a) = (self.point[k] as usize, self.anchor[k] as usize);
                self.excess(k, (points.position(p) - points.position(a)).norm())
            })
            .fold(0.0f32, f32::max);
        Some(worst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Link, Projection};
    use verlet_core::math::vec2;
    use verlet_core::{Point, Points};

    /// A 3 x 3 grid 1 m apart, its top-left and top-right points pinned, every structural
    /// link.
    fn grid() -> (Points, DistanceConstraints) {
        let mut points = Points::new();
        for k in 0..9 {
            let p = Point::new(vec2((k % 3) as f32, -((k / 3) as f32)));
            points
                .add(if k == 0 || k == 2 { p.pinned() } else { p })
                .unwrap();
        }
        let mut links = DistanceConstraints::new(Projection::Xpbd);
        for k in 0..9 {
            if k % 3 < 2 {
                links.add(&points, k, k + 1, Link::rigid()).unwrap();
            }
            if k < 6 {
                links.add(&points, k, k + 3, Link::rigid()).unwrap();
            }
        }
        (points, links)
    }

    #[test]
    fn each_point_is_tethered_to_its_nearest_pin_by_path() {
        let (points, links) = grid();
        let mut t = Tethers::new();
        assert_eq!(t.add_from_links(&points, &links).unwrap(), 0..7);
        let found: Vec<_> = (0..7).map(|k| t.tether(k).unwrap()).collect();
        assert_eq!(
            found,
            [
                (1, 0, 1.0), // the middle of the top row: 1 m from both pins, the lower wins
                (3, 0, 1.0),
                (4, 0, 2.0),
                (5, 2, 1.0),
                (6, 0, 2.0),
                (7, 0, 3.0),
                (8, 2, 2.0),
            ]
        );
    }

    #[test]
    fn a_set_without_pins_or_with_bad_edges_adds_nothing() {
        let mut points = Points::new();
        points
            .add_all(&[Point::new(vec2(0.0, 0.0)), Point::new(vec2(1.0, 0.0))])
            .unwrap();
        let mut t = Tethers::new();
        assert_eq!(t.add_from_paths(&points, [(0, 1, 1.0)]).unwrap(), 0..0);
        for (edge, err) in [
            (
                (0, 2, 1.0),
                ConstraintError::PointOutOfRange { index: 2, len: 2 },
            ),
            ((1, 1, 1.0), ConstraintError::SamePoint(1)),
            ((0, 1, -1.0), ConstraintError::InvalidRestLength(-1.0)),
        ] {
            assert_eq!(t.add_from_paths(&points, [edge]), Err(err));
        }
        assert!(t.is_empty());
        assert_eq!(
            t.add(&points, 0, 1, f32::NAN).unwrap_err().to_string(),
            ConstraintError::InvalidRestLength(f32::NAN).to_string()
        );
        assert!(t.is_empty());
    }

    #[test]
    fn a_taut_tether_pulls_its_point_back_and_a_slack_one_does_nothing() {
        let mut points = Points::new();
        points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)).pinned(),
                Point::new(vec2(0.0, -1.5)),
                Point::new(vec2(1.0, 0.0)).pinned(),
                Point::new(vec2(1.0, -0.5)),
            ])
            .unwrap();
        let mut t = Tethers::new();
        t.add(&points, 1, 0, 1.0).unwrap();
        t.add(&points, 3, 2, 1.0).unwrap();
        let ctx = StepContext::new(0.01, 1, 1, vec2(0.0, 0.0));
        let mut view = PointsMut::from_slices(points.slices_mut());
        t.solve(&mut view, &ctx);
        assert!((view.position(1) - vec2(0.0, -1.0)).norm() < 1e-6);
        assert_eq!(view.position(3), vec2(1.0, -0.5));
        assert_eq!(t.residual(&view), Some(0.0));
    }

    #[test]
    fn scaling_that_would_overflow_changes_nothing() {
        let (points, links) = grid();
        let mut t = Tethers::new();
        t.add_from_links(&points, &links).unwrap();
        assert!(t.scale_max_lengths(f32::MAX).is_err());
        assert_eq!(t.tether(5), Some((7, 0, 3.0)));
        t.scale_max_lengths(1.5).unwrap();
        assert_eq!(t.tether(5), Some((7, 0, 4.5)));
        assert!(t.set_max_length(7, 1.0).is_err());
    }
}
