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
//! (`a, b`, `a + 1, b + 1`, ...). A run reads and writes plain contiguous slices, so the
//! compiler vectorises it (8 wide with AVX2 and FMA, selected at run time; 4 wide with the
//! SSE2 every x86-64 has). Builders that lay their points out for it — the cloth of
//! `verlet_world::scene` stores each row's even columns, then its odd ones — get runs
//! that cover nearly every constraint. Constraints outside runs are gathered one by one.
//! Every path does the same operations in the same order, so the result is bit-identical
//! whichever runs where, and whatever the number of threads.
//!
//! The sweep uses fused multiply-adds (`f32::mul_add`) for the squared length and for
//! moving the points: one rounding instead of two, and 15 % off the sweep's time on the
//! 128 x 128 cloth of `cargo bench --bench distance`. A fused multiply-add is correctly
//! rounded by definition, so it gives the same bits wherever it runs: as one instruction
//! where the CPU has FMA (x86-64 with AVX2, every aarch64), in software elsewhere (slower,
//! the same result).
//!
//! Large colours are split across threads (rayon). Each thread writes only points of its
//! own constraints, which the colouring keeps disjoint: that is the whole safety argument
//! for the shared-pointer writes below. Small colours stay on one thread, where a fork and
//! join would cost more than it saves.
//!
//! A point in more than 64 constraints exhausts the colours; the constraints that find no
//! colour go to a last batch solved sequentially, in insertion order.

use std::ops::Range;

use verlet_core::PointsMut;

use crate::Projection;
use crate::distance::MIN_LENGTH;
use crate::kernel::{PBD, SHAKE, XPBD, project};

// The layout and kernels are the crate's own business; the module is public for its docs.

/// Runs shorter than this are gathered instead: the slice set-up is not worth it.
const MIN_RUN: usize = 4;

/// A colour batch holding at least this many constraints is split across threads.
#[cfg(feature = "parallel")]
const PARALLEL_MIN: usize = 16 * 1024;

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
    pub rest: Vec<f32>,
    pub compliance: Vec<f32>,
    pub stiffness: Vec<f32>,
    pub lambda: Vec<f32>,
    /// SHAKE only: unit gradient `a -> b` at the start of the substep.
    pub grad0: Vec<[f32; 2]>,
    /// `start(b) - start(a)` of every slot, this substep (rounded starts: the residuals
    /// ride in the displacements).
    pub s0x: Vec<f32>,
    /// The y part.
    pub s0y: Vec<f32>,
    /// Constraint id -> slot.
    pub slot_of: Vec<u32>,
    pub segments: Vec<Segment>,
    pub batches: Vec<Batch>,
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
            lambda: vec![0.0; n],
            grad0: vec![[0.0; 2]; n],
            s0x: vec![0.0; n],
            s0y: vec![0.0; n],
            slot_of: vec![0; n],
            segments: Vec::new(),
            batches: Vec::new(),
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
        self.segments.push(Segment {
            start: s as u32,
            len: (t - s) as u32,
            run,
            uniform,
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
    }

    /// How many slots lie in runs: the share of the set the vector path covers.
    pub fn run_slots(&self) -> usize {
        self.segments
            .iter()
            .filter(|g| g.run)
            .map(|g| g.len as usize)
            .sum()
    }

    /// SHAKE: the start-of-substep unit gradient of every slot.
    /// Once per substep: every slot's start offset `start(b) - start(a)` (the starts stay put
    /// for the whole substep, so the iterations read one pair of floats instead of four),
    /// the multipliers back to zero, and for SHAKE the start-of-substep unit gradient.
    pub fn begin_substep(&mut self, points: &mut PointsMut<'_>, shake: bool, threads: u32) {
        {
            let p = points.parts();
            let starts = [p.start_x, p.start_y];
            let out = [&mut self.s0x[..], &mut self.s0y[..], &mut self.lambda[..]];
            start_offsets(&self.a, &self.b, starts, out, threads);
        }
        if shake {
            self.start_gradients(points);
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

    /// One colour-by-colour sweep.
    pub fn sweep(
        &mut self,
        points: &mut PointsMut<'_>,
        projection: Projection,
        inv_dt2: f32,
        threads: u32,
        forces: bool,
    ) {
        let kernel = Kernel::pick(projection);
        self.sweep_with(kernel, points, inv_dt2, threads, forces);
    }

    fn sweep_with(
        &mut self,
        kernel: Kernel,
        points: &mut PointsMut<'_>,
        inv_dt2: f32,
        threads: u32,
        forces: bool,
    ) {
        let p = points.parts();
        let raw = Raw {
            w: p.inv_mass.as_ptr(),
            dx: p.disp_x.as_mut_ptr(),
            dy: p.disp_y.as_mut_ptr(),
            lambda: self.lambda.as_mut_ptr(),
        };
        let params = Params {
            a: &self.a,
            b: &self.b,
            rest: &self.rest,
            compliance: &self.compliance,
            stiffness: &self.stiffness,
            grad0: &self.grad0,
            s0x: &self.s0x,
            s0y: &self.s0y,
            inv_dt2,
            forces,
        };
        for batch in &self.batches {
            let segments =
                &self.segments[batch.segments.start as usize..batch.segments.end as usize];
            let size = (batch.slots.end - batch.slots.start) as usize;
            let (lo, hi) = (batch.slots.start, batch.slots.end);
            if !batch.sequential && parallel_worth_it(size, threads) {
                #[cfg(feature = "parallel")]
                split_across_threads(segments, lo, hi, threads as usize, &|segs, from, to| {
                    // SAFETY: the shares of one colour touch disjoint points and slots.
                    unsafe { kernel.segments(&params, &raw, segs, from, to) }
                });
            } else {
                // SAFETY: one thread; every index was validated against the point count.
                unsafe { kernel.segments(&params, &raw, segments, lo, hi) }
            }
        }
    }
}

/// Fills `s0x`, `s0y` with the start offsets of the slots `a[k]`-`b[k]` and zeroes the
/// multipliers, in halves across `threads` threads for a large set.
fn start_offsets(
    a: &[u32],
    b: &[u32],
    [sx, sy]: [&[f32]; 2],
    [s0x, s0y, lambda]: [&mut [f32]; 3],
    threads: u32,
) {
    #[cfg(feature = "parallel")]
    if threads > 1 && a.len() >= 2 * PARALLEL_MIN {
        let mid = a.len() / 2;
        let (a0, a1) = a.split_at(mid);
        let (b0, b1) = b.split_at(mid);
        let (x0, x1) = s0x.split_at_mut(mid);
        let (y0, y1) = s0y.split_at_mut(mid);
        let (l0, l1) = lambda.split_at_mut(mid);
        let half = threads / 2;
        rayon::join(
            || start_offsets(a0, b0, [sx, sy], [x0, y0, l0], half),
            || start_offsets(a1, b1, [sx, sy], [x1, y1, l1], threads - half),
        );
        return;
    }
    let _ = threads;
    for (k, (&i, &j)) in a.iter().zip(b).enumerate() {
        let (i, j) = (i as usize, j as usize);
        s0x[k] = sx[j] - sx[i];
        s0y[k] = sy[j] - sy[i];
    }
    lambda.fill(0.0);
}

#[cfg(feature = "parallel")]
fn parallel_worth_it(size: usize, threads: u32) -> bool {
    threads > 1 && size >= PARALLEL_MIN
}

#[cfg(not(feature = "parallel"))]
fn parallel_worth_it(_: usize, _: u32) -> bool {
    false
}

/// Runs `each` over the slots `lo..hi` of one colour's `segments`, split in halves across
/// `threads` threads with `rayon::join` (its jobs live on the stack: nothing is allocated).
/// `each` gets the segments clipped to its share.
#[cfg(feature = "parallel")]
fn split_across_threads(
    segments: &[Segment],
    lo: u32,
    hi: u32,
    threads: usize,
    each: &(impl Fn(&[Segment], u32, u32) + Sync),
) {
    if threads <= 1 || hi - lo < 2 * MIN_RUN as u32 {
        each(segments, lo, hi);
        return;
    }
    let left = threads / 2;
    let mid = lo + ((hi - lo) as u64 * left as u64 / threads as u64) as u32;
    rayon::join(
        || split_across_threads(segments, lo, mid, left, each),
        || split_across_threads(segments, mid, hi, threads - left, each),
    );
}

/// Shared pointers into the point and multiplier arrays, for threads that write disjoint
/// elements of them.
#[derive(Clone, Copy)]
struct Raw {
    w: *const f32,
    dx: *mut f32,
    dy: *mut f32,
    lambda: *mut f32,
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
    s0x: &'a [f32],
    s0y: &'a [f32],
    inv_dt2: f32,
    /// Whether the set reports forces, so every multiplier must be kept.
    forces: bool,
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
                PBD => portable::<PBD>(p, raw, segments, lo, hi),
                XPBD => portable::<XPBD>(p, raw, segments, lo, hi),
                _ => portable::<SHAKE>(p, raw, segments, lo, hi),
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
    unsafe { portable::<MODE>(p, raw, segments, lo, hi) }
}

/// # Safety
/// As [`Kernel::segments`].
#[inline(always)]
unsafe fn portable<const MODE: u8>(
    p: &Params<'_>,
    raw: &Raw,
    segments: &[Segment],
    lo: u32,
    hi: u32,
) {
    // The first segment that reaches past `lo` (segments are in slot order).
    let first = segments.partition_point(|g| g.start + g.len <= lo);
    for seg in &segments[first..] {
        if seg.start >= hi {
            break;
        }
        let start = seg.start.max(lo);
        let end = (seg.start + seg.len).min(hi);
        let (s, n) = (start as usize, (end - start) as usize);
        // SAFETY: passed on from the caller; a clipped run is still a run.
        unsafe {
            let rigid = seg.uniform && p.compliance[s] == 0.0;
            match (seg.run, seg.uniform, rigid, p.forces) {
                (false, ..) => gather::<MODE>(p, raw, s, n),
                (true, false, ..) => run::<MODE, false, true, false>(p, raw, s, n),
                (true, true, false, _) => run::<MODE, true, true, false>(p, raw, s, n),
                (true, true, true, true) => run::<MODE, true, true, true>(p, raw, s, n),
                // Rigid links nobody reads forces from: no multipliers to keep.
                (true, true, true, false) => run::<MODE, true, false, true>(p, raw, s, n),
            }
        }
    }
}

/// # Safety
/// As [`Kernel::segments`], and slots `s..s + n` form a run (with `UNIFORM`, one whose
/// constraints share their parameters).
#[inline(always)]
unsafe fn run<const MODE: u8, const UNIFORM: bool, const KEEP: bool, const RIGID: bool>(
    p: &Params<'_>,
    raw: &Raw,
    s: usize,
    n: usize,
) {
    let (a0, b0) = (p.a[s] as usize, p.b[s] as usize);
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
        run_slices::<MODE, UNIFORM, KEEP, RIGID>(
            &params,
            [&p.s0x[s..s + n], &p.s0y[s..s + n]],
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
fn run_slices<const MODE: u8, const UNIFORM: bool, const KEEP: bool, const RIGID: bool>(
    i: &RunIn<'_>,
    [s0x, s0y]: [&[f32]; 2],
    [wa, wb]: [&[f32]; 2],
    dxa: &mut [f32],
    dxb: &mut [f32],
    dya: &mut [f32],
    dyb: &mut [f32],
    lambda: &mut [f32],
) {
    let n = dxa.len();
    let (dxb, dya, dyb) = (&mut dxb[..n], &mut dya[..n], &mut dyb[..n]);
    let (s0x, s0y, wa, wb) = (&s0x[..n], &s0y[..n], &wa[..n], &wb[..n]);
    let lambda = if KEEP { &mut lambda[..n] } else { lambda };
    let param = |v: &[f32], k: usize, j: usize| if UNIFORM { i.first[j] } else { v[k] };
    for k in 0..n {
        let ex = s0x[k] + (dxb[k] - dxa[k]);
        let ey = s0y[k] + (dyb[k] - dya[k]);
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

/// # Safety
/// As [`Kernel::segments`].
#[inline(always)]
unsafe fn gather<const MODE: u8>(p: &Params<'_>, raw: &Raw, s: usize, n: usize) {
    for t in s..s + n {
        let (i, j) = (p.a[t] as usize, p.b[t] as usize);
        // SAFETY: validated indices; this thread owns points i, j and slot t.
        unsafe {
            let (wa, wb) = (*raw.w.add(i), *raw.w.add(j));
            let ex = p.s0x[t] + (*raw.dx.add(j) - *raw.dx.add(i));
            let ey = p.s0y[t] + (*raw.dy.add(j) - *raw.dy.add(i));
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

    #[test]
    fn the_vector_and_the_portable_kernels_give_the_same_bits() {
        use verlet_core::{Point, PointStorage, Points, Vec2, integrate};
        // A 12 x 9 grid in the cloth layout (runs), plus diagonals (gathered), some
        // compliant, the top row pinned, sagged by a prediction.
        let (w, h) = (12u32, 9u32);
        let at = |r, c| cloth_index(w, r, c);
        let mut grid = vec![Point::new(Vec2::zeros()); (w * h) as usize];
        for r in 0..h {
            for c in 0..w {
                let p = Point::new(Vec2::new(c as f32 * 0.1, -(r as f32) * 0.1)).with_mass(0.1);
                grid[at(r, c) as usize] = if r == 0 { p.pinned() } else { p };
            }
        }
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
                (s.position(b[k] as usize) - s.position(a[k] as usize)).norm()
            })
            .collect();
        let ones = vec![1.0; n];
        let layout = ColourLayout::build(&a, &b, &rest, &compliance, &ones);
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
        let run = |kernel: Kernel| {
            let (mut p, mut l) = (points.clone(), layout.clone());
            let mut view = PointsMut::from_slices(p.slices_mut());
            l.begin_substep(&mut view, kernel.mode == SHAKE, 1);
            for _ in 0..3 {
                l.sweep_with(kernel, &mut view, 3600.0, 1, true);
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
            assert_eq!(run(picked), run(portable), "{projection:?}");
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
