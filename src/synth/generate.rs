//! One utterance: plan → articulator trajectories → audio and markers.

use crate::audio::Signal;

use super::acoustics::{self, AcousticState};
use super::articulation;
use super::face::{Face, N_MARKERS};
use super::phonemes::{NA, SENTENCES};
use super::plan::{self, TakeStyle};
use crate::rng::Rng;
use super::speaker::Speaker;
use super::{FrameControls, SynthError, SynthParams, SynthUtterance};

/// Level of a take at loudness 0 dB: RMS over the speech, dB re full scale.
const LEVEL_DBFS: f64 = -21.0;
/// Control rate of the articulators and the synthesizer's parameters.
const CONTROL_RATE_HZ: f64 = 1000.0;

/// RNG streams of one utterance.
const STREAM_STYLE: u64 = 1;
const STREAM_PLAN: u64 = 2;
const STREAM_AUDIO: u64 = 3;
const STREAM_NOISE: u64 = 4;
const STREAM_MARKERS: u64 = 5;

pub(crate) fn utterance(params: &SynthParams, speaker_index: usize, speaker: &Speaker, sentence: usize, take: u32) -> Result<SynthUtterance, SynthError> {
    let tags = |stream: u64| [speaker_index as u64, sentence as u64, take as u64, stream];
    let seed = params.seed;
    let s = &SENTENCES[sentence];
    let style = TakeStyle::draw(&mut Rng::derive(seed, &tags(STREAM_STYLE)));
    let plan = plan::plan(s, speaker, &style, &mut Rng::derive(seed, &tags(STREAM_PLAN))).map_err(SynthError::Params)?;

    let fs = params.sample_rate_hz as f64;
    let step = (fs / CONTROL_RATE_HZ).round().max(1.0) as usize;
    let dt = step as f64 / fs;
    let traj = articulation::trajectories(&plan, speaker, dt);
    let face = Face::new(speaker);
    let synth = acoustics::synthesize(&plan, &traj, &face, speaker, fs, step, &mut Rng::derive(seed, &tags(STREAM_AUDIO)));
    let mut noise_rng = Rng::derive(seed, &tags(STREAM_NOISE));
    let samples = level_and_noise(synth.samples, &plan, &style, params, &mut noise_rng);
    let audio = Signal::new(samples, params.sample_rate_hz);

    let times_s = frame_times(audio.duration_secs(), params.frame_rate_hz);
    let mut rng = Rng::derive(seed, &tags(STREAM_MARKERS));
    let head = HeadMotion::draw(&mut rng, params.head_motion_deg);
    let mut markers_mm = Vec::with_capacity(times_s.len() * 3 * N_MARKERS);
    let mut pose = [[0.0; 3]; N_MARKERS];
    let mut controls = FrameControls::default();
    let mut seg = 0;
    for &t in &times_s {
        let art = traj.articulators_at(t);
        face.pose(&art, &mut pose);
        head.apply(t, &mut pose);
        for p in &pose {
            for v in p {
                markers_mm.push(v + params.marker_noise_mm * rng.normal());
            }
        }
        let k = ((t / dt).round() as usize).min(synth.states.len() - 1);
        while seg + 1 < plan.segments.len() && plan.segments[seg].end_s <= t {
            seg += 1;
        }
        controls.push(&art, &synth.states[k], plan.segments[seg].symbol);
    }

    let id = format!("{}_s{:02}_t{}", speaker.id, sentence + 1, take);
    let labels = super::labels::textgrid(&plan, s.text, audio.duration_secs());
    Ok(SynthUtterance {
        id,
        speaker: speaker.id.clone(),
        sentence: format!("s{:02}", sentence + 1),
        take,
        text: s.text.to_string(),
        phonemes: s.phonemes.to_string(),
        style,
        f0_base_hz: plan.f0_base_hz,
        audio,
        times_s,
        markers_mm,
        controls,
        labels,
    })
}

/// Level: the take's loudness over the speech; then background noise at
/// the SNR, a limiter to 0.95 and 16-bit samples.
fn level_and_noise(mut x: Vec<f64>, plan: &plan::Plan, style: &TakeStyle, params: &SynthParams, rng: &mut Rng) -> Vec<f32> {
    let fs = params.sample_rate_hz as f64;
    let a = ((plan.speech_start_s * fs) as usize).min(x.len());
    let b = ((plan.speech_end_s * fs) as usize).clamp(a, x.len());
    let speech_rms = rms(&x[a..b]).max(1e-12);
    let target_rms = 10f64.powf((LEVEL_DBFS + style.loudness_db) / 20.0);
    let gain = target_rms / speech_rms;
    let noise_rms = target_rms * 10f64.powf(-params.snr_db / 20.0);
    // 90% of the noise power low-passed at ~270 Hz (room rumble), 10% at
    // ~1.3 kHz (hiss): a recording room's spectrum rather than white noise.
    let (a_rumble, a_hiss): (f64, f64) = (0.9, 0.6);
    let sd = |a: f64| ((1.0 - a) / (1.0 + a) / 3.0).sqrt();
    let (k_rumble, k_hiss) = (0.9f64.sqrt() / sd(a_rumble), 0.1f64.sqrt() / sd(a_hiss));
    let (mut rumble, mut hiss) = (0.0, 0.0);
    for v in &mut x {
        rumble = a_rumble * rumble + (1.0 - a_rumble) * rng.sym();
        hiss = a_hiss * hiss + (1.0 - a_hiss) * rng.sym();
        let noise = noise_rms * (k_rumble * rumble + k_hiss * hiss);
        *v = *v * gain + noise;
    }
    limit_to_16_bit(&x)
}

/// Scaled down to a peak of 0.95 if louder, then 16-bit samples exactly as
/// a WAV reader will see them.
fn limit_to_16_bit(x: &[f64]) -> Vec<f32> {
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let limit = 0.95;
    let post = if peak > limit { limit / peak } else { 1.0 };
    x.iter().map(|v| ((v * post).clamp(-1.0, 1.0) * 32767.0).round() as i16 as f32 / 32768.0).collect()
}

/// Frames at k / `rate_hz` covering `duration_secs`: the last one starts
/// before the end.
fn frame_times(duration_secs: f64, rate_hz: f64) -> Vec<f64> {
    let mut n_frames = (duration_secs * rate_hz).ceil() as usize;
    while n_frames > 1 && (n_frames - 1) as f64 / rate_hz >= duration_secs {
        n_frames -= 1;
    }
    (0..n_frames).map(|k| k as f64 / rate_hz).collect()
}

fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

impl FrameControls {
    fn push(&mut self, art: &[f64; NA], s: &AcousticState, phoneme: &'static str) {
        self.articulators.push(*art);
        self.f0_hz.push(s.f0_hz);
        self.voicing.push(s.voicing);
        self.frication.push(s.frication);
        self.aspiration.push(s.aspiration);
        self.oral_gain.push(s.oral_gain);
        self.nasal.push(s.nasal);
        self.formants_hz.push(s.formants_hz);
        self.phoneme.push(phoneme);
    }
}

/// Small slow head motion left after head-fixing: rotation about a pivot
/// near the top of the neck and a small translation, sums of slow sines.
struct HeadMotion {
    amp_rad: f64,
    freq_hz: [[f64; 2]; 6],
    phase: [[f64; 2]; 6],
}

impl HeadMotion {
    const PIVOT_MM: [f64; 3] = [0.0, -95.0, -10.0];

    fn draw(rng: &mut Rng, amp_deg: f64) -> HeadMotion {
        let mut freq_hz = [[0.0; 2]; 6];
        let mut phase = [[0.0; 2]; 6];
        for k in 0..6 {
            for j in 0..2 {
                freq_hz[k][j] = rng.range(0.08, 0.6);
                phase[k][j] = rng.range(0.0, std::f64::consts::TAU);
            }
        }
        HeadMotion { amp_rad: amp_deg.to_radians(), freq_hz, phase }
    }

    fn apply(&self, t: f64, pose: &mut [[f64; 3]; N_MARKERS]) {
        if self.amp_rad == 0.0 {
            return;
        }
        let w: [f64; 6] = std::array::from_fn(|k| {
            0.5 * ((std::f64::consts::TAU * self.freq_hz[k][0] * t + self.phase[k][0]).sin()
                + (std::f64::consts::TAU * self.freq_hz[k][1] * t + self.phase[k][1]).sin())
        });
        let (pitch, yaw, roll) = (self.amp_rad * w[0], 0.7 * self.amp_rad * w[1], 0.5 * self.amp_rad * w[2]);
        // Translation (mm) of the same order as the rotation's effect.
        let shift_mm = 2.0 * self.amp_rad.to_degrees();
        let trans = [0.4 * shift_mm * w[3], 0.3 * shift_mm * w[4], 0.5 * shift_mm * w[5]];
        let (sp, cp) = pitch.sin_cos();
        let (sy, cy) = yaw.sin_cos();
        let (sr, cr) = roll.sin_cos();
        for p in pose.iter_mut() {
            let v = [p[0] - Self::PIVOT_MM[0], p[1] - Self::PIVOT_MM[1], p[2] - Self::PIVOT_MM[2]];
            // Pitch about x (nodding), yaw about y, roll about z.
            let v = [v[0], v[1] * cp - v[2] * sp, v[1] * sp + v[2] * cp];
            let v = [v[0] * cy + v[2] * sy, v[1], -v[0] * sy + v[2] * cy];
            let v = [v[0] * cr - v[1] * sr, v[0] * sr + v[1] * cr, v[2]];
            for a in 0..3 {
                p[a] = v[a] + Self::PIVOT_MM[a] + trans[a];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_cover_the_audio_and_start_before_its_end() {
        assert_eq!(frame_times(1.0, 100.0).len(), 100);
        assert_eq!(frame_times(1.001, 100.0).len(), 101);
        assert_eq!(frame_times(1e-6, 100.0), [0.0]);
        let t = frame_times(2.5, 60.0);
        assert_eq!(t.len(), 150);
        assert!(t.iter().all(|&t| t < 2.5) && t[149] == 149.0 / 60.0);
    }

    #[test]
    fn limiter_scales_a_loud_take_to_0_95_in_16_bit_steps() {
        let q = |v: f64| (v * 32767.0).round() as i16 as f32 / 32768.0;
        assert_eq!(limit_to_16_bit(&[1.9, -0.95, 0.0]), [q(0.95), q(-0.475), 0.0]);
        // A quiet take is only quantised.
        assert_eq!(limit_to_16_bit(&[0.5, -0.25]), [q(0.5), q(-0.25)]);
    }
}
