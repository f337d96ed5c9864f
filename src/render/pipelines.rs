//! Uniform layouts and the pipelines: lit face triangles, wireframe
//! lines, marker billboards. WGSL lives in `shaders/`; each module is put
//! together here from `frame.wgsl` (shared uniforms and colour output) and
//! the pipeline's own file, and the face's from one of two deformation
//! parts, chosen by what the adapter can do ([`GpuCaps`]).

use bytemuck::{Pod, Zeroable};

use super::context::{ColorPath, GpuCaps};
use super::target::DEPTH_FORMAT;

/// Per-frame constants. Keep in sync with `Frame` in shaders/frame.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct FrameUniforms {
    pub view_proj: [[f32; 4]; 4],
    pub camera_pos: [f32; 4],
    pub key_dir: [f32; 4],
    pub key_color: [f32; 4],
    pub fill_dir: [f32; 4],
    pub fill_color: [f32; 4],
    pub ambient: [f32; 4],
    /// x: wireframe depth pull (clip space), y: marker pull towards the camera (m),
    /// z: 1 = the shaders encode sRGB ([`ColorPath::ShaderEncoded`]).
    pub params: [f32; 4],
    /// The cut-away ([`super::CutAway`]): x: 1 = on, y: the plane's x (m),
    /// z: the side removed (+1: x > plane, −1: x < plane), w unused.
    pub cut: [f32; 4],
}

/// Per primitive and pane. Keep in sync with `Material` in shaders/face.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct MaterialUniforms {
    pub base_color: [f32; 4],
    /// x: roughness, y: specular strength, z: 1 = use vertex colours, w: 1 = deform on the GPU.
    pub params: [f32; 4],
    /// x: markers per pane, y: influences per vertex, z: pane index.
    pub deform: [u32; 4],
}

/// One marker billboard. Keep in sync with `Instance` in shaders/markers.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct MarkerInstance {
    pub center: [f32; 3],
    pub radius: f32,
    pub color: [f32; 4],
    /// x: 0 filled sphere, 1 ring.
    pub style: [f32; 4],
}

pub(crate) struct Pipelines {
    pub samples: u32,
    /// The material layout has the GPU deformation's storage bindings.
    pub vertex_storage: bool,
    pub color: ColorPath,
    pub frame_layout: wgpu::BindGroupLayout,
    pub material_layout: wgpu::BindGroupLayout,
    pub face: wgpu::RenderPipeline,
    /// `face` with back faces culled ([`super::Renderer::cull_back_faces_if_unseen`]).
    pub face_culled: wgpu::RenderPipeline,
    pub lines: wgpu::RenderPipeline,
    /// The cut-away's face and wireframe (their fragment shaders discard
    /// the removed half; the others never discard, so that a software
    /// rasteriser tests depth before shading).
    pub face_cut: wgpu::RenderPipeline,
    pub lines_cut: wgpu::RenderPipeline,
    pub markers: wgpu::RenderPipeline,
}

const FRAME_WGSL: &str = include_str!("../../shaders/frame.wgsl");

/// The face module's WGSL: frame.wgsl, face.wgsl and a deformation part.
pub(crate) fn face_source(vertex_storage: bool) -> String {
    let deform = if vertex_storage {
        include_str!("../../shaders/face_deform_gpu.wgsl")
    } else {
        include_str!("../../shaders/face_deform_cpu.wgsl")
    };
    format!("{FRAME_WGSL}\n{}\n{deform}", include_str!("../../shaders/face.wgsl"))
}

fn vertex_buffers() -> [Option<wgpu::VertexBufferLayout<'static>>; 3] {
    const POS: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
    const NRM: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![1 => Float32x3];
    const COL: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![2 => Float32x4];
    [
        Some(wgpu::VertexBufferLayout { array_stride: 12, step_mode: wgpu::VertexStepMode::Vertex, attributes: &POS }),
        Some(wgpu::VertexBufferLayout { array_stride: 12, step_mode: wgpu::VertexStepMode::Vertex, attributes: &NRM }),
        Some(wgpu::VertexBufferLayout { array_stride: 16, step_mode: wgpu::VertexStepMode::Vertex, attributes: &COL }),
    ]
}

impl Pipelines {
    pub fn new(device: &wgpu::Device, samples: u32, caps: &GpuCaps) -> Self {
        let vertex_storage = caps.vertex_storage;
        let face_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(if vertex_storage { "talkface face.wgsl + face_deform_gpu.wgsl" } else { "talkface face.wgsl + face_deform_cpu.wgsl" }),
            source: wgpu::ShaderSource::Wgsl(face_source(vertex_storage).into()),
        });
        let marker_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("talkface markers.wgsl"),
            source: wgpu::ShaderSource::Wgsl(format!("{FRAME_WGSL}\n{}", include_str!("../../shaders/markers.wgsl")).into()),
        });
        let (frame_layout, material_layout) = bind_group_layouts(device, vertex_storage);
        let face_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("talkface face pipeline layout"),
            bind_group_layouts: &[Some(&frame_layout), Some(&material_layout)],
            immediate_size: 0,
        });
        let marker_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("talkface marker pipeline layout"),
            bind_group_layouts: &[Some(&frame_layout)],
            immediate_size: 0,
        });
        let out = Output {
            multisample: wgpu::MultisampleState { count: samples, mask: !0, alpha_to_coverage_enabled: false },
            color: [Some(wgpu::ColorTargetState { format: caps.color.format(), blend: None, write_mask: wgpu::ColorWrites::ALL })],
        };
        let buffers = vertex_buffers();
        let mesh = |label: &str, vs: &str, fs: &str, topology, cull| {
            let stage = Stage { module: &face_module, vs, fs, buffers: &buffers, topology, cull };
            out.pipeline(device, label, &face_layout, &stage)
        };
        let (tri, line) = (wgpu::PrimitiveTopology::TriangleList, wgpu::PrimitiveTopology::LineList);
        let face = mesh("talkface face pipeline", "vs_main", "fs_main", tri, None);
        let face_culled = mesh("talkface face pipeline (back faces culled)", "vs_main", "fs_main", tri, Some(wgpu::Face::Back));
        let lines = mesh("talkface wireframe pipeline", "vs_lines", "fs_lines", line, None);
        let face_cut = mesh("talkface cut-away face pipeline", "vs_main", "fs_cut", tri, None);
        let lines_cut = mesh("talkface cut-away wireframe pipeline", "vs_lines", "fs_lines_cut", line, None);
        const INST: [wgpu::VertexAttribute; 4] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32, 2 => Float32x4, 3 => Float32x4];
        let instances = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<MarkerInstance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &INST,
        })];
        let stage = Stage { module: &marker_module, vs: "vs_main", fs: "fs_main", buffers: &instances, topology: wgpu::PrimitiveTopology::TriangleList, cull: None };
        let markers = out.pipeline(device, "talkface marker pipeline", &marker_layout, &stage);
        Self { samples, vertex_storage, color: caps.color, frame_layout, material_layout, face, face_culled, lines, face_cut, lines_cut, markers }
    }
}

/// The frame layout (one uniform) and the material layout (a uniform, plus
/// the influence and displacement storage buffers when the vertex shader deforms).
fn bind_group_layouts(device: &wgpu::Device, vertex_storage: bool) -> (wgpu::BindGroupLayout, wgpu::BindGroupLayout) {
    let uniform = |binding, visibility| wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    };
    let storage = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::VERTEX,
        ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Storage { read_only: true }, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    };
    let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("talkface frame layout"),
        entries: &[uniform(0, wgpu::ShaderStages::VERTEX_FRAGMENT)],
    });
    let material_entries = [uniform(0, wgpu::ShaderStages::VERTEX_FRAGMENT), storage(1), storage(2)];
    let material_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("talkface material layout"),
        entries: if vertex_storage { &material_entries[..] } else { &material_entries[..1] },
    });
    (frame_layout, material_layout)
}

/// A pipeline's shader stages, vertex buffers and topology.
struct Stage<'a> {
    module: &'a wgpu::ShaderModule,
    vs: &'a str,
    fs: &'a str,
    buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    topology: wgpu::PrimitiveTopology,
    cull: Option<wgpu::Face>,
}

/// What every pipeline draws into: the multisampled colour target, depth tested and written.
struct Output {
    multisample: wgpu::MultisampleState,
    color: [Option<wgpu::ColorTargetState>; 1],
}

impl Output {
    fn pipeline(&self, device: &wgpu::Device, label: &str, layout: &wgpu::PipelineLayout, stage: &Stage) -> wgpu::RenderPipeline {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module: stage.module,
                entry_point: Some(stage.vs),
                compilation_options: Default::default(),
                buffers: stage.buffers,
            },
            primitive: wgpu::PrimitiveState { topology: stage.topology, cull_mode: stage.cull, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: self.multisample,
            fragment: Some(wgpu::FragmentState {
                module: stage.module,
                entry_point: Some(stage.fs),
                compilation_options: Default::default(),
                targets: &self.color,
            }),
            multiview_mask: None,
            cache: None,
        })
    }
}
