//! Verlet integration with damping, gravity and accumulated forces.
//!
//! A substep of length `h` runs in two halves around the solver:
//!
//! 1. [`predict`]: for every dynamic point,
//!    `v <- v * exp(-c h_avg) + (g + f w) h_avg` and then `d = v h`, where `h_avg` is the
//!    mean of this substep and the previous one. The velocity slots now hold displacements
//!    `d` and the solver stages correct them.
//! 2. [`commit`]: `x <- x + d` and `v <- d / h`, the rounding of the sum carried to the
//!    next substep (see [`crate::points`]).
//!
//! Where nothing reads the committed velocities before the next prediction, the world
//! does both with [`commit_predict`], a block of points at a time: the same bits, with one
//! trip through memory instead of two.
//!
//! Now and then (`verlet_world::FLUSH_EVERY`) the world commits with [`commit_flush`],
//! which also sets positions, velocities and residuals below 2^-60 to zero.
//!
//! With a constant `h` this is exactly position Verlet, `x' = 2x - x_prev + a h^2` (in its
//! summed form, see [`crate::points`]). With a varying `h` the mean `h_avg` makes it the
//! variable-step leapfrog, which is exact for constant acceleration: free fall lands on
//! `x0 + v0 t + g t^2 / 2` whatever the sequence of frame times. On the first substep after
//! the velocities were given (`h_prev = 0`) the kick is half a step, which starts the
//! scheme from the velocity at the current instant.
//!
//! Pinned points (inverse mass 0) get no gravity, force or damping: they move by their own
//! velocity, so a pinned point with a velocity is a kinematic anchor.
//!
//! Both loops run over contiguous slices and vectorise, compiled a second time for AVX2,
//! which is picked at run time where the CPU has it (the same operations in wider lanes,
//! so the same bits). Prediction is branch-free; the commit checks each block of points for
//! a non-finite sum first, and only a block with one goes point by point.

use crate::damping::Damping;
use crate::math::Vec2;
use crate::points::{PointSlicesMut, PointStorage};

/// First half of a substep: turns velocities into predicted displacements (see the module
/// docs). `h` is the substep length in s (> 0), `h_prev` the previous substep's (0 after
/// velocities were set, or at the start), `gravity` in m/s^2.
pub fn predict<S: PointStorage + ?Sized>(
    points: &mut S,
    h: f32,
    h_prev: f32,
    gravity: Vec2,
    damping: Damping,
) {
    predict_slices(points.slices_mut(), h, h_prev, gravity, damping);
}

/// [`predict`] split across `threads` threads of the current rayon pool when there are
/// enough points to pay for it; the same result for any `threads`.
#[cfg(feature = "parallel")]
pub fn predict_parallel<S: PointStorage + ?Sized>(
    points: &mut S,
    h: f32,
    h_prev: f32,
    gravity: Vec2,
    damping: Damping,
    threads: u32,
) {
    let split = |s: PointSlicesMut<'_>, _| predict_slices(s, h, h_prev, gravity, damping);
    in_parts(points.slices_mut(), 0, threads, &split);
}

fn predict_slices(s: PointSlicesMut<'_>, h: f32, h_prev: f32, gravity: Vec2, damping: Damping) {
    let kick = Kick::new(h, h_prev, gravity, damping, true);
    if s.len() < FEW_POINTS {
        return predict_loop(s, &kick);
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { predict_avx2(s, &kick) };
    }
    predict_loop(s, &kick)
}

/// [`predict_loop`] compiled for AVX2: the same operations in 8 lanes, so the same bits.
///
/// # Safety
/// The CPU has AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn predict_avx2(s: PointSlicesMut<'_>, kick: &Kick) {
    predict_loop(s, kick)
}

#[inline(always)]
fn predict_loop(s: PointSlicesMut<'_>, kick: &Kick) {
    if kick.forces {
        predict_with::<true>(s, kick)
    } else {
        predict_with::<false>(s, kick)
    }
}

/// The prediction; without `FORCES` it reads no force and adds zero in its place (the
/// product `f w h_avg` of a zero force), so the bits are those of zero forces.
#[inline(always)]
fn predict_with<const FORCES: bool>(s: PointSlicesMut<'_>, kick: &Kick) {
    let n = s.len();
    let PointSlicesMut {
        vx,
        vy,
        inv_mass,
        fx,
        fy,
        rx,
        ry,
        ..
    } = s;
    let (vx, vy) = (&mut vx[..n], &mut vy[..n]);
    let (w, fx, fy, rx, ry) = (&inv_mass[..n], &fx[..n], &fy[..n], &rx[..n], &ry[..n]);
    for i in 0..n {
        [vx[i], vy[i]] =
            predicted::<FORCES>(kick, [vx[i], vy[i]], w[i], [fx[i], fy[i]], [rx[i], ry[i]]);
    }
}

/// One point's prediction from its velocity `v`, inverse mass `w`, force `f` (read only
/// with `FORCES`) and commit residual `r`: its displacement.
#[inline(always)]
fn predicted<const FORCES: bool>(
    kick: &Kick,
    v: [f32; 2],
    w: f32,
    f: [f32; 2],
    r: [f32; 2],
) -> [f32; 2] {
    let Kick {
        h, h_avg, decay, g, ..
    } = *kick;
    // live = 1 for a dynamic point, 0 for a pinned one, without a branch.
    let live = if w > 0.0 { 1.0 } else { 0.0 };
    let keep = 1.0 + live * (decay - 1.0);
    let push = |f: f32| if FORCES { f * w * h_avg } else { 0.0 };
    let kx = live * g[0] + push(f[0]);
    let ky = live * g[1] + push(f[1]);
    // The last commit's rounding residual rides along in the displacement.
    [(v[0] * keep + kx) * h + r[0], (v[1] * keep + ky) * h + r[1]]
}

/// The constants of one substep's prediction.
#[derive(Clone, Copy)]
struct Kick {
    /// The substep length.
    h: f32,
    /// The mean of this substep's length and the previous one's.
    h_avg: f32,
    /// The damping factor over `h_avg`.
    decay: f32,
    /// Gravity times `h_avg`.
    g: [f32; 2],
    /// Whether to read the forces (else they are all zero).
    forces: bool,
}

impl Kick {
    /// The prediction of `next` after a substep of length `h`.
    fn next(h: f32, next: NextSubstep) -> Self {
        Kick::new(next.h, h, next.gravity, next.damping, next.forces)
    }

    fn new(h: f32, h_prev: f32, gravity: Vec2, damping: Damping, forces: bool) -> Self {
        let h_avg = 0.5 * (h + h_prev);
        Kick {
            h,
            h_avg,
            decay: damping.factor(h_avg),
            g: [gravity.x * h_avg, gravity.y * h_avg],
            forces,
        }
    }
}

/// Second half of a substep: `x += d` as an exact two-sum (the rounding residual kept for
/// the next substep), `v = (d - r) / h` with `r` the residual [`predict`] folded in.
///
/// A displacement that is not finite (a user stage wrote NaN, or a force overflowed) is
/// never committed: that point keeps its position and comes to rest. Returns how many
/// points were repaired that way, which the world reports in its stats.
pub fn commit<S: PointStorage + ?Sized>(points: &mut S, h: f32) -> usize {
    commit_slices::<false>(points.slices_mut(), h, None, None)
}

/// [`commit`], and every committed position, velocity and residual smaller than [`TINY`]
/// set to zero.
///
/// A body at rest decays towards zero geometrically: a rope hanging from the origin ends
/// with x coordinates of 1e-44. On x86 every operation that reads or produces a subnormal
/// costs a microcode assist, and squaring anything below 2^-63 produces one, so the solver
/// slows down once coordinates or velocities get that small (a 64-point rope at rest on the
/// coloured solver stepped in 6.2 µs instead of 4.9). The flush moves a point by less than
/// 1e-18 m. It is an ordinary comparison, not the CPU's flush-to-zero mode, so every
/// target and thread gives the same bits. The world commits this way on the last substep
/// of every 16th step: in every commit the flush makes predict and commit 4–9 % slower
/// (`cargo bench --bench integration`).
pub fn commit_flush<S: PointStorage + ?Sized>(points: &mut S, h: f32) -> usize {
    commit_slices::<true>(points.slices_mut(), h, None, None)
}

/// The substep [`commit_predict`] predicts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NextSubstep {
    /// Its length, in s (> 0).
    pub h: f32,
    /// Gravity, in m/s^2.
    pub gravity: Vec2,
    /// Damping.
    pub damping: Damping,
    /// Whether any accumulated force may be other than zero. With `false` the prediction
    /// reads no force: the same bits as reading them when every force is `0.0`, as after
    /// [`Points::clear_forces`](crate::Points::clear_forces), and 8 bytes a point less to
    /// read.
    pub forces: bool,
}

/// [`commit`] of a substep of length `h`, then [`predict`] of the `next` one, a block of
/// points at a time: the bits of the two calls in turn, with one trip through memory
/// instead of two. For when nothing reads the committed velocities in between, as in a
/// world none of whose stages has velocity work. Returns what [`commit`] returns.
pub fn commit_predict<S: PointStorage + ?Sized>(
    points: &mut S,
    h: f32,
    next: NextSubstep,
) -> usize {
    commit_slices::<false>(points.slices_mut(), h, Some(&Kick::next(h, next)), None)
}

/// [`commit`] split across `threads` threads of the current rayon pool when there are
/// enough points to pay for it; the same result for any `threads`.
#[cfg(feature = "parallel")]
pub fn commit_parallel<S: PointStorage + ?Sized>(points: &mut S, h: f32, threads: u32) -> usize {
    commit_in_parts::<false>(points.slices_mut(), h, None, threads, None)
}

/// [`commit_flush`] split across `threads` threads of the current rayon pool when there
/// are enough points to pay for it; the same result for any `threads`.
#[cfg(feature = "parallel")]
pub fn commit_flush_parallel<S: PointStorage + ?Sized>(
    points: &mut S,
    h: f32,
    threads: u32,
) -> usize {
    commit_in_parts::<true>(points.slices_mut(), h, None, threads, None)
}

/// [`commit_predict`] split across `threads` threads of the current rayon pool when there
/// are enough points to pay for it; the same result for any `threads`.
#[cfg(feature = "parallel")]
pub fn commit_predict_parallel<S: PointStorage + ?Sized>(
    points: &mut S,
    h: f32,
    next: NextSubstep,
    threads: u32,
) -> usize {
    commit_in_parts::<false>(
        points.slices_mut(),
        h,
        Some(&Kick::next(h, next)),
        threads,
        None,
    )
}

#[cfg(feature = "parallel")]
fn commit_in_parts<const FLUSH: bool>(
    s: PointSlicesMut<'_>,
    h: f32,
    next: Option<&Kick>,
    threads: u32,
    log: Option<Log<'_>>,
) -> usize {
    let repaired = std::sync::atomic::AtomicUsize::new(0);
    let count = |s: PointSlicesMut<'_>, at: usize| {
        let log = log.map(|(held, base)| (held, base + at));
        repaired.fetch_add(
            commit_slices::<FLUSH>(s, h, next, log),
            std::sync::atomic::Ordering::Relaxed,
        );
    };
    in_parts(s, 0, threads, &count);
    repaired.into_inner()
}

/// The points a commit held in place because their displacement was not finite, by
/// index: for a caller that wants to say which, as a world's health report does. Filled
/// only on that rare path, so a commit that repairs nothing never touches it.
#[derive(Debug, Default)]
pub struct Held(std::sync::Mutex<Vec<u32>>);

impl Held {
    /// The indices recorded since the last [`clear`](Self::clear), in no fixed order when
    /// threads committed; sorted, they are the same for any thread count.
    pub fn indices(&mut self) -> &mut Vec<u32> {
        self.0.get_mut().unwrap_or_else(|e| e.into_inner())
    }

    /// Forgets the indices (keeping the memory).
    pub fn clear(&mut self) {
        self.indices().clear();
    }

    fn record(&self, index: usize) {
        let mut held = self.0.lock().unwrap_or_else(|e| e.into_inner());
        held.push(index as u32);
    }
}

/// Where a commit records what it held: the log, and the index of the slices' first point.
type Log<'a> = (&'a Held, usize);

/// Any of the commits of this module ([`commit`], [`commit_flush`], and with a `next`
/// substep [`commit_predict`]; across `threads` threads with the `parallel` feature), with
/// the bits of that call, which also records in `held` each point it holds in place,
/// numbered from `base` (the index of the slices' first point in the storage they were
/// cut from).
#[inline]
pub fn commit_recording(
    s: PointSlicesMut<'_>,
    h: f32,
    flush: bool,
    next: Option<NextSubstep>,
    threads: u32,
    held: &Held,
    base: usize,
) -> usize {
    let kick = next.map(|next| Kick::next(h, next));
    let log = Some((held, base));
    #[cfg(feature = "parallel")]
    if threads > 1 {
        return if flush {
            commit_in_parts::<true>(s, h, kick.as_ref(), threads, log)
        } else {
            commit_in_parts::<false>(s, h, kick.as_ref(), threads, log)
        };
    }
    let _ = threads;
    if flush {
        commit_slices::<true>(s, h, kick.as_ref(), log)
    } else {
        commit_slices::<false>(s, h, kick.as_ref(), log)
    }
}

/// Commits a substep of length `h`: with `FLUSH`, tiny values go to zero; with a `next`
/// prediction, each block of points is then predicted for the next substep. Points held in
/// place go into the `log`, if there is one.
fn commit_slices<const FLUSH: bool>(
    s: PointSlicesMut<'_>,
    h: f32,
    next: Option<&Kick>,
    log: Option<Log<'_>>,
) -> usize {
    if s.len() < FEW_POINTS {
        return commit_points::<FLUSH>(s, h, next, log);
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { commit_avx2::<FLUSH>(s, h, next, log) };
    }
    commit_loop::<FLUSH>(s, h, next, log)
}

/// [`commit_loop`] compiled for AVX2: the same operations in 8 lanes, so the same bits.
///
/// # Safety
/// The CPU has AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn commit_avx2<const FLUSH: bool>(
    s: PointSlicesMut<'_>,
    h: f32,
    next: Option<&Kick>,
    log: Option<Log<'_>>,
) -> usize {
    commit_loop::<FLUSH>(s, h, next, log)
}

/// The commit in blocks of [`COMMIT_BLOCK`] points. A block whose sums are all finite, as
/// every block of a sane scene is, goes through a loop without a branch or a select on a
/// stored value, which vectorises with plain stores. (A select between the new value and
/// the old one becomes a masked store, and on the AMD EPYC of docs/PERFORMANCE.md that
/// loop was slower than the scalar one.) A block with a non-finite sum goes point by point
/// and keeps the old position of each such point.
#[inline(always)]
fn commit_loop<const FLUSH: bool>(
    mut s: PointSlicesMut<'_>,
    h: f32,
    next: Option<&Kick>,
    log: Option<Log<'_>>,
) -> usize {
    let mut repaired = 0;
    let mut at = 0;
    while !s.is_empty() {
        let (block, rest) = s.split_at(COMMIT_BLOCK);
        s = rest;
        let first = at;
        at += block.len();
        let PointSlicesMut {
            x,
            y,
            vx,
            vy,
            rx,
            ry,
            ..
        } = block;
        // x + d is finite exactly when the two-sum's sum and error both are.
        let bad: u32 = (x.iter().zip(vx.iter()))
            .zip(y.iter().zip(vy.iter()))
            .map(|((&x, &dx), (&y, &dy))| u32::from(!((x + dx).is_finite() & (y + dy).is_finite())))
            .sum();
        let six = [&mut *x, &mut *y, &mut *vx, &mut *vy, &mut *rx, &mut *ry];
        if bad == 0 {
            commit_block::<FLUSH>(six, h);
        } else {
            repaired += repair_block::<FLUSH>(six, h, log.map(|(held, base)| (held, base + first)));
        }
        if let Some(next) = next {
            predict_loop(
                PointSlicesMut {
                    x,
                    y,
                    vx,
                    vy,
                    rx,
                    ry,
                    ..block
                },
                next,
            );
        }
    }
    repaired
}

/// Below this many points integration runs one point at a time, each point committed and
/// predicted before the next: the arithmetic of the loops over blocks, and so their bits,
/// without the cost of setting them up: [`commit_predict`] of one point took 50 ns through
/// the block loops and 32 this way (a scratch loop on the machine of docs/PERFORMANCE.md).
const FEW_POINTS: usize = 16;

/// The commit of [`commit_loop`], and the prediction of `next` if there is one, a point at
/// a time.
fn commit_points<const FLUSH: bool>(
    s: PointSlicesMut<'_>,
    h: f32,
    next: Option<&Kick>,
    log: Option<Log<'_>>,
) -> usize {
    let n = s.len();
    let PointSlicesMut {
        x,
        y,
        vx,
        vy,
        inv_mass,
        fx,
        fy,
        rx,
        ry,
        ..
    } = s;
    let (x, y, vx, vy, rx, ry) = (
        &mut x[..n],
        &mut y[..n],
        &mut vx[..n],
        &mut vy[..n],
        &mut rx[..n],
        &mut ry[..n],
    );
    let (w, fx, fy) = (&inv_mass[..n], &fx[..n], &fy[..n]);
    let mut repaired = 0;
    for i in 0..n {
        let (c, ok) = committed::<FLUSH>([x[i], y[i]], [vx[i], vy[i]], [rx[i], ry[i]], h);
        if ok {
            [x[i], y[i], vx[i], vy[i], rx[i], ry[i]] = c;
        } else {
            hold(vx, vy, i, log);
            repaired += 1;
        }
        if let Some(kick) = next {
            let (v, r) = ([vx[i], vy[i]], [rx[i], ry[i]]);
            [vx[i], vy[i]] = if kick.forces {
                predicted::<true>(kick, v, w[i], [fx[i], fy[i]], r)
            } else {
                predicted::<false>(kick, v, w[i], [0.0; 2], r)
            };
        }
    }
    repaired
}

/// Points per block of [`commit_loop`]: small enough that a block's arrays stay in the L1
/// cache from the commit to the prediction, large enough to run long loops. With blocks
/// of 128, 256 and 512 points, `commit_predict` took 3.5, 3.7 and 4.1 ns a point on
/// 1,048,576 points and 2.8, 2.5 and 2.4 on 16,384 (a scratch timing on the machine of
/// docs/PERFORMANCE.md).
const COMMIT_BLOCK: usize = 256;

/// Commits a block whose sums are all finite.
#[inline(always)]
fn commit_block<const FLUSH: bool>([x, y, vx, vy, rx, ry]: [&mut [f32]; 6], h: f32) {
    let n = x.len();
    let (y, vx, vy) = (&mut y[..n], &mut vx[..n], &mut vy[..n]);
    let (rx, ry) = (&mut rx[..n], &mut ry[..n]);
    for i in 0..n {
        let (c, _) = committed::<FLUSH>([x[i], y[i]], [vx[i], vy[i]], [rx[i], ry[i]], h);
        [x[i], y[i], vx[i], vy[i], rx[i], ry[i]] = c;
    }
}

/// Commits a block with a non-finite sum: such a point keeps its position and residual and
/// comes to rest; the others commit as in [`commit_block`]. Returns how many were kept.
#[cold]
#[inline(never)]
fn repair_block<const FLUSH: bool>(
    [x, y, vx, vy, rx, ry]: [&mut [f32]; 6],
    h: f32,
    log: Option<Log<'_>>,
) -> usize {
    let mut repaired = 0;
    for i in 0..x.len() {
        let (c, ok) = committed::<FLUSH>([x[i], y[i]], [vx[i], vy[i]], [rx[i], ry[i]], h);
        if ok {
            [x[i], y[i], vx[i], vy[i], rx[i], ry[i]] = c;
        } else {
            hold(vx, vy, i, log);
            repaired += 1;
        }
    }
    repaired
}

/// Holds point `i` of the slices in place, at rest, and records it in the `log`.
#[cold]
fn hold(vx: &mut [f32], vy: &mut [f32], i: usize, log: Option<Log<'_>>) {
    vx[i] = 0.0;
    vy[i] = 0.0;
    if let Some((held, base)) = log {
        held.record(base + i);
    }
}

/// One point's commit from its position `p`, displacement `d` and the residual `r` that
/// prediction folded in: the new position, velocity and residual (x, y, vx, vy, rx, ry),
/// and whether the sums are finite.
#[inline(always)]
fn committed<const FLUSH: bool>(p: [f32; 2], d: [f32; 2], r: [f32; 2], h: f32) -> ([f32; 6], bool) {
    let (nx, ex) = two_sum(p[0], d[0]);
    let (ny, ey) = two_sum(p[1], d[1]);
    let ok = nx.is_finite() & ny.is_finite() & ex.is_finite() & ey.is_finite();
    let f = flush::<FLUSH>;
    // Divide, not multiply by 1 / h: h * fl(1 / h) is not 1, and the round trip
    // v -> v h -> v would then drift by the same factor every substep.
    let v = [(d[0] - r[0]) / h, (d[1] - r[1]) / h];
    ([f(nx), f(ny), f(v[0]), f(v[1]), f(ex), f(ey)], ok)
}

/// With `FLUSH`, `v` if it is at least [`TINY`] in magnitude and 0 if not; without, `v`.
#[inline(always)]
fn flush<const FLUSH: bool>(v: f32) -> f32 {
    if FLUSH && v.abs() < TINY { 0.0 } else { v }
}

/// Below this many points per thread, integration stays on one thread: the fork and join
/// would cost more than the work.
#[cfg(feature = "parallel")]
pub const PARALLEL_MIN_POINTS: usize = 8 * 1024;

/// Runs `work` on `threads` contiguous parts of the slices (with the index of each part's
/// first point, counting the slices' first as `at`), in parallel (rayon::join,
/// recursively, so nothing is allocated), or on the whole when the parts would be small.
#[cfg(feature = "parallel")]
fn in_parts(
    s: PointSlicesMut<'_>,
    at: usize,
    threads: u32,
    work: &(impl Fn(PointSlicesMut<'_>, usize) + Sync),
) {
    let n = s.len();
    if threads <= 1 || n < 2 * PARALLEL_MIN_POINTS {
        work(s, at);
        return;
    }
    let left_threads = threads / 2;
    let mid = n * left_threads as usize / threads as usize;
    let (left, right) = s.split_at(mid);
    rayon::join(
        || in_parts(left, at, left_threads, work),
        || in_parts(right, at + mid, threads - left_threads, work),
    );
}

/// Below this magnitude (2^-60, about 8.7e-19) [`commit_flush`] sets a position, velocity
/// or residual to zero.
pub const TINY: f32 = 1.0 / 1_152_921_504_606_846_976.0;

/// Knuth's two-sum: `a + b = s + e` exactly, with `s` the rounded sum.
#[inline(always)]
fn two_sum(a: f32, b: f32) -> (f32, f32) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec2;
    use crate::points::{Point, Points};

    fn fall(dts: &[f32]) -> (Vec2, Vec2, f64) {
        let mut p = Points::new();
        p.add(Point::new(vec2(1.0, 10.0)).with_velocity(vec2(2.0, 3.0)))
            .unwrap();
        let g = vec2(0.0, -9.81);
        let mut h_prev = 0.0;
        let mut t = 0.0f64;
        for &h in dts {
            predict(&mut p, h, h_prev, g, Damping::NONE);
            commit(&mut p, h);
            h_prev = h;
            t += h as f64;
        }
        (p.position(0).unwrap(), p.velocity(0).unwrap(), t)
    }

    #[test]
    fn free_fall_is_exact_for_varying_steps() {
        let dts: Vec<f32> = (0..240)
            .map(|k| [1.0 / 60.0, 1.0 / 144.0, 1.0 / 30.0][k % 3])
            .collect();
        let (x, _, t) = fall(&dts);
        let ex = 1.0 + 2.0 * t;
        let ey = 10.0 + 3.0 * t - 0.5 * 9.81 * t * t;
        assert!(
            (x.x as f64 - ex).abs() < 2e-5 * ex.abs().max(1.0),
            "{} vs {ex}",
            x.x
        );
        assert!(
            (x.y as f64 - ey).abs() < 2e-5 * ey.abs().max(1.0),
            "{} vs {ey}",
            x.y
        );
    }

    #[test]
    fn pinned_points_move_only_by_their_own_velocity() {
        let mut p = Points::new();
        p.add(
            Point::new(vec2(0.0, 0.0))
                .pinned()
                .with_velocity(vec2(1.0, 0.0)),
        )
        .unwrap();
        p.apply_force(0, vec2(100.0, 100.0)).unwrap();
        for _ in 0..10 {
            predict(
                &mut p,
                0.1,
                0.1,
                vec2(0.0, -9.81),
                Damping::from_rate(5.0).unwrap(),
            );
            commit(&mut p, 0.1);
        }
        let x = p.position(0).unwrap();
        assert!((x.x - 1.0).abs() < 1e-5 && x.y == 0.0, "{x:?}");
        assert_eq!(p.velocity(0), Some(vec2(1.0, 0.0)));
    }

    #[test]
    fn non_finite_displacements_are_not_committed() {
        let mut p = Points::new();
        p.add(Point::new(vec2(3.0, 4.0)).with_velocity(vec2(1.0, 1.0)))
            .unwrap();
        predict(&mut p, 0.01, 0.01, Vec2::zeros(), Damping::NONE);
        p.slices_mut().vx[0] = f32::NAN;
        assert_eq!(commit(&mut p, 0.01), 1);
        assert_eq!(p.position(0), Some(vec2(3.0, 4.0)));
        assert_eq!(p.velocity(0), Some(Vec2::zeros()));
    }

    /// 300 points in varied states, some of them tiny enough to flush.
    fn varied() -> Points {
        let mut p = Points::new();
        for i in 0..300 {
            let t = i as f32;
            let scale = if i % 5 == 0 { 1e-20 } else { 1.0 };
            let point = Point::new(vec2(t.sin() * 7.0 * scale, t.cos() * 3.0))
                .with_velocity(vec2((t * 0.37).cos() * scale, (t * 0.11).sin()));
            p.add(if i % 9 == 0 { point.pinned() } else { point })
                .unwrap();
        }
        predict(&mut p, 0.01, 0.01, vec2(0.5, -9.81), Damping::SEED);
        p
    }

    fn bits(p: &Points) -> Vec<u32> {
        let s = p.slices();
        [s.x, s.y, s.vx, s.vy, s.rx, s.ry]
            .iter()
            .flat_map(|v| v.iter().map(|x| x.to_bits()))
            .collect()
    }

    #[test]
    fn a_non_finite_point_leaves_the_rest_of_its_block_committed_as_usual() {
        for bad in [0, 77, 127, 128, 299] {
            let (mut clean, mut poisoned) = (varied(), varied());
            poisoned.slices_mut().vy[bad] = f32::INFINITY;
            let before = poisoned.position(bad).unwrap();
            commit(&mut clean, 0.01);
            assert_eq!(commit(&mut poisoned, 0.01), 1);
            assert_eq!(poisoned.position(bad), Some(before));
            assert_eq!(poisoned.velocity(bad), Some(Vec2::zeros()));
            // Every other point as in the clean commit.
            let (c, q) = (clean.slices(), poisoned.slices());
            for i in (0..300).filter(|&i| i != bad) {
                for (u, v) in [(c.x, q.x), (c.y, q.y), (c.vx, q.vx), (c.vy, q.vy)] {
                    assert_eq!(u[i].to_bits(), v[i].to_bits(), "point {i}, bad {bad}");
                }
            }
        }
    }

    #[test]
    fn commit_predict_gives_the_bits_of_a_commit_then_a_prediction() {
        let (g, damping) = (vec2(0.5, -9.81), Damping::SEED);
        for (poisoned, forces) in [
            (None, true),
            (Some(3), true),
            (Some(260), true),
            (None, false),
        ] {
            let (mut together, mut apart) = (varied(), varied());
            for p in [&mut together, &mut apart] {
                if forces {
                    p.apply_force(17, vec2(2.0, -1.0)).unwrap();
                }
                if let Some(i) = poisoned {
                    p.slices_mut().vx[i] = f32::NAN;
                }
            }
            // Without forces, the prediction that reads none.
            let next = NextSubstep {
                h: 0.008,
                gravity: g,
                damping,
                forces,
            };
            let repaired = commit_predict(&mut together, 0.01, next);
            assert_eq!(repaired, commit(&mut apart, 0.01));
            predict(&mut apart, 0.008, 0.01, g, damping);
            assert_eq!(bits(&together), bits(&apart), "poisoned {poisoned:?}");
        }
    }

    #[test]
    fn the_point_by_point_commit_gives_the_block_commits_bits() {
        for flush in [false, true] {
            let (mut blocks, mut one_by_one) = (varied(), varied());
            let repaired = if flush {
                commit_flush(&mut blocks, 0.01)
            } else {
                commit(&mut blocks, 0.01)
            };
            assert_eq!(repaired, 0);
            let s = one_by_one.slices_mut();
            let slices = [s.x, s.y, s.vx, s.vy, s.rx, s.ry];
            if flush {
                repair_block::<true>(slices, 0.01, None);
            } else {
                repair_block::<false>(slices, 0.01, None);
            }
            assert_eq!(bits(&blocks), bits(&one_by_one), "flush {flush}");
            // Point 45 is pinned and near the origin: the flush takes its x to zero.
            assert_eq!(blocks.position(45).unwrap().x == 0.0, flush);
        }
    }

    /// The first `n` points of `varied()`, in a storage of their own.
    fn first(n: usize) -> Points {
        let all = varied();
        let s = all.slices();
        let mut p = Points::new();
        for i in 0..n {
            p.add(Point::new(vec2(s.x[i], s.y[i])).with_mass(1.0))
                .unwrap();
        }
        let d = p.slices_mut();
        for i in 0..n {
            (d.vx[i], d.vy[i], d.rx[i], d.ry[i]) = (s.vx[i], s.vy[i], s.rx[i], s.ry[i]);
            (d.inv_mass[i], d.fx[i], d.fy[i]) = (s.inv_mass[i], 0.3 * i as f32, -0.2);
        }
        p
    }

    #[test]
    fn a_few_points_integrate_one_at_a_time_with_the_bits_of_the_block_loops() {
        // Below FEW_POINTS a storage goes point by point; the same points at the front of
        // a larger one go through the blocks.
        let n = FEW_POINTS - 1;
        for (flush, forces, bad) in [
            (false, false, None),
            (true, true, None),
            (false, true, Some(3)),
        ] {
            let (mut few, mut many) = (first(n), first(3 * FEW_POINTS));
            if let Some(b) = bad {
                few.slices_mut().vx[b] = f32::NAN;
                many.slices_mut().vx[b] = f32::NAN;
            }
            let next = NextSubstep {
                h: 0.004,
                gravity: vec2(0.5, -9.81),
                damping: Damping::SEED,
                forces,
            };
            let (r_few, r_many) = if flush {
                (commit_flush(&mut few, 0.01), commit_flush(&mut many, 0.01))
            } else {
                (
                    commit_predict(&mut few, 0.01, next),
                    commit_predict(&mut many, 0.01, next),
                )
            };
            assert_eq!(
                (r_few, r_many),
                (bad.map_or(0, |_| 1), bad.map_or(0, |_| 1))
            );
            predict(&mut few, 0.004, 0.01, next.gravity, next.damping);
            predict(&mut many, 0.004, 0.01, next.gravity, next.damping);
            let (a, b) = (bits(&few), bits(&first_of(&many, n)));
            assert_eq!(a, b, "flush {flush}, forces {forces}, bad {bad:?}");
        }
    }

    /// The first `n` points of `p`, as `bits` reads them.
    fn first_of(p: &Points, n: usize) -> Points {
        let s = p.slices();
        let mut q = Points::new();
        for _ in 0..n {
            q.add(Point::new(vec2(0.0, 0.0))).unwrap();
        }
        let d = q.slices_mut();
        for i in 0..n {
            (d.x[i], d.y[i], d.vx[i], d.vy[i], d.rx[i], d.ry[i]) =
                (s.x[i], s.y[i], s.vx[i], s.vy[i], s.rx[i], s.ry[i]);
        }
        q
    }
}

#[cfg(test)]
mod precision {
    use super::*;

    #[test]
    fn two_sum_is_exact() {
        for (a, b) in [
            (1000.0f32, 1e-5f32),
            (1e-5, 1000.0),
            (1.0, -1.0 + 1e-7),
            (3.0e38, 3.0e38),
        ] {
            let (s, e) = two_sum(a, b);
            if s.is_finite() {
                assert_eq!(s as f64 + e as f64, a as f64 + b as f64, "{a} + {b}");
            }
        }
    }
}

#[cfg(test)]
mod subnormals {
    use super::*;
    use crate::math::vec2;
    use crate::points::{Point, Points};

    #[test]
    fn a_point_at_rest_near_the_origin_holds_nothing_whose_square_underflows() {
        let mut p = Points::new();
        p.add(Point::new(vec2(1e-30, -1e-30)).with_velocity(vec2(1e-30, 2e-30)))
            .unwrap();
        let damping = Damping::from_rate(20.0).unwrap();
        let h = 1.0 / 60.0;
        for _ in 0..600 {
            // A substep whose commit flushes, as every 16th step of a world ends.
            predict(&mut p, h, h, Vec2::zeros(), damping);
            commit_flush(&mut p, h);
            let s = p.slices();
            for v in [s.x[0], s.y[0], s.vx[0], s.vy[0], s.rx[0], s.ry[0]] {
                // Nothing whose square would underflow.
                assert!(v == 0.0 || (v * v).is_normal(), "{v:e}");
            }
        }
        // Everything started below 1e-18: the first commit set it to exactly zero, and
        // zero stays zero.
        assert_eq!(p.velocity(0), Some(Vec2::zeros()));
        assert_eq!(p.position(0), Some(Vec2::zeros()));
    }
}
