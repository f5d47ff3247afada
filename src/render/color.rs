//! Colouring surfaces by a scalar at each hit: a colour map (a table over a value
//! range, looked up as VTK's `vtkLookupTable` does) and the per-hit scalar the CPU
//! renderer asks for (for example the distance to a reference surface, a second
//! array, or depth).

use crate::error::{invalid, Result};

/// Largest number of entries in a [`ColorMap`] (VTK's lookup tables use 256 by default).
pub const MAX_COLOR_MAP_ENTRIES: usize = 65536;

/// A colour table over a value range. `color(v)` picks entry
/// `floor((v - lo) / (hi - lo) * n)`, clamped to the table, as `vtkLookupTable` does
/// with a linear scale and clamping: the same table and range give the same colours
/// in btvol and in VTK. NaN gets `nan_color`.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorMap {
    /// Linear RGB entries in [0, 1], from `range[0]` to `range[1]`.
    pub colors: Vec<[f32; 3]>,
    /// The values of the first entry's lower edge and the last entry's upper edge.
    pub range: [f64; 2],
    /// Colour of NaN values.
    pub nan_color: [f32; 3],
}

impl ColorMap {
    /// A map of `entries` colours linearly interpolated between the `stops` (at least
    /// two, spread evenly over the range), as a `vtkColorTransferFunction` in RGB space
    /// sampled into a `vtkLookupTable` of that size.
    pub fn from_stops(stops: &[[f32; 3]], entries: usize, range: [f64; 2]) -> Result<Self> {
        if stops.len() < 2 {
            return Err(invalid("a colour map needs at least two stops"));
        }
        if entries < 1 {
            return Err(invalid("a colour map needs at least one entry"));
        }
        let last = (stops.len() - 1) as f64;
        let colors = (0..entries)
            .map(|i| {
                let t = if entries == 1 {
                    0.0
                } else {
                    i as f64 / (entries - 1) as f64 * last
                };
                let k = (t.floor() as usize).min(stops.len() - 2);
                let f = t - k as f64;
                let (a, b) = (stops[k], stops[k + 1]);
                [0, 1, 2].map(|c| ((1.0 - f) * a[c] as f64 + f * b[c] as f64) as f32)
            })
            .collect();
        let map = Self {
            colors,
            range,
            nan_color: [0.5, 0.5, 0.5],
        };
        map.validate()?;
        Ok(map)
    }

    /// Checks the table (1..=[`MAX_COLOR_MAP_ENTRIES`] entries, colours in [0, 1]) and
    /// the range (finite, `lo < hi`).
    pub fn validate(&self) -> Result<()> {
        if self.colors.is_empty() || self.colors.len() > MAX_COLOR_MAP_ENTRIES {
            return Err(invalid(format!(
                "a colour map has 1..={MAX_COLOR_MAP_ENTRIES} entries, not {}",
                self.colors.len()
            )));
        }
        let in_unit = |c: &[f32; 3]| c.iter().all(|v| (0.0..=1.0).contains(v));
        if !self.colors.iter().all(in_unit) || !in_unit(&self.nan_color) {
            return Err(invalid("colour map entries must be within [0, 1]"));
        }
        let [lo, hi] = self.range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(invalid(format!(
                "colour map range [{lo}, {hi}] must be finite with lo < hi"
            )));
        }
        Ok(())
    }

    /// The colour of `value`.
    #[must_use]
    pub fn color(&self, value: f64) -> [f32; 3] {
        if value.is_nan() {
            return self.nan_color;
        }
        let n = self.colors.len();
        let [lo, hi] = self.range;
        let x = (value - lo) * (n as f64 / (hi - lo));
        // `as` saturates: below the range (and -inf) gives 0, above it (and +inf) n - 1.
        let i = (x.floor().max(0.0) as usize).min(n - 1);
        self.colors[i]
    }
}

/// The scalar of each hit: fills `values[i]` with the scalar at world point
/// `points[i]`, and returns `false` to stop the render (it then fails with
/// [`Error::Cancelled`](crate::Error::Cancelled)). The renderer calls it with the hits
/// of a band of rows at a time, from its worker threads, possibly at once.
pub type HitScalar<'a> = dyn Fn(&[[f64; 3]], &mut [f64]) -> bool + Sync + 'a;

/// Surfaces coloured by a scalar at each hit: every level's colour is replaced by
/// `map.color(scalar(hit))`; opacity and shading stay the level's.
#[derive(Clone, Copy)]
pub struct HitColoring<'a> {
    /// The colour map.
    pub map: &'a ColorMap,
    /// The scalar at each hit.
    pub scalar: &'a HitScalar<'a>,
}

impl std::fmt::Debug for HitColoring<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HitColoring")
            .field("map", self.map)
            .finish_non_exhaustive()
    }
}

/// The named colour maps, defined once here for every interface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum NamedColorMap {
    /// matplotlib's perceptually uniform viridis (dark blue to yellow).
    #[default]
    Viridis,
    /// Moreland's diverging cool-to-warm map, ParaView's default "Cool to Warm" (blue,
    /// light grey, red).
    CoolWarm,
}

/// Entries of the tables [`NamedColorMap::color_map`] makes (VTK's default size).
pub const NAMED_MAP_ENTRIES: usize = 256;

/// viridis at 10 evenly spaced points (the `viridis(10)` hex values of matplotlib
/// and R), sRGB in [0, 1].
pub const VIRIDIS_STOPS: [[f32; 3]; 10] = rgb8([
    [68, 1, 84],
    [72, 40, 120],
    [62, 73, 137],
    [49, 104, 142],
    [38, 130, 142],
    [31, 158, 137],
    [53, 183, 121],
    [110, 206, 88],
    [181, 222, 43],
    [253, 231, 37],
]);

/// Moreland's cool-to-warm table at 33 evenly spaced points (his "CoolWarmUChar33",
/// interpolated in Msh space; ParaView's "Cool to Warm" has the same ends and middle).
pub const COOL_WARM_STOPS: [[f32; 3]; 33] = rgb8([
    [59, 76, 192],
    [68, 90, 204],
    [77, 104, 215],
    [87, 117, 225],
    [98, 130, 234],
    [108, 142, 241],
    [119, 154, 247],
    [130, 165, 251],
    [141, 176, 254],
    [152, 185, 255],
    [163, 194, 255],
    [174, 201, 253],
    [184, 208, 249],
    [194, 213, 244],
    [204, 217, 238],
    [213, 219, 230],
    [221, 221, 221],
    [229, 216, 209],
    [236, 211, 197],
    [241, 204, 185],
    [245, 196, 173],
    [247, 187, 160],
    [247, 177, 148],
    [247, 166, 135],
    [244, 154, 123],
    [241, 141, 111],
    [236, 127, 99],
    [229, 112, 88],
    [222, 96, 77],
    [213, 80, 66],
    [203, 62, 56],
    [192, 40, 47],
    [180, 4, 38],
]);

const fn rgb8<const N: usize>(c: [[u8; 3]; N]) -> [[f32; 3]; N] {
    let mut out = [[0.0; 3]; N];
    let mut i = 0;
    while i < N {
        let mut k = 0;
        while k < 3 {
            out[i][k] = c[i][k] as f32 / 255.0;
            k += 1;
        }
        i += 1;
    }
    out
}

impl NamedColorMap {
    /// Every map (a function, not an associated constant: cbindgen would export the
    /// type into the C header for one).
    #[must_use]
    pub fn all() -> [NamedColorMap; 2] {
        [NamedColorMap::Viridis, NamedColorMap::CoolWarm]
    }

    /// `viridis` or `cool-warm`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            NamedColorMap::Viridis => "viridis",
            NamedColorMap::CoolWarm => "cool-warm",
        }
    }

    /// The map of a [`NamedColorMap::name`].
    #[must_use]
    pub fn from_name(name: &str) -> Option<NamedColorMap> {
        Self::all().into_iter().find(|m| m.name() == name)
    }

    /// The evenly spaced stops of the map.
    #[must_use]
    pub fn stops(self) -> &'static [[f32; 3]] {
        match self {
            NamedColorMap::Viridis => &VIRIDIS_STOPS,
            NamedColorMap::CoolWarm => &COOL_WARM_STOPS,
        }
    }

    /// The map as a [`NAMED_MAP_ENTRIES`]-entry table over `range` (a degenerate range
    /// `[v, v]` is widened to `[v - 0.5, v + 0.5]`).
    pub fn color_map(self, range: [f64; 2]) -> Result<ColorMap> {
        let [lo, hi] = range;
        let range = if lo == hi {
            [lo - 0.5, hi + 0.5]
        } else {
            range
        };
        ColorMap::from_stops(self.stops(), NAMED_MAP_ENTRIES, range)
    }
}
