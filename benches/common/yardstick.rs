//! The yardstick: the fastest single-thread distance-projection sweep we can write for the
//! cloth's constraints — flat arrays of absolute positions, no abstraction, no precision
//! bookkeeping, colour by colour over runs of consecutive points, vectorised (AVX2 and FMA
//! when the CPU has them). The engine's own sweep is printed beside it: the gap is what
//! verlet's generality and its far-from-the-origin precision cost.

#![allow(dead_code)]

/// A run: constraints `k in 0..len` between points `a0 + k` and `b0 + k`.
#[derive(Clone)]
struct Run {
    slot: usize,
    len: usize,
    a0: usize,
    b0: usize,
}

/// An `n` x `n` cloth in the layout of `verlet::scene::cloth` (per row: even columns, then
/// odd ones), with its links as four colours of runs.
#[derive(Clone)]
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

    /// Whether the fastest sweeps (lean and general) give the same bits as the portable
    /// fused loop, a few sweeps from the same start: the check that the intrinsics do
    /// the arithmetic they claim to.
    pub fn vector_matches_portable(n: usize) -> bool {
        let start = {
            let mut y = Self::cloth(n);
            y.sag(1e-4);
            y
        };
        let (mut fast, mut slow) = (start.clone(), start.clone());
        for _ in 0..3 {
            fast.sweep_fastest::<true>();
            fast.sweep_fastest::<false>();
            slow.sweep::<true, true>();
            slow.sweep::<false, true>();
        }
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        bits(&fast.px) == bits(&slow.px)
            && bits(&fast.py) == bits(&slow.py)
            && bits(&fast.lambda) == bits(&slow.lambda)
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

    /// The sweep in AVX2 and FMA intrinsics: blocks of 8 links, then one of 4, then the
    /// last few one by one. Left to the compiler, a run's loop vectorises 8 wide and leaves
    /// up to 7 links to a scalar tail, which the short runs of a small cloth feel.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sweep_avx2<const LEAN: bool>(&mut self) {
        for k in 0..self.runs.len() {
            let Run { slot, len, a0, b0 } = self.runs[k];
            let (xa, xb, ya, yb) = run_ends(&mut self.px, &mut self.py, a0, b0, len);
            let (wa, wb) = (&self.w[a0..a0 + len], &self.w[b0..b0 + len]);
            let (rest, compliance) = (
                &self.rest[slot..slot + len],
                &self.compliance[slot..slot + len],
            );
            let lambda = &mut self.lambda[slot..slot + len];
            let lanes = simd::Lanes {
                w: [wa.as_ptr(), wb.as_ptr()],
                x: [xa.as_mut_ptr(), xb.as_mut_ptr()],
                y: [ya.as_mut_ptr(), yb.as_mut_ptr()],
                rest: rest.as_ptr(),
                compliance: compliance.as_ptr(),
                lambda: lambda.as_mut_ptr(),
                inv_dt2: self.inv_dt2,
            };
            let mut j = 0;
            // SAFETY: AVX2 and FMA are present, and every block lies inside the run.
            unsafe {
                while j + 8 <= len {
                    simd::w8::project::<LEAN>(&lanes, j);
                    j += 8;
                }
                if j + 4 <= len {
                    simd::w4::project::<LEAN>(&lanes, j);
                    j += 4;
                }
            }
            let (xa, xb, ya, yb) = (&mut xa[j..], &mut xb[j..], &mut ya[j..], &mut yb[j..]);
            let (wa, wb) = (&wa[j..], &wb[j..]);
            // A lean run reads its one rest length from the run's first link.
            let p = if LEAN {
                (rest, &compliance[..0], &mut lambda[..0])
            } else {
                (&rest[j..], &compliance[j..], &mut lambda[j..])
            };
            run_block::<true, LEAN>(p, self.inv_dt2, [wa, wb], xa, xb, ya, yb);
        }
    }

    #[inline(always)]
    fn sweep<const LEAN: bool, const FUSED: bool>(&mut self) {
        for k in 0..self.runs.len() {
            let Run { slot, len, a0, b0 } = self.runs[k];
            let (xa, xb, ya, yb) = run_ends(&mut self.px, &mut self.py, a0, b0, len);
            let (wa, wb) = (&self.w[a0..a0 + len], &self.w[b0..b0 + len]);
            let rest = &self.rest[slot..slot + len];
            let compliance = &self.compliance[slot..slot + len];
            let lambda = &mut self.lambda[slot..slot + len];
            let p = (rest, compliance, lambda);
            run_block::<FUSED, LEAN>(p, self.inv_dt2, [wa, wb], xa, xb, ya, yb);
        }
    }
}

/// A stretch of a run. `LEAN`: rigid links of one rest length, `rest[0]`, and neither
/// compliances nor multipliers read; otherwise per-link rest lengths and compliances, and
/// multipliers kept. The written slices come in as arguments of their own, so the compiler
/// knows they do not overlap and vectorises.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_block<const FUSED: bool, const LEAN: bool>(
    (rest, compliance, lambda): (&[f32], &[f32], &mut [f32]),
    inv_dt2: f32,
    [wa, wb]: [&[f32]; 2],
    xa: &mut [f32],
    xb: &mut [f32],
    ya: &mut [f32],
    yb: &mut [f32],
) {
    let n = xa.len();
    let (xb, ya, yb, wa, wb) = (&mut xb[..n], &mut ya[..n], &mut yb[..n], &wa[..n], &wb[..n]);
    let rest0 = if LEAN { rest[0] } else { 0.0 };
    let (rest, compliance) = if LEAN {
        (&rest[..0], &compliance[..0])
    } else {
        (&rest[..n], &compliance[..n])
    };
    let lambda = if LEAN { lambda } else { &mut lambda[..n] };
    for k in 0..n {
        let (ex, ey) = (xb[k] - xa[k], yb[k] - ya[k]);
        let l = length::<FUSED>(ex, ey);
        let (num, den) = if LEAN {
            (rest0 - l, (wa[k] + wb[k]) * l)
        } else {
            let alpha = compliance[k] * inv_dt2;
            (
                (rest[k] - alpha * lambda[k]) - l,
                (wa[k] + wb[k] + alpha) * l,
            )
        };
        let q = num / den;
        let s = if den > 0.0 { q } else { 0.0 };
        if !LEAN {
            lambda[k] += s * l;
        }
        let (cx, cy) = (ex * s, ey * s);
        move_ends::<FUSED>(
            [wa[k], wb[k]],
            [cx, cy],
            [&mut xa[k], &mut ya[k]],
            [&mut xb[k], &mut yb[k]],
        );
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

/// The vector bodies of the AVX2 sweep, written once over the lane type: `w8` is 8 wide
/// (`__m256`), `w4` 4 wide (`__m128`). Each does, lane by lane, exactly the arithmetic of
/// `run_block` with fused multiply-adds.
#[cfg(target_arch = "x86_64")]
mod simd {
    /// Pointers to the first link of a run: its ends' inverse masses and coordinates, and
    /// its per-link parameters.
    pub struct Lanes {
        pub w: [*const f32; 2],
        pub x: [*mut f32; 2],
        pub y: [*mut f32; 2],
        pub rest: *const f32,
        pub compliance: *const f32,
        pub lambda: *mut f32,
        pub inv_dt2: f32,
    }

    macro_rules! project {
        () => {
            /// Projects the links `k..k + lanes` of the run; `LEAN` reads one rest length
            /// and no compliance or multipliers.
            ///
            /// # Safety
            /// AVX2 and FMA are present, and links `k..k + lanes` lie inside the run.
            #[target_feature(enable = "avx2,fma")]
            pub unsafe fn project<const LEAN: bool>(r: &super::Lanes, k: usize) {
                unsafe {
                    let (xa, xb) = (r.x[0].add(k), r.x[1].add(k));
                    let (ya, yb) = (r.y[0].add(k), r.y[1].add(k));
                    let (wa, wb) = (load(r.w[0].add(k)), load(r.w[1].add(k)));
                    let (pxa, pxb, pya, pyb) = (load(xa), load(xb), load(ya), load(yb));
                    let (ex, ey) = (sub(pxb, pxa), sub(pyb, pya));
                    let l = sqrt(fmadd(ex, ex, mul(ey, ey)));
                    let rest = if LEAN {
                        set1(*r.rest)
                    } else {
                        load(r.rest.add(k))
                    };
                    let (num, den) = if LEAN {
                        (sub(rest, l), mul(add(wa, wb), l))
                    } else {
                        let alpha = mul(load(r.compliance.add(k)), set1(r.inv_dt2));
                        let lambda = load(r.lambda.add(k));
                        let num = sub(sub(rest, mul(alpha, lambda)), l);
                        (num, mul(add(add(wa, wb), alpha), l))
                    };
                    let s = and(div(num, den), gt(den, zero()));
                    if !LEAN {
                        let lambda = r.lambda.add(k);
                        store(lambda, add(load(lambda), mul(s, l)));
                    }
                    let (cx, cy) = (mul(ex, s), mul(ey, s));
                    store(xa, fnmadd(wa, cx, pxa));
                    store(ya, fnmadd(wa, cy, pya));
                    store(xb, fmadd(wb, cx, pxb));
                    store(yb, fmadd(wb, cy, pyb));
                }
            }
        };
    }

    pub mod w8 {
        use std::arch::x86_64::{
            __m256, _CMP_GT_OQ, _mm256_add_ps as add, _mm256_and_ps as and, _mm256_cmp_ps,
            _mm256_div_ps as div, _mm256_fmadd_ps as fmadd, _mm256_fnmadd_ps as fnmadd,
            _mm256_loadu_ps as load, _mm256_mul_ps as mul, _mm256_set1_ps as set1,
            _mm256_setzero_ps as zero, _mm256_sqrt_ps as sqrt, _mm256_storeu_ps as store,
            _mm256_sub_ps as sub,
        };

        /// `a > b` lane by lane, all ones where true.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        fn gt(a: __m256, b: __m256) -> __m256 {
            _mm256_cmp_ps::<_CMP_GT_OQ>(a, b)
        }

        project!();
    }

    pub mod w4 {
        use std::arch::x86_64::{
            __m128, _mm_add_ps as add, _mm_and_ps as and, _mm_cmpgt_ps, _mm_div_ps as div,
            _mm_fmadd_ps as fmadd, _mm_fnmadd_ps as fnmadd, _mm_loadu_ps as load,
            _mm_mul_ps as mul, _mm_set1_ps as set1, _mm_setzero_ps as zero, _mm_sqrt_ps as sqrt,
            _mm_storeu_ps as store, _mm_sub_ps as sub,
        };

        /// `a > b` lane by lane, all ones where true.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        fn gt(a: __m128, b: __m128) -> __m128 {
            _mm_cmpgt_ps(a, b)
        }

        project!();
    }
}
