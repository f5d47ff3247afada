//! The window's graphics: the wgpu surface, egui's renderer, and one redraw.

use std::sync::Arc;
use std::time::{Duration, Instant};

use winit::dpi::PhysicalSize;
use winit::event_loop::{ActiveEventLoop, ControlFlow};
use winit::window::Window;

use super::worker::spawn_renderer;
use super::{App, PANEL_WIDTH};
use crate::error::{Error, Result};
use crate::render::gpu::GpuContext;
use crate::viewer::{RenderPath, RendererChoice};

pub(super) struct Gfx {
    pub(super) window: Arc<Window>,
    pub(super) surface: wgpu::Surface<'static>,
    pub(super) config: wgpu::SurfaceConfiguration,
    pub(super) ctx: GpuContext,
    pub(super) egui_renderer: egui_wgpu::Renderer,
    pub(super) egui_state: egui_winit::State,
}

impl App {
    pub(super) fn init_graphics(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let [w, h] = self.opts.size;
        let attrs = Window::default_attributes()
            .with_title(format!("btvol view - {}", self.source.name()))
            .with_inner_size(PhysicalSize::new(w + PANEL_WIDTH as u32, h));
        let window = Arc::new(
            event_loop
                .create_window(attrs)
                .map_err(|e| Error::Unsupported(format!("cannot create the window: {e}")))?,
        );
        let sf = window.scale_factor();
        if sf != 1.0 {
            let _ = window.request_inner_size(PhysicalSize::new(
                w + (PANEL_WIDTH as f64 * sf).round() as u32,
                h,
            ));
        }
        let backends =
            wgpu::Backends::from_env().unwrap_or(wgpu::Backends::VULKAN | wgpu::Backends::GL);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends,
            ..wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
                self.display.clone(),
            ))
        });
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| Error::NoAdapter(format!("cannot create a wgpu surface: {e}")))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .map_err(|e| Error::NoAdapter(format!("no GPU adapter can present to the window: {e}")))?;
        let ctx = GpuContext::from_adapter(&adapter)?;
        self.adapter = ctx.adapter_name();
        let needs =
            wgpu::DownlevelFlags::COMPUTE_SHADERS | wgpu::DownlevelFlags::INDIRECT_EXECUTION;
        eprintln!("btvol view: window on {}", self.adapter);
        let bt_ctx = if self.opts.renderer == RendererChoice::Cpu {
            None
        } else if !adapter.get_downlevel_capabilities().flags.contains(needs) {
            eprintln!(
                "btvol view: {} has no compute shaders or indirect draws; using the CPU renderer",
                self.adapter
            );
            None
        } else {
            Some(ctx.clone()).filter(|c| self.opts.renderer.wants_gpu(c))
        };
        self.path = Some(if bt_ctx.is_some() {
            RenderPath::Gpu
        } else {
            RenderPath::Cpu
        });
        self.worker = Some(spawn_renderer(bt_ctx, self.waker.clone()));

        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| Error::NoAdapter("the surface offers no format".into()))?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(ctx.device(), &config);
        let egui_renderer = egui_wgpu::Renderer::new(
            ctx.device(),
            format,
            egui_wgpu::RendererOptions {
                dithering: false,
                ..Default::default()
            },
        );
        let egui_state = egui_winit::State::new(
            self.egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(sf as f32),
            window.theme(),
            Some(ctx.device().limits().max_texture_dimension_2d as usize),
        );
        window.request_redraw();
        self.gfx = Some(Gfx {
            window,
            surface,
            config,
            ctx,
            egui_renderer,
            egui_state,
        });
        Ok(())
    }

    pub(super) fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        let Some(gfx) = &mut self.gfx else { return };
        let raw = gfx.egui_state.take_egui_input(&gfx.window);
        let ctx = self.egui.clone();
        let out = ctx.run_ui(raw, |ui| self.ui(ui));
        let Some(gfx) = &mut self.gfx else { return };
        gfx.egui_state
            .handle_platform_output(&gfx.window, out.platform_output);
        let ppp = out.pixels_per_point;
        let prims = ctx.tessellate(out.shapes, ppp);
        let mut deltas = out.textures_delta;
        let (device, queue) = (gfx.ctx.device(), gfx.ctx.queue());
        for (id, list) in deltas.set.drain() {
            for d in list {
                gfx.egui_renderer.update_texture(device, queue, id, &d);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [gfx.config.width, gfx.config.height],
            pixels_per_point: ppp,
        };
        let mut enc = device.create_command_encoder(&Default::default());
        let mut cmds = gfx
            .egui_renderer
            .update_buffers(device, queue, &mut enc, &prims, &screen);
        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) => Some(f),
            wgpu::CurrentSurfaceTexture::Suboptimal(f) => {
                gfx.surface.configure(device, &gfx.config);
                Some(f)
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                gfx.surface.configure(device, &gfx.config);
                gfx.window.request_redraw();
                None
            }
            _ => None,
        };
        if let Some(frame) = &frame {
            let view = frame.texture.create_view(&Default::default());
            let pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            gfx.egui_renderer
                .render(&mut pass.forget_lifetime(), &prims, &screen);
        }
        cmds.push(enc.finish());
        queue.submit(cmds);
        let presented = frame.is_some();
        if let Some(frame) = frame {
            queue.present(frame);
        }
        for id in deltas.free.drain() {
            gfx.egui_renderer.free_texture(&id);
        }
        if presented {
            if let Some((mut info, since)) = self.to_print.take() {
                // From the input that asked for this image to its presentation.
                info.latency_ms = since.elapsed().as_secs_f64() * 1e3;
                // The overlays drawn with this image.
                info.overlays = self.overlays;
                if let Some(f) = &mut self.figures {
                    // Known only now: one more redraw shows it in the panel.
                    f.latency_ms = info.latency_ms;
                    gfx.window.request_redraw();
                }
                if self.opts.print_frames {
                    println!("{}", info.line());
                }
            }
        }
        // egui's own repaint wishes (animations, tooltips).
        if let Some(vo) = out.viewport_output.get(&egui::ViewportId::ROOT) {
            let d = vo.repaint_delay;
            if d.is_zero() {
                gfx.window.request_redraw();
            } else if d < Duration::from_secs(3600) {
                let at = Instant::now() + d;
                event_loop.set_control_flow(ControlFlow::WaitUntil(at));
            }
        }
        if self.quit {
            event_loop.exit();
        }
    }
}
