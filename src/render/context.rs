//! The wgpu device, headless (no window, no surface): any adapter will do,
//! lavapipe (Mesa's software Vulkan) included.

use super::RenderError;

/// An adapter, its device and queue.
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
}

impl GpuContext {
    /// Opens the first adapter wgpu offers (a high-performance one when
    /// there is a choice), with default limits.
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
        Err(RenderError::NoAdapter(last_err))
    }

    async fn with_adapter(instance: wgpu::Instance, adapter: wgpu::Adapter) -> Result<Self, RenderError> {
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("talkface device"),
                required_features: wgpu::Features::empty(),
                required_limits: wgpu::Limits::default().using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Self { instance, adapter, device, queue })
    }

    /// "llvmpipe (LLVM 15.0.6, 256 bits) / Vulkan" and the like.
    pub fn adapter_name(&self) -> String {
        let info = self.adapter.get_info();
        format!("{} / {:?}", info.name, info.backend)
    }

    /// True on a CPU (software) adapter such as lavapipe.
    pub fn is_software(&self) -> bool {
        self.adapter.get_info().device_type == wgpu::DeviceType::Cpu
    }
}
