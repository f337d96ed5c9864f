//! WAV reading: every PCM layout hound writes, channel choice, and the
//! documented scaling (integer PCM / 2^(bits-1), float as is).

use std::path::Path;

use talkface::audio::{read_wav, AudioError};

fn write(path: &Path, channels: u16, bits: u16, float: bool, frames: &[Vec<f64>]) {
    let spec = hound::WavSpec {
        channels,
        sample_rate: 22_050,
        bits_per_sample: bits,
        sample_format: if float { hound::SampleFormat::Float } else { hound::SampleFormat::Int },
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for frame in frames {
        for &v in frame {
            if float {
                w.write_sample(v as f32).unwrap();
            } else {
                let max = (1i64 << (bits - 1)) as f64;
                let q = (v * max).round().clamp(-max, max - 1.0) as i32;
                match bits {
                    8 => w.write_sample(q as i8).unwrap(),
                    16 => w.write_sample(q as i16).unwrap(),
                    _ => w.write_sample(q).unwrap(),
                }
            }
        }
    }
    w.finalize().unwrap();
}

#[test]
fn reads_every_pcm_layout_and_channel() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<Vec<f64>> =
        (0..1000).map(|i| vec![0.8 * (i as f64 * 0.05).sin(), -0.5 * (i as f64 * 0.011).cos(), 0.25]).collect();
    for (bits, float) in [(8, false), (16, false), (24, false), (32, false), (32, true)] {
        let p = dir.path().join(format!("x{bits}{float}.wav"));
        write(&p, 3, bits, float, &frames);
        // One quantisation step, or f32 rounding for 32-bit data.
        let quantum = if float { 1e-7 } else { (1.0 / (1u64 << (bits - 1)) as f64).max(1e-7) };
        for ch in 0..3 {
            let s = read_wav(&p, ch).unwrap();
            assert_eq!(s.sample_rate_hz, 22_050);
            assert_eq!(s.samples.len(), 1000);
            for (got, frame) in s.samples.iter().zip(&frames) {
                assert!((*got as f64 - frame[ch]).abs() <= quantum, "{bits}-bit ch {ch}: {got} vs {}", frame[ch]);
            }
        }
        match read_wav(&p, 3) {
            Err(AudioError::Channel { channel: 3, channels: 3, .. }) => {}
            other => panic!("{other:?}"),
        }
    }
}
