//! The interactive viewer (eframe + egui, wgpu backend): the face view
//! (the renderer in an offscreen texture), the paper's Figure 2 panels,
//! Table 3 bars, transport with synced audio, and the utterance browser.
//! Each panel is a small type with `fn ui(&mut self, ui, ...)`; the app's
//! `update` only lays them out. Persisted settings live in [`state::State`].

pub mod export_panel;
pub mod face_blend;
pub mod face_view;
pub mod live_panel;
pub mod figure;
pub mod offscreen;
pub mod panes;
pub mod plot_style;
pub mod state;
pub mod rig_sheet;
pub mod study_chart;
pub mod train_panel;
pub mod app;

pub use app::{Hidden, TalkfaceApp, ViewerOptions};

/// Figure 2 of the current utterance as an image (for the viewer's export),
/// drawn on eframe's device.
pub fn figure_export(
    render_state: Option<&egui_wgpu::RenderState>,
    view: &crate::session::UtteranceView,
    figure: &figure::Figure2,
    _playhead_s: f64,
) -> Result<crate::image::Image, String> {
    let rs = render_state.ok_or("no GPU")?;
    figure::figure2_image_on(&rs.device, &rs.queue, view, &figure.settings, 1600, 1000, 1.5).map_err(|e| e.to_string())
}

/// Opens the viewer window and runs it until it is closed.
pub fn run_viewer(options: ViewerOptions) -> Result<(), String> {
    let native = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default()
            .with_title("talkface")
            .with_inner_size(options.window_size.unwrap_or([1440.0, 900.0]))
            .with_drag_and_drop(true),
        // A run with --size does not save its window geometry.
        persist_window: options.window_size.is_none(),
        ..Default::default()
    };
    eframe::run_native("talkface", native, Box::new(move |cc| Ok(Box::new(TalkfaceApp::new(cc, options))))).map_err(|e| {
        // eframe's "Failed to create surface for any enabled backend: {}"
        // says nothing of why: with no adapter at all, say what to install.
        match (&e, crate::render::GpuContext::new_headless()) {
            (eframe::Error::Wgpu(_), Err(no_gpu)) => format!("cannot open the viewer window: {no_gpu}"),
            _ => format!("cannot open the viewer window: {e}"),
        }
    })
}

/// Figure 2 of `view` drawn headless at `width` × `height` pixels.
pub fn figure_png(view: &crate::session::UtteranceView, width: u32, height: u32) -> Result<crate::image::Image, String> {
    let gpu = crate::render::GpuContext::new_headless().map_err(|e| e.to_string())?;
    figure::figure2_image(&gpu, view, &figure::Figure2Settings::default(), width, height, 1.5).map_err(|e| e.to_string())
}
