//! C ABI: the brick cache of on-demand BT Volumes (`BTV_METHOD_ON_DEMAND`).

use super::{arg, boundary, btv_status, out};
use crate::ffi::handles::btv_bt;

/// What an on-demand BT Volume's brick cache holds.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct btv_cache_stats {
    /// Brick edge in BT cubes.
    pub brick_cubes: usize,
    /// Bricks of the grid.
    pub bricks: usize,
    /// Bricks made or extended so far (a brick evicted and made again, or extended
    /// with the cubes of another level, counts again; one extended by the cube a query
    /// away from the levels reads does not).
    pub made: usize,
    /// Bricks held now.
    pub cached: usize,
    /// Bytes the held bricks use.
    pub cached_bytes: usize,
    /// The cache budget in bytes.
    pub budget: usize,
    /// Bytes of the stored samples.
    pub sample_bytes: usize,
}

/// Sets the brick cache budget of an on-demand BT Volume (made with
/// `BTV_METHOD_ON_DEMAND`) in bytes; bricks in use stay. A renderer or mesher call
/// whose bricks would not fit fails with TOO_LARGE before making any. Thread-safe.
///
/// Errors: NULL_POINTER (bt); INVALID_ARGUMENT (bt stores its whole lattice);
/// TOO_LARGE (bytes cannot hold one brick).
#[no_mangle]
pub extern "C" fn btv_bt_set_cache_budget(bt: *const btv_bt, bytes: usize) -> btv_status {
    boundary(|| {
        arg(bt, "bt")?.inner.set_cache_budget(bytes)?;
        Ok(())
    })
}

/// What the brick cache of an on-demand BT Volume holds.
///
/// Errors: NULL_POINTER (bt, stats); INVALID_ARGUMENT (bt stores its whole lattice).
#[no_mangle]
pub extern "C" fn btv_bt_get_cache_stats(
    bt: *const btv_bt,
    stats: *mut btv_cache_stats,
) -> btv_status {
    boundary(|| {
        let b = &arg(bt, "bt")?.inner;
        let o = out(stats, "stats")?;
        let c = b.cache_stats().ok_or_else(|| {
            crate::error::invalid("this BT Volume stores its whole lattice: it has no brick cache")
        })?;
        *o = btv_cache_stats {
            brick_cubes: c.brick_cubes,
            bricks: c.bricks,
            made: c.made,
            cached: c.cached,
            cached_bytes: c.cached_bytes,
            budget: c.budget,
            sample_bytes: c.sample_bytes,
        };
        Ok(())
    })
}
