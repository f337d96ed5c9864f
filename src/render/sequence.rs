//! A sequence of frames rendered ahead of their readback: frame n+1 is
//! drawn while frame n's pixels are copied and mapped, through a ring of
//! targets and readback buffers made once (none per frame).

use std::collections::VecDeque;
use std::sync::mpsc::{channel, Receiver};

use super::{GpuMesh, OffscreenTarget, RenderError, Renderer, Scene};
use crate::image::Image;

/// One target and its readback buffer.
struct Slot {
    target: OffscreenTarget,
    buffer: wgpu::Buffer,
}

/// A frame submitted and not yet read back.
struct InFlight {
    slot: usize,
    submission: wgpu::SubmissionIndex,
    mapped: Receiver<Result<(), wgpu::BufferAsyncError>>,
}

/// Frames in order, `depth` of them in flight: [`FramePipeline::push`]
/// each scene and take the images it hands back (the oldest frame's, once
/// the ring is full), then [`FramePipeline::drain`] the rest. The images
/// equal [`Renderer::render_image`]'s of the same scenes.
pub struct FramePipeline {
    slots: Vec<Slot>,
    in_flight: VecDeque<InFlight>,
    next: usize,
    width: u32,
    height: u32,
    padded_row: usize,
}

impl FramePipeline {
    /// A ring of `depth` (at least 1) targets of `width` × `height` for `renderer`.
    pub fn new(renderer: &Renderer, width: u32, height: u32, depth: usize) -> Result<FramePipeline, RenderError> {
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as usize;
        let padded_row = (width as usize * 4).div_ceil(align) * align;
        let mut slots = Vec::new();
        for i in 0..depth.max(1) {
            let target = renderer.target(width, height)?;
            let buffer = renderer.ctx.scoped("create a readback buffer", || {
                renderer.ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(&format!("talkface readback ring {i}")),
                    size: (padded_row * height as usize) as u64,
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                })
            })?;
            slots.push(Slot { target, buffer });
        }
        Ok(FramePipeline { slots, in_flight: VecDeque::new(), next: 0, width, height, padded_row })
    }

    /// Draws `scene` and queues its readback; returns the oldest frame's
    /// image when every slot was busy (it waits for that frame only).
    pub fn push(&mut self, renderer: &Renderer, mesh: Option<&GpuMesh>, scene: &Scene) -> Result<Option<Image>, RenderError> {
        let done = if self.in_flight.len() == self.slots.len() { self.pop(renderer)? } else { None };
        let slot = self.next;
        self.next = (self.next + 1) % self.slots.len();
        let s = &self.slots[slot];
        renderer.render(mesh, scene, &s.target)?;
        let ctx = &renderer.ctx;
        let submission = ctx.scoped("copy the image back", || {
            let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("talkface readback ring copy") });
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo { texture: &s.target.resolved, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
                wgpu::TexelCopyBufferInfo {
                    buffer: &s.buffer,
                    layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(self.padded_row as u32), rows_per_image: Some(self.height) },
                },
                wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
            );
            let submission = ctx.queue.submit([encoder.finish()]);
            let (tx, rx) = channel();
            s.buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
            (submission, rx)
        })?;
        self.in_flight.push_back(InFlight { slot, submission: submission.0, mapped: submission.1 });
        Ok(done)
    }

    /// The frames still in flight, oldest first.
    pub fn drain(&mut self, renderer: &Renderer) -> Result<Vec<Image>, RenderError> {
        let mut out = Vec::new();
        while let Some(image) = self.pop(renderer)? {
            out.push(image);
        }
        Ok(out)
    }

    /// Waits for the oldest frame in flight and copies its pixels out.
    fn pop(&mut self, renderer: &Renderer) -> Result<Option<Image>, RenderError> {
        let Some(f) = self.in_flight.pop_front() else { return Ok(None) };
        let readback = |e: &dyn std::fmt::Display| RenderError::Readback(e.to_string());
        renderer
            .ctx
            .device
            .poll(wgpu::PollType::Wait { submission_index: Some(f.submission), timeout: None })
            .map_err(|e| readback(&e))?;
        f.mapped.recv().map_err(|e| readback(&e))?.map_err(|e| readback(&e))?;
        let buffer = &self.slots[f.slot].buffer;
        let row = self.width as usize * 4;
        let mut rgba = Vec::with_capacity(row * self.height as usize);
        {
            let data = buffer.slice(..).get_mapped_range().map_err(|e| RenderError::Readback(format!("{e:?}")))?;
            for y in 0..self.height as usize {
                rgba.extend_from_slice(&data[y * self.padded_row..y * self.padded_row + row]);
            }
        }
        buffer.unmap();
        Ok(Some(Image { width: self.width, height: self.height, rgba }))
    }
}
