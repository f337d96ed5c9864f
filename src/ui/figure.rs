//! (being written: placeholder API for the app to build against)
use super::session::UtteranceView;
use crate::eval::EstimatorResult;

#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Figure2Settings {}

#[derive(Default)]
pub struct Figure2 {
    pub settings: Figure2Settings,
}

impl Figure2 {
    pub fn ui(&mut self, ui: &mut egui::Ui, _view: &UtteranceView, _playhead_s: f64) -> Option<f64> {
        ui.label("Figure 2");
        None
    }
}

#[derive(Default)]
pub struct Table3Bars {}

impl Table3Bars {
    pub fn ui(&mut self, ui: &mut egui::Ui, _view: &UtteranceView, _test_set: Option<&[EstimatorResult]>) {
        ui.label("Table 3");
    }
}
