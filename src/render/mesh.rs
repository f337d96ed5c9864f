//! GPU buffers of a [`CpuMesh`]: static colours and indices, and per pane
//! ("slot") position and normal buffers that the CPU deformation rewrites
//! each frame; or, for deformation on the GPU, neutral positions plus a
//! per-vertex table of (marker, weight) influences.

use wgpu::util::DeviceExt;

use super::pipelines::{MaterialUniforms, Pipelines};
use super::{GpuContext, RenderError};
use crate::mesh::{CpuMesh, Primitive};

/// One pane's buffers of one primitive.
pub(crate) struct Slot {
    pub positions: wgpu::Buffer,
    pub normals: wgpu::Buffer,
    pub material: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
}

pub(crate) struct GpuPrimitive {
    pub vertex_count: usize,
    pub colors: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
    pub edges: wgpu::Buffer,
    pub edge_count: u32,
    pub slots: Vec<Slot>,
    pub material: MaterialUniforms,
    pub influence: Option<wgpu::Buffer>,
}

/// Sparse deformation weights for the GPU path (from
/// [`crate::animate::deform::Deformer::gpu_influences`]).
pub use crate::animate::deform::Influences as GpuInfluences;

/// A mesh on the GPU, with `panes` independent poses.
pub struct GpuMesh {
    pub(crate) primitives: Vec<GpuPrimitive>,
    /// Marker displacements of every pane (where the adapter has vertex-stage storage buffers).
    pub(crate) displacement: Option<wgpu::Buffer>,
    pub(crate) markers_per_pane: usize,
    pub panes: usize,
    pub(crate) neutral: Vec<(Vec<[f32; 3]>, Vec<[f32; 3]>)>,
}

/// Unique undirected edges of a triangle list, as a line list.
fn edges(indices: &[u32]) -> Vec<u32> {
    let mut e: Vec<(u32, u32)> = indices
        .chunks_exact(3)
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| if a < b { (a, b) } else { (b, a) })
        .collect();
    e.sort_unstable();
    e.dedup();
    e.into_iter().flat_map(|(a, b)| [a, b]).collect()
}

impl GpuMesh {
    /// Uploads `mesh` with `panes` pose slots; with `influences`, the GPU
    /// deformation tables too.
    pub(crate) fn new(ctx: &GpuContext, pipelines: &Pipelines, mesh: &CpuMesh, panes: usize, influences: Option<&GpuInfluences>) -> Result<Self, RenderError> {
        mesh.validate().map_err(|e| RenderError::Mesh(e.to_string()))?;
        if influences.is_some() && !pipelines.vertex_storage {
            return Err(RenderError::Unsupported(format!(
                "GPU deformation needs storage buffers in the vertex stage, which {} does not offer: use the CPU deformation",
                ctx.caps.adapter
            )));
        }
        ctx.scoped("upload the mesh", || Self::create(ctx, pipelines, mesh, panes, influences))?
    }

    fn create(ctx: &GpuContext, pipelines: &Pipelines, mesh: &CpuMesh, panes: usize, influences: Option<&GpuInfluences>) -> Result<Self, RenderError> {
        let panes = panes.max(1);
        let device = &ctx.device;
        let markers_per_pane = influences.map(|i| i.markers).unwrap_or(1).max(1);
        let storage = |label: &str, size: usize, usage| {
            device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size: size as u64, usage, mapped_at_creation: false })
        };
        let displacement = pipelines.vertex_storage.then(|| {
            storage("talkface marker displacements", panes * markers_per_pane * 16, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST)
        });
        let dummy = pipelines.vertex_storage.then(|| storage("talkface no influences", 16, wgpu::BufferUsages::STORAGE));
        let storage_pair = dummy.as_ref().zip(displacement.as_ref());
        let mut primitives = Vec::new();
        let mut neutral = Vec::new();
        for (pi, p) in mesh.primitives.iter().enumerate() {
            let (colors, indices, edges, edge_count) = topology_buffers(device, p);
            let influence = influence_buffer(device, influences, pi, p)?;
            let m = &p.material;
            let material = MaterialUniforms {
                base_color: m.base_color,
                params: [m.roughness, 0.25 * (1.0 - m.roughness) + 0.05, if p.colors.is_some() { 1.0 } else { 0.0 }, 0.0],
                deform: [markers_per_pane as u32, influences.map(|i| i.per_vertex as u32).unwrap_or(0), 0, 0],
            };
            let slots = (0..panes).map(|pane| pane_slot(device, pipelines, p, pane, material, influence.as_ref(), storage_pair)).collect();
            neutral.push((p.positions_m.clone(), p.normals.clone()));
            primitives.push(GpuPrimitive {
                vertex_count: p.vertex_count(),
                colors,
                indices,
                index_count: p.indices.len() as u32,
                edges,
                edge_count,
                slots,
                material,
                influence,
            });
        }
        Ok(Self { primitives, displacement, markers_per_pane, panes, neutral })
    }

    pub fn has_gpu_deformation(&self) -> bool {
        self.primitives.iter().any(|p| p.influence.is_some())
    }
}

/// A primitive's colour, index and edge buffers (never empty: a placeholder
/// stands in for no data) and its edge index count.
fn topology_buffers(device: &wgpu::Device, p: &Primitive) -> (wgpu::Buffer, wgpu::Buffer, wgpu::Buffer, u32) {
    let colors: Vec<[f32; 4]> = p.colors.clone().unwrap_or_else(|| vec![[1.0; 4]; p.vertex_count()]);
    let colors = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(&format!("talkface colours {}", p.name)),
        contents: bytemuck::cast_slice(&colors),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let index_data = if p.indices.is_empty() { vec![0u32; 3] } else { p.indices.clone() };
    let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(&format!("talkface indices {}", p.name)),
        contents: bytemuck::cast_slice(&index_data),
        usage: wgpu::BufferUsages::INDEX,
    });
    let edge_data = edges(&p.indices);
    let edges = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(&format!("talkface edges {}", p.name)),
        contents: bytemuck::cast_slice(if edge_data.is_empty() { &[0u32, 0] } else { &edge_data[..] }),
        usage: wgpu::BufferUsages::INDEX,
    });
    (colors, indices, edges, edge_data.len() as u32)
}

/// Primitive `pi`'s (marker, weight) table as a storage buffer, checked to have `per_vertex` pairs per vertex.
fn influence_buffer(device: &wgpu::Device, influences: Option<&GpuInfluences>, pi: usize, p: &Primitive) -> Result<Option<wgpu::Buffer>, RenderError> {
    let Some(inf) = influences else { return Ok(None) };
    let pairs = inf.pairs.get(pi).ok_or_else(|| RenderError::Mesh("influence table has fewer primitives than the mesh".into()))?;
    if pairs.len() != p.vertex_count() * inf.per_vertex {
        return Err(RenderError::Mesh(format!("influence table of primitive {} has the wrong size", p.name)));
    }
    let flat: Vec<[f32; 2]> = pairs.iter().map(|&(m, w)| [m as f32, w]).collect();
    Ok(Some(device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(&format!("talkface influences {}", p.name)),
        contents: bytemuck::cast_slice(if flat.is_empty() { &[[0.0f32; 2]][..] } else { &flat[..] }),
        usage: wgpu::BufferUsages::STORAGE,
    })))
}

/// One pane's pose buffers, material uniform and bind group of a primitive;
/// `storage` is (placeholder influences, displacements) when the vertex shader deforms.
fn pane_slot(
    device: &wgpu::Device,
    pipelines: &Pipelines,
    p: &Primitive,
    pane: usize,
    material: MaterialUniforms,
    influence: Option<&wgpu::Buffer>,
    storage: Option<(&wgpu::Buffer, &wgpu::Buffer)>,
) -> Slot {
    let vbuf = |label: &str, data: &[[f32; 3]]| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(&format!("talkface {label} {} pane {pane}", p.name)),
            contents: bytemuck::cast_slice(if data.is_empty() { &[[0.0f32; 3]][..] } else { data }),
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        })
    };
    let positions = vbuf("positions", &p.positions_m);
    let normals = vbuf("normals", &p.normals);
    let mut mat = material;
    mat.deform[2] = pane as u32;
    let material_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(&format!("talkface material {} pane {pane}", p.name)),
        contents: bytemuck::bytes_of(&mat),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    });
    let mut entries = vec![wgpu::BindGroupEntry { binding: 0, resource: material_buf.as_entire_binding() }];
    if let Some((dummy, displacement)) = storage {
        entries.push(wgpu::BindGroupEntry { binding: 1, resource: influence.unwrap_or(dummy).as_entire_binding() });
        entries.push(wgpu::BindGroupEntry { binding: 2, resource: displacement.as_entire_binding() });
    }
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(&format!("talkface material bind group {} pane {pane}", p.name)),
        layout: &pipelines.material_layout,
        entries: &entries,
    });
    Slot { positions, normals, material: material_buf, bind_group }
}
