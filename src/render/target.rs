//! Offscreen colour + depth targets and their readback to RGBA8 pixels.

use super::{GpuContext, RenderError};

/// The colour format of every target (sRGB, so shaders write linear light).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// The depth format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Multisampling used for offline images (PNG output, snapshots).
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
    /// The resolved image seen as plain `Rgba8Unorm` (the sRGB-encoded bytes,
    /// not decoded): what egui expects of a texture it samples.
    pub display_view: wgpu::TextureView,
}

impl OffscreenTarget {
    /// A target of `width` × `height` pixels with `samples` (1 or 4) samples per pixel.
    pub fn new(ctx: &GpuContext, width: u32, height: u32, samples: u32) -> Result<Self, RenderError> {
        if samples != 1 && samples != 4 {
            return Err(RenderError::Samples(samples));
        }
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(RenderError::Size { width, height });
        }
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let make = |label: &str, format, samples, usage| {
            let plain = [wgpu::TextureFormat::Rgba8Unorm];
            ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: if samples == 1 && format == COLOR_FORMAT { &plain } else { &[] },
            })
        };
        let msaa = make("talkface msaa colour", COLOR_FORMAT, samples, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let depth = make("talkface depth", DEPTH_FORMAT, samples, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let resolved = make(
            "talkface resolved colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        Ok(Self {
            width,
            height,
            samples,
            msaa: msaa.create_view(&Default::default()),
            depth: depth.create_view(&Default::default()),
            resolved_view: resolved.create_view(&Default::default()),
            display_view: resolved.create_view(&wgpu::TextureViewDescriptor {
                label: Some("talkface resolved colour (plain view)"),
                format: Some(wgpu::TextureFormat::Rgba8Unorm),
                ..Default::default()
            }),
            resolved,
        })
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
        let row = self.width as usize * 4;
        let padded = row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as usize) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as usize;
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("talkface readback"),
            size: (padded * self.height as usize) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("talkface readback") });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.resolved,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded as u32),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
        );
        ctx.queue.submit([encoder.finish()]);
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        ctx.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| RenderError::Readback(format!("{e:?}")))?;
        let mut pixels = Vec::with_capacity(row * self.height as usize);
        for y in 0..self.height as usize {
            pixels.extend_from_slice(&data[y * padded..y * padded + row]);
        }
        drop(data);
        buffer.unmap();
        Ok(Image { width: self.width, height: self.height, rgba: pixels })
    }
}

/// An RGBA8 image (sRGB), rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Image {
    /// PNG bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgba);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(|e| RenderError::Png(e.to_string()))?;
            w.write_image_data(&self.rgba).map_err(|e| RenderError::Png(e.to_string()))?;
        }
        Ok(out)
    }

    /// Writes a PNG atomically.
    pub fn write_png(&self, path: &std::path::Path) -> Result<(), RenderError> {
        let bytes = self.to_png()?;
        crate::io::write_bytes_atomic(path, &bytes).map_err(|error| RenderError::Io { path: path.to_owned(), error })
    }

    /// Reads an RGBA or RGB 8-bit PNG.
    pub fn read_png(path: &std::path::Path) -> Result<Image, RenderError> {
        let file = std::fs::File::open(path).map_err(|error| RenderError::Io { path: path.to_owned(), error })?;
        let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
        decoder.set_transformations(png::Transformations::EXPAND);
        let mut reader = decoder.read_info().map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))?;
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let info = reader.next_frame(&mut buf).map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))?;
        let (w, h) = (info.width, info.height);
        let rgba = match info.color_type {
            png::ColorType::Rgba => buf[..(w * h * 4) as usize].to_vec(),
            png::ColorType::Rgb => buf[..(w * h * 3) as usize].chunks(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
            other => return Err(RenderError::Png(format!("{}: unsupported PNG colour type {other:?}", path.display()))),
        };
        Ok(Image { width: w, height: h, rgba })
    }
}
