//! The GPU's copy of a BT Volume: a pool of the cubes that can hold the levels drawn.
//!
//! Each cube in the pool has a *block* of its own: its 4^3 lattice points (the 64
//! ordinates its 6 tetrahedra read, in the volume's storage precision), with the cube's
//! index and range beside it. Blocks are gathered through the one access path to a
//! cube's ordinates ([`ActiveCubes`]), so a volume stored as a whole lattice and one
//! made on demand give the same blocks, and an on-demand volume never makes the cubes
//! no level needs. The pool lives in *chunks*, each within the adapter's buffer limits
//! and each with its own survivor list and indirect draw; a chunk's cubes lie in one
//! *sample slab*, the run of padded sample planes its shading normals read (uploaded
//! when a chunk first needs it).
//!
//! New levels upload only the cubes the pool lacks. Cubes of earlier levels stay (the
//! culling pass drops them with one read) until the pool would exceed its budget; then
//! it is rebuilt with the cubes of the current levels only.

use rayon::prelude::*;

use super::pipelines::Pipelines;
use super::{entry, fmt_bytes, GpuContext};
use crate::btvolume::{ActiveCubes, BtVolume, Precision};
use crate::error::{try_with_capacity, Error, Result};
use crate::reconstruction::Reconstruction;

/// The uniforms of one chunk (`Chunk` in common.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct ChunkUniforms {
    /// Blocks (cubes) in the chunk.
    blocks: u32,
    /// First padded sample plane (z) of the chunk's samples buffer.
    samples_first: u32,
    pad: [u32; 2],
}

const _: () = assert!(std::mem::size_of::<ChunkUniforms>() == 16);

/// Words (u32) per block beside its ordinates: the cube's index, its min and max.
const INFO_WORDS: usize = 3;

/// Bytes per block of the survivor list (6 tetrahedra, a u32 each).
const SURVIVOR_BYTES: u64 = 24;

/// One chunk of the pool on the GPU.
pub(super) struct Chunk {
    pub(super) uniforms: wgpu::Buffer,
    pub(super) ordinates: wgpu::Buffer,
    /// Per block: cube index, min, max (`INFO_WORDS` u32).
    pub(super) blocks: wgpu::Buffer,
    pub(super) survivors: wgpu::Buffer,
    /// The indirect draw: vertex_count 12, instance_count = survivors (by culling).
    pub(super) draw_args: wgpu::Buffer,
    pub(super) cull_bind_group: wgpu::BindGroup,
    /// Its sample slab (an index into [`Pool::samples`]).
    pub(super) slab: usize,
    /// Blocks in the chunk.
    pub(super) len: u32,
    /// Survivors of the last culling (chunks without any are not drawn).
    pub(super) drawn: u32,
}

/// A run of whole cube layers along z whose shading normals read one buffer of padded
/// sample planes.
struct SampleSlab {
    /// First cube layer and one past the last.
    layers: std::ops::Range<usize>,
    /// First padded sample plane and how many.
    planes: (usize, usize),
    /// Uploaded when a chunk first needs it (4 bytes when the volume has no samples).
    buffer: Option<wgpu::Buffer>,
}

/// The cubes on the GPU (see the module docs).
pub(super) struct Pool {
    bt: BtVolume,
    pub(super) chunks: Vec<Chunk>,
    /// The cubes the chunks hold, by index, ascending.
    resident: Vec<u32>,
    samples: Vec<SampleSlab>,
    /// Most bytes in one buffer.
    limit: u64,
    /// Most bytes of blocks, block tables and survivor lists in all.
    budget: u64,
    /// Cubes uploaded by the last [`Pool::hold`].
    pub(super) uploaded: usize,
}

/// The padded sample planes `(first, count)` that the shading normals of cube layers
/// `layers` (refinement `r`) read: every tap of every point, a sample of slack either
/// side.
fn sample_planes(
    rec: &Reconstruction,
    r: usize,
    layers: &std::ops::Range<usize>,
) -> (usize, usize) {
    let n = rec.dims()[2];
    let lo = (layers.start / r).saturating_sub(1);
    let hi = (layers.end / r + 1).min(n - 1);
    // Sample s reads padded planes s + 1 ..= s + 2 R.
    (lo + 1, hi - lo + 2 * rec.pad())
}

impl Pool {
    /// An empty pool for `bt` with at most `limit` bytes per buffer and `budget` bytes
    /// in all. Fails when one block, or the sample planes of one cube layer, do not fit
    /// one buffer, or when the volume has more cubes than the shaders can number.
    pub(super) fn new(bt: &BtVolume, limit: u64, budget: u64) -> Result<Self> {
        let dims = bt.dims();
        if dims.cube_count() > u32::MAX as usize {
            return Err(Error::TooLarge(format!(
                "the GPU renderer numbers cubes in 32 bits; this BT Volume has {}",
                dims.cube_count()
            )));
        }
        let f16 = bt.precision() == Precision::F16;
        let block = 4 * words_per_block(f16) as u64;
        if limit < block.max(SURVIVOR_BYTES) {
            return Err(Error::TooLarge(format!(
                "one GPU buffer may hold {}, less than one cube's block of ordinates ({}, {})",
                fmt_bytes(limit),
                fmt_bytes(block),
                if f16 { "f16" } else { "f32" }
            )));
        }
        let cz = dims.cubes[2];
        let r = bt.refinement();
        let samples = match bt.reconstruction() {
            None => vec![SampleSlab {
                layers: 0..cz,
                planes: (0, 0),
                buffer: None,
            }],
            Some(rec) => {
                // As few slabs as fit `limit`, of equal size but the last. `n` layers
                // anywhere read at most `n / r + 3 + 2 R` planes.
                let [sx, sy, _] = rec.padded_dims();
                let most_planes =
                    |n: usize| 4 * ((n.div_ceil(r) + 3 + 2 * rec.pad()) * sx * sy) as u64;
                if most_planes(1) > limit {
                    return Err(Error::TooLarge(format!(
                        "the samples behind one cube layer's shading normals need {} in one buffer, \
                         the adapter allows {}; render with BT normals (Normals::Bt) or a \
                         smaller kernel radius",
                        fmt_bytes(most_planes(1)),
                        fmt_bytes(limit)
                    )));
                }
                let (mut lo, mut hi) = (1, cz);
                while lo < hi {
                    let mid = (lo + hi).div_ceil(2);
                    if most_planes(mid) <= limit {
                        lo = mid;
                    } else {
                        hi = mid - 1;
                    }
                }
                let per = cz.div_ceil(cz.div_ceil(lo));
                (0..cz)
                    .step_by(per)
                    .map(|first| {
                        let layers = first..(first + per).min(cz);
                        SampleSlab {
                            planes: sample_planes(rec, r, &layers),
                            layers,
                            buffer: None,
                        }
                    })
                    .collect()
            }
        };
        Ok(Self {
            bt: bt.clone(),
            chunks: Vec::new(),
            resident: Vec::new(),
            samples,
            limit,
            budget,
            uploaded: 0,
        })
    }

    /// Bytes on the GPU per cube in the pool: its block, block table entry and
    /// survivor list.
    fn bytes_per_cube(&self) -> u64 {
        4 * (words_per_block(self.f16()) + INFO_WORDS) as u64 + SURVIVOR_BYTES
    }

    fn f16(&self) -> bool {
        self.bt.precision() == Precision::F16
    }

    /// Cubes in the pool.
    pub(super) fn len(&self) -> usize {
        self.resident.len()
    }

    /// Bytes of the pool's blocks, tables and survivor lists.
    pub(super) fn bytes(&self) -> u64 {
        self.resident.len() as u64 * self.bytes_per_cube()
    }

    /// Makes the pool hold every cube whose range holds one of `isos` (on demand, their
    /// bricks are made first, through the volume's cache): uploads the cubes it lacks,
    /// first dropping those no level of `isos` needs when the pool would exceed its
    /// budget. Fails when the cubes of `isos` alone exceed it, or the GPU runs out of
    /// memory for them.
    pub(super) fn hold(
        &mut self,
        ctx: &GpuContext,
        pipes: &Pipelines,
        frame: &wgpu::Buffer,
        isos: &[f64],
    ) -> Result<()> {
        let bt = self.bt.clone();
        let view = bt.active(isos)?;
        let dims = bt.dims();
        let needed = view.cubes_holding(&dims, isos);
        let per = self.bytes_per_cube();
        let need_bytes = needed.len() as u64 * per;
        let levels = isos
            .iter()
            .map(|t| format!("{t}"))
            .collect::<Vec<_>>()
            .join(", ");
        if need_bytes > self.budget {
            return Err(Error::TooLarge(format!(
                "the {} cubes that can hold iso {levels} need {} on the GPU, more than the renderer's \
                 budget of {} (GpuRendererOptions::max_pool_bytes)",
                needed.len(),
                fmt_bytes(need_bytes),
                fmt_bytes(self.budget)
            )));
        }
        let mut new = missing(&needed, &self.resident);
        if (self.resident.len() + new.len()) as u64 * per > self.budget {
            self.chunks.clear();
            self.resident.clear();
            new = needed.iter().map(|&c| c as u32).collect();
        }
        self.uploaded = new.len();
        if new.is_empty() {
            return Ok(());
        }
        let before = self.chunks.len();
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let added = self.upload(ctx, pipes, frame, &view, &new);
        let oom = pollster::block_on(scope.pop());
        match (added, oom) {
            (Ok(()), None) => {
                self.resident = merged(&self.resident, &new);
                Ok(())
            }
            (Err(e), None) => {
                self.chunks.truncate(before);
                Err(e)
            }
            (_, Some(_)) => {
                // Nothing of the failed upload is kept; the cubes of earlier levels go
                // too, so the next try has the whole GPU.
                self.chunks.clear();
                self.resident.clear();
                Err(Error::TooLarge(format!(
                    "the GPU ran out of memory for the {} cubes of iso {levels} ({}{})",
                    needed.len(),
                    fmt_bytes(need_bytes),
                    if self.f16() {
                        ""
                    } else {
                        "; f16 ordinates need about half"
                    }
                )))
            }
        }
    }

    /// Uploads the cubes `new` (ascending, none in the pool) as new chunks: split at
    /// sample slab boundaries and where a chunk's buffers would exceed the limit.
    fn upload(
        &mut self,
        ctx: &GpuContext,
        pipes: &Pipelines,
        frame: &wgpu::Buffer,
        view: &ActiveCubes<'_>,
        new: &[u32],
    ) -> Result<()> {
        let dims = self.bt.dims();
        let words = words_per_block(self.f16());
        let most = (self.limit / (4 * words as u64).max(SURVIVOR_BYTES)) as usize;
        let layer = dims.cubes[0] * dims.cubes[1];
        let mut rest = new;
        while let Some(&first) = rest.first() {
            let z = first as usize / layer;
            let slab = self
                .samples
                .iter()
                .position(|s| s.layers.contains(&z))
                .unwrap_or(0);
            let end = self.samples[slab].layers.end * layer;
            let n = rest.partition_point(|&c| (c as usize) < end).min(most);
            let (run, tail) = rest.split_at(n);
            rest = tail;
            self.ensure_samples(ctx, slab)?;
            let chunk = self.chunk(ctx, pipes, frame, view, run, slab)?;
            self.chunks.push(chunk);
        }
        Ok(())
    }

    /// Uploads sample slab `i` if no chunk has needed it yet.
    fn ensure_samples(&mut self, ctx: &GpuContext, i: usize) -> Result<()> {
        if self.samples[i].buffer.is_some() {
            return Ok(());
        }
        let (first, count) = self.samples[i].planes;
        let planes = match self.bt.reconstruction() {
            Some(rec) => rec.padded_planes(first, count)?,
            None => vec![0.0f32],
        };
        self.samples[i].buffer = Some(filled(ctx, "samples", bytemuck::cast_slice(&planes)));
        Ok(())
    }

    /// One chunk holding the cubes `run` (in sample slab `slab`).
    fn chunk(
        &self,
        ctx: &GpuContext,
        pipes: &Pipelines,
        frame: &wgpu::Buffer,
        view: &ActiveCubes<'_>,
        run: &[u32],
        slab: usize,
    ) -> Result<Chunk> {
        let dims = &self.bt.dims();
        use wgpu::BufferUsages as B;
        let words = words_per_block(self.f16());
        let c = dims.cubes;
        let cube_at = |ci: u32| {
            let i = ci as usize;
            [i % c[0], i / c[0] % c[1], i / (c[0] * c[1])]
        };
        let mut ords: Vec<u32> = try_with_capacity(run.len() * words, "the GPU's cube blocks")?;
        ords.resize(run.len() * words, 0);
        ords.par_chunks_mut(words)
            .zip(run.par_iter())
            .for_each(|(out, &ci)| view.cube_block(dims, cube_at(ci), out));
        let ordinates = filled(ctx, "ordinates", bytemuck::cast_slice(&ords));
        drop(ords);
        let info: Vec<u32> = run
            .iter()
            .flat_map(|&ci| {
                let r = view.cube_range(cube_at(ci), ci as usize);
                [ci, r[0].to_bits(), r[1].to_bits()]
            })
            .collect();
        let blocks = filled(ctx, "blocks", bytemuck::cast_slice(&info));
        let buffer = |label, size, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        let survivors = buffer("survivors", SURVIVOR_BYTES * run.len() as u64, B::STORAGE);
        let draw_args = buffer(
            "draw args",
            16,
            B::STORAGE | B::INDIRECT | B::COPY_DST | B::COPY_SRC,
        );
        let uniforms = buffer(
            "chunk",
            std::mem::size_of::<ChunkUniforms>() as u64,
            B::UNIFORM | B::COPY_DST,
        );
        ctx.queue.write_buffer(
            &uniforms,
            0,
            bytemuck::bytes_of(&ChunkUniforms {
                blocks: run.len() as u32,
                samples_first: self.samples[slab].planes.0 as u32,
                pad: [0; 2],
            }),
        );
        let cull_bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cull"),
            layout: &pipes.cull_layout,
            entries: &[
                entry(0, frame),
                entry(1, &ordinates),
                entry(2, &survivors),
                entry(3, &draw_args),
                entry(4, &uniforms),
                entry(5, &blocks),
            ],
        });
        Ok(Chunk {
            uniforms,
            ordinates,
            blocks,
            survivors,
            draw_args,
            cull_bind_group,
            slab,
            len: run.len() as u32,
            drawn: 0,
        })
    }

    /// The sample planes chunk `c` reads.
    pub(super) fn samples_of(&self, c: &Chunk) -> &wgpu::Buffer {
        self.samples[c.slab]
            .buffer
            .as_ref()
            .expect("a chunk's samples are uploaded with it")
    }
}

/// u32 words of ordinates per block: 64 f32, or 64 f16 in pairs.
fn words_per_block(f16: bool) -> usize {
    if f16 {
        32
    } else {
        64
    }
}

/// A storage buffer holding `bytes` (padded to 4 bytes).
fn filled(ctx: &GpuContext, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (bytes.len() as u64).max(4).next_multiple_of(4),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&buf, 0, bytes);
    buf
}

/// The cubes of `needed` (ascending) that `resident` (ascending) lacks.
fn missing(needed: &[usize], resident: &[u32]) -> Vec<u32> {
    let mut out = Vec::new();
    let mut r = resident.iter().peekable();
    for &c in needed {
        while r.next_if(|&&x| (x as usize) < c).is_some() {}
        if r.peek().is_none_or(|&&x| x as usize != c) {
            out.push(c as u32);
        }
    }
    out
}

/// The union of two ascending, disjoint lists, ascending.
fn merged(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_and_merged_are_set_difference_and_union() {
        let resident = [2u32, 5, 9];
        assert_eq!(missing(&[1, 2, 3, 9, 10], &resident), vec![1, 3, 10]);
        assert_eq!(missing(&[2, 5, 9], &resident), Vec::<u32>::new());
        assert_eq!(missing(&[], &resident), Vec::<u32>::new());
        assert_eq!(merged(&resident, &[1, 3, 10]), vec![1, 2, 3, 5, 9, 10]);
    }
}
