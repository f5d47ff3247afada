//! C ABI: the GPU renderer. A context (device and queue) is made once and reused;
//! each renderer keeps one uploaded BT Volume. Builds without the `gpu` feature return
//! BTV_STATUS_UNSUPPORTED from every function here.

use super::{arg, boundary, btv_status, out, FfiError};
#[cfg(feature = "gpu")]
use super::{give, slice_mut};
use crate::ffi::handles::btv_bt;
#[cfg(feature = "gpu")]
use crate::ffi::render::FrameArgs;
use crate::ffi::render::{btv_camera, btv_iso_level, btv_render_options};

/// A GPU device and queue, reusable across renderers and frames.
///
/// Thread-safety: any number of threads may use one context at once (to make
/// renderers, read the adapter name). Free it (once) only when no other thread uses
/// it; renderers made from it stay valid.
pub struct btv_gpu_context {
    #[cfg(feature = "gpu")]
    inner: crate::render::gpu::GpuContext,
}

/// A BT Volume uploaded to the GPU with its pipelines.
///
/// Thread-safety: any number of threads may call one renderer at once; the calls are
/// serialised internally (one frame at a time), so use one renderer per thread for
/// parallel rendering. Free it (once) only when no other thread uses it.
pub struct btv_gpu_renderer {
    #[cfg(feature = "gpu")]
    inner: std::sync::Mutex<crate::render::gpu::GpuRenderer>,
}

#[cfg(not(feature = "gpu"))]
fn no_gpu() -> FfiError {
    FfiError::Status(
        btv_status::Unsupported,
        "this btvol was built without the `gpu` feature".into(),
    )
}

/// Opens the first GPU adapter (Vulkan, else GL; software adapters such as Mesa's
/// lavapipe count).
///
/// Errors: NULL_POINTER (out); NO_ADAPTER (no adapter or device); UNSUPPORTED (built
/// without GPU support).
#[no_mangle]
pub extern "C" fn btv_gpu_context_new(out_ctx: *mut *mut btv_gpu_context) -> btv_status {
    boundary(|| {
        out(out_ctx, "out_ctx")?;
        #[cfg(feature = "gpu")]
        {
            give(
                out_ctx,
                btv_gpu_context {
                    inner: crate::render::gpu::GpuContext::new()?,
                },
            )
        }
        #[cfg(not(feature = "gpu"))]
        Err(no_gpu())
    })
}

/// Writes the adapter's name (NUL-terminated, truncated to fit) into `buf` of `len` bytes.
///
/// Errors: NULL_POINTER (ctx, buf); BUFFER_TOO_SMALL (len == 0); UNSUPPORTED (built
/// without GPU support).
#[no_mangle]
pub extern "C" fn btv_gpu_context_adapter_name(
    ctx: *const btv_gpu_context,
    buf: *mut std::ffi::c_char,
    len: usize,
) -> btv_status {
    boundary(|| {
        let _c = arg(ctx, "ctx")?;
        if buf.is_null() {
            return Err(FfiError::Null("buf"));
        }
        if len == 0 {
            return Err(FfiError::Buffer("buf has no room for the name".into()));
        }
        #[cfg(feature = "gpu")]
        {
            let name = _c.inner.adapter_name();
            let bytes = name.as_bytes();
            let n = bytes.len().min(len - 1);
            let dst = slice_mut(buf as *mut u8, len, n + 1, "buf")?;
            dst[..n].copy_from_slice(&bytes[..n]);
            dst[n] = 0;
            Ok(())
        }
        #[cfg(not(feature = "gpu"))]
        Err(no_gpu())
    })
}

/// Frees a GPU context; NULL is a no-op. Renderers made from it stay valid.
#[no_mangle]
pub extern "C" fn btv_gpu_context_free(ctx: *mut btv_gpu_context) {
    super::take(ctx)
}

/// A GPU renderer of a BT Volume (lattice or on demand). Each render uploads the cubes
/// that can hold its levels and the GPU does not hold yet (on demand, only those cubes
/// are made), so a volume whose whole lattice exceeds GPU memory renders when the cubes
/// of its levels fit. The renderer shares the volume's storage: `bt` may be freed first.
///
/// Errors: NULL_POINTER (ctx, bt, out); TOO_LARGE (the samples behind one cube layer's
/// shading normals exceed the adapter's buffer limits; at render: the cubes of the
/// levels exceed the renderer's 2 GiB budget or GPU memory; the message gives the
/// sizes); UNSUPPORTED.
#[no_mangle]
pub extern "C" fn btv_gpu_renderer_new(
    ctx: *const btv_gpu_context,
    bt: *const btv_bt,
    out_renderer: *mut *mut btv_gpu_renderer,
) -> btv_status {
    boundary(|| {
        out(out_renderer, "out_renderer")?;
        let _c = arg(ctx, "ctx")?;
        let _b = arg(bt, "bt")?;
        #[cfg(feature = "gpu")]
        {
            let r = crate::render::gpu::GpuRenderer::new(&_c.inner, &_b.inner)?;
            give(
                out_renderer,
                btv_gpu_renderer {
                    inner: std::sync::Mutex::new(r),
                },
            )
        }
        #[cfg(not(feature = "gpu"))]
        Err(no_gpu())
    })
}

/// Renders on the GPU with the same arguments, checks and image as `btv_render_cpu`.
/// Changing the camera needs no upload; new iso levels upload only the cubes the GPU
/// does not hold yet.
///
/// Errors: as `btv_render_cpu`; INVALID_ARGUMENT (more than 16384 pixels per edge
/// including supersampling); TOO_LARGE (the frame's buffers exceed the adapter's
/// buffer size, about 80 bytes per pixel exceed the memory limit, or the cubes of the
/// levels exceed the renderer's 2 GiB budget or GPU memory); UNSUPPORTED.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn btv_gpu_render(
    renderer: *const btv_gpu_renderer,
    camera: *const btv_camera,
    levels: *const btv_iso_level,
    n_levels: usize,
    options: *const btv_render_options,
    rgba: *mut u8,
    rgba_len: usize,
    depth: *mut f32,
    depth_len: usize,
) -> btv_status {
    boundary(|| {
        #[cfg(not(feature = "gpu"))]
        {
            let _ = (renderer, camera, levels, n_levels, options);
            let _ = (rgba, rgba_len, depth, depth_len);
            Err(no_gpu())
        }
        #[cfg(feature = "gpu")]
        {
            let r = arg(renderer, "renderer")?;
            let f = FrameArgs::new(
                camera, levels, n_levels, options, rgba, rgba_len, depth, depth_len,
            )?;
            let mut guard = r.inner.lock().unwrap_or_else(|p| p.into_inner());
            let img = guard.render(&f.camera, &f.levels, &f.options)?;
            f.rgba.copy_from_slice(&img.rgba);
            if let Some(d) = f.depth {
                d.copy_from_slice(&img.depth);
            }
            Ok(())
        }
    })
}

/// Tetrahedra the last frame drew (those whose range contains an iso level).
///
/// Errors: NULL_POINTER (renderer, count); UNSUPPORTED.
#[no_mangle]
pub extern "C" fn btv_gpu_renderer_drawn_tets(
    renderer: *const btv_gpu_renderer,
    count: *mut u32,
) -> btv_status {
    boundary(|| {
        let _r = arg(renderer, "renderer")?;
        let _c = out(count, "count")?;
        #[cfg(feature = "gpu")]
        {
            *_c = _r
                .inner
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .drawn_tets();
            Ok(())
        }
        #[cfg(not(feature = "gpu"))]
        Err(no_gpu())
    })
}

/// Frees a GPU renderer; NULL is a no-op.
#[no_mangle]
pub extern "C" fn btv_gpu_renderer_free(renderer: *mut btv_gpu_renderer) {
    super::take(renderer)
}
