//! `.btv` files that hold a BT Volume's samples and its recipe (kernel, fit,
//! refinement, boundary, shading filter, precision) instead of its ordinates: flag bit 3
//! of docs/btv-format.md. About 4 bytes per voxel instead of ~110 (a 256^3 volume: 67 MB
//! against 1.9 GB), and loaded as an on-demand BT Volume: the filter is made again and
//! ordinates only where a surface can be, with the same ordinates, bit for bit, as
//! convolving the samples again (the same deterministic filter and convolution), and the
//! shading normals of the samples (a lattice file has no samples and shades with the BT
//! gradient). Loading fits the recipe's filter again: a large radius at refinement 4 with
//! least squares takes seconds, as `btvol convolve` with those options does.

use std::io::Write;
use std::path::Path;

use super::btv::{
    check_payload, fmt_err, meta_block, parse_meta, version_for, write_header, BtvMeta, Header, Rd,
    FLAG_SAMPLES,
};
use super::{io_err, write_atomic};
use crate::btvolume::{BtVolume, Precision, WorldTransform, DEFAULT_MACROCELL};
use crate::convolve::{convolve, ConvolveOptions, ShadingFilter, Storage};
use crate::error::{invalid, try_with_capacity, Error, Result};
use crate::fit::FitMode;
use crate::kernel::{BtFilter, FilterOptions, Kernel};
use crate::lattice::LatticeDims;
use crate::volume::{Boundary, SampledVolume};

/// Bytes of the recipe at the end of a samples file's metadata block.
const RECIPE_BYTES: usize = 40;

/// How a BT Volume is made from its samples: what a samples `.btv` stores with them.
#[derive(Clone, Debug)]
pub struct Recipe {
    /// The reconstruction kernel (not [`Kernel::Custom`]: a function cannot be stored).
    pub kernel: Kernel,
    /// Fit and refinement of its BT filter.
    pub filter: FilterOptions,
    /// The convolution's boundary rule.
    pub boundary: Boundary,
    /// The filter of the shading normals.
    pub shading: ShadingFilter,
    /// Storage precision of the ordinates made on load.
    pub precision: Precision,
}

impl Recipe {
    /// The recipe of convolving with `filter` and `opts`. Loading convolves by the
    /// lattice method, on demand (the ordinates of [`crate::ConvolveMethod::Lattice`],
    /// whole or on demand; the separable and reference methods differ by rounding).
    /// `opts.method` and `opts.storage` are not stored.
    #[must_use]
    pub fn new(filter: &BtFilter, opts: &ConvolveOptions) -> Self {
        Self {
            kernel: filter.kernel().clone(),
            filter: filter.options(),
            boundary: opts.boundary,
            shading: opts.shading,
            precision: opts.precision,
        }
    }

    /// The BT Volume of `volume` by this recipe, on demand.
    pub fn make(&self, volume: &SampledVolume) -> Result<BtVolume> {
        let filter = BtFilter::new(self.kernel.clone(), self.filter)?;
        let opts = ConvolveOptions {
            boundary: self.boundary,
            precision: self.precision,
            shading: self.shading,
            storage: Storage::on_demand(),
            ..ConvolveOptions::default()
        };
        convolve(volume, &filter, &opts)
    }

    fn encode(&self) -> Result<Vec<u8>> {
        let (code, a, b, n) = match self.kernel {
            Kernel::Box => (0u32, 0.0, 0.0, 0u32),
            Kernel::Tent => (1, 0.0, 0.0, 0),
            Kernel::CubicBSpline => (2, 0.0, 0.0, 0),
            Kernel::PrefilteredBSpline => (3, 0.0, 0.0, 0),
            Kernel::CatmullRom => (4, 0.0, 0.0, 0),
            Kernel::MitchellNetravali { b, c } => (5, b, c, 0),
            Kernel::Gaussian { sigma, radius } => (6, sigma, 0.0, radius as u32),
            Kernel::Lanczos { a } => (7, 0.0, 0.0, a as u32),
            Kernel::Custom { ref name, .. } => {
                return Err(invalid(format!(
                    "the custom kernel '{name}' cannot be stored with the samples (a \
                     function is not data): store the lattice"
                )))
            }
        };
        let mut out = Vec::with_capacity(RECIPE_BYTES);
        out.extend_from_slice(&code.to_le_bytes());
        out.extend_from_slice(&a.to_le_bytes());
        out.extend_from_slice(&b.to_le_bytes());
        let fit = match self.filter.fit {
            FitMode::LeastSquares => 0u32,
            FitMode::Interpolate => 1,
        };
        let boundary = match self.boundary {
            Boundary::Clamp => 0u32,
            Boundary::Zero => 1,
            Boundary::Mirror => 2,
        };
        let shading = match self.shading {
            ShadingFilter::Kernel => 0u32,
            ShadingFilter::Smooth => 1,
        };
        for v in [n, fit, self.filter.refinement as u32, boundary, shading] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        debug_assert_eq!(out.len(), RECIPE_BYTES);
        Ok(out)
    }

    fn decode(b: &[u8], precision: Precision) -> Result<Self> {
        if b.len() != RECIPE_BYTES {
            return Err(fmt_err(format!(
                "the recipe has {} bytes, {RECIPE_BYTES} expected",
                b.len()
            )));
        }
        let mut r = Rd { b, at: 0 };
        let code = r.u32();
        let (a, c) = (r.f64(), r.f64());
        let (n, fit, refinement, boundary, shading) = (r.u32(), r.u32(), r.u32(), r.u32(), r.u32());
        // Parameters a kernel does not have are 0 (docs/btv-format.md).
        let uses = match code {
            5 => (true, true, false),
            6 => (true, false, true),
            7 => (false, false, true),
            _ => (false, false, false),
        };
        if (!uses.0 && a != 0.0) || (!uses.1 && c != 0.0) || (!uses.2 && n != 0) {
            return Err(fmt_err(format!(
                "the recipe gives kernel {code} parameters it does not have"
            )));
        }
        let kernel = match code {
            0 => Kernel::Box,
            1 => Kernel::Tent,
            2 => Kernel::CubicBSpline,
            3 => Kernel::PrefilteredBSpline,
            4 => Kernel::CatmullRom,
            5 => Kernel::MitchellNetravali { b: a, c },
            6 => Kernel::Gaussian {
                sigma: a,
                radius: n as usize,
            },
            7 => Kernel::Lanczos { a: n as usize },
            k => return Err(fmt_err(format!("unknown kernel code {k} in the recipe"))),
        };
        let fit = match fit {
            0 => FitMode::LeastSquares,
            1 => FitMode::Interpolate,
            f => return Err(fmt_err(format!("unknown fit code {f} in the recipe"))),
        };
        let boundary = match boundary {
            0 => Boundary::Clamp,
            1 => Boundary::Zero,
            2 => Boundary::Mirror,
            v => return Err(fmt_err(format!("unknown boundary code {v} in the recipe"))),
        };
        let shading = match shading {
            0 => ShadingFilter::Kernel,
            1 => ShadingFilter::Smooth,
            v => return Err(fmt_err(format!("unknown shading code {v} in the recipe"))),
        };
        Ok(Self {
            kernel,
            filter: FilterOptions {
                fit,
                refinement: refinement as usize,
            },
            boundary,
            shading,
            precision,
        })
    }
}

/// Encodes `volume`'s samples and `recipe` as `.btv` bytes (a samples file).
pub fn encode_btv_samples(
    volume: &SampledVolume,
    recipe: &Recipe,
    meta: &BtvMeta,
) -> Result<Vec<u8>> {
    let r = recipe.filter.refinement;
    recipe.kernel.validate()?;
    if !(1..=4).contains(&r) {
        return Err(invalid(format!("filter refinement {r} must be in 1..=4")));
    }
    let dims = volume.dims();
    if dims.iter().any(|&n| n < 2) {
        return Err(invalid(format!(
            "a volume of {dims:?} samples has no cubes to store"
        )));
    }
    // What loading makes: an on-demand BT Volume of these cubes.
    let cubes = dims.map(|n| (n - 1) * r);
    LatticeDims::checked_within(cubes, crate::ondemand::MAX_POINTS, "the samples file")?;
    let t = volume.transform();
    let version = version_for(&t, true);
    let block = meta_block(meta, &t, version, &recipe.encode()?)?;
    let n = volume.data().len();
    let mut out = write_header(
        &Header {
            version,
            flags: FLAG_SAMPLES,
            cubes,
            refinement: r as u32,
            prec_code: match recipe.precision {
                Precision::F32 => 0,
                Precision::F16 => 1,
            },
            macrocell: DEFAULT_MACROCELL as u32,
            transform: t,
            window: [0.0; 2],
            threshold: 0.0,
            payload_len: 4 * n,
            stored: n,
            flat: 0,
        },
        meta,
        &block,
    )?;
    let start = out.len();
    // Samples x fastest: the volume's memory order.
    for v in volume.data().iter() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Writes a samples `.btv` file atomically (see [`encode_btv_samples`]).
pub fn save_btv_samples(
    path: impl AsRef<Path>,
    volume: &SampledVolume,
    recipe: &Recipe,
    meta: &BtvMeta,
) -> Result<()> {
    let path = path.as_ref();
    let bytes = encode_btv_samples(volume, recipe, meta)?;
    write_atomic(path, |w: &mut dyn Write| {
        w.write_all(&bytes).map_err(|e| io_err(path, e))
    })
}

/// What [`super::btv::decode`] read of a samples file's header before handing it over.
pub(super) struct SamplesHeader {
    pub version: u32,
    pub flags: u32,
    pub cubes: [usize; 3],
    pub refinement: usize,
    pub precision: Precision,
    pub transform: WorldTransform,
    pub hend: usize,
    pub payload_len: u64,
    pub stored: u64,
    pub flat: u64,
}

/// Decodes a samples file: the samples, the recipe, then the on-demand BT Volume.
pub(super) fn decode_samples(bytes: &[u8], h: SamplesHeader) -> Result<(BtVolume, BtvMeta)> {
    let r = h.refinement;
    if h.cubes.iter().any(|c| c % r != 0) {
        return Err(fmt_err(format!(
            "cube counts {:?} are not whole voxels at refinement {r}",
            h.cubes
        )));
    }
    let dims = h.cubes.map(|c| c / r + 1);
    // The lattice limit bounds the sample count: no overflow below.
    let n = dims[0] * dims[1] * dims[2];
    if h.stored != n as u64 || h.flat != 0 || h.payload_len != 4 * n as u64 {
        return Err(fmt_err(format!(
            "a samples file of {dims:?} samples declares {} stored values, {} flat cubes and \
             {} payload bytes",
            h.stored, h.flat, h.payload_len
        )));
    }
    let payload = check_payload(bytes, h.hend, h.payload_len)?;
    let mut transform = h.transform;
    let m = &bytes[super::btv::FIXED_HEADER_BYTES..h.hend];
    let (meta, at) = parse_meta(m, h.version, h.flags, &mut transform)?;
    let recipe = Recipe::decode(&m[at..], h.precision)?;
    if recipe.filter.refinement != r {
        return Err(fmt_err(format!(
            "the recipe's refinement {} is not the header's {r}",
            recipe.filter.refinement
        )));
    }
    let mut values = try_with_capacity(n, "the samples")?;
    values.extend(
        payload
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
    );
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(fmt_err(format!("sample {i} is {} (not finite)", values[i])));
    }
    let arr =
        ndarray::Array3::from_shape_vec((dims[2], dims[1], dims[0]), values).map_err(fmt_err)?;
    let volume = SampledVolume::from_f32_array(arr, transform).map_err(fmt_err)?;
    // A recipe a file cannot hold (bad kernel parameters) is the file's fault.
    let bt = recipe.make(&volume).map_err(|e| match e {
        Error::InvalidArgument(m) => fmt_err(format!("the recipe: {m}")),
        e => e,
    })?;
    if bt.dims().cubes != h.cubes {
        return Err(fmt_err(format!(
            "the recipe makes {:?} cubes, the header says {:?}",
            bt.dims().cubes,
            h.cubes
        )));
    }
    Ok((bt, meta))
}
