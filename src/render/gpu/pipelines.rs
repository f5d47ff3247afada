//! The renderer's pipelines and bind group layouts, one per stage (see the module
//! docs of [`super`] for what each stage does and binds).

use super::shaders;

/// The compiled stages and their bind group layouts.
pub(super) struct Pipelines {
    pub(super) cull: wgpu::ComputePipeline,
    pub(super) tet: wgpu::RenderPipeline,
    pub(super) accumulate: wgpu::ComputePipeline,
    pub(super) resolve: wgpu::ComputePipeline,
    pub(super) cull_layout: wgpu::BindGroupLayout,
    pub(super) tet_layout: wgpu::BindGroupLayout,
    pub(super) composite_layout: wgpu::BindGroupLayout,
}

pub(super) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
pub(super) const T_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
pub(super) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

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
    pub(super) fn new(device: &wgpu::Device) -> Self {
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
                layout_entry(7, S::VERTEX, storage(true)),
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
