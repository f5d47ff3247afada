//! The one error type of btvol. The C ABI maps each variant to a fixed status code.

use thiserror::Error;

/// Everything that can go wrong in btvol.
#[derive(Debug, Error)]
pub enum Error {
    /// An argument is out of its documented range (zero size, NaN, negative spacing, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A size computation overflowed or asks for more memory than is sensible.
    #[error("too large: {0}")]
    TooLarge(String),
    /// A file could not be read or written.
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
    /// A file's contents are not what its format promises.
    #[error("bad file format: {0}")]
    Format(String),
    /// A valid request this build or this machine cannot serve.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// An iterative solver did not converge.
    #[error("did not converge: {0}")]
    NoConvergence(String),
    /// No GPU adapter (or device) is available.
    #[error("no GPU: {0}")]
    NoAdapter(String),
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidArgument`].
pub(crate) fn invalid(msg: impl Into<String>) -> Error {
    Error::InvalidArgument(msg.into())
}

/// Largest number of lattice values one BT Volume may hold (4 G values = 16 GiB of f32).
pub const MAX_LATTICE_VALUES: usize = 1 << 32;

/// Multiplies sizes, failing with [`Error::TooLarge`] on overflow or beyond `limit`.
pub(crate) fn checked_product(dims: &[usize], limit: usize, what: &str) -> Result<usize> {
    let mut n: usize = 1;
    for &d in dims {
        n = n
            .checked_mul(d)
            .ok_or_else(|| Error::TooLarge(format!("{what}: {dims:?} overflows")))?;
    }
    if n > limit {
        return Err(Error::TooLarge(format!(
            "{what}: {dims:?} needs {n} values, more than the limit of {limit}"
        )));
    }
    Ok(n)
}

// ---- memory budget ------------------------------------------------------------------

/// The memory limit set by [`set_memory_limit`]; 0 = the default.
static MEMORY_LIMIT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// `MemTotal` of `/proc/meminfo` text, in bytes.
fn parse_meminfo(text: &str) -> Option<usize> {
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// A cgroup v2 `memory.max` value in bytes; None for `max` (no limit) or garbage.
fn parse_cgroup_max(text: &str) -> Option<usize> {
    text.trim().parse().ok()
}

/// The soft `RLIMIT_AS` and `RLIMIT_DATA` limits, where set.
fn rlimits() -> [Option<usize>; 2] {
    #[cfg(unix)]
    {
        use rustix::process::{getrlimit, Resource};
        [Resource::As, Resource::Data]
            .map(|r| getrlimit(r).current.and_then(|v| usize::try_from(v).ok()))
    }
    #[cfg(not(unix))]
    {
        [None, None]
    }
}

/// The smallest of the limits known; `usize::MAX` when none is.
fn smallest(limits: impl IntoIterator<Item = Option<usize>>) -> usize {
    limits.into_iter().flatten().min().unwrap_or(usize::MAX)
}

/// The machine's memory: the smallest of the physical RAM (`/proc/meminfo`), the
/// cgroup v2 limit (`/sys/fs/cgroup/memory.max`) and the soft `RLIMIT_AS` /
/// `RLIMIT_DATA` limits, read once; `usize::MAX` where none can be read.
fn machine_memory() -> usize {
    static M: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *M.get_or_init(|| {
        let read = |p: &str| std::fs::read_to_string(p).ok();
        let [r_as, r_data] = rlimits();
        smallest([
            read("/proc/meminfo").as_deref().and_then(parse_meminfo),
            read("/sys/fs/cgroup/memory.max")
                .as_deref()
                .and_then(parse_cgroup_max),
            r_as,
            r_data,
        ])
    })
}

/// The most bytes one btvol operation may allocate: the value set by
/// [`set_memory_limit`], or by default the machine's memory (the smallest of physical
/// RAM, the cgroup v2 `memory.max` and the soft `RLIMIT_AS` / `RLIMIT_DATA`). Requests estimated beyond it fail with
/// [`Error::TooLarge`] before anything is allocated.
#[must_use]
pub fn memory_limit() -> usize {
    match MEMORY_LIMIT.load(std::sync::atomic::Ordering::Relaxed) {
        0 => machine_memory(),
        n => n,
    }
}

/// Sets the most bytes one operation may allocate (process-wide, thread-safe); 0
/// restores the default (the machine's memory).
pub fn set_memory_limit(bytes: usize) {
    MEMORY_LIMIT.store(bytes, std::sync::atomic::Ordering::Relaxed);
}

/// Fails with [`Error::TooLarge`] when `bytes` (computed with saturating arithmetic,
/// so that an overflow reads as `usize::MAX`) exceed [`memory_limit`].
pub(crate) fn check_memory(bytes: usize, what: &str) -> Result<()> {
    let limit = memory_limit();
    if bytes <= limit {
        return Ok(());
    }
    Err(Error::TooLarge(format!(
        "{what} needs about {} bytes, more than the memory limit of {limit} bytes",
        if bytes == usize::MAX {
            "2^64".to_string()
        } else {
            bytes.to_string()
        }
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_limit_sources_parse() {
        let mi = "MemTotal:       16318200 kB\nMemFree:         1000 kB\n";
        assert_eq!(parse_meminfo(mi), Some(16318200 * 1024));
        assert_eq!(parse_meminfo("MemFree: 5 kB\n"), None);
        assert_eq!(parse_meminfo("MemTotal: lots kB\n"), None);
        assert_eq!(parse_cgroup_max("max\n"), None);
        assert_eq!(parse_cgroup_max("1073741824\n"), Some(1 << 30));
        assert_eq!(parse_cgroup_max(""), None);
        assert_eq!(smallest([Some(5), None, Some(3)]), 3);
        assert_eq!(smallest([None, None]), usize::MAX);
        assert!(memory_limit() > 0);
    }
}
