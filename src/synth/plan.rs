//! From a sentence to timed segments with articulatory and source targets,
//! and the take's F0 contour.

use super::phonemes::{self, Class, NA, Phoneme, PROTRUDE, REST, ROUND, SPREAD, JAW, FRONT, HEIGHT, Sentence, Source, F};
use crate::rng::Rng;
use super::speaker::Speaker;

/// How one take differs from the others of its sentence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeStyle {
    /// Speaking rate (durations are divided by it), 0.8..1.25.
    pub rate: f64,
    /// Loudness relative to the corpus level (dB).
    pub loudness_db: f64,
    /// F0 shift of the take (semitones).
    pub f0_shift_st: f64,
    /// Articulation amplitude (scale of target excursions from rest).
    pub articulation: f64,
    /// F0 declination over the utterance (semitones).
    pub declination_st: f64,
}

impl TakeStyle {
    pub(crate) fn draw(rng: &mut Rng) -> TakeStyle {
        let rate = rng.range(0.8f64.ln(), 1.25f64.ln()).exp();
        let loudness_db = rng.range(-4.0, 4.0);
        let f0_shift_st = 0.25 * loudness_db + rng.range(-1.0, 1.0);
        // Louder speech opens the mouth more; fast speech undershoots.
        let articulation = ((1.0 + 0.025 * loudness_db + 0.05 * rng.normal()) * rate.powf(-0.3)).clamp(0.8, 1.25);
        let declination_st = rng.range(1.5, 4.0);
        TakeStyle { rate, loudness_db, f0_shift_st, articulation, declination_st }
    }
}

/// A stretch of time with one set of targets.
#[derive(Debug, Clone)]
pub(crate) struct Segment {
    pub start_s: f64,
    pub end_s: f64,
    pub symbol: &'static str,
    /// NaN = free.
    pub targets: [f64; NA],
    pub source: Source,
}

/// A pitch accent: a Gaussian bump of the F0 contour (semitones).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Accent {
    pub centre_s: f64,
    pub height_st: f64,
    pub width_s: f64,
}

/// One phoneme's stretch of the plan (a stop's closure and release
/// together): what the synthetic corpus's `phones` tier labels.
#[derive(Debug, Clone)]
pub(crate) struct PhoneSpan {
    pub start_s: f64,
    pub end_s: f64,
    pub symbol: &'static str,
    /// Index of the word in the sentence.
    pub word: usize,
}

#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub segments: Vec<Segment>,
    /// The phonemes between the leading and trailing silences, in order.
    pub phones: Vec<PhoneSpan>,
    pub duration_secs: f64,
    pub speech_start_s: f64,
    pub speech_end_s: f64,
    pub accents: Vec<Accent>,
    pub f0_base_hz: f64,
    pub declination_st: f64,
    /// Phases of the slow F0 wander.
    pub wander: [f64; 2],
}

/// Scales a target's excursion from rest (articulation amplitude, habits).
fn scale_targets(t: &[f64; NA], speaker: &Speaker, style: &TakeStyle) -> [f64; NA] {
    let mut out = *t;
    for (a, v) in out.iter_mut().enumerate() {
        if v.is_nan() {
            continue;
        }
        let gain = match a {
            JAW => speaker.jaw_use * style.articulation,
            ROUND | SPREAD | PROTRUDE => speaker.lip_use * style.articulation,
            FRONT => style.articulation,
            HEIGHT if *v <= 1.0 => style.articulation,
            _ => 1.0,
        };
        let rest = if a == FRONT || a == HEIGHT { 0.5 } else { REST[a] };
        *v = (rest + gain * (*v - rest)).max(0.0);
    }
    out
}

pub(crate) fn plan(sentence: &Sentence, speaker: &Speaker, style: &TakeStyle, rng: &mut Rng) -> Result<Plan, String> {
    let tokens = phonemes::parse(sentence.phonemes)?;
    let last_word = tokens.last().map(|t| t.word).unwrap_or(0);
    let sil = phonemes::phoneme("sil").expect("sil is in the inventory");
    let rate = style.rate * speaker.rate;

    let mut segments = Vec::new();
    let mut t = rng.range(0.25, 0.40);
    segments.push(Segment { start_s: 0.0, end_s: t, symbol: "sil", targets: sil.targets, source: sil.source });
    let speech_start_s = t;
    let mut accents = Vec::new();
    let mut seen_stress = 0;
    let n_stress = tokens.iter().filter(|t| t.stressed).count();
    let mut phones = Vec::with_capacity(tokens.len());
    for tok in &tokens {
        let dur = token_duration(tok, tok.word == last_word, rate, rng);
        phoneme_segments(tok.phoneme, t, dur, speaker, style, &mut segments);
        phones.push(PhoneSpan { start_s: t, end_s: t + dur, symbol: tok.phoneme.symbol, word: tok.word });
        if tok.stressed {
            seen_stress += 1;
            // The first and the last stressed syllables are always accented.
            let always = seen_stress == 1 || seen_stress == n_stress;
            if always || rng.chance(0.6) {
                accents.push(Accent {
                    centre_s: t + 0.55 * dur,
                    height_st: speaker.accent_st * rng.range(0.6, 1.2),
                    width_s: 0.5 * dur + 0.04,
                });
            }
        }
        t += dur;
    }
    let speech_end_s = t;
    let tail = rng.range(0.30, 0.45);
    segments.push(Segment { start_s: t, end_s: t + tail, symbol: "sil", targets: sil.targets, source: sil.source });
    let f0_base_hz = speaker.f0_hz * (style.f0_shift_st / 12.0).exp2();
    Ok(Plan {
        segments,
        phones,
        duration_secs: t + tail,
        speech_start_s,
        speech_end_s,
        accents,
        f0_base_hz,
        declination_st: style.declination_st,
        wander: [rng.range(0.0, std::f64::consts::TAU), rng.range(0.0, std::f64::consts::TAU)],
    })
}

/// A token's duration (s): the phoneme's, longer when stressed and at the
/// end of the phrase, with a random ±20% at most, divided by the speaking rate.
fn token_duration(tok: &phonemes::Token, phrase_final: bool, rate: f64, rng: &mut Rng) -> f64 {
    let mut dur = tok.phoneme.dur_s;
    if tok.stressed {
        dur *= 1.3;
    }
    if phrase_final {
        dur *= 1.35; // phrase-final lengthening
    }
    dur *= (0.08 * rng.normal()).clamp(-0.2, 0.2).exp();
    dur / rate
}

/// The segments of phoneme `p` from `t` for `dur` s: a stop is a closure
/// then a release, an affricate a closure then its fricative, a diphthong
/// its two targets; any other phoneme is one segment.
fn phoneme_segments(p: &Phoneme, t: f64, dur: f64, speaker: &Speaker, style: &TakeStyle, segments: &mut Vec<Segment>) {
    let targets = scale_targets(&p.targets, speaker, style);
    let mut push = |start: f64, end: f64, targets: [f64; NA], source: Source| {
        segments.push(Segment { start_s: start, end_s: end, symbol: p.symbol, targets, source });
    };
    match p.class {
        Class::Stop => {
            let closure = dur * if p.voiced { 0.70 } else { 0.60 };
            let closure_src = Source { av: p.source.av, ah: 0.0, af: 0.0, ..p.source };
            push(t, t + closure, targets, closure_src);
            let mut released = targets;
            if let Some(a) = p.place.articulator() {
                released[a] = F;
            }
            let release_src = if p.voiced {
                Source { av: 1.0, ah: 0.0, af: 0.05, ..p.source }
            } else {
                Source { av: 0.0, ah: 0.55, af: 0.15, ..p.source }
            };
            push(t + closure, t + dur, released, release_src);
        }
        Class::Affricate => {
            let closure = dur * 0.45;
            push(t, t + closure, targets, Source { av: if p.voiced { 0.5 } else { 0.0 }, af: 0.0, ..p.source });
            let second = scale_targets(&p.targets2.unwrap_or(p.targets), speaker, style);
            push(t + closure, t + dur, second, Source { av: if p.voiced { 0.6 } else { 0.0 }, ..p.source });
        }
        Class::Diphthong => {
            let first = dur * 0.45;
            push(t, t + first, targets, p.source);
            let second = scale_targets(&p.targets2.unwrap_or(p.targets), speaker, style);
            push(t + first, t + dur, second, p.source);
        }
        _ => push(t, t + dur, targets, p.source),
    }
}

impl Plan {
    /// The intended F0 (Hz) at time `t`: declination, final lowering,
    /// accents and a slow wander.
    pub(crate) fn f0_hz(&self, t: f64) -> f64 {
        let span = (self.speech_end_s - self.speech_start_s).max(1e-3);
        let progress = ((t - self.speech_start_s) / span).clamp(0.0, 1.0);
        let mut st = -self.declination_st * progress;
        let to_end = (self.speech_end_s - t) / 0.3;
        if to_end < 1.0 {
            let u = (1.0 - to_end).clamp(0.0, 1.0);
            st -= 1.5 * u * u * (3.0 - 2.0 * u);
        }
        for a in &self.accents {
            let z = (t - a.centre_s) / a.width_s;
            if z.abs() < 4.0 {
                st += a.height_st * (-0.5 * z * z).exp();
            }
        }
        let tau = std::f64::consts::TAU;
        st += 0.3 * (tau * 0.7 * t + self.wander[0]).sin() + 0.2 * (tau * 1.9 * t + self.wander[1]).sin();
        self.f0_base_hz * (st / 12.0).exp2()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_is_a_closure_then_a_release_tiling_its_duration() {
        let speaker = Speaker::new(0, 1);
        let style = TakeStyle::draw(&mut Rng::new(5));
        let b = phonemes::phoneme("b").unwrap();
        let mut segments = Vec::new();
        phoneme_segments(b, 1.0, 0.1, &speaker, &style, &mut segments);
        assert_eq!(segments.len(), 2);
        assert_eq!((segments[0].start_s, segments[1].end_s), (1.0, 1.1));
        assert_eq!(segments[0].end_s, segments[1].start_s);
        assert!((segments[0].end_s - 1.07).abs() < 1e-12, "voiced closure: 70% of the stop");
        assert_eq!((segments[0].source.af, segments[1].source.av), (0.0, 1.0));
        let sil = phonemes::phoneme("sil").unwrap();
        phoneme_segments(sil, 2.0, 0.3, &speaker, &style, &mut segments);
        assert_eq!(segments.len(), 3);
        assert_eq!((segments[2].start_s, segments[2].end_s, segments[2].symbol), (2.0, 2.3, "sil"));
    }

    #[test]
    fn token_duration_lengthens_stress_and_the_phrase_end() {
        let b = phonemes::phoneme("b").unwrap();
        let tok = |stressed| phonemes::Token { phoneme: b, stressed, word: 0 };
        // The same draw of the random factor for each: the ratios are exact.
        let d = |stressed, last| token_duration(&tok(stressed), last, 2.0, &mut Rng::new(9));
        let plain = d(false, false);
        assert!((d(true, false) / plain - 1.3).abs() < 1e-12);
        assert!((d(true, true) / plain - 1.3 * 1.35).abs() < 1e-12);
        let r = plain * 2.0 / b.dur_s;
        assert!(((-0.2f64).exp()..=0.2f64.exp()).contains(&r), "{r}");
    }
}
