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
    /// The caller cancelled the call (its progress callback returned `false`).
    #[error("cancelled")]
    Cancelled,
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

/// A `/proc/self/status` field such as `VmSize:` in bytes.
fn parse_status_kib(text: &str, key: &str) -> Option<usize> {
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// The cgroup v2 path of this process (`0::/a/b` in `/proc/self/cgroup`).
fn parse_cgroup_path(text: &str) -> Option<&str> {
    text.lines().find_map(|l| l.strip_prefix("0::"))
}

/// The physical RAM (`/proc/meminfo`), read once; `usize::MAX` where it cannot be read.
fn physical_memory() -> usize {
    static M: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *M.get_or_init(|| {
        std::fs::read_to_string("/proc/meminfo")
            .ok()
            .as_deref()
            .and_then(parse_meminfo)
            .unwrap_or(usize::MAX)
    })
}

/// The memory limit of the process's cgroup: the smallest cgroup v2 `memory.max` over
/// its cgroup and the cgroups above it (a nested container's limit can sit at any
/// level), else the cgroup v1 `memory.limit_in_bytes`. The limit, not the limit minus
/// the usage: the usage counts page cache, which the kernel reclaims.
fn cgroup_limit() -> Option<usize> {
    let num = |p: &std::path::Path| {
        std::fs::read_to_string(p)
            .ok()
            .as_deref()
            .and_then(parse_cgroup_max)
    };
    let root = std::path::Path::new("/sys/fs/cgroup");
    let own = std::fs::read_to_string("/proc/self/cgroup").ok();
    let v2 = own.as_deref().and_then(parse_cgroup_path).and_then(|path| {
        let dir = root.join(path.trim_start_matches('/'));
        dir.ancestors()
            .take_while(|d| d.starts_with(root))
            .filter_map(|d| num(&d.join("memory.max")))
            .min()
    });
    v2.or_else(|| num(&root.join("memory/memory.limit_in_bytes")))
}

/// What the soft `RLIMIT_AS` and `RLIMIT_DATA` limits still allow: each limit minus
/// the address space (`VmSize`) or data (`VmData`) the process already uses.
fn rlimit_headroom() -> [Option<usize>; 2] {
    let [r_as, r_data] = rlimits();
    if r_as.is_none() && r_data.is_none() {
        return [None, None];
    }
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let used = |key| parse_status_kib(&status, key).unwrap_or(0);
    [
        r_as.map(|l| l.saturating_sub(used("VmSize:"))),
        r_data.map(|l| l.saturating_sub(used("VmData:"))),
    ]
}

/// The memory this process can still have: the smallest of the physical RAM, its
/// cgroup's limit and the soft `RLIMIT_AS` / `RLIMIT_DATA` headroom; `usize::MAX` where
/// none can be read.
fn machine_memory() -> usize {
    let [r_as, r_data] = rlimit_headroom();
    smallest([Some(physical_memory()), cgroup_limit(), r_as, r_data])
}

/// The most bytes one btvol operation may allocate: the value set by
/// [`set_memory_limit`], or by default what the machine still allows this process
/// (the smallest of physical RAM, the cgroup's memory limit and the soft `RLIMIT_AS` /
/// `RLIMIT_DATA` headroom, read at each call). Requests estimated beyond it fail with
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

/// An empty vector with room for `n` elements, or [`Error::TooLarge`] naming `what`
/// and the bytes when the allocator cannot give them (never an abort).
pub(crate) fn try_with_capacity<T>(n: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        Error::TooLarge(format!(
            "{what}: could not allocate {} bytes",
            n.saturating_mul(std::mem::size_of::<T>())
        ))
    })?;
    Ok(v)
}

/// `n` zeros, or [`Error::TooLarge`] naming `what` when the allocator cannot give them
/// (never an abort). Large buffers come as fresh zero pages from the system, so nothing
/// is written until they are used: no time spent on zeros about to be overwritten.
pub(crate) fn try_zeroed<T: bytemuck::Zeroable>(n: usize, what: &str) -> Result<Vec<T>> {
    let too_large = || {
        Error::TooLarge(format!(
            "{what}: could not allocate {} bytes",
            n.saturating_mul(std::mem::size_of::<T>())
        ))
    };
    let layout = std::alloc::Layout::array::<T>(n).map_err(|_| too_large())?;
    if layout.size() == 0 {
        return Ok(std::iter::repeat_with(T::zeroed).take(n).collect());
    }
    // SAFETY: the layout has a non-zero size.
    let p = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<T>();
    if p.is_null() {
        return Err(too_large());
    }
    // SAFETY: `p` comes from the global allocator with the layout of `[T; n]` (what a
    // Vec<T> of capacity n uses), and all-zero bytes are a valid `T` (Zeroable).
    Ok(unsafe { Vec::from_raw_parts(p, n, n) })
}

/// `n` copies of `value`, allocated as [`try_with_capacity`] does.
pub(crate) fn try_filled<T: Clone>(n: usize, value: T, what: &str) -> Result<Vec<T>> {
    let mut v = try_with_capacity(n, what)?;
    v.resize(n, value);
    Ok(v)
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
        let st = "Name: x\nVmSize:\t  204800 kB\nVmData:  1024 kB\n";
        assert_eq!(parse_status_kib(st, "VmSize:"), Some(204800 * 1024));
        assert_eq!(parse_status_kib(st, "VmData:"), Some(1 << 20));
        assert_eq!(parse_status_kib(st, "VmRSS:"), None);
        assert_eq!(
            parse_cgroup_path("0::/user.slice/a.scope\n"),
            Some("/user.slice/a.scope")
        );
        assert_eq!(parse_cgroup_path("1:name=systemd:/x\n"), None);
        assert!(memory_limit() > 0);
    }

    #[test]
    fn impossible_allocations_are_errors() {
        let e = try_filled(usize::MAX / 4, 0f32, "the test buffer").unwrap_err();
        assert!(matches!(e, Error::TooLarge(_)), "{e}");
        assert!(e.to_string().contains("the test buffer"), "{e}");
        assert_eq!(try_filled(3, 1u8, "x").unwrap(), vec![1, 1, 1]);
        let e = try_zeroed::<f32>(usize::MAX / 4, "the test buffer").unwrap_err();
        assert!(e.to_string().contains("the test buffer"), "{e}");
        assert_eq!(try_zeroed::<f32>(3, "x").unwrap(), vec![0.0; 3]);
        assert!(try_zeroed::<[f32; 2]>(0, "x").unwrap().is_empty());
        let big = try_zeroed::<f32>(1 << 22, "x").unwrap();
        assert!(big.len() == 1 << 22 && big.iter().all(|&v| v == 0.0));
    }
}
