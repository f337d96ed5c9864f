//! The face view for a blendshape corpus (`units = "weight"`, or a model
//! trained on one): each pane's face is posed by the morph weights of its
//! channel values ([`crate::animate::blendshapes`]) instead of the marker rig,
//! and the channels the mesh cannot show are named in one label.

use std::collections::BTreeMap;

use super::face_view::{available_sources, source_data};
use crate::session::UtteranceView;
use super::state::{FaceLayout, State};
use crate::animate::blendshapes::BlendPoser;
use crate::corpus::blendshapes::{is_weight_units, Override};
use crate::mesh::CpuMesh;
use crate::model::FaceModel;
use crate::render::{Camera, GpuMesh, MeshPose, Pane, Renderer, Scene};

/// True when `view`'s trajectories are blendshape weights: its corpus's
/// units say so, or (audio alone) the model's do.
pub fn is_weight_view(view: &UtteranceView, model: Option<&FaceModel>) -> bool {
    match &view.marker_units {
        Some(u) => is_weight_units(u),
        None => model.is_some_and(|m| m.meta.columns == view.columns && is_weight_units(&m.meta.units)),
    }
}

/// A mesh posed by weights, uploaded for the view's renderer.
pub struct BlendFace {
    key: (u64, Vec<String>, BTreeMap<String, Override>),
    pub poser: BlendPoser,
    pub gpu: GpuMesh,
    camera: Camera,
}

impl BlendFace {
    /// Makes (or keeps) the weight-posed face for `view`'s channels on `mesh`.
    pub fn ensure(slot: &mut Option<BlendFace>, renderer: Result<&Renderer, String>, mesh: &CpuMesh, generation: u64, view: &UtteranceView, panes: usize) -> Result<(), String> {
        let key = (generation, view.columns.clone(), view.blendshapes.clone());
        if slot.as_ref().is_some_and(|b| b.key == key && b.gpu.panes >= panes) {
            return Ok(());
        }
        let renderer = renderer?;
        let poser = BlendPoser::new(mesh.clone(), &view.columns, &view.blendshapes).map_err(|e| e.to_string())?;
        let gpu = renderer.upload(&poser.mesh, panes.max(3), None).map_err(|e| e.to_string())?;
        let camera = Camera::framing_face(&poser.mesh, &poser.moving_vertices_m(0.002));
        *slot = Some(BlendFace { key, poser, gpu, camera });
        Ok(())
    }

    /// The scene of frame `frame`: one face per source (or the first one, overlaid).
    pub fn scene(&mut self, view: &UtteranceView, state: &State, frame: usize) -> Result<Scene, String> {
        let mut panes = Vec::new();
        let (mut positions, mut normals) = (Vec::new(), Vec::new());
        for name in available_sources(view, &state.panes) {
            let data = source_data(view, &name).ok_or("missing source")?;
            if data.nrows() == 0 {
                continue;
            }
            let row: Vec<f64> = data.row(frame.min(data.nrows() - 1)).iter().copied().collect();
            self.poser.pose_into(&row, &mut positions, &mut normals).map_err(|e| e.to_string())?;
            panes.push(Pane { pose: MeshPose::Cpu { positions: positions.clone(), normals: normals.clone() }, markers: vec![] });
        }
        if state.layout == FaceLayout::Overlay || panes.is_empty() {
            panes.truncate(1);
            if panes.is_empty() {
                panes.push(Pane { pose: MeshPose::Neutral, markers: vec![] });
            }
        }
        let camera = super::face_view::state_camera(self.camera, state);
        Ok(Scene {
            panes,
            camera,
            show_mesh: state.show_mesh,
            show_wireframe: state.show_wireframe,
            show_markers: false,
            background: [0.92, 0.92, 0.92],
            cutaway: state.cutaway.then(|| crate::render::CutAway::midsagittal(&self.poser.mesh)),
        })
    }

    /// The label naming the channels this mesh does not show (hover: why).
    pub fn summary(&self) -> Option<(String, String)> {
        let un = &self.poser.map.unmapped;
        if un.is_empty() {
            return None;
        }
        let names: Vec<&str> = un.iter().map(|u| u.channel.as_str()).collect();
        let line = format!("{} of {} channels not shown on this face: {}", un.len(), self.poser.map.channels, names.join(", "));
        Some((line, self.poser.map.notes().join("\n")))
    }

    /// Puts the label at the top of `rect` (a label, so that screen readers and tests see it).
    pub fn label(&self, ui: &mut egui::Ui, rect: egui::Rect) {
        if let Some((line, why)) = self.summary() {
            let at = egui::Rect::from_min_size(rect.left_top() + egui::vec2(6.0, 6.0), egui::vec2(rect.width() - 12.0, 14.0));
            let text = egui::RichText::new(line).size(12.0).color(egui::Color32::DARK_RED);
            ui.put(at, egui::Label::new(text).halign(egui::Align::LEFT).truncate()).on_hover_text(why);
        }
    }
}
