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

/// The machine's memory: the smaller of the physical RAM (`/proc/meminfo`) and the
/// cgroup limit (`/sys/fs/cgroup/memory.max`), read once; `usize::MAX` where neither
/// can be read.
fn machine_memory() -> usize {
    static M: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *M.get_or_init(|| {
        let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("MemTotal:"))?;
            let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
            kib.checked_mul(1024)
        });
        let cgroup = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
            .ok()
            .and_then(|s| s.trim().parse::<usize>().ok());
        match (total, cgroup) {
            (Some(a), Some(b)) => a.min(b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => usize::MAX,
        }
    })
}

/// The most bytes one btvol operation may allocate: the value set by
/// [`set_memory_limit`], or by default the machine's memory (physical RAM, or the
/// cgroup limit when smaller). Requests estimated beyond it fail with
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
