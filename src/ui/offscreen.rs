//! egui drawn without a window: any UI closure rendered into an [`Image`]
//! through egui-wgpu's `Renderer` on our own device (the viewer's "export
//! Figure 2 as PNG", `talkface figure`).
//!
//! * A fresh `egui::Context` in light visuals runs the closure for a fixed
//!   screen of `width / ppp` × `height / ppp` points at `pixels_per_point`
//!   (ppp), on a white frame. Two passes: the first lays out and fills
//!   egui's caches (fonts, plot axis widths), the second is drawn; a third
//!   runs when the second asks for an immediate repaint. Time is fixed at
//!   0, so the same closure gives the same pixels.
//! * The texture deltas of every pass (the font atlas) are uploaded, the
//!   shapes tessellated and drawn by `egui_wgpu::Renderer` into an
//!   `Rgba8Unorm` texture, and read back.
//! * sRGB: egui's colours (`Color32`) are sRGB-encoded and egui-wgpu blends
//!   them in that (gamma) space; it wants a non-sRGB target
//!   (`Rgba8Unorm`/`Bgra8Unorm`) and writes the encoded values as they are
//!   (on an `…Srgb` target it would convert to linear and blend in linear
//!   light, which thins anti-aliased text and lines compared with what egui
//!   shows on screen). The bytes of that `Rgba8Unorm` target are therefore
//!   already sRGB-encoded: exactly what [`Image`] holds (the same encoding
//!   as the renderer's `Rgba8UnormSrgb` targets give after readback), so no
//!   conversion is needed; `Color32::from_rgb(r, g, b)` comes back as
//!   `[r, g, b, 255]` (tested). Alpha is set to 255: an exported figure is opaque.

use crate::image::Image;
use crate::render::{GpuContext, RenderError};

/// Largest image side accepted (pixels).
pub const MAX_SIDE: u32 = 8192;

/// The colour format egui is drawn into.
pub const EGUI_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Renders `add_contents` into a `width` × `height` image on `ctx`'s device.
pub fn render_ui(
    ctx: &GpuContext,
    width: u32,
    height: u32,
    pixels_per_point: f32,
    add_contents: impl FnMut(&mut egui::Ui),
) -> Result<Image, RenderError> {
    render_ui_on(&ctx.device, &ctx.queue, width, height, pixels_per_point, add_contents)
}

/// [`render_ui`] on any wgpu device and queue (the viewer passes eframe's).
pub fn render_ui_on(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    width: u32,
    height: u32,
    pixels_per_point: f32,
    add_contents: impl FnMut(&mut egui::Ui),
) -> Result<Image, RenderError> {
    let max_side = MAX_SIDE.min(device.limits().max_texture_dimension_2d);
    if width == 0 || height == 0 || width > max_side || height > max_side {
        return Err(RenderError::Size { width, height });
    }
    if !(pixels_per_point.is_finite() && pixels_per_point > 0.0) {
        return Err(RenderError::Readback(format!("pixels per point {pixels_per_point} must be positive")));
    }
    let egui_ctx = egui::Context::default();
    egui_ctx.set_theme(egui::Theme::Light);
    let input = fixed_input(width, height, pixels_per_point, device.limits().max_texture_dimension_2d);
    let mut renderer = crate::render::scoped_on(device, None, "set up egui's renderer", || {
        egui_wgpu::Renderer::new(
            device,
            EGUI_FORMAT,
            egui_wgpu::RendererOptions { msaa_samples: 1, depth_stencil_format: None, dithering: false, predictable_texture_filtering: false },
        )
    })?;
    let (output, frees) = run_passes(&egui_ctx, &input, device, queue, &mut renderer, add_contents);
    let ppp = output.pixels_per_point;
    let primitives = egui_ctx.tessellate(output.shapes, ppp);
    let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: [width, height], pixels_per_point: ppp };
    let texture = draw_offscreen(device, queue, &mut renderer, &primitives, &screen)?;
    let mut image = crate::render::read_texture_rgba(device, queue, None, &texture, width, height)?;
    for id in frees {
        renderer.free_texture(&id);
    }
    for px in image.rgba.chunks_exact_mut(4) {
        px[3] = 255;
    }
    Ok(image)
}

/// The input of every pass: a fixed screen of `width / ppp` × `height /
/// ppp` points, unfocused, at time 0.
fn fixed_input(width: u32, height: u32, pixels_per_point: f32, max_texture_side: u32) -> egui::RawInput {
    let size_points = egui::vec2(width as f32 / pixels_per_point, height as f32 / pixels_per_point);
    let mut input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, size_points)),
        max_texture_side: Some(max_texture_side as usize),
        time: Some(0.0),
        focused: false,
        ..Default::default()
    };
    input.viewports.entry(egui::ViewportId::ROOT).or_default().native_pixels_per_point = Some(pixels_per_point);
    input
}

/// Two passes of the closure on a white frame (a third when the second asks
/// for an immediate repaint), every pass's texture deltas uploaded; the last
/// output and the textures to free after drawing.
fn run_passes(
    egui_ctx: &egui::Context,
    input: &egui::RawInput,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    renderer: &mut egui_wgpu::Renderer,
    mut add_contents: impl FnMut(&mut egui::Ui),
) -> (egui::FullOutput, Vec<egui::TextureId>) {
    let mut frees = Vec::new();
    let mut output = None;
    for pass in 0..3 {
        let out = egui_ctx.run_ui(input.clone(), |ui| {
            egui::Frame::new().fill(egui::Color32::WHITE).show(ui, |ui| {
                ui.set_min_size(ui.available_size());
                add_contents(ui);
            });
        });
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas {
                renderer.update_texture(device, queue, *id, delta);
            }
        }
        frees.extend(out.textures_delta.free.iter().copied());
        let again = out.viewport_output.get(&egui::ViewportId::ROOT).is_some_and(|v| v.repaint_delay.is_zero());
        output = Some(out);
        if pass >= 1 && !again {
            break;
        }
    }
    (output.expect("at least one pass"), frees)
}

/// The tessellated shapes drawn into a fresh `EGUI_FORMAT` texture on
/// white. Resource creation and the submit run inside error scopes: a
/// device that cannot do something is an error, not wgpu's default panic.
fn draw_offscreen(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    renderer: &mut egui_wgpu::Renderer,
    primitives: &[egui::ClippedPrimitive],
    screen: &egui_wgpu::ScreenDescriptor,
) -> Result<wgpu::Texture, RenderError> {
    let [width, height] = screen.size_in_pixels;
    crate::render::scoped_on(device, None, "draw the figure", || {
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("talkface egui offscreen"),
            size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: EGUI_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor { label: Some("talkface egui offscreen view"), ..Default::default() });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("talkface egui offscreen") });
        let user_buffers = renderer.update_buffers(device, queue, &mut encoder, primitives, screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("talkface egui offscreen pass"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::WHITE), store: wgpu::StoreOp::Store },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            renderer.render(&mut pass, primitives, screen);
        }
        queue.submit(user_buffers.into_iter().chain(std::iter::once(encoder.finish())));
        texture
    })
}


#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_input_is_the_image_in_points_at_time_zero() {
        let input = fixed_input(800, 600, 2.0, 4096);
        assert_eq!(input.screen_rect, Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(400.0, 300.0))));
        assert_eq!((input.time, input.focused, input.max_texture_side), (Some(0.0), false, Some(4096)));
        assert_eq!(input.viewports[&egui::ViewportId::ROOT].native_pixels_per_point, Some(2.0));
    }
}
