//! The GPU renderer (wgpu): the paper's per-tetrahedron ray casting.
//!
//! Stages, one WGSL file each (plus `shaders/common.wgsl`):
//! 1. `cull.wgsl` (compute): keep the tetrahedra whose coefficient range contains an
//!    iso level, compacted into an instance list whose length lands directly in the
//!    indirect draw's instance count. One invocation per cube: the cube's precomputed
//!    min/max ([`BtVolume::cube_ranges`]) drops most cubes with one read before any
//!    tetrahedron's coefficients are read. Re-run only when the iso levels change.
//! 2. `tet.wgsl` (render): rasterise each survivor's 4 outward faces; the fragment
//!    shader solves the exact cubic along the pixel ray inside the tetrahedron, writes
//!    frag_depth and the shaded colour. Translucent levels are composited by depth
//!    peeling: each pass finds the nearest surface beyond the previous layer.
//! 3. `composite.wgsl` (compute): front-to-back accumulation of each layer and the
//!    final RGBA8 resolve, the same arithmetic as the CPU renderer.
//!
//! The volume is uploaded in *slabs*: runs of whole cube layers along z, each with its
//! own ordinate buffer (the lattice planes `3 * first ..= 3 * (first + layers)`, one
//! plane shared with the next slab, so a tetrahedron's 20 reads never leave its slab)
//! and its own survivor list and indirect draw. Stages 1 and 2 run once per slab with
//! that slab's buffers bound, so no buffer exceeds the adapter's storage binding size
//! and the shaders bind as many buffers as for one slab. A small volume is one slab.

use std::sync::mpsc;

use crate::btvolume::{BtVolume, KeptLevels, Ordinates, WorldTransform};
use crate::error::{check_memory, invalid, Error, Result};
use crate::lattice::LatticeDims;
use crate::reconstruction::{Normals, Profile, Reconstruction};
use crate::render::camera::{dot, sub};
use crate::render::{
    validate_levels, Camera, Image, IsoLevel, Projection, RenderOptions, MAX_LEVELS,
};

pub mod twin;

/// The WGSL sources, embedded at build time.
pub mod shaders {
    /// Shared code, prepended to every stage.
    pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");
    /// Culling compute pass.
    pub const CULL: &str = include_str!("../../../shaders/cull.wgsl");
    /// Tetrahedron rasterisation and ray casting.
    pub const TET: &str = include_str!("../../../shaders/tet.wgsl");
    /// Layer accumulation and resolve.
    pub const COMPOSITE: &str = include_str!("../../../shaders/composite.wgsl");
    /// Every stage with its name.
    pub const STAGES: [(&str, &str); 3] = [("cull", CULL), ("tet", TET), ("composite", COMPOSITE)];

    /// A stage's full source: common code followed by the stage.
    #[must_use]
    pub fn source(stage: &str) -> String {
        format!("{COMMON}\n{stage}")
    }
}

/// Most depth-peeling layers per frame (translucent levels).
pub const MAX_LAYERS: u32 = 16;

/// Bytes per (supersampled) pixel of a GPU frame: targets, buffers, readback, image.
const GPU_BYTES_PER_PIXEL: usize = 80;

/// The uniforms shared by all stages (`Frame` in common.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FrameUniforms {
    eye: [f32; 4],
    right: [f32; 4],
    up: [f32; 4],
    forward: [f32; 4],
    proj: [f32; 4],
    viewport: [f32; 4],
    origin: [f32; 4],
    spacing: [f32; 4],
    cubes: [u32; 4],
    points: [u32; 4],
    iso: [f32; 4],
    colors: [[f32; 4]; 4],
    shading: [f32; 4],
    background: [f32; 4],
    view_proj: [[f32; 4]; 4],
    /// Shading normals from the kernel reconstruction: the profile's constants.
    recon: [f32; 4],
    /// Padded samples per x and y, the padding (kernel radius), the profile kind
    /// (0: none, the BT gradient; 1 tent, 2 Mitchell-Netravali, 3 Gaussian, 4 Lanczos).
    recon_dims: [u32; 4],
    /// Largest sample index per axis (points are clamped into the sampled box).
    recon_max: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<FrameUniforms>() == 20 * 16 + 64);

/// The reconstruction's profile as the shader's kind and constants (`recon` in Frame).
fn profile_uniforms(p: Profile) -> (u32, [f32; 4]) {
    match p {
        Profile::Tent => (1, [0.0; 4]),
        Profile::Mitchell { b, c } => (2, [b as f32, c as f32, 0.0, 0.0]),
        Profile::Gaussian {
            sigma,
            radius,
            tail,
            norm,
        } => (3, [sigma as f32, radius as f32, tail as f32, norm as f32]),
        Profile::Lanczos { a } => (4, [a as f32, 0.0, 0.0, 0.0]),
    }
}

/// The padded sample planes `(first, count)` a slab's shading normals read: the taps of
/// every point of cube layers `first..first + layers` (refinement `r`), with a sample of
/// slack either side.
fn slab_sample_planes(
    rec: &Reconstruction,
    r: usize,
    first: usize,
    layers: usize,
) -> (usize, usize) {
    let n = rec.dims()[2];
    let lo = (first / r).saturating_sub(1);
    let hi = ((first + layers) / r + 1).min(n - 1);
    // Sample s reads padded planes s + 1 ..= s + 2 R.
    (lo + 1, hi - lo + 2 * rec.pad())
}

/// The uniforms of one slab (`Slab` in common.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct SlabUniforms {
    /// First cube layer (z) of the slab.
    first: u32,
    /// Cube layers in the slab.
    layers: u32,
    /// Tetrahedra in the slab (6 per cube).
    tets: u32,
    /// First padded sample plane (z) of the slab's samples buffer.
    samples_first: u32,
}

const _: () = assert!(std::mem::size_of::<SlabUniforms>() == 16);

/// Storage buffers per shader stage the pipelines bind at most (the compositing pass).
const STORAGE_BUFFERS_PER_STAGE: u32 = 4;

/// Options of a [`GpuRenderer`], fixed when it is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuRendererOptions {
    /// Most bytes in one GPU buffer of the volume (a slab's ordinates or its survivor
    /// list). The adapter's `max_storage_buffer_binding_size` and `max_buffer_size`
    /// cap it further; a smaller value cuts the volume into more slabs (this is how the
    /// tests exercise the split on small volumes). Default: no cap of its own.
    pub max_slab_bytes: u64,
}

impl Default for GpuRendererOptions {
    fn default() -> Self {
        Self {
            max_slab_bytes: u64::MAX,
        }
    }
}

/// Bytes of the ordinate buffer of a slab of `layers` cube layers (whole lattice planes
/// `3 * layers + 1`, f16 packed in pairs into u32 words).
fn slab_ordinate_bytes(dims: LatticeDims, f16: bool, layers: usize) -> u64 {
    let [px, py, _] = dims.points();
    let values = (3 * layers as u64 + 1) * px as u64 * py as u64;
    if f16 {
        values.div_ceil(2) * 4
    } else {
        values * 4
    }
}

/// Bytes of the survivor list of a slab of `layers` cube layers (one u32 per tetrahedron).
fn slab_survivor_bytes(dims: LatticeDims, layers: usize) -> u64 {
    24 * dims.cubes[0] as u64 * dims.cubes[1] as u64 * layers as u64
}

/// Bytes of the cube ranges of a slab of `layers` cube layers (min and max f32 per cube:
/// a third of its survivor list, so the survivor limit bounds it too).
fn slab_cube_range_bytes(dims: LatticeDims, layers: usize) -> u64 {
    slab_survivor_bytes(dims, layers) / 3
}

/// Cuts the cube layers `0..cubes[2]` into as few slabs as fit `limit` bytes per buffer,
/// of equal size but the last: `(first layer, layers)` each. None when one layer does
/// not fit.
fn plan_slabs(dims: LatticeDims, f16: bool, limit: u64) -> Option<Vec<(usize, usize)>> {
    let [cx, cy, cz] = dims.cubes;
    let [px, py, _] = dims.points();
    let by_survivors = limit / (24 * cx as u64 * cy as u64);
    let values = if f16 { limit / 4 * 2 } else { limit / 4 };
    let planes = values / (px as u64 * py as u64);
    let by_ordinates = planes.saturating_sub(1) / 3;
    let most = by_survivors.min(by_ordinates).min(cz as u64) as usize;
    if most == 0 {
        return None;
    }
    debug_assert!(slab_ordinate_bytes(dims, f16, most) <= limit);
    debug_assert!(slab_survivor_bytes(dims, most) <= limit);
    let per = cz.div_ceil(cz.div_ceil(most));
    Some(
        (0..cz)
            .step_by(per)
            .map(|first| (first, per.min(cz - first)))
            .collect(),
    )
}

/// Bytes for messages: "12.3 MB", or "4096 bytes" under a MB.
fn fmt_bytes(b: u64) -> String {
    if b < 1 << 20 {
        format!("{b} bytes")
    } else {
        format!("{:.1} MB", b as f64 / (1u64 << 20) as f64)
    }
}

/// The error when one layer of cubes does not fit one buffer: the sizes, the limits
/// and what would help (f16 only where the volume is f32 and f16 would fit).
fn too_large_error(
    dims: LatticeDims,
    f16: bool,
    limit: u64,
    limits: &wgpu::Limits,
    max_slab_bytes: u64,
) -> Error {
    let [px, py, _] = dims.points();
    let mut options = Vec::new();
    if !f16 && plan_slabs(dims, true, limit).is_some() {
        options.push("store the ordinates as f16 (half the size)");
    }
    options.push("crop or downsample the volume in x and y (it is split along z only)");
    options.push("use an adapter with larger buffer limits");
    Error::TooLarge(format!(
        "one layer of cubes of the {}x{}x{}-cube BT Volume needs {} of ordinates ({px}x{py} lattice points x 4 planes, {}) and {} of tetrahedron list, but one GPU buffer may hold {} (adapter: max_storage_buffer_binding_size {}, max_buffer_size {}{}); options: {}",
        dims.cubes[0],
        dims.cubes[1],
        dims.cubes[2],
        fmt_bytes(slab_ordinate_bytes(dims, f16, 1)),
        if f16 { "f16" } else { "f32" },
        fmt_bytes(slab_survivor_bytes(dims, 1)),
        fmt_bytes(limit),
        fmt_bytes(limits.max_storage_buffer_binding_size),
        fmt_bytes(limits.max_buffer_size),
        if max_slab_bytes < u64::MAX {
            format!(", max_slab_bytes {}", fmt_bytes(max_slab_bytes))
        } else {
            String::new()
        },
        options.join(", ")
    ))
}

/// A slab of the volume on the GPU: its cube layers, ordinates, survivors and draw.
struct Slab {
    uniforms: wgpu::Buffer,
    ordinates: wgpu::Buffer,
    survivors: wgpu::Buffer,
    /// The padded sample planes its shading normals read (4 bytes when the volume has
    /// no reconstruction).
    samples: wgpu::Buffer,
    /// The indirect draw: vertex_count 12, instance_count = survivors (by culling).
    draw_args: wgpu::Buffer,
    cull_bind_group: wgpu::BindGroup,
    tets: u32,
    /// Survivors of the last culling (slabs without any are not drawn).
    drawn: u32,
}

/// A wgpu device and queue, shared by renderers and reused across frames.
#[derive(Clone, Debug)]
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter_info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// Opens the first adapter wgpu finds (Vulkan, else GL; a software adapter such as
    /// lavapipe counts). [`Error::NoAdapter`] when there is none.
    pub fn new() -> Result<Self> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN | wgpu::Backends::GL,
            ..wgpu::InstanceDescriptor::new_without_display_handle_from_env()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| Error::NoAdapter(format!("no GPU adapter: {e}")))?;
        Self::from_adapter(&adapter)
    }

    /// Opens a device on a given adapter (for callers that also present to a window).
    pub fn from_adapter(adapter: &wgpu::Adapter) -> Result<Self> {
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("btvol"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::NoAdapter(format!("could not open the GPU device: {e}")))?;
        Ok(Self {
            device,
            queue,
            adapter_info: adapter.get_info(),
        })
    }

    /// A description of the adapter, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)".
    #[must_use]
    pub fn adapter_name(&self) -> String {
        let i = &self.adapter_info;
        format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
    }

    /// True for a software adapter (Mesa lavapipe or llvmpipe, SwiftShader), whose
    /// "GPU" work runs on the CPU cores.
    #[must_use]
    pub fn is_software(&self) -> bool {
        self.adapter_info.device_type == wgpu::DeviceType::Cpu
    }

    /// The wgpu device.
    #[must_use]
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The wgpu queue.
    #[must_use]
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }
}

struct Pipelines {
    cull: wgpu::ComputePipeline,
    tet: wgpu::RenderPipeline,
    accumulate: wgpu::ComputePipeline,
    resolve: wgpu::ComputePipeline,
    cull_layout: wgpu::BindGroupLayout,
    tet_layout: wgpu::BindGroupLayout,
    composite_layout: wgpu::BindGroupLayout,
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
const T_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

fn layout_entry(
    binding: u32,
    visibility: wgpu::ShaderStages,
    ty: wgpu::BindingType,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty,
        count: None,
    }
}

fn uniform() -> wgpu::BindingType {
    wgpu::BindingType::Buffer {
        ty: wgpu::BufferBindingType::Uniform,
        has_dynamic_offset: false,
        min_binding_size: None,
    }
}

fn storage(read_only: bool) -> wgpu::BindingType {
    wgpu::BindingType::Buffer {
        ty: wgpu::BufferBindingType::Storage { read_only },
        has_dynamic_offset: false,
        min_binding_size: None,
    }
}

fn texture() -> wgpu::BindingType {
    wgpu::BindingType::Texture {
        sample_type: wgpu::TextureSampleType::Float { filterable: false },
        view_dimension: wgpu::TextureViewDimension::D2,
        multisampled: false,
    }
}

impl Pipelines {
    fn new(device: &wgpu::Device) -> Self {
        use wgpu::ShaderStages as S;
        let module = |name: &str, src: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(shaders::source(src).into()),
            })
        };
        let bgl = |label: &str, entries: &[wgpu::BindGroupLayoutEntry]| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(label),
                entries,
            })
        };
        let all = S::COMPUTE | S::VERTEX | S::FRAGMENT;
        let cull_layout = bgl(
            "cull",
            &[
                layout_entry(0, S::COMPUTE, uniform()),
                layout_entry(1, S::COMPUTE, storage(true)),
                layout_entry(2, S::COMPUTE, storage(false)),
                layout_entry(3, S::COMPUTE, storage(false)),
                layout_entry(4, S::COMPUTE, uniform()),
                layout_entry(5, S::COMPUTE, storage(true)),
            ],
        );
        let tet_layout = bgl(
            "tet",
            &[
                layout_entry(0, all, uniform()),
                layout_entry(1, S::FRAGMENT, storage(true)),
                layout_entry(2, S::VERTEX, storage(true)),
                layout_entry(3, S::FRAGMENT, texture()),
                layout_entry(4, S::FRAGMENT, storage(true)),
                layout_entry(5, S::VERTEX | S::FRAGMENT, uniform()),
                layout_entry(6, S::FRAGMENT, storage(true)),
            ],
        );
        let composite_layout = bgl(
            "composite",
            &[
                layout_entry(0, S::COMPUTE, uniform()),
                layout_entry(1, S::COMPUTE, texture()),
                layout_entry(2, S::COMPUTE, texture()),
                layout_entry(3, S::COMPUTE, storage(false)),
                layout_entry(4, S::COMPUTE, storage(false)),
                layout_entry(5, S::COMPUTE, storage(false)),
                layout_entry(6, S::COMPUTE, storage(false)),
            ],
        );
        let pl = |l: &wgpu::BindGroupLayout| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: None,
                bind_group_layouts: &[Some(l)],
                immediate_size: 0,
            })
        };
        let compute = |layout: &wgpu::BindGroupLayout, m: &wgpu::ShaderModule, entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pl(layout)),
                module: m,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let cull_m = module("cull", shaders::CULL);
        let tet_m = module("tet", shaders::TET);
        let comp_m = module("composite", shaders::COMPOSITE);
        let tet = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("tet"),
            layout: Some(&pl(&tet_layout)),
            vertex: wgpu::VertexState {
                module: &tet_m,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: Some(wgpu::Face::Back),
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &tet_m,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(COLOR_FORMAT.into()), Some(T_FORMAT.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        Self {
            cull: compute(&cull_layout, &cull_m, "cull"),
            accumulate: compute(&composite_layout, &comp_m, "accumulate"),
            resolve: compute(&composite_layout, &comp_m, "resolve"),
            tet,
            cull_layout,
            tet_layout,
            composite_layout,
        }
    }
}

/// Size-dependent render targets and buffers.
struct Targets {
    width: u32,
    height: u32,
    color: wgpu::TextureView,
    t: [wgpu::TextureView; 2],
    depth: wgpu::TextureView,
    accum: wgpu::Buffer,
    depth_out: wgpu::Buffer,
    counters: wgpu::Buffer,
    rgba: wgpu::Buffer,
    readback: wgpu::Buffer,
    counter_readback: wgpu::Buffer,
}

/// Renders one BT Volume on the GPU. The ordinates are uploaded once; changing the
/// camera or the iso levels needs no re-upload (new levels re-run only the culling).
pub struct GpuRenderer {
    ctx: GpuContext,
    pipes: Pipelines,
    frame: wgpu::Buffer,
    slabs: Vec<Slab>,
    /// The slabs' draw arguments, 16 bytes each, read back after culling.
    args_readback: wgpu::Buffer,
    base: FrameUniforms,
    /// The volume's transform: the renderer works in its grid frame (the camera is
    /// mapped there, so the shaders see an axis-aligned grid).
    transform: WorldTransform,
    /// Bounds of the volume in the grid frame.
    bounds: ([f64; 3], [f64; 3]),
    culled_for: Option<Vec<f64>>,
    drawn: u32,
    targets: Option<Targets>,
    kept: KeptLevels,
    /// The shader's profile kind of the volume's reconstruction (0: none).
    recon_kind: u32,
}

impl GpuRenderer {
    /// Uploads `bt` (its ordinates in their storage precision, f32 or f16) with the
    /// default options.
    pub fn new(ctx: &GpuContext, bt: &BtVolume) -> Result<Self> {
        Self::with_options(ctx, bt, &GpuRendererOptions::default())
    }

    /// Uploads `bt` in as few slabs as the adapter's buffer limits and
    /// `opts.max_slab_bytes` allow. [`Error::TooLarge`] when one layer of cubes does not
    /// fit one buffer, or the GPU runs out of memory. An on-demand volume is made whole
    /// first ([`BtVolume::to_lattice`]): the slabs hold every ordinate.
    pub fn with_options(
        ctx: &GpuContext,
        bt: &BtVolume,
        opts: &GpuRendererOptions,
    ) -> Result<Self> {
        let whole;
        let bt = if bt.is_on_demand() {
            whole = bt.to_lattice()?;
            &whole
        } else {
            bt
        };
        let device = &ctx.device;
        let limits = device.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_PER_STAGE {
            return Err(Error::Unsupported(format!(
                "the GPU renderer binds {STORAGE_BUFFERS_PER_STAGE} storage buffers per shader stage, the adapter allows {}",
                limits.max_storage_buffers_per_shader_stage
            )));
        }
        let dims = bt.dims();
        let tets = dims
            .cube_count()
            .checked_mul(6)
            .filter(|&n| n <= u32::MAX as usize)
            .ok_or_else(|| Error::TooLarge("too many tetrahedra for the GPU renderer".into()))?;
        let f16 = bt.precision() == crate::btvolume::Precision::F16;
        // PASS 0: cut the volume into slabs that fit the adapter's buffers.
        let limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size)
            .min(opts.max_slab_bytes)
            & !3;
        let plan = plan_slabs(dims, f16, limit)
            .ok_or_else(|| too_large_error(dims, f16, limit, &limits, opts.max_slab_bytes))?;
        if let Some(rec) = bt.reconstruction() {
            let [sx, sy, _] = rec.padded_dims();
            for &(first, layers) in &plan {
                let (_, np) = slab_sample_planes(rec, bt.refinement(), first, layers);
                let bytes = 4 * (np * sx * sy) as u64;
                if bytes > limit {
                    return Err(Error::TooLarge(format!(
                        "the samples behind a slab's shading normals need {} in one buffer, \
                         the adapter allows {}; render with BT normals (Normals::Bt) or a \
                         smaller kernel radius",
                        fmt_bytes(bytes),
                        fmt_bytes(limit)
                    )));
                }
            }
        }
        let frame = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame"),
            size: std::mem::size_of::<FrameUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let pipes = Pipelines::new(device);
        // PASS 1: upload each slab, out-of-memory errors caught by an error scope.
        let scope = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let slabs = Self::upload(ctx, bt, &plan, &pipes, &frame);
        let oom = pollster::block_on(scope.pop());
        let slabs = match (slabs, oom) {
            (Some(slabs), None) => slabs,
            _ => {
                let total: u64 = plan
                    .iter()
                    .map(|&(_, n)| {
                        slab_ordinate_bytes(dims, f16, n)
                            + slab_survivor_bytes(dims, n)
                            + slab_cube_range_bytes(dims, n)
                    })
                    .sum();
                return Err(Error::TooLarge(format!(
                    "the GPU ran out of memory for the BT Volume ({} in {} slabs{})",
                    fmt_bytes(total),
                    plan.len(),
                    if f16 {
                        ""
                    } else {
                        "; f16 ordinates need about half"
                    }
                )));
            }
        };
        let args_readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw args readback"),
            size: 16 * slabs.len() as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let t = bt.transform();
        let p = dims.points();
        let (recon_kind, recon, recon_dims, recon_max) = match bt.reconstruction() {
            Some(rec) => {
                let (kind, c) = profile_uniforms(rec.profile());
                let [sx, sy, _] = rec.padded_dims();
                let n = rec.dims();
                let max = [(n[0] - 1) as f32, (n[1] - 1) as f32, (n[2] - 1) as f32, 0.0];
                (kind, c, [sx as u32, sy as u32, rec.pad() as u32, 0], max)
            }
            None => (0, [0.0; 4], [0; 4], [0.0; 4]),
        };
        let base = FrameUniforms {
            origin: [
                t.origin[0] as f32,
                t.origin[1] as f32,
                t.origin[2] as f32,
                0.0,
            ],
            spacing: [
                t.spacing[0] as f32,
                t.spacing[1] as f32,
                t.spacing[2] as f32,
                if f16 { 1.0 } else { 0.0 },
            ],
            cubes: [
                dims.cubes[0] as u32,
                dims.cubes[1] as u32,
                dims.cubes[2] as u32,
                0,
            ],
            points: [p[0] as u32, p[1] as u32, p[2] as u32, tets as u32],
            proj: [0.0, 0.0, 0.0, bt.refinement() as f32],
            recon,
            recon_dims,
            recon_max,
            ..Default::default()
        };
        Ok(Self {
            pipes,
            ctx: ctx.clone(),
            frame,
            slabs,
            args_readback,
            base,
            transform: t,
            bounds: t.grid_frame().world_box([0.0; 3], bt.extent_voxels()),
            culled_for: None,
            drawn: 0,
            targets: None,
            kept: bt.kept_levels().clone(),
            recon_kind,
        })
    }

    /// Makes the slabs of `plan` (first cube layer, layers) and uploads their ordinates.
    /// None when a buffer could not be mapped (out of memory).
    fn upload(
        ctx: &GpuContext,
        bt: &BtVolume,
        plan: &[(usize, usize)],
        pipes: &Pipelines,
        frame: &wgpu::Buffer,
    ) -> Option<Vec<Slab>> {
        use wgpu::BufferUsages as B;
        let device = &ctx.device;
        let dims = bt.dims();
        let [px, py, _] = dims.points();
        let (ordinates, cube_range) = (bt.ordinates()?, bt.cube_ranges()?);
        let plane = px * py;
        let mut slabs = Vec::with_capacity(plan.len());
        for &(first, layers) in plan {
            let tets = 6 * dims.cubes[0] * dims.cubes[1] * layers;
            // Lattice planes 3 * first ..= 3 * (first + layers).
            let range = 3 * first * plane..(3 * (first + layers) + 1) * plane;
            let words: Vec<u32> = match ordinates {
                Ordinates::F32(v) => v[range].iter().map(|x| x.to_bits()).collect(),
                Ordinates::F16(v) => v[range]
                    .chunks(2)
                    .map(|p| {
                        p[0].to_bits() as u32 | (p.get(1).map_or(0, |x| x.to_bits()) as u32) << 16
                    })
                    .collect(),
            };
            let filled = |label, bytes: &[u8]| -> Option<wgpu::Buffer> {
                let buf = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: bytes.len() as u64,
                    usage: B::STORAGE,
                    mapped_at_creation: true,
                });
                buf.get_mapped_range_mut(..).ok()?.copy_from_slice(bytes);
                buf.unmap();
                Some(buf)
            };
            let ordinates = filled("ordinates", bytemuck::cast_slice(&words))?;
            drop(words);
            let slab_cubes = dims.cubes[0] * dims.cubes[1];
            let cube_ranges = filled(
                "cube ranges",
                bytemuck::cast_slice(
                    &cube_range[first * slab_cubes..(first + layers) * slab_cubes],
                ),
            )?;
            let buffer = |label, size, usage| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage,
                    mapped_at_creation: false,
                })
            };
            let survivors = buffer("survivors", 4 * tets as u64, B::STORAGE);
            let draw_args = buffer(
                "draw args",
                16,
                B::STORAGE | B::INDIRECT | B::COPY_DST | B::COPY_SRC,
            );
            let uniforms = buffer(
                "slab",
                std::mem::size_of::<SlabUniforms>() as u64,
                B::UNIFORM | B::COPY_DST,
            );
            let (samples, samples_first) = match bt.reconstruction() {
                Some(rec) => {
                    let (p0, np) = slab_sample_planes(rec, bt.refinement(), first, layers);
                    let planes = rec.padded_planes(p0, np).ok()?;
                    (filled("samples", bytemuck::cast_slice(&planes))?, p0)
                }
                None => (filled("samples", &[0; 4])?, 0),
            };
            ctx.queue.write_buffer(
                &uniforms,
                0,
                bytemuck::bytes_of(&SlabUniforms {
                    first: first as u32,
                    layers: layers as u32,
                    tets: tets as u32,
                    samples_first: samples_first as u32,
                }),
            );
            let cull_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("cull"),
                layout: &pipes.cull_layout,
                entries: &[
                    entry(0, frame),
                    entry(1, &ordinates),
                    entry(2, &survivors),
                    entry(3, &draw_args),
                    entry(4, &uniforms),
                    entry(5, &cube_ranges),
                ],
            });
            slabs.push(Slab {
                uniforms,
                ordinates,
                survivors,
                samples,
                draw_args,
                cull_bind_group,
                tets: tets as u32,
                drawn: 0,
            });
        }
        Some(slabs)
    }

    /// How many slabs the volume was cut into (1 unless it exceeds a buffer limit).
    #[must_use]
    pub fn slab_count(&self) -> usize {
        self.slabs.len()
    }

    /// Tetrahedra drawn in the last frame (the culling pass's survivors).
    #[must_use]
    pub fn drawn_tets(&self) -> u32 {
        self.drawn
    }

    /// The context this renderer draws with.
    #[must_use]
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Renders like [`crate::render::render_cpu`]: same camera, levels, options and image.
    pub fn render(
        &mut self,
        camera: &Camera,
        levels: &[IsoLevel],
        opts: &RenderOptions,
    ) -> Result<Image> {
        camera.validate()?;
        validate_levels(levels)?;
        opts.validate()?;
        for l in levels {
            self.kept.check(l.value)?;
        }
        let ss = opts.supersample;
        let (w, h) = (camera.width * ss, camera.height * ss);
        if w > 16384 || h > 16384 {
            return Err(invalid(
                "GPU images are limited to 16384 pixels per edge (incl. supersampling)",
            ));
        }
        // Per pixel: 16 bytes of accumulation in one storage buffer, about 80 bytes of
        // targets, buffers and readback in all. Checked before anything is made.
        let n = w as usize * h as usize;
        let limits = self.ctx.device.limits();
        let one_buffer = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        if 16 * n as u64 > one_buffer {
            return Err(Error::TooLarge(format!(
                "a {w}x{h} GPU image needs {} MB in one buffer, the adapter allows {} MB",
                (16 * n) >> 20,
                one_buffer >> 20
            )));
        }
        check_memory(n.saturating_mul(GPU_BYTES_PER_PIXEL), "the GPU image")?;
        let big = Camera {
            width: w,
            height: h,
            ..*camera
        };
        let isos: Vec<f64> = levels.iter().map(|l| l.value).collect();
        let mut u = self.base;
        self.fill_frame(&mut u, &big, levels, opts);
        self.ctx
            .queue
            .write_buffer(&self.frame, 0, bytemuck::bytes_of(&u));
        if self.culled_for.as_deref() != Some(&isos[..]) {
            self.cull()?;
            self.culled_for = Some(isos);
        }
        self.ensure_targets(w, h);
        let img = self.draw(levels)?;
        Ok(if ss == 1 {
            img
        } else {
            downsample(&img, ss, camera.width, camera.height)
        })
    }

    fn fill_frame(
        &self,
        u: &mut FrameUniforms,
        cam: &Camera,
        levels: &[IsoLevel],
        opts: &RenderOptions,
    ) {
        // The camera in the grid frame: a rotation (and reflection) of the whole scene
        // changes no pixel, since the light is the headlight.
        let (r, up, f) = cam.basis();
        let tr = &self.transform;
        let (eye, r, up, f) = if tr.is_axis_aligned() {
            (cam.eye, r, up, f)
        } else {
            (
                tr.to_grid_frame(cam.eye),
                tr.unrotate(r),
                tr.unrotate(up),
                tr.unrotate(f),
            )
        };
        let aspect = cam.width as f64 / cam.height as f64;
        let (kind, hw, hh) = match cam.projection {
            Projection::Orthographic { height } => (0.0, 0.5 * height * aspect, 0.5 * height),
            Projection::Perspective { fov_y_degrees } => {
                let t = (0.5 * fov_y_degrees.to_radians()).tan();
                (1.0, t * aspect, t)
            }
        };
        // Ray distances spanning the volume: its corners seen from the eye.
        let (lo, hi) = self.bounds;
        let mut near = f64::INFINITY;
        let mut far = 0.0f64;
        for k in 0..8 {
            let c = [
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            ];
            let d = sub(c, eye);
            near = near.min(dot(d, f));
            far = far.max(if kind == 0.0 {
                dot(d, f)
            } else {
                dot(d, d).sqrt()
            });
        }
        let span = (far - near).max(1e-9);
        if kind == 0.0 {
            near -= 1e-3 * span;
        } else {
            near = near.max(1e-4 * far);
        }
        far += 1e-3 * span;
        let v4 = |a: [f64; 3], w: f64| [a[0] as f32, a[1] as f32, a[2] as f32, w as f32];
        u.eye = v4(eye, 0.0);
        // right.w = 1: the grid frame is mirrored, so outward faces turn the other way.
        u.right = v4(r, if tr.is_mirrored() { 1.0 } else { 0.0 });
        u.up = v4(up, 0.0);
        u.forward = v4(f, 0.0);
        u.proj = [kind as f32, hw as f32, hh as f32, u.proj[3]];
        u.viewport = [cam.width as f32, cam.height as f32, near as f32, far as f32];
        u.origin[3] = (2e-5 * (far - near)) as f32;
        u.cubes[3] = levels.len() as u32;
        for (i, l) in levels.iter().enumerate().take(MAX_LEVELS) {
            u.iso[i] = l.value as f32;
            u.colors[i] = [l.color[0], l.color[1], l.color[2], l.opacity];
        }
        let s = &opts.shading;
        u.shading = [
            s.ambient as f32,
            s.diffuse as f32,
            s.specular as f32,
            s.shininess as f32,
        ];
        u.background = opts.background;
        u.recon_dims[3] = if opts.normals == Normals::Reconstruction {
            self.recon_kind
        } else {
            0
        };
        // world -> clip, rows of the matrix then transposed to columns.
        let e = eye;
        let rows: [[f64; 4]; 4] = if kind == 0.0 {
            let zs = 1.0 / (far - near);
            [
                [r[0] / hw, r[1] / hw, r[2] / hw, -dot(e, r) / hw],
                [up[0] / hh, up[1] / hh, up[2] / hh, -dot(e, up) / hh],
                [f[0] * zs, f[1] * zs, f[2] * zs, -(dot(e, f) + near) * zs],
                [0.0, 0.0, 0.0, 1.0],
            ]
        } else {
            let zs = far / (far - near);
            [
                [r[0] / hw, r[1] / hw, r[2] / hw, -dot(e, r) / hw],
                [up[0] / hh, up[1] / hh, up[2] / hh, -dot(e, up) / hh],
                [f[0] * zs, f[1] * zs, f[2] * zs, -(dot(e, f) + near) * zs],
                [f[0], f[1], f[2], -dot(e, f)],
            ]
        };
        for (c, col) in u.view_proj.iter_mut().enumerate() {
            for (rr, v) in col.iter_mut().enumerate() {
                *v = rows[rr][c] as f32;
            }
        }
    }

    fn cull(&mut self) -> Result<()> {
        let d = &self.ctx.device;
        let mut enc = d.create_command_encoder(&Default::default());
        for (i, slab) in self.slabs.iter().enumerate() {
            self.ctx.queue.write_buffer(
                &slab.draw_args,
                0,
                bytemuck::cast_slice(&[12u32, 0, 0, 0]),
            );
            // One invocation per cube.
            let groups = (slab.tets / 6).div_ceil(256);
            let (gx, gy) = if groups <= 65535 {
                (groups.max(1), 1)
            } else {
                (65535, groups.div_ceil(65535))
            };
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipes.cull);
                pass.set_bind_group(0, &slab.cull_bind_group, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            enc.copy_buffer_to_buffer(&slab.draw_args, 0, &self.args_readback, 16 * i as u64, 16);
        }
        self.ctx.queue.submit([enc.finish()]);
        let args: Vec<u32> = read_buffer(&self.ctx, &self.args_readback)?;
        for (slab, a) in self.slabs.iter_mut().zip(args.chunks(4)) {
            slab.drawn = a[1];
        }
        self.drawn = self.slabs.iter().map(|s| s.drawn).sum();
        Ok(())
    }

    fn ensure_targets(&mut self, w: u32, h: u32) {
        if self
            .targets
            .as_ref()
            .is_some_and(|t| t.width == w && t.height == h)
        {
            return;
        }
        let d = &self.ctx.device;
        let tex = |label: &str, format, usage| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
            .create_view(&Default::default())
        };
        use wgpu::BufferUsages as B;
        use wgpu::TextureUsages as T;
        let n = (w as u64) * (h as u64);
        let buf = |label: &str, size: u64, usage| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        let rw = T::RENDER_ATTACHMENT | T::TEXTURE_BINDING;
        self.targets = Some(Targets {
            width: w,
            height: h,
            color: tex("layer colour", COLOR_FORMAT, rw),
            t: [
                tex("layer t A", T_FORMAT, rw),
                tex("layer t B", T_FORMAT, rw),
            ],
            depth: tex("depth", DEPTH_FORMAT, T::RENDER_ATTACHMENT),
            accum: buf("accum", 16 * n, B::STORAGE | B::COPY_DST),
            depth_out: buf("depth out", 4 * n, B::STORAGE | B::COPY_DST | B::COPY_SRC),
            counters: buf("counters", 16, B::STORAGE | B::COPY_DST | B::COPY_SRC),
            rgba: buf("rgba", 4 * n, B::STORAGE | B::COPY_SRC),
            readback: buf("readback", 8 * n, B::MAP_READ | B::COPY_DST),
            counter_readback: buf("counter readback", 16, B::MAP_READ | B::COPY_DST),
        });
    }

    fn draw(&mut self, levels: &[IsoLevel]) -> Result<Image> {
        let d = &self.ctx.device;
        let q = &self.ctx.queue;
        let tg = self
            .targets
            .as_ref()
            .expect("targets made by ensure_targets");
        let (w, h) = (tg.width, tg.height);
        let n = (w as usize) * (h as usize);
        q.write_buffer(&tg.depth_out, 0, bytemuck::cast_slice(&vec![3.0e38f32; n]));
        let tet_bg = |slab: &Slab, prev: &wgpu::TextureView| {
            d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("tet"),
                layout: &self.pipes.tet_layout,
                entries: &[
                    entry(0, &self.frame),
                    entry(1, &slab.ordinates),
                    entry(2, &slab.survivors),
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: wgpu::BindingResource::TextureView(prev),
                    },
                    entry(4, &tg.accum),
                    entry(5, &slab.uniforms),
                    entry(6, &slab.samples),
                ],
            })
        };
        // Per slab, the bind groups reading t[0] and t[1] as the previous layer.
        let drawn: Vec<&Slab> = self.slabs.iter().filter(|s| s.drawn > 0).collect();
        let tet_bgs: Vec<[wgpu::BindGroup; 2]> = drawn
            .iter()
            .map(|slab| [tet_bg(slab, &tg.t[0]), tet_bg(slab, &tg.t[1])])
            .collect();
        let comp_bg = |layer: &wgpu::TextureView| {
            d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("composite"),
                layout: &self.pipes.composite_layout,
                entries: &[
                    entry(0, &self.frame),
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&tg.color),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::TextureView(layer),
                    },
                    entry(3, &tg.accum),
                    entry(4, &tg.depth_out),
                    entry(5, &tg.counters),
                    entry(6, &tg.rgba),
                ],
            })
        };
        // t[0] starts as "-infinity": nothing is in front of the first layer.
        let mut enc = d.create_command_encoder(&Default::default());
        enc.clear_buffer(&tg.accum, 0, None);
        clear_target(&mut enc, &tg.t[0], -3.0e38);
        q.submit([enc.finish()]);
        let all_opaque = levels.iter().all(|l| l.opacity >= 1.0);
        let max_layers = if all_opaque { 1 } else { MAX_LAYERS };
        let (gx, gy) = (w.div_ceil(8), h.div_ceil(8));
        let mut cur = 1;
        for _layer in 0..max_layers {
            let prev = 1 - cur;
            let cbg = comp_bg(&tg.t[cur]);
            let mut enc = d.create_command_encoder(&Default::default());
            enc.clear_buffer(&tg.counters, 0, None);
            {
                let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("tet"),
                    color_attachments: &[
                        Some(color_attachment(&tg.color, 0.0)),
                        Some(color_attachment(&tg.t[cur], 3.0e38)),
                    ],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &tg.depth,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Discard,
                        }),
                        stencil_ops: None,
                    }),
                    ..Default::default()
                });
                pass.set_pipeline(&self.pipes.tet);
                for (slab, bgs) in drawn.iter().zip(&tet_bgs) {
                    pass.set_bind_group(0, &bgs[prev], &[]);
                    pass.draw_indirect(&slab.draw_args, 0);
                }
            }
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipes.accumulate);
                pass.set_bind_group(0, &cbg, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            enc.copy_buffer_to_buffer(&tg.counters, 0, &tg.counter_readback, 0, 16);
            q.submit([enc.finish()]);
            if max_layers > 1 {
                let c: Vec<u32> = read_buffer(&self.ctx, &tg.counter_readback)?;
                if c[0] == 0 {
                    break;
                }
            }
            cur = prev;
        }
        let cbg = comp_bg(&tg.t[0]);
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipes.resolve);
            pass.set_bind_group(0, &cbg, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        enc.copy_buffer_to_buffer(&tg.rgba, 0, &tg.readback, 0, 4 * n as u64);
        enc.copy_buffer_to_buffer(&tg.depth_out, 0, &tg.readback, 4 * n as u64, 4 * n as u64);
        q.submit([enc.finish()]);
        let words: Vec<u32> = read_buffer(&self.ctx, &tg.readback)?;
        let rgba: Vec<u8> = bytemuck::cast_slice(&words[..n]).to_vec();
        let depth = words[n..]
            .iter()
            .map(|&b| {
                let v = f32::from_bits(b);
                if v >= 3.0e38 {
                    f32::INFINITY
                } else {
                    v
                }
            })
            .collect();
        Ok(Image {
            width: w,
            height: h,
            rgba,
            depth,
        })
    }
}

fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buffer.as_entire_binding(),
    }
}

fn color_attachment(view: &wgpu::TextureView, clear: f64) -> wgpu::RenderPassColorAttachment<'_> {
    wgpu::RenderPassColorAttachment {
        view,
        depth_slice: None,
        resolve_target: None,
        ops: wgpu::Operations {
            load: wgpu::LoadOp::Clear(wgpu::Color {
                r: clear,
                g: clear,
                b: clear,
                a: clear,
            }),
            store: wgpu::StoreOp::Store,
        },
    }
}

fn clear_target(enc: &mut wgpu::CommandEncoder, view: &wgpu::TextureView, value: f64) {
    let _pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("clear"),
        color_attachments: &[Some(color_attachment(view, value))],
        ..Default::default()
    });
}

/// Maps a MAP_READ buffer and copies it out (blocking).
fn read_buffer<T: bytemuck::Pod>(ctx: &GpuContext, buf: &wgpu::Buffer) -> Result<Vec<T>> {
    let (tx, rx) = mpsc::channel();
    buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| Error::Unsupported(format!("GPU poll failed: {e}")))?;
    rx.recv()
        .map_err(|_| Error::Unsupported("GPU readback was dropped".into()))?
        .map_err(|e| Error::Unsupported(format!("GPU readback failed: {e}")))?;
    let out = {
        let view = buf
            .slice(..)
            .get_mapped_range()
            .map_err(|e| Error::Unsupported(format!("GPU readback failed: {e:?}")))?;
        bytemuck::cast_slice(&view).to_vec()
    };
    buf.unmap();
    Ok(out)
}

/// Box-filters an `s`-times supersampled image down to `w x h` (depth: nearest of the samples).
fn downsample(img: &Image, s: u32, w: u32, h: u32) -> Image {
    let (s, w, h) = (s as usize, w as usize, h as usize);
    let bw = w * s;
    let mut rgba = vec![0u8; 4 * w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0u32; 4];
            for sy in 0..s {
                for sx in 0..s {
                    let i = (y * s + sy) * bw + x * s + sx;
                    for (a, &v) in acc.iter_mut().zip(&img.rgba[4 * i..4 * i + 4]) {
                        *a += v as u32;
                    }
                    depth[y * w + x] = depth[y * w + x].min(img.depth[i]);
                }
            }
            for k in 0..4 {
                rgba[4 * (y * w + x) + k] = ((acc[k] as f64) / (s * s) as f64).round() as u8;
            }
        }
    }
    Image {
        width: w as u32,
        height: h as u32,
        rgba,
        depth,
    }
}
