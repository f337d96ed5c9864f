//! Offscreen colour + depth targets and their readback to RGBA8 pixels.

use super::{ColorPath, GpuContext, RenderError};
use crate::image::Image;

/// The colour format of targets where the adapter can view a texture in
/// another format (sRGB, so shaders write linear light); see
/// [`super::ColorPath`] for the other case.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// The depth format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Multisampling used for offline images (PNG output, snapshots) where the
/// adapter supports it ([`super::GpuCaps::max_samples`]).
pub const SAMPLES: u32 = 4;

/// Largest target side accepted (pixels).
pub const MAX_SIDE: u32 = 8192;

/// A multisampled colour and depth target resolved into a single-sample
/// texture that can be shown (e.g. as an egui image) or read back.
pub struct OffscreenTarget {
    pub width: u32,
    pub height: u32,
    /// 1 (no multisampling) or 4.
    pub samples: u32,
    msaa: wgpu::TextureView,
    depth: wgpu::TextureView,
    pub resolved: wgpu::Texture,
    pub resolved_view: wgpu::TextureView,
    /// The resolved image seen as plain `Rgba8Unorm` holding sRGB-encoded
    /// bytes: what egui expects of a texture it samples. A second view of an
    /// `Rgba8UnormSrgb` texture where the adapter allows view formats, the
    /// target itself where the shaders encode.
    pub display_view: wgpu::TextureView,
}

impl OffscreenTarget {
    /// A target of `width` × `height` pixels with `samples` (1 or 4) samples per pixel.
    pub fn new(ctx: &GpuContext, width: u32, height: u32, samples: u32) -> Result<Self, RenderError> {
        if samples != 1 && samples != 4 {
            return Err(RenderError::Samples(samples));
        }
        if samples > ctx.caps.max_samples {
            return Err(RenderError::Unsupported(format!("{samples}x MSAA: {} supports at most {}x", ctx.caps.adapter, ctx.caps.max_samples)));
        }
        let max_side = MAX_SIDE.min(ctx.caps.max_texture_side);
        if width == 0 || height == 0 || width > max_side || height > max_side {
            return Err(RenderError::Size { width, height });
        }
        ctx.scoped("create the render target", || Self::create(ctx, width, height, samples))
    }

    fn create(ctx: &GpuContext, width: u32, height: u32, samples: u32) -> Self {
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let color_path = ctx.caps.color;
        let color_format = color_path.format();
        let plain = [wgpu::TextureFormat::Rgba8Unorm];
        let make = |label: &str, format, samples, usage, view_formats: &[wgpu::TextureFormat]| {
            ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats,
            })
        };
        let msaa = make("talkface msaa colour", color_format, samples, wgpu::TextureUsages::RENDER_ATTACHMENT, &[]);
        let depth = make("talkface depth", DEPTH_FORMAT, samples, wgpu::TextureUsages::RENDER_ATTACHMENT, &[]);
        let resolved = make(
            "talkface resolved colour",
            color_format,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC | wgpu::TextureUsages::TEXTURE_BINDING,
            if color_path == ColorPath::SrgbTarget { &plain } else { &[] },
        );
        let display_view = resolved.create_view(&wgpu::TextureViewDescriptor {
            label: Some("talkface resolved colour (plain view)"),
            format: Some(wgpu::TextureFormat::Rgba8Unorm),
            ..Default::default()
        });
        Self {
            width,
            height,
            samples,
            msaa: msaa.create_view(&wgpu::TextureViewDescriptor { label: Some("talkface msaa colour view"), ..Default::default() }),
            depth: depth.create_view(&wgpu::TextureViewDescriptor { label: Some("talkface depth view"), ..Default::default() }),
            resolved_view: resolved.create_view(&wgpu::TextureViewDescriptor { label: Some("talkface resolved colour view"), ..Default::default() }),
            display_view,
            resolved,
        }
    }

    pub(crate) fn color_attachment(&self, clear: wgpu::Color) -> wgpu::RenderPassColorAttachment<'_> {
        wgpu::RenderPassColorAttachment {
            view: if self.samples > 1 { &self.msaa } else { &self.resolved_view },
            depth_slice: None,
            resolve_target: if self.samples > 1 { Some(&self.resolved_view) } else { None },
            ops: wgpu::Operations { load: wgpu::LoadOp::Clear(clear), store: if self.samples > 1 { wgpu::StoreOp::Discard } else { wgpu::StoreOp::Store } },
        }
    }

    pub(crate) fn depth_attachment(&self) -> wgpu::RenderPassDepthStencilAttachment<'_> {
        wgpu::RenderPassDepthStencilAttachment {
            view: &self.depth,
            depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
            stencil_ops: None,
        }
    }

    /// Copies the resolved image back: RGBA8, rows top to bottom.
    pub fn read_rgba(&self, ctx: &GpuContext) -> Result<Image, RenderError> {
        read_texture_rgba(&ctx.device, &ctx.queue, Some(&ctx.uncaptured), &self.resolved, self.width, self.height)
    }
}

/// Copies a single-sample RGBA8 texture (any of the `Rgba8Unorm*` formats)
/// back: rows top to bottom, the bytes as stored.
pub fn read_texture_rgba(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    uncaptured: Option<&super::context::ErrorLog>,
    texture: &wgpu::Texture,
    width: u32,
    height: u32,
) -> Result<Image, RenderError> {
    let row = width as usize * 4;
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as usize;
    let padded = row.div_ceil(align) * align;
    let buffer = super::context::scoped_on(device, uncaptured, "copy the image back", || {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("talkface readback"),
            size: (padded * height as usize) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("talkface readback") });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo { texture, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(padded as u32), rows_per_image: Some(height) },
            },
            wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        );
        queue.submit([encoder.finish()]);
        buffer
    })?;
    let slice = buffer.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| RenderError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let data = slice.get_mapped_range().map_err(|e| RenderError::Readback(format!("{e:?}")))?;
    let mut rgba = Vec::with_capacity(row * height as usize);
    for y in 0..height as usize {
        rgba.extend_from_slice(&data[y * padded..y * padded + row]);
    }
    drop(data);
    buffer.unmap();
    Ok(Image { width, height, rgba })
}
