//! The feature study: a grid of feature sets × estimators × context sizes
//! under the paper's protocol (per speaker: train on the training takes,
//! score the held-out take of each sentence), in one run.
//!
//! For each feature set the speaker's utterances are analysed once and the
//! PCA of the training frames fitted once (it does not depend on the
//! features); then every estimator of the grid is fitted on the same
//! training frames, its estimates on the held-out takes recovered
//! (x = U p + mean), smoothed like the paper's (8 Hz by default) and scored.
//! The paper's estimators are frame-wise and appear once per feature set
//! (context 0, the paper's rows); the ridge map and the MLP appear once per
//! context size; the TCN once (its context is its receptive field, reported
//! as its half-width). Training time is wall-clock time of the fit alone.
//! Nothing here looks at a held-out take before scoring it.

use std::time::Instant;

use crate::corpus::{Corpus, HoldOut, Role};
use crate::eval::{self, EstimatorResult, Report, UtteranceScore};
use crate::features::FeatureConfig;
use crate::model::{Estimator, Fitted, ModelError, Pca, Progress, TrainParams};
use crate::corpus::textgrid::Tier;
use crate::eval::labels::{Alphabet, ClassPool, ClassScore, LabelSpec};
use crate::pipeline::{self, PipelineError, SpeakerData};

/// What to try.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyGrid {
    /// Feature-set labels ([`FeatureConfig::with_label`]): `lsp`, `mfcc+d`, ...
    pub feature_sets: Vec<String>,
    pub estimators: Vec<Estimator>,
    /// Context sizes ±k of the estimators that stack context.
    pub contexts: Vec<usize>,
    /// Also score every row by label class (`study --by-label TIER`).
    pub by_label: Option<LabelSpec>,
}

impl StudyGrid {
    /// The (estimator, context) pairs of one feature set, in table order.
    pub fn combos(&self) -> Vec<(Estimator, usize)> {
        let mut v = Vec::new();
        for &e in &self.estimators {
            if e.uses_context() {
                v.extend(self.contexts.iter().map(|&k| (e, k)));
            } else if !v.contains(&(e, 0)) {
                v.push((e, 0));
            }
        }
        v
    }

    /// Checks the grid before any work.
    pub fn check(&self, base: &FeatureConfig) -> Result<(), ModelError> {
        if self.feature_sets.is_empty() || self.estimators.is_empty() {
            return Err(ModelError::Params("the study needs at least one feature set and one estimator".into()));
        }
        for label in &self.feature_sets {
            base.with_label(label).and_then(|c| c.validate().map(|_| c)).map_err(|e| ModelError::Params(e.to_string()))?;
        }
        if self.estimators.iter().any(|e| e.uses_context()) && self.contexts.is_empty() {
            return Err(ModelError::Params("ridge and mlp need at least one context size".into()));
        }
        if let Some(k) = self.contexts.iter().find(|&&k| k > 60) {
            return Err(ModelError::Params(format!("context ±{k} frames: at most ±60")));
        }
        Ok(())
    }
}

/// One row of the study: a speaker's estimator on one feature set and context.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    pub features: String,
    /// ±k frames the estimator sees (for the TCN, its receptive half-width).
    pub context: usize,
    pub train_secs: f64,
    pub result: EstimatorResult,
    /// Why the estimator could not be fitted (too few training frames for
    /// its weights, say): the row has no scores.
    pub skipped: Option<String>,
    /// With [`StudyGrid::by_label`]: the held-out scores by label class.
    pub by_label: Vec<ClassScore>,
}

/// All the rows, in grid order (speaker, feature set, estimator, context).
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    pub corpus: String,
    pub frame_rate_hz: f64,
    pub rows: Vec<StudyRow>,
}

/// Runs the grid on every speaker with a held-out take. `on_row` is called
/// as each row is done (for progress output).
pub fn run(
    corpus: &Corpus,
    base: &FeatureConfig,
    params: &TrainParams,
    grid: &StudyGrid,
    hold_out: HoldOut,
    progress: &dyn Progress,
    on_row: &mut dyn FnMut(&StudyRow),
) -> Result<(Study, Vec<String>), PipelineError> {
    params.check()?;
    grid.check(base)?;
    let roles = corpus.split(hold_out);
    let mut warnings = Vec::new();
    let mut rows = Vec::new();
    let combos = grid.combos();
    for speaker in corpus.speakers() {
        let has_test = corpus.utterances.iter().zip(&roles).any(|(u, r)| u.speaker == speaker && *r == Role::Test);
        if !has_test {
            warnings.push(format!("speaker {speaker}: no held-out take (every sentence has one take): skipped"));
            continue;
        }
        for label in &grid.feature_sets {
            let config = base.with_label(label).map_err(|e| ModelError::Params(e.to_string()))?;
            let data = SpeakerData::load(corpus, &speaker, &config, hold_out)?;
            if label == &grid.feature_sets[0] {
                warnings.extend(data.warnings.iter().cloned());
            }
            check_context_fits(&speaker, &data, &combos)?;
            let tiers = match &grid.by_label {
                Some(spec) => Some(pipeline::held_out_tiers(&data, corpus, &spec.tier, spec.alphabet)?),
                None => None,
            };
            let labels = grid.by_label.as_ref().zip(tiers.as_ref()).map(|(spec, (t, a))| Labels { tiers: t, spec, alphabet: *a });
            let set = data.train_set()?;
            let pca = params.pca.fit(&set.targets).map_err(|e| speaker_error(&speaker, e))?;
            let split = params.split_of(&set).map_err(|e| speaker_error(&speaker, e))?;
            if let Some(note) = &split.note {
                warnings.push(format!("speaker {speaker}: {note}"));
            }
            for (ci, &(est, k)) in combos.iter().enumerate() {
                progress.stage(&format!("speaker {speaker}, {label}: {} ±{k}", est.name()), ci, combos.len());
                let p = TrainParams { context: k, ..params.clone() };
                let t0 = Instant::now();
                let context = est.context_frames(&p);
                let fitted = match p.fit_estimator(est, &set, &pca, &split, progress) {
                    Ok(f) => f,
                    // Too little data for this estimator: a row without
                    // scores, and the grid goes on.
                    Err(ModelError::Data(why)) => {
                        warnings.push(format!("speaker {speaker}: {label} {} ±{context} not fitted: {why}", est.name()));
                        let result = EstimatorResult::new(&speaker, est, pca.k, pca.variance_explained, &data.meta.regions, Vec::new());
                        let row = StudyRow { features: label.clone(), context, train_secs: 0.0, result, skipped: Some(why), by_label: Vec::new() };
                        on_row(&row);
                        rows.push(row);
                        continue;
                    }
                    Err(e) => return Err(speaker_error(&speaker, e)),
                };
                let train_secs = t0.elapsed().as_secs_f64();
                let (scores, by_label) = score_held_out(&speaker, &data, &fitted, &pca, k, params, config.frame_rate_hz, labels.as_ref())?;
                let row = StudyRow {
                    features: label.clone(),
                    context,
                    train_secs,
                    result: EstimatorResult::new(&speaker, est, pca.k, pca.variance_explained, &data.meta.regions, scores),
                    skipped: None,
                    by_label,
                };
                on_row(&row);
                rows.push(row);
            }
        }
    }
    if rows.is_empty() {
        return Err(PipelineError::Data(format!(
            "{}: no speaker has a held-out take, so there is nothing to score",
            corpus.manifest_path.display()
        )));
    }
    Ok((Study { corpus: corpus.name.clone(), frame_rate_hz: base.frame_rate_hz, rows }, warnings))
}

/// Every utterance of the speaker is at least as long as the widest
/// context of the grid (±k frames: 2k + 1 frames).
fn check_context_fits(speaker: &str, data: &SpeakerData, combos: &[(Estimator, usize)]) -> Result<(), PipelineError> {
    let max_k = combos.iter().filter(|(e, _)| e.uses_context()).map(|&(_, k)| k).max().unwrap_or(0);
    match data.utterances.iter().find(|u| u.inputs.nrows() < 2 * max_k + 1) {
        Some(u) => Err(PipelineError::Data(format!(
            "speaker {speaker}: a context of ±{max_k} frames ({} frames) is longer than the utterance {} of {} frames",
            2 * max_k + 1,
            u.id,
            u.inputs.nrows()
        ))),
        None => Ok(()),
    }
}

/// The held-out takes' label tiers of one speaker, for by-label scores.
struct Labels<'a> {
    tiers: &'a [(String, Tier)],
    spec: &'a LabelSpec,
    alphabet: Alphabet,
}

/// The fitted estimator's scores on the speaker's held-out takes: predict,
/// recover (x = U p + mu), smooth, score (the paper's protocol); with
/// `labels`, also by label class.
#[allow(clippy::too_many_arguments)]
fn score_held_out(
    speaker: &str,
    data: &SpeakerData,
    fitted: &Fitted,
    pca: &Pca,
    context_k: usize,
    params: &TrainParams,
    frame_rate_hz: f64,
    labels: Option<&Labels>,
) -> Result<(Vec<UtteranceScore>, Vec<ClassScore>), PipelineError> {
    let mut scores = Vec::new();
    let mut pool = ClassPool::default();
    for u in data.test_utterances() {
        let coefs = fitted
            .predict(&u.inputs, context_k)
            .map_err(|e| PipelineError::Data(format!("speaker {speaker}, held-out take {}: {e}", u.id)))?;
        let mut x = pca.reconstruct(&coefs);
        pipeline::smooth(&mut x, &params.smoothing, frame_rate_hz)?;
        scores.push(eval::score_utterance(&u.id, &u.measured, &x, &data.meta.regions));
        if let Some((l, (_, tier))) = labels.and_then(|l| l.tiers.iter().find(|(id, _)| id == &u.id).map(|t| (l, t))) {
            pool.add(tier, &u.times_s, &u.measured, &x, &l.spec.classes, l.alphabet);
        }
    }
    let by_label = labels.map(|l| pool.scores(&l.spec.classes.order)).unwrap_or_default();
    Ok((scores, by_label))
}

fn speaker_error(speaker: &str, e: ModelError) -> PipelineError {
    match e {
        ModelError::Data(m) => PipelineError::Data(format!("speaker {speaker}: {m}")),
        other => other.into(),
    }
}

impl Study {
    fn report(&self) -> Report {
        Report::new(&self.corpus, self.rows.iter().map(|r| r.result.clone()).collect())
    }

    /// The best row by mean global r (the first of equals).
    pub fn best(&self) -> Option<&StudyRow> {
        self.best_where(|_| true)
    }

    /// [`Self::best`] among the rows `keep` accepts.
    fn best_where(&self, keep: impl Fn(&StudyRow) -> bool) -> Option<&StudyRow> {
        self.rows.iter().filter(|r| r.result.global.is_some() && keep(r)).fold(None, |best: Option<&StudyRow>, r| match best {
            Some(b) if b.result.global.unwrap().mean >= r.result.global.unwrap().mean => Some(b),
            _ => Some(r),
        })
    }

    /// With `--by-label`: per speaker, the class table of the paper's
    /// neural row (LSP) beside the speaker's row with the best mean global r
    /// (picked on the held-out takes, like the table's best row).
    pub fn by_label_table(&self, units: &str) -> String {
        let mut out = String::new();
        let mut speakers: Vec<&str> = self.rows.iter().map(|r| r.result.speaker.as_str()).collect();
        speakers.dedup();
        for sp in speakers {
            let best = self.best_where(|r| r.result.speaker == sp);
            let mut shown: Vec<&StudyRow> = self.paper_neural(sp).into_iter().chain(best).filter(|r| !r.by_label.is_empty()).collect();
            shown.dedup_by(|a, b| std::ptr::eq(*a, *b));
            let columns: Vec<(String, &[ClassScore])> =
                shown.iter().map(|r| (format!("{} {} ±{}", r.features, r.result.estimator.name(), r.context), &r.by_label[..])).collect();
            if !columns.is_empty() {
                out.push_str(&format!("\nby label, speaker {sp}:\n{}", crate::eval::labels::class_table(&columns, units)));
            }
        }
        out
    }

    /// The paper's neural row on the paper's features (LSP), if in the grid.
    pub fn paper_neural(&self, speaker: &str) -> Option<&StudyRow> {
        self.rows.iter().find(|r| r.result.speaker == speaker && r.result.estimator == Estimator::Neural && r.features == "lsp")
    }

    /// The row against its speaker's paper neural row (LSP), paired over
    /// the held-out takes both scored: None for that row itself, without it,
    /// or without a take in common.
    pub fn vs_paper_neural(&self, row: &StudyRow) -> Option<crate::eval::stats::Paired> {
        let paper = self.paper_neural(&row.result.speaker)?;
        if std::ptr::eq(paper, row) {
            return None;
        }
        let (a, b) = eval::paired_globals(&row.result, &paper.result);
        crate::eval::stats::paired(&a, &b)
    }

    /// One table: speaker, features, estimator, context, K, takes, train
    /// seconds, then Global and the regions (mean (s.d.) over held-out
    /// takes), and the row against the paper's neural row, paired.
    pub fn table(&self) -> String {
        let report = self.report();
        let regions = report.region_names();
        let mut header: Vec<String> =
            ["speaker", "features", "estimator", "context", "K", "takes", "train s", "Global"].map(String::from).to_vec();
        header.extend(regions.iter().cloned());
        header.push("vs paper neural: diff [95% CI], Wilcoxon p".into());
        let mut rows = vec![header];
        for r in &self.rows {
            let e = &r.result;
            // `*`: the receptive half-width of an estimator without stacked context.
            let context = match e.estimator.uses_context() {
                true => format!("±{}", r.context),
                false if r.context > 0 => format!("±{}*", r.context),
                false => "0".into(),
            };
            let mut row = vec![
                e.speaker.clone(),
                r.features.clone(),
                e.estimator.name().to_string(),
                context,
                e.k.to_string(),
                e.utterances.len().to_string(),
                format!("{:.1}", r.train_secs),
                if r.skipped.is_some() { "not fitted".into() } else { eval::cell(&e.global) },
            ];
            for name in &regions {
                row.push(e.regions.iter().find(|(n, _)| n == name).map(|(_, s)| eval::cell(s)).unwrap_or_else(|| "—".into()));
            }
            let is_paper = self.paper_neural(&e.speaker).is_some_and(|p| std::ptr::eq(p, r));
            row.push(if is_paper { "(the paper's row)".into() } else { eval::comparison_cell(&self.vs_paper_neural(r)) });
            rows.push(row);
        }
        let mut out = format!(
            "Pearson r, mean (s.d.) over held-out takes — corpus {}; context in frames at {} Hz (* the TCN's receptive half-width)\n",
            self.corpus, self.frame_rate_hz
        );
        out.push_str(&eval::format_table(&rows, 4));
        if let Some(best) = self.best() {
            let g = best.result.global.unwrap();
            out.push_str(&format!(
                "best: {} {} context {} — global r {:.3}",
                best.features,
                best.result.estimator.name(),
                best.context,
                g.mean
            ));
            if let Some(paper) = self.paper_neural(&best.result.speaker).and_then(|p| p.result.global) {
                out.push_str(&format!(" vs the paper's neural on LSP {:.3} ({:+.3})", paper.mean, g.mean - paper.mean));
            }
            out.push('\n');
        }
        out
    }

    /// `eval --json`'s shape, each result also carrying `features`,
    /// `context` and `train_secs`.
    pub fn json(&self) -> serde_json::Value {
        let mut v = self.report().json();
        // The report's comparisons pair estimators within one speaker; a
        // study's rows are each paired with the paper's neural row instead.
        if let Some(obj) = v.as_object_mut() {
            obj.remove("comparisons");
        }
        if let Some(results) = v.get_mut("results").and_then(|r| r.as_array_mut()) {
            for (value, row) in results.iter_mut().zip(&self.rows) {
                if let Some(obj) = value.as_object_mut() {
                    obj.insert("features".into(), row.features.clone().into());
                    obj.insert("context".into(), row.context.into());
                    obj.insert("train_secs".into(), row.train_secs.into());
                    if let Some(p) = self.vs_paper_neural(row) {
                        obj.insert(
                            "vs_paper_neural".into(),
                            serde_json::json!({"n": p.n, "mean_diff": p.mean_diff, "ci95": p.ci95, "wilcoxon_p": p.wilcoxon_p}),
                        );
                    }
                    if let Some(why) = &row.skipped {
                        obj.insert("skipped".into(), why.clone().into());
                    }
                    if !row.by_label.is_empty() {
                        obj.insert("by_label".into(), serde_json::to_value(&row.by_label).unwrap_or_default());
                    }
                }
            }
        }
        if let Some(obj) = v.as_object_mut() {
            obj.insert("frame_rate_hz".into(), self.frame_rate_hz.into());
        }
        v
    }
}
