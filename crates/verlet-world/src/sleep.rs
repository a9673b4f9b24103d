//! The world's islands, and which of them sleep (see [`verlet_core::island`]).

use verlet_core::island::{Couplings, SleepMask, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointSlicesMut};

use crate::world::Sleep;

/// A run of consecutive point indices, `start..end`.
pub(crate) type Run = (u32, u32);

/// The points split into islands, each with its stillness clock.
///
/// Builders lay each body's points out together, so an island is stored as the few runs
/// of consecutive indices it covers: the stillness check and the integrator go through
/// plain slices.
#[derive(Debug, Default)]
pub(crate) struct Islands {
    /// The island of each point.
    of: Vec<u32>,
    /// Island `k` covers `runs[run_start[k]..run_start[k + 1]]`.
    run_start: Vec<u32>,
    runs: Vec<Run>,
    /// Points per island.
    size: Vec<u32>,
    /// How long (s) each island has been still, and whether its clock is running: whether
    /// `anchor_x`, `anchor_y` hold where its points were when the clock started.
    still_for: Vec<f32>,
    anchored: Vec<bool>,
    /// Per point: where it was when its island's clock started (m).
    anchor_x: Vec<f32>,
    anchor_y: Vec<f32>,
    asleep: Vec<bool>,
    /// Per point, whether its island sleeps, and the runs of awake points (what the
    /// integrator goes through); brought up to date by [`Islands::settle`].
    mask: SleepMask,
    /// How many islands, and points, sleep.
    sleeping: usize,
    sleeping_points: usize,
    /// An island fell asleep or woke since the last [`Islands::settle`].
    pending: bool,
    /// The stages' couplings changed, or points were added: build again before stepping.
    stale: bool,
    /// Scratch for building.
    couplings: Couplings,
    label: Vec<u32>,
}

impl Islands {
    /// Marks the islands for building again before the next step.
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// Whether they must be built again.
    pub fn is_stale(&self) -> bool {
        self.stale
    }

    /// Brings the per-point flags and the awake runs up to date with the islands; returns
    /// whether they changed, and so whether the stages have to hear of it.
    pub fn settle(&mut self) -> bool {
        if !self.pending {
            return false;
        }
        self.pending = false;
        let (asleep, run_start, runs) = (&self.asleep, &self.run_start, &self.runs);
        self.mask.fill(self.of.len(), |flags| {
            for k in (0..asleep.len()).filter(|&k| asleep[k]) {
                for &(a, b) in &runs[run_start[k] as usize..run_start[k + 1] as usize] {
                    flags[a as usize..b as usize].fill(true);
                }
            }
        });
        true
    }

    /// Fills the mask of sleeping points from the islands now, whether or not they changed
    /// since the last [`Islands::settle`], which still reports a change it has not.
    pub fn refill(&mut self) {
        let pending = self.pending;
        self.pending = true;
        self.settle();
        self.pending = pending;
    }

    /// The number of islands.
    pub fn count(&self) -> usize {
        self.size.len()
    }

    /// Whether every island sleeps (and there is at least one).
    pub fn all_asleep(&self) -> bool {
        !self.size.is_empty() && self.sleeping == self.size.len()
    }

    /// How many points sleep.
    pub fn sleeping_points(&self) -> usize {
        self.sleeping_points
    }

    /// Whether point `i` sleeps; a point the islands were not yet built with is awake.
    pub fn is_point_asleep(&self, i: usize) -> bool {
        self.of.get(i).is_some_and(|&k| self.asleep[k as usize])
    }

    /// Which points sleep, for the stages (as of the last [`Islands::settle`]).
    pub fn sleeping(&self) -> Sleeping<'_> {
        Sleeping::new(self.mask.flags())
    }

    /// The awake points, as runs.
    pub fn awake(&self) -> &[Run] {
        self.mask.awake_runs()
    }

    /// Builds the islands of `points` points from the couplings `couple` reports.
    ///
    /// An island with exactly the points of an island before keeps its clock and its
    /// sleep; every other island starts awake. Building allocates its tables anew: it runs
    /// only after points were added, stages added or edited, or bodies met (a contact stage
    /// asked, [`verlet_core::Stage::recouple`]): never in a steady step.
    pub fn build(&mut self, points: usize, couple: impl FnOnce(&mut Couplings)) {
        self.stale = false;
        self.couplings.reset(points);
        couple(&mut self.couplings);

        // Number the islands in the order of their first points, so the same scene always
        // gets the same numbers.
        let old_of = std::mem::take(&mut self.of);
        self.label.clear();
        self.label.resize(points, u32::MAX);
        let mut of = Vec::with_capacity(points);
        let mut islands = 0u32;
        for i in 0..points {
            let r = self
                .couplings
                .root(i)
                .expect("every point is in the couplings");
            if self.label[r] == u32::MAX {
                self.label[r] = islands;
                islands += 1;
            }
            of.push(self.label[r]);
        }
        let islands = islands as usize;

        // An island inherits the state of the old island of its first point when every one
        // of its points was on that island, and the island had no others.
        let mut heir = vec![u32::MAX; islands];
        let mut whole = vec![true; islands];
        let mut size = vec![0u32; islands];
        for (i, &k) in of.iter().enumerate() {
            let k = k as usize;
            size[k] += 1;
            let old = old_of.get(i).copied().unwrap_or(u32::MAX);
            if size[k] == 1 {
                heir[k] = old;
            } else if heir[k] != old {
                whole[k] = false;
            }
        }
        let mut still_for = vec![0.0f32; islands];
        let mut anchored = vec![false; islands];
        let mut asleep = vec![false; islands];
        for k in 0..islands {
            let o = heir[k] as usize;
            if whole[k] && o < self.size.len() && self.size[o] == size[k] {
                still_for[k] = self.still_for[o];
                anchored[k] = self.anchored[o];
                asleep[k] = self.asleep[o];
            }
        }
        // The points keep their anchors; the new ones are on new islands, not anchored.
        self.anchor_x.resize(points, 0.0);
        self.anchor_y.resize(points, 0.0);

        let (run_start, runs) = runs_of(&of, islands);
        self.install(of, run_start, runs, size, (still_for, anchored), asleep);
    }

    /// Takes the islands' tables and recounts what sleeps.
    fn install(
        &mut self,
        of: Vec<u32>,
        run_start: Vec<u32>,
        runs: Vec<Run>,
        size: Vec<u32>,
        (still_for, anchored): (Vec<f32>, Vec<bool>),
        asleep: Vec<bool>,
    ) {
        self.of = of;
        self.run_start = run_start;
        self.runs = runs;
        self.size = size;
        self.still_for = still_for;
        self.anchored = anchored;
        self.asleep = asleep;
        self.recount();
    }

    /// Recounts the sleeping islands and points from the islands' flags.
    fn recount(&mut self) {
        self.sleeping = 0;
        self.sleeping_points = 0;
        for k in 0..self.size.len() {
            if self.asleep[k] {
                self.sleeping += 1;
                self.sleeping_points += self.size[k] as usize;
            }
        }
        self.pending = true;
    }

    /// Marks island `k` asleep or awake.
    fn set_asleep(&mut self, k: usize, asleep: bool) {
        if self.asleep[k] == asleep {
            return;
        }
        self.asleep[k] = asleep;
        let size = self.size[k] as usize;
        if asleep {
            self.sleeping += 1;
            self.sleeping_points += size;
        } else {
            self.sleeping -= 1;
            self.sleeping_points -= size;
        }
        self.pending = true;
    }

    /// Writes the islands (each point's) and their clocks, anchors and sleep, for a
    /// snapshot.
    pub fn save_state(&self, out: &mut StateWriter) {
        out.bool(self.stale);
        out.bool(self.pending);
        out.u32s(&self.of);
        out.f32s(&self.still_for);
        out.bools(&self.anchored);
        out.f32s(&self.anchor_x[..self.of.len()]);
        out.f32s(&self.anchor_y[..self.of.len()]);
        out.bools(&self.asleep);
    }

    /// Reads back what [`Islands::save_state`] wrote for a world of `points` points: the
    /// islands of the first points (those added since the islands were last built are on
    /// none yet), numbered from 0 in the order of their first points, with a clock >= 0
    /// each. The runs and sizes are counted from them. Nothing is changed unless all fits.
    pub fn load_state(
        &mut self,
        input: &mut StateReader<'_>,
        points: usize,
    ) -> Result<(), CoreError> {
        let (stale, pending) = (input.bool("islands")?, input.bool("islands")?);
        let mut of = Vec::new();
        input.u32s_upto("island of each point", points, &mut of)?;
        // Numbered in the order of their first points: each new island is the next number.
        let mut islands = 0usize;
        let numbered = of.iter().all(|&k| {
            let k = k as usize;
            islands += usize::from(k == islands);
            k < islands
        });
        let mut still_for = vec![0.0; islands];
        let mut anchored = vec![false; islands];
        let (mut anchor_x, mut anchor_y) = (vec![0.0; of.len()], vec![0.0; of.len()]);
        let mut asleep = vec![false; islands];
        input.f32s_into("island clocks", &mut still_for)?;
        input.bools_into("island anchors", &mut anchored)?;
        input.f32s_into("island anchors", &mut anchor_x)?;
        input.f32s_into("island anchors", &mut anchor_y)?;
        input.bools_into("island sleep", &mut asleep)?;
        let finite = |v: &[f32]| v.iter().all(|a| a.is_finite());
        if !numbered
            || still_for.iter().any(|t| !(t.is_finite() && *t >= 0.0))
            || !finite(&anchor_x)
            || !finite(&anchor_y)
        {
            return Err(CoreError::BadState {
                what: "islands".into(),
                why: "not islands of the world's points".into(),
            });
        }
        let (run_start, runs) = runs_of(&of, islands);
        let mut size = vec![0u32; islands];
        for &k in &of {
            size[k as usize] += 1;
        }
        self.stale = stale;
        anchor_x.resize(points, 0.0);
        anchor_y.resize(points, 0.0);
        (self.anchor_x, self.anchor_y) = (anchor_x, anchor_y);
        self.install(of, run_start, runs, size, (still_for, anchored), asleep);
        self.pending = pending;
        Ok(())
    }

    /// Wakes every island.
    pub fn wake_all(&mut self) {
        self.still_for.fill(0.0);
        self.anchored.fill(false);
        if self.sleeping > 0 {
            self.asleep.fill(false);
            self.recount();
        }
    }

    /// Wakes the island of point `i` and starts its clock again. A point the islands were
    /// not built with is on no island yet: nothing to do.
    pub fn wake_point(&mut self, i: usize) {
        let Some(&k) = self.of.get(i) else {
            return;
        };
        let k = k as usize;
        self.still_for[k] = 0.0;
        self.anchored[k] = false;
        self.set_asleep(k, false);
    }

    /// After a step of `dt`: advances the clock of every awake island whose points are
    /// all still ([`Sleep`]: slower than `sleep.speed`, or within `sleep.jitter` of where
    /// they were when the clock started), starts the clock of the others again from where
    /// their points are now, and puts to sleep, at rest, each island whose clock reached
    /// `sleep.time`.
    pub fn count_stillness(&mut self, s: PointSlicesMut<'_>, sleep: Sleep, dt: f32) {
        let slow = sleep.speed * sleep.speed;
        let near = sleep.jitter * sleep.jitter;
        let jitter = sleep.jitter > 0.0;
        for k in 0..self.size.len() {
            if self.asleep[k] {
                continue;
            }
            let runs = &self.runs[self.run_start[k] as usize..self.run_start[k + 1] as usize];
            // A count rather than a search, so that the loops vectorise; a speed or a
            // distance that is not a number is not still.
            let count = |r: std::ops::Range<usize>| -> usize {
                let (vx, vy) = (&s.vx[r.clone()], &s.vy[r.clone()]);
                if !(jitter && self.anchored[k]) {
                    return (vx.iter().zip(vy))
                        .map(|(&x, &y)| usize::from(x * x + y * y <= slow))
                        .sum();
                }
                let (x, y) = (&s.x[r.clone()], &s.y[r.clone()]);
                let (ax, ay) = (&self.anchor_x[r.clone()], &self.anchor_y[r]);
                (vx.iter()
                    .zip(vy)
                    .zip(x.iter().zip(y))
                    .zip(ax.iter().zip(ay)))
                .map(|(((&vx, &vy), (&x, &y)), (&ax, &ay))| {
                    let (dx, dy) = (x - ax, y - ay);
                    usize::from((vx * vx + vy * vy <= slow) | (dx * dx + dy * dy <= near))
                })
                .sum()
            };
            let still: usize = runs
                .iter()
                .map(|&(a, b)| count(a as usize..b as usize))
                .sum();
            if still < self.size[k] as usize {
                // Moving: the clock starts again, from where the points are now.
                self.still_for[k] = 0.0;
                self.anchored[k] = false;
            } else {
                self.still_for[k] += dt;
            }
            if jitter && !self.anchored[k] {
                for &(a, b) in runs {
                    let r = a as usize..b as usize;
                    self.anchor_x[r.clone()].copy_from_slice(&s.x[r.clone()]);
                    self.anchor_y[r.clone()].copy_from_slice(&s.y[r]);
                }
                self.anchored[k] = true;
            }
            if self.still_for[k] >= sleep.time {
                for &(a, b) in runs {
                    s.vx[a as usize..b as usize].fill(0.0);
                    s.vy[a as usize..b as usize].fill(0.0);
                }
                self.anchored[k] = false;
                self.set_asleep(k, true);
            }
        }
    }
}

/// The runs of consecutive points of each of `islands` islands, given the island of each
/// point: island `k` covers `runs[run_start[k]..run_start[k + 1]]`. Counted first, then
/// filled in.
fn runs_of(of: &[u32], islands: usize) -> (Vec<u32>, Vec<Run>) {
    let points = of.len();
    let mut run_start = vec![0u32; islands + 1];
    for i in 0..points {
        if i == 0 || of[i] != of[i - 1] {
            run_start[of[i] as usize + 1] += 1;
        }
    }
    for k in 0..islands {
        run_start[k + 1] += run_start[k];
    }
    let mut runs = vec![(0u32, 0u32); run_start[islands] as usize];
    let mut next: Vec<u32> = run_start[..islands].to_vec();
    for i in 0..points {
        let k = of[i] as usize;
        if i == 0 || of[i] != of[i - 1] {
            runs[next[k] as usize] = (i as u32, i as u32 + 1);
            next[k] += 1;
        } else {
            runs[next[k] as usize - 1].1 += 1;
        }
    }

    (run_start, runs)
}
