//! No function of any crate is too long to read as one piece: none over
//! [`MAX`] lines, and none over [`EXPLAIN`] lines without a comment
//! `// Long: <the reason it is one piece>` directly above it (above its
//! doc comments and attributes).
//!
//! How it is checked: every `.rs` file under `src/`, `coordinator/src/`,
//! `worker/src/`, `publisher/src/` and `datasets/src/` is lexed (comments,
//! strings and character literals blanked), items under `#[cfg(test)]`
//! are skipped, and each `fn` with a body is measured from its `fn` line
//! to the line of its closing brace.
//!
//! Hand-written rather than a crate: a parser such as `syn` would be a new
//! dependency of the workspace for a hundred lines over `std`, and clippy's
//! `too_many_lines` neither knows the `// Long:` rule nor skips test modules.

use std::path::{Path, PathBuf};

/// No function is longer than this many lines.
const MAX: usize = 150;
/// A function longer than this many lines says why it is one piece.
const EXPLAIN: usize = 100;

/// The source folders of the workspace's crates.
const ROOTS: &[&str] = &[
    "src",
    "coordinator/src",
    "worker/src",
    "publisher/src",
    "datasets/src",
];

/// A function found in a file.
#[derive(Debug, PartialEq)]
struct Function {
    name: String,
    /// 1-based line of its `fn` keyword.
    line: usize,
    /// Lines from the `fn` line to its closing brace.
    len: usize,
    /// Whether a `// Long:` comment stands directly above it.
    explained: bool,
}

/// The text with comments, strings and character literals replaced by
/// spaces (newlines kept, so lines and columns stay where they were).
fn blank(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let keep = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(keep(c[i]));
                    i += 1;
                }
            }
        } else if c[i] == 'r' && matches!(next, Some('"' | '#')) && raw_start(&c, i) {
            // A raw string r"…" or r#"…"#.
            let mut j = i + 1;
            while c.get(j) == Some(&'#') {
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            let hashes = j - i - 1;
            let end = (j + 1..c.len())
                .find(|&k| c[k] == '"' && (1..=hashes).all(|h| c.get(k + h) == Some(&'#')))
                .map_or(c.len(), |k| k + 1 + hashes);
            for &ch in &c[i..end] {
                out.push(keep(ch));
            }
            i = end;
        } else if c[i] == '"' {
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(keep(c[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{..}'), not a lifetime ('a).
            let end = if next == Some('\\') {
                (i + 3..c.len()).find(|&k| c[k] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    out.extend(std::iter::repeat_n(' ', e - i + 1));
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// Whether the character before `i` continues an identifier.
fn ident_before(c: &[char], i: usize) -> bool {
    i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_')
}

/// Whether the `r` at `i` starts a raw string (`r"…"`, `br"…"`), not an
/// identifier's last letter (`for"`, hardly, but `var#`).
fn raw_start(c: &[char], i: usize) -> bool {
    !ident_before(c, i) || (c[i - 1] == 'b' && !ident_before(c, i - 1))
}

/// Index of the brace closing the one opened at `open` (or the end).
fn closing(code: &[u8], open: usize) -> usize {
    let mut depth = 0usize;
    for (k, &b) in code.iter().enumerate().skip(open) {
        match b {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return k;
                }
            }
            _ => {}
        }
    }
    code.len()
}

/// Byte ranges of the items under `#[cfg(test)]` (their bodies included).
fn test_items(code: &str) -> Vec<(usize, usize)> {
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find("#[cfg(test)]") {
        let at = from + i;
        let rest = &code[at..];
        let end = match (rest.find('{'), rest.find(';')) {
            (Some(b), Some(s)) if s < b => at + s,
            (Some(b), _) => closing(bytes, at + b),
            (None, Some(s)) => at + s,
            (None, None) => code.len(),
        };
        out.push((at, end));
        from = end.max(at + 1);
    }
    out
}

/// Whether the function at 0-based line `line` of `lines` has a
/// `// Long:` comment directly above its doc comments and attributes.
fn explained(lines: &[&str], line: usize) -> bool {
    let mut k = line;
    // Doc comments and attributes (also an attribute over several lines).
    while k > 0 {
        let l = lines[k - 1].trim();
        if l.starts_with("///") || l.starts_with("#[") {
            k -= 1;
        } else if l.ends_with(']') && !l.starts_with("//") {
            // The last line of an attribute over several lines.
            while k > 0 && !lines[k - 1].trim().starts_with("#[") {
                k -= 1;
            }
            k = k.saturating_sub(1);
        } else {
            break;
        }
    }
    // The comment block right above: one of its lines starts the reason.
    while k > 0 {
        let l = lines[k - 1].trim();
        if !l.starts_with("//") || l.starts_with("///") {
            return false;
        }
        if l.starts_with("// Long:") {
            return true;
        }
        k -= 1;
    }
    false
}

/// The functions with a body in `text`, outside `#[cfg(test)]` items.
fn functions(text: &str) -> Vec<Function> {
    let code = blank(text);
    let bytes = code.as_bytes();
    let skip = test_items(&code);
    let lines: Vec<&str> = text.lines().collect();
    let line_of = |at: usize| code[..at].matches('\n').count();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find("fn") {
        let at = from + i;
        from = at + 2;
        let word_start = at == 0 || !is_ident(bytes[at - 1]);
        let after = &code[at + 2..];
        let name: String = after
            .trim_start()
            .chars()
            .take_while(|&ch| ch.is_alphanumeric() || ch == '_')
            .collect();
        let spaced = after.starts_with(char::is_whitespace);
        if !word_start || !spaced || name.is_empty() {
            continue; // `fn(…)` types, identifiers containing "fn"
        }
        if skip.iter().any(|&(a, b)| at >= a && at <= b) {
            continue;
        }
        let Some(body) = body_of(after.as_bytes()).map(|b| at + 2 + b) else {
            continue; // a declaration
        };
        let end = closing(bytes, body);
        let (first, last) = (line_of(at), line_of(end));
        out.push(Function {
            name,
            line: first + 1,
            len: last - first + 1,
            explained: explained(&lines, first),
        });
    }
    out
}

/// Where the body of a function whose signature is `sig` opens: its first
/// `{` outside parentheses and brackets (`[f64; 4]` is no `;` that ends a
/// declaration); `None` for a declaration.
fn body_of(sig: &[u8]) -> Option<usize> {
    let mut depth = 0i32;
    for (k, &b) in sig.iter().enumerate() {
        match b {
            b'(' | b'[' => depth += 1,
            b')' | b']' => depth -= 1,
            b'{' if depth == 0 => return Some(k),
            b';' if depth == 0 => return None,
            _ => {}
        }
    }
    None
}

fn is_ident(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read a source folder") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// What is wrong with `f`, if anything.
fn fault(f: &Function) -> Option<String> {
    if f.len > MAX {
        Some(format!("{} lines (at most {MAX})", f.len))
    } else if f.len > EXPLAIN && !f.explained {
        Some(format!(
            "{} lines without a `// Long:` reason above it (over {EXPLAIN})",
            f.len
        ))
    } else {
        None
    }
}

#[test]
fn no_function_is_too_long() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut seen = 0;
    let mut faults = Vec::new();
    for dir in ROOTS {
        let mut files = Vec::new();
        rust_files(&root.join(dir), &mut files);
        files.sort();
        let mut in_dir = 0;
        for file in &files {
            let text = std::fs::read_to_string(file).expect("read a source file");
            for f in functions(&text) {
                in_dir += 1;
                if let Some(why) = fault(&f) {
                    let rel = file.strip_prefix(root).unwrap_or(file);
                    faults.push(format!(
                        "{}:{}: fn {}: {why}",
                        rel.display(),
                        f.line,
                        f.name
                    ));
                }
            }
        }
        // Every crate has a `main` or public functions: none found is a
        // scanner that stopped seeing them.
        assert!(in_dir > 0, "the scanner found no function in {dir}");
        seen += in_dir;
    }
    assert!(seen > 1000, "the scanner found only {seen} functions");
    assert!(
        faults.is_empty(),
        "functions too long:\n{}",
        faults.join("\n")
    );
}

#[test]
fn the_scanner_measures_and_sees_the_reason() {
    // A checker that cannot fail is a defect: a long function with and
    // without its reason, strings and comments with braces, a test module.
    let body = "    let x = 1;\n".repeat(EXPLAIN);
    let text = format!(
        "/// Doc.\n#[inline]\nfn plain() {{\n{body}}}\n\n\
         // Long: one piece, because.\n/// Doc.\n#[allow(\n    dead_code\n)]\npub(crate) fn told() {{\n{body}}}\n\n\
         fn tricky<'a>(s: &'a str, _: [u8; 2]) -> char {{\n    let _ = \"}}\"; let _ = r#\"{{\"#;\n    // }}\n    '{{'\n}}\n\n\
         trait T {{\n    fn declared(&self);\n}}\n\n\
         #[cfg(test)]\nmod tests {{\n    fn hidden() {{\n{body}    }}\n}}\n"
    );
    let found = functions(&text);
    let names: Vec<&str> = found.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["plain", "told", "tricky"]);
    assert_eq!((found[0].line, found[0].len), (3, EXPLAIN + 2));
    assert!(!found[0].explained && found[1].explained);
    assert_eq!(found[2].len, 5);
    assert!(fault(&found[0]).is_some() && fault(&found[1]).is_none());
    let long = Function {
        name: "f".into(),
        line: 1,
        len: MAX + 1,
        explained: true,
    };
    assert!(fault(&long).is_some());
}
