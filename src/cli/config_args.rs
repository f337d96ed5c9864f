//! The command-line forms of the core's settings: clap structs that
//! convert into [`FeatureConfig`], [`MfccConfig`], [`FeatureKind`] and
//! [`DeformMode`] (`From`), so that the core does not depend on clap. The
//! defaults shown in `--help` are the core's `Default` impls (one source);
//! the test below checks that parsing no flags gives exactly them.

use clap::{Args, ValueEnum};

use talkface::animate::DeformMode;
use talkface::features::mfcc::MfccConfig;
use talkface::features::{FeatureConfig, FeatureKind};

fn feature_defaults() -> FeatureConfig {
    FeatureConfig::default()
}

fn mfcc_defaults() -> MfccConfig {
    MfccConfig::default()
}

/// The front end's settings; the defaults are the paper's.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct FeatureArgs {
    /// Analysis sample rate (Hz) the audio is resampled to.
    #[arg(long, default_value_t = feature_defaults().analysis_rate_hz, value_name = "HZ")]
    pub analysis_rate_hz: u32,
    /// Frame length in seconds (L = round(frame_secs · analysis rate) samples).
    #[arg(long, default_value_t = feature_defaults().frame_secs, value_name = "SECS")]
    pub frame_secs: f64,
    /// Frame rate (Hz) of the fixed-rate frames, t = k / rate. `train`,
    /// `eval` and `study` default to the corpus's `frame_rate_hz` instead
    /// (one feature frame per face frame, as in the paper); the 60 below is
    /// `features`' default.
    #[arg(long = "rate", default_value_t = feature_defaults().frame_rate_hz, value_name = "HZ")]
    pub frame_rate_hz: f64,
    /// LPC order P (= number of LSPs).
    #[arg(long, default_value_t = feature_defaults().lpc_order, value_name = "P")]
    pub lpc_order: usize,
    /// Pre-emphasis coefficient α of y[n] = x[n] − α x[n−1]; 0 = off (the paper).
    #[arg(long, default_value_t = feature_defaults().pre_emphasis, value_name = "ALPHA")]
    pub pre_emphasis: f64,
    /// White-noise correction λ: r[0] ← r[0] · (1 + λ) before Levinson; 0 = off.
    /// 1e-4 (a −40 dB noise floor) is the usual choice of speech coders.
    #[arg(long, default_value_t = feature_defaults().white_noise_correction, value_name = "LAMBDA")]
    pub white_noise_correction: f64,
    /// Bandwidth expansion (Hz): a_k ← γ^k a_k with γ = exp(−π B / fs); 0 = off.
    #[arg(long, default_value_t = feature_defaults().bandwidth_expansion_hz, value_name = "HZ")]
    pub bandwidth_expansion_hz: f64,
    /// Append the frame's RMS energy in dB (re full scale, floored at −100 dB).
    #[arg(long)]
    pub rms: bool,
    /// What each frame gives: the paper's LSPs, or MFCCs of the same frame.
    #[arg(long = "features", value_enum, default_value_t = feature_defaults().kind.into(), value_name = "KIND")]
    pub kind: FeatureKindArg,
    #[command(flatten)]
    pub mfcc: MfccArgs,
    /// Append the HTK regression deltas (window ±2 frames, edges replicated)
    /// of every per-frame feature (doubles the dimensions).
    #[arg(long)]
    pub deltas: bool,
}

impl From<FeatureArgs> for FeatureConfig {
    fn from(a: FeatureArgs) -> Self {
        FeatureConfig {
            analysis_rate_hz: a.analysis_rate_hz,
            frame_secs: a.frame_secs,
            frame_rate_hz: a.frame_rate_hz,
            lpc_order: a.lpc_order,
            pre_emphasis: a.pre_emphasis,
            white_noise_correction: a.white_noise_correction,
            bandwidth_expansion_hz: a.bandwidth_expansion_hz,
            rms: a.rms,
            kind: a.kind.into(),
            mfcc: a.mfcc.into(),
            deltas: a.deltas,
        }
    }
}

/// The per-frame features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeatureKindArg {
    /// P line spectrum pairs of the LPC fit (the paper).
    Lsp,
    /// Mel-frequency cepstral coefficients (see [`mfcc`]).
    Mfcc,
}

impl From<FeatureKindArg> for FeatureKind {
    fn from(k: FeatureKindArg) -> Self {
        match k {
            FeatureKindArg::Lsp => FeatureKind::Lsp,
            FeatureKindArg::Mfcc => FeatureKind::Mfcc,
        }
    }
}

impl From<FeatureKind> for FeatureKindArg {
    fn from(k: FeatureKind) -> Self {
        match k {
            FeatureKind::Lsp => FeatureKindArg::Lsp,
            FeatureKind::Mfcc => FeatureKindArg::Mfcc,
        }
    }
}

/// MFCC settings (the analysis rate, frame length and pre-emphasis come
/// from the [`FeatureConfig`] the frames are shared with).
#[derive(Debug, Clone, PartialEq, Args)]
pub struct MfccArgs {
    /// MFCC: number M of triangular mel filters.
    #[arg(long = "mel-filters", default_value_t = mfcc_defaults().n_filters, value_name = "M")]
    pub n_filters: usize,
    /// MFCC: cepstral coefficients kept, C0..C(n−1); at most M.
    #[arg(long = "mfcc-coeffs", default_value_t = mfcc_defaults().n_coeffs, value_name = "N")]
    pub n_coeffs: usize,
    /// MFCC: lower edge of the first mel filter (Hz).
    #[arg(long = "mel-low-hz", default_value_t = mfcc_defaults().low_hz, value_name = "HZ")]
    pub low_hz: f64,
    /// MFCC: upper edge of the last mel filter (Hz); default fs / 2.
    #[arg(long = "mel-high-hz", value_name = "HZ")]
    pub high_hz: Option<f64>,
}

impl From<MfccArgs> for MfccConfig {
    fn from(a: MfccArgs) -> Self {
        MfccConfig { n_filters: a.n_filters, n_coeffs: a.n_coeffs, low_hz: a.low_hz, high_hz: a.high_hz }
    }
}

/// How markers move the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DeformArg {
    /// Scattered-data interpolation of the marker displacements (any mesh).
    Markers,
    /// Non-negative blendshape weights fitted to the markers (meshes with morph targets).
    Morph,
}

impl From<DeformArg> for DeformMode {
    fn from(d: DeformArg) -> Self {
        match d {
            DeformArg::Markers => DeformMode::Markers,
            DeformArg::Morph => DeformMode::Morph,
        }
    }
}

impl From<DeformMode> for DeformArg {
    fn from(d: DeformMode) -> Self {
        match d {
            DeformMode::Markers => DeformArg::Markers,
            DeformMode::Morph => DeformArg::Morph,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrapper {
        #[command(flatten)]
        features: FeatureArgs,
        #[arg(long, value_enum, default_value_t = DeformMode::default().into())]
        deform: DeformArg,
    }

    #[test]
    fn parsed_defaults_convert_to_the_core_defaults() {
        let w = Wrapper::parse_from(["x"]);
        assert_eq!(FeatureConfig::from(w.features), FeatureConfig::default());
        assert_eq!(DeformMode::from(w.deform), DeformMode::default());
    }

    #[test]
    fn flags_reach_the_core_config() {
        let w = Wrapper::parse_from(["x", "--lpc-order", "12", "--rms", "--pre-emphasis", "0.97", "--features", "mfcc", "--mel-filters", "30", "--deform", "morph"]);
        let c = FeatureConfig::from(w.features);
        assert_eq!((c.lpc_order, c.rms, c.pre_emphasis, c.kind, c.mfcc.n_filters), (12, true, 0.97, FeatureKind::Mfcc, 30));
        assert_eq!(DeformMode::from(w.deform), DeformMode::Morph);
    }
}
