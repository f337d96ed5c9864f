//! The face view: the renderer draws into its own colour + depth texture on
//! eframe's wgpu device, and the texture is shown as an egui image (which
//! also works under egui_kittest, whose pass has no depth attachment).
//! Drag to orbit, scroll to zoom, double-click to reset.

use nalgebra::DMatrix;

use super::session::UtteranceView;
use super::state::{FaceLayout, State};
use crate::animate::{Animator, DeformMode, Pose};
use crate::mesh::landmarks::Landmarks;
use crate::mesh::rig::{MarkerLayout, RigState};
use crate::mesh::CpuMesh;
use crate::model::FaceModel;
use crate::render::{Camera, CutAway, GpuContext, GpuMesh, Image, MarkerCloud, MeshPose, OffscreenTarget, Palette, Pane, Renderer, Scene};

/// A rigged mesh for one marker layout.
struct Rigged {
    /// Mesh generation, columns, and how the markers are placed.
    key: (u64, Vec<String>, Option<String>, crate::mesh::rig::RigOptions),
    animator: Animator,
    gpu: GpuMesh,
    states: Vec<RigState>,
    camera: Camera,
}

pub struct FaceView {
    render_state: Option<egui_wgpu::RenderState>,
    /// eframe's device with its capabilities (None: no wgpu render state).
    gpu: Option<GpuContext>,
    renderer: Option<Renderer>,
    /// Why there is no renderer (shown in the pane instead of the face).
    renderer_error: Option<String>,
    export_renderer: Option<Renderer>,
    mesh: CpuMesh,
    landmarks: Option<Landmarks>,
    mesh_generation: u64,
    pub mesh_name: String,
    rigged: Option<Rigged>,
    target: Option<OffscreenTarget>,
    texture: Option<egui::TextureId>,
    pose: Pose,
    /// What went wrong last (shown in the view instead of the face).
    pub error: Option<String>,
    /// Render time of the last frame (ms), for the status line.
    pub last_render_ms: f64,
    /// Texture pixels per screen pixel (1: full resolution).
    pub render_scale: f32,
    /// What the texture shows now (to skip redrawing an unchanged frame).
    drawn: Option<String>,
}

/// The cut-away toggle of the face view (View menu; persisted in [`State::cutaway`]).
pub fn cutaway_toggle(ui: &mut egui::Ui, state: &mut State) {
    ui.checkbox(&mut state.cutaway, "cut-away")
        .on_hover_text("Cut the face open at the midsagittal plane: the tongue, the teeth and the intraoral sensors (teal) show");
}

/// The intraoral sensors of `pose` in the cut-away view (none otherwise, where the skin hides them).
fn intraoral_cloud(pose: &Pose, style: crate::render::MarkerStyle, cutaway: bool) -> Option<MarkerCloud> {
    (cutaway && !pose.intraoral_m.is_empty()).then(|| MarkerCloud { positions_m: pose.intraoral_m.clone(), style: Palette::intraoral(style) })
}

/// eframe's device as a [`GpuContext`]: its capabilities read, and wgpu
/// errors outside an error scope recorded and logged instead of panicking.
pub fn context_of(rs: &egui_wgpu::RenderState) -> GpuContext {
    GpuContext::from_parts(rs.instance.clone(), rs.adapter.clone(), rs.device.clone(), rs.queue.clone())
}

/// The sources that have trajectories in `view`, in the order `wanted`.
pub fn available_sources(view: &UtteranceView, wanted: &[String]) -> Vec<String> {
    wanted
        .iter()
        .filter(|name| match name.as_str() {
            "measured" => view.measured.is_some(),
            other => view.estimates.iter().any(|e| e.estimator.name() == other),
        })
        .cloned()
        .collect()
}

fn source_data<'a>(view: &'a UtteranceView, name: &str) -> Option<&'a DMatrix<f64>> {
    match name {
        "measured" => view.measured.as_ref(),
        other => view.estimates.iter().find(|e| e.estimator.name() == other).map(|e| &e.data),
    }
}

impl FaceView {
    /// A face view on eframe's wgpu device (None: no GPU, the view says so).
    pub fn new(render_state: Option<egui_wgpu::RenderState>, mesh: CpuMesh, landmarks: Option<Landmarks>, mesh_name: &str) -> Self {
        let gpu = render_state.as_ref().map(context_of);
        let (renderer, renderer_error) = match &gpu {
            None => (None, Some("no GPU: the viewer runs without wgpu, so the face cannot be drawn".to_string())),
            Some(ctx) => {
                // Interactive frames on a software rasteriser go without MSAA.
                let samples = if ctx.caps.software { 1 } else { 4 };
                match Renderer::new(ctx.clone(), samples) {
                    Ok(r) => (Some(r), None),
                    Err(e) => {
                        log::error!("face view: {e}");
                        (None, Some(e.to_string()))
                    }
                }
            }
        };
        Self {
            render_state,
            gpu,
            renderer,
            renderer_error,
            export_renderer: None,
            mesh,
            landmarks,
            mesh_generation: 1,
            mesh_name: mesh_name.to_string(),
            rigged: None,
            target: None,
            texture: None,
            pose: Pose::default(),
            error: None,
            last_render_ms: 0.0,
            render_scale: 1.0,
            drawn: None,
        }
    }

    /// Replaces the face mesh.
    pub fn set_mesh(&mut self, mesh: CpuMesh, landmarks: Option<Landmarks>, name: &str) {
        self.mesh = mesh;
        self.landmarks = landmarks;
        self.mesh_generation += 1;
        self.mesh_name = name.to_string();
        self.rigged = None;
        self.drawn = None;
    }

    /// Rigs the mesh to the utterance's columns (neutral: the model's mean
    /// face, else the measured mean), when not already rigged to them.
    fn ensure_rig(&mut self, view: &UtteranceView, model: Option<&FaceModel>, panes: usize) -> Result<(), String> {
        let key = (self.mesh_generation, view.columns.clone(), view.marker_units.clone(), view.rig_options.clone());
        if self.rigged.as_ref().is_some_and(|r| r.key == key && r.gpu.panes >= panes) {
            return Ok(());
        }
        let renderer = self.renderer.as_ref().ok_or_else(|| self.renderer_error.clone().unwrap_or_else(|| "no GPU".into()))?;
        let mut left_out: Vec<String> = Vec::new();
        let (layout, neutral) = match model.filter(|m| m.columns == view.columns) {
            Some(m) => {
                let layout = MarkerLayout::from_model(m).map_err(|e| e.to_string())?;
                let neutral = layout.model_mean(m).map_err(|e| e.to_string())?;
                (layout, neutral)
            }
            None => {
                let full = MarkerLayout::from_columns(&view.columns, view.marker_units.as_deref()).map_err(|e| e.to_string())?;
                let measured = view.measured.as_ref().ok_or("no model and no measured tracks: nothing to rig")?;
                let rows: Vec<f64> = (0..measured.nrows()).flat_map(|r| measured.row(r).iter().copied().collect::<Vec<_>>()).collect();
                // A sensor with no value in this take is left out of its face (noted below).
                let (layout, absent) = full.without_absent(&rows).map_err(|e| e.to_string())?;
                left_out = absent;
                let neutral = layout.mean_frame(&rows).map_err(|e| e.to_string())?;
                (layout, neutral)
            }
        };
        // A corpus's orientation and [markers] place the markers, as in `render`.
        let mut animator = Animator::with_options(self.mesh.clone(), &layout, &neutral, self.landmarks.as_ref(), DeformMode::Markers, &view.rig_options)
            .map_err(|e| e.to_string())?;
        for a in &left_out {
            animator.rig.notes.push(format!("marker `{a}`: no value in this take: left out of the face"));
        }
        let gpu = renderer.upload(&animator.mesh, panes.max(3), None).map_err(|e| e.to_string())?;
        let camera = Camera::framing_face(&animator.mesh, &animator.rig.sites_m());
        let states = (0..8).map(|_| animator.state()).collect();
        self.rigged = Some(Rigged { key, animator, gpu, states, camera });
        Ok(())
    }

    /// The scene of frame `frame` of `view` as the settings ask.
    fn scene(&mut self, view: &UtteranceView, state: &State, frame: usize) -> Result<Scene, String> {
        let sources = available_sources(view, &state.panes);
        let rigged = self.rigged.as_mut().ok_or("not rigged")?;
        let mut panes = Vec::new();
        let mut clouds = Vec::new();
        let mut overlay_pose = None;
        for (i, name) in sources.iter().enumerate() {
            let data = source_data(view, name).ok_or("missing source")?;
            if data.nrows() == 0 {
                continue;
            }
            let k = frame.min(data.nrows() - 1);
            let row: Vec<f64> = data.row(k).iter().copied().collect();
            let st = &mut rigged.states[i.min(7)];
            rigged.animator.pose_into(&row, st, &mut self.pose).map_err(|e| e.to_string())?;
            let cloud = MarkerCloud { positions_m: self.pose.markers_m.clone(), style: Palette::for_source(name, i) };
            let inner = intraoral_cloud(&self.pose, cloud.style, state.cutaway);
            let pose = MeshPose::Cpu { positions: self.pose.positions.clone(), normals: self.pose.normals.clone() };
            match state.layout {
                FaceLayout::SideBySide => panes.push(Pane { pose, markers: [Some(cloud), inner].into_iter().flatten().collect() }),
                FaceLayout::Overlay => {
                    overlay_pose.get_or_insert(pose);
                    clouds.push(cloud);
                    clouds.extend(inner);
                }
            }
        }
        if state.layout == FaceLayout::Overlay || panes.is_empty() {
            panes = vec![Pane { pose: overlay_pose.unwrap_or(MeshPose::Neutral), markers: clouds }];
        }
        let mut camera = rigged.camera;
        camera.yaw = state.camera_yaw;
        camera.pitch = state.camera_pitch;
        camera.distance_m = rigged.camera.distance_m / state.camera_zoom.max(0.05);
        Ok(Scene {
            panes,
            camera,
            show_mesh: state.show_mesh,
            show_wireframe: state.show_wireframe,
            show_markers: state.show_markers,
            background: [0.92, 0.92, 0.92],
            cutaway: state.cutaway.then(|| CutAway::midsagittal(&rigged.animator.mesh)),
        })
    }

    /// Draws the view; returns true when the user changed the camera.
    pub fn ui(&mut self, ui: &mut egui::Ui, state: &mut State, view: Option<&UtteranceView>, model: Option<&FaceModel>, frame: usize) -> bool {
        let size = ui.available_size();
        let scale = ui.pixels_per_point() * self.render_scale;
        let (w, h) = ((size.x * scale).round() as u32, (size.y * scale).round() as u32);
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        let mut changed = false;
        if response.dragged() {
            let d = response.drag_delta();
            state.camera_yaw -= d.x * 0.01;
            state.camera_pitch = (state.camera_pitch + d.y * 0.01).clamp(-1.2, 1.2);
            changed = true;
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                state.camera_zoom = (state.camera_zoom * (1.0 + scroll * 0.002)).clamp(0.3, 5.0);
                changed = true;
            }
        }
        if response.double_clicked() {
            state.camera_yaw = 0.0;
            state.camera_pitch = 0.0;
            state.camera_zoom = 1.0;
            changed = true;
        }
        let Some(view) = view else {
            ui.put(rect, egui::Label::new("Open a corpus, a model and audio, or drop files here"));
            return changed;
        };
        if w < 8 || h < 8 {
            return changed;
        }
        let panes = available_sources(view, &state.panes).len().max(1);
        let result = self.ensure_rig(view, model, panes).and_then(|_| self.draw(view, state, frame, w, h));
        match result {
            Ok(texture) => {
                self.error = None;
                egui::Image::new((texture, size)).paint_at(ui, rect);
                // Sensors left out of this take's face say so.
                let left_out: Vec<&String> =
                    self.rigged.iter().flat_map(|r| r.animator.rig.notes.iter()).filter(|n| n.contains("left out")).collect();
                // Labels, not painted text: screen readers (and tests) see them.
                for (i, n) in left_out.iter().enumerate() {
                    let at = egui::Rect::from_min_size(rect.left_top() + egui::vec2(6.0, 6.0 + 14.0 * i as f32), egui::vec2(rect.width() - 12.0, 14.0));
                    let text = egui::RichText::new(n.as_str()).size(12.0).color(egui::Color32::DARK_RED);
                    ui.put(at, egui::Label::new(text).halign(egui::Align::LEFT).truncate());
                }
            }
            Err(e) => {
                self.error = Some(e.clone());
                ui.put(rect, egui::Label::new(egui::RichText::new(format!("face view: {e}")).color(egui::Color32::DARK_RED)));
            }
        }
        changed
    }

    fn draw(&mut self, view: &UtteranceView, state: &State, frame: usize, w: u32, h: u32) -> Result<egui::TextureId, String> {
        // An unchanged frame (paused, same settings and size) is not drawn again.
        let what = format!(
            "{}|{}|{frame}|{w}x{h}|{:?}|{}{}{}{}|{:?}|{}|{}|{}|{}",
            self.mesh_generation,
            view.id,
            state.layout,
            state.show_mesh,
            state.show_markers,
            state.show_wireframe,
            state.cutaway,
            state.panes,
            state.camera_yaw,
            state.camera_pitch,
            state.camera_zoom,
            view.estimates.len()
        );
        if let (Some(id), true) = (self.texture, self.drawn.as_deref() == Some(what.as_str())) {
            return Ok(id);
        }
        let t0 = std::time::Instant::now();
        let scene = self.scene(view, state, frame)?;
        let renderer = self.renderer.as_ref().ok_or_else(|| self.renderer_error.clone().unwrap_or_else(|| "no GPU".into()))?;
        let rs = self.render_state.as_ref().ok_or("no GPU")?;
        let resize = self.target.as_ref().is_none_or(|t| t.width != w || t.height != h);
        if resize {
            self.target = Some(renderer.target(w, h).map_err(|e| e.to_string())?);
        }
        let target = self.target.as_ref().expect("just made");
        let rigged = self.rigged.as_ref().ok_or("not rigged")?;
        renderer.render(Some(&rigged.gpu), &scene, target).map_err(|e| e.to_string())?;
        let mut egui_renderer = rs.renderer.write();
        let id = match self.texture {
            Some(id) => {
                if resize {
                    egui_renderer.update_egui_texture_from_wgpu_texture(&rs.device, &target.display_view, wgpu::FilterMode::Linear, id);
                }
                id
            }
            None => {
                let id = egui_renderer.register_native_texture(&rs.device, &target.display_view, wgpu::FilterMode::Linear);
                self.texture = Some(id);
                id
            }
        };
        self.last_render_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.drawn = Some(what);
        Ok(id)
    }

    /// The current frame as a PNG-ready image at `width` × `height` (4× MSAA).
    pub fn export(&mut self, view: &UtteranceView, model: Option<&FaceModel>, state: &State, frame: usize, width: u32, height: u32) -> Result<Image, String> {
        let panes = available_sources(view, &state.panes).len().max(1);
        self.ensure_rig(view, model, panes)?;
        let scene = self.scene(view, state, frame)?;
        if self.export_renderer.is_none() {
            let gpu = self.gpu.as_ref().ok_or("no GPU")?;
            self.export_renderer = Some(Renderer::new(gpu.clone(), 4).map_err(|e| e.to_string())?);
        }
        let r = self.export_renderer.as_ref().expect("just made");
        let rigged = self.rigged.as_ref().ok_or("not rigged")?;
        // The rigged mesh was uploaded for the interactive renderer; upload
        // once more for this one (same device, other pipelines).
        let gpu = r.upload(&rigged.animator.mesh, scene.panes.len(), None).map_err(|e| e.to_string())?;
        let target = r.target(width, height).map_err(|e| e.to_string())?;
        r.render_image(Some(&gpu), &scene, &target).map_err(|e| e.to_string())
    }
}
