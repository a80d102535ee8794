//! The memory budget of the kernels and parsers.
//!
//! Every allocation whose size follows from an input (an `n x m` matrix, a
//! frame count read from a file header) is checked here *before* it is made:
//! [`check`] compares the bytes needed with the budget and returns
//! [`Error::Memory`] naming what was asked for and how many bytes it needs.
//! [`try_vec`] also asks the allocator with `try_reserve_exact`, so a refusal is
//! an error, never an abort.
//!
//! The budget is, in this order: the process-wide value set by [`set_limit`]
//! (Python: `humomo.set_memory_limit`), the environment variable
//! `HUMOMO_MAX_MEMORY` (bytes, or with a suffix `K`, `M`, `G`, `T`, powers of
//! 1024), or the memory the system reports available (`MemAvailable` in
//! `/proc/meminfo`) when the check is made. Requests below 64 MiB are never
//! refused by the budget (the allocator can still refuse them).

use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// `0` means "not set": fall back to the environment or the system.
static LIMIT: AtomicU64 = AtomicU64::new(0);

/// Requests below this many bytes skip the budget lookup (it reads a file).
const SMALL: u64 = 64 << 20;

/// Set the budget in bytes for this process (`None`: back to the environment /
/// system default).
pub fn set_limit(bytes: Option<u64>) {
    LIMIT.store(bytes.map(|b| b.max(1)).unwrap_or(0), Ordering::Relaxed);
}

/// Parse `HUMOMO_MAX_MEMORY`-style sizes: `123`, `64K`, `512M`, `8G`, `1T`
/// (powers of 1024, case-insensitive, optional trailing `B`).
pub fn parse_size(s: &str) -> Option<u64> {
    let t = s.trim().trim_end_matches(['b', 'B']);
    let (num, mul) = match t.chars().last()? {
        'k' | 'K' => (&t[..t.len() - 1], 1u64 << 10),
        'm' | 'M' => (&t[..t.len() - 1], 1 << 20),
        'g' | 'G' => (&t[..t.len() - 1], 1 << 30),
        't' | 'T' => (&t[..t.len() - 1], 1 << 40),
        _ => (t, 1),
    };
    let v: f64 = num.trim().parse().ok()?;
    if !(v.is_finite() && v > 0.0) {
        return None;
    }
    let b = v * mul as f64;
    (b < u64::MAX as f64).then_some(b as u64)
}

/// `MemAvailable` from `/proc/meminfo`, in bytes (Linux); `None` elsewhere.
fn available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// Where the budget comes from, for messages.
fn limit_and_source() -> (Option<u64>, &'static str) {
    let v = LIMIT.load(Ordering::Relaxed);
    if v != 0 {
        return (Some(v), "set by humomo.set_memory_limit");
    }
    if let Ok(s) = std::env::var("HUMOMO_MAX_MEMORY") {
        if let Some(b) = parse_size(&s) {
            return (Some(b), "HUMOMO_MAX_MEMORY");
        }
    }
    (available(), "the memory available now; set HUMOMO_MAX_MEMORY or humomo.set_memory_limit to change it")
}

/// The budget in bytes now (`None`: unknown, only the allocator decides).
pub fn limit() -> Option<u64> {
    limit_and_source().0
}

/// Human-readable bytes: `1.5 GiB`.
pub fn human(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut k = 0;
    while v >= 1024.0 && k + 1 < units.len() {
        v /= 1024.0;
        k += 1;
    }
    if k == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", units[k])
    }
}

/// Bytes of `count` values of `elem` bytes each, or an error if that does not
/// even fit in `u64`.
pub fn bytes_of(count: u128, elem: usize, what: &str) -> Result<u64> {
    let b = count.saturating_mul(elem as u128);
    u64::try_from(b).map_err(|_| Error::Memory { what: what.into(), bytes: u64::MAX, limit: limit_and_source().0, origin: "more than 2^64 bytes" })
}

/// Check that `bytes` fit in the budget; `what` says what they are for (it
/// names the argument or file, e.g. `"dtw_path(x, y): 200000 x 200000 cost matrix"`).
pub fn check(bytes: u64, what: &str) -> Result<()> {
    if bytes < SMALL {
        return Ok(());
    }
    let (lim, origin) = limit_and_source();
    match lim {
        Some(l) if bytes > l => Err(Error::Memory { what: what.into(), bytes, limit: Some(l), origin }),
        _ => Ok(()),
    }
}

/// Check `count * size_of::<T>()` against the budget.
pub fn check_elems<T>(count: u128, what: &str) -> Result<()> {
    check(bytes_of(count, std::mem::size_of::<T>(), what)?, what)
}

/// An empty `Vec` with room for `count` values, checked against the budget and
/// reserved fallibly.
pub fn try_vec<T>(count: usize, what: &str) -> Result<Vec<T>> {
    check_elems::<T>(count as u128, what)?;
    let mut v = Vec::new();
    v.try_reserve_exact(count).map_err(|_| Error::Memory {
        what: what.into(),
        bytes: (count as u64).saturating_mul(std::mem::size_of::<T>() as u64),
        limit: None,
        origin: "the allocator refused it",
    })?;
    Ok(v)
}

/// `vec![value; count]`, checked and reserved fallibly.
pub fn try_filled<T: Clone>(count: usize, value: T, what: &str) -> Result<Vec<T>> {
    let mut v = try_vec(count, what)?;
    v.resize(count, value);
    Ok(v)
}

/// Buffers at least this large ask the kernel for transparent huge pages.
const HUGE: usize = 4 << 20;

/// An empty `Vec<T>` with room for `count` values whose pages are not yet
/// touched, with the kernel asked (Linux, `madvise(MADV_HUGEPAGE)`) to back a
/// large one with 2 MiB pages. Faulting in a large fresh buffer page by page
/// costs more than the copy that fills it (about 0.75 ms a MB against 0.03 ms
/// a MB once faulted, measured on this project's 2-core VM); numpy does the
/// same for its large arrays. Checked against the budget like [`try_vec`].
pub fn fresh_vec<T>(count: usize, what: &str) -> Result<Vec<T>> {
    let v: Vec<T> = try_vec(count, what)?;
    let bytes = v.capacity() * std::mem::size_of::<T>();
    #[cfg(target_os = "linux")]
    if bytes >= HUGE {
        let start = v.as_ptr() as usize;
        let page = 2usize << 20;
        let lo = start.div_ceil(page) * page;
        let hi = (start + bytes) / page * page;
        if hi > lo {
            // SAFETY: [lo, hi) lies inside the allocation of `v`; MADV_HUGEPAGE
            // is advice only (it never changes contents or validity).
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = bytes;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("123"), Some(123));
        assert_eq!(parse_size("2K"), Some(2048));
        assert_eq!(parse_size("1.5G"), Some(3 << 29));
        assert_eq!(parse_size("8gb"), Some(8 << 30));
        assert_eq!(parse_size(""), None);
        assert_eq!(parse_size("-1"), None);
        assert_eq!(parse_size("x"), None);
    }

    #[test]
    fn huge_requests_are_errors_not_aborts() {
        // 320 GB for a 200k x 200k f64 matrix: refused whatever the budget
        // source, because no test machine has that much available.
        let e = try_vec::<f64>(200_000 * 200_000, "test matrix").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("test matrix") && msg.contains("320000000000 bytes"), "{msg}");
        assert!(matches!(e, Error::Memory { .. }));
        // Overflowing counts too.
        assert!(bytes_of(u128::MAX, 8, "x").is_err());
        assert!(try_vec::<f64>(usize::MAX, "y").is_err());
        // Small ones pass.
        assert_eq!(try_filled(10, 1.0f64, "z").unwrap(), vec![1.0; 10]);
    }
}
