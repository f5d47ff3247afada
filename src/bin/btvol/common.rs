//! What every subcommand shares: the input (a file or an embedded synthetic volume),
//! the kernel options, value parsers, progress bars and number formatting.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use btvol::io::{self, BtvMeta, DType, Endian, RawSpec, ReadOptions};
use btvol::{
    convolve::convolve_owned, defaults, Boundary, BtFilter, BtVolume, ConvolveMethod,
    ConvolveOptions, FilterOptions, FitMode, IsoChoice, Kernel, Precision, Progress, SampledVolume,
    ShadingFilter, Storage, WorldTransform,
};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};

/// The error type of the command line: any error, shown as one line.
pub type Res<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// Samples per edge of the embedded default volume.
pub const DEFAULT_SIZE: usize = 64;
/// Largest edge of a synthetic volume.
const MAX_SYNTHETIC: usize = 1024;

/// The embedded synthetic volumes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Synthetic {
    /// C60 electron-density-like volume, values 0..255 (the default input).
    Bucky,
    /// Marschner-Lobb test function, values 0..1.
    Ml,
}

/// Sample types of raw files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RawType {
    /// Unsigned 8-bit.
    U8,
    /// Signed 8-bit.
    I8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// Unsigned 32-bit.
    U32,
    /// Signed 32-bit.
    I32,
    /// 32-bit float.
    F32,
    /// 64-bit float.
    F64,
}

impl From<RawType> for DType {
    fn from(t: RawType) -> DType {
        match t {
            RawType::U8 => DType::U8,
            RawType::I8 => DType::I8,
            RawType::U16 => DType::U16,
            RawType::I16 => DType::I16,
            RawType::U32 => DType::U32,
            RawType::I32 => DType::I32,
            RawType::F32 => DType::F32,
            RawType::F64 => DType::F64,
        }
    }
}

/// Byte orders of raw files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RawEndian {
    /// Least significant byte first.
    Little,
    /// Most significant byte first.
    Big,
}

/// The input of a subcommand.
#[derive(clap::Args, Clone, Debug)]
pub struct InputArgs {
    /// Input: a .btv file or a volume (.nrrd .nhdr .mha .mhd .nii .nii.gz .npy .npz
    /// .dx .inv3 .vtk .vti, a DICOM series: its directory or one of its files, or raw
    /// with --raw-dims). Default: the embedded synthetic bucky 64^3.
    pub input: Option<PathBuf>,
    /// Use an embedded synthetic volume instead of a file: bucky or ml, optionally
    /// with its samples per edge (`ml:24`) [default size: 64].
    #[arg(long, value_name = "NAME[:N]", value_parser = parse_synthetic, conflicts_with = "input", help_heading = "Input")]
    pub synthetic: Option<(Synthetic, Option<usize>)>,
    /// The array to read: of a .npz file (default: the first), or the point array of
    /// a .vti file (default: its active scalars).
    #[arg(long, value_name = "NAME", help_heading = "Input")]
    pub array: Option<String>,
    /// Read INPUT as headerless raw samples of this many samples per axis (x fastest).
    #[arg(long, value_name = "NX,NY,NZ", value_parser = parse_dims, help_heading = "Input")]
    pub raw_dims: Option<[usize; 3]>,
    /// Sample type of a raw file.
    #[arg(
        long,
        value_enum,
        default_value = "u8",
        requires = "raw_dims",
        help_heading = "Input"
    )]
    pub raw_type: RawType,
    /// Byte order of a raw file.
    #[arg(
        long,
        value_enum,
        default_value = "little",
        requires = "raw_dims",
        help_heading = "Input"
    )]
    pub raw_endian: RawEndian,
    /// Bytes to skip at the start of a raw file.
    #[arg(
        long,
        default_value_t = 0,
        requires = "raw_dims",
        help_heading = "Input"
    )]
    pub raw_skip: u64,
    /// World size of a voxel per axis (overrides the file's spacing).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_positive3, help_heading = "Input")]
    pub spacing: Option<[f64; 3]>,
    /// Keep only samples x0..x1, y0..y1, z0..z1 (half-open sample index ranges) of a
    /// sampled volume, e.g. to cut away a CT table.
    #[arg(long, value_name = "X0,Y0,Z0,X1,Y1,Z1", value_parser = parse_crop, help_heading = "Input")]
    pub crop: Option<[usize; 6]>,
    /// Let a detached header (.nhdr, .mhd) name a data file outside its own
    /// directory (absolute paths, `..`, symbolic links leading out).
    #[arg(long, help_heading = "Input")]
    pub allow_detached_outside: bool,
}

/// Reconstruction kernels by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum KernelName {
    /// Catmull-Rom spline (interpolating cubic).
    CatmullRom,
    /// Uniform cubic B-spline (smooth, does not interpolate).
    #[value(name = "cubic-bspline", alias = "bspline")]
    Bspline,
    /// Cubic B-spline after the interpolating prefilter (the default).
    PrefilteredBspline,
    /// Mitchell-Netravali with --b and --c.
    #[value(name = "mitchell-netravali", alias = "mitchell")]
    Mitchell,
    /// Gaussian with --sigma and --radius.
    Gaussian,
    /// Lanczos windowed sinc with --radius lobes.
    Lanczos,
    /// Trilinear.
    Tent,
    /// Nearest neighbour.
    Box,
}

/// Fit modes of the BT filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FitName {
    /// Global least squares with zero boundary (the paper).
    LeastSquares,
    /// Interpolation at every lattice point.
    Interpolate,
}

/// Convolution algorithms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodName {
    /// Phase-split lattice convolution (any kernel).
    Lattice,
    /// Separable 1D passes (separable kernels; equals an interpolated filter).
    Separable,
}

/// How a convolved volume holds its ordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StorageName {
    /// Made brick by brick where a requested surface can be, and cached (lattice method).
    OnDemand,
    /// The whole lattice at once (27 values per voxel).
    Lattice,
}

/// Shading filters (what the normals of a convolved volume come from).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ShadingName {
    /// The reconstruction kernel's own gradient.
    Kernel,
    /// A Gaussian (sigma 0.7) of the samples: as smooth as marching cubes' normals.
    Smooth,
    /// The BT field's own gradient (exact for the BT surface, seams across faces).
    Bt,
}

/// Boundary rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BoundaryName {
    /// Repeat the edge sample.
    Clamp,
    /// Zero outside.
    Zero,
    /// Reflect about the edge sample.
    Mirror,
}

/// How a sampled volume becomes a BT Volume.
#[derive(clap::Args, Clone, Debug)]
pub struct KernelArgs {
    /// Reconstruction kernel.
    #[arg(
        long,
        value_enum,
        default_value = btvol::defaults::KERNEL_NAME,
        help_heading = "Kernel"
    )]
    pub kernel: KernelName,
    /// Where shading normals come from: the kernel's gradient, a smooth Gaussian of the
    /// samples (as smooth as marching cubes'), or the BT field's own gradient (always,
    /// for a lattice .btv input: it keeps no samples).
    #[arg(
        long,
        value_enum,
        default_value = btvol::defaults::SHADING_NAME,
        help_heading = "Kernel"
    )]
    pub shading: ShadingName,
    /// Gaussian standard deviation in voxels [default: 1].
    #[arg(long, help_heading = "Kernel")]
    pub sigma: Option<f64>,
    /// Support radius in voxels of the Gaussian [default: 3] or Lanczos lobes [default: 3].
    #[arg(long, help_heading = "Kernel")]
    pub radius: Option<usize>,
    /// Mitchell-Netravali B [default: 1/3].
    #[arg(long, help_heading = "Kernel")]
    pub b: Option<f64>,
    /// Mitchell-Netravali C [default: 1/3].
    #[arg(long, help_heading = "Kernel")]
    pub c: Option<f64>,
    /// How the kernel is fitted into a BT filter.
    #[arg(
        long,
        value_enum,
        default_value = btvol::defaults::FIT_NAME,
        help_heading = "Kernel"
    )]
    pub fit: FitName,
    /// Cubes per voxel edge, 1..=4 (higher follows the kernel more closely).
    #[arg(long, default_value_t = btvol::defaults::REFINEMENT, help_heading = "Kernel")]
    pub refinement: usize,
    /// Convolution algorithm.
    #[arg(long, value_enum, default_value = "lattice", help_heading = "Kernel")]
    pub method: MethodName,
    /// Rule for samples outside the volume.
    #[arg(long, value_enum, default_value = "clamp", help_heading = "Kernel")]
    pub boundary: BoundaryName,
    /// How ordinates are held by render, mesh and info: made only for the bricks a
    /// requested surface can pass through (same images and meshes, a fraction of the
    /// memory), or the whole lattice (`convolve` always makes it whole; `view` always
    /// makes bricks on demand). `--method separable` makes the whole lattice.
    #[arg(long, value_enum, default_value = "on-demand", help_heading = "Kernel")]
    pub storage: StorageName,
    /// Brick cache budget of on-demand storage, in MB [default: half the memory limit].
    #[arg(long, help_heading = "Kernel")]
    pub cache_mb: Option<usize>,
    /// Brick edge of on-demand storage, in BT cubes.
    #[arg(long, default_value_t = btvol::defaults::BRICK_CUBES, help_heading = "Kernel")]
    pub brick_cubes: usize,
}

impl KernelArgs {
    /// The normals of renders and meshes: the BT gradient for `--shading bt`, else the
    /// reconstruction's that the convolution kept.
    #[must_use]
    pub fn normals(&self) -> btvol::Normals {
        match self.shading {
            ShadingName::Bt => btvol::Normals::Bt,
            _ => btvol::Normals::Reconstruction,
        }
    }

    /// The kernel, checking that parameters are only given to kernels that take them.
    pub fn kernel(&self) -> Res<Kernel> {
        let k = self.kernel;
        let only = |given: bool, name: &str, kernels: &str| -> Res<()> {
            if given {
                return Err(format!("--{name} applies only to --kernel {kernels}").into());
            }
            Ok(())
        };
        only(
            self.sigma.is_some() && k != KernelName::Gaussian,
            "sigma",
            "gaussian",
        )?;
        only(
            self.radius.is_some() && !matches!(k, KernelName::Gaussian | KernelName::Lanczos),
            "radius",
            "gaussian or lanczos",
        )?;
        only(
            self.b.is_some() && k != KernelName::Mitchell,
            "b",
            "mitchell",
        )?;
        only(
            self.c.is_some() && k != KernelName::Mitchell,
            "c",
            "mitchell",
        )?;
        let kernel = match k {
            KernelName::CatmullRom => Kernel::CatmullRom,
            KernelName::Bspline => Kernel::CubicBSpline,
            KernelName::PrefilteredBspline => Kernel::PrefilteredBSpline,
            KernelName::Mitchell => Kernel::MitchellNetravali {
                b: self.b.unwrap_or(defaults::MITCHELL_BC.0),
                c: self.c.unwrap_or(defaults::MITCHELL_BC.1),
            },
            KernelName::Gaussian => Kernel::Gaussian {
                sigma: self.sigma.unwrap_or(defaults::GAUSSIAN_SIGMA),
                radius: self.radius.unwrap_or(defaults::GAUSSIAN_RADIUS),
            },
            KernelName::Lanczos => Kernel::Lanczos {
                a: self.radius.unwrap_or(defaults::LANCZOS_LOBES),
            },
            KernelName::Tent => Kernel::Tent,
            KernelName::Box => Kernel::Box,
        };
        kernel.validate()?;
        Ok(kernel)
    }

    /// The BT filter (least-squares fits take a moment: a spinner shows it).
    pub fn filter(&self) -> Res<BtFilter> {
        let kernel = self.kernel()?;
        let fit = match self.fit {
            FitName::LeastSquares => FitMode::LeastSquares,
            FitName::Interpolate => FitMode::Interpolate,
        };
        let opts = FilterOptions {
            fit,
            refinement: self.refinement,
        };
        with_bar(format!("fitting the {} filter", kernel.name()), |p| {
            BtFilter::new_with_progress(kernel, opts, p)
        })
    }

    /// The storage of render, mesh and info.
    #[must_use]
    pub fn storage(&self) -> Storage {
        match (self.storage, self.method) {
            (StorageName::OnDemand, MethodName::Lattice) => Storage::OnDemand {
                brick_cubes: self.brick_cubes,
                cache_bytes: self
                    .cache_mb
                    .map_or_else(defaults::cache_budget, |mb| mb.saturating_mul(1 << 20)),
            },
            _ => Storage::Lattice,
        }
    }

    /// Convolution options with the given output precision and storage.
    pub fn convolve_options(&self, precision: Precision, storage: Storage) -> ConvolveOptions {
        ConvolveOptions {
            boundary: match self.boundary {
                BoundaryName::Clamp => Boundary::Clamp,
                BoundaryName::Zero => Boundary::Zero,
                BoundaryName::Mirror => Boundary::Mirror,
            },
            method: match self.method {
                MethodName::Lattice => ConvolveMethod::Lattice,
                MethodName::Separable => ConvolveMethod::Separable,
            },
            precision,
            shading: match self.shading {
                ShadingName::Kernel => ShadingFilter::Kernel,
                ShadingName::Smooth => ShadingFilter::Smooth,
                // The normals of rendering and meshing choose the BT gradient instead.
                ShadingName::Bt => ShadingFilter::Kernel,
            },
            storage,
        }
    }
}

/// A loaded input.
pub enum Input {
    /// A BT Volume read from a .btv file, with its metadata and the file's bytes.
    Bt {
        /// The volume.
        bt: Box<BtVolume>,
        /// Its metadata.
        meta: BtvMeta,
        /// The file.
        path: PathBuf,
        /// The file's bytes (for the header's culling fields).
        bytes: Vec<u8>,
    },
    /// A sampled volume and a description of where it came from.
    Volume(SampledVolume, String),
}

impl InputArgs {
    /// Loads the input: the file, the synthetic volume asked for, or the default.
    pub fn load(&self) -> Res<Input> {
        let Some(path) = &self.input else {
            let (which, n) = self.synthetic.unwrap_or((Synthetic::Bucky, None));
            let n = n.unwrap_or(DEFAULT_SIZE);
            if !(2..=MAX_SYNTHETIC).contains(&n) {
                return Err(format!(
                    "a synthetic volume of {n} samples per edge: must be in 2..={MAX_SYNTHETIC}"
                )
                .into());
            }
            let (vol, name) = match which {
                Synthetic::Bucky => (btvol::synthetic::bucky(n)?, "bucky"),
                Synthetic::Ml => (btvol::synthetic::marschner_lobb_volume(n)?, "ml"),
            };
            let vol = self.spacing_and_crop(vol)?;
            return Ok(Input::Volume(vol, format!("synthetic {name} {n}^3")));
        };
        if !path.exists() {
            return Err(format!("{}: no such file", path.display()).into());
        }
        if self.raw_dims.is_none() && io::is_btv_file(path) {
            if self.spacing.is_some() || self.crop.is_some() {
                return Err("--spacing and --crop apply to sampled volumes, not .btv files".into());
            }
            let sp = spinner(format!("reading {}", path.display()));
            let bytes = io::read_file(path)?;
            let (bt, meta) = io::decode(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            sp.finish_and_clear();
            return Ok(Input::Bt {
                bt: Box::new(bt),
                meta,
                path: path.clone(),
                bytes,
            });
        }
        let raw = self.raw_dims.map(|dims| RawSpec {
            dims,
            dtype: self.raw_type.into(),
            endian: match self.raw_endian {
                RawEndian::Little => Endian::Little,
                RawEndian::Big => Endian::Big,
            },
            spacing: self.spacing.unwrap_or([1.0; 3]),
            origin: [0.0; 3],
            header_skip: self.raw_skip,
        });
        let sp = spinner(format!("reading {}", path.display()));
        let vol = io::read_volume(
            path,
            &ReadOptions {
                raw,
                npz_array: self.array.clone(),
                allow_outside_dir: self.allow_detached_outside,
            },
        );
        sp.finish_and_clear();
        let vol = self.spacing_and_crop(vol?)?;
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        Ok(Input::Volume(vol, name))
    }

    /// Applies `--spacing` and `--crop`.
    fn spacing_and_crop(&self, vol: SampledVolume) -> Res<SampledVolume> {
        if self.spacing.is_none() && self.crop.is_none() {
            return Ok(vol);
        }
        let n = vol.dims();
        let [x0, y0, z0, x1, y1, z1] = self.crop.unwrap_or([0, 0, 0, n[0], n[1], n[2]]);
        if x1 > n[0] || y1 > n[1] || z1 > n[2] {
            return Err(format!(
                "--crop {x0},{y0},{z0},{x1},{y1},{z1} reaches outside the {} samples",
                dims3(n)
            )
            .into());
        }
        // The new spacing, then the crop's first sample where that grid puts it (along
        // the volume's own axes: a rotated grid stays rotated).
        let t = WorldTransform {
            spacing: self.spacing.unwrap_or(vol.transform().spacing),
            ..vol.transform()
        };
        let origin = t.to_world([x0 as f64, y0 as f64, z0 as f64]);
        let data = vol.data().slice(ndarray::s![z0..z1, y0..y1, x0..x1]);
        Ok(SampledVolume::from_array(
            data,
            WorldTransform { origin, ..t },
        )?)
    }

    /// The input as a BT Volume: a .btv as it is, a volume convolved with `kernel`.
    pub fn load_bt(&self, kernel: &KernelArgs) -> Res<(BtVolume, BtvMeta)> {
        match self.load()? {
            Input::Bt { bt, meta, .. } => Ok((*bt, meta)),
            Input::Volume(vol, name) => {
                let (bt, meta, _) =
                    convolve_volume(vol, &name, kernel, Precision::F32, kernel.storage())?;
                Ok((bt, meta))
            }
        }
    }
}

/// Convolves with a progress bar, giving up the volume (so that it is not held twice);
/// returns the BT Volume, its metadata and the time taken by the convolution itself.
pub fn convolve_volume(
    vol: SampledVolume,
    name: &str,
    kernel: &KernelArgs,
    precision: Precision,
    storage: Storage,
) -> Res<(BtVolume, BtvMeta, Duration)> {
    let filter = kernel.filter()?;
    let opts = kernel.convolve_options(precision, storage);
    let t = Instant::now();
    let bt = with_bar(format!("convolving with {}", filter.kernel().name()), |p| {
        convolve_owned(vol, &filter, &opts, p)
    })?;
    Ok((bt, BtvMeta::from_filter(&filter, name), t.elapsed()))
}

/// Set by the first Ctrl-C (see [`catch_interrupts`]); long calls then stop.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Ctrl-C stops the running long call cleanly (its temporary files removed, nothing
/// written); a second Ctrl-C exits at once with status 130.
pub fn catch_interrupts() {
    // Without a handler (e.g. none can be installed), Ctrl-C keeps its default.
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::Relaxed) {
            std::process::exit(130);
        }
    });
}

/// Whether Ctrl-C was pressed.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::Relaxed)
}

/// Runs a long call with a progress bar titled `msg` (drawn on stderr when it is a
/// terminal) that Ctrl-C cancels.
pub fn with_bar<T>(msg: String, work: impl FnOnce(&Progress) -> btvol::Result<T>) -> Res<T> {
    let bar = progress_bar(msg);
    let report = |f: f64| {
        bar.set_position((f * 1000.0) as u64);
        !interrupted()
    };
    let out = work(&Progress::new(&report));
    bar.finish_and_clear();
    Ok(out?)
}

/// A progress bar over [0, 1000] (drawn on stderr only when it is a terminal).
pub fn progress_bar(msg: String) -> ProgressBar {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{msg:>24} [{bar:40}] {percent:>3}% {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(msg);
    bar
}

/// A spinner for work without progress reports.
pub fn spinner(msg: String) -> ProgressBar {
    let sp = ProgressBar::new_spinner();
    sp.set_style(
        ProgressStyle::with_template("{spinner} {msg} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    sp.set_message(msg);
    sp.enable_steady_tick(Duration::from_millis(100));
    sp
}

/// Parses `bucky`, `ml`, `bucky:N`.
pub fn parse_synthetic(s: &str) -> std::result::Result<(Synthetic, Option<usize>), String> {
    let (name, n) = match s.split_once(':') {
        Some((a, b)) => (a, Some(b)),
        None => (s, None),
    };
    let which = Synthetic::from_str(name.trim(), true)
        .map_err(|_| format!("'{name}' is not a synthetic volume (bucky, ml)"))?;
    let n = n
        .map(|t| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| format!("'{t}' is not a size"))
        })
        .transpose()?;
    Ok((which, n))
}

/// `--size N`: samples per edge of the synthetic volume (for the subcommands whose
/// `--size` is not an image size).
#[derive(clap::Args, Clone, Debug)]
pub struct SizeArg {
    /// Samples per edge of the synthetic volume [default: 64].
    #[arg(long, value_name = "N", requires = "synthetic", help_heading = "Input")]
    pub size: Option<usize>,
}

impl InputArgs {
    /// Applies `--size N` to the synthetic volume.
    pub fn with_size(&self, s: &SizeArg) -> InputArgs {
        let mut a = self.clone();
        if let (Some(n), Some((w, _))) = (s.size, a.synthetic) {
            a.synthetic = Some((w, Some(n)));
        }
        a
    }
}

/// Splits `a,b,c` into exactly `n` trimmed parts.
fn split_n(s: &str, n: usize) -> std::result::Result<Vec<&str>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!(
            "expected {n} comma-separated values, got {}",
            parts.len()
        ));
    }
    Ok(parts)
}

/// Parses a finite number.
pub fn parse_finite(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("'{s}' is not a finite number")),
    }
}

/// Parses `nx,ny,nz` (each >= 1).
pub fn parse_dims(s: &str) -> std::result::Result<[usize; 3], String> {
    let p = split_n(s, 3)?;
    let mut out = [0usize; 3];
    for (o, t) in out.iter_mut().zip(p) {
        *o = t
            .parse::<usize>()
            .ok()
            .filter(|&v| v >= 1)
            .ok_or_else(|| format!("'{t}' is not a positive integer"))?;
    }
    Ok(out)
}

/// Parses `x,y,z` finite numbers.
pub fn parse_vec3(s: &str) -> std::result::Result<[f64; 3], String> {
    let p = split_n(s, 3)?;
    Ok([
        parse_finite(p[0])?,
        parse_finite(p[1])?,
        parse_finite(p[2])?,
    ])
}

/// Parses `x,y,z` positive finite numbers.
pub fn parse_positive3(s: &str) -> std::result::Result<[f64; 3], String> {
    let v = parse_vec3(s)?;
    if v.iter().any(|&x| x <= 0.0) {
        return Err(format!("'{s}': every value must be > 0"));
    }
    Ok(v)
}

/// Parses `x0,y0,z0,x1,y1,z1` with every range non-empty.
pub fn parse_crop(s: &str) -> std::result::Result<[usize; 6], String> {
    let p = split_n(s, 6)?;
    let mut v = [0usize; 6];
    for (o, t) in v.iter_mut().zip(p) {
        *o = t
            .parse()
            .map_err(|_| format!("'{t}' is not a sample index"))?;
    }
    if (0..3).any(|k| v[k] >= v[k + 3]) {
        return Err(format!("'{s}': every range lo..hi needs lo < hi"));
    }
    Ok(v)
}

/// Parses `lo,hi` with `lo <= hi`.
pub fn parse_window(s: &str) -> std::result::Result<[f64; 2], String> {
    let p = split_n(s, 2)?;
    let (lo, hi) = (parse_finite(p[0])?, parse_finite(p[1])?);
    if lo > hi {
        return Err(format!("'{s}': lo must be <= hi"));
    }
    Ok([lo, hi])
}

/// Parses `#rrggbb` (the `#` is optional) into [0, 1] channels.
pub fn parse_color(s: &str) -> std::result::Result<[f32; 3], String> {
    let h = s.trim().trim_start_matches('#');
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(format!("'{s}' is not a colour of the form #rrggbb"));
    }
    let ch = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).map_or(0.0, |v| v as f32 / 255.0);
    Ok([ch(0), ch(2), ch(4)])
}

/// Megabytes, for messages.
#[must_use]
pub fn mb(bytes: usize) -> f64 {
    bytes as f64 / 1e6
}

/// `a x b x c`.
#[must_use]
pub fn dims3(d: [usize; 3]) -> String {
    format!("{}x{}x{}", d[0], d[1], d[2])
}

/// Seconds with millisecond resolution.
#[must_use]
pub fn secs(d: Duration) -> String {
    format!("{:.3} s", d.as_secs_f64())
}

/// Input voxels a BT Volume covers (one voxel = `refinement^3` cubes).
#[must_use]
pub fn voxels(bt: &BtVolume) -> f64 {
    bt.dims().cube_count() as f64 / bt.refinement().pow(3) as f64
}

/// Parses an iso level: a value, a percentile (`p95`) or `otsu`.
pub fn parse_iso_choice(s: &str) -> std::result::Result<IsoChoice, String> {
    IsoChoice::parse(s).map_err(|e| match e {
        btvol::Error::InvalidArgument(m) => m,
        e => e.to_string(),
    })
}

/// The iso values of `choices`; when there are none, [`btvol::synthetic::BUCKY_ISO`]
/// (50) for the bucky, else Otsu's threshold ([`btvol::iso::default_iso`]).
#[must_use]
pub fn resolve_isos(bt: &BtVolume, meta: &BtvMeta, choices: &[IsoChoice]) -> Vec<f64> {
    if choices.is_empty() && meta.source.starts_with("synthetic bucky") {
        return vec![btvol::synthetic::BUCKY_ISO];
    }
    btvol::iso::resolve_isos(bt, choices)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_background_is_the_library_default() {
        assert_eq!(
            parse_color(btvol::defaults::BACKGROUND_HEX),
            Ok(btvol::defaults::BACKGROUND)
        );
    }

    #[test]
    fn parsers() {
        assert_eq!(parse_dims("4, 5,6"), Ok([4, 5, 6]));
        assert!(parse_dims("4,5").is_err());
        assert!(parse_dims("0,5,6").is_err());
        assert_eq!(parse_vec3("1,-2,3.5"), Ok([1.0, -2.0, 3.5]));
        assert!(parse_vec3("1,nan,3").is_err());
        assert!(parse_positive3("1,0,1").is_err());
        assert_eq!(parse_window("-1,2"), Ok([-1.0, 2.0]));
        assert!(parse_window("2,1").is_err());
        assert_eq!(parse_crop("1,2,3,4,5,6"), Ok([1, 2, 3, 4, 5, 6]));
        assert!(parse_crop("1,2,3,1,5,6").is_err());
        assert_eq!(parse_color("#ff0000"), Ok([1.0, 0.0, 0.0]));
        assert!(parse_color("#ff00").is_err());
        assert!(parse_color("#gg0000").is_err());
        assert_eq!(parse_synthetic("ml:24"), Ok((Synthetic::Ml, Some(24))));
        assert_eq!(parse_synthetic("bucky"), Ok((Synthetic::Bucky, None)));
        assert!(parse_synthetic("foo").is_err());
    }
}
