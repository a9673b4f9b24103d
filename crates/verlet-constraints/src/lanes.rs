//! Four `f32` lanes, for kernels that run four independent problems side by side.
//!
//! Plain arrays with element-wise operations, aligned so that the compiler keeps each in
//! one vector register: every operation is the IEEE operation of each lane, so a lane
//! gives the bits the same arithmetic gives on one `f32`, on any target.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Four `f32` lanes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(16))]
pub(crate) struct F4(pub [f32; 4]);

/// Four lane masks, all bits set (true) or clear (false), to select between lanes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(C, align(16))]
pub(crate) struct M4(pub [u32; 4]);

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, other: F4) -> F4 {
                let (a, b) = (self.0, other.0);
                F4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        let a = self.0;
        F4([-a[0], -a[1], -a[2], -a[3]])
    }
}

impl F4 {
    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: f32) -> F4 {
        F4([v; 4])
    }

    /// The square root of each lane.
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        let a = self.0;
        F4([a[0].sqrt(), a[1].sqrt(), a[2].sqrt(), a[3].sqrt()])
    }

    /// The absolute value of each lane.
    #[inline(always)]
    pub fn abs(self) -> F4 {
        let a = self.0;
        F4([a[0].abs(), a[1].abs(), a[2].abs(), a[3].abs()])
    }

    /// The larger of each pair of lanes (`f32::max`).
    #[inline(always)]
    pub fn max(self, other: F4) -> F4 {
        let (a, b) = (self.0, other.0);
        F4([
            a[0].max(b[0]),
            a[1].max(b[1]),
            a[2].max(b[2]),
            a[3].max(b[3]),
        ])
    }

    /// Lanes where `self > other` (false where either is NaN).
    #[inline(always)]
    pub fn gt(self, other: F4) -> M4 {
        let (a, b) = (self.0, other.0);
        M4([
            mask(a[0] > b[0]),
            mask(a[1] > b[1]),
            mask(a[2] > b[2]),
            mask(a[3] > b[3]),
        ])
    }

    /// Lanes where `self <= other` (false where either is NaN).
    #[inline(always)]
    pub fn le(self, other: F4) -> M4 {
        let (a, b) = (self.0, other.0);
        M4([
            mask(a[0] <= b[0]),
            mask(a[1] <= b[1]),
            mask(a[2] <= b[2]),
            mask(a[3] <= b[3]),
        ])
    }

    /// `yes` in the lanes of `m`, `no` in the others.
    #[inline(always)]
    pub fn select(m: M4, yes: F4, no: F4) -> F4 {
        let pick = |l: usize| {
            let bits = (yes.0[l].to_bits() & m.0[l]) | (no.0[l].to_bits() & !m.0[l]);
            f32::from_bits(bits)
        };
        F4([pick(0), pick(1), pick(2), pick(3)])
    }
}

#[inline(always)]
fn mask(b: bool) -> u32 {
    if b { u32::MAX } else { 0 }
}

impl M4 {
    /// The mask of four flags.
    #[inline(always)]
    pub fn from_bools(b: [bool; 4]) -> M4 {
        M4([mask(b[0]), mask(b[1]), mask(b[2]), mask(b[3])])
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        (self.0[0] | self.0[1] | self.0[2] | self.0[3]) != 0
    }
}

impl BitAnd for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitand(self, other: M4) -> M4 {
        let (a, b) = (self.0, other.0);
        M4([a[0] & b[0], a[1] & b[1], a[2] & b[2], a[3] & b[3]])
    }
}

impl BitOr for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitor(self, other: M4) -> M4 {
        let (a, b) = (self.0, other.0);
        M4([a[0] | b[0], a[1] | b[1], a[2] | b[2], a[3] | b[3]])
    }
}

impl Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        let a = self.0;
        M4([!a[0], !a[1], !a[2], !a[3]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_the_scalar_operations() {
        let (a, b) = (F4([1.0, -2.0, 9.0, f32::NAN]), F4([3.0, 0.5, -1.0, 1.0]));
        assert_eq!((a + b).0[..3], [4.0, -1.5, 8.0]);
        assert_eq!((a / b).0[..3], [1.0 / 3.0, -4.0, -9.0]);
        assert_eq!(a.abs().sqrt().0[..3], [1.0, 2f32.sqrt(), 3.0]);
        assert_eq!(a.gt(b), M4::from_bools([false, false, true, false]));
        assert_eq!(a.le(b), M4::from_bools([true, true, false, false]));
        let picked = F4::select(a.gt(b), a, b);
        assert_eq!(picked.0, [3.0, 0.5, 9.0, 1.0]);
        assert!(!(!M4::from_bools([true; 4])).any());
        assert!((M4::from_bools([true, false, false, false]) | M4::default()).any());
    }
}
