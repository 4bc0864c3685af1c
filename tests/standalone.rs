//! The repository stands alone: no source file, doc or script cites a design note that is not in
//! the repository, its section numbers, or an issue-tracker number. Definitions live in `docs/`
//! (`model.md`, `simulator.md`, `training.md`) and the paper; cite those instead. The performance
//! table stands on its records too.

use std::fs;
use std::path::{Path, PathBuf};

/// What is walked, relative to the repository root.
const ROOTS: [&str; 11] = [
    "src",
    "crates",
    "docs",
    "tests",
    "migrations",
    "skills",
    "scripts",
    ".ci",
    "README.md",
    "openapi.yaml",
    "Dockerfile",
];

/// Directories never walked: build output, virtual environments, VCS data.
const SKIPPED_DIRS: [&str; 5] = ["target", ".venv", ".git", "node_modules", "__pycache__"];

/// Text files by extension; files without one (`Dockerfile`, `.ci/run`) are read too.
const TEXT_EXTENSIONS: [&str; 14] = [
    "rs", "md", "toml", "yaml", "yml", "sh", "py", "sql", "json", "html", "js", "css", "txt", "cfg",
];

/// Migrations already released: sqlx stores each applied migration's checksum and refuses to
/// start on a database whose migration file has changed since, so their comments stay as they
/// are. Every later migration is checked.
const RELEASED_MIGRATIONS: [&str; 2] = [
    "migrations/sqlite/0001_init.sql",
    "migrations/sqlite/0002_hardening.sql",
];

/// Names of notes that only existed outside the repository.
const NOTE_NAMES: [&str; 4] = ["SPEC.md", "SIM_MARL.md", "SPEC §", "SIM_MARL §"];

fn is_text(path: &Path) -> bool {
    match path.extension().and_then(|e| e.to_str()) {
        Some(ext) => TEXT_EXTENSIONS.contains(&ext),
        None => true,
    }
}

fn walk(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        // Build outputs, and virtual environments made by CI or by hand (any folder with a
        // `pyvenv.cfg`, whatever its name): installed packages, not the project's files.
        if SKIPPED_DIRS.contains(&name) || path.join("pyvenv.cfg").is_file() {
            return;
        }
        let mut entries: Vec<PathBuf> = fs::read_dir(path)
            .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
            .map(|entry| entry.expect("directory entry").path())
            .collect();
        entries.sort();
        for entry in entries {
            walk(&entry, out);
        }
    } else if path.is_file() && is_text(path) {
        out.push(path.to_path_buf());
    }
}

/// `issue 12`, `Issue 3's`, `issues 5`, `issue #12`: the word, then an optional `#`, then a digit.
/// "an issue", "issues with X" and "tissue 5" are not references.
fn tracker_reference(line: &str) -> bool {
    let lower = line.to_lowercase();
    let bytes = lower.as_bytes();
    let mut from = 0;
    while let Some(at) = lower[from..].find("issue") {
        let start = from + at;
        from = start + "issue".len();
        if start > 0 && bytes[start - 1].is_ascii_alphanumeric() {
            continue;
        }
        let mut rest = lower[from..].strip_prefix('s').unwrap_or(&lower[from..]);
        rest = rest.strip_prefix(' ').unwrap_or(rest);
        rest = rest.strip_prefix('#').unwrap_or(rest);
        if rest.starts_with(|c: char| c.is_ascii_digit()) {
            return true;
        }
    }
    false
}

/// A section sign followed by an arabic number: the notes' numbering (the paper's sections are
/// roman, `§V-B`). A numbered section of an RFC (`RFC 9457 §3`) is allowed.
fn arabic_section(line: &str) -> bool {
    let mut from = 0;
    while let Some(at) = line[from..].find('§') {
        let start = from + at;
        from = start + '§'.len_utf8();
        let rest = line[from..].trim_start_matches(' ');
        if !rest.starts_with(|c: char| c.is_ascii_digit()) {
            continue;
        }
        let before = line[..start].trim_end();
        let rfc = before
            .rsplit(' ')
            .nth(1)
            .is_some_and(|w| w.ends_with("RFC"))
            && before
                .rsplit(' ')
                .next()
                .is_some_and(|n| n.chars().all(|c| c.is_ascii_digit()));
        if !rfc {
            return true;
        }
    }
    false
}

/// Why `line` cites something outside the repository, if it does.
fn outside_reference(line: &str) -> Option<&'static str> {
    if let Some(name) = NOTE_NAMES.iter().copied().find(|n| line.contains(n)) {
        return Some(name);
    }
    if tracker_reference(line) {
        return Some("an issue-tracker number");
    }
    if arabic_section(line) {
        return Some("a section number of a note outside the repository");
    }
    None
}

#[test]
fn the_matchers_tell_references_from_ordinary_english() {
    assert!(tracker_reference("measured in issue 12"));
    assert!(tracker_reference("see issue #12"));
    assert!(tracker_reference("Issue 3's targets"));
    assert!(!tracker_reference("an issue with the lease"));
    assert!(!tracker_reference("issues were found in 3 places"));
    assert!(!tracker_reference("tissue 5"));
    assert!(arabic_section("as in §7.3 step 2"));
    assert!(!arabic_section("paper §V-B"));
    assert!(!arabic_section("problem details, RFC 9457 §3"));
    assert_eq!(outside_reference("SIM_MARL.md §8.9"), Some("SIM_MARL.md"));
    assert_eq!(outside_reference("docs/model.md#decision-rule"), None);
}

#[test]
fn no_file_cites_notes_or_tracker_numbers_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let this_file = root.join("tests").join("standalone.rs");
    let exempt: Vec<PathBuf> = RELEASED_MIGRATIONS.iter().map(|m| root.join(m)).collect();
    let mut files = Vec::new();
    for r in ROOTS {
        walk(&root.join(r), &mut files);
    }
    assert!(!files.is_empty(), "no files found under {}", root.display());
    let mut found = Vec::new();
    for path in files
        .iter()
        .filter(|p| **p != this_file && !exempt.contains(p))
    {
        let Ok(text) = fs::read_to_string(path) else {
            continue; // not UTF-8 text
        };
        for (i, line) in text.lines().enumerate() {
            if let Some(why) = outside_reference(line) {
                let rel = path.strip_prefix(root).unwrap_or(path);
                found.push(format!(
                    "{}:{}: {why}: {}",
                    rel.display(),
                    i + 1,
                    line.trim()
                ));
            }
        }
    }
    assert!(
        found.is_empty(),
        "{} lines cite what a reader of the repository cannot open (cite docs/… or the paper):\n{}",
        found.len(),
        found.join("\n")
    );
}

/// The performance table and the README's headline figures are what their rows and the recorded
/// bench output give (`bench table`).
#[test]
fn the_performance_table_matches_its_records() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let docs = skillgraph::bench::table::regenerate(
        &root.join("docs/performance"),
        &root.join("docs/performance.md"),
        &root.join("README.md"),
    )
    .expect("the table's rows and records read");
    for doc in docs {
        assert!(
            doc.current == doc.fresh,
            "{} is not what docs/performance/records give: run `skillgraph bench table`",
            doc.path.display()
        );
    }
}
