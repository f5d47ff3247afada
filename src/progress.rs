//! Progress reports and cancellation for long calls (convolution, fitting, meshing,
//! rendering, brick making, synthetic volumes).
//!
//! A caller makes a [`Progress`] from a callback that receives the fraction done and
//! returns `true` to go on, `false` to cancel; or calls [`Progress::cancel`] from any
//! thread. A cancelled call returns [`Error::Cancelled`] and no partial result. The
//! callback may be called from several of btvol's worker threads, one at a time.
//!
//! Inside btvol, work is split into [`Stage`]s: a sub-range of the fraction that one
//! step reports into, checked for cancellation between blocks of work.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

use crate::error::{Error, Result};

/// The callback of a [`Progress`]: fraction done in `[0, 1]` -> go on (`true`).
pub type ProgressFn<'a> = &'a (dyn Fn(f64) -> bool + Sync);

/// Where a long call reports its progress and learns that it is to stop.
pub struct Progress<'a> {
    callback: Option<ProgressFn<'a>>,
    /// Serialises the callback and keeps the fraction it sees non-decreasing.
    last: Mutex<f64>,
    cancelled: AtomicBool,
}

impl Default for Progress<'_> {
    fn default() -> Self {
        Self::none()
    }
}

impl<'a> Progress<'a> {
    /// No reports; cancelled only by [`Progress::cancel`].
    #[must_use]
    pub fn none() -> Self {
        Self {
            callback: None,
            last: Mutex::new(0.0),
            cancelled: AtomicBool::new(false),
        }
    }

    /// Reports to `callback`; the call stops once it returns `false`.
    #[must_use]
    pub fn new(callback: ProgressFn<'a>) -> Self {
        Self {
            callback: Some(callback),
            ..Self::none()
        }
    }

    /// Asks the call using this progress to stop (from any thread).
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    /// Whether the call was cancelled.
    #[must_use]
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    /// The whole range `[0, 1]` as a stage.
    #[must_use]
    pub fn stage(&self) -> Stage<'_> {
        Stage {
            progress: self,
            lo: 0.0,
            span: 1.0,
        }
    }

    fn report(&self, fraction: f64) -> Result<()> {
        self.check()?;
        if let Some(cb) = self.callback {
            // A panic in another report poisons nothing of ours worth keeping.
            let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
            *last = last.max(fraction.clamp(0.0, 1.0));
            if !cb(*last) {
                self.cancel();
            }
        }
        self.check()
    }

    fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    }
}

/// A sub-range `[lo, lo + span]` of a [`Progress`] that one step of a call reports into.
#[derive(Clone, Copy)]
pub struct Stage<'p> {
    progress: &'p Progress<'p>,
    lo: f64,
    span: f64,
}

impl<'p> Stage<'p> {
    /// Reports `fraction` of this stage done; `Err(Cancelled)` once cancelled.
    pub fn report(self, fraction: f64) -> Result<()> {
        self.progress
            .report(self.lo + self.span * fraction.clamp(0.0, 1.0))
    }

    /// `Err(Cancelled)` once cancelled; cheap enough for every block of work.
    pub fn check(self) -> Result<()> {
        self.progress.check()
    }

    /// The part `[a, b]` (fractions of this stage) as a stage of its own.
    #[must_use]
    pub fn sub(self, a: f64, b: f64) -> Stage<'p> {
        Stage {
            progress: self.progress,
            lo: self.lo + self.span * a,
            span: self.span * (b - a),
        }
    }

    /// A counter over `total` units of this stage, reporting as units are done.
    #[must_use]
    pub fn counter(self, total: usize) -> Counter<'p> {
        Counter {
            stage: self,
            done: AtomicU64::new(0),
            total: total.max(1) as u64,
        }
    }
}

/// Counts finished units of a stage from any thread and reports the fraction.
pub struct Counter<'p> {
    stage: Stage<'p>,
    done: AtomicU64,
    total: u64,
}

impl Counter<'_> {
    /// Marks `n` more units done, reports, and returns `Err(Cancelled)` once cancelled.
    /// Reports only when the fraction passes a thousandth, so it may be called for
    /// every small unit of work.
    pub fn add(&self, n: usize) -> Result<()> {
        let before = self.done.fetch_add(n as u64, Ordering::Relaxed);
        let done = before + n as u64;
        if per_mille(before, self.total) == per_mille(done, self.total) {
            return self.check();
        }
        self.stage.report(done as f64 / self.total as f64)
    }

    /// `Err(Cancelled)` once cancelled.
    pub fn check(&self) -> Result<()> {
        self.stage.check()
    }
}

fn per_mille(done: u64, total: u64) -> u64 {
    (u128::from(done) * 1000 / u128::from(total)) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_map_fractions_and_callbacks_cancel() {
        let seen = Mutex::new(Vec::new());
        let cb = |f: f64| {
            seen.lock().unwrap().push(f);
            f < 0.7
        };
        let p = Progress::new(&cb);
        let s = p.stage().sub(0.5, 1.0);
        s.report(0.2).unwrap();
        // Reports never go backwards.
        p.stage().report(0.1).unwrap();
        assert!(matches!(s.report(0.6), Err(Error::Cancelled)));
        assert!(p.is_cancelled());
        assert!(matches!(s.check(), Err(Error::Cancelled)));
        let seen = seen.lock().unwrap();
        assert_eq!(*seen, vec![0.6, 0.6, 0.8]);
    }

    #[test]
    fn counters_and_cancel_from_elsewhere() {
        let p = Progress::none();
        let c = p.stage().counter(4);
        c.add(2).unwrap();
        std::thread::scope(|s| {
            s.spawn(|| p.cancel());
        });
        assert!(matches!(c.add(1), Err(Error::Cancelled)));
        assert!(matches!(c.check(), Err(Error::Cancelled)));
    }
}
