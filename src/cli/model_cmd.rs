//! `talkface train`, `eval` and `predict`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;

use anyhow::Context;
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use talkface::corpus::{Corpus, Folds, HoldOut};
use talkface::features::{FeatureConfig, FrameTimes};
use talkface::model::neural::TrainReport;
use talkface::model::{Estimator, ExtraSettings, FaceModel, LinearParams, NeuralParams, PcaParams, Progress, Smoothing, SplitParams, TrainParams, ValSplit};
use talkface::pipeline::{self, SpeakerData};

/// Default context ±k of the ridge map and the MLP (frames).
pub const DEFAULT_CONTEXT: usize = 5;

/// The paper's settings, the one source of the defaults below
/// ([`TrainParams::default`], which the viewer trains with too).
/// `--estimators` / `--grid-estimators` / `--estimator` values: the names
/// of the model's estimator registry, each with its line of help.
pub fn estimator_parser() -> impl clap::builder::TypedValueParser<Value = Estimator> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(Estimator::ALL.iter().map(|e| PossibleValue::new(e.name()).help(e.about())))
        .map(|name| Estimator::parse(&name).expect("a name of the registry"))
}

/// `--val-split`: which training frames validate (the core's [`ValSplit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ValSplitArg {
    /// Evenly spaced blocks within every training take.
    Blocks,
    /// One training take of each sentence that has 3 or more (blocks where
    /// none has).
    Takes,
    /// The last frames, contiguous (before this setting existed).
    Tail,
}

impl From<ValSplitArg> for ValSplit {
    fn from(a: ValSplitArg) -> ValSplit {
        match a {
            ValSplitArg::Blocks => ValSplit::Blocks,
            ValSplitArg::Takes => ValSplit::Takes,
            ValSplitArg::Tail => ValSplit::Tail,
        }
    }
}

impl From<ValSplit> for ValSplitArg {
    fn from(v: ValSplit) -> ValSplitArg {
        match v {
            ValSplit::Blocks => ValSplitArg::Blocks,
            ValSplit::Takes => ValSplitArg::Takes,
            ValSplit::Tail => ValSplitArg::Tail,
        }
    }
}

fn paper() -> TrainParams {
    TrainParams::default()
}

/// The estimators' settings; defaults are the paper's (and MATLAB trainlm's),
/// taken from [`paper`] (the unit test below checks that no flag strays).
#[derive(Debug, Args, Clone)]
pub struct TrainArgs {
    /// Keep the PCA components reaching this fraction of the variance.
    #[arg(long, default_value_t = paper().pca.variance_fraction, value_name = "FRACTION")]
    pub variance: f64,
    /// Keep exactly K PCA components instead.
    #[arg(long, value_name = "K")]
    pub components: Option<usize>,
    /// Ridge penalty of the linear map (0 = least squares, the paper).
    #[arg(long, default_value_t = paper().linear.ridge, value_name = "LAMBDA")]
    pub ridge: f64,
    /// Hidden units per net.
    #[arg(long, default_value_t = paper().neural.hidden, value_name = "Q")]
    pub hidden: usize,
    /// Levenberg-Marquardt epoch cap.
    #[arg(long, default_value_t = paper().neural.epochs)]
    pub epochs: usize,
    /// Initial mu of Levenberg-Marquardt.
    #[arg(long, default_value_t = paper().neural.mu_init)]
    pub mu: f64,
    #[arg(long, default_value_t = paper().neural.mu_dec)]
    pub mu_dec: f64,
    #[arg(long, default_value_t = paper().neural.mu_inc)]
    pub mu_inc: f64,
    #[arg(long, default_value_t = paper().neural.mu_max)]
    pub mu_max: f64,
    #[arg(long, default_value_t = paper().neural.min_grad)]
    pub min_grad: f64,
    /// Epochs without a better validation error before stopping.
    #[arg(long, default_value_t = paper().neural.max_fail)]
    pub max_fail: usize,
    /// Fraction of the training frames held back for early stopping and the
    /// ridge penalty by blocks and tail (takes hold back whole takes); 0 =
    /// no validation at all.
    #[arg(long, default_value_t = paper().split.fraction, value_name = "FRACTION")]
    pub val_fraction: f64,
    /// Which training frames validate: takes (one training take of each
    /// sentence with 3 or more; blocks where none has), blocks (evenly
    /// spaced blocks within every training take) or tail (the last frames,
    /// contiguous: the old way).
    #[arg(long, value_enum, default_value_t = paper().split.method.into(), value_name = "METHOD")]
    pub val_split: ValSplitArg,
    /// Length of a validation block of `--val-split blocks` (seconds).
    #[arg(long, default_value_t = paper().split.block_secs, value_name = "SECS")]
    pub val_block_secs: f64,
    /// Seed of the nets' initial weights.
    #[arg(long, default_value_t = paper().neural.seed)]
    pub seed: u64,
    /// Cut-off of the zero-phase Butterworth smoothing of the trajectories (Hz).
    #[arg(long, default_value_t = paper().smoothing.cutoff_hz.expect("the paper smooths"), value_name = "HZ")]
    pub smooth_hz: f64,
    /// Order of the smoothing filter.
    #[arg(long, default_value_t = paper().smoothing.order)]
    pub smooth_order: usize,
    /// Do not smooth the recovered trajectories.
    #[arg(long)]
    pub no_smooth: bool,
    /// Which take of each sentence is held out: largest (default), smallest or a take number.
    #[arg(long, default_value = "largest", value_name = "WHICH")]
    pub test_take: HoldOut,
    /// Estimators to train: the paper's neural and linear (always), and
    /// beyond it ridge (ridge map on ±k frames), mlp (2×64 tanh MLP on ±k
    /// frames, Adam) and tcn (temporal convolution network over the utterance).
    #[arg(long, value_parser = estimator_parser(), value_delimiter = ',', default_value = "neural,linear", value_name = "LIST")]
    pub estimators: Vec<Estimator>,
    /// Context ±K frames of ridge and mlp (K frames of look-ahead: K / rate seconds).
    #[arg(long, default_value_t = DEFAULT_CONTEXT, value_name = "K")]
    pub context: usize,
    /// Hidden layers of the MLP.
    #[arg(long, default_value_t = talkface::model::mlp::MlpParams::default().layers)]
    pub mlp_layers: usize,
    /// Units per hidden layer of the MLP.
    #[arg(long, default_value_t = talkface::model::mlp::MlpParams::default().width)]
    pub mlp_width: usize,
    /// Channels of the TCN.
    #[arg(long, default_value_t = talkface::model::tcn::TcnParams::default().channels)]
    pub tcn_channels: usize,
    /// Residual blocks of the TCN (dilations 1, 2, 4, ...; receptive field 2^(B+1) − 1 frames).
    #[arg(long, default_value_t = talkface::model::tcn::TcnParams::default().blocks)]
    pub tcn_blocks: usize,
    /// Feature settings. `--rate` defaults to the corpus frame rate here:
    /// one feature frame per face frame, as in the paper.
    #[command(flatten)]
    pub features: super::config_args::FeatureArgs,
    /// Whether `--rate` was given (set after parsing).
    #[arg(skip)]
    pub rate_given: bool,
}

impl TrainArgs {
    /// The feature settings for `corpus`: its frame rate unless `--rate` was given.
    pub fn features_for(&self, corpus: &Corpus) -> FeatureConfig {
        let mut f = FeatureConfig::from(self.features.clone());
        if !self.rate_given {
            f.frame_rate_hz = corpus.frame_rate_hz;
        }
        f
    }

    pub fn params(&self) -> TrainParams {
        TrainParams {
            pca: PcaParams { variance_fraction: self.variance, components: self.components },
            linear: LinearParams { ridge: self.ridge },
            neural: NeuralParams {
                hidden: self.hidden,
                epochs: self.epochs,
                mu_init: self.mu,
                mu_dec: self.mu_dec,
                mu_inc: self.mu_inc,
                mu_max: self.mu_max,
                min_grad: self.min_grad,
                max_fail: self.max_fail,
                val_fraction: self.val_fraction,
                seed: self.seed,
            },
            smoothing: Smoothing { cutoff_hz: (!self.no_smooth).then_some(self.smooth_hz), order: self.smooth_order },
            split: SplitParams { method: self.val_split.into(), fraction: self.val_fraction, block_secs: self.val_block_secs },
            extra: {
                let mut e: Vec<Estimator> = self.estimators.iter().copied().filter(|e| !Estimator::PAPER.contains(e)).collect();
                e.sort();
                e.dedup();
                e
            },
            context: if self.estimators.iter().any(|e| e.uses_context()) { self.context } else { 0 },
            settings: ExtraSettings {
                ridge: None,
                mlp: self.estimators.contains(&Estimator::Mlp).then(|| talkface::model::mlp::MlpParams {
                    layers: self.mlp_layers,
                    width: self.mlp_width,
                    seed: self.seed,
                    val_fraction: self.val_fraction,
                    ..Default::default()
                }),
                tcn: self.estimators.contains(&Estimator::Tcn).then(|| talkface::model::tcn::TcnParams {
                    channels: self.tcn_channels,
                    blocks: self.tcn_blocks,
                    seed: self.seed,
                    val_fraction: self.val_fraction,
                    ..Default::default()
                }),
            },
        }
    }
}

/// On a terminal: a bar for the stages of a long run (speakers, folds,
/// study rows), one per LM net, and one per Adam-trained estimator (MLP,
/// TCN); nothing otherwise.
pub struct Bars {
    multi: Option<MultiProgress>,
    bars: Mutex<Vec<Option<ProgressBar>>>,
    stage: Mutex<Option<ProgressBar>>,
    adam: Mutex<Vec<(String, ProgressBar)>>,
    label: String,
    epochs: usize,
}

impl Bars {
    pub fn new(label: &str, epochs: usize) -> Self {
        let multi = std::io::stderr().is_terminal().then(MultiProgress::new);
        Self { multi, bars: Mutex::new(Vec::new()), stage: Mutex::new(None), adam: Mutex::new(Vec::new()), label: label.to_string(), epochs }
    }

    fn styled(&self, len: u64, template: &str) -> Option<ProgressBar> {
        let multi = self.multi.as_ref()?;
        let b = multi.add(ProgressBar::new(len));
        b.set_style(ProgressStyle::with_template(template).unwrap().progress_chars("=> "));
        Some(b)
    }

    fn bar(&self, net: usize) -> Option<ProgressBar> {
        let multi = self.multi.as_ref()?;
        let mut bars = self.bars.lock().unwrap();
        if bars.len() <= net {
            bars.resize(net + 1, None);
        }
        Some(
            bars[net]
                .get_or_insert_with(|| {
                    let b = multi.add(ProgressBar::new(self.epochs as u64));
                    b.set_style(
                        ProgressStyle::with_template("{prefix} [{bar:30}] {pos:>3}/{len} {msg}")
                            .unwrap()
                            .progress_chars("=> "),
                    );
                    b.set_prefix(format!("{} net {:>2}", self.label, net + 1));
                    b
                })
                .clone(),
        )
    }
}

impl Progress for Bars {
    fn stage(&self, what: &str, done: usize, total: usize) {
        let mut stage = self.stage.lock().unwrap();
        if stage.is_none() {
            *stage = self.styled(total as u64, "{prefix} [{bar:30}] {pos:>3}/{len} {msg} ({elapsed})");
        }
        if let Some(b) = stage.as_ref() {
            b.set_prefix(self.label.clone());
            b.set_length(total as u64);
            b.set_position(done as u64);
            b.set_message(what.to_string());
        }
    }

    fn adam_epoch(&self, label: &str, epoch: usize, max: usize, train_mse: f64, val_mse: Option<f64>) {
        let mut adam = self.adam.lock().unwrap();
        if !adam.iter().any(|(l, _)| l == label) {
            let Some(b) = self.styled(max as u64, "{prefix} [{bar:30}] {pos:>3}/{len} {msg}") else { return };
            b.set_prefix(format!("{} {label:>6}", self.label));
            adam.push((label.to_string(), b));
        }
        let (_, b) = adam.iter().find(|(l, _)| l == label).expect("just added");
        if epoch == 1 {
            b.reset();
        }
        b.set_position(epoch as u64);
        b.set_message(match val_mse {
            Some(v) => format!("train mse {train_mse:.3e} val {v:.3e}"),
            None => format!("train mse {train_mse:.3e}"),
        });
    }

    fn epoch(&self, net: usize, epoch: usize, train_mse: f64, mu: f64) {
        if let Some(b) = self.bar(net) {
            b.set_position(epoch as u64);
            b.set_message(format!("mse {train_mse:.3e} mu {mu:.0e}"));
        }
    }
    fn done(&self, net: usize, report: &TrainReport) {
        if let Some(b) = self.bar(net) {
            b.finish_with_message(format!("{:?} at epoch {} (best {})", report.stop, report.epochs, report.best_epoch));
        }
    }
}

pub(crate) fn warn_all(warnings: &[String]) {
    for w in warnings {
        eprintln!("talkface: warning: {w}");
    }
}

#[derive(Debug, Args)]
pub struct TrainCmd {
    /// Corpus folder.
    #[arg(long)]
    pub corpus: PathBuf,
    /// Train for this speaker only (one model per speaker, as in the paper).
    #[arg(long)]
    pub speaker: Option<String>,
    /// Model file; with several speakers and no --speaker, or when it is
    /// a folder that exists, a folder that receives <speaker>.tfmodel for each.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Replace model files that exist.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub train: TrainArgs,
}

pub fn train(args: TrainCmd) -> anyhow::Result<ExitCode> {
    let corpus = Corpus::open(&args.corpus)?;
    let params = args.train.params();
    params.check()?;
    let speakers = match &args.speaker {
        Some(s) => vec![s.clone()],
        None => corpus.speakers(),
    };
    // A folder that exists receives <speaker>.tfmodel even for one speaker
    // (it was an "Is a directory" error), as `view --model` reads folders.
    let to_folder = speakers.len() > 1 || args.out.is_dir();
    let path_of = |speaker: &str| if to_folder { args.out.join(format!("{speaker}.tfmodel")) } else { args.out.clone() };
    for speaker in &speakers {
        super::refuse_overwrite(&path_of(speaker), args.force)?;
    }
    if to_folder {
        std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create the model folder", args.out.display()))?;
    }
    for speaker in speakers {
        let data = SpeakerData::load(&corpus, &speaker, &args.train.features_for(&corpus), args.train.test_take)?;
        warn_all(&data.warnings);
        let set = data.train_set()?;
        let bars = Bars::new(&speaker, params.neural.epochs);
        let model = params.fit(&set, &bars).map_err(|e| anyhow::anyhow!("speaker {speaker}: {e}"))?;
        let path = path_of(&speaker);
        model.save(&path)?;
        println!(
            "{}: speaker {speaker}, {} training frames from {} takes, K = {} ({:.1}% of the variance), {} columns",
            path.display(),
            model.training.frames,
            model.training.utterances.len(),
            model.pca.k,
            100.0 * model.pca.variance_explained,
            model.meta.columns.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, Args)]
pub struct EvalCmd {
    /// Corpus folder.
    #[arg(long)]
    pub corpus: PathBuf,
    /// Score this model on the corpus's test takes of its speaker, instead
    /// of running the paper's whole experiment (train and score every speaker).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Also write the results as JSON (per-utterance detail).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Replace the JSON file if it exists.
    #[arg(long)]
    pub force: bool,
    /// Cross-validation by take instead of the paper's single split: K
    /// folds of takes (take i of a speaker's s-th sentence in fold
    /// (i + s) mod K), or `all` (each take held out in turn). Every take
    /// is scored once; Table 3 pools the folds.
    #[arg(long, value_name = "K|all", conflicts_with = "model")]
    pub folds: Option<Folds>,
    /// Also score the held-out takes by label class: each frame takes the
    /// class of its label in this tier of labels/<id>.TextGrid (e.g. phones).
    #[arg(long, value_name = "TIER", conflicts_with = "folds")]
    pub by_label: Option<String>,
    /// Phone alphabet of the tier's labels: sampa, ipa or arpabet (default: detected).
    #[arg(long, value_name = "NAME", requires = "by_label")]
    pub alphabet: Option<talkface::eval::labels::Alphabet>,
    /// A TOML file that extends the phone-class table: `[sampa]` (or
    /// `[ipa]`, `[arpabet]`) with `class = ["symbol", ...]`.
    #[arg(long, value_name = "FILE", requires = "by_label")]
    pub label_classes: Option<PathBuf>,
    #[command(flatten)]
    pub train: TrainArgs,
}

pub fn eval(args: EvalCmd) -> anyhow::Result<ExitCode> {
    if let Some(path) = &args.json {
        super::refuse_overwrite(path, args.force)?;
    }
    let corpus = Corpus::open(&args.corpus)?;
    let by_label = label_spec(args.by_label.as_deref(), args.alphabet, args.label_classes.as_deref())?;
    // The models scored, with their data where it was loaded already (--model).
    let mut scored: Vec<(FaceModel, PathBuf, Option<pipeline::SpeakerData>)> = Vec::new();
    let (report, warnings) = match &args.model {
        Some(path) => {
            let model = FaceModel::load(path)?;
            // Feature flags given with --model must be the model's own.
            if FeatureConfig::from(args.train.features.clone()) != FeatureConfig::default() || args.train.rate_given {
                let mut asked = args.train.features_for(&corpus);
                if !args.train.rate_given {
                    asked.frame_rate_hz = model.meta.features.frame_rate_hz;
                }
                if asked != model.meta.features {
                    anyhow::bail!(
                        "{}: the model was trained on {} features at {} Hz, but {} at {} Hz were asked for: \
                         drop the feature flags or train a model on those features",
                        path.display(),
                        model.meta.features.label(),
                        model.meta.features.frame_rate_hz,
                        asked.label(),
                        asked.frame_rate_hz
                    );
                }
            }
            let data = pipeline::model_data(&model, path, &corpus, args.train.test_take)?;
            let report = talkface::eval::Report::new(&corpus.name, pipeline::score(&model, &data)?);
            let warnings = data.warnings.clone();
            scored.push((model, path.clone(), Some(data)));
            (report, warnings)
        }
        None => {
            let params = args.train.params();
            let bars = Bars::new("eval", params.neural.epochs);
            let config = args.train.features_for(&corpus);
            match args.folds {
                Some(folds) => pipeline::cross_validate(&corpus, &params, &config, folds, &bars)?,
                None => {
                    let (report, models, warnings) = pipeline::experiment(&corpus, &params, &config, args.train.test_take, &bars)?;
                    scored.extend(models.into_iter().map(|m| (m, args.corpus.join("corpus.toml"), None)));
                    (report, warnings)
                }
            }
        }
    };
    warn_all(&warnings);
    print!("{}", report.table());
    let mut label_reports = Vec::new();
    if let Some(spec) = &by_label {
        for (model, path, data) in scored {
            // The experiment's data are its own; they are loaded again here.
            let data = match data {
                Some(d) => d,
                None => pipeline::model_data(&model, &path, &corpus, args.train.test_take)?,
            };
            let r = pipeline::score_by_label(&model, &data, &corpus, spec)?;
            print!("\n{}", r.table(&corpus.units));
            label_reports.push(r);
        }
    }
    if let Some(path) = &args.json {
        let mut json = report.json();
        if by_label.is_some() {
            json["by_label"] = serde_json::to_value(&label_reports)?;
        }
        let mut text = serde_json::to_string_pretty(&json)?;
        text.push('\n');
        talkface::io::write_bytes_atomic(path, text.as_bytes()).with_context(|| format!("{}: cannot write", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}


#[derive(Debug, Args)]
pub struct PredictCmd {
    /// Model file (from `talkface train`).
    #[arg(long)]
    pub model: PathBuf,
    /// Speech to drive the face with.
    #[arg(long)]
    pub audio: PathBuf,
    /// WAV channel (from 0).
    #[arg(long, default_value_t = 0)]
    pub channel: usize,
    /// neural, linear, ridge, mlp or tcn (one the model holds), both (the
    /// paper's two) or all (every estimator the model holds).
    #[arg(long, default_value = "neural", value_name = "NAME")]
    pub estimator: String,
    /// Tracks CSV in FORMAT.md's layout; with `both`, X.neural.csv and X.linear.csv.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Smoothing of the trajectories at the model's cut-off: the paper's
    /// zero-phase filter, the causal one of `talkface live` (same design,
    /// one forward pass: delayed by its group delay), or none.
    #[arg(long, value_enum, default_value_t = SmoothArg::ZeroPhase)]
    pub smooth: SmoothArg,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
}

/// `--smooth`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SmoothArg {
    ZeroPhase,
    Causal,
    None,
}

impl From<SmoothArg> for talkface::smooth::SmoothMode {
    fn from(a: SmoothArg) -> Self {
        match a {
            SmoothArg::ZeroPhase => Self::ZeroPhase,
            SmoothArg::Causal => Self::Causal,
            SmoothArg::None => Self::None,
        }
    }
}

fn suffixed(path: &Path, tag: &str) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_else(|| "csv".into());
    path.with_file_name(format!("{stem}.{tag}.{ext}"))
}

pub fn predict(args: PredictCmd) -> anyhow::Result<ExitCode> {
    let model = FaceModel::load(&args.model)?;
    let which: Vec<Estimator> = match args.estimator.as_str() {
        "both" => Estimator::PAPER.to_vec(),
        "all" => model.estimators(),
        name => {
            let est = Estimator::parse(name).map_err(|e| anyhow::anyhow!("--estimator: {e}, or both, or all"))?;
            if !model.estimators().contains(&est) {
                anyhow::bail!(
                    "{}: the model has no `{name}` estimator (it has: {})",
                    args.model.display(),
                    model.estimators().iter().map(|e| e.name()).collect::<Vec<_>>().join(", ")
                );
            }
            vec![est]
        }
    };
    let several = which.len() > 1;
    let outputs: Vec<(Estimator, PathBuf)> =
        which.into_iter().map(|est| (est, if several { suffixed(&args.out, est.name()) } else { args.out.clone() })).collect();
    for (_, path) in &outputs {
        super::refuse_overwrite(path, args.force)?;
    }
    // The audio streams through the front end in blocks; only the features
    // (P values a frame) and one estimator's trajectories are held.
    let dims = model.meta.features.dims();
    let mut times = Vec::new();
    let mut data = Vec::new();
    talkface::features::stream_wav_features::<anyhow::Error, _>(&args.audio, args.channel, &model.meta.features, &FrameTimes::Fixed, |t, row| {
        times.push(t);
        data.extend_from_slice(row);
        Ok(())
    })?;
    let inputs = nalgebra::DMatrix::from_row_slice(times.len(), dims, &data);
    drop(data);
    for (est, path) in outputs {
        let x = match args.smooth.into() {
            talkface::smooth::SmoothMode::ZeroPhase => pipeline::estimate(&model, &inputs, est)?,
            mode => talkface::live::estimate_offline(&model, &inputs, est, mode)?,
        };
        talkface::corpus::tracks::write_matrix_csv(&path, &times, &model.meta.columns, &x).with_context(|| format!("{}: cannot write", path.display()))?;
        println!("{}: {} frames x {} columns ({} estimator)", path.display(), x.nrows(), x.ncols(), est.name());
    }
    Ok(ExitCode::SUCCESS)
}


#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        train: TrainArgs,
    }

    /// `talkface train` with no setting flags trains with the core's
    /// defaults, which the viewer uses: the flags' literals (the feature
    /// settings, `--test-take`, `--estimators`) cannot drift from them.
    #[test]
    fn clap_defaults_are_the_core_defaults() {
        let args = Cli::try_parse_from(["train"]).unwrap().train;
        assert_eq!(args.params(), TrainParams::default());
        assert_eq!(FeatureConfig::from(args.features), FeatureConfig::default());
        assert_eq!(args.test_take, HoldOut::default());
        // One flag sets both fractions: they must agree in the core too.
        assert_eq!(paper().neural.val_fraction, paper().split.fraction);
        // And a flag that is given does change its setting.
        let args = Cli::try_parse_from(["train", "--hidden", "7", "--no-smooth"]).unwrap().train;
        assert_eq!(args.params().neural.hidden, 7);
        assert_eq!(args.params().smoothing.cutoff_hz, None);
    }
}

/// `--by-label TIER [--alphabet] [--label-classes F]` of eval and study.
pub fn label_spec(
    tier: Option<&str>,
    alphabet: Option<talkface::eval::labels::Alphabet>,
    classes: Option<&std::path::Path>,
) -> anyhow::Result<Option<talkface::eval::labels::LabelSpec>> {
    let Some(tier) = tier else { return Ok(None) };
    let classes = match classes {
        Some(p) => talkface::eval::labels::PhoneClasses::with_file(p)?,
        None => Default::default(),
    };
    Ok(Some(talkface::eval::labels::LabelSpec { tier: tier.to_string(), classes, alphabet }))
}
