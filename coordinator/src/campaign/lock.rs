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
pub(super) struct Lock {
    path: PathBuf,
}

/// Who holds a lock file, if a live process on this host (or any process
/// on another host, which cannot be checked) does.
pub(super) fn live_holder(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut it = text.split_whitespace();
    let pid: i32 = it.next()?.parse().ok()?;
    let host = it.next().unwrap_or("").to_string();
    if host == hostname() && !pid_alive(pid) {
        return None;
    }
    Some(format!("pid {pid} on host {host}"))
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
                    bail!(
                        "{} is in use by another campaign ({who}, lock {}); if that process is gone, remove the lock file",
                        dir.display(),
                        e.path().display()
                    );
                }
            }
        }
        let path = dir.join(name);
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    writeln!(f, "{} {}", std::process::id(), hostname())?;
                    f.sync_all()?;
                    return Ok(Lock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if let Some(who) = live_holder(&path) {
                        bail!(
                            "{} is in use by another campaign ({who}, lock {}); if that process is gone, remove the lock file",
                            dir.display(),
                            path.display()
                        );
                    }
                    // Stale: its process is gone.
                    std::fs::remove_file(&path)
                        .with_context(|| format!("cannot remove stale lock {}", path.display()))?;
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
