//! The whole viewer under egui_kittest, without eframe.
//!
//! egui_kittest's `eframe` feature (its `build_eframe`) switches on
//! eframe's `accesskit`, which links the AT-SPI bridge: zbus, atspi and 53
//! more crates, about 130 CPU-s of CI's build on 2 cores, that the product
//! itself never builds. The app is driven here through
//! [`TalkfaceApp::with_parts`] and [`TalkfaceApp::frame_ui`] instead, the
//! same calls eframe makes, on a full-screen root `Ui` of its own (kittest's
//! `build_ui_state` hands over an inset child `Ui`).
#![cfg(feature = "viewer")]

use std::ops::{Deref, DerefMut};

use egui_kittest::Harness;
use talkface::ui::{TalkfaceApp, ViewerOptions};

/// The harness's state: the app, built in the harness's first pass (it needs
/// the harness's `egui::Context`). Derefs to the app.
pub struct AppUnderTest {
    pending: Option<(ViewerOptions, Option<egui_wgpu::RenderState>)>,
    app: Option<TalkfaceApp>,
}

impl Deref for AppUnderTest {
    type Target = TalkfaceApp;
    fn deref(&self) -> &TalkfaceApp {
        self.app.as_ref().expect("the app is built in the harness's first pass")
    }
}

impl DerefMut for AppUnderTest {
    fn deref_mut(&mut self) -> &mut TalkfaceApp {
        self.app.as_mut().expect("the app is built in the harness's first pass")
    }
}

impl AppUnderTest {
    fn frame(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        if let Some((options, render_state)) = self.pending.take() {
            self.app = Some(TalkfaceApp::with_parts(&ctx, Default::default(), render_state, options));
        }
        // What `egui::Context::root_ui` would give eframe: the whole viewport
        // on the background layer.
        let builder = egui::UiBuilder::new().layer_id(egui::LayerId::background()).max_rect(ctx.viewport_rect());
        let mut root = egui::Ui::new(ctx, egui::Id::unique("talkface-test-root"), builder);
        self.deref_mut().frame_ui(&mut root);
    }
}

/// The app at 1280×800 with `options`; `gpu` gives it (and the snapshots) a
/// wgpu render state on the default adapter, as eframe would.
pub fn app_harness<'a>(options: ViewerOptions, gpu: bool) -> Harness<'a, AppUnderTest> {
    let mut builder = Harness::builder().with_size(egui::vec2(1280.0, 800.0));
    let mut render_state = None;
    if gpu {
        let state = egui_kittest::wgpu::create_render_state(
            egui_kittest::wgpu::default_wgpu_setup(),
            egui_wgpu::RendererOptions::PREDICTABLE,
        );
        render_state = Some(state.clone());
        builder = builder.renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(state));
    }
    let app = AppUnderTest { pending: Some((options, render_state)), app: None };
    builder.build_ui_state(|ui, app: &mut AppUnderTest| app.frame(ui), app)
}
