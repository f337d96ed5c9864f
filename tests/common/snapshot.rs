//! Golden-image comparison for raw renders.
//!
//! Tolerance: the mean absolute difference over all RGB channels must stay
//! below `MEAN_TOL` (of 255) and the 99.5th percentile below `P995_TOL`.
//! Why not exact: lavapipe is deterministic for one Mesa/LLVM build, but
//! rasterisation of triangle edges and the MSAA resolve round differently
//! across Mesa versions and CPU vector widths, which moves a few edge pixels
//! by a few levels; a real change (a missing part, a moved marker, another
//! lighting) changes far more pixels by far more.
//!
//! `UPDATE_SNAPSHOTS=1` rewrites the goldens; a missing golden is written
//! and the test fails (so that it is looked at and committed). A failing
//! comparison writes NAME.new.png and NAME.diff.png beside the golden.
#![allow(dead_code)]

use std::path::PathBuf;

use talkface::image::Image;

pub const MEAN_TOL: f64 = 1.5;
pub const P995_TOL: f64 = 40.0;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots")
}

/// Differences per channel (RGB), the diff image, mean and 99.5th percentile.
pub fn compare(a: &Image, b: &Image) -> Option<(f64, f64, Image)> {
    if a.width != b.width || a.height != b.height {
        return None;
    }
    let mut diffs: Vec<u8> = Vec::with_capacity(a.rgba.len() / 4 * 3);
    let mut diff_img = Vec::with_capacity(a.rgba.len());
    for (pa, pb) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
        let mut m = 0u8;
        for c in 0..3 {
            let d = pa[c].abs_diff(pb[c]);
            diffs.push(d);
            m = m.max(d);
        }
        let v = (m as u32 * 4).min(255) as u8;
        diff_img.extend_from_slice(&[v, 0, 255 - v, 255]);
    }
    let mean = diffs.iter().map(|&d| d as f64).sum::<f64>() / diffs.len() as f64;
    let mut sorted = diffs;
    sorted.sort_unstable();
    let p995 = sorted[((sorted.len() as f64 * 0.995) as usize).min(sorted.len() - 1)] as f64;
    Some((mean, p995, Image { width: a.width, height: a.height, rgba: diff_img }))
}

/// Compares `image` with tests/snapshots/NAME.png (see the module docs).
pub fn check(name: &str, image: &Image) {
    let golden = dir().join(format!("{name}.png"));
    let update = std::env::var("UPDATE_SNAPSHOTS").is_ok_and(|v| v == "1");
    if update || !golden.exists() {
        std::fs::create_dir_all(dir()).unwrap();
        image.write_png(&golden).unwrap();
        if !update {
            panic!("{name}: no golden image; wrote {} — look at it, then commit it", golden.display());
        }
        return;
    }
    let want = Image::read_png(&golden).unwrap();
    let new = dir().join(format!("{name}.new.png"));
    let diff = dir().join(format!("{name}.diff.png"));
    match compare(image, &want) {
        None => {
            image.write_png(&new).unwrap();
            panic!("{name}: size {}×{} differs from the golden's {}×{}", image.width, image.height, want.width, want.height);
        }
        Some((mean, p995, d)) => {
            if mean > MEAN_TOL || p995 > P995_TOL {
                image.write_png(&new).unwrap();
                d.write_png(&diff).unwrap();
                panic!(
                    "{name}: differs from {} (mean {mean:.2} > {MEAN_TOL} or p99.5 {p995} > {P995_TOL}); wrote {} and {}",
                    golden.display(),
                    new.display(),
                    diff.display()
                );
            }
            eprintln!("{name}: mean {mean:.3}, p99.5 {p995} (tolerance {MEAN_TOL}, {P995_TOL})");
            let _ = std::fs::remove_file(&new);
            let _ = std::fs::remove_file(&diff);
        }
    }
}
