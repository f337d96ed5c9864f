//! The interactive viewer (eframe + egui, wgpu backend): the face view
//! (the renderer in an offscreen texture), the paper's Figure 2 panels,
//! Table 3 bars, transport with synced audio, and the utterance browser.
//! Each panel is a small type with `fn ui(&mut self, ui, ...)`; the app's
//! `update` only lays them out. Persisted settings live in [`state::State`].

pub mod figure;
pub mod offscreen;
pub mod session;
pub mod waveform;
