//! `model::FaceModel::from_json` on arbitrary bytes: errors name the file;
//! an accepted model predicts (both estimators) without a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::model::{Estimator, FaceModel};

fuzz_target!(|data: &[u8]| {
    match FaceModel::from_json(data, Path::new("fuzz.tfmodel")) {
        Ok(m) => {
            let d = m.features.dims();
            let inputs = nalgebra::DMatrix::from_fn(3, d, |r, c| 0.1 * (r + c) as f64);
            for est in Estimator::ALL {
                let x = m.recover(&inputs, est);
                assert_eq!((x.nrows(), x.ncols()), (3, m.columns.len()));
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.tfmodel"), "error does not name the file: {e}"),
    }
});
