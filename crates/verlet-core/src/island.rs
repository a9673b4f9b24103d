//! Islands: which points move together, so that a body at rest can sleep while another
//! one moves.
//!
//! Each stage reports the points it ties together into [`Couplings`]
//! ([`Stage::couple`](crate::Stage::couple)): a distance constraint joins its two ends, an
//! area constraint its polygon, an IK chain its joints. The points that end up joined form
//! an *island*, and a world lets each island fall asleep on its own once all its points
//! have been still for long enough. It then tells every stage which points sleep
//! ([`Stage::set_sleeping`](crate::Stage::set_sleeping)), and the stages leave them alone
//! until they wake.
//!
//! Pinned points join islands like any other point: two ropes hung from one pin are one
//! island, so that moving the pin wakes both. That is conservative, never wrong: at worst a
//! body stays awake a little longer than it had to.
//!
//! ```
//! use verlet_core::island::Couplings;
//!
//! let mut c = Couplings::new(5);
//! c.join(0, 1);
//! c.join_all([2, 3, 4]);
//! assert!(c.joined(0, 1) && c.joined(2, 4) && !c.joined(1, 2));
//! ```

/// Which points the stages tie together: a union-find over point indices, joined by
/// [`join`](Self::join). Indices at or beyond the point count are ignored (a world only
/// asks stages that passed [`validate`](crate::Stage::validate)).
#[derive(Debug, Clone, Default)]
pub struct Couplings {
    /// The parent of each point in its tree; a root is its own parent.
    parent: Vec<u32>,
    /// For a root: how many points its tree holds.
    size: Vec<u32>,
}

impl Couplings {
    /// `points` points, none joined yet.
    pub fn new(points: usize) -> Self {
        let mut c = Couplings::default();
        c.reset(points);
        c
    }

    /// Starts again with `points` points, none joined, keeping the storage.
    pub fn reset(&mut self, points: usize) {
        self.parent.clear();
        self.parent.extend(0..points as u32);
        self.size.clear();
        self.size.resize(points, 1);
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// Puts points `a` and `b` on one island.
    pub fn join(&mut self, a: usize, b: usize) {
        if a >= self.len() || b >= self.len() {
            return;
        }
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        // The smaller tree goes under the larger, so that no path grows longer than
        // log2(points).
        let (big, small) = if self.size[ra] >= self.size[rb] {
            (ra, rb)
        } else {
            (rb, ra)
        };
        self.parent[small] = big as u32;
        self.size[big] += self.size[small];
    }

    /// Puts all of `points` on one island.
    pub fn join_all(&mut self, points: impl IntoIterator<Item = usize>) {
        let mut points = points.into_iter();
        if let Some(first) = points.next() {
            for p in points {
                self.join(first, p);
            }
        }
    }

    /// Puts every point on one island.
    pub fn join_everything(&mut self) {
        self.join_all(0..self.len());
    }

    /// Whether points `a` and `b` are on one island (false for an index out of range).
    pub fn joined(&mut self, a: usize, b: usize) -> bool {
        a < self.len() && b < self.len() && self.find(a) == self.find(b)
    }

    /// The representative point of `i`'s island, the same for every point of it until the
    /// next [`join`](Self::join); `None` for an index out of range.
    pub fn root(&mut self, i: usize) -> Option<usize> {
        (i < self.len()).then(|| self.find(i))
    }

    /// [`root`](Self::root) of a point in range.
    fn find(&mut self, i: usize) -> usize {
        let mut i = i;
        while self.parent[i] as usize != i {
            // Path halving: every other point on the way up now skips its parent.
            let up = self.parent[self.parent[i] as usize];
            self.parent[i] = up;
            i = up as usize;
        }
        i
    }
}

/// Which points sleep, as a world hands it to its stages
/// ([`Stage::set_sleeping`](crate::Stage::set_sleeping)).
#[derive(Debug, Clone, Copy)]
pub struct Sleeping<'a> {
    asleep: &'a [bool],
    any: bool,
}

impl<'a> Sleeping<'a> {
    /// Point `i` sleeps when `asleep[i]` is true.
    pub fn new(asleep: &'a [bool]) -> Self {
        Sleeping {
            asleep,
            any: asleep.iter().any(|&s| s),
        }
    }

    /// No point sleeps.
    pub fn none() -> Self {
        Sleeping {
            asleep: &[],
            any: false,
        }
    }

    /// Whether point `i` sleeps (false for an index out of range).
    #[inline]
    pub fn point(&self, i: usize) -> bool {
        self.asleep.get(i).copied().unwrap_or(false)
    }

    /// Whether any point sleeps.
    pub fn any(&self) -> bool {
        self.any
    }

    /// One flag per point: true where it sleeps. Empty when none does.
    pub fn flags(&self) -> &'a [bool] {
        if self.any { self.asleep } else { &[] }
    }
}

/// A stage's own copy of which points sleep, for stages that go through the points one
/// by one (a contact stage): the flags, and the awake points as runs of indices.
#[derive(Debug, Clone, Default)]
pub struct SleepMask {
    asleep: Vec<bool>,
    /// The awake points below `asleep.len()`, as runs `start..end` in order.
    awake: Vec<(u32, u32)>,
}

impl SleepMask {
    /// Takes `sleeping` over, reusing the storage.
    pub fn set(&mut self, sleeping: &Sleeping<'_>) {
        let flags = sleeping.flags();
        self.fill(flags.len(), |f| f.copy_from_slice(flags));
    }

    /// Covers `points` points, all awake until `mark` sets the flags of those that sleep,
    /// and finds the runs of awake ones; reuses the storage.
    pub fn fill(&mut self, points: usize, mark: impl FnOnce(&mut [bool])) {
        self.asleep.clear();
        self.asleep.resize(points, false);
        mark(&mut self.asleep);
        if !self.asleep.contains(&true) {
            self.asleep.clear();
        }
        self.awake.clear();
        let mut start = None;
        for (i, &asleep) in self.asleep.iter().enumerate() {
            match (asleep, start) {
                (false, None) => start = Some(i as u32),
                (true, Some(s)) => {
                    self.awake.push((s, i as u32));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            self.awake.push((s, self.asleep.len() as u32));
        }
    }

    /// The flags, one per point covered: empty while none sleeps.
    pub fn flags(&self) -> &[bool] {
        &self.asleep
    }

    /// The awake points the mask covers, as runs `start..end` of indices in order: empty
    /// while none sleeps.
    pub fn awake_runs(&self) -> &[(u32, u32)] {
        &self.awake
    }

    /// Whether point `i` sleeps (false for a point the mask does not cover).
    #[inline]
    pub fn point(&self, i: usize) -> bool {
        self.asleep.get(i).copied().unwrap_or(false)
    }

    /// Whether any point sleeps.
    pub fn any(&self) -> bool {
        !self.asleep.is_empty()
    }

    /// The awake points among `0..points`, as ranges in order: all of them while none
    /// sleeps. Points beyond the mask, added since, are awake.
    pub fn awake(&self, points: usize) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let covered = self.asleep.len().min(points);
        let runs = self
            .awake
            .iter()
            .map(move |&(a, b)| a as usize..(b as usize).min(covered))
            .filter(|r| !r.is_empty());
        runs.chain(std::iter::once(covered..points).filter(|r| !r.is_empty()))
    }
}

/// What an edit of a stage changed, as the stage reports it to a world whose bodies sleep
/// apart ([`Stage::take_edit`](crate::Stage::take_edit)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Edit {
    /// Parameters of constraints among the reported points changed: those points' bodies
    /// wake, and no other.
    Points,
    /// Constraints among the reported points were added or removed: the world finds its
    /// bodies again, and the reported points' bodies wake.
    Couplings,
    /// Anything else, or the stage cannot say: every body wakes.
    Everything,
}

/// A stage's record of what its edits touched, until the world asks
/// ([`Stage::take_edit`](crate::Stage::take_edit)). It holds up to [`EditLog::CAPACITY`]
/// points inline, so recording allocates nothing; an edit that touches more is recorded as
/// [`Edit::Everything`], as is any edit of a stage used without a world to ask.
#[derive(Debug, Clone)]
pub struct EditLog {
    points: [u32; EditLog::CAPACITY],
    len: usize,
    couplings: bool,
    everything: bool,
}

impl Default for EditLog {
    fn default() -> Self {
        EditLog {
            points: [0; EditLog::CAPACITY],
            len: 0,
            couplings: false,
            everything: false,
        }
    }
}

impl EditLog {
    /// The most points the log records before it says everything changed.
    pub const CAPACITY: usize = 64;

    /// Records an edit of parameters among `points`.
    pub fn touch(&mut self, points: impl IntoIterator<Item = usize>) {
        for p in points {
            if self.everything {
                return;
            }
            if self.len == Self::CAPACITY {
                self.everything();
                return;
            }
            self.points[self.len] = p as u32;
            self.len += 1;
        }
    }

    /// Records constraints added or removed among `points`.
    pub fn couple(&mut self, points: impl IntoIterator<Item = usize>) {
        self.couplings = true;
        self.touch(points);
    }

    /// Records an edit that concerns every point.
    pub fn everything(&mut self) {
        self.everything = true;
        self.len = 0;
    }

    /// Hands the recorded points to `wake` and says what changed, then starts afresh. With
    /// nothing recorded: [`Edit::Points`], and no point.
    pub fn take(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        let edit = if self.everything {
            Edit::Everything
        } else if self.couplings {
            Edit::Couplings
        } else {
            Edit::Points
        };
        for &p in &self.points[..self.len] {
            wake(p as usize);
        }
        *self = EditLog {
            points: self.points,
            ..Default::default()
        };
        edit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joins_are_transitive_and_stay_apart_otherwise() {
        let mut c = Couplings::new(8);
        c.join(0, 1);
        c.join(2, 3);
        c.join(1, 3);
        c.join(5, 6);
        c.join(9, 0); // out of range: ignored
        assert!(c.joined(0, 2) && c.joined(3, 0));
        assert!(c.joined(5, 6) && !c.joined(4, 5) && !c.joined(0, 7));
        assert!(!c.joined(0, 9));
        let r = c.root(0);
        assert!(r.is_some() && (0..4).all(|i| c.root(i) == r));
        assert_eq!(c.root(8), None);
        c.join_everything();
        assert!((0..8).all(|i| c.joined(i, 7)));
    }

    #[test]
    fn a_long_chain_keeps_short_paths() {
        let n = 1 << 16;
        let mut c = Couplings::new(n);
        for i in 1..n {
            c.join(i - 1, i);
        }
        // Union by size keeps every tree at most log2(n) deep, before any halving.
        let depth = |c: &Couplings, mut i: usize| {
            let mut d = 0;
            while c.parent[i] as usize != i {
                i = c.parent[i] as usize;
                d += 1;
            }
            d
        };
        assert!((0..n).all(|i| depth(&c, i) <= 16));
    }

    #[test]
    fn the_edit_log_says_what_changed_and_overflows_to_everything() {
        let mut log = EditLog::default();
        let mut woken = Vec::new();
        assert_eq!(log.take(&mut |i| woken.push(i)), Edit::Points);
        assert!(woken.is_empty());
        log.touch([3, 4]);
        assert_eq!(log.take(&mut |i| woken.push(i)), Edit::Points);
        log.couple([7]);
        log.touch([9]);
        assert_eq!(log.take(&mut |i| woken.push(i)), Edit::Couplings);
        assert_eq!(woken, [3, 4, 7, 9]);
        log.touch(0..EditLog::CAPACITY + 1);
        woken.clear();
        assert_eq!(log.take(&mut |i| woken.push(i)), Edit::Everything);
        assert!(woken.is_empty());
        assert_eq!(
            log.take(&mut |i| woken.push(i)),
            Edit::Points,
            "taken, it starts afresh"
        );
    }

    #[test]
    fn the_mask_reports_what_it_was_given() {
        let flags = [false, true, false];
        let s = Sleeping::new(&flags);
        assert!(s.any() && s.point(1) && !s.point(0) && !s.point(7));
        assert_eq!(s.flags().len(), 3);
        let awake = [false; 3];
        assert!(!Sleeping::new(&awake).any() && Sleeping::new(&awake).flags().is_empty());
        assert!(!Sleeping::none().point(0));
        let runs = |m: &SleepMask, n| m.awake(n).map(|r| (r.start, r.end)).collect::<Vec<_>>();
        let mut mask = SleepMask::default();
        assert_eq!(runs(&mask, 4), [(0, 4)]);
        mask.set(&s);
        assert!(mask.any() && mask.point(1) && !mask.point(2) && !mask.point(9));
        // Point 1 sleeps; 0 and 2 are awake, and so are 3 and 4, added since.
        assert_eq!(runs(&mask, 5), [(0, 1), (2, 3), (3, 5)]);
        let tail = [false, true, true];
        mask.set(&Sleeping::new(&tail));
        assert_eq!(runs(&mask, 3), [(0, 1)]);
        assert_eq!(runs(&mask, 2), [(0, 1)]);
        mask.set(&Sleeping::none());
        assert!(!mask.any() && !mask.point(1));
        assert_eq!(runs(&mask, 2), [(0, 2)]);
    }
}
