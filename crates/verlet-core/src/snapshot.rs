//! The byte format of snapshots: what a [`Stage`](crate::Stage) writes of its state with
//! [`Stage::save_state`](crate::Stage::save_state) and reads back with
//! [`Stage::load_state`](crate::Stage::load_state).
//!
//! Values are little-endian; floats are written as their bits, so a state read back is the
//! state written, bit for bit. A list is its length then its items. A reader reads into
//! the receiver's own storage and refuses a list of another length than the receiver's:
//! a state restores onto a stage of the same structure, never resizes one.
//!
//! ```
//! use verlet_core::snapshot::{StateReader, StateWriter};
//!
//! let mut out = StateWriter::new();
//! out.f32s(&[1.0, -0.5]);
//! out.bools(&[true]);
//! let bytes = out.into_bytes();
//!
//! let (mut x, mut flag) = ([0.0f32; 2], [false]);
//! let mut input = StateReader::new(&bytes);
//! input.f32s_into("x", &mut x)?;
//! input.bools_into("flag", &mut flag)?;
//! input.finish("example")?;
//! assert_eq!((x, flag), ([1.0, -0.5], [true]));
//! // A list of the wrong length is refused.
//! let mut y = [0.0f32; 3];
//! assert!(StateReader::new(&bytes).f32s_into("y", &mut y).is_err());
//! # Ok::<(), verlet_core::CoreError>(())
//! ```

use crate::error::CoreError;
use crate::math::Vec2;

/// Writes a stage's state.
#[derive(Debug, Default, Clone)]
pub struct StateWriter {
    bytes: Vec<u8>,
}

impl StateWriter {
    /// An empty writer.
    pub fn new() -> Self {
        StateWriter::default()
    }

    /// The bytes written.
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }

    /// Forgets what was written, keeping the room.
    pub fn clear(&mut self) {
        self.bytes.clear();
    }

    /// The bytes written so far.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Writes a `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// Writes a `u32`.
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// Writes an `f32`'s bits.
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }

    /// Writes an `f64`'s bits.
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    /// Writes a `bool`.
    pub fn bool(&mut self, v: bool) {
        self.bytes.push(u8::from(v));
    }

    /// Writes a list of `f32`.
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(4 * v.len());
        v.iter().for_each(|&x| self.f32(x));
    }

    /// Writes a list of `u32`.
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(4 * v.len());
        v.iter().for_each(|&x| self.u32(x));
    }

    /// Writes a list of vectors.
    pub fn vec2s(&mut self, v: &[Vec2]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(8 * v.len());
        v.iter().for_each(|p| {
            self.f32(p.x);
            self.f32(p.y);
        });
    }

    /// Writes a list of `bool`.
    pub fn bools(&mut self, v: &[bool]) {
        self.u64(v.len() as u64);
        self.bytes.extend(v.iter().map(|&b| u8::from(b)));
    }

    /// Writes a block of bytes (another writer's, say).
    pub fn block(&mut self, v: &[u8]) {
        self.u64(v.len() as u64);
        self.bytes.extend_from_slice(v);
    }
}

/// Reads a stage's state back, refusing what does not fit the receiver.
#[derive(Debug, Clone)]
pub struct StateReader<'a> {
    bytes: &'a [u8],
}

/// `bytes` as bools into `out` (as long), refusing any byte but 0 and 1.
fn decode_bools(what: &str, bytes: &[u8], out: &mut [bool]) -> Result<(), CoreError> {
    for (x, &c) in out.iter_mut().zip(bytes) {
        *x = match c {
            0 => false,
            1 => true,
            _ => return Err(bad(what, format!("{c} is not a bool"))),
        };
    }
    Ok(())
}

fn bad(what: &str, why: impl std::fmt::Display) -> CoreError {
    CoreError::BadState {
        what: what.to_string(),
        why: why.to_string(),
    }
}

impl<'a> StateReader<'a> {
    /// A reader of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        StateReader { bytes }
    }

    /// Whether every byte was read.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Refuses bytes left over: a state longer than the receiver reads is not its state.
    pub fn finish(&self, what: &str) -> Result<(), CoreError> {
        if self.bytes.is_empty() {
            Ok(())
        } else {
            Err(bad(what, format!("{} bytes left over", self.bytes.len())))
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], CoreError> {
        if self.bytes.len() < n {
            return Err(bad(what, "the state ends early"));
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    /// Reads a `u64`.
    pub fn u64(&mut self, what: &str) -> Result<u64, CoreError> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes(b.try_into().unwrap_or_default()))
    }

    /// Reads a `u32`.
    pub fn u32(&mut self, what: &str) -> Result<u32, CoreError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes(b.try_into().unwrap_or_default()))
    }

    /// Reads an `f32`.
    pub fn f32(&mut self, what: &str) -> Result<f32, CoreError> {
        self.u32(what).map(f32::from_bits)
    }

    /// Reads an `f64`.
    pub fn f64(&mut self, what: &str) -> Result<f64, CoreError> {
        self.u64(what).map(f64::from_bits)
    }

    /// Reads a `bool`, refusing any byte but 0 and 1.
    pub fn bool(&mut self, what: &str) -> Result<bool, CoreError> {
        let mut v = [false];
        decode_bools(what, self.take(1, what)?, &mut v)?;
        Ok(v[0])
    }

    /// Reads a list's length, which must be `want`, and its `size`-byte items.
    fn list(&mut self, what: &str, want: usize, size: usize) -> Result<&'a [u8], CoreError> {
        let n = self.u64(what)?;
        if n != want as u64 {
            return Err(bad(
                what,
                format!("{n} items where the receiver has {want}: another structure"),
            ));
        }
        self.take(want * size, what)
    }

    /// Reads a list's length, at most `max`, and its `size`-byte items.
    fn list_upto(&mut self, what: &str, max: usize, size: usize) -> Result<&'a [u8], CoreError> {
        let n = self.u64(what)?;
        if n > max as u64 {
            return Err(bad(
                what,
                format!("{n} items, more than the {max} it may hold"),
            ));
        }
        let bytes = (n as usize)
            .checked_mul(size)
            .ok_or_else(|| bad(what, "the state ends early"))?;
        self.take(bytes, what)
    }

    /// Reads a list of `f32` into `out`, which must have its length.
    pub fn f32s_into(&mut self, what: &str, out: &mut [f32]) -> Result<(), CoreError> {
        let b = self.list(what, out.len(), 4)?;
        for (x, c) in out.iter_mut().zip(b.chunks_exact(4)) {
            *x = f32::from_bits(u32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        }
        Ok(())
    }

    /// Reads a list of `u32` into `out`, which must have its length.
    pub fn u32s_into(&mut self, what: &str, out: &mut [u32]) -> Result<(), CoreError> {
        let b = self.list(what, out.len(), 4)?;
        for (x, c) in out.iter_mut().zip(b.chunks_exact(4)) {
            *x = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Ok(())
    }

    /// Reads a list of `u32` that must equal `want`: the receiver's structure, checked.
    pub fn expect_u32s(&mut self, what: &str, want: &[u32]) -> Result<(), CoreError> {
        let b = self.list(what, want.len(), 4)?;
        let same = want
            .iter()
            .zip(b.chunks_exact(4))
            .all(|(&w, c)| w == u32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        if same {
            Ok(())
        } else {
            Err(bad(what, "differs from the receiver's: another structure"))
        }
    }

    /// Reads a list of vectors into `out`, which must have its length.
    pub fn vec2s_into(&mut self, what: &str, out: &mut [Vec2]) -> Result<(), CoreError> {
        let b = self.list(what, out.len(), 8)?;
        let f = |c: &[u8]| f32::from_bits(u32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        for (p, c) in out.iter_mut().zip(b.chunks_exact(8)) {
            *p = Vec2::new(f(&c[..4]), f(&c[4..]));
        }
        Ok(())
    }

    /// Reads a list of `bool` into `out`, which must have its length.
    pub fn bools_into(&mut self, what: &str, out: &mut [bool]) -> Result<(), CoreError> {
        let b = self.list(what, out.len(), 1)?;
        decode_bools(what, b, out)
    }

    /// Reads a list of at most `max` `u32` of any length into `out` (cleared first): a
    /// record whose length is state, such as the contacts of the last step, written as
    /// words (floats by [`f32::to_bits`]).
    pub fn u32s_upto(
        &mut self,
        what: &str,
        max: usize,
        out: &mut Vec<u32>,
    ) -> Result<(), CoreError> {
        let b = self.list_upto(what, max, 4)?;
        out.clear();
        out.extend(
            b.chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        );
        Ok(())
    }

    /// Reads a list of at most `max` `bool` of any length into `out` (cleared first).
    pub fn bools_upto(
        &mut self,
        what: &str,
        max: usize,
        out: &mut Vec<bool>,
    ) -> Result<(), CoreError> {
        let b = self.list_upto(what, max, 1)?;
        out.clear();
        out.resize(b.len(), false);
        decode_bools(what, b, out)
    }

    /// Reads a block of bytes.
    pub fn block(&mut self, what: &str) -> Result<&'a [u8], CoreError> {
        let n = self.u64(what)?;
        if n > self.bytes.len() as u64 {
            return Err(bad(what, "the state ends early"));
        }
        self.take(n as usize, what)
    }
}
