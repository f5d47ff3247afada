//! `btvol info`: what a .btv file (or a volume, convolved in memory) holds.

use btvol::io::BtvMeta;
use btvol::iso::HISTOGRAM_BINS;
use btvol::{BtVolume, Histogram, Precision};

use crate::common::{
    convolve_volume, dims3, mb, voxels, Input, InputArgs, KernelArgs, Res, SizeArg,
};

/// The paper's storage: ~120 floats per voxel.
const PAPER_BYTES_PER_VOXEL: f64 = 480.0;

/// Print dims, sizes, value range, precision, memory, culling and kernel of a BT Volume.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    input: InputArgs,
    #[command(flatten)]
    size: SizeArg,
    #[command(flatten)]
    kernel: KernelArgs,
}

/// The culling fields of a .btv header (see docs/btv-format.md).
struct Culling {
    window: Option<[f64; 2]>,
    flat_threshold: Option<f64>,
    kept_cubes: usize,
    flat_cubes: usize,
    stored_points: usize,
}

/// Reads the culling fields of a file that has already decoded successfully.
fn culling(bytes: &[u8], bt: &BtVolume) -> Option<Culling> {
    let u32_at = |o: usize| Some(u32::from_le_bytes(bytes.get(o..o + 4)?.try_into().ok()?));
    let u64_at = |o: usize| Some(u64::from_le_bytes(bytes.get(o..o + 8)?.try_into().ok()?));
    let f64_at = |o: usize| Some(f64::from_le_bytes(bytes.get(o..o + 8)?.try_into().ok()?));
    let flags = u32_at(12)?;
    if flags & 3 == 0 {
        return None;
    }
    let meta_len = u32_at(52)? as usize;
    let ncubes = bt.dims().cube_count();
    let nmacro: usize = bt.macro_dims().iter().product();
    let mask_at = btvol::io::btv::FIXED_HEADER_BYTES + meta_len + 4 + 8 * nmacro + 8 * ncubes;
    let mask = bytes.get(mask_at..mask_at + ncubes.div_ceil(8))?;
    Some(Culling {
        window: if flags & 1 != 0 {
            Some([f64_at(104)?, f64_at(112)?])
        } else {
            None
        },
        flat_threshold: if flags & 2 != 0 { f64_at(120) } else { None },
        kept_cubes: mask.iter().map(|b| b.count_ones() as usize).sum(),
        flat_cubes: u64_at(144)? as usize,
        stored_points: u64_at(136)? as usize,
    })
}

/// The data histogram as text and the iso levels it suggests.
fn print_levels(h: &Histogram, of: &str) {
    outln!("histogram of {of} ({} values):", h.total());
    for line in h.text(16, 40).lines() {
        outln!("  {line}");
    }
    let p = |v: f64| format!("{:.6}", h.percentile(v));
    outln!(
        "suggested iso levels: otsu {:.6}, p50 {}, p90 {}, p95 {}, p99 {} (--iso otsu, --iso p95, ...)",
        h.otsu(),
        p(50.0),
        p(90.0),
        p(95.0),
        p(99.0)
    );
}

/// Which iso levels a culled BT Volume renders exactly.
fn print_kept(bt: &BtVolume) {
    let k = bt.kept_levels();
    if let Some([lo, hi]) = k.window {
        outln!("exact iso levels: [{lo}, {hi}] only (cull window); other levels are refused");
    }
    if !k.flat.is_empty() {
        let shown: Vec<String> = k
            .flat
            .iter()
            .take(4)
            .map(|r| format!("[{}, {}]", r[0], r[1]))
            .collect();
        outln!(
            "lossy iso levels: {} ranges of flat-stored cubes are refused: {}{}",
            k.flat.len(),
            shown.join(", "),
            if k.flat.len() > 4 { ", ..." } else { "" }
        );
    }
}

fn print_bt(bt: &BtVolume, meta: &BtvMeta) {
    let d = bt.dims();
    let r = bt.refinement();
    let samples = d.cubes.map(|c| c / r + 1);
    let t = bt.transform();
    outln!("dims: {} samples", dims3(samples));
    outln!(
        "cubes: {} ({} cubes, {} tetrahedra), refinement {r}",
        dims3(d.cubes),
        d.cube_count(),
        6 * d.cube_count()
    );
    outln!("lattice: {} ordinates", dims3(d.points()));
    outln!("spacing: {:?}, origin: {:?}", t.spacing, t.origin);
    if !t.is_axis_aligned() {
        outln!("{}", direction_line(&t));
    }
    let (lo, hi) = bt.world_bounds();
    outln!("world bounds: {lo:?} .. {hi:?}");
    let [vlo, vhi] = bt.value_range();
    if bt.is_on_demand() {
        outln!("value bound: [{vlo}, {vhi}] (from the samples; the field lies inside)");
    } else {
        outln!("value range: [{vlo}, {vhi}]");
    }
    let p = match bt.precision() {
        Precision::F32 => "f32",
        Precision::F16 => "f16",
    };
    outln!("precision: {p}");
    if let Some(c) = bt.cache_stats() {
        let whole = d.points().iter().product::<usize>() * if p == "f16" { 2 } else { 4 };
        outln!(
            "storage: on demand, {} bricks of {}^3 cubes ({} made, {} cached keeping {} of \
             the {} cubes made: {:.2} MB of a {:.0} MB budget); the whole lattice would take \
             {:.2} MB",
            c.bricks,
            c.brick_cubes,
            c.made,
            c.cached,
            c.cubes_kept,
            c.cubes_made,
            mb(c.cached_bytes),
            mb(c.budget),
            mb(whole)
        );
    }
    let bpv = bt.bytes_per_voxel();
    outln!(
        "memory: {:.2} MB, {bpv:.1} B per voxel ({:.1}x less than the paper's ~480 B = 120 floats)",
        mb(bt.memory_bytes()),
        PAPER_BYTES_PER_VOXEL / bpv
    );
    if meta.kernel.is_empty() {
        outln!("kernel: (not recorded)");
    } else {
        outln!("kernel: {} ({})", meta.kernel, meta.fit_mode);
    }
    if let Some(e) = meta.kernel_error {
        outln!(
            "kernel error: max {:.3e}, rms {:.3e} (kernel peak {:.3e}; max is {:.3}% of the peak)",
            e.max_abs,
            e.rms,
            e.peak,
            100.0 * e.max_abs / e.peak.max(f64::MIN_POSITIVE)
        );
    }
    if !meta.source.is_empty() {
        outln!("source: {}", meta.source);
    }
}

/// Runs the subcommand.
pub fn run(a: &Args) -> Res<()> {
    match a.input.with_size(&a.size).load()? {
        Input::Bt {
            bt,
            meta,
            path,
            bytes,
        } => {
            let d = bt.dims();
            outln!(
                "file: {} ({:.2} MB, {:.1} B per voxel)",
                path.display(),
                mb(bytes.len()),
                bytes.len() as f64 / voxels(&bt)
            );
            print_bt(&bt, &meta);
            print_levels(
                &Histogram::of_bt(&bt, HISTOGRAM_BINS),
                "the values at the cube corners",
            );
            print_kept(&bt);
            match culling(&bytes, &bt) {
                None => outln!("culled: none (every cube stored)"),
                Some(c) => {
                    let n = d.cube_count();
                    let mut how = Vec::new();
                    if let Some([lo, hi]) = c.window {
                        how.push(format!("window [{lo}, {hi}]"));
                    }
                    if let Some(t) = c.flat_threshold {
                        how.push(format!("{} flat cubes below {t}", c.flat_cubes));
                    }
                    outln!(
                        "culled: {:.1}% of cubes not stored ({} of {n} kept, {} of {} lattice points stored; {})",
                        100.0 * (n - c.kept_cubes) as f64 / n as f64,
                        c.kept_cubes,
                        c.stored_points,
                        d.len(),
                        how.join(", ")
                    );
                }
            }
        }
        Input::Volume(vol, name) => {
            let t = vol.transform();
            let [lo, hi] = vol.range();
            outln!(
                "volume: {name}, {} samples, spacing {:?}, origin {:?}, values [{lo}, {hi}]",
                dims3(vol.dims()),
                t.spacing,
                t.origin
            );
            if !t.is_axis_aligned() {
                outln!("{}", direction_line(&t));
            }
            print_levels(&Histogram::of_samples(&vol, HISTOGRAM_BINS), "the samples");
            let (bt, meta, took) =
                convolve_volume(vol, &name, &a.kernel, Precision::F32, a.kernel.storage())?;
            if bt.is_on_demand() {
                outln!(
                    "prepared on demand in {:.3} s (brick bounds only; no ordinates made):",
                    took.as_secs_f64()
                );
            } else {
                outln!("convolved in memory in {:.3} s:", took.as_secs_f64());
            }
            print_bt(&bt, &meta);
        }
    }
    Ok(())
}

/// The direction matrix of a rotated grid, as the world directions of its index axes.
fn direction_line(t: &btvol::WorldTransform) -> String {
    let d = t.direction;
    let axis = |a: usize| format!("({:.6}, {:.6}, {:.6})", d[0][a], d[1][a], d[2][a]);
    let kind = if t.is_mirrored() {
        "a mirrored, possibly also rotated, grid"
    } else {
        "a rotated grid"
    };
    format!(
        "direction: index axes run along {} {} {} ({kind})",
        axis(0),
        axis(1),
        axis(2)
    )
}
