//! Audio input devices through cpal (rodio's re-export; feature
//! `playback`). cpal types stay in this file: the pipeline sees an
//! [`InputSource`] delivering f32 blocks. The data callback converts the
//! device's samples to f32 while pushing the chosen channel into the ring
//! ([`BlockSink::push_converted`]): no allocation, no lock. A device error
//! (unplugged, lost) marks the stream failed and ended; the session then
//! reports it.

use rodio::cpal;
use rodio::cpal::traits::{DeviceTrait, HostTrait, StreamTrait};

use super::LiveError;
use super::source::{BlockSink, InputFormat, InputSource, Running};

/// The input devices of the default host: (name to pass to
/// `--input-device`, description). Empty: none.
pub fn list_input_devices() -> Result<Vec<(String, String)>, LiveError> {
    quiet_stderr(|| {
        let host = cpal::default_host();
        let devices = host.input_devices().map_err(|e| LiveError::Source(format!("cannot list input devices: {e}")))?;
        Ok(devices.filter_map(|d| device_name(&d)).collect())
    })
}

/// (key, description): the key is the host's device id (ALSA's PCM
/// name), else the description's name.
fn device_name(d: &cpal::Device) -> Option<(String, String)> {
    let desc = d.description().ok()?;
    let key = desc.driver().unwrap_or(desc.name()).to_string();
    Some((key, desc.name().to_string()))
}

/// Runs `f` with file descriptor 2 on /dev/null: ALSA's library prints
/// its own diagnostics there ("ALSA lib pcm.c: Unknown PCM default")
/// while probing, before cpal returns the error talkface reports in one
/// line. Only for the probing on this thread, before any stream runs.
fn quiet_stderr<T>(f: impl FnOnce() -> T) -> T {
    #[cfg(unix)]
    unsafe {
        let null = libc::open(c"/dev/null".as_ptr(), libc::O_WRONLY);
        let saved = libc::dup(2);
        if null >= 0 && saved >= 0 {
            libc::dup2(null, 2);
            let out = f();
            libc::dup2(saved, 2);
            libc::close(saved);
            libc::close(null);
            return out;
        }
        if null >= 0 {
            libc::close(null);
        }
        if saved >= 0 {
            libc::close(saved);
        }
    }
    f()
}

/// An input device with its default configuration.
pub struct DeviceSource {
    device: cpal::Device,
    name: String,
    config: cpal::SupportedStreamConfig,
}

impl DeviceSource {
    /// The device called `name`, or the default input device.
    pub fn open(name: Option<&str>) -> Result<Self, LiveError> {
        quiet_stderr(|| Self::open_loud(name))
    }

    fn open_loud(name_arg: Option<&str>) -> Result<Self, LiveError> {
        let host = cpal::default_host();
        let device = match name_arg {
            None => host.default_input_device().ok_or_else(|| LiveError::Source("no input device (no microphone found; --from-wav FILE plays a WAV instead)".into()))?,
            Some(want) => {
                let devices = host.input_devices().map_err(|e| LiveError::Source(format!("no input device `{want}` (cannot list input devices: {e})")))?;
                let mut names = Vec::new();
                let mut found = None;
                for d in devices {
                    let (n, label) = device_name(&d).unwrap_or_default();
                    if n == want || label == want {
                        found = Some(d);
                        break;
                    }
                    names.push(n);
                }
                found.ok_or_else(|| {
                    let list = if names.is_empty() { "none".to_string() } else { names.join(", ") };
                    LiveError::Source(format!("no input device `{want}` (input devices: {list})"))
                })?
            }
        };
        let name = device_name(&device).map_or_else(|| "input device".into(), |(k, _)| k);
        let config = device.default_input_config().map_err(|e| {
            let which = if name_given(name_arg) { "input device" } else { "no input device: the default input device" };
            LiveError::Source(format!("{which} `{name}` cannot record ({e})"))
        })?;
        Ok(DeviceSource { device, name, config })
    }
}

fn name_given(name: Option<&str>) -> bool {
    name.is_some()
}

struct DeviceRunning {
    stream: Option<cpal::Stream>,
}

impl Running for DeviceRunning {
    fn stop(&mut self) {
        if let Some(s) = self.stream.take() {
            let _ = s.pause();
        }
    }
}

fn build<T>(device: &cpal::Device, config: &cpal::StreamConfig, mut sink: BlockSink) -> Result<cpal::Stream, cpal::Error>
where
    T: cpal::SizedSample + Send + 'static,
    f32: cpal::FromSample<T>,
{
    let status = sink.status.clone();
    device.build_input_stream::<T, _, _>(
        config.clone(),
        move |data: &[T], _| sink.push_converted(data, |v| v.to_sample::<f32>()),
        move |e| status.fail(format!("the input device failed: {e}")),
        None,
    )
}

impl InputSource for DeviceSource {
    fn format(&self) -> InputFormat {
        InputFormat { sample_rate_hz: self.config.sample_rate(), channels: self.config.channels() as usize }
    }

    fn name(&self) -> String {
        self.name.clone()
    }

    fn start(self: Box<Self>, sink: BlockSink) -> Result<Box<dyn Running>, LiveError> {
        let stream = quiet_stderr(|| self.open_stream(sink))?;
        Ok(Box::new(DeviceRunning { stream: Some(stream) }))
    }
}

impl DeviceSource {
    fn open_stream(&self, sink: BlockSink) -> Result<cpal::Stream, LiveError> {
        let config = self.config.config();
        let stream = match self.config.sample_format() {
            cpal::SampleFormat::F32 => build::<f32>(&self.device, &config, sink),
            cpal::SampleFormat::I16 => build::<i16>(&self.device, &config, sink),
            cpal::SampleFormat::I32 => build::<i32>(&self.device, &config, sink),
            cpal::SampleFormat::U16 => build::<u16>(&self.device, &config, sink),
            cpal::SampleFormat::U8 => build::<u8>(&self.device, &config, sink),
            other => return Err(LiveError::Source(format!("{}: sample format {other} not supported", self.name))),
        }
        .map_err(|e| LiveError::Source(format!("{}: cannot open the input stream: {e}", self.name)))?;
        stream.play().map_err(|e| LiveError::Source(format!("{}: cannot start the input stream: {e}", self.name)))?;
        Ok(stream)
    }
}
