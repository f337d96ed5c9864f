//! The face view: the renderer draws into its own colour + depth texture on
//! eframe's wgpu device, and the texture is shown as an egui image (which
//! also works under egui_kittest, whose pass has no depth attachment).
//! Drag to orbit, scroll to zoom, double-click to reset. Marker labels
//! (a toggle) name each drawn marker; "edit placement" shows the neutral
//! face, and a marker dragged onto the skin is tied to the skin vertex
//! under the pointer (see [`PlacementEdit`]), saved as the corpus's rig file.

use nalgebra::DMatrix;

use crate::session::UtteranceView;
use super::state::{FaceLayout, State};
use crate::animate::{Animator, DeformMode, Pose};
use crate::mesh::io::landmarks::Landmarks;
use crate::animate::rig::{MarkerLayout, RigOptions, RigState};
use crate::animate::rig::file::{self as rig_file, RigFile};
use crate::mesh::CpuMesh;
use crate::model::FaceModel;
use crate::image::Image;
use crate::render::{Camera, CutAway, GpuContext, GpuMesh, MarkerCloud, MeshPose, OffscreenTarget, Palette, Pane, Renderer, Scene};

/// A rigged mesh for one marker layout.
struct Rigged {
    /// Mesh generation, columns, how the markers are placed, placement edits.
    key: (u64, Vec<String>, Option<String>, RigOptions, u64),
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
    /// The face posed by weights, for a blendshape corpus (then `rigged` is None).
    blend: Option<super::face_blend::BlendFace>,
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
    /// Dragging markers to place them.
    pub edit: PlacementEdit,
    /// The markers of the scene last drawn (labels and picking).
    drawn_markers: Option<DrawnMarkers>,
    /// Where the view was last laid out (points).
    last_rect: Option<egui::Rect>,
}

/// The placement editor: while `active`, the view shows the neutral face
/// with the rig's sites; a marker dragged (picked within [`PICK_RADIUS`]
/// points of where it is drawn) and dropped on the skin goes to the skin
/// vertex nearest the point the ray through the pointer hits first, and the
/// rig is rebuilt with it. "Save placement" writes `<corpus>/rig/<mesh
/// stem>.toml`; "Revert" goes back to the file on disk (or the automatic
/// placement).
#[derive(Debug, Default)]
pub struct PlacementEdit {
    pub active: bool,
    /// Edits not saved yet (None: the rig file on disk, or none).
    pub pending: Option<RigFile>,
    /// Bumped by every change, so that the rig is rebuilt.
    generation: u64,
    drag: Option<(String, egui::Pos2)>,
    /// What the editor did last (saved where, refused why), shown in its bar.
    pub notice: Option<String>,
}

/// How near (points) the press must be to a drawn marker to pick it.
pub const PICK_RADIUS: f32 = 12.0;

/// The rig markers as the last scene drew them.
struct DrawnMarkers {
    camera: Camera,
    names: Vec<String>,
    /// Per pane, the positions of its first marker cloud (one per name).
    panes: Vec<Vec<[f32; 3]>>,
}

/// The framing camera turned and zoomed as the viewer's settings say.
pub(super) fn state_camera(framing: Camera, state: &State) -> Camera {
    Camera { yaw: state.camera_yaw, pitch: state.camera_pitch, distance_m: framing.distance_m / state.camera_zoom.max(0.05), ..framing }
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

pub(super) fn source_data<'a>(view: &'a UtteranceView, name: &str) -> Option<&'a DMatrix<f64>> {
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
            blend: None,
            target: None,
            texture: None,
            pose: Pose::default(),
            error: None,
            last_render_ms: 0.0,
            render_scale: 1.0,
            drawn: None,
            edit: PlacementEdit::default(),
            drawn_markers: None,
            last_rect: None,
        }
    }

    /// Replaces the face mesh.
    pub fn set_mesh(&mut self, mesh: CpuMesh, landmarks: Option<Landmarks>, name: &str) {
        self.mesh = mesh;
        self.landmarks = landmarks;
        self.mesh_generation += 1;
        self.mesh_name = name.to_string();
        self.rigged = None;
        self.blend = None;
        self.drawn = None;
        self.edit.pending = None;
        self.edit.generation += 1;
    }

    /// Rigs the mesh to the utterance's columns (neutral: the model's mean
    /// face, else the measured mean), when not already rigged to them.
    fn ensure_rig(&mut self, view: &UtteranceView, model: Option<&FaceModel>, panes: usize) -> Result<(), String> {
        if super::face_blend::is_weight_view(view, model) {
            self.rigged = None;
            let renderer = self.renderer.as_ref().ok_or_else(|| self.renderer_error.clone().unwrap_or_else(|| "no GPU".into()));
            return super::face_blend::BlendFace::ensure(&mut self.blend, renderer, &self.mesh, self.mesh_generation, view, panes);
        }
        self.blend = None;
        let key = (self.mesh_generation, view.columns.clone(), view.marker_units.clone(), view.rig_options.clone(), self.edit.generation);
        if self.rigged.as_ref().is_some_and(|r| r.key == key && r.gpu.panes >= panes) {
            return Ok(());
        }
        let renderer = self.renderer.as_ref().ok_or_else(|| self.renderer_error.clone().unwrap_or_else(|| "no GPU".into()))?;
        let mut left_out: Vec<String> = Vec::new();
        let (layout, neutral) = match model.filter(|m| m.meta.columns == view.columns) {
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
        // A corpus's orientation, [markers] and rig file place the markers, as in `render`.
        let opts = self.rig_options(view)?;
        let mut animator = Animator::with_options(self.mesh.clone(), &layout, &neutral, self.landmarks.as_ref(), DeformMode::Markers, &opts)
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
        if let Some(b) = self.blend.as_mut() {
            return b.scene(view, state, frame);
        }
        if self.edit.active {
            return self.edit_scene(view, state);
        }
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
        let camera = state_camera(rigged.camera, state);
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
        self.last_rect = Some(rect);
        let mut changed = false;
        let placing = self.placement_drag(ui, &response, rect, view);
        if response.dragged() && !placing {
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
                self.paint_labels(ui, rect, state);
                self.placement_bar(ui, rect, view);
                // Sensors left out of this take's face say so.
                let left_out: Vec<&String> =
                    self.rigged.iter().flat_map(|r| r.animator.rig.notes.iter()).filter(|n| n.contains("left out")).collect();
                // Labels, not painted text: screen readers (and tests) see them.
                for (i, n) in left_out.iter().enumerate() {
                    let at = egui::Rect::from_min_size(rect.left_top() + egui::vec2(6.0, 6.0 + 14.0 * i as f32), egui::vec2(rect.width() - 12.0, 14.0));
                    let text = egui::RichText::new(n.as_str()).size(12.0).color(egui::Color32::DARK_RED);
                    ui.put(at, egui::Label::new(text).halign(egui::Align::LEFT).truncate());
                }
                if let Some(b) = &self.blend {
                    b.label(ui, rect);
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
            "{}|{}|{}|{}|{frame}|{w}x{h}|{:?}|{}{}{}{}|{:?}|{}|{}|{}|{}",
            self.edit.active,
            self.edit.generation,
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
        self.remember_markers(&scene);
        let renderer = self.renderer.as_ref().ok_or_else(|| self.renderer_error.clone().unwrap_or_else(|| "no GPU".into()))?;
        let rs = self.render_state.as_ref().ok_or("no GPU")?;
        let resize = self.target.as_ref().is_none_or(|t| t.width != w || t.height != h);
        if resize {
            self.target = Some(renderer.target(w, h).map_err(|e| e.to_string())?);
        }
        let target = self.target.as_ref().expect("just made");
        let gpu = match &self.blend {
            Some(b) => &b.gpu,
            None => &self.rigged.as_ref().ok_or("not rigged")?.gpu,
        };
        renderer.render(Some(gpu), &scene, target).map_err(|e| e.to_string())?;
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
        let mesh = match &self.blend {
            Some(b) => &b.poser.mesh,
            None => &self.rigged.as_ref().ok_or("not rigged")?.animator.mesh,
        };
        // The rigged mesh was uploaded for the interactive renderer; upload
        // once more for this one (same device, other pipelines).
        let gpu = r.upload(mesh, scene.panes.len(), None).map_err(|e| e.to_string())?;
        let target = r.target(width, height).map_err(|e| e.to_string())?;
        r.render_image(Some(&gpu), &scene, &target).map_err(|e| e.to_string())
    }
}

/// Marker labels and the placement editor (kept apart from the drawing above).
impl FaceView {
    /// The View menu's entries of the face view.
    pub fn menu_items(&mut self, ui: &mut egui::Ui, state: &mut State) {
        ui.checkbox(&mut state.show_marker_labels, "marker labels");
        if ui.checkbox(&mut self.edit.active, "edit placement").changed() {
            self.edit.drag = None;
        }
    }

    /// The rig options of `view` on this mesh: its corpus's rig file, then
    /// the unsaved edits.
    fn rig_options(&self, view: &UtteranceView) -> Result<RigOptions, String> {
        let mut opts = view.rig_options.clone().with_rig_file(&self.mesh, &self.mesh_name, true).map_err(|e| e.to_string())?;
        if let Some(p) = &self.edit.pending {
            opts.rig_file = Some(p.clone());
        }
        Ok(opts)
    }

    /// The face shown, as an export poses it: this mesh, its sites, and the
    /// placement the view uses for `view` (rig file and edits included).
    /// The viewer's GPU device (eframe's), when it has one.
    pub fn gpu(&self) -> Option<&GpuContext> {
        self.gpu.as_ref()
    }

    pub fn export_face(&self, view: &UtteranceView) -> Result<crate::export::job::Face, String> {
        Ok(crate::export::job::Face {
            mesh: self.mesh.clone(),
            landmarks: self.landmarks.clone(),
            name: self.mesh_name.clone(),
            rig_options: self.rig_options(view)?,
            blendshapes: view.blendshapes.clone(),
        })
    }

    /// Where the rig file of `view`'s corpus on this mesh is (None: no corpus).
    pub fn rig_file_path(&self, view: &UtteranceView) -> Option<std::path::PathBuf> {
        view.rig_options.corpus_root.as_ref().map(|root| rig_file::rig_file_path(root, &self.mesh_name))
    }

    /// Editing: the neutral face in every pane, markers at their sites.
    fn edit_scene(&mut self, view: &UtteranceView, state: &State) -> Result<Scene, String> {
        let rigged = self.rigged.as_ref().ok_or("not rigged")?;
        let n = available_sources(view, &state.panes).len().max(1);
        let n = if state.layout == FaceLayout::Overlay { 1 } else { n };
        let cloud = MarkerCloud { positions_m: rigged.animator.rig.sites_m(), style: Palette::MEASURED };
        let camera = state_camera(rigged.camera, state);
        Ok(Scene {
            panes: (0..n).map(|_| Pane { pose: MeshPose::Neutral, markers: vec![cloud.clone()] }).collect(),
            camera,
            show_mesh: state.show_mesh,
            show_wireframe: state.show_wireframe,
            show_markers: true,
            background: [0.92, 0.92, 0.92],
            cutaway: None,
        })
    }

    fn remember_markers(&mut self, scene: &Scene) {
        let Some(rigged) = &self.rigged else { return };
        self.drawn_markers = Some(DrawnMarkers {
            camera: scene.camera,
            names: rigged.animator.rig.markers.iter().map(|m| m.name.clone()).collect(),
            panes: scene.panes.iter().map(|p| p.markers.first().map(|c| c.positions_m.clone()).unwrap_or_default()).collect(),
        });
    }

    /// Screen positions (points) of the drawn markers: (pane, marker index, position).
    fn marker_screen_positions(&self, rect: egui::Rect) -> Vec<(usize, usize, egui::Pos2)> {
        let Some(d) = &self.drawn_markers else { return Vec::new() };
        let pane_w = rect.width() / d.panes.len().max(1) as f32;
        let mut out = Vec::new();
        for (pi, pane) in d.panes.iter().enumerate() {
            for (k, p) in pane.iter().enumerate().take(d.names.len()) {
                if let Some([x, y]) = d.camera.project(*p, [pane_w, rect.height()]) {
                    let at = rect.min + egui::vec2(pi as f32 * pane_w + x, y);
                    if rect.contains(at) {
                        out.push((pi, k, at));
                    }
                }
            }
        }
        out
    }

    /// Where marker `name` was last drawn in pane `pane` (screen points).
    pub fn marker_screen_position(&self, name: &str, pane: usize) -> Option<egui::Pos2> {
        let k = self.drawn_markers.as_ref()?.names.iter().position(|n| n == name)?;
        self.marker_screen_positions(self.last_rect?).into_iter().find(|&(p, j, _)| p == pane && j == k).map(|(_, _, at)| at)
    }

    /// Where mesh point `p_m` is drawn in pane `pane` by the last scene (screen points).
    pub fn screen_position_of(&self, p_m: [f32; 3], pane: usize) -> Option<egui::Pos2> {
        let (d, rect) = (self.drawn_markers.as_ref()?, self.last_rect?);
        let pane_w = rect.width() / d.panes.len().max(1) as f32;
        let [x, y] = d.camera.project(p_m, [pane_w, rect.height()])?;
        Some(rect.min + egui::vec2(pane as f32 * pane_w + x, y))
    }

    /// Where the view was last laid out (screen points).
    pub fn view_rect(&self) -> Option<egui::Rect> {
        self.last_rect
    }

    /// The rig the view draws (None before the first frame).
    pub fn rig(&self) -> Option<&crate::animate::rig::Rig> {
        self.rigged.as_ref().map(|r| &r.animator.rig)
    }

    /// Each drawn marker's name beside the face, joined to it by a thin line:
    /// markers left of the pane's middle marker are named on the left, the
    /// others on the right, in order of height, pushed apart so that no two
    /// names overlap. Labels, not painted text, so that they can be read and tested.
    fn paint_labels(&self, ui: &mut egui::Ui, rect: egui::Rect, state: &State) {
        if !(state.show_marker_labels && (state.show_markers || self.edit.active)) {
            return;
        }
        let Some(d) = &self.drawn_markers else { return };
        let font = egui::FontId::proportional(11.0);
        let color = egui::Color32::from_rgb(20, 20, 90);
        let all = self.marker_screen_positions(rect);
        for pane in 0..d.panes.len() {
            let mut pts: Vec<(usize, egui::Pos2)> = all.iter().filter(|p| p.0 == pane).map(|p| (p.1, p.2)).collect();
            if pts.is_empty() {
                continue;
            }
            let mut xs: Vec<f32> = pts.iter().map(|p| p.1.x).collect();
            xs.sort_by(f32::total_cmp);
            let mid = xs[xs.len() / 2];
            pts.sort_by(|a, b| a.1.y.total_cmp(&b.1.y));
            // Markers on the middle line go to either side in turn.
            let mut turn = false;
            let sides: Vec<bool> = pts
                .iter()
                .map(|p| {
                    if (p.1.x - mid).abs() > 0.5 {
                        return p.1.x > mid;
                    }
                    turn = !turn;
                    turn
                })
                .collect();
            for right in [false, true] {
                let side: Vec<(usize, egui::Pos2)> = pts.iter().zip(&sides).filter(|(_, s)| **s == right).map(|(p, _)| *p).collect();
                let Some(edge) = side.iter().map(|p| p.1.x).reduce(if right { f32::max } else { f32::min }) else { continue };
                let x = if right { edge + 16.0 } else { edge - 16.0 };
                let galleys: Vec<_> = side.iter().map(|&(k, _)| ui.painter().layout_no_wrap(d.names[k].clone(), font.clone(), color)).collect();
                // Centres: at the marker's height, pushed down past the one above,
                // then the column moved up if it runs past the bottom of the view.
                let mut ys = Vec::with_capacity(side.len());
                let mut bottom = f32::NEG_INFINITY;
                for (&(_, at), g) in side.iter().zip(&galleys) {
                    let y = at.y.max(bottom + g.size().y * 0.5 + 1.0);
                    bottom = y + g.size().y * 0.5;
                    ys.push(y);
                }
                let top = ys.first().zip(galleys.first()).map(|(y, g)| y - g.size().y * 0.5).unwrap_or(rect.min.y);
                let lift = (bottom - (rect.max.y - 2.0)).max(0.0).min((top - rect.min.y).max(0.0));
                for ((&(k, at), g), y) in side.iter().zip(&galleys).zip(ys) {
                    let size = g.size();
                    let y = y - lift;
                    let min = if right { egui::pos2(x, y - size.y * 0.5) } else { egui::pos2(x - size.x, y - size.y * 0.5) };
                    let r = egui::Rect::from_min_size(min, size);
                    let end = if right { r.left_center() } else { r.right_center() };
                    ui.painter().line_segment([at, end], egui::Stroke::new(0.75, color.gamma_multiply(0.6)));
                    let text = egui::RichText::new(&d.names[k]).font(font.clone()).color(color);
                    ui.put(r, egui::Label::new(text).selectable(false).extend().sense(egui::Sense::hover()));
                }
            }
        }
    }

    /// Picks, follows and drops a marker while editing; true while a marker is held.
    fn placement_drag(&mut self, ui: &egui::Ui, response: &egui::Response, rect: egui::Rect, view: Option<&UtteranceView>) -> bool {
        if !self.edit.active {
            self.edit.drag = None;
            return false;
        }
        if response.drag_started() {
            let origin = ui.input(|i| i.pointer.press_origin());
            self.edit.drag = origin.and_then(|o| {
                let d = self.drawn_markers.as_ref()?;
                let (_, k, at) = self.marker_screen_positions(rect).into_iter().min_by(|a, b| a.2.distance(o).total_cmp(&b.2.distance(o)))?;
                (at.distance(o) <= PICK_RADIUS).then(|| (d.names[k].clone(), o))
            });
        }
        let Some((_, at)) = self.edit.drag.as_mut() else { return false };
        if let Some(p) = response.interact_pointer_pos().or_else(|| ui.input(|i| i.pointer.latest_pos())) {
            *at = p;
        }
        ui.painter().circle_stroke(*at, 6.0, egui::Stroke::new(2.0, egui::Color32::from_rgb(200, 60, 0)));
        if response.drag_stopped() {
            let (name, at) = self.edit.drag.take().expect("held");
            self.edit.notice = Some(match view {
                Some(v) => self.drop_marker(v, &name, at, rect),
                None => "nothing to place".into(),
            });
        }
        true
    }

    /// Ties marker `name` to the skin vertex under `at`; returns what happened.
    fn drop_marker(&mut self, view: &UtteranceView, name: &str, at: egui::Pos2, rect: egui::Rect) -> String {
        let (Some(d), Some(rigged)) = (&self.drawn_markers, &self.rigged) else { return "not rigged".into() };
        let pane_w = rect.width() / d.panes.len().max(1) as f32;
        let pane = (((at.x - rect.min.x) / pane_w).floor().max(0.0) as usize).min(d.panes.len().saturating_sub(1));
        let local = [at.x - rect.min.x - pane as f32 * pane_w, at.y - rect.min.y];
        let (origin, dir) = d.camera.ray(local, [pane_w, rect.height()]);
        let rig = &rigged.animator.rig;
        let prim = &rigged.animator.mesh.primitives[rig.skin_primitive];
        let Some(hit) = crate::geometry::pick::ray_mesh(&prim.positions_m, &prim.indices, origin, dir) else {
            return format!("`{name}` dropped off the skin: it stays where it was");
        };
        let v = hit.nearest_vertex;
        let p = prim.positions_m[v];
        if let Some(other) = rig.markers.iter().find(|m| m.name != name && m.site_m == p) {
            return format!("vertex {v} is `{}`'s: `{name}` stays where it was", other.name);
        }
        let path = self.rig_file_path(view).unwrap_or_default();
        let mut file = self.edit.pending.take().unwrap_or_else(|| RigFile::from_rig(rig, &rigged.animator.mesh, &self.mesh_name, &path));
        file.set_vertex(name, v, &rigged.animator.mesh);
        self.edit.pending = Some(file);
        self.edit.generation += 1;
        format!("`{name}` on vertex {v} (not saved)")
    }

    fn placement_bar_items(&self, ui: &mut egui::Ui, save: &mut bool, revert: &mut bool) {
        ui.label("Edit placement: drag a marker onto the skin");
        *save = ui.button("Save placement").clicked();
        *revert = ui.add_enabled(self.edit.pending.is_some(), egui::Button::new("Revert")).clicked();
        if let Some(n) = &self.edit.notice {
            ui.label(egui::RichText::new(n).color(egui::Color32::DARK_BLUE));
        }
    }

    /// Writes the placement shown (edits included) as the corpus's rig file.
    pub fn save_placement(&mut self, view: &UtteranceView) -> Result<std::path::PathBuf, String> {
        let path = self.rig_file_path(view).ok_or("no corpus: a placement is saved in its corpus's rig/ folder")?;
        let rigged = self.rigged.as_ref().ok_or("not rigged")?;
        let mut file = match self.edit.pending.take() {
            Some(f) => f,
            None => RigFile::from_rig(&rigged.animator.rig, &rigged.animator.mesh, &self.mesh_name, &path),
        };
        file.path = path.clone();
        file.save().map_err(|e| e.to_string())?;
        self.edit.generation += 1;
        Ok(path)
    }

    /// Drops the unsaved edits.
    pub fn revert_placement(&mut self) {
        self.edit.pending = None;
        self.edit.generation += 1;
    }

    /// The editor's bar over the top right of the view: hint, Save, Revert, notice.
    fn placement_bar(&mut self, ui: &mut egui::Ui, rect: egui::Rect, view: &UtteranceView) {
        if !self.edit.active {
            return;
        }
        // At the top of the view (over the forehead, where no marker is),
        // below the notes of sensors left out; wrapped onto more rows when narrow.
        let notes = self.rigged.iter().flat_map(|r| r.animator.rig.notes.iter()).filter(|n| n.contains("left out")).count();
        let top = rect.min.y + 4.0 + 14.0 * notes as f32;
        let bar = egui::Rect::from_min_max(egui::pos2(rect.min.x + 4.0, top), egui::pos2(rect.max.x - 4.0, rect.max.y));
        let mut save = false;
        let mut revert = false;
        ui.scope_builder(egui::UiBuilder::new().max_rect(bar).layout(egui::Layout::top_down(egui::Align::Min)), |ui| {
            egui::Frame::new().fill(egui::Color32::from_white_alpha(200)).inner_margin(3.0).corner_radius(3.0).show(ui, |ui| {
                ui.horizontal_wrapped(|ui| self.placement_bar_items(ui, &mut save, &mut revert));
            });
        });
        if save {
            self.edit.notice = Some(match self.save_placement(view) {
                Ok(p) => format!("saved placement to {}", p.display()),
                Err(e) => format!("not saved: {e}"),
            });
        }
        if revert {
            self.revert_placement();
            self.edit.notice = Some("reverted".into());
        }
    }
}
