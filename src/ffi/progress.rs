//! Progress reports and cancellation through the C ABI: a per-thread callback that
//! the long calls report to, on the calling thread.

use std::cell::Cell;
use std::ffi::c_void;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use super::{boundary, btv_status, FfiError};
use crate::progress::Progress;

/// A progress callback: `fraction` of the call done, in [0, 1], and the `user_data`
/// given to `btv_set_progress_callback`. Return 0 to go on, non-zero to cancel: the
/// call then returns BTV_STATUS_CANCELLED soon after, with no output.
pub type btv_progress_fn =
    Option<unsafe extern "C" fn(fraction: f64, user_data: *mut c_void) -> i32>;

/// How often the calling thread wakes to report while a call runs.
const POLL: Duration = Duration::from_millis(40);

thread_local! {
    /// This thread's callback and its user data (as an address).
    static CALLBACK: Cell<(btv_progress_fn, usize)> = const { Cell::new((None, 0)) };
}

/// Sets the progress callback for the long calls this thread makes afterwards
/// (`btv_convolve`, `btv_fit_function`, `btv_filter_new`, `btv_filter_new_custom`,
/// `btv_mesh_extract`, `btv_mesh_extract_box`, `btv_render_cpu`); NULL removes it.
///
/// While such a call runs, `callback` is called on the calling thread (never on
/// btvol's worker threads): with 0.0 before any work, then about every 40 ms while
/// the fraction grows, and with 1.0 at the end of a call that succeeds. To cancel from another thread, have the callback read a flag that
/// thread sets. NULL pointers and short buffers are reported before the first call;
/// a callback that returns non-zero at 0.0 stops the call before it starts. A
/// cancelled call returns BTV_STATUS_CANCELLED and makes no handle;
/// `btv_render_cpu` leaves its buffers partly drawn. Other threads are not affected.
///
/// Errors: none (always OK).
#[no_mangle]
pub extern "C" fn btv_set_progress_callback(
    callback: btv_progress_fn,
    user_data: *mut c_void,
) -> btv_status {
    boundary(|| {
        CALLBACK.with(|c| c.set((callback, user_data as usize)));
        Ok(())
    })
}

/// Runs `work` with a [`Progress`] that reports to this thread's callback. Without a
/// callback, runs it here; with one, runs it on a scoped thread while this thread
/// calls the callback with the latest fraction and cancels when it says so.
pub(crate) fn with_progress<T: Send>(
    work: impl FnOnce(&Progress) -> Result<T, FfiError> + Send,
) -> Result<T, FfiError> {
    let (callback, user) = CALLBACK.with(Cell::get);
    let Some(callback) = callback else {
        return work(&Progress::none());
    };
    let call = |fraction: f64| {
        // SAFETY: the caller registered this function and user data for this thread
        // and promises it is callable with them; we call it on that thread.
        unsafe { callback(fraction, user as *mut c_void) != 0 }
    };
    // A caller that already wants to stop gets its answer before any work.
    if call(0.0) {
        return Err(FfiError::Lib(crate::Error::Cancelled));
    }
    let latest = AtomicU64::new(0f64.to_bits());
    let record = |f: f64| {
        latest.store(f.to_bits(), Ordering::Relaxed);
        true
    };
    let progress = Progress::new(&record);
    let outcome = std::thread::scope(|s| {
        let (done, wait) = mpsc::channel();
        let progress = &progress;
        let worker = std::thread::Builder::new()
            .name("btvol-call".into())
            .spawn_scoped(s, move || {
                let r = work(progress);
                // The receiver lives until the scope ends.
                let _ = done.send(());
                r
            })
            .map_err(|e| {
                FfiError::Lib(crate::Error::TooLarge(format!(
                    "could not start a thread for the call: {e}"
                )))
            })?;
        let mut reported = 0.0;
        while let Err(mpsc::RecvTimeoutError::Timeout) = wait.recv_timeout(POLL) {
            let f = f64::from_bits(latest.load(Ordering::Relaxed));
            if f != reported && !progress.is_cancelled() {
                reported = f;
                if call(f) {
                    progress.cancel();
                }
            }
        }
        match worker.join() {
            Ok(r) => Ok::<_, FfiError>(r),
            // A panic in the call goes on to the boundary, which reports it.
            Err(p) => std::panic::resume_unwind(p),
        }
    })?;
    let value = outcome?;
    // The call finished: report the end (a cancel now is too late to matter).
    call(1.0);
    Ok(value)
}
