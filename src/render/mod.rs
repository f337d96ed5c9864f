//! The GPU face renderer (wgpu): a lit face deformed by markers, marker
//! clouds coloured by source, an optional wireframe, in one pane or several
//! side by side, drawn offscreen into a colour + depth target that is read
//! back as pixels or shown as a texture. Nothing here needs a window.
//!
//! Marker palette (Figure 2 of the paper draws measured thin black, neural
//! thick black and linear gray; a marker cloud follows that where it can):
//! measured = small filled black spheres, neural = large black rings (the
//! "thick" line), linear = medium gray spheres; further estimators get
//! distinct hues ([`Palette::for_source`]).

pub mod context;
mod mesh;
mod pipelines;
mod sequence;
mod target;

use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

pub use context::{one_line, scoped_on, ColorPath, ErrorLog, GpuCaps, GpuContext};
pub use mesh::{GpuInfluences, GpuMesh};
pub use pipelines::{FrameUniforms, MarkerInstance, MaterialUniforms};
pub use sequence::FramePipeline;
pub use target::{read_texture_rgba, OffscreenTarget, COLOR_FORMAT, DEPTH_FORMAT, SAMPLES};

use crate::image::Image;
use crate::mesh::CpuMesh;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter ({reason}): {advice}")]
    NoAdapter { reason: String, advice: String },
    #[error("cannot open the GPU device {0}")]
    Device(String),
    /// wgpu reported an error (validation, out of memory, internal) while
    /// doing `what`; caught by an error scope instead of panicking.
    #[error("the GPU failed to {what}: {detail} (try another backend with WGPU_BACKEND=vulkan or WGPU_BACKEND=gl, or report it with `talkface gpu`'s output)")]
    Gpu { what: String, detail: String },
    /// Something this adapter cannot do.
    #[error("{0}")]
    Unsupported(String),
    #[error("render target {width}×{height} is empty or too large")]
    Size { width: u32, height: u32 },
    #[error("cannot read the image back: {0}")]
    Readback(String),
    #[error("mesh cannot be drawn: {0}")]
    Mesh(String),
    #[error("{0} samples per pixel: use 1 or 4")]
    Samples(u32),
    #[error("a {target}-sample target for a renderer made for {renderer} samples")]
    SampleMismatch { target: u32, renderer: u32 },
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
}

/// How a marker cloud looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerStyle {
    /// Linear RGB(A).
    pub color: [f32; 4],
    pub radius_m: f32,
    /// A ring instead of a filled sphere.
    pub ring: bool,
}

/// The documented marker palette.
pub struct Palette;

impl Palette {
    pub const MEASURED: MarkerStyle = MarkerStyle { color: [0.0, 0.0, 0.0, 1.0], radius_m: 0.0016, ring: false };
    pub const NEURAL: MarkerStyle = MarkerStyle { color: [0.0, 0.0, 0.0, 1.0], radius_m: 0.0028, ring: true };
    pub const LINEAR: MarkerStyle = MarkerStyle { color: [0.33, 0.33, 0.33, 1.0], radius_m: 0.0021, ring: false };
    /// Intraoral sensors (tongue, incisors), drawn in the cut-away view:
    /// a saturated teal no other source uses, seen against tongue and gums.
    pub const INTRAORAL: [f32; 4] = [0.0, 0.62, 0.70, 1.0];
    /// Further estimators (beyond the paper's), in turn.
    pub const OTHERS: [[f32; 4]; 4] = [
        [0.02, 0.22, 0.65, 1.0],
        [0.70, 0.10, 0.05, 1.0],
        [0.05, 0.45, 0.12, 1.0],
        [0.55, 0.25, 0.60, 1.0],
    ];

    /// A source's style for its intraoral sensors: its shape and size in [`Palette::INTRAORAL`].
    pub fn intraoral(source: MarkerStyle) -> MarkerStyle {
        MarkerStyle { color: Self::INTRAORAL, ..source }
    }

    /// The style for a source name: "measured", "neural", "linear", or another estimator.
    pub fn for_source(name: &str, other_index: usize) -> MarkerStyle {
        match name {
            "measured" => Self::MEASURED,
            "neural" => Self::NEURAL,
            "linear" => Self::LINEAR,
            _ => MarkerStyle { color: Self::OTHERS[other_index % Self::OTHERS.len()], radius_m: 0.0021, ring: false },
        }
    }
}

/// Marker positions (mesh space, metres) drawn in one style.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerCloud {
    pub positions_m: Vec<[f32; 3]>,
    pub style: MarkerStyle,
}

/// The pose of the face in a pane.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshPose {
    /// The mesh as uploaded.
    Neutral,
    /// Deformed on the CPU: positions and normals per primitive.
    Cpu { positions: Vec<Vec<[f32; 3]>>, normals: Vec<Vec<[f32; 3]>> },
    /// Deformed on the GPU: one displacement (m) per marker of the influence table.
    Gpu { displacements_m: Vec<[f32; 3]> },
    /// No face in this pane (markers alone).
    Hidden,
}

/// One viewport.
#[derive(Debug, Clone, PartialEq)]
pub struct Pane {
    pub pose: MeshPose,
    pub markers: Vec<MarkerCloud>,
}

/// An orbit camera around `target`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub target_m: [f32; 3],
    pub distance_m: f32,
    /// Rotation about +Y (radians; 0 looks at the face from +Z).
    pub yaw: f32,
    /// Elevation (radians; positive looks from above).
    pub pitch: f32,
    pub fov_y: f32,
}

impl Camera {
    /// A frontal view framing `mesh`'s bounds (height fills ~90% of a pane).
    pub fn framing(mesh: &CpuMesh) -> Camera {
        let (center, size) = match mesh.bounds() {
            Some(b) => (b.center(), b.size()),
            None => ([0.0; 3], [0.2; 3]),
        };
        let fov_y: f32 = 30f32.to_radians();
        let half = 0.5 * size[1].max(size[0]) / 0.9;
        let distance = half / (0.5 * fov_y).tan() + 0.5 * size[2];
        Camera { target_m: center, distance_m: distance, yaw: 0.0, pitch: 0.0, fov_y }
    }

    /// A frontal view of the face: from just below the lowest marker to the
    /// top of the mesh, centred on the markers left to right.
    pub fn framing_face(mesh: &CpuMesh, markers_m: &[[f32; 3]]) -> Camera {
        let finite: Vec<&[f32; 3]> = markers_m.iter().filter(|p| p.iter().all(|v| v.is_finite())).collect();
        let Some(b) = mesh.bounds() else { return Camera::framing(mesh) };
        if finite.is_empty() {
            return Camera::framing(mesh);
        }
        let n = finite.len() as f32;
        let cx = finite.iter().map(|p| p[0]).sum::<f32>() / n;
        let cz = finite.iter().map(|p| p[2]).sum::<f32>() / n;
        let bottom = finite.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min) - 0.025;
        let top = b.max[1];
        let fov_y: f32 = 30f32.to_radians();
        let half = 0.5 * (top - bottom) / 0.92;
        let target = [cx, 0.5 * (top + bottom), cz - 0.08];
        let distance = half / (0.5 * fov_y).tan() + 0.08;
        Camera { target_m: target, distance_m: distance, yaw: 0.0, pitch: 0.0, fov_y }
    }

    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::from(self.target_m) + self.distance_m * Vec3::new(sy * cp, sp, cy * cp)
    }

    /// Clip from world (wgpu depth range [0, 1]).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = glam::camera::rh::view::look_at_mat4(self.eye(), Vec3::from(self.target_m), Vec3::Y);
        let near = (self.distance_m * 0.05).max(1e-3);
        let far = self.distance_m * 10.0 + 1.0;
        let proj = glam::camera::rh::proj::directx::perspective(self.fov_y, aspect, near, far);
        proj * view
    }

    /// Where the renderer draws world point `p_m` in a pane of `size`
    /// (width, height; pixels or points, x right, y down, from the pane's
    /// top-left): [`Camera::view_proj`] of the pane's aspect, as the
    /// renderer's viewport maps it. `None` behind the eye.
    pub fn project(&self, p_m: [f32; 3], size: [f32; 2]) -> Option<[f32; 2]> {
        let clip = self.view_proj(size[0] / size[1]) * glam::Vec4::new(p_m[0], p_m[1], p_m[2], 1.0);
        if !(clip.w > 0.0) {
            return None;
        }
        let (x, y) = (clip.x / clip.w, clip.y / clip.w);
        Some([(x + 1.0) * 0.5 * size[0], (1.0 - y) * 0.5 * size[1]])
    }

    /// The ray through `at` of a pane of `size` (as [`Camera::project`]):
    /// its origin (the eye, metres) and unit direction; every point of it
    /// in front of the eye projects back to `at`.
    pub fn ray(&self, at: [f32; 2], size: [f32; 2]) -> ([f32; 3], [f32; 3]) {
        let inv = self.view_proj(size[0] / size[1]).inverse();
        let ndc = glam::Vec2::new(2.0 * at[0] / size[0] - 1.0, 1.0 - 2.0 * at[1] / size[1]);
        let far = inv.project_point3(glam::Vec3::new(ndc.x, ndc.y, 1.0));
        let eye = self.eye();
        (eye.to_array(), (far - eye).normalize().to_array())
    }
}

/// The cut-away view: the face is cut at the midsagittal plane `x = plane_x_m`
/// (mesh space) and the half on the camera's side is not drawn, so that the
/// tongue, the teeth and the intraoral sensors show (shaders/face.wgsl).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutAway {
    pub plane_x_m: f32,
}

impl CutAway {
    /// The plane through the middle of `mesh`'s bounds (both faces are symmetric about x = 0).
    pub fn midsagittal(mesh: &CpuMesh) -> CutAway {
        CutAway { plane_x_m: mesh.bounds().map_or(0.0, |b| b.center()[0]) }
    }

    /// The frame uniform: on, the plane, and the side of `eye` (+1 when the eye is on the plane).
    fn uniform(cut: Option<CutAway>, eye: Vec3) -> [f32; 4] {
        match cut {
            None => [0.0; 4],
            Some(c) => [1.0, c.plane_x_m, if eye.x < c.plane_x_m { -1.0 } else { 1.0 }, 0.0],
        }
    }
}

/// What to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Side by side, left to right (e.g. measured | neural | linear), or one pane (overlay).
    pub panes: Vec<Pane>,
    pub camera: Camera,
    pub show_mesh: bool,
    pub show_wireframe: bool,
    pub show_markers: bool,
    /// Linear RGB background.
    pub background: [f32; 3],
    /// Draw the face cut open at the midsagittal plane (None: whole).
    pub cutaway: Option<CutAway>,
}

/// Linear light to the sRGB transfer curve (IEC 61966-2-1), as
/// `srgb_encode` in shaders/frame.wgsl.
pub fn srgb_encode(linear: f64) -> f64 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.0031308 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

/// Pipelines and per-frame buffers on one device.
pub struct Renderer {
    pub ctx: GpuContext,
    pipelines: pipelines::Pipelines,
    frame_buf: wgpu::Buffer,
    frame_group: wgpu::BindGroup,
    /// Faces seen from behind are not drawn (see [`Renderer::cull_back_faces_if_unseen`]).
    cull_back_faces: bool,
}

impl Renderer {
    /// Pipelines for targets of `samples` (1 or 4) samples per pixel, or
    /// fewer where the adapter cannot multisample ([`Renderer::samples`]
    /// tells what was granted).
    pub fn new(ctx: GpuContext, samples: u32) -> Result<Self, RenderError> {
        if samples != 1 && samples != 4 {
            return Err(RenderError::Samples(samples));
        }
        let samples = samples.min(ctx.caps.max_samples);
        let (pipelines, frame_buf, frame_group) = ctx.scoped("create the render pipelines", || {
            let pipelines = pipelines::Pipelines::new(&ctx.device, samples, &ctx.caps);
            let frame_buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("talkface frame uniforms"),
                size: std::mem::size_of::<FrameUniforms>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let frame_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("talkface frame bind group"),
                layout: &pipelines.frame_layout,
                entries: &[wgpu::BindGroupEntry { binding: 0, resource: frame_buf.as_entire_binding() }],
            });
            (pipelines, frame_buf, frame_group)
        })?;
        Ok(Self { ctx, pipelines, frame_buf, frame_group, cull_back_faces: false })
    }

    /// True when faces seen from behind are skipped (off unless
    /// [`Renderer::cull_back_faces_if_unseen`] turned it on).
    pub fn culls_back_faces(&self) -> bool {
        self.cull_back_faces
    }

    /// Turns back-face culling on when it does not change `scene` (a
    /// sequence's neutral frame, say): the scene is drawn both ways into
    /// `target` and culling stays on only if at most 0.1 % of the pixels
    /// differ by more than 8 levels (MSAA samples at silhouettes, where a
    /// back face ties with its front neighbour). A mesh wound inside out, or
    /// one seen through an opening from behind, shows back faces over whole
    /// areas and keeps them. Culling halves the triangles a software
    /// rasteriser fills and depth-tests; the cut-away never culls.
    pub fn cull_back_faces_if_unseen(&mut self, mesh: &GpuMesh, scene: &Scene, target: &OffscreenTarget) -> Result<bool, RenderError> {
        self.cull_back_faces = false;
        let all = self.render_image(Some(mesh), scene, target)?;
        self.cull_back_faces = true;
        let culled = self.render_image(Some(mesh), scene, target)?;
        let differing = all.rgba.chunks_exact(4).zip(culled.rgba.chunks_exact(4)).filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 8)).count();
        self.cull_back_faces = differing * 1000 <= all.rgba.len() / 4;
        Ok(self.cull_back_faces)
    }

    /// What the device can do (and so which paths this renderer takes).
    pub fn caps(&self) -> &GpuCaps {
        &self.ctx.caps
    }

    /// True when meshes may be uploaded with influences and drawn with
    /// [`MeshPose::Gpu`] on this device.
    pub fn gpu_deformation(&self) -> bool {
        self.pipelines.vertex_storage
    }

    /// A headless renderer on the first adapter, for `samples` per pixel.
    pub fn headless(samples: u32) -> Result<Self, RenderError> {
        Self::new(GpuContext::new_headless()?, samples)
    }

    pub fn samples(&self) -> u32 {
        self.pipelines.samples
    }

    /// A target matching this renderer's sample count.
    pub fn target(&self, width: u32, height: u32) -> Result<OffscreenTarget, RenderError> {
        OffscreenTarget::new(&self.ctx, width, height, self.pipelines.samples)
    }

    /// Uploads a mesh with `panes` pose slots (and GPU deformation tables).
    pub fn upload(&self, mesh: &CpuMesh, panes: usize, influences: Option<&GpuInfluences>) -> Result<GpuMesh, RenderError> {
        GpuMesh::new(&self.ctx, &self.pipelines, mesh, panes, influences)
    }

    fn write_poses(&self, mesh: &GpuMesh, scene: &Scene) -> Result<(), RenderError> {
        let q = &self.ctx.queue;
        let mut displacements = vec![[0.0f32; 4]; mesh.panes * mesh.markers_per_pane];
        for (pane_index, pane) in scene.panes.iter().enumerate().take(mesh.panes) {
            let gpu = matches!(pane.pose, MeshPose::Gpu { .. });
            if gpu && !mesh.has_gpu_deformation() {
                return Err(RenderError::Mesh("a GPU pose for a mesh uploaded without influences".into()));
            }
            for (pi, prim) in mesh.primitives.iter().enumerate() {
                let slot = &prim.slots[pane_index];
                let mut mat = prim.material;
                mat.params[3] = if gpu && prim.influence.is_some() { 1.0 } else { 0.0 };
                mat.deform[2] = pane_index as u32;
                q.write_buffer(&slot.material, 0, bytemuck::bytes_of(&mat));
                match &pane.pose {
                    MeshPose::Cpu { positions, normals } => {
                        let (p, n) = (&positions[pi], &normals[pi]);
                        if p.len() != prim.vertex_count || n.len() != prim.vertex_count {
                            return Err(RenderError::Mesh(format!("pose of primitive {pi} has the wrong vertex count")));
                        }
                        if prim.vertex_count > 0 {
                            q.write_buffer(&slot.positions, 0, bytemuck::cast_slice(p));
                            q.write_buffer(&slot.normals, 0, bytemuck::cast_slice(n));
                        }
                    }
                    MeshPose::Neutral | MeshPose::Gpu { .. } => {
                        let (p, n) = &mesh.neutral[pi];
                        if prim.vertex_count > 0 {
                            q.write_buffer(&slot.positions, 0, bytemuck::cast_slice(p));
                            q.write_buffer(&slot.normals, 0, bytemuck::cast_slice(n));
                        }
                    }
                    MeshPose::Hidden => {}
                }
            }
            if let MeshPose::Gpu { displacements_m } = &pane.pose {
                for (m, d) in displacements_m.iter().enumerate().take(mesh.markers_per_pane) {
                    displacements[pane_index * mesh.markers_per_pane + m] = [d[0], d[1], d[2], 0.0];
                }
            }
        }
        if let Some(buf) = &mesh.displacement {
            q.write_buffer(buf, 0, bytemuck::cast_slice(&displacements));
        }
        Ok(())
    }

    /// Draws `scene` into `target`; `mesh` needs at least as many pose slots as panes.
    pub fn render(&self, mesh: Option<&GpuMesh>, scene: &Scene, target: &OffscreenTarget) -> Result<(), RenderError> {
        if target.samples != self.pipelines.samples {
            return Err(RenderError::SampleMismatch { target: target.samples, renderer: self.pipelines.samples });
        }
        self.ctx.scoped("draw the frame", || self.encode_and_submit(mesh, scene, target))?
    }

    fn encode_and_submit(&self, mesh: Option<&GpuMesh>, scene: &Scene, target: &OffscreenTarget) -> Result<(), RenderError> {
        let panes = scene.panes.len().max(1);
        if let Some(m) = mesh {
            if m.panes < scene.panes.len() {
                return Err(RenderError::Mesh(format!("{} panes but the mesh has {} pose slots", scene.panes.len(), m.panes)));
            }
            self.write_poses(m, scene)?;
        }
        let pane_w = target.width as f32 / panes as f32;
        let uniforms = self.frame_uniforms(scene, pane_w / target.height as f32);
        self.ctx.queue.write_buffer(&self.frame_buf, 0, bytemuck::bytes_of(&uniforms));
        // Marker instances of every pane, with each pane's range.
        let (instances, ranges) = marker_instances(scene);
        let instance_buf = (!instances.is_empty()).then(|| {
            self.ctx.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("talkface marker instances"),
                contents: bytemuck::cast_slice(&instances),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        let mut encoder = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("talkface frame") });
        {
            // The clear colour is linear light; a target the shaders encode
            // for gets it encoded here, as the shaders do (frame.wgsl).
            let encode = self.pipelines.color == ColorPath::ShaderEncoded;
            let bg = scene.background.map(|c| if encode { srgb_encode(c as f64) } else { c as f64 });
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("talkface face pass"),
                color_attachments: &[Some(target.color_attachment(wgpu::Color { r: bg[0], g: bg[1], b: bg[2], a: 1.0 }))],
                depth_stencil_attachment: Some(target.depth_attachment()),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame_group, &[]);
            for (i, pane) in scene.panes.iter().enumerate() {
                pass.set_viewport(i as f32 * pane_w, 0.0, pane_w, target.height as f32, 0.0, 1.0);
                if let (Some(m), true) = (mesh, pane.pose != MeshPose::Hidden) {
                    self.draw_mesh(&mut pass, m, i, scene);
                }
                if let Some(buf) = &instance_buf {
                    let r = ranges[i].clone();
                    if !r.is_empty() {
                        pass.set_pipeline(&self.pipelines.markers);
                        pass.set_vertex_buffer(0, buf.slice(..));
                        pass.draw(0..6, r);
                    }
                }
            }
        }
        self.ctx.queue.submit([encoder.finish()]);
        Ok(())
    }

    /// The frame's camera, lights and cut-away for panes of `aspect` (width / height).
    fn frame_uniforms(&self, scene: &Scene, aspect: f32) -> FrameUniforms {
        let eye = scene.camera.eye();
        FrameUniforms {
            view_proj: scene.camera.view_proj(aspect).to_cols_array_2d(),
            camera_pos: [eye.x, eye.y, eye.z, 1.0],
            key_dir: [-0.5, 0.6, 0.8, 0.0],
            key_color: [0.85, 0.82, 0.78, 0.0],
            fill_dir: [0.7, 0.1, 0.5, 0.0],
            fill_color: [0.30, 0.33, 0.38, 0.0],
            ambient: [0.16, 0.16, 0.18, 0.0],
            params: [2e-5, 0.001, if self.pipelines.color == ColorPath::ShaderEncoded { 1.0 } else { 0.0 }, 0.0],
            cut: CutAway::uniform(scene.cutaway, eye),
        }
    }

    /// Pane `i`'s pose of every primitive: faces and/or wireframe as the scene shows them.
    fn draw_mesh(&self, pass: &mut wgpu::RenderPass<'_>, m: &GpuMesh, i: usize, scene: &Scene) {
        for prim in &m.primitives {
            if prim.index_count == 0 {
                continue;
            }
            let slot = &prim.slots[i];
            pass.set_bind_group(1, &slot.bind_group, &[]);
            pass.set_vertex_buffer(0, slot.positions.slice(..));
            pass.set_vertex_buffer(1, slot.normals.slice(..));
            pass.set_vertex_buffer(2, prim.colors.slice(..));
            if scene.show_mesh {
                pass.set_pipeline(match (scene.cutaway.is_some(), self.cull_back_faces) {
                    (true, _) => &self.pipelines.face_cut,
                    (false, true) => &self.pipelines.face_culled,
                    (false, false) => &self.pipelines.face,
                });
                pass.set_index_buffer(prim.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..prim.index_count, 0, 0..1);
            }
            if scene.show_wireframe && prim.edge_count > 0 {
                pass.set_pipeline(if scene.cutaway.is_some() { &self.pipelines.lines_cut } else { &self.pipelines.lines });
                pass.set_index_buffer(prim.edges.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..prim.edge_count, 0, 0..1);
            }
        }
    }

    /// [`Renderer::render`] then read the pixels back.
    pub fn render_image(&self, mesh: Option<&GpuMesh>, scene: &Scene, target: &OffscreenTarget) -> Result<Image, RenderError> {
        self.render(mesh, scene, target)?;
        target.read_rgba(&self.ctx)
    }
}

/// The marker instances of every pane (finite positions only; none when
/// the scene hides markers) and each pane's range of them.
fn marker_instances(scene: &Scene) -> (Vec<MarkerInstance>, Vec<std::ops::Range<u32>>) {
    let mut instances = Vec::new();
    let mut ranges = Vec::new();
    for pane in &scene.panes {
        let start = instances.len() as u32;
        if scene.show_markers {
            for cloud in &pane.markers {
                for p in cloud.positions_m.iter().filter(|p| p.iter().all(|v| v.is_finite())) {
                    instances.push(MarkerInstance {
                        center: *p,
                        radius: cloud.style.radius_m,
                        color: cloud.style.color,
                        style: [if cloud.style.ring { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0],
                    });
                }
            }
        }
        ranges.push(start..instances.len() as u32);
    }
    (instances, ranges)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(positions_m: Vec<[f32; 3]>, ring: bool) -> MarkerCloud {
        MarkerCloud { positions_m, style: MarkerStyle { color: [1.0, 0.0, 0.0, 1.0], radius_m: 0.002, ring } }
    }

    fn scene(show_markers: bool) -> Scene {
        let camera = Camera { target_m: [0.0; 3], distance_m: 0.5, yaw: 0.0, pitch: 0.0, fov_y: 0.5 };
        let panes = vec![
            Pane { pose: MeshPose::Hidden, markers: vec![cloud(vec![[0.0; 3], [f32::NAN, 0.0, 0.0]], false)] },
            Pane { pose: MeshPose::Hidden, markers: vec![cloud(vec![[1.0, 0.0, 0.0]], true), cloud(vec![[2.0, 0.0, 0.0]], false)] },
        ];
        Scene { panes, camera, show_mesh: true, show_wireframe: false, show_markers, background: [0.0; 3], cutaway: None }
    }

    /// Each pane's range covers its own finite markers, in order; hidden markers give empty ranges.
    #[test]
    fn marker_instances_per_pane() {
        let (inst, ranges) = marker_instances(&scene(true));
        assert_eq!(ranges, vec![0..1, 1..3]);
        assert_eq!(inst.iter().map(|i| i.center[0]).collect::<Vec<_>>(), vec![0.0, 1.0, 2.0]);
        assert_eq!(inst.iter().map(|i| i.style[0]).collect::<Vec<_>>(), vec![0.0, 1.0, 0.0]);
        let (inst, ranges) = marker_instances(&scene(false));
        assert!(inst.is_empty());
        assert_eq!(ranges, vec![0..0, 0..0]);
    }
}
