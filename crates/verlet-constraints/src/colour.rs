//! Graph-coloured Gauss-Seidel for large distance-constraint sets: vectorised, and parallel.
//!
//! Insertion-order Gauss-Seidel is a chain of dependent projections: each waits for the
//! one before it, whatever the memory layout, and it cannot be split across threads. Two
//! constraints that share no point can be projected in any order, or at once, with the same
//! result. So the set is coloured — greedily, in insertion order, each constraint taking the
//! lowest colour none of its points' constraints has — and solved colour by colour: within
//! a colour no two constraints touch the same point.
//!
//! Within a colour the constraints are sorted by their points, and the solver looks for
//! *runs*: stretches where both endpoints advance by one from constraint to constraint
//! (`a, b`, `a + 1, b + 1`, ...). A run reads and writes plain contiguous slices. Where the
//! CPU has AVX2 and FMA (detected at run time) a run goes through the intrinsics of
//! `simd`: blocks of 8 links, then one of 4, then the last few one by one; elsewhere the
//! compiler vectorises the portable loop (4 wide with the SSE2 every x86-64 has). Builders
//! that lay their points out for it — the cloth of `verlet_world::scene` stores each row's
//! even columns, then its odd ones — get runs that cover nearly every constraint.
//! Constraints outside runs are gathered one by one. Every path does the same operations in
//! the same order, so the result is bit-identical whichever runs where, and whatever the
//! number of threads.
//!
//! The sweep uses fused multiply-adds (`f32::mul_add`) for the squared length and for
//! moving the points: one rounding instead of two, and fewer instructions. A fused
//! multiply-add is correctly rounded by definition, so it gives the same bits wherever it
//! runs: as one instruction where the CPU has FMA (x86-64 with AVX2, every aarch64), in
//! software elsewhere (slower, the same result).
//!
//! A set too large for the last-level cache is swept in the order of a frontier moving
//! through the points (`frontier`), so that each colour finds its points still cached from
//! the colour before; the result is the colour-by-colour one, bit for bit.
//!
//! A projection needs its link's start offset `start(b) - start(a)`; the offset now is
//! that plus `d(b) - d(a)`. The substep's first sweep forms each start offset from the
//! points' start positions as it projects the link, and stores it; the later sweeps read
//! the stored offsets, two loads instead of four. A set the frontier sweeps forms them in
//! every sweep and stores none: its later sweeps find the start positions still cached,
//! and storing would send 16 bytes a link through memory every substep. So does a set too
//! large for the cache with at most two sweeps a substep, where one sweep's loads saved
//! do not pay for the stores (`ColourLayout::store_offsets`, `Offsets`). The multipliers
//! go back to zero a chunk of slots at a time, in the substep's first sweep, just before
//! the chunk is projected (`owed_chunk`).
//!
//! Large colours are shared by a team of threads (rayon) that claim chunks of a colour and
//! meet at a barrier before the next (`team_sweep`). Each thread writes only points of
//! its own constraints, which the colouring keeps disjoint: that is the whole safety
//! argument for the shared-pointer writes below. Small colours stay on one thread, where
//! sharing would cost more than it saves.
//!
//! A point in more than 64 constraints exhausts the colours; the constraints that find no
//! colour go to a last batch solved sequentially, in insertion order.

use std::ops::Range;

use verlet_core::column::Column;
use verlet_core::{PointsMut, StepContext};

use crate::Projection;
use crate::distance::MIN_LENGTH;
use crate::kernel::{PBD, SHAKE, XPBD, project};

// The layout and kernels are the crate's own business; the module is public for its docs.

/// Runs shorter than this are gathered instead: the slice set-up is not worth it.
const MIN_RUN: usize = 4;

/// The order of a sweep's projections (each gives the same bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// By frontier for a set beyond the cache, else colour by colour.
    Auto,
    /// Colour by colour (across threads where a colour is large).
    #[cfg_attr(not(test), allow(dead_code))]
    Colours,
    /// Colour by colour, every sweep forming its start offsets, as a large set with few
    /// sweeps a substep does ([`ColourLayout::store_offsets`]).
    #[cfg_attr(not(test), allow(dead_code))]
    Formed,
    /// By frontier, this many points at a time.
    #[cfg_attr(not(test), allow(dead_code))]
    Frontier(u32),
}

/// A set of at least this many constraints is swept by [`frontier`]: about where a
/// cloth's points and links outgrow an 8 MiB last-level cache.
/// Below it the data stays cached anyway, and the frontier's restarts cost more than they
/// save (a 512 x 512 cloth, half this size, swept 12 % slower by it).
const FRONTIER_MIN: usize = 1 << 20;

/// A set of at least this many constraints, with at most two sweeps a substep, forms its
/// start offsets in every sweep instead of storing them in the first: a 512 x 512 cloth
/// (523,264 links, more than the last-level cache holds with its points) and not a
/// 256 x 256 one (130,560 links).
const FORM_MIN: usize = 1 << 18;

/// The most colours, over all its sweeps, one [`frontier`] carries.
const MAX_LAGS: usize = 128;

/// Points the frontier of [`frontier`] advances by at a time: large enough that each
/// colour's streams run long between restarts, small enough that the points and links
/// between the first colour and the last stay in the last-level cache.
const FRONTIER_STEP: u32 = 32768;

/// A colour batch holding at least this many constraints is split across threads, in
/// chunks of [`CHUNK`]: the four colours of a 128 x 128 cloth (8 Ki links each) are shared,
/// and its sweep on two threads takes 1.6-1.8x the one-thread speed in most runs
/// (`cargo bench --bench distance`).
#[cfg(feature = "parallel")]
const PARALLEL_MIN: usize = 4 * 1024;

/// A stretch of consecutive slots of one batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Segment {
    pub start: u32,
    pub len: u32,
    /// Whether `a` and `b` both advance by one along the segment.
    pub run: bool,
    /// A run whose constraints share rest length, compliance and stiffness: the kernel
    /// reads them once instead of streaming three arrays.
    pub uniform: bool,
    /// A run whose compliances are all zero: no compliance to read, and no multipliers to
    /// keep unless forces are wanted, whatever its rest lengths (a mesh measured from its
    /// positions has rest lengths that differ in the last bit).
    pub rigid: bool,
}

/// A per-constraint parameter of the layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Param {
    Rest,
    Compliance,
    Stiffness,
}

/// One colour (or the final sequential batch).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Batch {
    pub segments: Range<u32>,
    pub slots: Range<u32>,
    /// The overflow batch: its constraints share points and must go one after another.
    pub sequential: bool,
}

/// The set in solver order: slot `s` holds constraint `id_of[s]`, oriented `a < b`.
#[derive(Debug, Clone, Default)]
pub(crate) struct ColourLayout {
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    pub rest: Column,
    pub compliance: Column,
    pub stiffness: Column,
    pub lambda: Column,
    /// SHAKE only: unit gradient `a -> b` at the start of the substep.
    pub grad0: Vec<[f32; 2]>,
    /// `start(b) - start(a)` of every slot, this substep, as the substep's first sweep
    /// stored them (see the module docs), x then y.
    pub s0: [Column; 2],
    /// Constraint id -> slot.
    pub slot_of: Vec<u32>,
    pub segments: Vec<Segment>,
    pub batches: Vec<Batch>,
    /// The largest `b - a` of a coloured slot: how far apart two points of one constraint
    /// can be stored, which bounds how far the frontier sweep lets colours lag.
    pub span: u32,
    /// One past the largest point index.
    pub extent: u32,
    /// Whether zeroing this substep's multipliers is owed to the first sweep, which zeroes
    /// them a chunk at a time as it reaches them, instead of in a pass of its own.
    pub owed: bool,
    /// Whether this substep's first sweep stored the start offsets, for the later ones to
    /// read.
    pub stored: bool,
}

impl ColourLayout {
    /// Colours, sorts and segments the constraints `a[k]`-`b[k]` with their parameters.
    pub fn build(
        a: &[u32],
        b: &[u32],
        rest: &[f32],
        compliance: &[f32],
        stiffness: &[f32],
    ) -> Self {
        let n = a.len();
        let points = a
            .iter()
            .chain(b)
            .map(|&i| i as usize + 1)
            .max()
            .unwrap_or(0);
        let mut used = vec![0u64; points];
        const OVERFLOW: u32 = 64;
        let colour: Vec<u32> = (0..n)
            .map(|k| {
                let (i, j) = (a[k] as usize, b[k] as usize);
                let free = !(used[i] | used[j]);
                if free == 0 {
                    return OVERFLOW;
                }
                let c = free.trailing_zeros();
                used[i] |= 1 << c;
                used[j] |= 1 << c;
                c
            })
            .collect();
        let lo = |k: usize| a[k].min(b[k]);
        let hi = |k: usize| a[k].max(b[k]);
        let mut order: Vec<u32> = (0..n as u32).collect();
        // Sort by colour, then by points; the overflow batch keeps insertion order.
        order.sort_by_key(|&k| {
            let k = k as usize;
            let c = colour[k];
            if c == OVERFLOW {
                (c, k as u32, 0, 0)
            } else {
                (c, lo(k), hi(k), k as u32)
            }
        });
        let mut out = ColourLayout {
            a: order.iter().map(|&k| lo(k as usize)).collect(),
            b: order.iter().map(|&k| hi(k as usize)).collect(),
            rest: order.iter().map(|&k| rest[k as usize]).collect(),
            compliance: order.iter().map(|&k| compliance[k as usize]).collect(),
            stiffness: order.iter().map(|&k| stiffness[k as usize]).collect(),
            lambda: Column::zeros(n),
            grad0: vec![[0.0; 2]; n],
            slot_of: vec![0; n],
            segments: Vec::new(),
            batches: Vec::new(),
            span: (0..n)
                .filter(|&k| colour[k] != OVERFLOW)
                .map(|k| hi(k) - lo(k))
                .max()
                .unwrap_or(0),
            extent: points as u32,
            owed: false,
            stored: false,
            s0: [Column::zeros(n), Column::zeros(n)],
        };
        for (s, &k) in order.iter().enumerate() {
            out.slot_of[k as usize] = s as u32;
        }
        let mut s = 0usize;
        while s < n {
            let c = colour[order[s] as usize];
            let end = (s..n)
                .find(|&t| colour[order[t] as usize] != c)
                .unwrap_or(n);
            let first_segment = out.segments.len() as u32;
            if c == OVERFLOW {
                out.push(s, end, false);
            } else {
                out.segment(s, end);
            }
            out.batches.push(Batch {
                segments: first_segment..out.segments.len() as u32,
                slots: s as u32..end as u32,
                sequential: c == OVERFLOW,
            });
            s = end;
        }
        out
    }

    /// The layout [`build`](Self::build) would give the constraints `id` keeps, where
    /// `id[k]` is constraint `k`'s index among the kept ones, `u32::MAX` for one left out;
    /// the kept constraints must be whole islands (no point of a kept one is in a left-out
    /// one). Then colouring them alone gives each the colour it has here, for greedy
    /// colouring looks only at constraints sharing a point, and sorting keeps their order:
    /// the slots are filtered, the runs found again, and nothing coloured or sorted. For a
    /// set whose bodies sleep apart.
    pub fn subset(&self, id: &[u32]) -> Self {
        let mut id_of = vec![0u32; self.a.len()];
        for (k, &s) in self.slot_of.iter().enumerate() {
            id_of[s as usize] = k as u32;
        }
        let kept: Vec<u32> = (0..self.a.len() as u32)
            .filter(|&s| id[id_of[s as usize] as usize] != u32::MAX)
            .collect();
        let m = kept.len();
        let pick = |v: &[f32]| kept.iter().map(|&s| v[s as usize]).collect::<Column>();
        let mut out = ColourLayout {
            a: kept.iter().map(|&s| self.a[s as usize]).collect(),
            b: kept.iter().map(|&s| self.b[s as usize]).collect(),
            rest: pick(&self.rest),
            compliance: pick(&self.compliance),
            stiffness: pick(&self.stiffness),
            lambda: Column::zeros(m),
            grad0: vec![[0.0; 2]; m],
            s0: [Column::zeros(m), Column::zeros(m)],
            slot_of: vec![0; m],
            ..Default::default()
        };
        for (t, &s) in kept.iter().enumerate() {
            out.slot_of[id[id_of[s as usize] as usize] as usize] = t as u32;
        }
        out.extent = out
            .a
            .iter()
            .chain(&out.b)
            .map(|&i| i + 1)
            .max()
            .unwrap_or(0);
        let mut t = 0;
        for batch in &self.batches {
            let start = t;
            while t < m && kept[t] < batch.slots.end {
                t += 1;
            }
            if t == start {
                continue;
            }
            let first_segment = out.segments.len() as u32;
            if batch.sequential {
                out.push(start, t, false);
            } else {
                out.segment(start, t);
                let widest = (start..t).map(|u| out.b[u] - out.a[u]).max();
                out.span = out.span.max(widest.unwrap_or(0));
            }
            out.batches.push(Batch {
                segments: first_segment..out.segments.len() as u32,
                slots: start as u32..t as u32,
                sequential: batch.sequential,
            });
        }
        out
    }

    /// Splits slots `s..end` of one colour into runs and gathered stretches.
    fn segment(&mut self, mut s: usize, end: usize) {
        let mut gathered = s;
        while s < end {
            let mut t = s + 1;
            while t < end && self.a[t] == self.a[t - 1] + 1 && self.b[t] == self.b[t - 1] + 1 {
                t += 1;
            }
            if t - s >= MIN_RUN {
                if gathered < s {
                    self.push(gathered, s, false);
                }
                self.push(s, t, true);
                gathered = t;
            }
            s = t;
        }
        if gathered < end {
            self.push(gathered, end, false);
        }
    }

    fn push(&mut self, s: usize, t: usize, run: bool) {
        let same = |v: &[f32]| v[s..t].iter().all(|x| x.to_bits() == v[s].to_bits());
        let uniform = run && same(&self.rest) && same(&self.compliance) && same(&self.stiffness);
        let rigid = run && self.compliance[s..t].iter().all(|&c| c == 0.0);
        self.segments.push(Segment {
            start: s as u32,
            len: (t - s) as u32,
            run,
            uniform,
            rigid,
        });
    }

    /// Changes one slot's rest length, compliance or stiffness in place, without laying
    /// the set out again. A uniform run the new value breaks falls back to reading its
    /// per-slot values.
    pub fn set_param(&mut self, slot: usize, param: Param, value: f32) {
        let v = match param {
            Param::Rest => &mut self.rest,
            Param::Compliance => &mut self.compliance,
            Param::Stiffness => &mut self.stiffness,
        };
        let old = std::mem::replace(&mut v[slot], value);
        let g = self
            .segments
            .partition_point(|g| (g.start + g.len) as usize <= slot);
        if old.to_bits() != value.to_bits() {
            self.segments[g].uniform = false;
        }
        if param == Param::Compliance && value != 0.0 {
            self.segments[g].rigid = false;
        }
    }

    /// Whether a sweep should go by [`frontier`]: a set too large for the cache,
    /// whose constraints join points stored close together (a cloth row is `span` points).
    fn frontier_worth_it(&self) -> bool {
        let colours = self.batches.iter().filter(|b| !b.sequential).count() as u64;
        self.a.len() >= FRONTIER_MIN && 4 * colours * self.span as u64 <= self.extent as u64
    }

    /// How many slots lie in runs: the share of the set the vector path covers.
    pub fn run_slots(&self) -> usize {
        self.segments
            .iter()
            .filter(|g| g.run)
            .map(|g| g.len as usize)
            .sum()
    }

    /// Once per substep: for SHAKE, the start-of-substep unit gradients; zeroing the
    /// multipliers is owed to the substep's first sweep, which zeroes them a chunk at a
    /// time just before it projects the chunk.
    pub fn begin_substep(&mut self, points: &mut PointsMut<'_>, shake: bool) {
        self.owed = true;
        if shake {
            self.start_gradients(points);
        }
    }

    /// Zeroes the multipliers and stores the start offsets now, if that is owed: the
    /// reference the sweeps that do both as they go are tested against.
    #[cfg(test)]
    fn settle(&mut self, points: &mut PointsMut<'_>, forces: bool) {
        if std::mem::take(&mut self.owed) {
            let slots = (0, self.a.len() as u32);
            // SAFETY: the multipliers are this layout's own, one per slot.
            unsafe { zero_multipliers(&self.segments, self.lambda.as_mut_ptr(), slots, forces) }
            self.stored = true;
            let p = points.parts();
            for t in 0..self.a.len() {
                let (i, j) = (self.a[t] as usize, self.b[t] as usize);
                self.s0[0][t] = p.start_x[j] - p.start_x[i];
                self.s0[1][t] = p.start_y[j] - p.start_y[i];
            }
        }
    }

    fn start_gradients(&mut self, points: &PointsMut<'_>) {
        for s in 0..self.a.len() {
            let g = points.start_offset(self.a[s] as usize, self.b[s] as usize);
            let len = g.norm();
            self.grad0[s] = if len > MIN_LENGTH {
                [g.x / len, g.y / len]
            } else {
                [0.0; 2]
            };
        }
    }

    /// `sweeps` colour-by-colour sweeps, one after another, of a substep with
    /// `ctx.iterations` sweeps in all. A set the frontier sweeps carries them all on one
    /// frontier where it can ([`frontier`]).
    pub fn sweep(
        &mut self,
        points: &mut PointsMut<'_>,
        projection: Projection,
        ctx: &StepContext,
        forces: bool,
        sweeps: u32,
    ) {
        let kernel = Kernel::pick(projection);
        let how = Sweep {
            inv_dt2: ctx.inv_dt2,
            threads: ctx.threads,
            forces,
            iterations: ctx.iterations,
        };
        self.sweep_with(kernel, points, how, Order::Auto, sweeps);
    }

    /// Whether the substep's first sweep should store the start offsets it forms, for the
    /// later sweeps to read: not for a set the frontier sweeps (`frontier`), whose later
    /// sweeps find the start positions cached, nor for a set of [`FORM_MIN`] links or more
    /// with at most two sweeps a substep, where the stores and rereads would cost more
    /// than the loads they save.
    fn store_offsets(&self, frontier: bool, iterations: u32) -> bool {
        !frontier && (self.a.len() < FORM_MIN || iterations > 2)
    }

    fn sweep_with(
        &mut self,
        kernel: Kernel,
        points: &mut PointsMut<'_>,
        how: Sweep,
        order: Order,
        sweeps: u32,
    ) {
        let step = match order {
            Order::Auto if self.frontier_worth_it() => Some(FRONTIER_STEP),
            Order::Frontier(step) => Some(step),
            _ => None,
        };
        let colours = self.batches.iter().filter(|b| !b.sequential).count().max(1);
        let together = match step {
            Some(_) if colours == self.batches.len() => (MAX_LAGS / colours).max(1) as u32,
            _ => 1,
        };
        if sweeps > together {
            let mut left = sweeps;
            while left > 0 {
                let now = left.min(together);
                self.sweep_with(kernel, points, how, order, now);
                left -= now;
            }
            return;
        }
        let Sweep {
            inv_dt2,
            threads,
            forces,
            iterations,
        } = how;
        let owed = std::mem::take(&mut self.owed);
        if owed {
            self.stored = order != Order::Formed && self.store_offsets(step.is_some(), iterations);
        }
        let offsets = match (self.stored, owed) {
            (false, _) => Offsets::Form,
            (true, true) => Offsets::Store,
            (true, false) => Offsets::Read,
        };
        let p = points.parts();
        let raw = Raw {
            w: p.inv_mass.as_ptr(),
            dx: p.disp_x.as_mut_ptr(),
            dy: p.disp_y.as_mut_ptr(),
            lambda: self.lambda.as_mut_ptr(),
            s0: [self.s0[0].as_mut_ptr(), self.s0[1].as_mut_ptr()],
        };
        let params = Params {
            a: &self.a,
            b: &self.b,
            rest: &self.rest,
            compliance: &self.compliance,
            stiffness: &self.stiffness,
            grad0: &self.grad0,
            starts: [p.start_x, p.start_y],
            inv_dt2,
            forces,
            offsets,
        };
        if let Some(step) = step {
            let (batches, segments) = (&self.batches, &self.segments);
            let shape = (self.span, step, threads, owed);
            // SAFETY: every index was validated against the point count.
            unsafe { frontier(kernel, &params, &raw, (batches, segments), shape, sweeps) };
            return;
        }
        #[cfg(feature = "parallel")]
        if self.batches.iter().any(|b| chunks(b, threads) > 1) {
            // SAFETY: every index was validated against the point count.
            unsafe {
                team_sweep(
                    kernel,
                    &params,
                    &raw,
                    (&self.batches, &self.segments),
                    (threads, owed),
                )
            };
            return;
        }
        for batch in &self.batches {
            let segments =
                &self.segments[batch.segments.start as usize..batch.segments.end as usize];
            let (lo, hi) = (batch.slots.start, batch.slots.end);
            if !owed {
                // SAFETY: one thread; every index was validated against the point count.
                unsafe { kernel.segments(&params, &raw, segments, lo, hi) };
                continue;
            }
            for from in (lo..hi).step_by(CHUNK as usize) {
                let to = hi.min(from + CHUNK);
                // SAFETY: as above.
                unsafe { owed_chunk(kernel, &params, &raw, segments, (from, to)) };
            }
        }
    }
}

/// The colour-by-colour sweep in the order of a frontier moving through the points, so that
/// every colour finds the points it touches still in the cache: at each `step` points of
/// frontier, colour `c` projects its slots whose first point lies below the frontier less
/// `c * span`, colour by colour.
///
/// The result is the colour-by-colour sweep's, bit for bit. Two slots that share no point
/// commute exactly, so only the order of slots that share one matters, and it is the same:
/// a slot of colour `c` starting at `a` touches points up to `a + span`; a slot of a lower
/// colour sharing one of them starts below `a + span`, so it is due one lag earlier and runs
/// first; a slot of a higher colour sharing one starts at or above `a - span`, so it is due
/// no earlier than this one, and within one step colours run in order. The overflow batch,
/// whose slots share points, runs last, after every colour, as it always does.
///
/// With `sweeps > 1` one frontier carries that many sweeps in turn: sweep `k`'s colour `c`
/// lags as colour `k * colours + c` would, so the points stay cached from one sweep to the
/// next, and the same argument gives the bits of `sweeps` sweeps one after another. That
/// needs every slot coloured, without an overflow batch, and at most [`MAX_LAGS`] colours
/// over all the sweeps.
///
/// On more than one thread a team shares out each share's chunks ([`frontier_team`]). With
/// `owed`, each share of the first sweep first zeroes its slots' multipliers (the substep's
/// first sweep).
///
/// # Safety
/// As [`Kernel::segments`].
unsafe fn frontier(
    kernel: Kernel,
    p: &Params<'_>,
    raw: &Raw,
    (batches, segments): (&[Batch], &[Segment]),
    (span, step, threads, owed): (u32, u32, u32, bool),
    sweeps: u32,
) {
    // At most 64 colours; the overflow batch is the last one.
    let colours = batches.iter().take_while(|b| !b.sequential).count();
    let lags = colours * sweeps as usize;
    debug_assert!(sweeps == 1 || (colours == batches.len() && lags <= MAX_LAGS));
    // Slots `from..to` of the `c`th colour over all the sweeps.
    let project = |c: usize, from: u32, to: u32| {
        let b = &batches[c % colours];
        let segs = &segments[b.segments.start as usize..b.segments.end as usize];
        // SAFETY: the caller's contract; the schedule hands out each slot once a sweep.
        unsafe {
            if owed && c < colours {
                owed_chunk(kernel, p, raw, segs, (from, to))
            } else {
                kernel.segments(p, raw, segs, from, to)
            }
        }
    };
    let plan = Plan {
        a: p.a,
        batches,
        colours,
        lags,
        span,
        step,
    };
    match threads {
        #[cfg(feature = "parallel")]
        2.. => frontier_team(&plan, &project, threads),
        _ => plan.walk(project),
    }
    for b in &batches[colours..] {
        let segs = &segments[b.segments.start as usize..b.segments.end as usize];
        // SAFETY: the caller's contract.
        unsafe {
            if owed {
                owed_chunk(kernel, p, raw, segs, (b.slots.start, b.slots.end))
            } else {
                kernel.segments(p, raw, segs, b.slots.start, b.slots.end)
            }
        }
    }
}

/// The schedule of a [`frontier`] sweep.
struct Plan<'a> {
    a: &'a [u32],
    batches: &'a [Batch],
    colours: usize,
    /// Colours over all the sweeps the frontier carries.
    lags: usize,
    span: u32,
    step: u32,
}

impl Plan<'_> {
    /// Hands every share of the schedule to `each(c, from, to)`, in order: at each `step`
    /// points of frontier, the `c`th colour over all the sweeps gets its slots `from..to`
    /// whose first point lies below the frontier less `c * span`.
    fn walk(&self, mut each: impl FnMut(usize, u32, u32)) {
        let Plan {
            a,
            batches,
            colours,
            lags,
            span,
            step,
        } = *self;
        let mut done = [0u32; MAX_LAGS];
        for (v, d) in done.iter_mut().enumerate().take(lags) {
            *d = batches[v % colours].slots.start;
        }
        let mut front = 0u64;
        loop {
            front += step as u64;
            let mut finished = true;
            for (c, b) in batches[..colours].iter().cycle().take(lags).enumerate() {
                let limit = front as i64 - c as i64 * span as i64;
                let (from, end) = (done[c], b.slots.end);
                if from < end && limit > 0 {
                    let ahead = &a[from as usize..end as usize];
                    let to = from + ahead.partition_point(|&x| (x as i64) < limit) as u32;
                    if to > from {
                        each(c, from, to);
                        done[c] = to;
                    }
                }
                finished &= done[c] == end;
            }
            if finished {
                break;
            }
        }
    }
}

/// The frontier's schedule on a team of `threads` threads. Every member walks the same
/// schedule; each share is cut into chunks of [`CHUNK`] slots, numbered across the whole
/// schedule, which the members claim in turn. A member that claims a chunk of a share first
/// waits until every chunk of the shares before it is finished, so the shares run in the
/// schedule's order, as on one thread, and only the chunks of one share, of one colour and
/// so of disjoint points, run at once. A member waits only on chunks already claimed, as
/// [`verlet_core::parallel::team`] asks; one that starts late walks past the shares the
/// others have taken.
#[cfg(feature = "parallel")]
fn frontier_team(plan: &Plan<'_>, project: &(impl Fn(usize, u32, u32) + Sync), threads: u32) {
    use std::sync::atomic::{AtomicU32, Ordering};
    let (claimed, finished) = (AtomicU32::new(0), AtomicU32::new(0));
    let member = |_| {
        // The number of the share's first chunk.
        let mut base = 0u32;
        plan.walk(|c, from, to| {
            let n = (to - from).div_ceil(CHUNK);
            loop {
                let k = claimed.load(Ordering::Relaxed);
                if k >= base + n {
                    break;
                }
                if claimed
                    .compare_exchange_weak(k, k + 1, Ordering::Relaxed, Ordering::Relaxed)
                    .is_err()
                {
                    continue;
                }
                // Every chunk before `base` is claimed (this member passed them, or claimed
                // past them): wait for them to finish.
                while finished.load(Ordering::Acquire) < base {
                    std::hint::spin_loop();
                }
                let lo = from + (k - base) * CHUNK;
                project(c, lo, to.min(lo + CHUNK));
                finished.fetch_add(1, Ordering::Release);
            }
            base += n;
        });
    };
    verlet_core::parallel::team(threads, &member);
}

/// Zeroes the multipliers of slots `lo..hi` of `segments` ([`zero_multipliers`]), then
/// projects them: a substep's first sweep, in chunks small enough that the projection
/// finds the zeroed multipliers cached.
///
/// # Safety
/// As [`Kernel::segments`].
unsafe fn owed_chunk(
    kernel: Kernel,
    p: &Params<'_>,
    raw: &Raw,
    segments: &[Segment],
    (lo, hi): (u32, u32),
) {
    // SAFETY: passed on from the caller, who owns slots `lo..hi` and their points.
    unsafe {
        zero_multipliers(segments, raw.lambda, (lo, hi), p.forces);
        kernel.segments(p, raw, segments, lo, hi)
    }
}

/// The segments that overlap slots `lo..hi`, each with the first slot and the number of
/// slots of its overlap (segments are in slot order; a clipped run is still a run).
fn clipped(
    segments: &[Segment],
    lo: u32,
    hi: u32,
) -> impl Iterator<Item = (&Segment, usize, usize)> {
    let first = segments.partition_point(|g| g.start + g.len <= lo);
    segments[first..]
        .iter()
        .take_while(move |g| g.start < hi)
        .map(move |g| {
            let (start, end) = (g.start.max(lo), (g.start + g.len).min(hi));
            (g, start as usize, (end - start) as usize)
        })
}

/// Zeroes the multipliers of the slots `lo..hi` of `segments`, but for rigid runs of a set
/// without force output, whose multipliers no projection reads or writes.
///
/// # Safety
/// `lambda` has a slot for every constraint of `segments`, and nothing else touches slots
/// `lo..hi` meanwhile.
unsafe fn zero_multipliers(
    segments: &[Segment],
    lambda: *mut f32,
    (lo, hi): (u32, u32),
    forces: bool,
) {
    for (seg, t, n) in clipped(segments, lo, hi) {
        if forces || !seg.rigid {
            // SAFETY: slots `t..t + n` are the caller's to write.
            unsafe { std::slice::from_raw_parts_mut(lambda.add(t), n).fill(0.0) }
        }
    }
}

#[cfg(feature = "parallel")]
fn parallel_worth_it(size: usize, threads: u32) -> bool {
    threads > 1 && size >= PARALLEL_MIN
}

/// Slots a member of a [`team_sweep`] claims at a time, and the slots a substep's first
/// sweep zeroes the multipliers of before it projects them ([`owed_chunk`]). Four chunks a
/// colour on a 128 x 128 cloth balance two threads better than two did (1.68-1.78x in three
/// runs of four against 1.25-1.28x in four of five, in the distance bench's summary).
const CHUNK: u32 = 2048;

/// Into how many chunks [`team_sweep`] cuts `batch`: one for a colour too small to share
/// (or the overflow batch, whose slots go in order).
#[cfg(feature = "parallel")]
fn chunks(batch: &Batch, threads: u32) -> u32 {
    let size = batch.slots.end - batch.slots.start;
    if batch.sequential || !parallel_worth_it(size as usize, threads) {
        1
    } else {
        size.div_ceil(CHUNK)
    }
}

/// The colour-by-colour sweep on a team of `threads` threads. The members claim chunks of
/// the current colour, and start on the next colour once every chunk of this one is
/// finished, spinning meanwhile: a member never sleeps between colours, so none has to be
/// woken for each one (in the distance bench, rayon's join per colour, whose idle threads
/// sleep, ran whole two-thread measurements at one-thread speed). Even members claim from the front
/// of a colour and odd ones from the back, so that on two threads each keeps to its own half
/// of the points, and of its cache, from colour to colour. A member that starts late joins
/// in at the current colour; one that never starts costs nothing, the others do its share.
/// Who does which chunk cannot change a bit: the chunks of one colour touch disjoint points.
/// With `owed`, each chunk's multipliers are zeroed just before it is projected.
///
/// # Safety
/// As [`Kernel::segments`].
#[cfg(feature = "parallel")]
unsafe fn team_sweep(
    kernel: Kernel,
    p: &Params<'_>,
    raw: &Raw,
    (batches, segments): (&[Batch], &[Segment]),
    (threads, owed): (u32, bool),
) {
    use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
    // Per batch (at most 64 colours and the overflow batch): chunks claimed from the front
    // (low 32 bits) and from the back (high 32 bits), and chunks finished.
    let claimed: [AtomicU64; 65] = std::array::from_fn(|_| AtomicU64::new(0));
    let finished: [AtomicU32; 65] = std::array::from_fn(|_| AtomicU32::new(0));
    let member = |m: u32| {
        for (c, b) in batches.iter().enumerate() {
            if c > 0 {
                let before = chunks(&batches[c - 1], threads);
                while finished[c - 1].load(Ordering::Acquire) < before {
                    std::hint::spin_loop();
                }
            }
            let (n, (lo, hi)) = (chunks(b, threads), (b.slots.start, b.slots.end));
            let segs = &segments[b.segments.start as usize..b.segments.end as usize];
            let back = m % 2 == 1;
            while let Some(k) = claim(&claimed[c], n, back) {
                let (from, to) = if n == 1 {
                    (lo, hi)
                } else {
                    (lo + k * CHUNK, hi.min(lo + (k + 1) * CHUNK))
                };
                // SAFETY: the caller's contract; a chunk is claimed by one member, and the
                // chunks of one colour touch disjoint points and slots.
                unsafe {
                    if owed {
                        owed_chunk(kernel, p, raw, segs, (from, to))
                    } else {
                        kernel.segments(p, raw, segs, from, to)
                    }
                }
                finished[c].fetch_add(1, Ordering::Release);
            }
        }
    };
    verlet_core::parallel::team(threads, &member);
}

/// Claims the next of `n` chunks from the front or the back of `claimed` (front count in
/// the low 32 bits, back count in the high ones), or `None` once all are claimed.
#[cfg(feature = "parallel")]
fn claim(claimed: &std::sync::atomic::AtomicU64, n: u32, back: bool) -> Option<u32> {
    use std::sync::atomic::Ordering;
    let mut now = claimed.load(Ordering::Relaxed);
    loop {
        let (front, rear) = (now as u32, (now >> 32) as u32);
        if front + rear >= n {
            return None;
        }
        let (next, k) = if back {
            (now + (1 << 32), n - 1 - rear)
        } else {
            (now + 1, front)
        };
        match claimed.compare_exchange_weak(now, next, Ordering::Relaxed, Ordering::Relaxed) {
            Ok(_) => return Some(k),
            Err(actual) => now = actual,
        }
    }
}

/// Shared pointers into the point and multiplier arrays, for threads that write disjoint
/// elements of them.
#[derive(Clone, Copy)]
struct Raw {
    w: *const f32,
    dx: *mut f32,
    dy: *mut f32,
    lambda: *mut f32,
    /// The stored start offsets, x then y: written by a sweep that stores them, read by
    /// one that reads them ([`Offsets`]).
    s0: [*mut f32; 2],
}

// SAFETY: `Raw` is only handed to threads that write disjoint elements (see `sweep`).
unsafe impl Send for Raw {}
unsafe impl Sync for Raw {}

/// The per-slot parameters, shared read-only.
struct Params<'a> {
    a: &'a [u32],
    b: &'a [u32],
    rest: &'a [f32],
    compliance: &'a [f32],
    stiffness: &'a [f32],
    grad0: &'a [[f32; 2]],
    /// The points' rounded start positions, from which each projection forms its link's
    /// start offset.
    starts: [&'a [f32]; 2],
    inv_dt2: f32,
    /// Whether the set reports forces, so every multiplier must be kept.
    forces: bool,
    /// Where the start offsets come from.
    offsets: Offsets,
}

/// What a sweep needs to know of its substep.
#[derive(Clone, Copy)]
struct Sweep {
    inv_dt2: f32,
    threads: u32,
    forces: bool,
    /// Sweeps in the substep.
    iterations: u32,
}

/// Where a sweep gets each link's start offset `start(b) - start(a)` (see the module docs).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Offsets {
    /// Formed from the start positions.
    Form,
    /// Formed from the start positions and stored: the substep's first sweep.
    Store,
    /// Read as the first sweep stored them.
    Read,
}

/// The projection, resolved once per sweep, with the instruction set picked at run time.
#[derive(Clone, Copy)]
struct Kernel {
    mode: u8,
    #[cfg(target_arch = "x86_64")]
    /// Whether the CPU has AVX2 and FMA, for the 8-wide fused path.
    avx2: bool,
}

impl Kernel {
    fn pick(projection: Projection) -> Self {
        let mode = match projection {
            Projection::Pbd => PBD,
            Projection::Xpbd => XPBD,
            Projection::Shake => SHAKE,
        };
        Kernel {
            mode,
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma"),
        }
    }

    /// Projects every constraint of `segments` whose slot lies in `lo..hi`.
    ///
    /// # Safety
    /// Every slot's `a` and `b` index the point arrays behind `raw`, every slot indexes the
    /// multipliers, and no other thread touches the same points or slots meanwhile.
    unsafe fn segments(&self, p: &Params<'_>, raw: &Raw, segments: &[Segment], lo: u32, hi: u32) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 and FMA are present; the caller's contract is passed on.
            unsafe {
                match self.mode {
                    PBD => avx2::<PBD>(p, raw, segments, lo, hi),
                    XPBD => avx2::<XPBD>(p, raw, segments, lo, hi),
                    _ => avx2::<SHAKE>(p, raw, segments, lo, hi),
                }
            }
            return;
        }
        // SAFETY: the caller's contract is passed on.
        unsafe {
            match self.mode {
                PBD => portable::<PBD, false>(p, raw, segments, lo, hi),
                XPBD => portable::<XPBD, false>(p, raw, segments, lo, hi),
                _ => portable::<SHAKE, false>(p, raw, segments, lo, hi),
            }
        }
    }
}

/// # Safety
/// As [`Kernel::segments`], on a CPU with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2<const MODE: u8>(p: &Params<'_>, raw: &Raw, segments: &[Segment], lo: u32, hi: u32) {
    // SAFETY: passed on from the caller.
    unsafe { portable::<MODE, true>(p, raw, segments, lo, hi) }
}

/// The sweep over `segments`; with `SIMD` (from [`avx2`] only) runs go through the
/// intrinsics of [`simd`].
///
/// # Safety
/// As [`Kernel::segments`], and with `SIMD` on a CPU with AVX2 and FMA.
#[inline(always)]
unsafe fn portable<const MODE: u8, const SIMD: bool>(
    p: &Params<'_>,
    raw: &Raw,
    segments: &[Segment],
    lo: u32,
    hi: u32,
) {
    for (seg, s, n) in clipped(segments, lo, hi) {
        // SAFETY: passed on from the caller; a clipped run is still a run.
        unsafe {
            match (seg.run, seg.uniform, seg.rigid, p.forces) {
                (false, ..) => gather::<MODE>(p, raw, s, n),
                (true, false, false, _) => run::<MODE, false, true, false, SIMD>(p, raw, s, n),
                (true, false, true, true) => run::<MODE, false, true, true, SIMD>(p, raw, s, n),
                // Rigid links nobody reads forces from: no multipliers to keep.
                (true, false, true, false) => run::<MODE, false, false, true, SIMD>(p, raw, s, n),
                (true, true, false, _) => run::<MODE, true, true, false, SIMD>(p, raw, s, n),
                (true, true, true, true) => run::<MODE, true, true, true, SIMD>(p, raw, s, n),
                (true, true, true, false) => run::<MODE, true, false, true, SIMD>(p, raw, s, n),
            }
        }
    }
}

/// # Safety
/// As [`Kernel::segments`], and slots `s..s + n` form a run (with `UNIFORM`, one whose
/// constraints share their parameters); with `SIMD`, on a CPU with AVX2 and FMA.
#[inline(always)]
unsafe fn run<
    const MODE: u8,
    const UNIFORM: bool,
    const KEEP: bool,
    const RIGID: bool,
    const SIMD: bool,
>(
    p: &Params<'_>,
    raw: &Raw,
    s: usize,
    n: usize,
) {
    // SAFETY: passed on from the caller.
    unsafe {
        match p.offsets {
            Offsets::Form => run_with::<MODE, UNIFORM, KEEP, RIGID, SIMD, FORM>(p, raw, s, n),
            Offsets::Store => run_with::<MODE, UNIFORM, KEEP, RIGID, SIMD, STORE>(p, raw, s, n),
            Offsets::Read => run_with::<MODE, UNIFORM, KEEP, RIGID, SIMD, READ>(p, raw, s, n),
        }
    }
}

/// [`Offsets`] as the constants the run kernels are instantiated for.
const FORM: u8 = 0;
const STORE: u8 = 1;
const READ: u8 = 2;

/// [`run`] for one way of getting the start offsets (`OFFSETS`, one of [`FORM`], [`STORE`]
/// and [`READ`]).
///
/// # Safety
/// As [`run`].
#[inline(always)]
unsafe fn run_with<
    const MODE: u8,
    const UNIFORM: bool,
    const KEEP: bool,
    const RIGID: bool,
    const SIMD: bool,
    const OFFSETS: u8,
>(
    p: &Params<'_>,
    raw: &Raw,
    s: usize,
    n: usize,
) {
    let (a0, b0) = (p.a[s] as usize, p.b[s] as usize);
    #[cfg(target_arch = "x86_64")]
    if SIMD && MODE != SHAKE && n >= 4 {
        let lanes = simd::Lanes {
            // SAFETY: the run's slots `s..s + n` and points `a0..a0 + n`, `b0..b0 + n` are
            // inside the arrays.
            starts: [
                [p.starts[0][a0..].as_ptr(), p.starts[0][b0..].as_ptr()],
                [p.starts[1][a0..].as_ptr(), p.starts[1][b0..].as_ptr()],
            ],
            s0: unsafe { [raw.s0[0].add(s), raw.s0[1].add(s)] },
            w: unsafe { [raw.w.add(a0), raw.w.add(b0)] },
            dx: unsafe { [raw.dx.add(a0), raw.dx.add(b0)] },
            dy: unsafe { [raw.dy.add(a0), raw.dy.add(b0)] },
            rest: p.rest[s..s + n].as_ptr(),
            compliance: p.compliance[s..s + n].as_ptr(),
            stiffness: p.stiffness[s..s + n].as_ptr(),
            lambda: unsafe { raw.lambda.add(s) },
            first: [p.rest[s], p.compliance[s], p.stiffness[s]],
            inv_dt2: p.inv_dt2,
        };
        let mut j = 0;
        // SAFETY: AVX2 and FMA are present (`SIMD`), every block lies inside the run, and
        // the run's points and slots are this thread's (the caller's contract).
        unsafe {
            while j + 8 <= n {
                simd::w8::project::<MODE, UNIFORM, KEEP, RIGID, OFFSETS>(&lanes, j);
                j += 8;
            }
            if j + 4 <= n {
                simd::w4::project::<MODE, UNIFORM, KEEP, RIGID, OFFSETS>(&lanes, j);
                j += 4;
            }
            while j < n {
                simd::w1::project::<MODE, UNIFORM, KEEP, RIGID, OFFSETS>(&lanes, j);
                j += 1;
            }
        }
        return;
    }
    fn per<const UNIFORM: bool>(v: &[f32], s: usize, n: usize) -> &[f32] {
        if UNIFORM { &v[..0] } else { &v[s..s + n] }
    }
    let per = |v| per::<UNIFORM>(v, s, n);
    let params = RunIn {
        rest: per(p.rest),
        compliance: per(p.compliance),
        stiffness: per(p.stiffness),
        grad0: if MODE == SHAKE {
            &p.grad0[s..s + n]
        } else {
            &p.grad0[..0]
        },
        first: [p.rest[s], p.compliance[s], p.stiffness[s]],
        inv_dt2: p.inv_dt2,
    };
    // SAFETY: a run's `a` and `b` ranges are disjoint point ranges (one colour never
    // repeats a point), inside the arrays, and owned by this thread for the sweep.
    unsafe {
        use std::slice::{from_raw_parts as r, from_raw_parts_mut as m};
        let lambda = if KEEP {
            m(raw.lambda.add(s), n)
        } else {
            &mut [][..]
        };
        run_slices::<MODE, UNIFORM, KEEP, RIGID, OFFSETS>(
            &params,
            [
                [&p.starts[0][a0..a0 + n], &p.starts[0][b0..b0 + n]],
                [&p.starts[1][a0..a0 + n], &p.starts[1][b0..b0 + n]],
            ],
            [m(raw.s0[0].add(s), n), m(raw.s0[1].add(s), n)],
            [r(raw.w.add(a0), n), r(raw.w.add(b0), n)],
            m(raw.dx.add(a0), n),
            m(raw.dx.add(b0), n),
            m(raw.dy.add(a0), n),
            m(raw.dy.add(b0), n),
            lambda,
        )
    }
}

/// The parameters a run reads.
struct RunIn<'a> {
    rest: &'a [f32],
    compliance: &'a [f32],
    stiffness: &'a [f32],
    grad0: &'a [[f32; 2]],
    /// The first constraint's rest length, compliance and stiffness: every constraint's,
    /// in a uniform run.
    first: [f32; 3],
    inv_dt2: f32,
}

/// The run loop. The written slices come in as arguments, so the compiler knows they do not
/// overlap one another and vectorises the loop.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_slices<
    const MODE: u8,
    const UNIFORM: bool,
    const KEEP: bool,
    const RIGID: bool,
    const OFFSETS: u8,
>(
    i: &RunIn<'_>,
    [[sxa, sxb], [sya, syb]]: [[&[f32]; 2]; 2],
    [s0x, s0y]: [&mut [f32]; 2],
    [wa, wb]: [&[f32]; 2],
    dxa: &mut [f32],
    dxb: &mut [f32],
    dya: &mut [f32],
    dyb: &mut [f32],
    lambda: &mut [f32],
) {
    let n = dxa.len();
    let (dxb, dya, dyb) = (&mut dxb[..n], &mut dya[..n], &mut dyb[..n]);
    let (sxa, sxb, sya, syb) = (&sxa[..n], &sxb[..n], &sya[..n], &syb[..n]);
    let (s0x, s0y) = (&mut s0x[..n], &mut s0y[..n]);
    let (wa, wb) = (&wa[..n], &wb[..n]);
    let lambda = if KEEP { &mut lambda[..n] } else { lambda };
    let param = |v: &[f32], k: usize, j: usize| if UNIFORM { i.first[j] } else { v[k] };
    for k in 0..n {
        let (ox, oy) = if OFFSETS == READ {
            (s0x[k], s0y[k])
        } else {
            (sxb[k] - sxa[k], syb[k] - sya[k])
        };
        if OFFSETS == STORE {
            (s0x[k], s0y[k]) = (ox, oy);
        }
        let ex = ox + (dxb[k] - dxa[k]);
        let ey = oy + (dyb[k] - dya[k]);
        let g = if MODE == SHAKE { i.grad0[k] } else { [0.0; 2] };
        let (rest, compliance, stiffness) = (
            param(i.rest, k, 0),
            param(i.compliance, k, 1),
            param(i.stiffness, k, 2),
        );
        let l = if KEEP { lambda[k] } else { 0.0 };
        let (dl, cx, cy) = project::<MODE, RIGID, true>(
            ex, ey, wa[k], wb[k], rest, compliance, stiffness, l, g, i.inv_dt2,
        );
        if KEEP {
            lambda[k] += dl;
        }
        dxa[k] = (-wa[k]).mul_add(cx, dxa[k]);
        dya[k] = (-wa[k]).mul_add(cy, dya[k]);
        dxb[k] = wb[k].mul_add(cx, dxb[k]);
        dyb[k] = wb[k].mul_add(cy, dyb[k]);
    }
}

/// The run kernels in AVX2 and FMA intrinsics, written once over the lane type: `w8` is
/// 8 wide (`__m256`), `w4` 4 wide (`__m128`) and `w1` one `f32`, for the tail of a run.
/// Lane by lane they do exactly the arithmetic of [`project`] and [`run_slices`], so they
/// give the portable loop's bits; `the_vector_and_the_portable_kernels_give_the_same_bits`
/// checks it. Left to the compiler, one loop over a run ran 8 wide and left up to 7 links
/// to a scalar tail, and whether a block of known length vectorised at all depended on how
/// the loop was written; written out, every run is blocks of 8, one of 4 and single lanes,
/// whatever the compiler decides. SHAKE keeps the compiler's loop.
#[cfg(target_arch = "x86_64")]
mod simd {
    /// Pointers to the first slot of a run and to its ends' first points.
    pub(super) struct Lanes {
        /// The start positions, x then y, of the run's `a` and `b` ends.
        pub starts: [[*const f32; 2]; 2],
        /// The run's stored start offsets, x then y.
        pub s0: [*mut f32; 2],
        pub w: [*const f32; 2],
        pub dx: [*mut f32; 2],
        pub dy: [*mut f32; 2],
        pub rest: *const f32,
        pub compliance: *const f32,
        pub stiffness: *const f32,
        pub lambda: *mut f32,
        /// The first slot's rest length, compliance and stiffness (all of a uniform run's).
        pub first: [f32; 3],
        pub inv_dt2: f32,
    }

    macro_rules! project {
        () => {
            /// Projects slots `k..k + lanes` of the run, as `run_slices` would.
            ///
            /// # Safety
            /// AVX2 and FMA are present; slots `k..k + lanes` lie inside the run, whose
            /// points and slots no other thread touches meanwhile.
            #[target_feature(enable = "avx2,fma")]
            pub(in super::super) unsafe fn project<
                const MODE: u8,
                const UNIFORM: bool,
                const KEEP: bool,
                const RIGID: bool,
                const OFFSETS: u8,
            >(
                r: &super::Lanes,
                k: usize,
            ) {
                use super::super::{READ, STORE};
                use crate::distance::MIN_LENGTH;
                use crate::kernel::PBD;
                // SAFETY: the caller's contract: every pointer offset stays in the run.
                unsafe {
                    let (dxa, dxb) = (r.dx[0].add(k), r.dx[1].add(k));
                    let (dya, dyb) = (r.dy[0].add(k), r.dy[1].add(k));
                    let (wa, wb) = (load(r.w[0].add(k)), load(r.w[1].add(k)));
                    let (xa, xb, ya, yb) = (load(dxa), load(dxb), load(dya), load(dyb));
                    let [[sxa, sxb], [sya, syb]] = r.starts;
                    let (s0x, s0y) = (r.s0[0].add(k), r.s0[1].add(k));
                    let (ox, oy) = if OFFSETS == READ {
                        (load(s0x), load(s0y))
                    } else {
                        (
                            sub(load(sxb.add(k)), load(sxa.add(k))),
                            sub(load(syb.add(k)), load(sya.add(k))),
                        )
                    };
                    if OFFSETS == STORE {
                        store(s0x, ox);
                        store(s0y, oy);
                    }
                    let ex = add(ox, sub(xb, xa));
                    let ey = add(oy, sub(yb, ya));
                    let len = sqrt(fmadd(ex, ex, mul(ey, ey)));
                    let wsum = add(wa, wb);
                    let param = |i: usize, v: *const f32| {
                        if UNIFORM {
                            set1(r.first[i])
                        } else {
                            load(v.add(k))
                        }
                    };
                    let rest = param(0, r.rest);
                    let lambda = if KEEP { load(r.lambda.add(k)) } else { zero() };
                    let (mut num, den) = if MODE != PBD && !RIGID {
                        let alpha = mul(param(1, r.compliance), set1(r.inv_dt2));
                        let num = sub(sub(rest, mul(alpha, lambda)), len);
                        (num, mul(add(wsum, alpha), len))
                    } else {
                        (sub(rest, len), mul(wsum, len))
                    };
                    if MODE == PBD {
                        num = mul(num, param(2, r.stiffness));
                    }
                    let usable = and(gt(len, set1(MIN_LENGTH)), gt(wsum, zero()));
                    let s = and(div(num, den), usable);
                    if KEEP {
                        store(r.lambda.add(k), add(lambda, mul(s, len)));
                    }
                    let (cx, cy) = (mul(ex, s), mul(ey, s));
                    store(dxa, fnmadd(wa, cx, xa));
                    store(dya, fnmadd(wa, cy, ya));
                    store(dxb, fmadd(wb, cx, xb));
                    store(dyb, fmadd(wb, cy, yb));
                }
            }
        };
    }

    pub(super) mod w8 {
        use std::arch::x86_64::{
            __m256 as V, _CMP_GT_OQ, _mm256_add_ps as add, _mm256_and_ps as and, _mm256_cmp_ps,
            _mm256_div_ps as div, _mm256_fmadd_ps as fmadd, _mm256_fnmadd_ps as fnmadd,
            _mm256_loadu_ps as load, _mm256_mul_ps as mul, _mm256_set1_ps as set1,
            _mm256_setzero_ps as zero, _mm256_sqrt_ps as sqrt, _mm256_storeu_ps as store,
            _mm256_sub_ps as sub,
        };

        /// `a > b` lane by lane (false for NaN), all ones where true.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        fn gt(a: V, b: V) -> V {
            _mm256_cmp_ps::<_CMP_GT_OQ>(a, b)
        }

        project!();
    }

    pub(super) mod w4 {
        use std::arch::x86_64::{
            __m128 as V, _mm_add_ps as add, _mm_and_ps as and, _mm_cmpgt_ps, _mm_div_ps as div,
            _mm_fmadd_ps as fmadd, _mm_fnmadd_ps as fnmadd, _mm_loadu_ps as load,
            _mm_mul_ps as mul, _mm_set1_ps as set1, _mm_setzero_ps as zero, _mm_sqrt_ps as sqrt,
            _mm_storeu_ps as store, _mm_sub_ps as sub,
        };

        /// `a > b` lane by lane (false for NaN), all ones where true.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        fn gt(a: V, b: V) -> V {
            _mm_cmpgt_ps(a, b)
        }

        project!();
    }

    /// One lane: the tail of a run, in plain `f32` with the same operations.
    pub(super) mod w1 {
        type V = f32;

        #[inline(always)]
        unsafe fn load(p: *const f32) -> V {
            // SAFETY: passed on from `project`'s caller.
            unsafe { *p }
        }
        #[inline(always)]
        unsafe fn store(p: *mut f32, v: V) {
            // SAFETY: passed on from `project`'s caller.
            unsafe { *p = v }
        }
        #[inline(always)]
        fn set1(v: f32) -> V {
            v
        }
        #[inline(always)]
        fn zero() -> V {
            0.0
        }
        #[inline(always)]
        fn add(a: V, b: V) -> V {
            a + b
        }
        #[inline(always)]
        fn sub(a: V, b: V) -> V {
            a - b
        }
        #[inline(always)]
        fn mul(a: V, b: V) -> V {
            a * b
        }
        #[inline(always)]
        fn div(a: V, b: V) -> V {
            a / b
        }
        #[inline(always)]
        fn sqrt(a: V) -> V {
            a.sqrt()
        }
        /// `a b + c`, one rounding.
        #[inline(always)]
        fn fmadd(a: V, b: V, c: V) -> V {
            a.mul_add(b, c)
        }
        /// `c - a b`, one rounding.
        #[inline(always)]
        fn fnmadd(a: V, b: V, c: V) -> V {
            (-a).mul_add(b, c)
        }
        /// The bits of `a` where `mask` is all ones, zero where it is zero.
        #[inline(always)]
        fn and(mask: V, a: V) -> V {
            f32::from_bits(mask.to_bits() & a.to_bits())
        }
        /// All ones where `a > b` (false for NaN), zero elsewhere.
        #[inline(always)]
        fn gt(a: V, b: V) -> V {
            f32::from_bits(if a > b { u32::MAX } else { 0 })
        }

        project!();
    }
}

/// # Safety
/// As [`Kernel::segments`].
#[inline(always)]
unsafe fn gather<const MODE: u8>(p: &Params<'_>, raw: &Raw, s: usize, n: usize) {
    for t in s..s + n {
        let (i, j) = (p.a[t] as usize, p.b[t] as usize);
        // SAFETY: validated indices; this thread owns points i, j and slot t.
        unsafe {
            let (wa, wb) = (*raw.w.add(i), *raw.w.add(j));
            let [sx, sy] = p.starts;
            let (s0x, s0y) = (raw.s0[0].add(t), raw.s0[1].add(t));
            let (ox, oy) = if p.offsets == Offsets::Read {
                (*s0x, *s0y)
            } else {
                (sx[j] - sx[i], sy[j] - sy[i])
            };
            if p.offsets == Offsets::Store {
                (*s0x, *s0y) = (ox, oy);
            }
            let ex = ox + (*raw.dx.add(j) - *raw.dx.add(i));
            let ey = oy + (*raw.dy.add(j) - *raw.dy.add(i));
            let g = if MODE == SHAKE { p.grad0[t] } else { [0.0; 2] };
            let lambda = raw.lambda.add(t);
            let (dl, cx, cy) = project::<MODE, false, true>(
                ex,
                ey,
                wa,
                wb,
                p.rest[t],
                p.compliance[t],
                p.stiffness[t],
                *lambda,
                g,
                p.inv_dt2,
            );
            *lambda += dl;
            *raw.dx.add(i) = (-wa).mul_add(cx, *raw.dx.add(i));
            *raw.dy.add(i) = (-wa).mul_add(cy, *raw.dy.add(i));
            *raw.dx.add(j) = wb.mul_add(cx, *raw.dx.add(j));
            *raw.dy.add(j) = wb.mul_add(cy, *raw.dy.add(j));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sweep of a substep of many iterations, on one thread.
    fn how(forces: bool) -> Sweep {
        Sweep {
            inv_dt2: 3600.0,
            threads: 1,
            forces,
            iterations: 8,
        }
    }

    /// The index of row `r`, column `c` of a grid `w` wide in the cloth layout: each row's
    /// even columns, then its odd ones.
    fn cloth_index(w: u32, r: u32, c: u32) -> u32 {
        r * w
            + if c.is_multiple_of(2) {
                c / 2
            } else {
                w / 2 + c / 2
            }
    }

    #[test]
    fn a_grid_colours_into_four_batches_of_runs() {
        // A 16 x 16 grid laid out row by row, even columns then odd columns.
        let (w, h) = (16u32, 16u32);
        let at = |r, c| cloth_index(w, r, c);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for r in 0..h {
            for c in 0..w - 1 {
                a.push(at(r, c));
                b.push(at(r, c + 1));
            }
            if r + 1 < h {
                for c in 0..w {
                    a.push(at(r, c));
                    b.push(at(r + 1, c));
                }
            }
        }
        let n = a.len();
        let ones = vec![1.0; n];
        let l = ColourLayout::build(&a, &b, &ones, &ones, &ones);
        assert_eq!(l.batches.len(), 4);
        assert!(l.batches.iter().all(|x| !x.sequential));
        // No batch repeats a point.
        for batch in &l.batches {
            let mut seen = std::collections::HashSet::new();
            for s in batch.slots.start..batch.slots.end {
                assert!(seen.insert(l.a[s as usize]) && seen.insert(l.b[s as usize]));
            }
        }
        // Every constraint sits in a run: the layout makes both endpoints advance together.
        assert!(
            l.run_slots() as f64 >= 0.9 * n as f64,
            "{} of {n} in runs",
            l.run_slots()
        );
        // slot_of inverts the order.
        for k in 0..n {
            let s = l.slot_of[k] as usize;
            assert_eq!((l.a[s], l.b[s]), (a[k].min(b[k]), a[k].max(b[k])));
        }
    }

    #[test]
    fn a_subset_of_whole_islands_is_laid_out_as_if_alone() {
        // Three grids side by side in the cloth layout, 12, 9 and 16 wide, with diagonals
        // (gathered) and, in the middle one, a fan of links on one point (the overflow
        // batch); compliances and rest lengths vary.
        let mut links: Vec<(u32, u32)> = Vec::new();
        let mut base = 0;
        for (g, (w, h)) in [(12u32, 5u32), (9, 7), (16, 4)].into_iter().enumerate() {
            let at = |r, c| base + cloth_index(w, r, c);
            for r in 0..h {
                for c in 0..w {
                    if c + 1 < w {
                        links.push((at(r, c), at(r, c + 1)));
                    }
                    if r + 1 < h {
                        links.push((at(r, c), at(r + 1, c)));
                        if c + 1 < w && (r + c) % 3 == 0 {
                            links.push((at(r, c), at(r + 1, c + 1)));
                        }
                    }
                }
            }
            if g == 1 {
                for q in 1..w * h {
                    links.push((at(0, 0), base + q));
                }
            }
            base += w * h;
        }
        let (a, b): (Vec<u32>, Vec<u32>) = links.iter().copied().unzip();
        let n = a.len();
        let rest: Vec<f32> = (0..n).map(|k| 0.1 + (k % 5) as f32 * 1e-3).collect();
        let compliance: Vec<f32> = (0..n)
            .map(|k| if k % 7 == 0 { 1e-4 } else { 0.0 })
            .collect();
        let stiffness = vec![1.0; n];
        let whole = ColourLayout::build(&a, &b, &rest, &compliance, &stiffness);
        assert!(whole.batches.iter().any(|x| x.sequential));
        // Keep each pair of the three grids in turn, and each one alone.
        let grid_of = |i: u32| match i {
            i if i < 60 => 0,
            i if i < 123 => 1,
            _ => 2,
        };
        for keep in [
            [true, true, false],
            [true, false, true],
            [false, true, true],
            [false, true, false],
            [true, false, false],
        ] {
            let mut id = vec![u32::MAX; n];
            let mut kept = 0;
            for k in 0..n {
                if keep[grid_of(a[k])] {
                    id[k] = kept;
                    kept += 1;
                }
            }
            let pick = |v: &[f32]| {
                (0..n)
                    .filter(|&k| id[k] != u32::MAX)
                    .map(|k| v[k])
                    .collect::<Vec<_>>()
            };
            let ids: Vec<usize> = (0..n).filter(|&k| id[k] != u32::MAX).collect();
            let (sa, sb): (Vec<u32>, Vec<u32>) = ids.iter().map(|&k| (a[k], b[k])).unzip();
            let alone = ColourLayout::build(
                &sa,
                &sb,
                &pick(&rest),
                &pick(&compliance),
                &pick(&stiffness),
            );
            let sub = whole.subset(&id);
            assert_eq!((&sub.a, &sub.b), (&alone.a, &alone.b), "{keep:?}");
            assert!(sub.rest == alone.rest && sub.compliance == alone.compliance);
            assert!(sub.stiffness == alone.stiffness && sub.lambda == alone.lambda);
            assert_eq!(sub.slot_of, alone.slot_of);
            assert_eq!(sub.segments, alone.segments);
            assert_eq!(sub.batches, alone.batches);
            assert_eq!((sub.span, sub.extent), (alone.span, alone.extent));
            assert_eq!(
                (sub.grad0.len(), sub.s0[0].len()),
                (alone.grad0.len(), alone.s0[0].len())
            );
        }
    }

    #[test]
    fn a_parameter_edit_in_place_breaks_only_its_own_runs_uniformity() {
        // Two rows of 8 points; the horizontal links of each row form runs.
        let at = |r, c| cloth_index(8, r, c);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for r in 0..2 {
            for c in 0..7 {
                a.push(at(r, c));
                b.push(at(r, c + 1));
            }
        }
        let ones = vec![1.0; a.len()];
        let mut l = ColourLayout::build(&a, &b, &ones, &ones, &ones);
        assert!(l.segments.iter().all(|g| !g.run || g.uniform));
        let s = l.slot_of[0] as usize;
        l.set_param(s, Param::Rest, 1.0);
        assert!(l.segments.iter().all(|g| !g.run || g.uniform), "same value");
        l.set_param(s, Param::Rest, 2.0);
        assert_eq!(l.rest[s], 2.0);
        let broken: Vec<_> = l.segments.iter().filter(|g| g.run && !g.uniform).collect();
        assert_eq!(broken.len(), 1);
        let g = broken[0];
        assert!((g.start..g.start + g.len).contains(&(s as u32)));
    }

    /// The points of a `w` x `h` grid 0.1 m apart in the cloth layout, 0.1 kg each, the top
    /// row pinned.
    fn grid(w: u32, h: u32) -> Vec<verlet_core::Point> {
        use verlet_core::{Point, Vec2};
        let mut grid = vec![Point::new(Vec2::zeros()); (w * h) as usize];
        for r in 0..h {
            for c in 0..w {
                let p = Point::new(Vec2::new(c as f32 * 0.1, -(r as f32) * 0.1)).with_mass(0.1);
                grid[cloth_index(w, r, c) as usize] = if r == 0 { p.pinned() } else { p };
            }
        }
        grid
    }

    #[test]
    fn the_vector_and_the_portable_kernels_give_the_same_bits() {
        use verlet_core::{PointStorage, Points, Vec2, integrate};
        // A 24 x 9 grid in the cloth layout (runs of 12, 11 and 24: blocks of 8 and 4 and
        // single tails), plus diagonals (gathered), some compliant, the top row pinned,
        // sagged by a prediction.
        let (w, h) = (24u32, 9u32);
        let at = |r, c| cloth_index(w, r, c);
        let grid = grid(w, h);
        let mut points = Points::new();
        points.add_all(&grid).unwrap();
        let (mut a, mut b, mut compliance) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..h {
            for c in 0..w {
                let mut link = |i: u32, j: u32, soft: bool| {
                    a.push(i);
                    b.push(j);
                    compliance.push(if soft { 1e-3 } else { 0.0 });
                };
                if c + 1 < w {
                    link(at(r, c), at(r, c + 1), r % 3 == 1);
                }
                if r + 1 < h {
                    link(at(r, c), at(r + 1, c), false);
                    if c + 1 < w {
                        link(at(r, c), at(r + 1, c + 1), true);
                    }
                }
            }
        }
        let n = a.len();
        let rest: Vec<f32> = (0..n)
            .map(|k| {
                let s = points.slices();
                let d = (s.position(b[k] as usize) - s.position(a[k] as usize)).norm();
                // The grid's spacing exactly (uniform runs); the diagonals as measured.
                if (d - 0.1).abs() < 1e-5 { 0.1 } else { d }
            })
            .collect();
        let stiffness = vec![0.75; n];
        let mut layout = ColourLayout::build(&a, &b, &rest, &compliance, &stiffness);
        // One run with per-slot parameters.
        let long = layout
            .segments
            .iter()
            .find(|g| g.run && g.len > 12)
            .unwrap();
        let slot = (long.start + 5) as usize;
        layout.set_param(slot, Param::Rest, rest[0] * 1.01);
        layout.set_param(slot, Param::Stiffness, 0.5);
        // And a compliant one.
        let soft = layout.segments.iter().find(|g| g.run && !g.rigid).unwrap();
        let slot = (soft.start + 2) as usize;
        layout.set_param(slot, Param::Rest, rest[0] * 0.99);
        let kinds: Vec<_> = layout
            .segments
            .iter()
            .filter(|g| g.run)
            .map(|g| (g.uniform, g.rigid))
            .collect();
        for kind in [(false, false), (false, true), (true, false), (true, true)] {
            assert!(kinds.contains(&kind), "a run of every kind: {kind:?}");
        }
        assert!(
            layout.run_slots() > 0 && layout.run_slots() < n,
            "runs and gathers"
        );
        integrate::predict(
            &mut points,
            1.0 / 60.0,
            0.0,
            Vec2::new(0.3, -9.81),
            Default::default(),
        );
        let run = |kernel: Kernel, forces: bool| {
            let (mut p, mut l) = (points.clone(), layout.clone());
            let mut view = PointsMut::from_slices(p.slices_mut());
            l.begin_substep(&mut view, kernel.mode == SHAKE);
            for _ in 0..3 {
                l.sweep_with(kernel, &mut view, how(forces), Order::Auto, 1);
            }
            let s = p.slices();
            let mut bits: Vec<u32> = s.vx.iter().chain(s.vy).map(|v| v.to_bits()).collect();
            bits.extend(l.lambda.iter().map(|v| v.to_bits()));
            bits
        };
        for projection in [Projection::Pbd, Projection::Xpbd, Projection::Shake] {
            let picked = Kernel::pick(projection);
            let portable = Kernel {
                #[cfg(target_arch = "x86_64")]
                avx2: false,
                ..picked
            };
            for forces in [true, false] {
                let (fast, slow) = (run(picked, forces), run(portable, forces));
                assert_eq!(fast, slow, "{projection:?}, forces {forces}");
            }
        }
    }

    #[test]
    fn the_frontier_sweep_gives_the_colour_by_colour_bits() {
        use verlet_core::{Point, PointStorage, Points, Vec2, integrate};
        // A 40 x 30 grid in the cloth layout with diagonals (runs and gathers), some links
        // compliant, the top row pinned; and the same links with the points numbered at
        // random, so that they are far apart (a span near the whole set).
        let (w, h) = (40u32, 30u32);
        let at = |r, c| cloth_index(w, r, c);
        let grid = grid(w, h);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for r in 0..h {
            for c in 0..w {
                if c + 1 < w {
                    a.push(at(r, c));
                    b.push(at(r, c + 1));
                }
                if r + 1 < h {
                    a.push(at(r, c));
                    b.push(at(r + 1, c));
                    if c + 1 < w && (r + c) % 3 == 0 {
                        a.push(at(r, c));
                        b.push(at(r + 1, c + 1));
                    }
                }
            }
        }
        let n = a.len();
        let compliance: Vec<f32> = (0..n)
            .map(|k| if k % 7 == 0 { 1e-4 } else { 0.0 })
            .collect();
        let stiffness = vec![1.0; n];
        let scramble: Vec<u32> = {
            // A fixed permutation of the points (a linear congruential shuffle).
            let mut order: Vec<u32> = (0..w * h).collect();
            let mut x = 12345u64;
            for i in (1..order.len()).rev() {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                order.swap(i, (x >> 33) as usize % (i + 1));
            }
            order
        };
        for scrambled in [false, true] {
            let map = |i: u32| if scrambled { scramble[i as usize] } else { i };
            let mut pts = vec![Point::new(Vec2::zeros()); grid.len()];
            for (i, p) in grid.iter().enumerate() {
                pts[map(i as u32) as usize] = *p;
            }
            let (a, b): (Vec<u32>, Vec<u32>) = (
                a.iter().map(|&i| map(i)).collect(),
                b.iter().map(|&i| map(i)).collect(),
            );
            let mut points = Points::new();
            points.add_all(&pts).unwrap();
            let rest: Vec<f32> = (0..n)
                .map(|k| {
                    let s = points.slices();
                    (s.position(b[k] as usize) - s.position(a[k] as usize)).norm()
                })
                .collect();
            let layout = ColourLayout::build(&a, &b, &rest, &compliance, &stiffness);
            integrate::predict(
                &mut points,
                1.0 / 60.0,
                0.0,
                Vec2::new(0.4, -9.81),
                Default::default(),
            );
            let kernel = Kernel::pick(Projection::Xpbd);
            // `sweeps` sweeps, one call each or (`together`) all in one call.
            let run = |step: Option<u32>, owed: bool, forces: bool, (sweeps, together)| {
                let (mut p, mut l) = (points.clone(), layout.clone());
                let mut view = PointsMut::from_slices(p.slices_mut());
                if owed {
                    // Whatever the last substep left.
                    l.lambda.fill(1.0);
                    l.s0[0].fill(f32::NAN);
                    l.s0[1].fill(f32::NAN);
                }
                l.begin_substep(&mut view, false);
                if !owed {
                    // The reference: a fresh layout, its multipliers zeroed and its start
                    // offsets stored in a pass of their own.
                    l.settle(&mut view, forces);
                }
                let order = match step {
                    Some(0) => Order::Formed,
                    Some(step) => Order::Frontier(step),
                    None => Order::Colours,
                };
                if together {
                    l.sweep_with(kernel, &mut view, how(forces), order, sweeps);
                } else {
                    for _ in 0..sweeps {
                        l.sweep_with(kernel, &mut view, how(forces), order, 1);
                    }
                }
                let s = p.slices();
                let mut bits: Vec<u32> = s.vx.iter().chain(s.vy).map(|v| v.to_bits()).collect();
                if forces {
                    bits.extend(l.lambda.iter().map(|v| v.to_bits()));
                }
                bits
            };
            // 40 sweeps on one frontier would be more lags than it carries: they go in
            // groups.
            assert!(layout.batches.len() * 40 > MAX_LAGS);
            for (forces, sweeps) in [(true, 4), (false, 4), (true, 40)] {
                let plain = run(None, false, forces, (sweeps, false));
                let owed = run(None, true, forces, (sweeps, false));
                assert_eq!(owed, plain, "scrambled {scrambled}, forces {forces}, owed");
                // Step 0: colour by colour, the offsets formed in every sweep.
                for step in [0, 1, 7, 64, 1000, 1 << 20] {
                    for (owed, together) in [(false, false), (true, false), (true, true)] {
                        let frontier = run(Some(step), owed, forces, (sweeps, together));
                        assert_eq!(
                            frontier, plain,
                            "scrambled {scrambled}, forces {forces}, {sweeps} sweeps \
                             (together {together}), step {step}, owed {owed}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_hub_beyond_64_colours_overflows_into_a_sequential_batch() {
        let a: Vec<u32> = vec![0; 70];
        let b: Vec<u32> = (1..=70).collect();
        let ones = vec![1.0; 70];
        let l = ColourLayout::build(&a, &b, &ones, &ones, &ones);
        assert_eq!(l.batches.len(), 65);
        let last = l.batches.last().unwrap();
        assert!(last.sequential);
        assert_eq!(last.slots.end - last.slots.start, 6);
    }
}
