//! The documentation holds: every relative link and every repository path named in the
//! project's Markdown files exists, and nothing points at a document outside the repository.
//!
//! Checked for every Markdown file git tracks:
//! - `[text](target)` links that are not URLs or in-page anchors: the target, relative to the
//!   file's folder, must exist;
//! - paths in backticks that start with a top-level folder of the repository (`config/...`,
//!   `services/...`, `docs/...`, ...): they must exist relative to the repository root (or to
//!   the file's folder). Placeholders (`{id}`, `<...>`, `*`, `..N`) are left out.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Top-level folders of the repository: a backticked path starting with one names a file.
const TOP_LEVEL: [&str; 9] = [
    "config/",
    "services/",
    "messages/",
    "sim-publisher/",
    "tests/",
    "docs/",
    "examples/",
    "scripts/",
    ".ci/",
];

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is in the repository root")
        .to_path_buf()
}

fn tracked(pattern: &str) -> Vec<PathBuf> {
    let root = repo_root();
    let out = Command::new("git")
        .args(["ls-files", "--", pattern])
        .current_dir(&root)
        .output()
        .expect("git runs");
    assert!(out.status.success(), "git ls-files failed");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| root.join(l))
        .filter(|p| p.exists())
        .collect()
}

/// `[text](target)` targets in `text`, with their line numbers.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            found.push((n + 1, after[..end].trim().to_string()));
            rest = &after[end..];
        }
    }
    found
}

/// Backticked spans in `text` that look like repository paths, with their line numbers.
fn named_paths(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    let mut in_fence = false;
    for (n, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        if in_fence {
            continue;
        }
        for (k, span) in line.split('`').enumerate() {
            if k % 2 == 0 {
                continue;
            }
            let word = span.split_whitespace().next().unwrap_or("");
            let word = word.trim_end_matches([':', ',', '.', ';']);
            if !TOP_LEVEL.iter().any(|t| word.starts_with(t)) {
                continue;
            }
            if word.contains(['{', '}', '<', '>', '*', '|', '$']) || word.contains("..") {
                continue;
            }
            found.push((n + 1, word.to_string()));
        }
    }
    found
}

#[test]
fn every_relative_link_and_named_path_exists() {
    let root = repo_root();
    let mut broken = Vec::new();
    let files = tracked("*.md");
    assert!(
        files.len() >= 5,
        "found only {} Markdown files",
        files.len()
    );
    for file in &files {
        let text = std::fs::read_to_string(file).expect("readable Markdown");
        let dir = file.parent().expect("a file has a folder");
        let shown = file
            .strip_prefix(&root)
            .unwrap_or(file)
            .display()
            .to_string();
        for (line, target) in links(&text) {
            if target.contains("://") || target.starts_with('#') || target.starts_with("mailto:") {
                continue;
            }
            let path = target.split('#').next().unwrap_or("");
            if path.is_empty() {
                continue;
            }
            if !dir.join(path).exists() {
                broken.push(format!("{shown}:{line}: link to `{target}`"));
            }
        }
        for (line, path) in named_paths(&text) {
            if !root.join(&path).exists() && !dir.join(&path).exists() {
                broken.push(format!("{shown}:{line}: names `{path}`"));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "paths that do not exist:\n{}",
        broken.join("\n")
    );
}

/// How the team's brief outside the repository used to be cited (spelt in two halves, so that
/// this file does not cite it itself).
const EXTERNAL_CITATIONS: [&str; 2] = [concat!("SP", "EC.md"), concat!("SP", "EC section")];

#[test]
fn nothing_cites_a_document_outside_the_repository() {
    let mut citing = Vec::new();
    for pattern in ["*.md", "*.rs", "*.toml", "*.py", "*.h", "*.service"] {
        for file in tracked(pattern) {
            let text = std::fs::read_to_string(&file).unwrap_or_default();
            if EXTERNAL_CITATIONS.iter().any(|c| text.contains(c)) {
                citing.push(file.display().to_string());
            }
        }
    }
    assert!(
        citing.is_empty(),
        "these cite the team's external brief instead of docs/model.md: {citing:?}"
    );
}

#[test]
fn the_checker_finds_what_it_should() {
    let text = "see [the model](docs/model.md#3) and `services/soak/README.md`, \
                not `wec/{id}/sensors` or `config/scenarios/s0..s4.toml`\n```\n`config/x`\n```";
    assert_eq!(links(text), [(1, "docs/model.md#3".to_string())]);
    assert_eq!(
        named_paths(text),
        [(1, "services/soak/README.md".to_string())]
    );
}
