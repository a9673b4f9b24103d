//! The projection of one distance constraint, shared by every solver path so that they do
//! the same arithmetic in the same order.

use crate::distance::{MIN_LENGTH, SHAKE_MIN_COS};

/// Plain PBD.
pub(crate) const PBD: u8 = 0;
/// XPBD.
pub(crate) const XPBD: u8 = 1;
/// SHAKE.
pub(crate) const SHAKE: u8 = 2;

/// One projection: the arithmetic every path shares, in one order, so that runs, gathers
/// and threads give the same bits. `(ex, ey)` is `p_b - p_a`; `grad0` the start-of-substep
/// unit gradient (SHAKE only). One square root and one division: the Gauss-Seidel sweep is
/// a chain of dependent projections, and each division is ten cycles on it. Returns the change of the multiplier and the
/// correction (to subtract from `a`'s displacement and add to `b`'s, each times its
/// inverse mass).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn project<const MODE: u8, const RIGID: bool, const FUSED: bool>(
    ex: f32,
    ey: f32,
    wa: f32,
    wb: f32,
    rest: f32,
    compliance: f32,
    stiffness: f32,
    lambda: f32,
    grad0: [f32; 2],
    inv_dt2: f32,
) -> (f32, f32, f32) {
    let len = if FUSED {
        ex.mul_add(ex, ey * ey).sqrt()
    } else {
        (ex * ex + ey * ey).sqrt()
    };
    let wsum = wa + wb;
    // PBD has no compliance, and a rigid run none either: `0 * x` cannot be folded away
    // under IEEE rules, so those terms are left out at compile time, not multiplied by 0.
    let compliant = MODE != PBD && !RIGID;
    let alpha = if compliant { compliance * inv_dt2 } else { 0.0 };
    // `rest - alpha lambda` does not wait for the square root: one subtraction after it.
    let mut num = if compliant {
        (rest - alpha * lambda) - len
    } else {
        rest - len
    };
    if MODE == PBD {
        num *= stiffness;
    }
    // The correction direction: the current one, or for SHAKE the start-of-substep one
    // while the two still agree.
    let (mut nx, mut ny, mut cos) = (ex, ey, len);
    if MODE == SHAKE {
        let c0 = ex * grad0[0] + ey * grad0[1];
        let agree = c0 >= SHAKE_MIN_COS * len;
        nx = if agree { grad0[0] * len } else { ex };
        ny = if agree { grad0[1] * len } else { ey };
        cos = if agree { c0 } else { len };
    }
    // dl = num / (wsum cos / len + alpha) and the correction dl n / len, with one division.
    // Without SHAKE `cos` is `len`, and `(wsum + alpha) len` is one multiplication after
    // the square root instead of two and an addition.
    let den = if compliant && MODE != SHAKE {
        (wsum + alpha) * len
    } else if compliant {
        wsum * cos + alpha * len
    } else {
        wsum * cos
    };
    // `&`, not `&&`: a branch here would make the vectoriser mask the loads it guards.
    let usable = (len > MIN_LENGTH) & (wsum > 0.0);
    let q = num / den;
    let s = if usable { q } else { 0.0 };
    (s * len, nx * s, ny * s)
}
