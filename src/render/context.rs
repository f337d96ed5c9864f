//! The wgpu device, headless (no window, no surface): any adapter will do,
//! lavapipe (Mesa's software Vulkan) and llvmpipe through wgpu's GL backend
//! included. What the device can do is read once, into [`GpuCaps`], and the
//! renderer picks its paths from that; nothing is assumed.
//!
//! Errors: wgpu's default for an error outside an error scope is a panic.
//! Every context installs an `on_uncaptured_error` handler that records the
//! error (and logs it) instead, and the renderer wraps resource creation and
//! each submit in error scopes ([`GpuContext::scoped`]), so that what goes
//! wrong reaches the caller as a [`RenderError`], never as a panic.

use std::sync::{Arc, Mutex};

use super::RenderError;

/// The colour target and where its sRGB encoding happens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorPath {
    /// An `Rgba8UnormSrgb` target (the hardware encodes, the MSAA resolve
    /// averages linear light) with a plain `Rgba8Unorm` view for egui. Needs
    /// `DownlevelFlags::VIEW_FORMATS`.
    SrgbTarget,
    /// An `Rgba8Unorm` target and the sRGB encoding done in the fragment
    /// shaders (GL/GLES, which cannot view a texture in another format).
    /// The MSAA resolve then averages encoded values: edge pixels differ by
    /// a few levels from [`ColorPath::SrgbTarget`], nothing else.
    ShaderEncoded,
}

impl ColorPath {
    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            ColorPath::SrgbTarget => wgpu::TextureFormat::Rgba8UnormSrgb,
            ColorPath::ShaderEncoded => wgpu::TextureFormat::Rgba8Unorm,
        }
    }
}

/// What this device can do, read from the adapter and the device's limits.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuCaps {
    /// "llvmpipe (LLVM 15.0.6, 256 bits) / Vulkan" and the like.
    pub adapter: String,
    pub backend: wgpu::Backend,
    /// A CPU (software) rasteriser such as lavapipe or llvmpipe.
    pub software: bool,
    pub color: ColorPath,
    /// The largest MSAA count (4 or 1) that the colour and depth formats
    /// both support as render attachments.
    pub max_samples: u32,
    /// Storage buffers readable in the vertex stage (two are needed): the
    /// GPU deformation path. Without them the face is deformed on the CPU.
    pub vertex_storage: bool,
    /// The device's largest 2D texture side.
    pub max_texture_side: u32,
}

impl GpuCaps {
    /// Reads the capabilities of `adapter` as opened with `limits` (the
    /// device's: eframe asks GL devices for WebGL 2 limits, for one).
    pub fn read(adapter: &wgpu::Adapter, limits: &wgpu::Limits) -> GpuCaps {
        let info = adapter.get_info();
        let downlevel = adapter.get_downlevel_capabilities();
        let color = if downlevel.flags.contains(wgpu::DownlevelFlags::VIEW_FORMATS) {
            ColorPath::SrgbTarget
        } else {
            ColorPath::ShaderEncoded
        };
        let msaa4 = |format| {
            let f = adapter.get_texture_format_features(format);
            f.allowed_usages.contains(wgpu::TextureUsages::RENDER_ATTACHMENT) && f.flags.sample_count_supported(4)
        };
        let max_samples = if msaa4(color.format()) && msaa4(super::DEPTH_FORMAT) { 4 } else { 1 };
        let vertex_storage = downlevel.flags.contains(wgpu::DownlevelFlags::VERTEX_STORAGE)
            && limits.max_storage_buffers_per_shader_stage >= 2
            && limits.max_storage_buffer_binding_size >= 16;
        GpuCaps {
            adapter: format!("{} / {:?}", info.name, info.backend),
            backend: info.backend,
            software: info.device_type == wgpu::DeviceType::Cpu,
            color,
            max_samples,
            vertex_storage,
            max_texture_side: limits.max_texture_dimension_2d,
        }
    }

    /// One line for logs and `talkface gpu`.
    pub fn summary(&self) -> String {
        format!(
            "{}{}: colour {}, MSAA up to {}x, GPU deformation {}, textures up to {} px",
            self.adapter,
            if self.software { " (software)" } else { "" },
            match self.color {
                ColorPath::SrgbTarget => "sRGB target",
                ColorPath::ShaderEncoded => "sRGB encoded in the shader (no view formats)",
            },
            self.max_samples,
            if self.vertex_storage { "available" } else { "unavailable (no vertex-stage storage buffers; CPU deformation)" },
            self.max_texture_side
        )
    }
}

/// wgpu errors that no error scope caught, kept instead of panicking.
#[derive(Debug, Clone, Default)]
pub struct ErrorLog(Arc<Mutex<Vec<String>>>);

impl ErrorLog {
    fn push(&self, e: String) {
        if let Ok(mut v) = self.0.lock() {
            if v.len() < 64 {
                v.push(e);
            }
        }
    }

    /// Takes the errors recorded so far.
    pub fn take(&self) -> Vec<String> {
        self.0.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }
}

/// An adapter, its device and queue, and what they can do (a clone shares
/// the same device).
#[derive(Clone)]
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub caps: GpuCaps,
    pub uncaptured: ErrorLog,
}

/// wgpu's "no adapter" text without its list of backends not asked for.
fn short_reason(text: &str) -> String {
    let kept: Vec<&str> = text.split([';', ',']).map(str::trim).filter(|p| !p.is_empty() && !p.ends_with("not requested")).collect();
    kept.join("; ")
}

/// Every adapter wgpu offers here, on every backend, with what it can do
/// (`talkface gpu`).
pub fn list_adapters() -> Vec<GpuCaps> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::all();
    let instance = wgpu::Instance::new(desc.with_env());
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    adapters.iter().map(|a| GpuCaps::read(a, &a.limits())).collect()
}

/// What to install when no adapter is found, for the message.
fn no_adapter_advice() -> String {
    let forced = std::env::var("WGPU_BACKEND").ok().filter(|v| !v.is_empty());
    let mut s = String::from(
        "install a Vulkan driver or Mesa's EGL/OpenGL (on Debian/Ubuntu: `apt-get install mesa-vulkan-drivers` for lavapipe, or `libegl-mesa0 libgl1-mesa-dri` for llvmpipe)",
    );
    if let Some(b) = forced {
        s.push_str(&format!("; WGPU_BACKEND={b} limits wgpu to that backend, unset it to try the others"));
    }
    s
}

impl GpuContext {
    /// Opens the first adapter wgpu offers (a high-performance one when
    /// there is a choice), with the adapter's own limits.
    pub fn new_headless() -> Result<Self, RenderError> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Self, RenderError> {
        // Vulkan/Metal/DX12 first (lavapipe is Vulkan); the GL backend only
        // when none of those has an adapter (its EGL probing of Wayland
        // prints noise on headless machines). WGPU_BACKEND overrides both.
        let mut last_err = String::new();
        for backends in [wgpu::Backends::PRIMARY, wgpu::Backends::all()] {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
            desc.backends = backends;
            let instance = wgpu::Instance::new(desc.with_env());
            match instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    ..Default::default()
                })
                .await
            {
                Ok(adapter) => return Self::with_adapter(instance, adapter).await,
                Err(e) => last_err = e.to_string(),
            }
        }
        Err(RenderError::NoAdapter { reason: short_reason(&last_err), advice: no_adapter_advice() })
    }

    async fn with_adapter(instance: wgpu::Instance, adapter: wgpu::Adapter) -> Result<Self, RenderError> {
        // The adapter's own limits: GLES 3 devices have far lower ones than
        // WebGPU's defaults (no vertex-stage storage buffers, for one), and
        // GpuCaps reads what was granted.
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("talkface device"),
                required_features: wgpu::Features::empty(),
                required_limits: adapter.limits(),
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::Device(format!("{}: {e}", adapter.get_info().name)))?;
        Ok(Self::from_parts(instance, adapter, device, queue))
    }

    /// A context on a device opened elsewhere (eframe's): reads its
    /// capabilities and installs the recording error handler.
    pub fn from_parts(instance: wgpu::Instance, adapter: wgpu::Adapter, device: wgpu::Device, queue: wgpu::Queue) -> Self {
        let caps = GpuCaps::read(&adapter, &device.limits());
        log::info!("GPU: {}", caps.summary());
        let uncaptured = ErrorLog::default();
        let log = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let text = one_line(&e.to_string());
            log::error!("wgpu: {text}");
            log.push(text);
        }));
        Self { instance, adapter, device, queue, caps, uncaptured }
    }

    /// "llvmpipe (LLVM 15.0.6, 256 bits) / Vulkan" and the like.
    pub fn adapter_name(&self) -> String {
        self.caps.adapter.clone()
    }

    /// True on a CPU (software) adapter such as lavapipe.
    pub fn is_software(&self) -> bool {
        self.caps.software
    }

    /// Runs `f` inside validation, out-of-memory and internal error scopes:
    /// an error any of them catches (or one recorded by the uncaptured
    /// handler meanwhile, e.g. from another thread) is a
    /// [`RenderError::Gpu`] naming `what`.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T, RenderError> {
        scoped_on(&self.device, Some(&self.uncaptured), what, f)
    }
}

/// [`GpuContext::scoped`] on any device.
pub fn scoped_on<T>(device: &wgpu::Device, uncaptured: Option<&ErrorLog>, what: &str, f: impl FnOnce() -> T) -> Result<T, RenderError> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let out = f();
    // Popped in reverse order of pushing.
    let errors = [validation.pop(), internal.pop(), oom.pop()].map(pollster::block_on);
    if let Some(e) = errors.into_iter().flatten().next() {
        return Err(RenderError::Gpu { what: what.to_string(), detail: one_line(&e.to_string()) });
    }
    if let Some(e) = uncaptured.and_then(|u| u.take().into_iter().next()) {
        return Err(RenderError::Gpu { what: what.to_string(), detail: e });
    }
    Ok(out)
}

/// wgpu's multi-line error reports as one line (the "Caused by" chain joined).
pub fn one_line(text: &str) -> String {
    let parts: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "Caused by:")
        .filter(|l| !l.starts_with("This is not an invalid use of WebGPU"))
        .collect();
    parts.join(": ")
}
