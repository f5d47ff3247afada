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
//! The volume is uploaded as a pool of the cubes that can hold the levels drawn
//! (`pool.rs`): each cube's 64 ordinates in a block of its own, in chunks that fit the
//! adapter's buffers, each with its own survivor list and indirect draw. Stages 1 and 2
//! run once per chunk with that chunk's buffers bound. A volume whose whole lattice
//! exceeds GPU memory renders when the cubes of its levels fit, and an on-demand volume
//! makes only those cubes. New levels upload only the cubes the pool lacks.

use crate::btvolume::{BtVolume, KeptLevels, WorldTransform};
use crate::error::{check_memory, invalid, Error, Result};
use crate::reconstruction::{Normals, Profile};
use crate::render::camera::{dot, sub};
use crate::render::{
    validate_levels, Camera, Image, IsoLevel, Projection, RenderOptions, MAX_LEVELS,
};

mod context;
mod pipelines;
mod pool;
pub mod twin;

use context::read_buffer;
pub use context::GpuContext;
use pipelines::{Pipelines, COLOR_FORMAT, DEPTH_FORMAT, T_FORMAT};
use pool::Pool;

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

const _: () = assert!(std::mem::size_of::<FrameUniforms>() == 19 * 16 + 64);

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

/// Storage buffers per shader stage the pipelines bind at most (the compositing pass).
const STORAGE_BUFFERS_PER_STAGE: u32 = 4;

/// Options of a [`GpuRenderer`], fixed when it is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuRendererOptions {
    /// Most bytes in one GPU buffer of the volume (a chunk's blocks or survivor list,
    /// a slab of samples). The adapter's `max_storage_buffer_binding_size` and
    /// `max_buffer_size` cap it further; a smaller value cuts the pool into more chunks
    /// (this is how the tests exercise the split on small volumes). Default: no cap of
    /// its own.
    pub max_buffer_bytes: u64,
    /// Most bytes of cubes the renderer keeps on the GPU (292 per cube in f32, 164 in
    /// f16). Cubes of earlier levels are dropped when new levels would exceed
    /// it; levels whose own cubes exceed it fail with [`Error::TooLarge`]. Default
    /// 2 GiB.
    pub max_pool_bytes: u64,
}

impl Default for GpuRendererOptions {
    fn default() -> Self {
        Self {
            max_buffer_bytes: u64::MAX,
            max_pool_bytes: 2 << 30,
        }
    }
}

/// Bytes for messages: "12.3 MB", or "4096 bytes" under a MB.
pub(super) fn fmt_bytes(b: u64) -> String {
    if b < 1 << 20 {
        format!("{b} bytes")
    } else {
        format!("{:.1} MB", b as f64 / (1u64 << 20) as f64)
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

/// Renders one BT Volume on the GPU. The cubes that can hold the levels drawn are
/// uploaded when those levels are first drawn; changing the camera needs no upload, and
/// new levels upload only the cubes the GPU lacks.
pub struct GpuRenderer {
    ctx: GpuContext,
    pipes: Pipelines,
    frame: wgpu::Buffer,
    pool: Pool,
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
    /// A renderer of `bt` (its ordinates in their storage precision, f32 or f16) with
    /// the default options.
    pub fn new(ctx: &GpuContext, bt: &BtVolume) -> Result<Self> {
        Self::with_options(ctx, bt, &GpuRendererOptions::default())
    }

    /// A renderer of `bt` (sharing its storage; nothing is uploaded until the first
    /// frame). [`Error::TooLarge`] when one cube's block, or the samples of one cube
    /// layer's shading normals, do not fit one buffer; [`Error::Unsupported`] when the
    /// adapter binds too few storage buffers.
    pub fn with_options(
        ctx: &GpuContext,
        bt: &BtVolume,
        opts: &GpuRendererOptions,
    ) -> Result<Self> {
        let device = &ctx.device;
        let limits = device.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_PER_STAGE {
            return Err(Error::Unsupported(format!(
                "the GPU renderer binds {STORAGE_BUFFERS_PER_STAGE} storage buffers per shader stage, the adapter allows {}",
                limits.max_storage_buffers_per_shader_stage
            )));
        }
        let dims = bt.dims();
        let f16 = bt.precision() == crate::btvolume::Precision::F16;
        let limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size)
            .min(opts.max_buffer_bytes)
            & !3;
        let pool = Pool::new(bt, limit, opts.max_pool_bytes)?;
        let frame = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame"),
            size: std::mem::size_of::<FrameUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let pipes = Pipelines::new(device);
        let t = bt.transform();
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
            pool,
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

    /// How many chunks the GPU's cube pool is in (1 unless it exceeds a buffer limit,
    /// or later levels added cubes; 0 before the first frame).
    #[must_use]
    pub fn chunk_count(&self) -> usize {
        self.pool.chunks.len()
    }

    /// Cubes on the GPU now, and how many of them the last change of levels uploaded.
    #[must_use]
    pub fn pool_cubes(&self) -> (usize, usize) {
        (self.pool.len(), self.pool.uploaded)
    }

    /// Bytes of the GPU's cube pool (blocks, block table, survivor lists).
    #[must_use]
    pub fn pool_bytes(&self) -> u64 {
        self.pool.bytes()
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
            self.culled_for = None;
            self.pool.hold(&self.ctx, &self.pipes, &self.frame, &isos)?;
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

    /// Runs the culling pass over every chunk of the pool and reads back how many
    /// tetrahedra each draws.
    fn cull(&mut self) -> Result<()> {
        let d = &self.ctx.device;
        let chunks = &mut self.pool.chunks;
        if chunks.is_empty() {
            self.drawn = 0;
            return Ok(());
        }
        let args_readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw args readback"),
            size: 16 * chunks.len() as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&Default::default());
        for (i, chunk) in chunks.iter().enumerate() {
            self.ctx.queue.write_buffer(
                &chunk.draw_args,
                0,
                bytemuck::cast_slice(&[12u32, 0, 0, 0]),
            );
            // One invocation per block.
            let groups = chunk.len.div_ceil(256);
            let (gx, gy) = if groups <= 65535 {
                (groups.max(1), 1)
            } else {
                (65535, groups.div_ceil(65535))
            };
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipes.cull);
                pass.set_bind_group(0, &chunk.cull_bind_group, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            enc.copy_buffer_to_buffer(&chunk.draw_args, 0, &args_readback, 16 * i as u64, 16);
        }
        self.ctx.queue.submit([enc.finish()]);
        let args: Vec<u32> = read_buffer(&self.ctx, &args_readback)?;
        for (chunk, a) in chunks.iter_mut().zip(args.chunks(4)) {
            chunk.drawn = a[1];
        }
        self.drawn = chunks.iter().map(|c| c.drawn).sum();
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
        let tet_bg = |chunk: &pool::Chunk, prev: &wgpu::TextureView| {
            d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("tet"),
                layout: &self.pipes.tet_layout,
                entries: &[
                    entry(0, &self.frame),
                    entry(1, &chunk.ordinates),
                    entry(2, &chunk.survivors),
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: wgpu::BindingResource::TextureView(prev),
                    },
                    entry(4, &tg.accum),
                    entry(5, &chunk.uniforms),
                    entry(6, self.pool.samples_of(chunk)),
                    entry(7, &chunk.blocks),
                ],
            })
        };
        // Per chunk, the bind groups reading t[0] and t[1] as the previous layer.
        let drawn: Vec<&pool::Chunk> = self.pool.chunks.iter().filter(|c| c.drawn > 0).collect();
        let tet_bgs: Vec<[wgpu::BindGroup; 2]> = drawn
            .iter()
            .map(|chunk| [tet_bg(chunk, &tg.t[0]), tet_bg(chunk, &tg.t[1])])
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
                for (chunk, bgs) in drawn.iter().zip(&tet_bgs) {
                    pass.set_bind_group(0, &bgs[prev], &[]);
                    pass.draw_indirect(&chunk.draw_args, 0);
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

pub(super) fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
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
