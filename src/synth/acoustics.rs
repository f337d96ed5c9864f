//! The source-filter synthesizer: articulators → formants and source
//! amplitudes at the control rate, then per sample a Rosenberg glottal pulse
//! (with jitter and shimmer) and aspiration through a cascade of five formant
//! resonators, a parallel frication branch (bandpass noise, also carrying
//! the release bursts), a nasal branch and a voice bar.

use super::articulation::Trajectories;
use super::face::{Face, N_MARKERS};
use super::phonemes::{FRONT, HEIGHT, JAW, NA, ROUND, SPREAD, TIP, VELUM};
use super::plan::Plan;
use crate::rng::Rng;
use super::speaker::Speaker;

/// Acoustic parameters at one control step (also reported per frame).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct AcousticState {
    pub formants_hz: [f64; 5],
    pub bandwidths_hz: [f64; 5],
    /// Intended F0 (Hz), whether or not the frame is voiced.
    pub f0_hz: f64,
    /// Voicing amplitude (0..1).
    pub voicing: f64,
    /// Frication + burst amplitude and aspiration amplitude.
    pub frication: f64,
    pub aspiration: f64,
    /// Gain of the oral (mouth) path, 0 = closed.
    pub oral_gain: f64,
    /// Nasal coupling (0..1).
    pub nasal: f64,
    /// Centre frequency of the frication noise (Hz).
    pub frication_hz: f64,
}

fn smoothstep(x: f64) -> f64 {
    let u = x.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Frication level relative to voicing (calibrated so that /s/ is about
/// 10-15 dB below a vowel).
const FRICATION_GAIN: f64 = 1.0;
const ASPIRATION_GAIN: f64 = 1.8;
const BURST_GAIN: f64 = 4.0;
const NASAL_GAIN: f64 = 0.3;
const VOICE_BAR_GAIN: f64 = 0.25;

/// Formants and bandwidths (Hz) of the vocal tract for an articulator
/// vector; `open` is the oral opening (0 closed .. 1 open) and `ct`, `cd`
/// the coronal and dorsal constriction degrees.
#[allow(clippy::too_many_arguments)]
fn formants(art: &[f64; NA], lip_area_rel: f64, protrusion_mm: f64, open: f64, ct: f64, cd: f64, rhotic_hz: f64, speaker: &Speaker) -> ([f64; 5], [f64; 5]) {
    let jaw = art[JAW].clamp(0.0, 1.2);
    let h = art[HEIGHT].clamp(0.0, 1.0);
    let fr = art[FRONT].clamp(0.0, 1.0);
    let r = art[ROUND].clamp(0.0, 1.2);
    let s = art[SPREAD].clamp(0.0, 1.0);
    let vel = smoothstep(art[VELUM]);
    let g = 1.0 - (-lip_area_rel / 0.12).exp();

    // Vowel space: openness (jaw + low tongue) raises F1; front tongue
    // raises F2 (more so when high); F3 rises for high front vowels.
    let o = 0.55 * jaw + 0.45 * (1.0 - h);
    let mut f1 = 230.0 + 560.0 * o;
    let f2_back = 1180.0 - 380.0 * h;
    let f2_front = 1650.0 + 650.0 * h;
    let mut f2 = f2_back + fr * (f2_front - f2_back);
    let mut f3 = 2480.0 + 300.0 * fr * h;
    let f4 = 3350.0 + 150.0 * fr;
    let f5 = 4250.0;
    // Lips: rounding lowers F1-F3; a small lip opening lowers F1 and F2.
    f1 *= 1.0 - 0.10 * r;
    f2 *= (1.0 - 0.20 * r) * (0.82 + 0.18 * g);
    f3 *= 1.0 - 0.10 * r;
    f2 *= 1.0 + 0.03 * s;
    f3 *= 1.0 + 0.02 * s;
    f3 -= rhotic_hz;
    // Constrictions anywhere lower F1; the tongue tip pulls F2 to the
    // alveolar locus; a dorsal closure brings F2 and F3 together.
    f1 *= 0.40 + 0.60 * open.sqrt();
    f2 += ct * (1750.0 - f2) * 0.6;
    f3 += ct * (2700.0 - f3) * 0.4;
    f3 -= cd * (f3 - f2) * 0.25;
    // Vocal tract length: the speaker's, plus lip protrusion, minus spreading.
    let scale = 175.0 / (speaker.vocal_tract_mm + 0.8 * protrusion_mm - 4.0 * s);
    let mut f = [f1, f2, f3, f4, f5].map(|v| v * scale);
    f[1] = f[1].max(f[0] + 150.0);
    f[2] = f[2].max(f[1] + 250.0);
    f[3] = f[3].max(f[2] + 300.0);
    f[4] = f[4].max(f[3] + 300.0);
    let b = [
        50.0 + 0.03 * f[0] + 150.0 * (1.0 - open) + 80.0 * vel + 200.0 * speaker.breathiness,
        65.0 + 0.03 * f[1] + 40.0 * vel,
        100.0 + 0.02 * f[2],
        200.0 + 0.02 * f[3],
        280.0 + 0.02 * f[4],
    ];
    (f, b)
}

/// Two-pole resonator coefficients (a1, a2, unity-DC-gain b).
fn resonator(f_hz: f64, bw_hz: f64, fs: f64) -> [f64; 3] {
    let f = f_hz.min(0.46 * fs);
    let r = (-std::f64::consts::PI * bw_hz / fs).exp();
    let a1 = 2.0 * r * (std::f64::consts::TAU * f / fs).cos();
    let a2 = -r * r;
    [a1, a2, 1.0 - a1 - a2]
}

/// Bandpass (zeros at DC and Nyquist, about unity peak gain).
fn bandpass(f_hz: f64, bw_hz: f64, fs: f64) -> [f64; 3] {
    let f = f_hz.clamp(100.0, 0.46 * fs);
    let r = (-std::f64::consts::PI * bw_hz / fs).exp();
    [2.0 * r * (std::f64::consts::TAU * f / fs).cos(), -r * r, 0.5 * (1.0 - r * r)]
}

#[derive(Default, Clone, Copy)]
struct Biquad {
    y1: f64,
    y2: f64,
    x1: f64,
    x2: f64,
}

impl Biquad {
    #[inline]
    fn resonate(&mut self, x: f64, a1: f64, a2: f64, b: f64) -> f64 {
        let y = b * x + a1 * self.y1 + a2 * self.y2;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
    #[inline]
    fn bandpass(&mut self, x: f64, a1: f64, a2: f64, g: f64) -> f64 {
        let y = g * (x - self.x2) + a1 * self.y1 + a2 * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

/// Per-sample interpolated parameters: 5 formants × (a1, a2, b), frication
/// (a1, a2, g), then av, ah, af, oral gain, nasal, voice bar, F0.
const NP: usize = 25;
const P_FRIC: usize = 15;
const P_AV: usize = 18;
const P_AH: usize = 19;
const P_AF: usize = 20;
const P_OG: usize = 21;
const P_NASAL: usize = 22;
const P_VBAR: usize = 23;
const P_F0: usize = 24;

/// Synthesised audio (not yet normalised, no background noise) and the
/// acoustic state at every control step.
pub(crate) struct Synthesis {
    pub samples: Vec<f64>,
    pub states: Vec<AcousticState>,
}

/// Runs the synthesizer over an utterance: `step` samples per control step
/// of the trajectories.
pub(crate) fn synthesize(plan: &Plan, tr: &Trajectories, face: &Face, speaker: &Speaker, fs: f64, step: usize, rng: &mut Rng) -> Synthesis {
    let n_samples = (plan.duration_secs * fs).round() as usize;
    let fscale = 175.0 / speaker.vocal_tract_mm;
    let (params, states) = control_params(plan, tr, face, speaker, fs, fscale);
    let mut glottis = Glottis::new(speaker.open_quotient);
    let mut filters = Filters::new(fscale, fs);
    let n_ctl = params.len();
    let mut out = Vec::with_capacity(n_samples);
    let mut cur = params[0];
    let mut inc = [0.0; NP];
    let inv_step = 1.0 / step as f64;
    for n in 0..n_samples {
        if n % step == 0 {
            let k = (n / step).min(n_ctl - 1);
            let next = &params[(k + 1).min(n_ctl - 1)];
            cur = params[k];
            for i in 0..NP {
                inc[i] = (next[i] - cur[i]) * inv_step;
            }
        }
        let (tilted, u) = glottis.next(cur[P_F0], fs, speaker, rng);
        let av = cur[P_AV].max(0.0);
        let voice = av * tilted;
        let noise_a = rng.sym();
        let noise_f = rng.sym();
        let asp = ASPIRATION_GAIN * (cur[P_AH] + 0.5 * speaker.breathiness * av * (0.3 + u)) * noise_a;
        out.push(filters.sample(&cur, voice, asp, noise_f));
        for i in 0..NP {
            cur[i] += inc[i];
        }
    }
    Synthesis { samples: out, states }
}

/// The synthesizer's parameters at each control step (resonator
/// coefficients, amplitudes, F0) and the acoustic state they report.
fn control_params(plan: &Plan, tr: &Trajectories, face: &Face, speaker: &Speaker, fs: f64, fscale: f64) -> (Vec<[f64; NP]>, Vec<AcousticState>) {
    let n_ctl = tr.articulators.len();
    let dt = tr.dt_s;
    let mut params: Vec<[f64; NP]> = Vec::with_capacity(n_ctl);
    let mut states = Vec::with_capacity(n_ctl);
    let mut markers = [[0.0; 3]; N_MARKERS];
    let mut pressure = OralPressure { value: 0.0, build: (-dt / 0.025).exp(), release: (-dt / 0.006).exp() };
    for k in 0..n_ctl {
        let art = &tr.articulators[k];
        let src = &tr.source[k];
        let geo = face.pose(art, &mut markers);
        let lip_area_rel = geo.area_mm2() / 300.0;
        let g_lip = 1.0 - (-lip_area_rel / 0.12).exp();
        let ct = smoothstep((art[TIP] - 0.75) / 0.40);
        let cd = smoothstep((art[HEIGHT] - 0.97) / 0.25);
        let open = (g_lip * (1.0 - ct) * (1.0 - cd)).clamp(0.0, 1.0);
        let vel = smoothstep(art[VELUM]);
        let (f, b) = formants(art, lip_area_rel, geo.protrusion_mm, open, ct, cd, src.rhotic_hz, speaker);
        let burst = pressure.step(open, vel);

        let oral_gain = open.powf(1.2).max(0.45 * src.lateral);
        let fric_hz = src.ff_hz * fscale * (1.0 - 0.2 * art[ROUND].clamp(0.0, 1.0));
        let mut p = [0.0; NP];
        for i in 0..5 {
            p[3 * i..3 * i + 3].copy_from_slice(&resonator(f[i], b[i], fs));
        }
        p[P_FRIC..P_FRIC + 3].copy_from_slice(&bandpass(fric_hz, src.bf_hz * fscale, fs));
        p[P_AV] = src.av;
        p[P_AH] = src.ah;
        p[P_AF] = src.af + BURST_GAIN * burst;
        p[P_OG] = oral_gain;
        p[P_NASAL] = NASAL_GAIN * vel;
        p[P_VBAR] = VOICE_BAR_GAIN * (1.0 - oral_gain) * (1.0 - vel);
        p[P_F0] = plan.f0_hz(k as f64 * dt);
        params.push(p);
        let (voicing, frication, aspiration, nasal, frication_hz) = (src.av, p[P_AF], src.ah, vel, fric_hz);
        let f0_hz = p[P_F0];
        states.push(AcousticState { formants_hz: f, bandwidths_hz: b, f0_hz, voicing, frication, aspiration, oral_gain, nasal, frication_hz });
    }
    (params, states)
}

/// Oral pressure builds behind a closure (not when the velum vents it) and
/// is released as a burst of noise when the closure opens; `build` and
/// `release` are the per-step decay factors toward the target and to 0.
struct OralPressure {
    value: f64,
    build: f64,
    release: f64,
}

impl OralPressure {
    /// One control step at oral opening `open` and velum `vel`; returns the burst.
    fn step(&mut self, open: f64, vel: f64) -> f64 {
        let closed = (1.0 - open / 0.05).clamp(0.0, 1.0);
        if closed > 0.5 {
            let target = 1.0 - vel;
            self.value = target + (self.value - target) * self.build;
        } else {
            self.value *= self.release;
        }
        self.value * (1.0 - closed)
    }
}

/// The glottal source: a Rosenberg flow pulse (opening `tp`, closing `tn`
/// as fractions of a period), differentiated (radiation), with jitter and
/// shimmer drawn once a period.
struct Glottis {
    tp: f64,
    tn: f64,
    phase: f64,
    u_prev: f64,
    glottal_prev: f64,
    period_jitter: f64,
    amp_jitter: f64,
}

impl Glottis {
    fn new(open_quotient: f64) -> Self {
        let (tp, tn) = (0.62 * open_quotient, 0.38 * open_quotient);
        Glottis { tp, tn, phase: 0.0, u_prev: 0.0, glottal_prev: 0.0, period_jitter: 1.0, amp_jitter: 1.0 }
    }

    /// The next sample at `f0_hz`: (tilted differentiated flow, flow).
    fn next(&mut self, f0_hz: f64, fs: f64, speaker: &Speaker, rng: &mut Rng) -> (f64, f64) {
        let (tp, tn) = (self.tp, self.tn);
        self.phase += f0_hz * self.period_jitter / fs;
        if self.phase >= 1.0 {
            self.phase -= 1.0;
            self.period_jitter = 1.0 + speaker.jitter * rng.normal();
            self.amp_jitter = (1.0 + speaker.shimmer * rng.normal()).max(0.5);
        }
        let phase = self.phase;
        let u = if phase < tp {
            0.5 * (1.0 - (std::f64::consts::PI * phase / tp).cos())
        } else if phase < tp + tn {
            (std::f64::consts::FRAC_PI_2 * (phase - tp) / tn).cos()
        } else {
            0.0
        };
        let glottal = (u - self.u_prev) * 30.0 * self.amp_jitter;
        self.u_prev = u;
        // A gentle spectral tilt correction (+6 dB/oct above ~1 kHz, the
        // energy a cascade of five poles misses from the higher formants).
        let tilted = glottal - 0.65 * self.glottal_prev;
        self.glottal_prev = glottal;
        (tilted, u)
    }
}

/// The filter states: the oral cascade, the frication bandpass, and the
/// fixed filters of the nasal branch (murmur: a strong low pole and a weak
/// broad one) and of the voice bar.
struct Filters {
    cascade: [Biquad; 5],
    fric: Biquad,
    nas1: Biquad,
    nas2: Biquad,
    vbar: Biquad,
    n1: [f64; 3],
    n2: [f64; 3],
    vb: [f64; 3],
}

impl Filters {
    fn new(fscale: f64, fs: f64) -> Self {
        let n1 = resonator(270.0 * fscale.sqrt(), 90.0, fs);
        let n2 = resonator(1050.0 * fscale, 400.0, fs);
        let vb = resonator(190.0, 110.0, fs);
        let d = Biquad::default();
        Filters { cascade: [d; 5], fric: d, nas1: d, nas2: d, vbar: d, n1, n2, vb }
    }

    /// One output sample from the current parameters `cur`, the voiced
    /// source, the aspiration and the frication noise.
    fn sample(&mut self, cur: &[f64; NP], voice: f64, asp: f64, noise_f: f64) -> f64 {
        // Oral path: cascade of formant resonators.
        let mut x = voice + asp;
        for (i, r) in self.cascade.iter_mut().enumerate() {
            x = r.resonate(x, cur[3 * i], cur[3 * i + 1], cur[3 * i + 2]);
        }
        let oral = x * cur[P_OG];
        // Frication (and bursts): bandpass noise, radiated in front of the constriction.
        let fr = self.fric.bandpass(FRICATION_GAIN * cur[P_AF] * noise_f, cur[P_FRIC], cur[P_FRIC + 1], cur[P_FRIC + 2]);
        // Nasal murmur and voice bar.
        let (n1, n2, vb) = (self.n1, self.n2, self.vb);
        let nasal_in = voice * cur[P_NASAL];
        let nasal = self.nas2.resonate(self.nas1.resonate(nasal_in, n1[0], n1[1], n1[2]), n2[0], n2[1], n2[2]);
        let bar = self.vbar.resonate(voice * cur[P_VBAR], vb[0], vb[1], vb[2]);
        oral + fr + nasal + bar
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oral_pressure_builds_behind_a_closure_and_bursts_on_release() {
        let mut p = OralPressure { value: 0.0, build: 0.5, release: 0.25 };
        // Closed (open 0), velum shut: the pressure halves its distance to 1 each step, no burst.
        for k in 1..=3 {
            assert_eq!(p.step(0.0, 0.0), 0.0);
            assert_eq!(p.value, 1.0 - 0.5f64.powi(k));
        }
        // Wide open: the pressure decays by `release` and all of it is burst.
        let before = p.value;
        assert_eq!(p.step(1.0, 0.0), 0.25 * before);
        // A vented closure (velum open) builds toward 0.
        let mut v = OralPressure { value: 0.0, build: 0.5, release: 0.25 };
        v.step(0.0, 1.0);
        assert_eq!(v.value, 0.0);
    }

    #[test]
    fn glottal_pulse_without_jitter_repeats_each_period() {
        let mut speaker = Speaker::new(0, 1);
        (speaker.jitter, speaker.shimmer) = (0.0, 0.0);
        let mut g = Glottis::new(0.5);
        let mut rng = Rng::new(3);
        // 125 Hz at 8 kHz: 64 samples a period (a phase step of 1/64, exact);
        // the flow opens for 0.31 and closes for 0.19 of it, then is 0.
        let flows: Vec<f64> = (0..192).map(|_| g.next(125.0, 8000.0, &speaker, &mut rng).1).collect();
        for n in 0..128 {
            assert!((flows[n] - flows[n + 64]).abs() < 1e-12, "sample {n}");
        }
        let peak = flows[..64].iter().cloned().fold(0.0, f64::max);
        assert!((peak - 1.0).abs() < 1e-2, "{peak}");
        // Closed from phase 0.5 (sample 31, at the edge of the closing phase) to the period's end.
        assert!(flows[31].abs() < 1e-12 && flows[32..64].iter().all(|&u| u == 0.0));
    }
}
