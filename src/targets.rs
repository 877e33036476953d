//! The targets: the averaged (or single-trial) recordings that the fits
//! and the ARMAX estimation aim at, laid out as one flat `f64` buffer plus a
//! JSON index so that the publisher can put them into shared memory once
//! and workers can read them in place ([`TargetView`]).

use crate::dataset::DatasetError;
use crate::dataset::{Dataset, Spill, Subject};
use crate::model::anthropometry::segments_for;
use crate::preprocess::average::Average;
use crate::preprocess::clip::{count_clipped, count_clipped_trial, ClipOptions, ClipWarning};
use crate::preprocess::stream::{stream, Streamed};
use crate::preprocess::PreprocessError;
use crate::preprocess::{Align, Header, ModeChoice, PreprocessOptions, Preprocessed};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Errors of the targets.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// A series of the wrong shape.
    #[error("target `{id}`: expected {channels} outputs and standard errors of {len} samples")]
    Shape {
        /// Target id.
        id: String,
        /// Output channels of the store.
        channels: usize,
        /// Samples of its input.
        len: usize,
    },
    /// A published index that is not JSON of the expected layout.
    #[error("bad target index")]
    Index(#[source] serde_json::Error),
    /// An index that points past the end of the buffer.
    #[error("target `{id}` needs {need} values, the buffer has {have}")]
    Buffer {
        /// Target id.
        id: String,
        /// Values it needs.
        need: usize,
        /// Values the buffer has.
        have: usize,
    },
    /// A target index beyond the store.
    #[error("no target {0}")]
    Missing(usize),
    /// An output channel the targets do not have.
    #[error("no output channel `{name}` (the targets have {channels:?})")]
    Channel {
        /// The channel asked for.
        name: String,
        /// The targets' channels.
        channels: Vec<String>,
    },
    /// The dataset could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The dataset could not be preprocessed.
    #[error("cannot preprocess {}", dir.display())]
    Preprocess {
        /// The dataset directory.
        dir: PathBuf,
        /// Why.
        #[source]
        source: Box<PreprocessError>,
    },
}

/// What a target averages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetKind {
    /// The average of every trial of the dataset.
    Population,
    /// The average of one subject's trials.
    Subject,
    /// One trial.
    Trial,
}

/// Description of one target inside the flat buffer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetMeta {
    /// `population`, a subject id, or `<subject>/<trial>`.
    pub id: String,
    /// What it averages.
    pub kind: TargetKind,
    /// The subject (for subject and trial targets).
    pub subject: Option<String>,
    /// Trials averaged.
    pub trials: usize,
    /// Body mass, kg (the mean over subjects for the population).
    pub mass_kg: f64,
    /// Segment masses by site name, kg (means for the population).
    pub segments_kg: BTreeMap<String, f64>,
    /// The manifest's own `segments_kg` (means over the subjects that give
    /// each, for the population): what the model library scales with
    /// ([`crate::model::library::by_name`]).
    #[serde(default)]
    pub given_segments_kg: BTreeMap<String, f64>,
    /// Largest |seat acceleration| of the trials, m/s² (mean for averages).
    pub peak_input: f64,
    /// Samples per series.
    pub len: usize,
    /// Offset of the target's first series in the buffer.
    pub offset: usize,
}

/// The index of a target buffer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetIndex {
    /// The dataset's name.
    pub dataset: String,
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Time of the first sample relative to the event onset, s.
    pub t0_s: f64,
    /// The input channel (seat).
    pub input: String,
    /// The measured output channels, in buffer order.
    pub channels: Vec<String>,
    /// The targets.
    pub targets: Vec<TargetMeta>,
    /// How the trials were preprocessed (transient: onset-aligned
    /// averages; continuous: whole single trials).
    #[serde(default = "transient")]
    pub preprocessing: ModeChoice,
}

/// What an index without a `preprocessing` field was made with.
fn transient() -> ModeChoice {
    ModeChoice {
        mode: crate::preprocess::Mode::Transient,
        reason: "onset-aligned averages".into(),
    }
}

/// One target's series: input, then each output mean, then each output
/// standard error (all `len` long).
#[derive(Clone, Debug, PartialEq)]
pub struct TargetSeries {
    /// Description (its `len` and `offset` are set by [`TargetStore::push`]).
    pub meta: TargetMeta,
    /// Seat acceleration.
    pub input: Vec<f64>,
    /// Mean output per channel.
    pub outputs: Vec<Vec<f64>>,
    /// Standard error of the mean per channel (zero for single trials).
    pub se: Vec<Vec<f64>>,
}

impl TargetSeries {
    /// A target from an average of trials: the mean of channel `input` as
    /// input, the means and standard errors of the `outputs` channels.
    pub fn from_average(meta: TargetMeta, avg: &Average, input: usize, outputs: &[usize]) -> Self {
        TargetSeries {
            meta,
            input: avg.channels[input].mean.clone(),
            outputs: outputs
                .iter()
                .map(|&c| avg.channels[c].mean.clone())
                .collect(),
            se: outputs
                .iter()
                .map(|&c| avg.channels[c].se.clone())
                .collect(),
        }
    }
}

/// Owned targets: an index and the flat buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetStore {
    index: TargetIndex,
    data: Vec<f64>,
}

impl TargetStore {
    /// An empty store for `channels` measured at `fs_hz`.
    pub fn new(dataset: &str, fs_hz: f64, t0_s: f64, input: &str, channels: Vec<String>) -> Self {
        TargetStore {
            index: TargetIndex {
                dataset: dataset.to_string(),
                fs_hz,
                t0_s,
                input: input.to_string(),
                channels,
                targets: Vec::new(),
                preprocessing: transient(),
            },
            data: Vec::new(),
        }
    }

    /// Appends a target; every series must have the input's length and one
    /// output and one standard error per channel.
    pub fn push(&mut self, mut t: TargetSeries) -> Result<(), TargetError> {
        let len = t.input.len();
        let nc = self.index.channels.len();
        if t.outputs.len() != nc
            || t.se.len() != nc
            || t.outputs.iter().chain(&t.se).any(|s| s.len() != len)
        {
            return Err(TargetError::Shape {
                id: t.meta.id,
                channels: nc,
                len,
            });
        }
        t.meta.len = len;
        t.meta.offset = self.data.len();
        self.data.extend_from_slice(&t.input);
        for s in t.outputs.iter().chain(&t.se) {
            self.data.extend_from_slice(s);
        }
        self.index.targets.push(t.meta);
        Ok(())
    }

    /// Renames the output channels and every target's segment names (how
    /// a dataset's names join a model's); the series are untouched.
    pub fn rename(&mut self, channel: impl Fn(&str) -> String, segment: impl Fn(&str) -> String) {
        let index = &mut self.index;
        for c in &mut index.channels {
            *c = channel(c);
        }
        let rename = |m: &BTreeMap<String, f64>| -> BTreeMap<String, f64> {
            m.iter().map(|(k, v)| (segment(k), *v)).collect()
        };
        for t in &mut index.targets {
            t.segments_kg = rename(&t.segments_kg);
            t.given_segments_kg = rename(&t.given_segments_kg);
        }
    }

    /// The index.
    pub fn index(&self) -> &TargetIndex {
        &self.index
    }

    /// The index as JSON and the flat buffer, for publishing.
    pub fn to_parts(&self) -> (Vec<u8>, Vec<f64>) {
        let index = serde_json::to_vec(&self.index).expect("the index serialises");
        (index, self.data.clone())
    }

    /// A view of the store itself.
    pub fn view(&self) -> TargetView<'_> {
        TargetView {
            index: self.index.clone(),
            data: &self.data,
        }
    }
}

/// Targets read in place from a buffer (shared memory in a worker).
#[derive(Clone, Debug)]
pub struct TargetView<'a> {
    /// The index.
    pub index: TargetIndex,
    data: &'a [f64],
}

impl<'a> TargetView<'a> {
    /// Reads the JSON index and checks it against the buffer.
    pub fn from_parts(index: &[u8], data: &'a [f64]) -> Result<Self, TargetError> {
        let index: TargetIndex = serde_json::from_slice(index).map_err(TargetError::Index)?;
        let nc = index.channels.len();
        for t in &index.targets {
            let need = t.offset + t.len * (1 + 2 * nc);
            if need > data.len() {
                return Err(TargetError::Buffer {
                    id: t.id.clone(),
                    need,
                    have: data.len(),
                });
            }
        }
        Ok(TargetView { index, data })
    }

    fn series(&self, target: usize, k: usize) -> Result<&'a [f64], TargetError> {
        let t = self
            .index
            .targets
            .get(target)
            .ok_or(TargetError::Missing(target))?;
        let start = t.offset + k * t.len;
        Ok(&self.data[start..start + t.len])
    }

    /// The metadata of target `target`.
    pub fn meta(&self, target: usize) -> Result<&TargetMeta, TargetError> {
        self.index
            .targets
            .get(target)
            .ok_or(TargetError::Missing(target))
    }

    /// Seat acceleration of target `target`.
    pub fn input(&self, target: usize) -> Result<&'a [f64], TargetError> {
        self.series(target, 0)
    }

    /// Mean output of channel `c`.
    pub fn output(&self, target: usize, c: usize) -> Result<&'a [f64], TargetError> {
        self.series(target, 1 + c)
    }

    /// Standard error of channel `c`.
    pub fn se(&self, target: usize, c: usize) -> Result<&'a [f64], TargetError> {
        self.series(target, 1 + self.index.channels.len() + c)
    }

    /// Index of the output channel called `name`.
    pub fn channel(&self, name: &str) -> Option<usize> {
        self.index.channels.iter().position(|c| c == name)
    }

    /// Index of the output channel called `name`, or an error naming the
    /// channels there are.
    pub fn require_channel(&self, name: &str) -> Result<usize, TargetError> {
        self.channel(name).ok_or_else(|| TargetError::Channel {
            name: name.to_string(),
            channels: self.index.channels.clone(),
        })
    }
}

/// Target metadata from the manifest: the population's means over the
/// subjects with trials, each subject's own values (shared by the
/// in-memory [`TargetStore::from_preprocessed`] and the streamed
/// [`TargetStream`]).
struct Metas<'a> {
    subjects: Vec<&'a Subject>,
    seg_mean: BTreeMap<String, f64>,
    given_mean: BTreeMap<String, f64>,
}

/// The manifest's subject `id`.
fn subject_of<'a>(m: &'a crate::dataset::Manifest, id: &str) -> Option<&'a Subject> {
    m.subjects.iter().find(|s| s.id == id)
}

/// Largest |sample| of a series.
fn peak(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Mean of peaks (0 for none).
fn mean_peak(peaks: impl Iterator<Item = f64>) -> f64 {
    let p: Vec<f64> = peaks.collect();
    p.iter().sum::<f64>() / p.len().max(1) as f64
}

impl<'a> Metas<'a> {
    /// `subjects`: the manifest's subjects with trials, in manifest order.
    fn new(subjects: Vec<&'a Subject>) -> Self {
        let mut seg_mean: BTreeMap<String, f64> = BTreeMap::new();
        for s in &subjects {
            for (k, v) in segments_for(s) {
                *seg_mean.entry(k).or_default() += v / subjects.len() as f64;
            }
        }
        let mut given_mean: BTreeMap<String, (f64, usize)> = BTreeMap::new();
        for s in &subjects {
            for (k, v) in s.segments_kg.iter().flatten() {
                let e = given_mean.entry(k.clone()).or_default();
                e.0 += v;
                e.1 += 1;
            }
        }
        let given_mean: BTreeMap<String, f64> = given_mean
            .into_iter()
            .map(|(k, (sum, n))| (k, sum / n as f64))
            .collect();
        Metas {
            subjects,
            seg_mean,
            given_mean,
        }
    }

    /// The metadata of target `id` (of `subject`, or the population).
    fn meta(
        &self,
        id: &str,
        kind: TargetKind,
        subject: Option<&Subject>,
        n: usize,
        peak_input: f64,
    ) -> TargetMeta {
        let subjects = &self.subjects;
        TargetMeta {
            id: id.to_string(),
            kind,
            subject: subject.map(|s| s.id.clone()),
            trials: n,
            mass_kg: subject.map_or_else(
                || subjects.iter().map(|s| s.mass_kg).sum::<f64>() / subjects.len().max(1) as f64,
                |s| s.mass_kg,
            ),
            segments_kg: subject.map_or_else(|| self.seg_mean.clone(), segments_for),
            given_segments_kg: subject.map_or_else(
                || self.given_mean.clone(),
                |s| s.segments_kg.clone().unwrap_or_default(),
            ),
            peak_input,
            len: 0,
            offset: 0,
        }
    }
}

impl TargetStore {
    /// The fit targets of a preprocessed dataset: the population average
    /// first, then each subject's average, then (with `trials`) every
    /// single trial; continuous records (no averages) give every single
    /// trial whatever `trials` says. Outputs are every channel but the
    /// input; averages carry their standard errors, single trials zeros.
    /// Segment masses come from the manifest or Winter's table; the
    /// population's are the subjects' means.
    pub fn from_preprocessed(
        ds: &Dataset,
        pre: &Preprocessed,
        trials: bool,
    ) -> Result<Self, TargetError> {
        let mut store = Self::for_header(&ds.manifest.name, &pre.header);
        let outputs = store.outputs(&pre.header.channels);
        let subject = |id: &str| subject_of(&ds.manifest, id);
        let peak_of = |id: Option<&str>| {
            mean_peak(
                pre.trials
                    .iter()
                    .filter(|t| id.is_none_or(|id| t.subject == id))
                    .map(|t| peak(&t.channels[pre.header.input])),
            )
        };
        let from_average =
            |meta, avg: &Average| TargetSeries::from_average(meta, avg, pre.header.input, &outputs);
        let metas = Metas::new(
            pre.subjects
                .iter()
                .filter_map(|s| subject(&s.subject))
                .collect(),
        );
        if let Some(population) = &pre.population {
            store.push(from_average(
                metas.meta(
                    "population",
                    TargetKind::Population,
                    None,
                    population.n_trials,
                    peak_of(None),
                ),
                population,
            ))?;
        }
        for sa in &pre.subjects {
            let s = subject(&sa.subject);
            store.push(from_average(
                metas.meta(
                    &sa.subject,
                    TargetKind::Subject,
                    s,
                    sa.average.n_trials,
                    peak_of(Some(&sa.subject)),
                ),
                &sa.average,
            ))?;
        }
        if trials || pre.population.is_none() {
            for t in &pre.trials {
                let s = subject(&t.subject);
                store.push(TargetSeries {
                    meta: metas.meta(
                        &format!("{}/{}", t.subject, t.trial),
                        TargetKind::Trial,
                        s,
                        1,
                        peak(&t.channels[pre.header.input]),
                    ),
                    input: t.channels[pre.header.input].clone(),
                    outputs: outputs.iter().map(|&c| t.channels[c].clone()).collect(),
                    se: vec![vec![0.0; t.channels[pre.header.input].len()]; outputs.len()],
                })?;
            }
        }
        Ok(store)
    }

    /// An empty store of a preprocessed dataset's output channels (every
    /// channel but `input`).
    fn for_header(dataset: &str, h: &Header) -> Self {
        let mut store = TargetStore::new(
            dataset,
            h.fs_hz,
            h.time_s.first().copied().unwrap_or(0.0),
            &h.channels[h.input],
            h.channels
                .iter()
                .enumerate()
                .filter(|&(c, _)| c != h.input)
                .map(|(_, n)| n.clone())
                .collect(),
        );
        store.index.preprocessing = h.mode.clone();
        store
    }

    /// Indices into `channels` (the preprocessed ones) of the store's outputs.
    fn outputs(&self, channels: &[String]) -> Vec<usize> {
        self.index
            .channels
            .iter()
            .filter_map(|o| channels.iter().position(|c| c == o))
            .collect()
    }
}

/// Why a streamed preprocessing stopped (mapped to [`TargetError`]).
enum Failure {
    Read(DatasetError),
    Preprocess(PreprocessError),
}

impl From<DatasetError> for Failure {
    fn from(e: DatasetError) -> Self {
        Failure::Read(e)
    }
}

impl From<PreprocessError> for Failure {
    fn from(e: PreprocessError) -> Self {
        Failure::Preprocess(e)
    }
}

impl Failure {
    fn at(self, dir: &std::path::Path) -> TargetError {
        match self {
            Failure::Read(e) => TargetError::Dataset(e),
            Failure::Preprocess(source) => TargetError::Preprocess {
                dir: dir.to_path_buf(),
                source: Box::new(source),
            },
        }
    }
}

/// The targets of a transient dataset made a few subjects at a time, in
/// bounded memory: the trials are parsed once into a [`Spill`] and
/// preprocessed in passes ([`crate::preprocess::stream`]); then the
/// population's target ([`TargetStream::population`]) and any range of
/// subjects' targets ([`TargetStream::shard`]) are built on demand. Every
/// target is bit for bit the one [`TargetStore::load_with`] makes.
pub struct TargetStream {
    dir: PathBuf,
    spill: Spill,
    streamed: Streamed,
    /// Subjects with trials (manifest order) and their trials (manifest order).
    subjects: Vec<(String, Vec<usize>)>,
}

impl TargetStream {
    /// Reads and preprocesses the dataset `dir` as
    /// [`TargetStore::load_with`] does (with its clip warnings), or
    /// `Ok(None)` for continuous records (no averages to build), without
    /// reading a trial when the manifest alone says they are
    /// ([`crate::preprocess::mode::continuous_by_manifest`]).
    pub fn open(
        dir: &std::path::Path,
        opts: &PreprocessOptions,
    ) -> Result<Option<(Self, Vec<ClipWarning>)>, TargetError> {
        let manifest = crate::dataset::read_manifest(dir)?;
        if crate::preprocess::mode::continuous_by_manifest(opts.align, &manifest.excitation.kind) {
            // Road rides and the like: nothing to stream, and no trial
            // read here (the caller loads them into memory, once).
            return Ok(None);
        }
        let clip = ClipOptions::default();
        let mut warnings = Vec::new();
        let spill = Spill::create(dir, &manifest, |i, t| {
            warnings.extend(
                count_clipped_trial(&manifest.channels, i, t, &clip)
                    .iter()
                    .filter_map(|c| c.warning()),
            );
        })?;
        let read = |i: usize| spill.trial(i).map_err(Failure::from);
        let Some(streamed) = stream(&manifest, &read, opts).map_err(|e| e.at(dir))? else {
            return Ok(None);
        };
        let mut at: BTreeMap<&str, usize> = BTreeMap::new();
        let mut subjects: Vec<(String, Vec<usize>)> = Vec::new();
        for s in &manifest.subjects {
            at.insert(&s.id, subjects.len());
            subjects.push((s.id.clone(), Vec::new()));
        }
        for (i, t) in manifest.trials.iter().enumerate() {
            if let Some(&k) = at.get(t.subject.as_str()) {
                subjects[k].1.push(i);
            }
        }
        subjects.retain(|(_, trials)| !trials.is_empty());
        let me = TargetStream {
            dir: dir.to_path_buf(),
            spill,
            streamed,
            subjects,
        };
        Ok(Some((me, warnings)))
    }

    /// Ids of the subjects with trials, manifest order (one target each).
    pub fn subjects(&self) -> impl ExactSizeIterator<Item = &str> {
        self.subjects.iter().map(|(id, _)| id.as_str())
    }

    fn metas(&self) -> Metas<'_> {
        let m = self.spill.manifest();
        Metas::new(
            self.subjects
                .iter()
                .filter_map(|(id, _)| subject_of(m, id))
                .collect(),
        )
    }

    fn empty(&self) -> TargetStore {
        TargetStore::for_header(&self.spill.manifest().name, &self.streamed.header)
    }

    /// The dataset's name.
    pub fn dataset(&self) -> String {
        self.spill.manifest().name.clone()
    }

    /// A store holding the targets of subjects `range` (indices into
    /// [`TargetStream::subjects`]), in order, after the population's with
    /// `population` (the whole range with it: [`TargetStore::load_with`]'s
    /// store).
    pub fn shard(
        &self,
        range: std::ops::Range<usize>,
        population: bool,
    ) -> Result<TargetStore, TargetError> {
        let s = &self.streamed;
        let mut store = self.empty();
        let outputs = store.outputs(&s.header.channels);
        let metas = self.metas();
        if population {
            let meta = metas.meta(
                "population",
                TargetKind::Population,
                None,
                s.population.n_trials,
                mean_peak(s.peaks.iter().copied()),
            );
            store.push(TargetSeries::from_average(
                meta,
                &s.population,
                s.header.input,
                &outputs,
            ))?;
        }
        for (id, trials) in &self.subjects[range] {
            let avg = s.average::<Failure>(trials).map_err(|e| e.at(&self.dir))?;
            let meta = metas.meta(
                id,
                TargetKind::Subject,
                subject_of(self.spill.manifest(), id),
                avg.n_trials,
                mean_peak(trials.iter().map(|&i| s.peaks[i])),
            );
            store.push(TargetSeries::from_average(
                meta,
                &avg,
                s.header.input,
                &outputs,
            ))?;
        }
        Ok(store)
    }
}

impl TargetStore {
    /// Reads a dataset directory, preprocesses it with the defaults of
    /// [`PreprocessOptions`] but the alignment `align` and builds its
    /// targets (see [`TargetStore::from_preprocessed`]); also returns a
    /// warning for every trial and channel with clipped samples.
    pub fn load(
        dir: &std::path::Path,
        trials: bool,
        align: Align,
    ) -> Result<(Self, Vec<ClipWarning>), TargetError> {
        let opts = PreprocessOptions {
            align,
            ..PreprocessOptions::default()
        };
        Self::load_with(dir, trials, &opts)
    }

    /// [`TargetStore::load`] with every preprocessing option given (an
    /// ARMAX study of raw random vibration keeps its records unfiltered).
    pub fn load_with(
        dir: &std::path::Path,
        trials: bool,
        opts: &PreprocessOptions,
    ) -> Result<(Self, Vec<ClipWarning>), TargetError> {
        let ds = crate::dataset::read(dir)?;
        let warnings = count_clipped(&ds, &ClipOptions::default())
            .iter()
            .filter_map(|c| c.warning())
            .collect();
        let pre =
            crate::preprocess::preprocess(&ds, opts).map_err(|source| TargetError::Preprocess {
                dir: dir.to_path_buf(),
                source: Box::new(source),
            })?;
        Ok((Self::from_preprocessed(&ds, &pre, trials)?, warnings))
    }
}
