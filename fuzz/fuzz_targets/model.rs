//! `model::FaceModel::from_json` on arbitrary bytes: errors name the file;
//! an accepted model predicts (every estimator it holds) without a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::model::FaceModel;

fuzz_target!(|data: &[u8]| {
    match FaceModel::from_json(data, Path::new("fuzz.tfmodel")) {
        Ok(m) => {
            let d = m.meta.features.dims();
            // Long enough for any context the model file may ask for.
            let frames = 2 * m.params.context + 3;
            let inputs = nalgebra::DMatrix::from_fn(frames, d, |r, c| 0.1 * (r + c) as f64);
            for est in m.estimators() {
                let x = m.recover(&inputs, est).expect("a loaded model recovers every estimator it holds");
                assert_eq!((x.nrows(), x.ncols()), (frames, m.meta.columns.len()));
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.tfmodel"), "error does not name the file: {e}"),
    }
});
