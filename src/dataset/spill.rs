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
        let file = tempfile::tempfile().map_err(|e| DatasetError::io(&name(), "create", e))?;
        let mut out = BufWriter::new(&file);
        let mut slots = Vec::with_capacity(manifest.trials.len());
        let mut offset = 0u64;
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
                for ch in &t.channels {
                    for v in ch {
                        out.write_all(&v.to_le_bytes())
                            .map_err(|e| DatasetError::io(&name(), "write", e))?;
                    }
                }
                slots.push(Slot {
                    offset,
                    samples: t.len(),
                    t0_s: t.t0_s,
                });
                offset += (t.len() * t.channels.len() * 8) as u64;
            }
        }
        out.flush()
            .map_err(|e| DatasetError::io(&name(), "write", e))?;
        drop(out);
        Ok(Spill {
            file,
            slots,
            channels: manifest.channels.len(),
            manifest: manifest.clone(),
        })
    }

    /// Trial `i` of the manifest, as read.
    pub fn trial(&self, i: usize) -> Result<Trial, DatasetError> {
        let slot = self.slots[i];
        let mut bytes = vec![0u8; slot.samples * self.channels * 8];
        self.file
            .read_exact_at(&mut bytes, slot.offset)
            .map_err(|e| DatasetError::io(&name(), "read", e))?;
        let mut values = bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
        let channels = (0..self.channels)
            .map(|_| values.by_ref().take(slot.samples).collect())
            .collect();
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
