//! Everything the viewer remembers between runs (eframe storage), each field
//! with a default so that an old or partial file still loads.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::figure::Figure2Settings;

/// Side by side or one face with every marker cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FaceLayout {
    #[default]
    SideBySide,
    Overlay,
}

/// The persisted viewer state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct State {
    pub recent_corpora: Vec<PathBuf>,
    pub recent_models: Vec<PathBuf>,
    pub recent_audio: Vec<PathBuf>,
    pub recent_meshes: Vec<PathBuf>,
    pub layout: FaceLayout,
    pub show_mesh: bool,
    pub show_markers: bool,
    pub show_wireframe: bool,
    /// Each marker's name drawn beside it in the face view.
    pub show_marker_labels: bool,
    /// The face cut open at the midsagittal plane (tongue and teeth in view).
    pub cutaway: bool,
    /// Sources shown as faces, in order (measured, neural, linear, ...).
    pub panes: Vec<String>,
    /// Playback speed, 0.25–2.
    pub speed: f32,
    /// Looping is per session (its range is not kept).
    #[serde(skip)]
    pub loop_selection: bool,
    pub show_browser: bool,
    pub show_table: bool,
    pub figure: Figure2Settings,
    pub camera_yaw: f32,
    pub camera_pitch: f32,
    pub camera_zoom: f32,
    /// File → Export motion → mp4: width × height (even sides).
    pub video_size: [u32; 2],
}

impl Default for State {
    fn default() -> Self {
        Self {
            recent_corpora: Vec::new(),
            recent_models: Vec::new(),
            recent_audio: Vec::new(),
            recent_meshes: Vec::new(),
            layout: FaceLayout::SideBySide,
            show_mesh: true,
            show_markers: true,
            show_wireframe: false,
            show_marker_labels: false,
            cutaway: false,
            panes: vec!["measured".into(), "neural".into(), "linear".into()],
            speed: 1.0,
            loop_selection: false,
            show_browser: true,
            show_table: true,
            figure: Figure2Settings::default(),
            camera_yaw: 0.0,
            camera_pitch: 0.0,
            camera_zoom: 1.0,
            video_size: [1280, 720],
        }
    }
}

/// Puts `path` first in a recent-files list of at most 8.
pub fn remember(list: &mut Vec<PathBuf>, path: &std::path::Path) {
    let p = path.to_path_buf();
    list.retain(|q| q != &p);
    list.insert(0, p);
    list.truncate(8);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_state_loads_with_defaults() {
        let s: State = serde_json::from_str(r#"{"speed": 0.5, "unknown_field": 3}"#).unwrap();
        assert_eq!(s.speed, 0.5);
        assert!(s.show_mesh);
        let mut list = Vec::new();
        for i in 0..10 {
            remember(&mut list, std::path::Path::new(&format!("/f{i}")));
        }
        remember(&mut list, std::path::Path::new("/f5"));
        assert_eq!(list.len(), 8);
        assert_eq!(list[0], PathBuf::from("/f5"));
    }
}
