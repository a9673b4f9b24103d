//! The yardstick: the fastest single-thread distance-projection sweep we can write for the
//! cloth's constraints — flat arrays of absolute positions, no abstraction, no precision
//! bookkeeping, colour by colour over runs of consecutive points, vectorised (AVX2 and FMA
//! when the CPU has them). The engine's own sweep is printed beside it: the gap is what
//! verlet's generality and its far-from-the-origin precision cost.

#![allow(dead_code)]

/// A run: constraints `k in 0..len` between points `a0 + k` and `b0 + k`.
struct Run {
    slot: usize,
    len: usize,
    a0: usize,
    b0: usize,
}

/// An `n` x `n` cloth in the layout of `verlet::scene::cloth` (per row: even columns, then
/// odd ones), with its links as four colours of runs.
pub struct Yardstick {
    px: Vec<f32>,
    py: Vec<f32>,
    w: Vec<f32>,
    rest: Vec<f32>,
    compliance: Vec<f32>,
    lambda: Vec<f32>,
    runs: Vec<Run>,
    inv_dt2: f32,
}

impl Yardstick {
    pub fn cloth(n: usize) -> Self {
        let half = n.div_ceil(2);
        let at = |r: usize, c: usize| {
            r * n
                + if c.is_multiple_of(2) {
                    c / 2
                } else {
                    half + c / 2
                }
        };
        let (mut px, mut py, mut w) = (vec![0.0; n * n], vec![0.0; n * n], vec![100.0; n * n]);
        for r in 0..n {
            for c in 0..n {
                let i = at(r, c);
                (px[i], py[i]) = (c as f32 * 0.05, -(r as f32) * 0.05);
                if r == 0 {
                    w[i] = 0.0;
                }
            }
        }
        let mut runs = Vec::new();
        let mut slot = 0;
        let mut push = |len: usize, a0: usize, b0: usize| {
            runs.push(Run { slot, len, a0, b0 });
            slot += len;
        };
        for r in 0..n {
            push(n / 2, at(r, 0), at(r, 1));
        }
        for r in 0..n {
            push((n - 1) / 2, at(r, 2), at(r, 1));
        }
        for r in (0..n - 1).step_by(2) {
            push(n, r * n, (r + 1) * n);
        }
        for r in (1..n - 1).step_by(2) {
            push(n, r * n, (r + 1) * n);
        }
        let m = slot;
        Yardstick {
            px,
            py,
            w,
            rest: vec![0.05; m],
            compliance: vec![0.0; m],
            lambda: vec![0.0; m],
            runs,
            inv_dt2: 3600.0,
        }
    }

    /// Projections per sweep.
    pub fn len(&self) -> usize {
        self.rest.len()
    }

    /// Sags the free points by `dy`, to give the sweep something to correct.
    pub fn sag(&mut self, dy: f32) {
        for (y, &w) in self.py.iter_mut().zip(&self.w) {
            if w > 0.0 {
                *y -= dy;
            }
        }
    }

    /// One XPBD sweep, 4 wide (SSE2), without fused multiply-adds.
    pub fn sweep_scalar(&mut self) {
        self.sweep::<false, false>();
    }

    /// One XPBD sweep, 8 wide with fused multiply-adds where the CPU has AVX2 and FMA.
    pub fn sweep_vector(&mut self) {
        self.sweep_fastest::<false>();
    }

    /// One sweep that knows what the cloth's links have in common: one rest length, rigid,
    /// no forces wanted. No per-link arrays at all; 8 wide with fused multiply-adds where
    /// the CPU has AVX2 and FMA.
    pub fn sweep_lean(&mut self) {
        self.sweep_fastest::<true>();
    }

    /// The sweep, `LEAN` or not, on the fastest instruction set the CPU has.
    fn sweep_fastest<const LEAN: bool>(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: AVX2 and FMA were detected.
            unsafe { self.sweep_avx2::<LEAN>() };
            return;
        }
        self.sweep::<LEAN, false>();
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sweep_avx2<const LEAN: bool>(&mut self) {
        self.sweep::<LEAN, true>();
    }

    #[inline(always)]
    fn sweep<const LEAN: bool, const FUSED: bool>(&mut self) {
        for k in 0..self.runs.len() {
            if LEAN {
                self.lean::<FUSED>(k);
            } else {
                self.run::<FUSED>(k);
            }
        }
    }

    #[inline(always)]
    fn lean<const FUSED: bool>(&mut self, k: usize) {
        let Run { len, a0, b0, .. } = self.runs[k];
        let rest = self.rest[0];
        let (xa, xb, ya, yb) = run_ends(&mut self.px, &mut self.py, a0, b0, len);
        let (wa, wb) = (&self.w[a0..a0 + len], &self.w[b0..b0 + len]);
        for k in 0..len {
            let (ex, ey) = (xb[k] - xa[k], yb[k] - ya[k]);
            let l = length::<FUSED>(ex, ey);
            let den = (wa[k] + wb[k]) * l;
            let q = (rest - l) / den;
            let s = if den > 0.0 { q } else { 0.0 };
            let (cx, cy) = (ex * s, ey * s);
            move_ends::<FUSED>(
                [wa[k], wb[k]],
                [cx, cy],
                [&mut xa[k], &mut ya[k]],
                [&mut xb[k], &mut yb[k]],
            );
        }
    }

    #[inline(always)]
    fn run<const FUSED: bool>(&mut self, k: usize) {
        let Run { slot, len, a0, b0 } = self.runs[k];
        let (xa, xb, ya, yb) = run_ends(&mut self.px, &mut self.py, a0, b0, len);
        let (wa, wb) = (&self.w[a0..a0 + len], &self.w[b0..b0 + len]);
        let rest = &self.rest[slot..slot + len];
        let compliance = &self.compliance[slot..slot + len];
        let lambda = &mut self.lambda[slot..slot + len];
        for k in 0..len {
            let (ex, ey) = (xb[k] - xa[k], yb[k] - ya[k]);
            let l = length::<FUSED>(ex, ey);
            let alpha = compliance[k] * self.inv_dt2;
            let num = (rest[k] - alpha * lambda[k]) - l;
            let den = (wa[k] + wb[k] + alpha) * l;
            let q = num / den;
            let s = if den > 0.0 { q } else { 0.0 };
            lambda[k] += s * l;
            let (cx, cy) = (ex * s, ey * s);
            move_ends::<FUSED>(
                [wa[k], wb[k]],
                [cx, cy],
                [&mut xa[k], &mut ya[k]],
                [&mut xb[k], &mut yb[k]],
            );
        }
    }
}

/// `|(ex, ey)|`, with one fused multiply-add when `FUSED`.
#[inline(always)]
fn length<const FUSED: bool>(ex: f32, ey: f32) -> f32 {
    if FUSED {
        ex.mul_add(ex, ey * ey).sqrt()
    } else {
        (ex * ex + ey * ey).sqrt()
    }
}

/// Moves end `a` by `-w_a c` and end `b` by `+w_b c`, fused when `FUSED`.
#[inline(always)]
fn move_ends<const FUSED: bool>(
    [wa, wb]: [f32; 2],
    c: [f32; 2],
    a: [&mut f32; 2],
    b: [&mut f32; 2],
) {
    for ((pa, pb), c) in a.into_iter().zip(b).zip(c) {
        if FUSED {
            *pa = (-wa).mul_add(c, *pa);
            *pb = wb.mul_add(c, *pb);
        } else {
            *pa -= wa * c;
            *pb += wb * c;
        }
    }
}

/// The `a` and `b` ends of a run of `len` links whose points start at `a0` and `b0`, as
/// disjoint slices of the x and y coordinates: `(xa, xb, ya, yb)`.
#[inline(always)]
fn run_ends<'p>(
    px: &'p mut [f32],
    py: &'p mut [f32],
    a0: usize,
    b0: usize,
    len: usize,
) -> (&'p mut [f32], &'p mut [f32], &'p mut [f32], &'p mut [f32]) {
    let (lo, hi) = (a0.min(b0), a0.max(b0));
    let (xl, xh) = px.split_at_mut(hi);
    let (yl, yh) = py.split_at_mut(hi);
    let (xlo, xhi, ylo, yhi) = (
        &mut xl[lo..lo + len],
        &mut xh[..len],
        &mut yl[lo..lo + len],
        &mut yh[..len],
    );
    if a0 < b0 {
        (xlo, xhi, ylo, yhi)
    } else {
        (xhi, xlo, yhi, ylo)
    }
}
