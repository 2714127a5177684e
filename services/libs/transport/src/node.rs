//! iceoryx2 node creation, deployment isolation by prefix, and cleanup of dead nodes.
//!
//! A *prefix* (iceoryx2 `global.prefix`) starts the name of every file iceoryx2 creates for a
//! node or service. Processes see each other only if they use the same prefix, so a prefix
//! isolates one deployment (or one test) from every other on the machine. Where the files live
//! (iceoryx2 0.10 on Linux):
//!
//! * `/dev/shm/<prefix>…` — shared memory: payload data segments (`.data`), the dynamic service
//!   state (`.dynamic`), event/connection management (`.event`, `.connection`) and node
//!   monitoring;
//! * `/tmp/iceoryx2/services/<prefix>….service` — static service descriptions;
//! * `/tmp/iceoryx2/nodes/<node id>/<prefix>…` — node details and resource tags used to clean up
//!   after a crash;
//! * `/tmp/iceoryx2/<prefix>…` — unix datagram sockets of event listeners.
//!
//! (The exact set is checked by the crate's tests; [`remove_prefix_files`] handles all of them.)

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::node::{NodeCleanupFailure, NodeView};
use iceoryx2::prelude::{
    CallbackProgression, FileName, Node, NodeBuilder, NodeName, NodeState, SemanticString,
    SignalHandlingMode, ipc,
};

use crate::error::{Result, TransportError};

/// The deployment prefix of every binary unless `--prefix` (or `daemon.ipc_prefix`) says
/// otherwise. It differs from iceoryx2's own default ([`IOX2_DEFAULT_PREFIX`]) so that other
/// iceoryx2 applications on the machine never meet our services by accident; a foreign client
/// sets it in its iceoryx2 config (`global.prefix`).
pub const DEFAULT_PREFIX: &str = "wec_";

/// The prefix iceoryx2 uses when nothing else is configured.
pub const IOX2_DEFAULT_PREFIX: &str = "iox2_";

/// Directory of POSIX shared memory on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// The iceoryx2 configuration for `prefix`: iceoryx2's built-in defaults with `global.prefix`
/// set.
///
/// `iceoryx2.toml` files are deliberately not consulted (iceoryx2 would look for one relative
/// to the working directory first), so every process of a deployment agrees on paths and
/// defaults no matter where it is started. Quality of service is set per service by
/// [`TopicSpec`](crate::TopicSpec), not by the config defaults.
pub fn iceoryx_config(prefix: &str) -> Result<Config> {
    let invalid = |reason: String| TransportError::InvalidPrefix {
        prefix: prefix.to_owned(),
        reason,
    };
    if prefix.is_empty() {
        return Err(invalid("must not be empty".to_owned()));
    }
    let file_name = FileName::new(prefix.as_bytes()).map_err(|e| {
        invalid(format!(
            "must be a valid file name (letters, digits, `_`, `-`, `.`): {e:?}"
        ))
    })?;
    let mut config = Config::default();
    config.global.prefix = file_name;
    Ok(config)
}

/// The iceoryx2 root directory of `config` (`/tmp/iceoryx2` by default).
pub fn iceoryx_root_dir(config: &Config) -> PathBuf {
    PathBuf::from(config.global.root_path().to_string())
}

/// Creates the iceoryx2 node `node_name` in deployment `prefix`, with iceoryx2's signal
/// handling disabled (we use [`Shutdown`](crate::Shutdown)).
///
/// Before creating it, the stale resources of dead nodes with the same prefix (processes that
/// crashed or were killed) are removed, so a restarted process can reopen its services; the
/// number cleaned is logged. A failing cleanup is logged and does not prevent the node's
/// creation.
pub fn open_node(prefix: &str, node_name: &str) -> Result<Node<ipc::Service>> {
    let config = iceoryx_config(prefix)?;
    match cleanup_dead_nodes_with_config(&config, prefix) {
        Ok(report) => report.log(prefix),
        Err(e) => tracing::warn!("dead-node cleanup skipped: {e}"),
    }
    let name = NodeName::new(node_name).map_err(|e| TransportError::InvalidNodeName {
        name: node_name.to_owned(),
        reason: format!("{e:?}"),
    })?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|source| TransportError::NodeCreate {
            prefix: prefix.to_owned(),
            name: node_name.to_owned(),
            source,
        })?;
    tracing::debug!(prefix, node = node_name, id = ?node.id(), "iceoryx2 node created");
    Ok(node)
}

/// Outcome of a dead-node cleanup.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Nodes found dead (their process no longer exists).
    pub dead: usize,
    /// Dead nodes whose resources were removed (by us or concurrently by another process).
    pub cleaned: usize,
    /// Dead nodes whose resources could not be removed (permissions, other iceoryx2 version,
    /// another process still busy cleaning them); each is logged as a warning.
    pub failed: usize,
}

impl CleanupReport {
    fn log(&self, prefix: &str) {
        if self.dead == 0 {
            tracing::debug!(prefix, "no dead iceoryx2 nodes");
        } else {
            tracing::info!(
                prefix,
                dead = self.dead,
                cleaned = self.cleaned,
                failed = self.failed,
                "removed stale resources of {} dead iceoryx2 node(s)",
                self.cleaned
            );
        }
    }
}

/// Removes the stale resources of every dead node of deployment `prefix` (iceoryx2
/// `Node::list` + `remove_stale_resources`). Safe to run while other processes of the
/// deployment are alive: only nodes whose owning process is gone are touched.
pub fn cleanup_dead_nodes(prefix: &str) -> Result<CleanupReport> {
    let config = iceoryx_config(prefix)?;
    let report = cleanup_dead_nodes_with_config(&config, prefix)?;
    report.log(prefix);
    Ok(report)
}

fn cleanup_dead_nodes_with_config(config: &Config, prefix: &str) -> Result<CleanupReport> {
    let mut report = CleanupReport::default();
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            report.dead += 1;
            let who = match view.details() {
                Some(d) => format!(
                    "`{}` (pid {}, {})",
                    d.name(),
                    d.process_id().value(),
                    d.executable()
                ),
                None => format!("{:?}", view.id()),
            };
            match view.try_remove_stale_resources() {
                Ok(()) | Err(NodeCleanupFailure::ResourcesAlreadyCleanedUp) => {
                    report.cleaned += 1;
                    tracing::debug!(prefix, "removed stale resources of dead node {who}");
                }
                Err(e) => {
                    report.failed += 1;
                    tracing::warn!(
                        prefix,
                        "cannot remove stale resources of dead node {who}: {e}"
                    );
                }
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|source| TransportError::NodeList {
        prefix: prefix.to_owned(),
        source,
    })?;
    Ok(report)
}

/// Deletes every file whose name starts with `prefix` in `/dev/shm` and (recursively) in the
/// iceoryx2 root directory (`/tmp/iceoryx2`), and the node directories this leaves empty.
/// Returns the number of files removed.
///
/// For tests and for wiping a stopped deployment: it does not check whether a process still
/// uses the files, so never call it on a prefix in use. To protect other deployments it refuses
/// prefixes shorter than 4 characters and iceoryx2's default prefix ([`IOX2_DEFAULT_PREFIX`]);
/// a dead deployment with the default prefix is repaired with [`cleanup_dead_nodes`] instead.
pub fn remove_prefix_files(prefix: &str) -> Result<usize> {
    let config = iceoryx_config(prefix)?;
    if prefix.len() < 4 || prefix == IOX2_DEFAULT_PREFIX {
        return Err(TransportError::InvalidPrefix {
            prefix: prefix.to_owned(),
            reason: format!(
                "remove_prefix_files refuses prefixes shorter than 4 characters and the \
                 iceoryx2 default `{IOX2_DEFAULT_PREFIX}`"
            ),
        });
    }
    let mut removed = 0;
    remove_matching(Path::new(SHM_DIR), prefix, None, &mut removed)?;
    let root = iceoryx_root_dir(&config);
    remove_matching(&root, prefix, Some(0), &mut removed)?;
    Ok(removed)
}

/// Removes the files starting with `prefix` in `dir`, and in its subdirectories if `level` is
/// `Some(depth of dir below the iceoryx2 root)`. Subdirectories two or more levels below the
/// root (`nodes/<node id>`) that become empty are removed too; `services/` and `nodes/`
/// themselves stay. Returns true if `dir` contained a removed file and is now empty.
fn remove_matching(
    dir: &Path,
    prefix: &str,
    level: Option<u32>,
    removed: &mut usize,
) -> Result<bool> {
    let io_err = |path: &Path, source: io::Error| TransportError::Io {
        path: path.to_owned(),
        source,
    };
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io_err(dir, e)),
    };
    let mut removed_here = false;
    for entry in entries {
        let entry = entry.map_err(|e| io_err(dir, e))?;
        let path = entry.path();
        let file_type = entry.file_type().map_err(|e| io_err(&path, e))?;
        let matches = entry.file_name().to_string_lossy().starts_with(prefix);
        if file_type.is_dir() {
            let Some(level) = level else { continue };
            if remove_matching(&path, prefix, Some(level + 1), removed)? && level >= 1 {
                match fs::remove_dir(&path) {
                    Ok(()) => {}
                    // not empty any more (another node of another prefix) or already gone
                    Err(e)
                        if matches!(
                            e.kind(),
                            io::ErrorKind::NotFound | io::ErrorKind::DirectoryNotEmpty
                        ) => {}
                    Err(e) => return Err(io_err(&path, e)),
                }
            }
        } else if matches {
            match fs::remove_file(&path) {
                Ok(()) => {
                    *removed += 1;
                    removed_here = true;
                }
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err(&path, e)),
            }
        }
    }
    if !removed_here {
        return Ok(false);
    }
    let now_empty = fs::read_dir(dir)
        .map(|mut it| it.next().is_none())
        .unwrap_or(false);
    Ok(now_empty)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_validated() {
        assert!(iceoryx_config("").is_err());
        assert!(iceoryx_config("has/slash").is_err());
        let config = iceoryx_config("wec_unit_").unwrap();
        assert_eq!(config.global.prefix.to_string(), "wec_unit_");
        assert!(remove_prefix_files(IOX2_DEFAULT_PREFIX).is_err());
        assert!(remove_prefix_files("ab").is_err());
    }

    #[test]
    fn root_dir_is_tmp_iceoryx2() {
        let config = iceoryx_config("wec_unit_").unwrap();
        assert_eq!(iceoryx_root_dir(&config), PathBuf::from("/tmp/iceoryx2/"));
    }
}
