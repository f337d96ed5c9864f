//! The validation split: which training frames the estimators hold back for
//! early stopping (the LM nets, the MLP, the TCN) and for picking the ridge
//! penalty. Held-out (test) takes are never part of it: it divides the
//! training takes only.
//!
//! * [`ValSplit::Takes`] (default): for each sentence with 3 or more
//!   training takes, the one with the largest take number (the same rule
//!   as the test split); sentences with fewer keep all theirs. With no such
//!   sentence it falls back to blocks (and says so).
//! * [`ValSplit::Blocks`]: blocks of [`SplitParams::block_secs`] (1 s) cut
//!   within each training take, a fraction [`SplitParams::fraction`]
//!   (0.15) of the frames taken as evenly spaced blocks through the whole
//!   training set. Every take, so every sentence, keeps most of its frames
//!   in training.
//! * [`ValSplit::Tail`]: the last `fraction` of the training frames,
//!   contiguous: what talkface did before (and what model files without a
//!   `split` field were trained with). In a corpus ordered by sentence these
//!   are the last sentences' training takes, so the estimators never train
//!   on those sentences while their held-out takes are still scored.
//!
//! The default was chosen on the training takes of the shared corpora and
//! the synthetic one only (`talkface bench val-split`: the test takes
//! dropped, 4-fold cross-validation over the training takes, seeds 1–3;
//! README): takes beat the tail on every corpus with 3 or more training
//! takes a sentence and matched or beat blocks.

use serde::{Deserialize, Serialize};

use super::ModelError;

/// How the training frames are divided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ValSplit {
    /// Evenly spaced blocks within every training take.
    Blocks,
    /// One training take of each sentence that has 3 or more (blocks where
    /// none has).
    #[default]
    Takes,
    /// The last frames, contiguous (before this setting existed).
    Tail,
}

impl ValSplit {
    pub fn name(self) -> &'static str {
        match self {
            ValSplit::Blocks => "blocks",
            ValSplit::Takes => "takes",
            ValSplit::Tail => "tail",
        }
    }
}

/// Settings of the validation split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SplitParams {
    pub method: ValSplit,
    /// Fraction of the training frames held back (blocks, tail); 0 = no
    /// validation at all, whatever the method.
    pub fraction: f64,
    /// Length of a block (s).
    pub block_secs: f64,
}

impl Default for SplitParams {
    fn default() -> Self {
        Self { method: ValSplit::Takes, fraction: 0.15, block_secs: 1.0 }
    }
}

/// One training take's complete frames, in the order of the training set.
#[derive(Debug, Clone, PartialEq)]
pub struct TakeFrames {
    pub id: String,
    pub sentence: String,
    pub take: u32,
    /// Frames with every target measured (the rows of the training set).
    pub frames: usize,
}

/// The split of a training set's frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// One entry per training frame: true = validation.
    pub val: Vec<bool>,
    /// The method that made it (blocks when takes had to fall back).
    pub method: ValSplit,
    /// Why the method differs from the one asked for, for the user.
    pub note: Option<String>,
}

impl Split {
    pub fn val_frames(&self) -> usize {
        self.val.iter().filter(|v| **v).count()
    }

    /// No validation: every frame trains.
    pub fn none(frames: usize) -> Split {
        Split { val: vec![false; frames], method: ValSplit::Tail, note: None }
    }

    /// The last ceil(frames · fraction) frames.
    pub fn tail(frames: usize, fraction: f64) -> Split {
        let n_val = if fraction > 0.0 { ((frames as f64) * fraction).ceil() as usize } else { 0 };
        let n_val = n_val.min(frames);
        let mut val = vec![false; frames];
        val[frames - n_val..].iter_mut().for_each(|v| *v = true);
        Split { val, method: ValSplit::Tail, note: None }
    }
}

impl SplitParams {
    /// What model files written before the split was a setting used.
    pub fn legacy() -> Self {
        Self { method: ValSplit::Tail, ..Self::default() }
    }

    pub fn check(&self) -> Result<(), ModelError> {
        if !(0.0..0.9).contains(&self.fraction) {
            return Err(ModelError::Params(format!("validation fraction {} outside [0, 0.9)", self.fraction)));
        }
        if !(self.block_secs.is_finite() && self.block_secs > 0.0 && self.block_secs <= 600.0) {
            return Err(ModelError::Params(format!("validation block of {} s: expected (0, 600]", self.block_secs)));
        }
        Ok(())
    }

    /// The split of the training frames of `takes` (in order) at
    /// `frame_rate_hz` frames per second.
    pub fn split(&self, takes: &[TakeFrames], frame_rate_hz: f64) -> Split {
        let frames: usize = takes.iter().map(|t| t.frames).sum();
        if self.fraction == 0.0 {
            return Split::none(frames);
        }
        match self.method {
            ValSplit::Tail => Split::tail(frames, self.fraction),
            ValSplit::Blocks => self.blocks(takes, frame_rate_hz),
            ValSplit::Takes => match by_takes(takes) {
                Some(val) => Split { val, method: ValSplit::Takes, note: None },
                None => Split {
                    note: Some("no sentence has 3 or more training takes: validating on blocks instead".into()),
                    ..self.blocks(takes, frame_rate_hz)
                },
            },
        }
    }

    /// Blocks of `block_secs` within each take; a block goes to validation
    /// when that keeps the validation frames so far closest to `fraction`
    /// of the frames so far, which spreads them evenly.
    fn blocks(&self, takes: &[TakeFrames], frame_rate_hz: f64) -> Split {
        let block = ((self.block_secs * frame_rate_hz).round() as usize).max(1);
        let mut val = Vec::with_capacity(takes.iter().map(|t| t.frames).sum());
        let (mut seen, mut held) = (0usize, 0usize);
        for t in takes {
            let mut start = 0;
            while start < t.frames {
                let len = block.min(t.frames - start);
                seen += len;
                // Hold the block back when the held frames are then nearer
                // the target than without it.
                let target = self.fraction * seen as f64;
                let take_it = ((held + len) as f64 - target).abs() < (held as f64 - target).abs();
                if take_it {
                    held += len;
                }
                val.extend(std::iter::repeat_n(take_it, len));
                start += len;
            }
        }
        Split { val, method: ValSplit::Blocks, note: None }
    }
}

/// The largest-numbered take of each sentence with 3 or more training
/// takes, as a frame mask; None when no sentence qualifies.
fn by_takes(takes: &[TakeFrames]) -> Option<Vec<bool>> {
    let mut chosen = vec![false; takes.len()];
    let mut any = false;
    for (i, t) in takes.iter().enumerate() {
        let same: Vec<usize> = (0..takes.len()).filter(|&j| takes[j].sentence == t.sentence).collect();
        let largest = same.iter().copied().max_by_key(|&j| (takes[j].take, j)).expect("contains i");
        if same.len() >= 3 && largest == i && t.frames > 0 {
            chosen[i] = true;
            any = true;
        }
    }
    any.then(|| takes.iter().zip(&chosen).flat_map(|(t, &c)| std::iter::repeat_n(c, t.frames)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn takes(spec: &[(&str, u32, usize)]) -> Vec<TakeFrames> {
        spec.iter().map(|&(s, t, f)| TakeFrames { id: format!("{s}_t{t}"), sentence: s.into(), take: t, frames: f }).collect()
    }

    /// Per take: (validation frames, frames).
    fn per_take(split: &Split, takes: &[TakeFrames]) -> Vec<(usize, usize)> {
        let mut at = 0;
        takes
            .iter()
            .map(|t| {
                let v = split.val[at..at + t.frames].iter().filter(|v| **v).count();
                at += t.frames;
                (v, t.frames)
            })
            .collect()
    }

    /// A corpus ordered by sentence, then take: the tail holds back whole
    /// sentences; blocks keep every take mostly in training, spread evenly,
    /// at the fraction asked for.
    #[test]
    fn blocks_keep_every_take_in_training_and_tail_does_not() {
        let t = takes(&[("s1", 1, 150), ("s1", 2, 150), ("s2", 1, 150), ("s2", 2, 150), ("s3", 1, 150), ("s3", 2, 150)]);
        let tail = SplitParams { method: ValSplit::Tail, ..Default::default() }.split(&t, 60.0);
        assert_eq!(tail.val_frames(), 135);
        // The whole last take and part of the one before: sentence s3's
        // second take is never trained on.
        assert_eq!(per_take(&tail, &t)[5], (135, 150));
        let blocks = SplitParams::default().split(&t, 60.0);
        let got = blocks.val_frames() as f64 / 900.0;
        assert!((got - 0.15).abs() < 0.05, "fraction {got}");
        for (i, (v, n)) in per_take(&blocks, &t).into_iter().enumerate() {
            assert!(v * 2 < n, "take {i}: {v} of {n} frames held back");
        }
        // Blocks are whole (60 frames at 60 Hz) and not all at one end.
        let first = blocks.val.iter().position(|v| *v).unwrap();
        let last = blocks.val.iter().rposition(|v| *v).unwrap();
        assert!(first < 450 && last > 450, "validation frames from {first} to {last}");
        let runs = blocks.val.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(runs >= 4, "{runs} edges: the blocks are not spread");
    }

    #[test]
    fn takes_hold_back_the_largest_take_of_sentences_with_three() {
        let t = takes(&[("a", 1, 10), ("a", 2, 10), ("a", 4, 10), ("b", 1, 10), ("b", 2, 10), ("c", 3, 10), ("c", 1, 10), ("c", 2, 10)]);
        let s = SplitParams { method: ValSplit::Takes, ..Default::default() }.split(&t, 60.0);
        assert_eq!(s.method, ValSplit::Takes);
        let held: Vec<usize> = per_take(&s, &t).iter().map(|p| p.0).collect();
        assert_eq!(held, vec![0, 0, 10, 0, 0, 10, 0, 0]);
        // Too few takes everywhere: blocks, with a note.
        let few = takes(&[("a", 1, 200), ("a", 2, 200)]);
        let s = SplitParams { method: ValSplit::Takes, ..Default::default() }.split(&few, 60.0);
        assert_eq!(s.method, ValSplit::Blocks);
        assert!(s.note.is_some() && s.val_frames() > 0);
    }

    #[test]
    fn no_fraction_no_validation_and_bad_settings() {
        let t = takes(&[("a", 1, 100), ("a", 2, 100), ("a", 3, 100)]);
        for method in [ValSplit::Blocks, ValSplit::Takes, ValSplit::Tail] {
            let s = SplitParams { method, fraction: 0.0, ..Default::default() }.split(&t, 60.0);
            assert_eq!((s.val.len(), s.val_frames()), (300, 0), "{method:?}");
        }
        assert!(SplitParams { fraction: 0.95, ..Default::default() }.check().is_err());
        assert!(SplitParams { block_secs: 0.0, ..Default::default() }.check().is_err());
        assert!(SplitParams { block_secs: f64::NAN, ..Default::default() }.check().is_err());
        assert!(SplitParams::default().check().is_ok());
    }

    /// The block length is in seconds: the same split at 60 and 250 frames/s.
    #[test]
    fn blocks_are_in_seconds() {
        let at = |rate: f64| {
            let t = takes(&[("a", 1, (3.0 * rate) as usize), ("b", 1, (3.0 * rate) as usize), ("c", 1, (3.0 * rate) as usize)]);
            let s = SplitParams::default().split(&t, rate);
            let first = s.val.iter().position(|v| *v).unwrap() as f64 / rate;
            let len = s.val.iter().skip_while(|v| !**v).take_while(|v| **v).count() as f64 / rate;
            (first, len)
        };
        assert_eq!(at(60.0), at(250.0));
        assert_eq!(at(60.0).1, 1.0);
    }
}

/// The rows of `m` whose mask entry is `want`, in order.
pub fn select_rows(m: &nalgebra::DMatrix<f64>, mask: &[bool], want: bool) -> nalgebra::DMatrix<f64> {
    let rows: Vec<usize> = mask.iter().enumerate().filter(|(_, v)| **v == want).map(|(i, _)| i).collect();
    m.select_rows(rows.iter())
}
