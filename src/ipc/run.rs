//! Per-run isolation: every run has its own iceoryx2 file prefix, so runs
//! never see each other's services, and one explicit `Config` derived from
//! it is used for every iceoryx2 call of the run (ICEORYX2.md, "Isolation").

use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use iceoryx2::config::Config;
use iceoryx2::prelude::{
    ipc, set_log_level, CallbackProgression, FileName, LogLevel, Node, NodeBuilder, NodeState,
    SemanticString, SignalHandlingMode,
};

use super::IpcError;

/// Longest accepted prefix; iceoryx2 prepends it to file names of at most 255 bytes.
const MAX_PREFIX_LEN: usize = 64;

/// Identity and limits of one run, shared by the coordinator, the publisher
/// and the workers (passed on their command lines).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunSpec {
    /// iceoryx2 file prefix of the run (`[A-Za-z0-9_]`, at most 64 bytes).
    pub prefix: String,
    /// Number of worker slots the services are sized for.
    pub capacity: usize,
}

/// Ports beyond the workers that every service admits: the coordinator and
/// publisher themselves plus a few extra clients (tests, benches, a manual
/// worker).
pub const SPARE_PORTS: usize = 4;

impl RunSpec {
    /// A spec with a prefix unique to this process and moment (`bd<pid>t<ns>_`).
    pub fn unique(capacity: usize) -> Self {
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        Self {
            prefix: format!("bd{}t{}_", std::process::id(), nanos),
            capacity,
        }
    }

    /// Checks the prefix and builds the run's iceoryx2 `Config`.
    pub fn config(&self) -> Result<Config, IpcError> {
        let valid = !self.prefix.is_empty()
            && self.prefix.len() <= MAX_PREFIX_LEN
            && self
                .prefix
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_');
        if !valid {
            return Err(IpcError::Prefix(self.prefix.clone()));
        }
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| IpcError::Prefix(format!("{} ({e:?})", self.prefix)))?;
        Ok(config)
    }

    /// The spec on a child's command line: `--prefix P --capacity N` (what
    /// the publisher and worker roles parse).
    pub fn args(&self) -> [String; 4] {
        [
            "--prefix".into(),
            self.prefix.clone(),
            "--capacity".into(),
            self.capacity.to_string(),
        ]
    }

    /// Number of ports of one kind a service must admit.
    pub fn ports(&self) -> usize {
        self.capacity + SPARE_PORTS
    }

    /// Creates this process's node of the run.
    ///
    /// iceoryx2's own signal handling is disabled: the coordinator handles
    /// SIGINT/SIGTERM itself and stops its children through their stdin.
    pub fn node(&self) -> Result<Node<ipc::Service>, IpcError> {
        set_log_level(LogLevel::Error);
        let config = self.config()?;
        NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| IpcError::iceoryx("create node", e))
    }

    /// Removes the resources of dead nodes of this run; returns how many
    /// nodes are still alive.
    pub fn cleanup_dead_nodes(&self) -> Result<usize, IpcError> {
        let config = self.config()?;
        let mut alive = 0;
        Node::<ipc::Service>::list(&config, |state| {
            match state {
                NodeState::Dead(view) => {
                    // Failure leaves the files to the next cleanup; nothing to do here.
                    let _ = view.try_remove_stale_resources();
                }
                _ => alive += 1,
            }
            CallbackProgression::Continue
        })
        .map_err(|e| IpcError::iceoryx("list nodes", e))?;
        Ok(alive)
    }

    /// Removes everything the run left in shared memory, provided no node of
    /// the run is alive; returns whether it did.
    ///
    /// Besides dead nodes this removes the run's global management segment
    /// (a node counter iceoryx2 keeps per prefix and never deletes), which
    /// would otherwise stay in `/dev/shm` after every run.
    pub fn remove_leftovers(&self) -> Result<bool, IpcError> {
        if self.cleanup_dead_nodes()? > 0 {
            return Ok(false);
        }
        let config = self.config()?;
        // SAFETY: no node of this prefix is alive, and prefixes are unique per
        // run, so no process uses this segment. iceoryx2 offers no other
        // call that removes it (the function is hidden, pinned at 0.10).
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) }
            .map_err(|e| IpcError::iceoryx("remove the global management segment", e))?;
        Ok(true)
    }

    /// Runs of earlier coordinators that died without cleaning up: found
    /// from their segments in `/dev/shm` (where iceoryx2 keeps shared
    /// memory on Linux) by the `bd<pid>t<ns>_` prefix of a pid that no longer
    /// runs.
    pub fn stale_runs() -> Vec<RunSpec> {
        let Ok(entries) = std::fs::read_dir("/dev/shm") else {
            return Vec::new();
        };
        let mut prefixes: Vec<String> = entries
            .flatten()
            .filter_map(|e| stale_prefix(&e.file_name().to_string_lossy()))
            .collect();
        prefixes.sort();
        prefixes.dedup();
        prefixes
            .into_iter()
            .map(|prefix| RunSpec {
                prefix,
                capacity: 1,
            })
            .collect()
    }
}

/// The run prefix of a file name `bd<pid>t<ns>_...` whose pid is not running.
fn stale_prefix(name: &str) -> Option<String> {
    let rest = name.strip_prefix("bd")?;
    let (pid, rest) = rest.split_once('t')?;
    let (nanos, _) = rest.split_once('_')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(pid) || !digits(nanos) || std::path::Path::new(&format!("/proc/{pid}")).exists() {
        return None;
    }
    Some(format!("bd{pid}t{nanos}_"))
}

/// For a child of the coordinator: a flag that turns `true` once stdin
/// reaches end of file, i.e. when the coordinator closes the pipe or dies
/// (even by SIGKILL), so children never outlive it.
pub fn stdin_closed() -> Arc<AtomicBool> {
    let closed = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&closed);
    std::thread::spawn(move || {
        let mut sink = [0u8; 256];
        let mut stdin = std::io::stdin();
        while matches!(stdin.read(&mut sink), Ok(n) if n > 0) {}
        flag.store(true, Ordering::Relaxed);
    });
    closed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unique_prefixes_differ_and_are_valid() {
        let a = RunSpec::unique(2);
        let b = RunSpec::unique(2);
        assert_ne!(a.prefix, b.prefix);
        assert!(a.config().is_ok());
    }

    #[test]
    fn stale_prefix_needs_the_pattern_and_a_dead_pid() {
        let me = std::process::id();
        assert_eq!(
            stale_prefix(&format!("bd{me}t5_x")),
            None,
            "own pid is alive"
        );
        // Linux pids stay below 2^22, so this one cannot run.
        assert_eq!(
            stale_prefix("bd9999999t5_x.global_mgmt"),
            Some("bd9999999t5_".into())
        );
        assert_eq!(stale_prefix("bd9999999t_x"), None);
        assert_eq!(stale_prefix("iox2_bd9999999t5_x"), None);
    }

    #[test]
    fn prefix_with_path_characters_is_rejected() {
        let spec = RunSpec {
            prefix: "../x".into(),
            capacity: 1,
        };
        assert!(matches!(spec.config(), Err(IpcError::Prefix(p)) if p == "../x"));
    }
}
