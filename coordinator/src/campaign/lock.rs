//! A campaign directory's lock file: the holder's pid and host.

use anyhow::{bail, Context};
use std::io::Write;
use std::path::{Path, PathBuf};

pub(super) fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

fn pid_alive(pid: i32) -> bool {
    // kill(pid, 0) probes without signalling; EPERM means it exists.
    pid > 0
        && (unsafe { libc::kill(pid, 0) } == 0
            || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// A campaign directory's lock: a file with the holder's pid and host,
/// removed on drop. A lock whose process is gone (same host) is stale and
/// taken over.
///
/// Taken atomically: the pid and host are written to a temporary file in
/// the same directory, which is then hard-linked to the lock's name (the
/// link fails if the name exists), so a lock file is never seen empty or
/// half written. A stale lock is removed only by a run holding `flock` on
/// that very file and seeing it still in place and still stale, so two runs
/// taking over one stale lock cannot remove each other's new one.
pub(super) struct Lock {
    path: PathBuf,
}

/// Who holds a lock file, if a live process on this host (or any process
/// on another host, which cannot be checked) does.
pub(super) fn live_holder(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    holder_of(&text)
}

fn holder_of(text: &str) -> Option<String> {
    let mut it = text.split_whitespace();
    let pid: i32 = it.next()?.parse().ok()?;
    let host = it.next().unwrap_or("").to_string();
    if host == hostname() && !pid_alive(pid) {
        return None;
    }
    Some(format!("pid {pid} on host {host}"))
}

fn in_use(dir: &Path, who: &str, lock: &Path) -> anyhow::Error {
    anyhow::anyhow!(
        "{} is in use by another campaign ({who}, lock {}); if that process is gone, remove the lock file",
        dir.display(),
        lock.display()
    )
}

/// A temporary file beside the lock holding `pid host`, synced; removed on
/// drop (the lock itself is a second link to it).
struct PidFile(PathBuf);

impl PidFile {
    fn write(dir: &Path, name: &str) -> anyhow::Result<PidFile> {
        static SERIAL: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let serial = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = dir.join(format!(".{name}.{}.{serial}.tmp", std::process::id()));
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let file = PidFile(path);
        writeln!(f, "{} {}", std::process::id(), hostname())?;
        f.sync_all()?;
        Ok(file)
    }
}

impl Drop for PidFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Removes the lock at `path` if it is stale: under `flock` on the file,
/// and only if `path` still names that file and it is still stale. Returns
/// the live holder instead when there is one. A lock gone meanwhile is
/// fine (the caller tries to link again).
fn remove_if_stale(path: &Path) -> anyhow::Result<Option<String>> {
    use std::os::unix::fs::MetadataExt;
    use std::os::unix::io::AsRawFd;
    let mut file = match std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("cannot open {}", path.display())),
    };
    // Blocks only while another run inspects the same stale file; released
    // when `file` is closed. Where the filesystem has no locks (ENOLCK), the
    // checks below still apply.
    let _ = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) };
    let mut text = String::new();
    std::io::Read::read_to_string(&mut file, &mut text)
        .with_context(|| format!("cannot read {}", path.display()))?;
    if let Some(who) = holder_of(&text) {
        return Ok(Some(who));
    }
    let same = match std::fs::metadata(path) {
        Ok(now) => {
            let held = file.metadata()?;
            now.ino() == held.ino() && now.dev() == held.dev()
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) => return Err(e).with_context(|| format!("cannot stat {}", path.display())),
    };
    if same {
        match std::fs::remove_file(path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e)
                    .with_context(|| format!("cannot remove stale lock {}", path.display()))
            }
        }
    }
    Ok(None)
}

impl Lock {
    pub(super) fn take(
        dir: &Path,
        name: &str,
        conflicts: &dyn Fn(&str) -> bool,
    ) -> anyhow::Result<Lock> {
        for e in std::fs::read_dir(dir)?.filter_map(Result::ok) {
            let other = e.file_name().to_string_lossy().into_owned();
            if other.ends_with(".lock") && other != name && conflicts(&other) {
                if let Some(who) = live_holder(&e.path()) {
                    return Err(in_use(dir, &who, &e.path()));
                }
            }
        }
        let path = dir.join(name);
        let pid_file = PidFile::write(dir, name)?;
        // Each round either links the lock, meets a live holder, or removes
        // a stale lock; a few rounds cover other runs taking over the same
        // stale lock at the same time.
        for _ in 0..8 {
            match std::fs::hard_link(&pid_file.0, &path) {
                Ok(()) => return Ok(Lock { path }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if let Some(who) = remove_if_stale(&path)? {
                        return Err(in_use(dir, &who, &path));
                    }
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("cannot create {}", path.display()))
                }
            }
        }
        bail!("cannot take the lock {}", path.display())
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Barrier};

    /// Runs `racers` threads taking `name` in `dir` at once; returns how many
    /// won, every winner holding its lock until all have tried.
    fn race(dir: &Path, racers: usize) -> usize {
        let barrier = Arc::new(Barrier::new(racers));
        let handles: Vec<_> = (0..racers)
            .map(|_| {
                let (dir, barrier) = (dir.to_path_buf(), barrier.clone());
                std::thread::spawn(move || {
                    barrier.wait();
                    let got = Lock::take(&dir, "campaign.lock", &|_| false);
                    if let Err(e) = &got {
                        assert!(
                            e.to_string().contains("is in use by another campaign"),
                            "{e:#}"
                        );
                    }
                    got.ok()
                })
            })
            .collect();
        let locks: Vec<Option<Lock>> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        locks.iter().filter(|l| l.is_some()).count()
    }

    #[test]
    fn exactly_one_of_two_racing_runs_takes_the_lock() {
        let tmp = tempfile::tempdir().unwrap();
        let lock = tmp.path().join("campaign.lock");
        for round in 0..300 {
            // Every third round starts from a stale lock (a pid no process
            // can have), which both racers find and try to take over.
            if round % 3 == 2 {
                std::fs::write(&lock, format!("{} {}\n", i32::MAX, hostname())).unwrap();
            }
            let racers = if round % 2 == 0 { 2 } else { 4 };
            assert_eq!(race(tmp.path(), racers), 1, "round {round}");
            assert!(
                !lock.exists(),
                "round {round}: the winner's lock outlived it"
            );
            let left: Vec<_> = std::fs::read_dir(tmp.path())
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect();
            assert!(left.is_empty(), "round {round}: left behind {left:?}");
        }
    }

    #[test]
    fn a_lock_is_never_seen_empty() {
        // The old lock was created empty and then written: a reader in
        // between took it for stale. Now every lock file read has a holder.
        let tmp = tempfile::tempdir().unwrap();
        let lock = tmp.path().join("campaign.lock");
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let reader = {
            let (lock, stop) = (lock.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut seen = 0;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    if let Ok(text) = std::fs::read_to_string(&lock) {
                        assert!(holder_of(&text).is_some(), "lock read as {text:?}");
                        seen += 1;
                    }
                }
                seen
            })
        };
        for _ in 0..2000 {
            drop(Lock::take(tmp.path(), "campaign.lock", &|_| false).unwrap());
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        reader.join().unwrap();
    }
}
