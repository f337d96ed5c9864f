//! `talkface study`: feature sets × estimators × context sizes under the
//! paper's protocol, one table (and JSON, and a bar chart).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use talkface::corpus::Corpus;
use talkface::model::Estimator;
use talkface::study::{self, StudyGrid};

use super::model_cmd::TrainArgs;

/// The default grid (measured to finish in minutes on 2 cores for
/// `facegood` and `vtl-synth`; see the README).
pub const DEFAULT_FEATURE_SETS: &str = "lsp,lsp+rms+d,mfcc+d";
pub const DEFAULT_ESTIMATORS: &str = "linear,neural,ridge,mlp,tcn";
pub const DEFAULT_CONTEXTS: &str = "3,7,15";

#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Corpus folder.
    #[arg(long)]
    pub corpus: PathBuf,
    /// Feature sets: lsp or mfcc, each optionally +rms and +d (deltas).
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_FEATURE_SETS, value_name = "LIST")]
    pub feature_sets: Vec<String>,
    /// Estimators of the grid: linear and neural (the paper's, frame by
    /// frame), ridge and mlp (at each context size), tcn.
    #[arg(long = "grid-estimators", value_parser = super::model_cmd::estimator_parser(), value_delimiter = ',', default_value = DEFAULT_ESTIMATORS, value_name = "LIST")]
    pub grid_estimators: Vec<Estimator>,
    /// Context sizes ±k (frames) of ridge and mlp.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_CONTEXTS, value_name = "LIST")]
    pub contexts: Vec<usize>,
    /// Also write the results as JSON (`eval --json`'s shape, plus features and context).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also draw the global r of every row as a bar chart (PNG).
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// Replace the JSON and PNG files if they exist.
    #[arg(long)]
    pub force: bool,
    /// Also score every row by label class (see `eval --by-label`); the
    /// table shows the paper's neural row and each speaker's best row.
    #[arg(long, value_name = "TIER")]
    pub by_label: Option<String>,
    /// Phone alphabet of the tier's labels: sampa, ipa or arpabet (default: detected).
    #[arg(long, value_name = "NAME", requires = "by_label")]
    pub alphabet: Option<talkface::eval::labels::Alphabet>,
    /// A TOML file that extends the phone-class table (see `eval --by-label`).
    #[arg(long, value_name = "FILE", requires = "by_label")]
    pub label_classes: Option<PathBuf>,
    #[command(flatten)]
    pub train: TrainArgs,
}

pub fn run(args: StudyArgs) -> anyhow::Result<ExitCode> {
    for p in args.json.iter().chain(&args.png) {
        super::refuse_overwrite(p, args.force)?;
    }
    #[cfg(not(feature = "viewer"))]
    if args.png.is_some() {
        anyhow::bail!("--png needs the viewer feature (the chart is drawn with egui)");
    }
    let corpus = Corpus::open(&args.corpus)?;
    let base = args.train.features_for(&corpus);
    let params = args.train.params();
    let by_label = super::model_cmd::label_spec(args.by_label.as_deref(), args.alphabet, args.label_classes.as_deref())?;
    let grid = StudyGrid { feature_sets: args.feature_sets.clone(), estimators: args.grid_estimators.clone(), contexts: args.contexts.clone(), by_label };
    grid.check(&base)?;
    let combos = grid.combos().len() * grid.feature_sets.len();
    eprintln!("study: {} feature sets x {} estimator/context pairs per speaker", grid.feature_sets.len(), grid.combos().len());
    let mut done = 0;
    let t0 = std::time::Instant::now();
    let bars = super::model_cmd::Bars::new("study", params.neural.epochs);
    let (result, warnings) = study::run(&corpus, &base, &params, &grid, args.train.test_take, &bars, &mut |row| {
        done += 1;
        eprintln!(
            "  [{done}/{combos} of speaker {}] {} {} ±{}: global r {} ({:.1} s)",
            row.result.speaker,
            row.features,
            row.result.estimator.name(),
            row.context,
            row.result.global.map(|g| format!("{:.3}", g.mean)).unwrap_or_else(|| "—".into()),
            row.train_secs
        );
        if done == combos {
            done = 0;
        }
    })?;
    super::model_cmd::warn_all(&warnings);
    print!("{}", result.table());
    if grid.by_label.is_some() {
        print!("{}", result.by_label_table(&corpus.units));
    }
    println!("({:.0} s in all)", t0.elapsed().as_secs_f64());
    if let Some(path) = &args.json {
        let mut text = serde_json::to_string_pretty(&result.json())?;
        text.push('\n');
        talkface::io::write_bytes_atomic(path, text.as_bytes()).with_context(|| format!("{}: cannot write", path.display()))?;
    }
    #[cfg(feature = "viewer")]
    if let Some(path) = &args.png {
        let rows = grid.combos().len();
        let width = (260 + 90 * rows as u32 * grid.feature_sets.len().max(1) as u32 / 2).clamp(900, 3000);
        let image = talkface::ui::study_chart::study_chart_image(&result, width, 800)?;
        image.write_png(path)?;
        println!("chart: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
