//! The pane picker: which trajectories each side-by-side face shows —
//! measured, or any estimator the model holds (the paper's neural and
//! linear, and ridge, mlp, tcn when trained) — with panes added and removed.

use crate::session::UtteranceView;
use super::state::State;

/// Most faces side by side.
pub const MAX_PANES: usize = 6;

/// The sources a view can show, in order: measured (with tracks), then the
/// estimators.
pub fn choices(view: &UtteranceView) -> Vec<String> {
    let mut v = Vec::new();
    if view.measured.is_some() {
        v.push("measured".to_string());
    }
    v.extend(view.estimates.iter().map(|e| e.estimator.name().to_string()));
    v
}

/// The picker (a small type with `ui`, like the other panels).
#[derive(Default)]
pub struct PanePicker;

impl PanePicker {
    /// One combo box per pane, a button to remove it and one to add a pane.
    pub fn ui(&mut self, ui: &mut egui::Ui, state: &mut State, view: &UtteranceView) {
        let options = choices(view);
        ui.label("panes:");
        let mut remove = None;
        let n = state.panes.len();
        for (i, pane) in state.panes.iter_mut().enumerate() {
            let known = options.contains(pane);
            // The label (the pane's number) is the box's accessible name.
            egui::ComboBox::new(("pane", i), format!("#{}", i + 1))
                .selected_text(if known { pane.clone() } else { format!("{pane} (none)") })
                .width(84.0)
                .show_ui(ui, |ui| {
                    for o in &options {
                        ui.selectable_value(pane, o.clone(), o);
                    }
                });
            if n > 1 && ui.small_button("×").on_hover_text("remove this pane").clicked() {
                remove = Some(i);
            }
        }
        if let Some(i) = remove {
            state.panes.remove(i);
        }
        if state.panes.len() < MAX_PANES && ui.small_button("+ pane").on_hover_text("add a face pane").clicked() {
            let next = options.iter().find(|o| !state.panes.contains(o)).or(options.first()).cloned();
            if let Some(o) = next {
                state.panes.push(o);
            }
        }
    }
}
