//! talkface: speech acoustics to facial motion.
//!
//! A re-implementation of Yehia, Kuratate & Vatikiotis-Bateson (1999),
//! *Using speech acoustics to drive facial motion*, and beyond. The data flow
//! is one way, each arrow an import:
//!
//! ```text
//! WAV --audio--> Signal --features--> Features --+
//!                                                +--> model --> estimate --> eval
//! corpus.toml + tracks --corpus--> Track --------+
//! ```
//!
//! The core (everything in this crate except the `viewer` feature's modules)
//! builds without any GUI or audio-device dependency.

pub mod animate;
pub mod audio;
pub mod corpus;
pub mod eval;
pub mod export;
pub mod features;
pub mod geometry;
pub mod image;
pub mod io;
pub mod live;
pub mod mesh;
pub mod model;
pub mod pipeline;
pub mod preview;
#[cfg(feature = "viewer")]
pub mod render;
pub mod session;
pub mod rng;
pub mod smooth;
pub mod study;
pub mod synth;
pub mod video;
#[cfg(feature = "viewer")]
pub mod ui;
