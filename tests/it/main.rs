//! Every integration test in one binary: each file of this folder is a
//! module (`cargo test --release --test it NAME::` runs one of them). One
//! binary links wgpu and egui once instead of once per file, which was most
//! of CI's time on 2 cores.

#[path = "../common/mod.rs"]
mod common;
// Golden images and the GPU tests need the renderer (feature `viewer`);
// `--no-default-features --features cli` builds the rest (tests/it/bad_inputs.rs).
#[cfg(feature = "viewer")]
#[path = "../common/snapshot.rs"]
mod snapshot;

mod audio_formats;
mod bad_input_front_end;
mod bad_inputs;
mod bench_experiment;
mod blendshapes;
mod c3d;
mod c3d_samples;
mod estimators;
mod export;
mod features_reference;
mod figure;
mod folds;
mod gltf_suite;
mod layering;
mod live;
mod mesh;
mod mfcc_reference;
#[cfg(feature = "viewer")]
mod mouth;
mod paper_experiment;
mod rate_invariance;
mod reliability;
mod render;
mod render_cli;
mod rig;
mod rig_file;
mod rig_midsagittal;
#[cfg(feature = "viewer")]
mod rig_sites;
mod shared_corpora;
mod stats_reference;
#[cfg(feature = "viewer")]
mod study;
mod synth;
mod synth_pipeline;
mod textgrid;
mod track_glitches;
mod validation_split;
mod viewer;
mod viewer_export;
mod viewer_rig_edit;
mod viewer_train;
mod video;
mod wav_variants;
