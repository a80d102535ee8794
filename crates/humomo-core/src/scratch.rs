//! Per-thread reuse of the large temporary buffers of the kernels.
//!
//! Each evaluation needs several matrices of `n * m` values. Allocating them
//! afresh makes the allocator return memory to the kernel and fault it back
//! in on every call (and, with several threads, contend on the kernel's
//! memory lock). A [`Buf`] takes a buffer from this thread's pool and gives it
//! back when dropped.

use std::cell::RefCell;
use std::ops::{Deref, DerefMut};

/// Buffers kept per thread, at most.
const KEEP: usize = 16;
/// Buffers larger than this (in values; 32 MiB) go back to the allocator
/// instead of the pool, so one large call does not hold its memory for the
/// life of the thread.
const KEEP_MAX_LEN: usize = 4 << 20;

thread_local! {
    static POOL: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
}

/// A pooled `f64` buffer of fixed length.
pub struct Buf {
    v: Vec<f64>,
}

impl Buf {
    /// A buffer of `len` copies of `value`.
    pub fn filled(len: usize, value: f64) -> Buf {
        let mut v = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
        v.clear();
        v.resize(len, value);
        Buf { v }
    }
    /// A buffer of `len` zeros.
    pub fn zeroed(len: usize) -> Buf {
        Self::filled(len, 0.0)
    }
    /// A buffer of `len` values whose contents are unspecified (left over from
    /// an earlier use, or zero): for outputs that are written in full.
    pub fn reused(len: usize) -> Buf {
        let mut v = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
        v.truncate(len);
        v.resize(len, 0.0);
        Buf { v }
    }
    /// A copy of `src`.
    pub fn copy_of(src: &[f64]) -> Buf {
        let mut v = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
        v.clear();
        v.extend_from_slice(src);
        Buf { v }
    }
    /// Move the contents out as an ordinary `Vec` (the buffer leaves the pool).
    pub fn into_vec(mut self) -> Vec<f64> {
        std::mem::take(&mut self.v)
    }
}

impl Deref for Buf {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.v
    }
}

impl DerefMut for Buf {
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut self.v
    }
}

impl Drop for Buf {
    fn drop(&mut self) {
        if self.v.capacity() == 0 || self.v.capacity() > KEEP_MAX_LEN {
            return;
        }
        let v = std::mem::take(&mut self.v);
        // During thread teardown the pool may be gone; then just free.
        let _ = POOL.try_with(|p| {
            let mut p = p.borrow_mut();
            if p.len() < KEEP {
                p.push(v);
            }
        });
    }
}
