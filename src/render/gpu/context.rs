//! The wgpu device and queue a renderer draws with, and blocking readback.

use std::sync::mpsc;

use crate::error::{Error, Result};

/// A wgpu device and queue, shared by renderers and reused across frames.
#[derive(Clone, Debug)]
pub struct GpuContext {
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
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

/// Maps a MAP_READ buffer and copies it out (blocking).
pub(super) fn read_buffer<T: bytemuck::Pod>(
    ctx: &GpuContext,
    buf: &wgpu::Buffer,
) -> Result<Vec<T>> {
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
