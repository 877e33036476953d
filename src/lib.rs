//! `biodyn`: identification of seated-human biodynamic models from vibration
//! measurements.
//!
//! The library holds the science, which knows nothing of processes:
//! - [`dataset`]: the `wbv-dataset/1` on-disk format (read, validate, write).
//! - [`summary`]: what `coordinator inspect` says of a loaded dataset.
//! - [`key`]: the `wbv-key/1` answer key of a generated dataset (the truth, typed).
//! - [`targets`]: preprocessed recordings in one flat buffer, shareable in place.
//! - [`preprocess`]: bias removal, zero-phase filtering, alignment, averages.
//! - [`dsp`]: Butterworth design and `filtfilt`, Welch spectra, FFT peaks.
//! - [`metrics`]: PCC, normalised RMSD, correlation percent.
//! - [`comfort`]: ISO 2631-1 / BS 6841 frequency weightings, a_w, MTVV, VDV,
//!   crest factor and the Annex C comfort bands.
//! - [`model`]: lumped occupant models and the published model library.
//! - [`contract`]: how a dataset's channels and segments join a model's sites
//!   and masses, stated and checked (`--sites`, mass checks, placement hint).
//! - [`sim`]: exact discretisation of linear models, nonlinear integration.
//! - [`diagnose`]: the sim-to-real gap diagnosis (which unmodelled effect).
//! - [`plots`]: SVG plots of the diagnosis and of the fit.
//! - [`armax`]: ARMAX estimation (prediction-error method), order search, Bode data.
//! - [`campaign`]: plans of many (dataset, job) items, their journal and summary.
//! - [`transmissibility`]: H1 transmissibility and coherence from records, curve files,
//!   frequency-domain model fits (ISO 5982).
//! - [`work`]: the work envelope — typed items, batch backends, one typed dispatch.
//! - [`jobs`]: every kind of work item, for the worker's side of the envelope.
//! - `ipc` (cargo feature `ipc`, on by default): the process transport
//!   (shared-memory store, work protocol, worker pool, the child roles);
//!   the science above never depends on it.

pub mod armax;
pub mod campaign;
pub mod comfort;
pub mod contract;
pub mod dataset;
pub mod diagnose;
pub mod dsp;
pub mod fit;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod jobs;
pub mod key;
pub mod metrics;
pub mod model;
pub mod plots;
pub mod preprocess;
pub mod sim;
pub mod summary;
pub mod targets;
pub mod transmissibility;
pub mod work;
