//! Progress and cancellation of a training run, for a display on another
//! thread (the viewer's training panel).
//!
//! Training tells a [`Progress`] sink what it does: a stage of a long run
//! (a speaker), the [`Step`]s of one model (features, PCA, linear map, the
//! K nets) and every LM epoch of every net; it asks the sink
//! [`Progress::cancelled`] between epochs, before each net, between
//! estimators and between utterances of the front end, and stops with
//! [`ModelError::Cancelled`](super::ModelError::Cancelled) once it says yes.
//! [`Watch`] is such a sink: it keeps the latest of all this behind a mutex
//! for another thread to read as a [`Status`] (a line of text and the
//! fraction done), and holds the cancel flag.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use super::Estimator;
use super::neural::{Progress, TrainReport};

/// A step of one model's training.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// The front end: `done` of the speaker's `total` utterances analysed.
    Features { done: usize, total: usize },
    /// PCA of the training face vectors.
    Pca,
    /// The linear map.
    Linear,
    /// The K nets start, each at most `epochs` LM epochs.
    Nets { nets: usize, epochs: usize },
    /// An estimator beyond the paper's two.
    Extra(Estimator),
}

/// What a [`Watch`] has seen, as a display shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// "speaker spk1 (1 of 2): nets: 2 of 6 done, net 3 at epoch 14 of at most 100".
    pub text: String,
    /// Of the whole run (every stage), 0 to 1.
    pub fraction: f64,
}

#[derive(Debug, Default)]
struct Seen {
    stage: String,
    stage_done: usize,
    stage_total: usize,
    step: Option<Step>,
    /// LM epochs each net has run so far.
    net_epochs: Vec<usize>,
    net_done: Vec<bool>,
    epoch_cap: usize,
}

/// Shares of one model's training time given to its steps (the nets take
/// nearly all of it; the front end most of the rest).
const FEATURES_SHARE: f64 = 0.2;
const NETS_START: f64 = 0.25;

impl Seen {
    /// Fraction of the current model done.
    fn within(&self) -> f64 {
        match self.step {
            None => 0.0,
            Some(Step::Features { done, total }) => FEATURES_SHARE * done as f64 / total.max(1) as f64,
            Some(Step::Pca) => FEATURES_SHARE,
            Some(Step::Linear) => FEATURES_SHARE + 0.02,
            Some(Step::Nets { .. }) => {
                let k = self.net_epochs.len().max(1) as f64;
                let cap = self.epoch_cap.max(1) as f64;
                let nets: f64 = self
                    .net_epochs
                    .iter()
                    .zip(&self.net_done)
                    .map(|(&e, &d)| if d { 1.0 } else { (e as f64 / cap).min(1.0) })
                    .sum();
                NETS_START + (1.0 - NETS_START) * nets / k
            }
            Some(Step::Extra(_)) => 1.0,
        }
    }

    fn step_text(&self) -> String {
        match self.step {
            None => "starting".into(),
            Some(Step::Features { done, total }) => format!("features: {done} of {total} utterances"),
            Some(Step::Pca) => "PCA of the face vectors".into(),
            Some(Step::Linear) => "linear map".into(),
            Some(Step::Nets { nets, epochs }) => {
                let done = self.net_done.iter().filter(|d| **d).count();
                match self.net_done.iter().position(|d| !d) {
                    Some(k) => format!(
                        "nets: {done} of {nets} done, net {} at epoch {} of at most {epochs}",
                        k + 1,
                        self.net_epochs[k]
                    ),
                    None => format!("nets: {done} of {nets} done"),
                }
            }
            Some(Step::Extra(e)) => format!("{} estimator", e.name()),
        }
    }
}

/// A [`Progress`] sink that another thread reads ([`Watch::status`]) and
/// cancels ([`Watch::cancel`]).
#[derive(Debug, Default)]
pub struct Watch {
    cancel: AtomicBool,
    seen: Mutex<Seen>,
}

impl Watch {
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the training that reports here to stop.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::SeqCst);
    }

    /// The latest stage, step and fraction.
    pub fn status(&self) -> Status {
        let seen = self.seen.lock().unwrap_or_else(|e| e.into_inner());
        let within = seen.within();
        let fraction = if seen.stage_total > 0 { (seen.stage_done as f64 + within) / seen.stage_total as f64 } else { within };
        let text = if seen.stage.is_empty() { seen.step_text() } else { format!("{}: {}", seen.stage, seen.step_text()) };
        Status { text, fraction: fraction.clamp(0.0, 1.0) }
    }

    fn with(&self, f: impl FnOnce(&mut Seen)) {
        f(&mut self.seen.lock().unwrap_or_else(|e| e.into_inner()));
    }
}

impl Progress for Watch {
    fn epoch(&self, net: usize, epoch: usize, _train_mse: f64, _mu: f64) {
        self.with(|s| {
            if let Some(e) = s.net_epochs.get_mut(net) {
                *e = epoch;
            }
        });
    }

    fn done(&self, net: usize, _report: &TrainReport) {
        self.with(|s| {
            if let Some(d) = s.net_done.get_mut(net) {
                *d = true;
            }
        });
    }

    fn stage(&self, what: &str, done: usize, total: usize) {
        self.with(|s| {
            s.stage = if total > 1 { format!("{what} ({} of {total})", done + 1) } else { what.to_string() };
            s.stage_done = done;
            s.stage_total = total;
            s.step = None;
        });
    }

    fn step(&self, step: Step) {
        self.with(|s| {
            if let Step::Nets { nets, epochs } = step {
                s.net_epochs = vec![0; nets];
                s.net_done = vec![false; nets];
                s.epoch_cap = epochs;
            }
            s.step = Some(step);
        });
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::neural::StopReason;

    fn report() -> TrainReport {
        TrainReport { epochs: 3, best_epoch: 2, stop: StopReason::ValidationStop, train_mse: 0.1, val_mse: Some(0.2) }
    }

    #[test]
    fn status_follows_stages_steps_and_nets() {
        let w = Watch::new();
        assert_eq!(w.status().fraction, 0.0);
        w.stage("speaker a", 1, 2);
        w.step(Step::Features { done: 3, total: 6 });
        let s = w.status();
        assert_eq!(s.text, "speaker a (2 of 2): features: 3 of 6 utterances");
        assert!((s.fraction - (1.0 + 0.1) / 2.0).abs() < 1e-12, "{}", s.fraction);
        w.step(Step::Nets { nets: 2, epochs: 100 });
        w.epoch(0, 50, 0.0, 0.0);
        w.epoch(1, 10, 0.0, 0.0);
        w.done(1, &report());
        let s = w.status();
        assert_eq!(s.text, "speaker a (2 of 2): nets: 1 of 2 done, net 1 at epoch 50 of at most 100");
        // Net 0 half-way, net 1 done: 0.25 + 0.75 · 0.75 of the second of two models.
        assert!((s.fraction - (1.0 + 0.25 + 0.75 * 0.75) / 2.0).abs() < 1e-12, "{}", s.fraction);
        w.done(0, &report());
        assert!((w.status().fraction - 1.0).abs() < 1e-12);
        assert!(!w.cancelled());
        w.cancel();
        assert!(w.cancelled());
    }
}
