//! `talkface-bench playback`: the viewer's clock against the audio device.

use std::process::ExitCode;
use std::time::Instant;

use talkface::audio;

/// Plays `secs` of the speech-like signal through the default output and
/// samples, every 20 ms, the viewer clock's position (the frame shown)
/// against the audio device's position and against the wall clock. Reports
/// the drift of the device against the wall clock (after its start-up buffer
/// fill) and the worst gap, in frames, between the frame shown and the frame
/// the device is playing.
pub fn bench_playback(secs: f64) -> anyhow::Result<ExitCode> {
    use talkface::audio::clock::{Clock, TimeSource};
    use talkface::audio::playback::Playback;
    let mut playback = Playback::open();
    if let Some(reason) = &playback.muted_reason {
        println!("bench playback: {reason}; nothing to measure (no audio device)");
        return Ok(ExitCode::SUCCESS);
    }
    let signal = audio::speechlike(secs, 16_000);
    playback.load(&signal);
    let mut clock = Clock::new(signal.duration_secs());
    clock.play();
    playback.play_from(0.0, 1.0);
    let t0 = Instant::now();
    let rate = 60.0;
    let mut worst_frames = 0i64;
    let mut samples: Vec<(f64, f64)> = Vec::new();
    while t0.elapsed().as_secs_f64() < secs - 0.2 {
        std::thread::sleep(std::time::Duration::from_millis(20));
        let wall = t0.elapsed().as_secs_f64();
        let shown = clock.position(Some(&playback as &dyn TimeSource));
        let device = playback.played_secs().unwrap_or(0.0);
        let gap = ((shown * rate).round() as i64 - (device * rate).round() as i64).abs();
        worst_frames = worst_frames.max(gap);
        samples.push((wall, device));
    }
    playback.stop();
    let offset = |from: f64, to: f64| {
        let pick: Vec<f64> = samples.iter().filter(|(w, _)| *w >= from && *w < to).map(|(w, d)| d - w).collect();
        pick.iter().sum::<f64>() / pick.len().max(1) as f64
    };
    let end = samples.last().map(|s| s.0).unwrap_or(0.0);
    let (early, late) = (offset(1.0, 2.0), offset(end - 1.0, end + 1.0));
    println!("bench playback: {secs:.0} s of 16 kHz audio on the default output device, {} clock samples", samples.len());
    println!("frame shown vs frame the device plays: worst {worst_frames} frame(s) at 60 Hz");
    println!(
        "device ahead of the wall clock: {:+.1} ms at 1-2 s (its start-up buffer fill), {:+.1} ms in the last second: drift {:+.1} ms over {:.0} s",
        early * 1e3,
        late * 1e3,
        (late - early) * 1e3,
        end - 1.5
    );
    Ok(ExitCode::SUCCESS)
}
