//! The journal: a line per event of an item (started, done, failed), each
//! line carrying a checksum of itself so that a truncated or corrupt line
//! is detected and ignored (its item is then redone).
//!
//! Line format: `<first 16 hex digits of SHA-256 of JSON> <JSON>`. Every
//! append rewrites the writer's current file through a temporary file,
//! fsync and an atomic rename, so a crash leaves the old file or the new one.
//!
//! A writer's journal is a series of segments of at most [`SEGMENT_LINES`]
//! lines each: `journal.log` (or a Slurm shard's `journal.shard-I-of-N.log`),
//! then `journal.seg-000001.log`, `journal.seg-000002.log`, … (the shard's
//! `journal.shard-I-of-N.seg-000001.log`, …). Once a segment is full the next
//! entry starts the next one, so an append rewrites at most
//! [`SEGMENT_LINES`] lines whatever the campaign's size (rewriting one file
//! whole was quadratic: ≈ 0.6 GB written over 1 000 items, derived). Full
//! segments are never written again: a corrupt line in one stays there, is
//! reported at every read and its item is redone (the redone entry goes to
//! the current segment).
//!
//! A campaign directory may hold several journals (one per writer: a whole
//! run or a Slurm shard), all named `journal*.log`; readers take every file
//! together, in name order (a writer's segments in order).

use serde::{Deserialize, Serialize};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// What happened to an item.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Work began (the writer may since have died).
    Started,
    /// The report was written.
    Done,
    /// The analysis failed; the error is recorded.
    Failed,
}

/// One journal line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// The item's key.
    pub item: String,
    /// The item's identity (analysis, options, dataset content).
    pub identity: String,
    /// The event.
    pub status: Status,
    /// When the item started, seconds since the Unix epoch.
    pub started_unix_s: f64,
    /// Seconds from start to this event (0 for `started`).
    pub seconds: f64,
    /// SHA-256 of the report (`done`).
    pub report_sha256: Option<String>,
    /// The error (`failed`).
    pub error: Option<String>,
    /// The journal's writer (its lock name), to tell a live run from a dead one.
    pub writer: String,
}

/// Lines per journal segment: the most lines one append rewrites.
pub const SEGMENT_LINES: usize = 64;

/// A journal file and the entries of every journal of its directory.
#[derive(Debug)]
pub struct Journal {
    /// This writer's first segment (its journal's name).
    base: PathBuf,
    /// This writer's current segment: 0 is `base`.
    segment: u32,
    /// The current segment's intact lines, verbatim.
    own: Vec<String>,
    /// Entries of all the directory's journals, in read order.
    pub entries: Vec<Entry>,
    /// Lines that failed their checksum or did not parse, as (file, line number).
    pub corrupt: Vec<(PathBuf, usize)>,
}

/// The checksum field of a line holding `json`.
fn checksum(json: &str) -> String {
    super::hash::bytes(json.as_bytes())[..16].to_string()
}

/// Parses one line; `None` if truncated or corrupt.
fn parse_line(line: &str) -> Option<Entry> {
    let (sum, json) = line.split_once(' ')?;
    if sum != checksum(json) {
        return None;
    }
    serde_json::from_str(json).ok()
}

/// The journal file names of `dir`, sorted.
fn journal_files(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("journal") && n.ends_with(".log"))
            })
            .collect(),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(e),
    };
    files.sort();
    Ok(files)
}

/// The file of segment `k` of the journal `base` (`journal.log` →
/// `journal.seg-000001.log` for `k` = 1; 0 is `base` itself).
fn segment_path(base: &Path, k: u32) -> PathBuf {
    match k {
        0 => base.to_path_buf(),
        k => base.with_file_name(format!("{}.seg-{k:06}.log", stem(base))),
    }
}

/// The file name of `base` without its `.log`.
fn stem(base: &Path) -> String {
    let name = base
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    match name.strip_suffix(".log") {
        Some(s) => s.to_string(),
        None => name,
    }
}

/// The last segment of the journal `base` among the files of its directory
/// (0 if it has none beyond `base`).
fn last_segment(base: &Path) -> io::Result<u32> {
    let dir = base.parent().unwrap_or(Path::new("."));
    let prefix = format!("{}.seg-", stem(base));
    Ok(journal_files(dir)?
        .iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let digits = name.strip_prefix(&prefix)?.strip_suffix(".log")?;
            match digits.bytes().all(|b| b.is_ascii_digit()) {
                true => digits.parse().ok(),
                false => None,
            }
        })
        .max()
        .unwrap_or(0))
}

impl Journal {
    /// Opens the journal at `path` for appending (to its last segment),
    /// reading every journal of its directory. A missing file is an empty
    /// journal.
    pub fn open(path: &Path) -> io::Result<Journal> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut j = Journal::read_dir(dir)?;
        j.base = path.to_path_buf();
        j.segment = last_segment(path)?;
        j.own = match std::fs::read_to_string(segment_path(path, j.segment)) {
            Ok(text) => text
                .lines()
                .filter(|l| parse_line(l).is_some())
                .map(str::to_string)
                .collect(),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(e),
        };
        Ok(j)
    }

    /// Reads every journal of `dir` (for status and merging).
    pub fn read_dir(dir: &Path) -> io::Result<Journal> {
        let mut entries = Vec::new();
        let mut corrupt = Vec::new();
        for file in journal_files(dir)? {
            let text = std::fs::read_to_string(&file)?;
            for (n, line) in text.lines().enumerate() {
                match parse_line(line) {
                    Some(e) => entries.push(e),
                    None => corrupt.push((file.clone(), n + 1)),
                }
            }
        }
        Ok(Journal {
            base: dir.join("journal.log"),
            segment: 0,
            own: Vec::new(),
            entries,
            corrupt,
        })
    }

    /// Appends `entry`: rewrites this writer's current segment through a
    /// temporary file, fsync and rename (its corrupt lines are dropped on
    /// the way), or starts the next segment if this one is full.
    pub fn append(&mut self, entry: Entry) -> io::Result<()> {
        let json = serde_json::to_string(&entry).map_err(io::Error::other)?;
        let (segment, mut lines) = match self.own.len() < SEGMENT_LINES {
            true => (self.segment, self.own.clone()),
            false => (self.segment + 1, Vec::new()),
        };
        lines.push(format!("{} {json}", checksum(&json)));
        let mut text = lines.join("\n");
        text.push('\n');
        write_atomic(&segment_path(&self.base, segment), text.as_bytes())?;
        (self.segment, self.own) = (segment, lines);
        self.entries.push(entry);
        Ok(())
    }

    /// The last `done` entry of `item` with `identity`, if any.
    pub fn done(&self, item: &str, identity: &str) -> Option<&Entry> {
        self.entries
            .iter()
            .rev()
            .find(|e| e.item == item && e.identity == identity && e.status == Status::Done)
    }

    /// The latest entry of `item` with `identity` (by start time, then by
    /// read order).
    pub fn latest(&self, item: &str, identity: &str) -> Option<&Entry> {
        self.entries
            .iter()
            .enumerate()
            .filter(|(_, e)| e.item == item && e.identity == identity)
            .max_by(|(i, a), (j, b)| {
                a.started_unix_s
                    .total_cmp(&b.started_unix_s)
                    .then((a.status != Status::Started).cmp(&(b.status != Status::Started)))
                    .then(i.cmp(j))
            })
            .map(|(_, e)| e)
    }
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, fsync,
/// rename, fsync of the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(item: &str, status: Status) -> Entry {
        Entry {
            item: item.into(),
            identity: "id".into(),
            status,
            started_unix_s: 1.0,
            seconds: 0.5,
            report_sha256: None,
            error: None,
            writer: "w".into(),
        }
    }

    #[test]
    fn journal_detects_a_corrupt_and_a_truncated_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal.log");
        let mut j = Journal::open(&path).unwrap();
        j.append(entry("a", Status::Done)).unwrap();
        j.append(entry("b", Status::Done)).unwrap();
        j.append(entry("c", Status::Done)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[0] = lines[0].replace("\"a\"", "\"x\""); // a flipped byte
        let cut = lines[2].len() / 2;
        lines[2].truncate(cut); // a torn write
        std::fs::write(&path, lines.join("\n")).unwrap();
        let j = Journal::open(&path).unwrap();
        let items: Vec<&str> = j.entries.iter().map(|e| e.item.as_str()).collect();
        assert_eq!(items, ["b"]);
        assert_eq!(j.corrupt.len(), 2);
        assert!(j.done("a", "id").is_none() && j.done("b", "id").is_some());
    }

    /// Each append rewrites at most one segment of [`SEGMENT_LINES`] lines
    /// (the whole journal was rewritten before: quadratic), a corrupt line
    /// in a full, older segment is still detected, and a reopened journal
    /// goes on in its last segment.
    #[test]
    fn journal_bytes_written_per_entry_stay_bounded() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal.log");
        let mut j = Journal::open(&path).unwrap();
        let item = |n: usize| format!("item-{n:06}");
        let line_len = {
            let json = serde_json::to_string(&entry(&item(0), Status::Done)).unwrap();
            checksum(&json).len() + 1 + json.len() + 1
        };
        for n in 0..3 * SEGMENT_LINES {
            j.append(entry(&item(n), Status::Done)).unwrap();
            // What this append wrote: its segment, rewritten whole.
            let written = std::fs::metadata(segment_path(&path, j.segment))
                .unwrap()
                .len();
            assert!(
                written as usize <= SEGMENT_LINES * line_len,
                "entry {n}: {written} bytes rewritten"
            );
        }
        let files = journal_files(dir.path()).unwrap();
        let names: Vec<_> = files.iter().map(|f| f.file_name().unwrap()).collect();
        assert_eq!(
            names,
            [
                "journal.log",
                "journal.seg-000001.log",
                "journal.seg-000002.log"
            ]
        );
        for f in &files {
            let lines = std::fs::read_to_string(f).unwrap().lines().count();
            assert_eq!(lines, SEGMENT_LINES, "{}", f.display());
        }
        // A flipped byte in the first (full) segment.
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.replacen(&item(5), &item(999_999), 1)).unwrap();
        let mut j = Journal::open(&path).unwrap();
        assert_eq!(j.corrupt, [(path.clone(), 6)]);
        assert!(j.done(&item(5), "id").is_none() && j.done(&item(6), "id").is_some());
        assert_eq!(j.entries.len(), 3 * SEGMENT_LINES - 1);
        // The redone item goes to a fourth segment; the corrupt line stays seen.
        j.append(entry(&item(5), Status::Done)).unwrap();
        let fourth = dir.path().join("journal.seg-000003.log");
        assert_eq!(std::fs::read_to_string(&fourth).unwrap().lines().count(), 1);
        let all = Journal::read_dir(dir.path()).unwrap();
        assert_eq!(all.corrupt, [(path, 6)]);
        assert!(all.done(&item(5), "id").is_some());
        assert_eq!(all.entries.len(), 3 * SEGMENT_LINES);
    }

    /// Two writers in one directory (a whole run and a Slurm shard) keep
    /// their own segments; readers take both.
    #[test]
    fn journal_segments_of_two_writers_stay_apart() {
        let dir = tempfile::tempdir().unwrap();
        let names = ["journal.log", "journal.shard-1-of-2.log"];
        for name in names {
            let mut j = Journal::open(&dir.path().join(name)).unwrap();
            for n in 0..SEGMENT_LINES + 1 {
                j.append(entry(&format!("{name}-{n}"), Status::Done))
                    .unwrap();
            }
        }
        for name in names {
            let j = Journal::open(&dir.path().join(name)).unwrap();
            assert_eq!((j.segment, j.own.len()), (1, 1), "{name}");
            assert_eq!(j.entries.len(), 2 * (SEGMENT_LINES + 1));
        }
        let files = journal_files(dir.path()).unwrap();
        let files: Vec<_> = files.iter().map(|f| f.file_name().unwrap()).collect();
        assert_eq!(
            files,
            [
                "journal.log",
                "journal.seg-000001.log",
                "journal.shard-1-of-2.log",
                "journal.shard-1-of-2.seg-000001.log"
            ]
        );
    }
}
