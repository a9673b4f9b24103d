//! A growable `f32` array whose first element sits on a 64-byte cache line.
//!
//! The point storage keeps its ten arrays as columns, and the coloured distance solver its
//! per-link arrays. Where each array starts within its cache line is otherwise up to the
//! allocator, and it matters: the solver streams the same run of indices through several
//! arrays at once, and on the AMD EPYC of docs/PERFORMANCE.md a 1024 x 1024 cloth stepped
//! 20 % slower when the allocator had placed its arrays 16 bytes out of step with one
//! another (as a heap reused after freeing a smaller world does) than when all started on
//! a line. A stage that keeps its own arrays of floats can use columns for the same
//! reason.
//!
//! ```
//! use verlet_core::column::Column;
//! let mut c: Column = (0..5).map(|k| k as f32).collect();
//! c.push(5.0);
//! assert_eq!(&c[4..], &[4.0, 5.0]);
//! assert_eq!(c.as_ptr() as usize % 64, 0);
//! ```

use std::ops::{Deref, DerefMut};

/// One cache line of floats.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
struct Line([f32; LANES]);

/// Floats per cache line.
const LANES: usize = 16;

/// A growable `f32` array aligned to a cache line; it derefs to `[f32]`.
#[derive(Clone, Debug, Default)]
pub struct Column {
    lines: Vec<Line>,
    len: usize,
}

impl Column {
    /// An empty column with room for `n` floats.
    pub fn with_capacity(n: usize) -> Self {
        Column {
            lines: Vec::with_capacity(n.div_ceil(LANES)),
            len: 0,
        }
    }

    /// `n` zeros.
    pub fn zeros(n: usize) -> Self {
        Column {
            lines: vec![Line([0.0; LANES]); n.div_ceil(LANES)],
            len: n,
        }
    }

    /// Room for `additional` more floats.
    pub fn reserve(&mut self, additional: usize) {
        let lines = (self.len + additional).div_ceil(LANES);
        self.lines.reserve(lines.saturating_sub(self.lines.len()));
    }

    /// Reserves room for `additional` more floats, or says the allocator refused.
    pub fn try_reserve(
        &mut self,
        additional: usize,
    ) -> Result<(), std::collections::TryReserveError> {
        let lines = self.len.saturating_add(additional).div_ceil(LANES);
        self.lines
            .try_reserve(lines.saturating_sub(self.lines.len()))
    }

    /// Appends `v`.
    pub fn push(&mut self, v: f32) {
        let (line, lane) = (self.len / LANES, self.len % LANES);
        if line == self.lines.len() {
            self.lines.push(Line([0.0; LANES]));
        }
        self.lines[line].0[lane] = v;
        self.len += 1;
    }

    /// Keeps the first `len` floats.
    pub fn truncate(&mut self, len: usize) {
        if len < self.len {
            self.len = len;
            self.lines.truncate(len.div_ceil(LANES));
        }
    }
}

impl Deref for Column {
    type Target = [f32];

    #[inline]
    fn deref(&self) -> &[f32] {
        // SAFETY: a `Line` is 16 `f32`s with no padding (`repr(C)`, size 64), so the lines
        // are `16 * lines.len() >= len` contiguous, initialised floats.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast::<f32>(), self.len) }
    }
}

impl DerefMut for Column {
    #[inline]
    fn deref_mut(&mut self) -> &mut [f32] {
        // SAFETY: as for `deref`, and the borrow is unique.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<f32>(), self.len) }
    }
}

impl FromIterator<f32> for Column {
    fn from_iter<I: IntoIterator<Item = f32>>(iter: I) -> Self {
        let iter = iter.into_iter();
        let mut c = Column::with_capacity(iter.size_hint().0);
        for v in iter {
            c.push(v);
        }
        c
    }
}

impl PartialEq for Column {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_starts_on_a_cache_line_and_holds_what_was_pushed() {
        let mut c = Column::with_capacity(3);
        for k in 0..100 {
            c.push(k as f32);
            assert_eq!(c.as_ptr() as usize % 64, 0);
        }
        assert_eq!(c.len(), 100);
        assert!(c.iter().enumerate().all(|(k, &v)| v == k as f32));
        c.truncate(17);
        c[16] = -1.0;
        assert_eq!(&c[15..], &[15.0, -1.0]);
        c.push(5.0);
        assert_eq!(c.len(), 18);
        assert_eq!(c[17], 5.0);
        let d = c.clone();
        assert_eq!(c, d);
        c.reserve(1000);
        assert_eq!(c, d);
        let z = Column::zeros(33);
        assert!(z.len() == 33 && z.iter().all(|&v| v == 0.0));
    }
}
