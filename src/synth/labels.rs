//! The synthetic corpus's labels: its plan as a Praat TextGrid with a
//! `words` and a `phones` tier (ARPAbet, as in [`super::phonemes`]),
//! silences as empty intervals (as in vtl-synth's grids).

use super::plan::Plan;
use crate::corpus::textgrid::{Interval, Tier, TierItems, TextGrid};

/// `plan`'s words (from `text`) and phones over `0..duration_s` (the audio's).
pub(crate) fn textgrid(plan: &Plan, text: &str, duration_s: f64) -> TextGrid {
    let end_s = duration_s.max(plan.phones.last().map_or(0.0, |p| p.end_s));
    let names: Vec<&str> = text.split(|c: char| !(c.is_alphanumeric() || c == '\'')).filter(|w| !w.is_empty()).collect();
    let mut phones = Vec::new();
    let mut words: Vec<Interval> = Vec::new();
    for (k, p) in plan.phones.iter().enumerate() {
        let iv = |start_s: f64, end_s: f64, label: &str| Interval { start_s, end_s, label: label.into() };
        phones.push(iv(p.start_s, p.end_s, p.symbol));
        match words.last_mut() {
            Some(w) if k > 0 && plan.phones[k - 1].word == p.word => w.end_s = p.end_s,
            _ => {
                // A sentence whose text has fewer words than its phoneme
                // string: the word is named by its phonemes.
                let name = names.get(p.word).map_or_else(|| word_phonemes(plan, p.word), |w| w.to_string());
                words.push(iv(p.start_s, p.end_s, &name));
            }
        }
    }
    let tier = |name: &str, v: Vec<Interval>| Tier { name: name.into(), start_s: 0.0, end_s, items: TierItems::Intervals(padded(v, end_s)) };
    TextGrid { start_s: 0.0, end_s, tiers: vec![tier("words", words), tier("phones", phones)] }
}

fn word_phonemes(plan: &Plan, word: usize) -> String {
    plan.phones.iter().filter(|p| p.word == word).map(|p| p.symbol).collect::<Vec<_>>().join(" ")
}

/// `v` with empty (silence) intervals before, between and after its items,
/// so that the tier covers `0..end_s` without gaps, as Praat's tiers do.
fn padded(v: Vec<Interval>, end_s: f64) -> Vec<Interval> {
    let mut out = Vec::with_capacity(v.len() + 2);
    let mut t = 0.0;
    for iv in v {
        if iv.start_s > t {
            out.push(Interval { start_s: t, end_s: iv.start_s, label: String::new() });
        }
        t = iv.end_s;
        out.push(iv);
    }
    if end_s > t {
        out.push(Interval { start_s: t, end_s, label: String::new() });
    }
    out
}
