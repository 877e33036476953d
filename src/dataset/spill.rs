//! A dataset read trial by trial into a temporary binary file, for work
//! that visits the trials several times in bounded memory (the streamed
//! preprocessing, [`crate::preprocess::stream`]): each trial file is parsed
//! and checked once, then read back as raw `f64`s in microseconds instead
//! of parsed again. The file is anonymous (unlinked at once) and goes when
//! the [`Spill`] is dropped; it lives in the page cache or on disk, not in
//! the process's memory.

use super::read::read_trial_at;
use super::{DatasetError, Manifest, Trial};
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// Trial files parsed in parallel at once (written in manifest order).
const CHUNK: usize = 64;

/// Where each trial sits in the spill file.
#[derive(Clone, Copy, Debug)]
struct Slot {
    offset: u64,
    samples: usize,
    t0_s: f64,
}

/// Every trial of a dataset, parsed once, stored as raw `f64`s.
#[derive(Debug)]
pub struct Spill {
    file: File,
    slots: Vec<Slot>,
    channels: usize,
    manifest: Manifest,
}

/// The name errors give the spill file (it has none on disk).
fn name() -> PathBuf {
    PathBuf::from("<temporary spill file of the dataset's trials>")
}

impl Spill {
    /// Reads and checks every trial file of `manifest` in `dir` (in
    /// parallel, stopping at the first bad file in manifest order),
    /// calling `visit` on each trial in manifest order.
    pub fn create(
        dir: &Path,
        manifest: &Manifest,
        mut visit: impl FnMut(usize, &Trial),
    ) -> Result<Self, DatasetError> {
        let mut out = SpillWriter::new(manifest)?;
        let n = manifest.trials.len();
        for start in (0..n).step_by(CHUNK) {
            let end = (start + CHUNK).min(n);
            let trials: Vec<Result<Trial, DatasetError>> = (start..end)
                .into_par_iter()
                .map(|i| read_trial_at(dir, manifest, i))
                .collect();
            for (i, t) in (start..end).zip(trials) {
                let t = t?;
                visit(i, &t);
                out.push(&t)?;
            }
        }
        out.finish()
    }

    /// Trial `i` of the manifest, as read.
    ///
    /// Each channel is read straight into its own vector (a byte buffer
    /// decoded into the channels was two allocations and a copy per read;
    /// the streamed preprocessing reads every trial six times).
    pub fn trial(&self, i: usize) -> Result<Trial, DatasetError> {
        let slot = self.slots[i];
        let mut offset = slot.offset;
        let mut channels = Vec::with_capacity(self.channels);
        for _ in 0..self.channels {
            let mut ch = vec![0.0f64; slot.samples];
            self.file
                .read_exact_at(bytemuck::cast_slice_mut(&mut ch), offset)
                .map_err(|e| DatasetError::io(&name(), "read", e))?;
            if cfg!(target_endian = "big") {
                for v in &mut ch {
                    *v = f64::from_bits(u64::from_le(v.to_bits()));
                }
            }
            offset += (slot.samples * 8) as u64;
            channels.push(ch);
        }
        let entry = &self.manifest.trials[i];
        Ok(Trial {
            subject: entry.subject.clone(),
            trial: entry.trial,
            t0_s: slot.t0_s,
            channels,
        })
    }

    /// The dataset's manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }
}

/// A [`Spill`] being written: its trials pushed in manifest order (the
/// streamed preprocessing spills the filtered trials too, so that it
/// filters each trial once).
pub struct SpillWriter {
    out: BufWriter<File>,
    slots: Vec<Slot>,
    offset: u64,
    manifest: Manifest,
}

impl SpillWriter {
    /// An empty spill file for the trials of `manifest`.
    pub fn new(manifest: &Manifest) -> Result<Self, DatasetError> {
        let file = tempfile::tempfile().map_err(|e| DatasetError::io(&name(), "create", e))?;
        Ok(SpillWriter {
            out: BufWriter::new(file),
            slots: Vec::with_capacity(manifest.trials.len()),
            offset: 0,
            manifest: manifest.clone(),
        })
    }

    /// Appends `t`, the manifest's next trial (its channels as many as the
    /// manifest's, each as long as `t.len()`).
    pub fn push(&mut self, t: &Trial) -> Result<(), DatasetError> {
        for ch in &t.channels {
            write_channel(&mut self.out, ch).map_err(|e| DatasetError::io(&name(), "write", e))?;
        }
        self.slots.push(Slot {
            offset: self.offset,
            samples: t.len(),
            t0_s: t.t0_s,
        });
        self.offset += (t.len() * t.channels.len() * 8) as u64;
        Ok(())
    }

    /// The spill of the trials pushed.
    pub fn finish(self) -> Result<Spill, DatasetError> {
        let file = self
            .out
            .into_inner()
            .map_err(|e| DatasetError::io(&name(), "write", e.into_error()))?;
        Ok(Spill {
            file,
            slots: self.slots,
            channels: self.manifest.channels.len(),
            manifest: self.manifest,
        })
    }
}

/// Writes `ch`'s values little-endian, as [`Spill::trial`] reads them.
fn write_channel(out: &mut impl Write, ch: &[f64]) -> std::io::Result<()> {
    if cfg!(target_endian = "little") {
        out.write_all(bytemuck::cast_slice(ch))
    } else {
        ch.iter().try_for_each(|v| out.write_all(&v.to_le_bytes()))
    }
}
