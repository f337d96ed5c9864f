//! Scores as the paper reports them (its Table 3): Pearson r between the
//! measured and estimated trajectory of every coordinate, averaged per
//! region and globally, then mean (s.d.) over the held-out takes.
//!
//! * A coordinate is scored on the frames where it was measured; with fewer
//!   than 3 such frames, or no variance in the measured or the estimated
//!   trajectory over them, it is skipped (and counted).
//! * Region r of an utterance = mean r of the region's scored coordinates;
//!   the global r = mean r of all scored coordinates. A region with no
//!   scored coordinate has no value for that utterance.
//! * Over the held-out takes: mean and sample standard deviation (n − 1) of
//!   the utterance values; the s.d. of a single take is reported as 0.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::model::{Estimator, RegionInfo};

/// Pearson correlation of two equally long series; None without variance.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len();
    if n < 3 || b.len() != n {
        return None;
    }
    let ma = a.iter().sum::<f64>() / n as f64;
    let mb = b.iter().sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    // "No variance": below rounding relative to the values' size.
    let tiny = |ss: f64, m: f64| ss <= 1e-24 * n as f64 * (1.0 + m * m);
    if tiny(saa, ma) || tiny(sbb, mb) {
        return None;
    }
    Some((sab / (saa.sqrt() * sbb.sqrt())).clamp(-1.0, 1.0))
}

/// Scores of one utterance by one estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct UtteranceScore {
    pub id: String,
    pub global: Option<f64>,
    /// In the order of the regions given.
    pub regions: Vec<(String, Option<f64>)>,
    /// r per face-vector column (None = skipped).
    pub columns: Vec<Option<f64>>,
    /// Coordinates skipped for no measured values or no variance.
    pub skipped: usize,
}

/// Scores `estimated` against `measured` (both frames × columns; NaN in
/// `measured` = not measured).
pub fn score_utterance(id: &str, measured: &DMatrix<f64>, estimated: &DMatrix<f64>, regions: &[RegionInfo]) -> UtteranceScore {
    assert_eq!(measured.shape(), estimated.shape());
    let mut columns = Vec::with_capacity(measured.ncols());
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for c in 0..measured.ncols() {
        a.clear();
        b.clear();
        for r in 0..measured.nrows() {
            let (m, e) = (measured[(r, c)], estimated[(r, c)]);
            if m.is_finite() && e.is_finite() {
                a.push(m);
                b.push(e);
            }
        }
        columns.push(pearson(&a, &b));
    }
    let mean = |it: &mut dyn Iterator<Item = f64>| {
        let (mut s, mut n) = (0.0, 0usize);
        for v in it {
            s += v;
            n += 1;
        }
        (n > 0).then(|| s / n as f64)
    };
    let global = mean(&mut columns.iter().flatten().copied());
    let regions = regions
        .iter()
        .map(|r| (r.name.clone(), mean(&mut r.columns.iter().filter_map(|&c| columns[c]))))
        .collect();
    let skipped = columns.iter().filter(|c| c.is_none()).count();
    UtteranceScore { id: id.to_string(), global, regions, columns, skipped }
}

/// Mean and sample s.d. (0 for a single value) of the values present.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub mean: f64,
    pub sd: f64,
    #[serde(skip)]
    pub n: usize,
}

pub fn summarise(values: impl IntoIterator<Item = f64>) -> Option<Summary> {
    let v: Vec<f64> = values.into_iter().collect();
    let n = v.len();
    if n == 0 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
    Some(Summary { mean, sd, n })
}

/// One row of Table 3: a speaker's estimator over its held-out takes.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorResult {
    pub speaker: String,
    pub estimator: Estimator,
    pub k: usize,
    pub variance_explained: f64,
    pub global: Option<Summary>,
    pub regions: Vec<(String, Option<Summary>)>,
    pub utterances: Vec<UtteranceScore>,
}

impl EstimatorResult {
    pub fn new(speaker: &str, estimator: Estimator, k: usize, variance_explained: f64, regions: &[RegionInfo], utterances: Vec<UtteranceScore>) -> Self {
        let global = summarise(utterances.iter().filter_map(|u| u.global));
        let regions = regions
            .iter()
            .enumerate()
            .map(|(i, r)| (r.name.clone(), summarise(utterances.iter().filter_map(|u| u.regions[i].1))))
            .collect();
        Self { speaker: speaker.to_string(), estimator, k, variance_explained, global, regions, utterances }
    }
}

/// A whole experiment's results.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub corpus: String,
    pub results: Vec<EstimatorResult>,
    /// The folds of a cross-validation (`eval --folds`), whose held-out
    /// takes `results` pools; empty for the paper's single split.
    pub folds: Vec<FoldDetail>,
}

/// One fold of a cross-validation: which takes it held out and how each
/// estimator scored on them.
#[derive(Debug, Clone, PartialEq)]
pub struct FoldDetail {
    pub speaker: String,
    /// From 1.
    pub fold: usize,
    pub held_out: Vec<String>,
    pub results: Vec<EstimatorResult>,
}

/// A paired comparison of two estimators of one speaker (or of every
/// speaker pooled, `speaker` = "all") over the held-out takes both scored.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub speaker: String,
    /// a − b.
    pub a: Estimator,
    pub b: Estimator,
    /// None with no take scored by both.
    pub stats: Option<crate::eval::stats::Paired>,
}

/// The per-take global r that `a` and `b` both have, paired by take id.
pub fn paired_globals(a: &EstimatorResult, b: &EstimatorResult) -> (Vec<f64>, Vec<f64>) {
    let mut out = (Vec::new(), Vec::new());
    for ua in &a.utterances {
        if let (Some(ga), Some(gb)) = (ua.global, b.utterances.iter().find(|ub| ub.id == ua.id).and_then(|ub| ub.global)) {
            out.0.push(ga);
            out.1.push(gb);
        }
    }
    out
}

/// "+0.085 [+0.061, +0.109], p = 0.0078 (n = 8)" or "—".
pub fn comparison_cell(s: &Option<crate::eval::stats::Paired>) -> String {
    match s {
        Some(p) => format!("{:+.3} [{:+.3}, {:+.3}], p = {} (n = {})", p.mean_diff, p.ci95[0], p.ci95[1], format_p(p.wilcoxon_p), p.n),
        None => "—".into(),
    }
}

/// A p-value with 2 significant digits (3 decimals from 0.01 up).
pub fn format_p(p: f64) -> String {
    if p >= 0.01 { format!("{p:.3}") } else { format!("{p:.2e}") }
}

/// A table cell: `mean (s.d.)` or — when there is nothing to score.
pub fn cell(s: &Option<Summary>) -> String {
    match s {
        Some(s) => format!("{:.3} ({:.3})", s.mean, s.sd),
        None => "—".to_string(),
    }
}

/// Aligned text columns: the first `left` columns left-aligned, the rest
/// right-aligned, a rule under the header row.
pub fn format_table(rows: &[Vec<String>], left: usize) -> String {
    let widths: Vec<usize> = (0..rows[0].len()).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    let mut out = String::new();
    for (i, row) in rows.iter().enumerate() {
        let line: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(c, v)| {
                let pad = widths[c] - v.chars().count();
                if c < left { format!("{v}{}", " ".repeat(pad)) } else { format!("{}{v}", " ".repeat(pad)) }
            })
            .collect();
        out.push_str(line.join("  ").trim_end());
        out.push('\n');
        if i == 0 {
            out.push_str(&"-".repeat(widths.iter().sum::<usize>() + 2 * (widths.len() - 1)));
            out.push('\n');
        }
    }
    out
}

impl Report {
    pub fn new(corpus: &str, results: Vec<EstimatorResult>) -> Report {
        Report { corpus: corpus.to_string(), results, folds: Vec::new() }
    }

    /// Neural − linear for each speaker, and (beyond the paper) every
    /// other estimator − neural; pooled over speakers too when there are
    /// several.
    pub fn comparisons(&self) -> Vec<Comparison> {
        let mut speakers: Vec<&str> = Vec::new();
        for r in &self.results {
            if !speakers.contains(&r.speaker.as_str()) {
                speakers.push(&r.speaker);
            }
        }
        let mut out = Vec::new();
        let mut pooled: Vec<(Estimator, Estimator, Vec<f64>, Vec<f64>)> = Vec::new();
        for sp in &speakers {
            let of = |e: Estimator| self.results.iter().find(|r| &r.speaker == sp && r.estimator == e);
            let mut pairs = vec![(Estimator::Neural, Estimator::Linear)];
            for r in self.results.iter().filter(|r| &r.speaker == sp && !Estimator::PAPER.contains(&r.estimator)) {
                pairs.push((r.estimator, Estimator::Neural));
            }
            for (a, b) in pairs {
                let (Some(ra), Some(rb)) = (of(a), of(b)) else { continue };
                let (va, vb) = paired_globals(ra, rb);
                out.push(Comparison { speaker: sp.to_string(), a, b, stats: crate::eval::stats::paired(&va, &vb) });
                match pooled.iter_mut().find(|p| p.0 == a && p.1 == b) {
                    Some(p) => {
                        p.2.extend(va);
                        p.3.extend(vb);
                    }
                    None => pooled.push((a, b, va, vb)),
                }
            }
        }
        if speakers.len() > 1 {
            for (a, b, va, vb) in pooled {
                out.push(Comparison { speaker: "all".into(), a, b, stats: crate::eval::stats::paired(&va, &vb) });
            }
        }
        out
    }

    /// The comparisons as text lines under Table 3.
    pub fn comparisons_table(&self) -> String {
        let comps = self.comparisons();
        if comps.is_empty() {
            return String::new();
        }
        let mut rows = vec![vec!["speaker".to_string(), "comparison".into(), "takes".into(), "mean diff".into(), "95% CI (bootstrap)".into(), "Wilcoxon p".into()]];
        for c in &comps {
            let name = format!("{} − {}", c.a.name(), c.b.name());
            match &c.stats {
                Some(p) => rows.push(vec![
                    c.speaker.clone(),
                    name,
                    p.n.to_string(),
                    format!("{:+.3}", p.mean_diff),
                    format!("[{:+.3}, {:+.3}]", p.ci95[0], p.ci95[1]),
                    format_p(p.wilcoxon_p),
                ]),
                None => rows.push(vec![c.speaker.clone(), name, "0".into(), "—".into(), "—".into(), "—".into()]),
            }
        }
        let mut out = String::from("\nPaired over the held-out takes (global r per take; a − b):\n");
        out.push_str(&format_table(&rows, 2));
        out
    }

    /// The regions of every result, in order of first appearance.
    pub fn region_names(&self) -> Vec<String> {
        let mut regions: Vec<String> = Vec::new();
        for r in &self.results {
            for (name, _) in &r.regions {
                if !regions.contains(name) {
                    regions.push(name.clone());
                }
            }
        }
        regions
    }

    /// Table 3 as text: rows speaker × estimator, columns Global then the regions.
    pub fn table(&self) -> String {
        let regions = self.region_names();
        let mut header = vec!["speaker".to_string(), "estimator".into(), "K".into(), "takes".into(), "Global".into()];
        header.extend(regions.iter().cloned());
        let mut rows = vec![header];
        for r in &self.results {
            let mut row = vec![
                r.speaker.clone(),
                r.estimator.name().to_string(),
                r.k.to_string(),
                r.utterances.len().to_string(),
                cell(&r.global),
            ];
            for name in &regions {
                row.push(r.regions.iter().find(|(n, _)| n == name).map(|(_, s)| cell(s)).unwrap_or_else(|| "—".into()));
            }
            rows.push(row);
        }
        let over = if self.folds.is_empty() {
            "held-out takes".to_string()
        } else {
            let speakers = self.folds.iter().map(|f| &f.speaker).collect::<std::collections::BTreeSet<_>>().len();
            format!("the held-out takes of {} folds (cross-validation by take, {} speaker(s))", self.folds.len(), speakers)
        };
        let mut out = format!("Pearson r, mean (s.d.) over {over} — corpus {}\n", self.corpus);
        out.push_str(&format_table(&rows, 2));
        out.push_str(&self.comparisons_table());
        out
    }

    /// The fixed JSON shape of `eval --json`.
    pub fn json(&self) -> serde_json::Value {
        use serde_json::{json, Map, Value};
        let summary = |s: &Option<Summary>| match s {
            Some(s) => json!({"mean": s.mean, "sd": s.sd}),
            None => json!({"mean": Value::Null, "sd": Value::Null}),
        };
        let results: Vec<Value> = self
            .results
            .iter()
            .map(|r| {
                let mut regions = Map::new();
                for (name, s) in &r.regions {
                    regions.insert(name.clone(), summary(s));
                }
                let utterances: Vec<Value> = r
                    .utterances
                    .iter()
                    .map(|u| {
                        let mut reg = Map::new();
                        for (name, v) in &u.regions {
                            reg.insert(name.clone(), json!(v));
                        }
                        json!({"id": u.id, "global": u.global, "regions": reg, "skipped_coordinates": u.skipped})
                    })
                    .collect();
                json!({
                    "speaker": r.speaker,
                    "estimator": r.estimator.name(),
                    "k": r.k,
                    "variance_explained": r.variance_explained,
                    "global": summary(&r.global),
                    "regions": regions,
                    "utterances": utterances,
                })
            })
            .collect();
        let paired = |p: &Option<crate::eval::stats::Paired>| match p {
            Some(p) => json!({"n": p.n, "mean_diff": p.mean_diff, "ci95": p.ci95, "wilcoxon_p": p.wilcoxon_p}),
            None => json!({"n": 0, "mean_diff": Value::Null, "ci95": Value::Null, "wilcoxon_p": Value::Null}),
        };
        let comparisons: Vec<Value> = self
            .comparisons()
            .iter()
            .map(|c| {
                let mut v = paired(&c.stats);
                v["speaker"] = json!(c.speaker);
                v["a"] = json!(c.a.name());
                v["b"] = json!(c.b.name());
                v
            })
            .collect();
        let mut out = json!({"corpus": self.corpus, "results": results, "comparisons": comparisons});
        if !self.folds.is_empty() {
            let folds: Vec<Value> = self
                .folds
                .iter()
                .map(|f| {
                    let res: Vec<Value> = f
                        .results
                        .iter()
                        .map(|r| {
                            let per_take: Vec<Value> = r.utterances.iter().map(|u| json!({"id": u.id, "global": u.global})).collect();
                            json!({"estimator": r.estimator.name(), "k": r.k, "variance_explained": r.variance_explained, "global": summary(&r.global), "utterances": per_take})
                        })
                        .collect();
                    json!({"speaker": f.speaker, "fold": f.fold, "held_out": f.held_out, "results": res})
                })
                .collect();
            out["folds"] = json!(folds);
        }
        out
    }
}

pub mod labels;
pub mod stats;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_known_values() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((pearson(&a, &[2.0, 4.0, 6.0, 8.0, 10.0]).unwrap() - 1.0).abs() < 1e-15);
        assert!((pearson(&a, &[5.0, 4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-15);
        // scipy.stats.pearsonr([1,2,3,4,5], [2,1,4,3,5]) = 0.8
        assert!((pearson(&a, &[2.0, 1.0, 4.0, 3.0, 5.0]).unwrap() - 0.8).abs() < 1e-15);
        assert_eq!(pearson(&a, &[3.0; 5]), None);
        assert_eq!(pearson(&[1.0, 2.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn regions_global_and_skips() {
        let n = 50;
        let measured = DMatrix::from_fn(n, 3, |r, c| match c {
            0 => r as f64,
            1 => if r < 10 { f64::NAN } else { (r as f64).sin() },
            _ => 7.0,
        });
        let estimated = DMatrix::from_fn(n, 3, |r, c| match c {
            0 => 2.0 * r as f64 + 1.0,
            1 => (r as f64).sin(),
            _ => r as f64,
        });
        let regions = vec![
            RegionInfo { name: "a".into(), columns: vec![0, 1] },
            RegionInfo { name: "b".into(), columns: vec![2] },
        ];
        let s = score_utterance("u", &measured, &estimated, &regions);
        assert_eq!(s.skipped, 1);
        assert!((s.global.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(s.regions[1].1, None);
        let r = EstimatorResult::new("S", Estimator::Linear, 2, 0.99, &regions, vec![s.clone(), s]);
        assert_eq!(r.global.unwrap().n, 2);
        assert!(r.regions[1].1.is_none());
        let report = Report::new("c", vec![r]);
        assert!(report.table().contains("1.000 (0.000)"));
        let j = report.json();
        assert_eq!(j["results"][0]["regions"]["b"]["mean"], serde_json::Value::Null);
        assert_eq!(j["results"][0]["estimator"], "linear");
    }
}
