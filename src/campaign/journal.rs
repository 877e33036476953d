//! The journal: a line per event of an item (started, done, failed), each
//! line carrying a checksum of itself so that a truncated or corrupt line
//! is detected and ignored (its item is then redone).
//!
//! Line format: `<first 16 hex digits of SHA-256 of JSON> <JSON>`. Every
//! append rewrites the file through a temporary file, fsync and an atomic
//! rename, so a crash leaves the old journal or the new one.
//!
//! A campaign directory may hold several journals (one per writer: a whole
//! run or a Slurm shard), named `journal*.log`; readers take them together.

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

/// A journal file and the entries of every journal of its directory.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    /// This writer's lines, verbatim.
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

impl Journal {
    /// Opens the journal at `path` for appending, reading every journal of
    /// its directory. A missing file is an empty journal.
    pub fn open(path: &Path) -> io::Result<Journal> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut j = Journal::read_dir(dir)?;
        j.path = path.to_path_buf();
        j.own = match std::fs::read_to_string(path) {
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
            path: dir.join("journal.log"),
            own: Vec::new(),
            entries,
            corrupt,
        })
    }

    /// Appends `entry`: rewrites this writer's file through a temporary
    /// file, fsync and rename (corrupt lines are dropped on the way).
    pub fn append(&mut self, entry: Entry) -> io::Result<()> {
        let json = serde_json::to_string(&entry).map_err(io::Error::other)?;
        let mut lines = self.own.clone();
        lines.push(format!("{} {json}", checksum(&json)));
        let mut text = lines.join("\n");
        text.push('\n');
        write_atomic(&self.path, text.as_bytes())?;
        self.own = lines;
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
}
