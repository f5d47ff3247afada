//! Choosing iso levels from the data: a value histogram, percentiles and Otsu's
//! threshold. One mechanism for every front end (CLI, viewer, C ABI): an
//! [`IsoChoice`] resolved against the [`Histogram`] of a volume's samples or of a BT
//! Volume's values at its cube corners.

use rayon::prelude::*;

use crate::btvolume::BtVolume;
use crate::error::{invalid, Result};
use crate::volume::SampledVolume;

/// Bins of the histograms that percentiles and Otsu's threshold are read from: a
/// percentile is exact to 1/4096 of the value range.
pub const HISTOGRAM_BINS: usize = 4096;

/// How an iso level is given: a value, a percentile of the data, or Otsu's threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IsoChoice {
    /// This value.
    Value(f64),
    /// The value below which this percentage (0..=100) of the data lies.
    Percentile(f64),
    /// Otsu's threshold: the value that best splits the data into two classes
    /// (largest between-class variance), e.g. tissue from background.
    Otsu,
}

impl IsoChoice {
    /// Parses `300`, `-1.5e3`, `p95` (a percentile in 0..=100) or `otsu`.
    pub fn parse(s: &str) -> Result<Self> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("otsu") {
            return Ok(IsoChoice::Otsu);
        }
        if let Some(p) = t.strip_prefix(['p', 'P']) {
            return match p.parse::<f64>() {
                Ok(v) if (0.0..=100.0).contains(&v) => Ok(IsoChoice::Percentile(v)),
                _ => Err(invalid(format!(
                    "'{s}': a percentile is p followed by a number in 0..=100, e.g. p95"
                ))),
            };
        }
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(IsoChoice::Value(v)),
            _ => Err(invalid(format!(
                "'{s}' is not an iso level (a number, a percentile such as p95, or otsu)"
            ))),
        }
    }

    /// The iso value this choice names for data with histogram `h`.
    #[must_use]
    pub fn resolve(&self, h: &Histogram) -> f64 {
        match *self {
            IsoChoice::Value(v) => v,
            IsoChoice::Percentile(p) => h.percentile(p),
            IsoChoice::Otsu => h.otsu(),
        }
    }
}

impl std::fmt::Display for IsoChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IsoChoice::Value(v) => write!(f, "{v}"),
            IsoChoice::Percentile(p) => write!(f, "p{p}"),
            IsoChoice::Otsu => write!(f, "otsu"),
        }
    }
}

/// The iso level to show when none is given: Otsu's threshold of the BT Volume's
/// values (it separates an object from its background, where the middle of the value
/// range may lie outside most of the data), moved into the levels a culled volume
/// keeps: the middle of its window when it falls outside, and just above a range of
/// flat-stored cubes when it falls inside one.
#[must_use]
pub fn default_iso(bt: &BtVolume) -> f64 {
    let mut t = Histogram::of_bt(bt, HISTOGRAM_BINS).otsu();
    let kept = bt.kept_levels();
    if let Some([lo, hi]) = kept.window {
        if !(lo..=hi).contains(&t) {
            t = 0.5 * (lo + hi);
        }
    }
    if let Some(r) = kept
        .flat
        .iter()
        .find(|r| (r[0] as f64..=r[1] as f64).contains(&t))
    {
        t = (r[1] as f64).next_up();
    }
    t
}

/// The iso values of `choices` for `bt`; [`default_iso`] when there are none. The
/// histogram is made only when a choice needs it.
#[must_use]
pub fn resolve_isos(bt: &BtVolume, choices: &[IsoChoice]) -> Vec<f64> {
    if choices.is_empty() {
        return vec![default_iso(bt)];
    }
    let mut hist = None;
    choices
        .iter()
        .map(|c| match c {
            IsoChoice::Value(v) => *v,
            _ => c.resolve(hist.get_or_insert_with(|| Histogram::of_bt(bt, HISTOGRAM_BINS))),
        })
        .collect()
}

/// Counts of finite values in equal bins over `[lo, hi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// Smallest value.
    pub lo: f64,
    /// Largest value.
    pub hi: f64,
    /// Values per bin; bin `i` covers `lo + i w .. lo + (i + 1) w`, `w = (hi - lo) / bins`.
    pub counts: Vec<u64>,
}

impl Histogram {
    /// The histogram of `values` (non-finite ones are skipped) in `bins` bins
    /// (at least 1). Empty data gives `lo = hi = 0` and zero counts.
    #[must_use]
    pub fn of_values(values: &[f32], bins: usize) -> Self {
        const CHUNK: usize = 1 << 16;
        Self::of_chunks(values.len().div_ceil(CHUNK), bins, |i, f| {
            values[i * CHUNK..((i + 1) * CHUNK).min(values.len())]
                .iter()
                .for_each(|&v| f(v));
        })
    }

    /// The histogram of the values that `visit(i, f)` passes to `f` for chunks
    /// `i in 0..chunks` (visited twice, in parallel: once for the range, once to count).
    fn of_chunks(
        chunks: usize,
        bins: usize,
        visit: impl Fn(usize, &mut dyn FnMut(f32)) + Sync,
    ) -> Self {
        let bins = bins.max(1);
        let (lo, hi) = (0..chunks)
            .into_par_iter()
            .map(|i| {
                let (mut a, mut b) = (f32::INFINITY, f32::NEG_INFINITY);
                visit(i, &mut |v| {
                    if v.is_finite() {
                        a = a.min(v);
                        b = b.max(v);
                    }
                });
                (a, b)
            })
            .reduce(
                || (f32::INFINITY, f32::NEG_INFINITY),
                |x, y| (x.0.min(y.0), x.1.max(y.1)),
            );
        if lo > hi {
            return Self {
                lo: 0.0,
                hi: 0.0,
                counts: vec![0; bins],
            };
        }
        let (lo, hi) = (lo as f64, hi as f64);
        let scale = if hi > lo {
            bins as f64 / (hi - lo)
        } else {
            0.0
        };
        let counts = (0..chunks)
            .into_par_iter()
            .map(|i| {
                let mut n = vec![0u64; bins];
                visit(i, &mut |v| {
                    if v.is_finite() {
                        n[(((v as f64 - lo) * scale) as usize).min(bins - 1)] += 1;
                    }
                });
                n
            })
            .reduce(
                || vec![0u64; bins],
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        Self { lo, hi, counts }
    }

    /// The histogram of a volume's samples.
    #[must_use]
    pub fn of_samples(vol: &SampledVolume, bins: usize) -> Self {
        match vol.data().as_slice() {
            Some(s) => Self::of_values(s, bins),
            None => Self::of_values(&vol.data().iter().copied().collect::<Vec<_>>(), bins),
        }
    }

    /// The histogram of a BT Volume's values at its cube corners (the ordinates there
    /// are the field's values: the reconstructed samples, and between them at
    /// refinement > 1).
    #[must_use]
    pub fn of_bt(bt: &BtVolume, bins: usize) -> Self {
        // Slabs of corner planes: on demand, the planes of a slab share their passes.
        const SLAB: usize = 8;
        let planes = bt.dims().cubes[2] + 1;
        Self::of_chunks(planes.div_ceil(SLAB), bins, |k, f| {
            bt.corner_values(SLAB * k..(SLAB * (k + 1)).min(planes), &mut |v| f(v))
        })
    }

    /// Number of values counted.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    fn width(&self) -> f64 {
        (self.hi - self.lo) / self.counts.len() as f64
    }

    /// The value below which `p` percent of the values lie, interpolated inside its bin.
    #[must_use]
    pub fn percentile(&self, p: f64) -> f64 {
        let total = self.total();
        if total == 0 || self.hi <= self.lo {
            return self.lo;
        }
        let target = p.clamp(0.0, 100.0) / 100.0 * total as f64;
        let mut below = 0.0;
        for (i, &n) in self.counts.iter().enumerate() {
            let n = n as f64;
            if below + n >= target && n > 0.0 {
                let f = ((target - below) / n).clamp(0.0, 1.0);
                return self.lo + (i as f64 + f) * self.width();
            }
            below += n;
        }
        self.hi
    }

    /// Otsu's threshold: the bin edge that maximises the between-class variance of the
    /// values below and above it.
    #[must_use]
    pub fn otsu(&self) -> f64 {
        let total = self.total() as f64;
        if total == 0.0 || self.hi <= self.lo {
            return self.lo;
        }
        let centre = |i: usize| i as f64 + 0.5;
        let sum_all: f64 = self
            .counts
            .iter()
            .enumerate()
            .map(|(i, &n)| centre(i) * n as f64)
            .sum();
        let (mut w0, mut sum0) = (0.0, 0.0);
        let (mut best, mut best_edge) = (-1.0, self.counts.len() / 2);
        for (i, &n) in self.counts.iter().enumerate().take(self.counts.len() - 1) {
            w0 += n as f64;
            sum0 += centre(i) * n as f64;
            let w1 = total - w0;
            if w0 == 0.0 || w1 == 0.0 {
                continue;
            }
            let d = sum0 / w0 - (sum_all - sum0) / w1;
            let between = w0 * w1 * d * d;
            if between > best {
                best = between;
                best_edge = i + 1;
            }
        }
        self.lo + best_edge as f64 * self.width()
    }

    /// A text picture: `rows` lines, each a value range, a count and a bar of up to
    /// `width` characters (counts on a square-root scale, so small classes show).
    #[must_use]
    pub fn text(&self, rows: usize, width: usize) -> String {
        let rows = rows.clamp(1, self.counts.len());
        let per = self.counts.len().div_ceil(rows);
        let groups: Vec<u64> = self.counts.chunks(per).map(|c| c.iter().sum()).collect();
        let peak = groups.iter().copied().max().unwrap_or(0).max(1) as f64;
        let w = self.width() * per as f64;
        let mut out = String::new();
        for (i, &n) in groups.iter().enumerate() {
            let a = self.lo + i as f64 * w;
            let bar = ((n as f64 / peak).sqrt() * width as f64).round() as usize;
            out.push_str(&format!(
                "{:>12.6} .. {:<12.6} {:>11} {}\n",
                a,
                a + w,
                n,
                "#".repeat(bar)
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_choices() {
        assert_eq!(IsoChoice::parse("300").unwrap(), IsoChoice::Value(300.0));
        assert_eq!(IsoChoice::parse("-1e3").unwrap(), IsoChoice::Value(-1000.0));
        assert_eq!(
            IsoChoice::parse("p95").unwrap(),
            IsoChoice::Percentile(95.0)
        );
        assert_eq!(IsoChoice::parse("OTSU").unwrap(), IsoChoice::Otsu);
        for bad in ["p101", "p", "px", "nan", "inf", "", "otsu2"] {
            assert!(IsoChoice::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn percentiles_of_a_uniform_ramp() {
        let v: Vec<f32> = (0..100_001).map(|i| i as f32 / 100.0).collect();
        let h = Histogram::of_values(&v, HISTOGRAM_BINS);
        assert_eq!((h.lo, h.hi, h.total()), (0.0, 1000.0, 100_001));
        for p in [0.0, 5.0, 50.0, 95.0, 100.0] {
            assert!(
                (h.percentile(p) - 10.0 * p).abs() < 0.3,
                "p{p}: {}",
                h.percentile(p)
            );
        }
    }

    #[test]
    fn otsu_splits_two_classes() {
        // 70% background near 10, 30% tissue near 200: the threshold lies between them.
        let mut v = Vec::new();
        for i in 0..7000 {
            v.push(10.0 + (i % 21) as f32 - 10.0);
        }
        for i in 0..3000 {
            v.push(200.0 + (i % 41) as f32 - 20.0);
        }
        let t = Histogram::of_values(&v, 256).otsu();
        assert!(t > 20.0 && t < 180.0, "otsu {t}");
        // Equal classes at 0 and 1: the threshold is between them.
        let t = Histogram::of_values(&[0.0, 0.0, 1.0, 1.0], 64).otsu();
        assert!(t > 0.0 && t < 1.0, "otsu {t}");
    }

    #[test]
    fn degenerate_data() {
        let h = Histogram::of_values(&[f32::NAN, 3.0, 3.0], 16);
        assert_eq!((h.lo, h.hi, h.total()), (3.0, 3.0, 2));
        assert_eq!(h.percentile(50.0), 3.0);
        assert_eq!(h.otsu(), 3.0);
        let e = Histogram::of_values(&[], 16);
        assert_eq!(e.total(), 0);
        assert!(!e.text(4, 10).is_empty());
    }
}
