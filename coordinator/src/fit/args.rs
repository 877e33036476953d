//! The options of `coordinator [fit]`, parsed into typed values, and the
//! fit request and search settings they make.

use biodyn::contract::SiteMap;
use biodyn::fit::{
    ChannelWeight, Criterion, FitOptions, FitRequest, ModelSpec, MultiStartOptions, Name,
};
use biodyn::model::library::ModelName;
use biodyn::preprocess::Align;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::Args;
use std::path::PathBuf;

/// Subjects fitted at a time by default (`--shard-subjects`): the
/// coordinator holds ≈ 2.5 MB per target of a shard in flight (the grid's
/// work items, their scores and the ranking; 4 s trials at 1 kHz, 4 free
/// parameters), so a shard of 25 keeps it near 100 MB.
pub const SHARD_SUBJECTS: usize = 25;

/// Options of a fit.
#[derive(Args, Debug, Clone)]
pub struct FitArgs {
    /// Dataset directory (wbv-dataset/1); default: the bundled speed-bump campaign.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Model of the library.
    #[arg(long, default_value = "bump-2dof")]
    pub model: ModelName,
    /// Effects added to the model (canonical names), in order.
    #[arg(long = "effect")]
    pub effects: Vec<biodyn::model::effects::Effect>,
    /// Free parameters, comma-separated; default: the model's stiffness and damping.
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<Name>,
    /// Dataset names mapped onto the model's sites and masses,
    /// `NAME=SITE[,…]`: output channels (compared with that site) and
    /// `segments_kg` keys (setting that mass); default: every name its own.
    #[arg(long, default_value = "")]
    pub sites: SiteMap,
    /// Channels scored, with weights: `head=1,trunk=1`; default: every model site the data has, weight 1.
    #[arg(long, value_delimiter = ',')]
    pub weights: Vec<ChannelWeight>,
    /// Criterion maximised: `pcc` (the bump study's) or `rmsd`.
    #[arg(long, default_value = "pcc", value_parser = criteria())]
    pub criterion: Criterion,
    /// Worker processes; default: the number of cores.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Grid levels.
    #[arg(long, default_value_t = FitOptions::default().levels)]
    pub levels: usize,
    /// Grid points per free parameter and level (odd).
    #[arg(long, default_value_t = FitOptions::default().points_per_axis)]
    pub points: usize,
    /// Best points refined at the next level.
    #[arg(long, default_value_t = FitOptions::default().survivors)]
    pub survivors: usize,
    /// Bounds: default ÷ span to default × span.
    #[arg(long, default_value_t = FitOptions::default().span)]
    pub span: f64,
    /// Nelder–Mead iterations after the grid (0: none).
    #[arg(long, default_value_t = FitOptions::default().polish_iters)]
    pub polish_iters: u64,
    /// Re-centred, widened searches when an optimum ends at a bound (0: none).
    #[arg(long, default_value_t = FitOptions::default().widen_rounds)]
    pub widen_rounds: usize,
    /// Widened bounds never leave default ÷ limit to default × limit.
    #[arg(long, default_value_t = FitOptions::default().limit)]
    pub limit: f64,
    /// Fit to this transmissibility curve instead of a dataset (CSV `freq_hz,magnitude[,phase_deg]`).
    #[arg(long, conflicts_with = "dataset")]
    pub transmissibility: Option<PathBuf>,
    /// With `--transmissibility`: the body site the curve is measured at.
    #[arg(long, requires = "transmissibility", default_value = "head")]
    pub site: Name,
    /// With `--transmissibility`: weight of the phase residuals (0 = magnitude only).
    #[arg(long, requires = "transmissibility", default_value_t = 1.0)]
    pub phase_weight: f64,
    /// Trials: `onset` (align on the event and average), `none` (each
    /// trial's whole record) or `auto` (from the manifest and the data).
    #[arg(long, default_value = "auto")]
    pub align: Align,
    /// Continuous records: also fit every trial alone (the parameters'
    /// spread over runs and roads).
    #[arg(long)]
    pub per_trial: bool,
    /// Continuous records: Levenberg–Marquardt starts (the published
    /// values, then Halton points in the bounds).
    #[arg(long, default_value_t = MultiStartOptions::default().starts)]
    pub starts: usize,
    /// Continuous records: accepted Levenberg–Marquardt steps per start at most.
    #[arg(long, default_value_t = MultiStartOptions::default().max_iters)]
    pub max_iters: u64,
    /// Subjects fitted at a time (bounded memory: the trials are read and
    /// preprocessed in passes, each shard's targets published, fitted and
    /// dropped, only its results kept); 0: the whole population in memory
    /// at once. The report is the same bit for bit.
    #[arg(long, default_value_t = SHARD_SUBJECTS)]
    pub shard_subjects: usize,
    /// Write the JSON report here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write SVG plots of the fit into this directory (created if missing):
    /// fit_timeseries.svg (measured ± 2 SE vs fitted, residual beneath) and
    /// fit_transmissibility.svg (model and data H1). Holds the whole
    /// population in memory (as `--shard-subjects 0`).
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Overwrite `--out` and the plot files if they exist.
    #[arg(long)]
    pub force: bool,
}

impl FitArgs {
    /// The model fitted: `--model` with `--effect`s.
    pub fn spec(&self) -> ModelSpec {
        ModelSpec {
            name: self.model.to_string(),
            effects: self.effects.clone(),
            set: Vec::new(),
        }
    }

    /// What is fitted: the model, `--free`, `--weights`, `--criterion`.
    pub fn request(&self) -> FitRequest {
        FitRequest {
            model: self.spec(),
            free: self.free.clone(),
            weights: self.weights.clone(),
            criterion: self.criterion,
        }
    }

    /// The grid search's settings.
    pub fn grid(&self) -> FitOptions {
        FitOptions {
            levels: self.levels,
            points_per_axis: self.points,
            survivors: self.survivors,
            span: self.span,
            block: FitOptions::default().block,
            polish_iters: self.polish_iters,
            widen_rounds: self.widen_rounds,
            limit: self.limit,
        }
    }

    /// The multi-start search's settings (continuous records).
    pub fn multi_start(&self) -> MultiStartOptions {
        MultiStartOptions {
            starts: self.starts,
            span: self.span,
            max_iters: self.max_iters,
            widen_rounds: self.widen_rounds,
            limit: self.limit,
        }
    }
}

/// `--criterion`: one of the criteria's names (listed in the help), parsed
/// into a [`Criterion`].
pub fn criteria() -> impl TypedValueParser<Value = Criterion> {
    PossibleValuesParser::new(Criterion::ALL.map(|(_, name)| name))
        .try_map(|s| s.parse::<Criterion>())
}
