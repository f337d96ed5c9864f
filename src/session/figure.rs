//! The data of the paper's Figure 2, computed without drawing: which
//! trajectories the panel shows by default (one per scoring region, on the
//! vertical axis found in the data, see [`default_columns`]), the title with
//! every estimator's r, y ranges, and the thinning of a trajectory to what
//! a plot of some pixels can show ([`trace_segments`]). `ui::figure` draws
//! it with egui; `talkface figure` renders that headlessly.

use nalgebra::DMatrix;

use super::UtteranceView;

/// An r value as Table 3 prints it, "—" when there is none.
pub fn r_text(r: Option<f64>) -> String {
    match r {
        Some(r) => format!("{r:.3}"),
        None => "—".to_string(),
    }
}

/// The region a column is scored in (first match), if any.
pub fn region_of(view: &UtteranceView, col: usize) -> Option<&str> {
    view.regions.iter().find(|r| r.columns.contains(&col)).map(|r| r.name.as_str())
}

/// Variance of the finite values of column `c` of `m`.
fn column_variance(m: &DMatrix<f64>, c: usize) -> Option<f64> {
    let v: Vec<f64> = m.column(c).iter().copied().filter(|x| x.is_finite()).collect();
    if v.len() < 2 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    Some(v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64)
}

/// The data the default columns are chosen on: measured, else the first estimate.
fn choice_data(view: &UtteranceView) -> Option<&DMatrix<f64>> {
    view.measured.as_ref().or_else(|| view.estimates.first().map(|e| &e.data))
}

/// The axis suffix (`_x`, `_y`, `_z`) of a marker column.
fn axis_of(name: &str) -> Option<&str> {
    ["_x", "_y", "_z"].into_iter().find(|a| name.ends_with(a))
}

/// The vertical axis: the suffix along which the chin markers (the
/// region named `chin`, else all markers) move most in total.
pub fn vertical_axis(view: &UtteranceView) -> Option<&'static str> {
    let data = choice_data(view)?;
    let chin: Vec<usize> = view.regions.iter().find(|r| r.name == "chin").map(|r| r.columns.clone()).unwrap_or_default();
    let pool: Vec<usize> = if chin.iter().any(|&c| axis_of(&view.columns[c]).is_some()) { chin } else { (0..view.columns.len()).collect() };
    let mut best: Option<(&'static str, f64)> = None;
    for axis in ["_y", "_z", "_x"] {
        let total: f64 = pool
            .iter()
            .filter(|&&c| c < data.ncols() && view.columns[c].ends_with(axis))
            .filter_map(|&c| column_variance(data, c))
            .sum();
        if total > 0.0 && best.is_none_or(|(_, b)| total > b) {
            best = Some((axis, total));
        }
    }
    best.map(|(a, _)| a)
}

/// The column of one marker (its `columns`) to show: the one on `axis`,
/// else the one that moves most.
fn pick_coordinate(view: &UtteranceView, columns: &[usize], axis: Option<&str>) -> Option<usize> {
    if let Some(a) = axis {
        if let Some(&c) = columns.iter().find(|&&c| view.columns[c].ends_with(a)) {
            return Some(c);
        }
    }
    let data = choice_data(view);
    let var = |c: usize| data.filter(|d| c < d.ncols()).and_then(|d| column_variance(d, c)).unwrap_or(0.0);
    columns.iter().copied().fold(None, |best: Option<usize>, c| match best {
        Some(b) if var(b) >= var(c) => Some(b),
        _ => Some(c),
    })
}

/// The default trajectories of the panel (see the module docs).
pub fn default_columns(view: &UtteranceView) -> Vec<usize> {
    let source_of = |col: usize| view.sources.iter().find(|s| s.columns.contains(&col));
    let axis = vertical_axis(view);
    let mut out = Vec::new();
    if view.regions.is_empty() {
        for s in view.sources.iter().take(5) {
            if let Some(c) = pick_coordinate(view, &s.columns, axis) {
                out.push(c);
            }
        }
    } else {
        for r in &view.regions {
            let Some(&first) = r.columns.first() else { continue };
            let cols = source_of(first).map(|s| s.columns.clone()).unwrap_or_else(|| vec![first]);
            if let Some(c) = pick_coordinate(view, &cols, axis) {
                if !out.contains(&c) {
                    out.push(c);
                }
            }
        }
    }
    if out.is_empty() && !view.columns.is_empty() {
        out.push(0);
    }
    out
}

/// "spk1_s01_t3 · speaker spk1 · test take — global r: neural 0.912, linear 0.845".
pub fn figure_title(view: &UtteranceView) -> String {
    let mut s = view.id.clone();
    if let Some(sp) = &view.speaker {
        s.push_str(&format!(" · speaker {sp}"));
    }
    match view.role {
        Some(crate::corpus::Role::Test) => s.push_str(" · held-out (test) take"),
        Some(crate::corpus::Role::Train) => s.push_str(" · training take"),
        None => {}
    }
    let rs: Vec<String> = view
        .estimates
        .iter()
        .map(|e| format!("{} {}", e.estimator.name(), r_text(e.score.as_ref().and_then(|s| s.global))))
        .collect();
    if !rs.is_empty() {
        s.push_str(&format!(" — global r: {}", rs.join(", ")));
    }
    s
}

/// The points of one trajectory inside `[t0, t1]` (and one either side),
/// split at missing values, thinned to at most 4 points per pixel column
/// (first, min, max, last) when denser than that.
pub fn trace_segments(times: &[f64], value: impl Fn(usize) -> f64, t0: f64, t1: f64, pixels: usize) -> Vec<Vec<[f64; 2]>> {
    let n = times.len();
    let i0 = times.partition_point(|&t| t < t0).saturating_sub(1);
    let i1 = (times.partition_point(|&t| t <= t1) + 1).min(n);
    let mut segments: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut current: Vec<[f64; 2]> = Vec::new();
    let thin = pixels > 0 && i1.saturating_sub(i0) > 4 * pixels;
    // Thinning state: column and the indices of first, min, max, last.
    let mut bucket: Option<(i64, [usize; 4])> = None;
    let flush = |bucket: &mut Option<(i64, [usize; 4])>, current: &mut Vec<[f64; 2]>| {
        if let Some((_, mut idx)) = bucket.take() {
            idx.sort_unstable();
            let mut last = usize::MAX;
            for i in idx {
                if i != last {
                    current.push([times[i], value(i)]);
                    last = i;
                }
            }
        }
    };
    let scale = pixels as f64 / (t1 - t0).max(f64::MIN_POSITIVE);
    for (i, &t) in times.iter().enumerate().take(i1).skip(i0) {
        let y = value(i);
        if !y.is_finite() {
            flush(&mut bucket, &mut current);
            if !current.is_empty() {
                segments.push(std::mem::take(&mut current));
            }
            continue;
        }
        if !thin {
            current.push([t, y]);
            continue;
        }
        let col = ((t - t0) * scale).floor() as i64;
        match &mut bucket {
            Some((c, idx)) if *c == col => {
                if y < value(idx[1]) {
                    idx[1] = i;
                }
                if y > value(idx[2]) {
                    idx[2] = i;
                }
                idx[3] = i;
            }
            _ => {
                flush(&mut bucket, &mut current);
                bucket = Some((col, [i; 4]));
            }
        }
    }
    flush(&mut bucket, &mut current);
    if !current.is_empty() {
        segments.push(current);
    }
    segments
}

/// y range of the finite values of some columns over frames `[i0, i1)`, with a margin.
pub fn y_range(series: &[&DMatrix<f64>], col: usize, i0: usize, i1: usize) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for m in series {
        for r in i0..i1.min(m.nrows()) {
            let v = m[(r, col)];
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-6 * (1.0 + lo.abs().max(hi.abs())));
    (lo - 0.08 * span, hi + 0.08 * span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_split_at_gaps_and_thin_dense_series() {
        let times: Vec<f64> = (0..1000).map(|i| i as f64 / 100.0).collect();
        let v = |i: usize| if (300..310).contains(&i) { f64::NAN } else { (i as f64 * 0.37).sin() };
        let segs = trace_segments(&times, v, 0.0, 10.0, 2000);
        assert_eq!(segs.len(), 2);
        assert_eq!(segs[0].len(), 300);
        assert_eq!(segs[1].len(), 690);
        // Zoomed: only the visible frames and one either side.
        let segs = trace_segments(&times, v, 5.0, 6.0, 2000);
        assert_eq!(segs.len(), 1);
        assert_eq!(segs[0].first().unwrap()[0], 4.99);
        assert_eq!(segs[0].last().unwrap()[0], 6.01);
        // Thinned to at most 4 points per pixel, keeping each column's extremes.
        let segs = trace_segments(&times, |i| (i as f64 * 0.37).sin(), 0.0, 10.0, 50);
        let n: usize = segs.iter().map(|s| s.len()).sum();
        assert!(n <= 4 * 51 && n >= 2 * 50, "{n}");
        let max = segs.iter().flatten().map(|p| p[1]).fold(f64::MIN, f64::max);
        let true_max = (0..1000).map(|i| (i as f64 * 0.37).sin()).fold(f64::MIN, f64::max);
        assert_eq!(max, true_max);
        assert!(segs.iter().flatten().collect::<Vec<_>>().windows(2).all(|w| w[0][0] < w[1][0]));
    }
}
