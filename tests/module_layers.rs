//! No crate of the workspace has a circle in its import graph: neither
//! between its top-level modules (the library's `fit`, `armax`, `ipc`, …;
//! the coordinator's `fit`, `assess`, `shared`, …) nor between the files of
//! one module. Every crate's sources are checked ([`CRATES`]): the library,
//! the binaries (whose `main.rs` is their crate root) and the generator.
//!
//! How it is checked: every `crate::…` and `super::…` path in a crate's
//! `**/*.rs` (in `use` trees and inline, comments and `#[cfg(test)]`
//! modules skipped)
//! is resolved to the file that defines it. A name imported through a
//! parent (`use super::TargetView`) counts as an import of the file the
//! parent re-exports it from (`pub use crate::targets::{…, TargetView}`).
//! Then both graphs must be acyclic: files, and files collapsed to their
//! top-level module.
//!
//! A module's `mod.rs` is its face: it declares and re-exports its children,
//! may define what they share (its error type) and may call them. Edges
//! between a `mod.rs` and its own direct children are therefore not counted
//! in the file graph (`model/mod.rs` names `library::NAMES` in an error
//! that `library.rs` returns); every other pair is — siblings (the old
//! `fit/job.rs` ↔ `fit/objective.rs` circle), cousins and modules.
//!
//! Hand-written rather than a crate: cargo-modules and friends need a
//! rust-analyzer build, far heavier than these hundred lines over `std`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Source directories of the workspace's crates, relative to its root.
const CRATES: &[&str] = &[
    "src",
    "coordinator/src",
    "worker/src",
    "publisher/src",
    "datasets/src",
];

/// Module path (`["fit", "job"]`) of a file under a crate's source
/// directory `src` (its `lib.rs` and `main.rs` are the crate root).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under the source directory");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    match last.as_str() {
        "lib.rs" | "mod.rs" => {}
        "main.rs" if parts.is_empty() => {}
        name => parts.push(name.trim_end_matches(".rs").to_string()),
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read src") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments, string literals and its
/// `#[cfg(test)]` module (tests may import anything).
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    let mut out = String::new();
    for line in text.lines() {
        let line = match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        };
        let mut in_str = false;
        let mut prev = ' ';
        for c in line.chars() {
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                out.push(c);
            }
            prev = c;
        }
        out.push('\n');
    }
    out
}

/// Expands a use tree (`fit::{a, b::{c, self}}`) into its paths.
fn expand(tree: &str) -> Vec<Vec<String>> {
    // Renames (`x as y`) name the same item.
    let mut tree = tree.to_string();
    while let Some(i) = tree.find(" as ") {
        let end = tree[i + 4..]
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .map_or(tree.len(), |j| i + 4 + j);
        tree.replace_range(i..end, "");
    }
    let tree: String = tree.chars().filter(|c| !c.is_whitespace()).collect();
    let Some(open) = tree.find('{') else {
        return vec![tree
            .split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect()];
    };
    let prefix: Vec<String> = tree[..open]
        .split("::")
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect();
    let inner = &tree[open + 1..tree.rfind('}').expect("balanced use tree")];
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(expand)
        .map(|tail| {
            let mut p = prefix.clone();
            p.extend(tail.into_iter().filter(|s| s != "self"));
            p
        })
        .collect()
}

/// Every `crate::`/`super::` path of the code: `use` trees and inline paths.
fn paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("use ") {
        let boundary = i == 0 || !rest.as_bytes()[i - 1].is_ascii_alphanumeric();
        let after = &rest[i + 4..];
        let end = after.find(';').unwrap_or(after.len());
        if boundary && (after.starts_with("crate::") || after.starts_with("super::")) {
            out.extend(expand(&after[..end]));
            rest = &after[end..];
        } else {
            rest = after;
        }
    }
    // Inline paths (`crate::metrics::rmsd(…)`, `super::polish::polish(…)`).
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            let before = code[..at].trim_end();
            if before.ends_with("use") || before.ends_with('{') || before.ends_with(',') {
                continue; // part of a use tree, handled above
            }
            let tail: String = code[at..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            out.push(
                tail.split("::")
                    .filter(|s| !s.is_empty())
                    .map(str::to_string)
                    .collect(),
            );
        }
    }
    out
}

/// `pub use child::{names}` of a module: name → child module.
fn reexports(code: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    let mut rest = code;
    while let Some(i) = rest.find("pub use ") {
        let after = &rest[i + 8..];
        let end = after.find(';').unwrap_or(after.len());
        for p in expand(&after[..end]) {
            if p.len() >= 2 && p[0] != "crate" && p[0] != "super" {
                map.insert(p[p.len() - 1].clone(), p[0].clone());
            }
        }
        rest = &after[end..];
    }
    map
}

/// Whether one of the two is the other's direct parent (its `mod.rs`).
fn parent_and_child(a: &[String], b: &[String]) -> bool {
    let direct = |p: &[String], c: &[String]| c.len() == p.len() + 1 && c.starts_with(p);
    direct(a, b) || direct(b, a)
}

struct Graph {
    files: BTreeSet<Vec<String>>,
    edges: BTreeSet<(Vec<String>, Vec<String>)>,
}

/// The import graph of the crate whose sources are in `dir` (one of
/// [`CRATES`]).
fn graph(dir: &str) -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut list = Vec::new();
    rust_files(&src, &mut list);
    // A crate with both a `lib.rs` and a `main.rs` has one root for both.
    let mut codes: BTreeMap<Vec<String>, String> = BTreeMap::new();
    for f in &list {
        let text = std::fs::read_to_string(f).expect("read source");
        codes
            .entry(module_of(&src, f))
            .or_default()
            .push_str(&code(&text));
    }
    let re: BTreeMap<Vec<String>, BTreeMap<String, String>> = codes
        .iter()
        .map(|(m, c)| (m.clone(), reexports(c)))
        .collect();
    let files: BTreeSet<Vec<String>> = codes.keys().cloned().collect();
    let mut edges = BTreeSet::new();
    for (module, code) in &codes {
        for path in paths(code) {
            let mut abs: Vec<String> = Vec::new();
            let mut segs = path.iter().peekable();
            if segs.peek().is_some_and(|s| *s == "crate") {
                segs.next();
            } else {
                // `super` of a mod.rs file is its parent's parent, like any file's.
                abs = module.clone();
                while segs.peek().is_some_and(|s| *s == "super") {
                    segs.next();
                    abs.pop();
                }
            }
            abs.extend(segs.cloned());
            // Longest prefix that is a file, then through its re-exports.
            let mut target = (0..=abs.len())
                .rev()
                .map(|n| abs[..n].to_vec())
                .find(|p| files.contains(p))
                .unwrap_or_default();
            while let Some(name) = abs.get(target.len()) {
                let Some(child) = re.get(&target).and_then(|r| r.get(name)) else {
                    break;
                };
                let mut next = target.clone();
                next.push(child.clone());
                if !files.contains(&next) {
                    break;
                }
                target = next;
            }
            if &target != module && !target.is_empty() && !parent_and_child(module, &target) {
                edges.insert((module.clone(), target));
            }
        }
    }
    Graph { files, edges }
}

/// A cycle of the graph, if any (depth-first search).
fn cycle<N: Ord + Clone>(nodes: &BTreeSet<N>, edges: &BTreeSet<(N, N)>) -> Option<Vec<N>> {
    fn visit<N: Ord + Clone>(
        n: &N,
        edges: &BTreeSet<(N, N)>,
        state: &mut BTreeMap<N, u8>,
        stack: &mut Vec<N>,
    ) -> Option<Vec<N>> {
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for (_, m) in edges.iter().filter(|(a, _)| a == n) {
            match state.get(m) {
                Some(1) => {
                    let at = stack.iter().position(|x| x == m).unwrap_or(0);
                    let mut c = stack[at..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in nodes {
        if !state.contains_key(n) {
            if let Some(c) = visit(n, edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// Circles known and being removed elsewhere (none left).
const KNOWN: &[(&str, &str)] = &[];

#[test]
fn no_import_circle_between_files() {
    let mut imports = 0;
    for dir in CRATES {
        let mut g = graph(dir);
        let name = |m: &Vec<String>| m.join("::");
        g.edges.retain(|(a, b)| {
            !KNOWN
                .iter()
                .any(|&(x, y)| (name(a) == x && name(b) == y) || (name(a) == y && name(b) == x))
        });
        assert!(!g.files.is_empty(), "no source file read in {dir}");
        assert!(
            g.files.len() == 1 || !g.edges.is_empty(),
            "{dir} has {} files but the parser saw no import between them",
            g.files.len()
        );
        imports += g.edges.len();
        if let Some(c) = cycle(&g.files, &g.edges) {
            let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
            panic!("import circle in {dir}: {}", names.join(" -> "));
        }
    }
    assert!(imports > 50, "the parser found too few imports");
}

#[test]
fn no_import_circle_between_top_level_modules() {
    for dir in CRATES {
        let g = graph(dir);
        let top = |m: &Vec<String>| m.first().cloned().unwrap_or_default();
        let nodes: BTreeSet<String> = g.files.iter().map(top).collect();
        let edges: BTreeSet<(String, String)> = g
            .edges
            .iter()
            .map(|(a, b)| (top(a), top(b)))
            .filter(|(a, b)| a != b && !a.is_empty() && !b.is_empty())
            .collect();
        if let Some(c) = cycle(&nodes, &edges) {
            panic!("import circle between modules of {dir}: {}", c.join(" -> "));
        }
        // `--nocapture` shows the layers.
        eprintln!("{dir}:");
        for n in &nodes {
            let deps: Vec<&str> = edges
                .iter()
                .filter(|(a, _)| a == n)
                .map(|(_, b)| b.as_str())
                .collect();
            eprintln!("  {n} -> {}", deps.join(", "));
        }
    }
}

/// The binaries are read too: the coordinator's files import each other.
#[test]
fn the_binaries_imports_are_seen() {
    let g = graph("coordinator/src");
    let shared = vec!["shared".to_string()];
    assert!(
        g.edges.iter().any(|(_, b)| *b == shared),
        "no coordinator file imports `shared`"
    );
}

#[test]
fn the_checker_sees_a_circle() {
    // A checker that cannot fail is a defect: the old fit/job.rs ↔
    // objective.rs circle, as edges.
    let n = |s: &str| vec!["fit".to_string(), s.to_string()];
    let nodes: BTreeSet<_> = [n("job"), n("objective")].into_iter().collect();
    let edges: BTreeSet<_> = [(n("job"), n("objective")), (n("objective"), n("job"))]
        .into_iter()
        .collect();
    assert!(cycle(&nodes, &edges).is_some());
    assert_eq!(
        expand("super::{job::{PointScore, self}, FitError}"),
        vec![
            vec!["super".to_string(), "job".into(), "PointScore".into()],
            vec!["super".to_string(), "job".into()],
            vec!["super".to_string(), "FitError".into()],
        ]
    );
}
