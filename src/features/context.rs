//! Acoustic context: stacking each frame with its ±k neighbours.
//!
//! For a frames × dims matrix x (one utterance), [`stack`] returns the
//! frames × (2k + 1)·dims matrix whose row t is
//! [x_(t−k), x_(t−k+1), …, x_t, …, x_(t+k)] (blocks of `dims` columns,
//! oldest first, so block k is the frame itself), with frame indices
//! clamped to 0..frames−1: the first and last frames are replicated past
//! the ends of the utterance.
//!
//! **Look-ahead.** Row t uses frames t−k..t+k, so an estimator fed with it
//! needs k frames of future audio: k / rate seconds (plus half the analysis
//! frame, which every frame-wise estimator already needs) — at 60 frames/s,
//! k = 3 is 50 ms. [`look_ahead_secs`] gives it.
//!
//! Utterances must be stacked one by one (context never crosses an
//! utterance boundary); [`stack_utterances`] does that and concatenates.

use nalgebra::DMatrix;

/// Why context could not be stacked.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ContextError {
    /// The 2k + 1 frame window is longer than the utterance.
    #[error("a context of ±{k} frames ({window} frames) is longer than the utterance of {frames} frames")]
    TooLong {
        /// The context half-width.
        k: usize,
        /// The window, 2k + 1 frames.
        window: usize,
        /// The utterance's frame count.
        frames: usize,
        /// Which utterance (index into the list given), when several were.
        utterance: Option<usize>,
    },
}

/// Columns of the stacked matrix: (2k + 1) · dims.
pub fn stacked_dims(dims: usize, k: usize) -> usize {
    (2 * k + 1) * dims
}

/// Seconds of future audio a context of ±k frames at `frame_rate_hz` needs:
/// k / rate.
pub fn look_ahead_secs(k: usize, frame_rate_hz: f64) -> f64 {
    k as f64 / frame_rate_hz
}

/// Column names of the stacked matrix: `name@-k` … `name@+0` … `name@+k`,
/// block by block as in [`stack`].
pub fn stacked_names(names: &[String], k: usize) -> Vec<String> {
    let k = k as i64;
    (-k..=k).flat_map(|o| names.iter().map(move |n| format!("{n}@{o:+}"))).collect()
}

/// Row t of the result is [x_(t−k), …, x_t, …, x_(t+k)], indices clamped
/// (edge frames replicated). `k = 0` returns `x` unchanged. An utterance
/// shorter than the 2k + 1 frame window is an error
/// ([`ContextError::TooLong`]).
pub fn stack(x: &DMatrix<f64>, k: usize) -> Result<DMatrix<f64>, ContextError> {
    if k == 0 {
        return Ok(x.clone());
    }
    let (frames, dims) = x.shape();
    let window = 2 * k + 1;
    if frames < window {
        return Err(ContextError::TooLong { k, window, frames, utterance: None });
    }
    let mut out = DMatrix::zeros(frames, window * dims);
    // Column by column (the matrices are column-major): contiguous writes.
    for b in 0..window {
        for c in 0..dims {
            let (src, dst) = (x.column(c), &mut out.column_mut(b * dims + c));
            for t in 0..frames {
                dst[t] = src[(t + b).saturating_sub(k).min(frames - 1)];
            }
        }
    }
    Ok(out)
}

/// [`stack`] on each utterance, the results concatenated by rows (context
/// never crosses from one utterance into the next).
pub fn stack_utterances(utterances: &[DMatrix<f64>], k: usize) -> Result<DMatrix<f64>, ContextError> {
    let dims = utterances.first().map_or(0, |u| u.ncols());
    let total: usize = utterances.iter().map(|u| u.nrows()).sum();
    let mut out = DMatrix::zeros(total, stacked_dims(dims, k));
    let mut row = 0;
    for (i, u) in utterances.iter().enumerate() {
        assert_eq!(u.ncols(), dims, "utterance {i} has {} dims, the first has {dims}", u.ncols());
        let s = stack(u, k).map_err(|e| match e {
            ContextError::TooLong { k, window, frames, .. } => ContextError::TooLong { k, window, frames, utterance: Some(i) },
        })?;
        out.rows_mut(row, s.nrows()).copy_from(&s);
        row += s.nrows();
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k0_is_identity() {
        let x = DMatrix::from_fn(5, 3, |r, c| (r * 10 + c) as f64);
        assert_eq!(stack(&x, 0).unwrap(), x);
        // Even an empty or 1-frame utterance.
        let e = DMatrix::<f64>::zeros(0, 3);
        assert_eq!(stack(&e, 0).unwrap(), e);
    }

    #[test]
    fn rows_hold_past_present_future_with_edges_replicated() {
        let x = DMatrix::from_fn(6, 2, |r, c| (r * 10 + c) as f64);
        let s = stack(&x, 2).unwrap();
        assert_eq!(s.shape(), (6, 10));
        assert_eq!(stacked_dims(2, 2), 10);
        // Middle frame t = 3: frames 1, 2, 3, 4, 5.
        let row: Vec<f64> = s.row(3).iter().copied().collect();
        assert_eq!(row, vec![10.0, 11.0, 20.0, 21.0, 30.0, 31.0, 40.0, 41.0, 50.0, 51.0]);
        // t = 0: frames 0, 0, 0, 1, 2.
        let row: Vec<f64> = s.row(0).iter().copied().collect();
        assert_eq!(row, vec![0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 10.0, 11.0, 20.0, 21.0]);
        // t = 5: frames 3, 4, 5, 5, 5.
        let row: Vec<f64> = s.row(5).iter().copied().collect();
        assert_eq!(row, vec![30.0, 31.0, 40.0, 41.0, 50.0, 51.0, 50.0, 51.0, 50.0, 51.0]);
        // The centre block is the input.
        assert_eq!(s.columns(4, 2).into_owned(), x);
    }

    #[test]
    fn too_long_context_is_an_error_naming_k_and_frames() {
        let x = DMatrix::from_element(4, 2, 1.0);
        assert!(stack(&x, 1).is_ok());
        let e = stack(&x, 2).unwrap_err();
        assert_eq!(e, ContextError::TooLong { k: 2, window: 5, frames: 4, utterance: None });
        let msg = e.to_string();
        assert!(msg.contains("±2") && msg.contains("4 frames"), "{msg}");
        let e = stack_utterances(&[DMatrix::from_element(9, 2, 1.0), x], 2).unwrap_err();
        assert!(matches!(e, ContextError::TooLong { utterance: Some(1), .. }));
    }

    #[test]
    fn utterances_are_stacked_separately() {
        let a = DMatrix::from_fn(3, 1, |r, _| r as f64);
        let b = DMatrix::from_fn(4, 1, |r, _| 100.0 + r as f64);
        let s = stack_utterances(&[a.clone(), b.clone()], 1).unwrap();
        assert_eq!(s.shape(), (7, 3));
        // The last frame of a does not see b, the first of b does not see a.
        assert_eq!(s.row(2).iter().copied().collect::<Vec<_>>(), vec![1.0, 2.0, 2.0]);
        assert_eq!(s.row(3).iter().copied().collect::<Vec<_>>(), vec![100.0, 100.0, 101.0]);
        assert_eq!(s.rows(3, 4).into_owned(), stack(&b, 1).unwrap());
    }

    #[test]
    fn names_and_look_ahead() {
        let n = stacked_names(&["lsp1".into(), "lsp2".into()], 1);
        assert_eq!(n, vec!["lsp1@-1", "lsp2@-1", "lsp1@+0", "lsp2@+0", "lsp1@+1", "lsp2@+1"]);
        assert!((look_ahead_secs(3, 60.0) - 0.05).abs() < 1e-15);
        assert_eq!(look_ahead_secs(0, 60.0), 0.0);
    }
}
