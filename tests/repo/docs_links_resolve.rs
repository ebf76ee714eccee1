//! Every relative link of the user documentation resolves: the file exists, and a `#anchor`
//! names a heading of it (GitHub's anchors: lower case, punctuation dropped, spaces as
//! hyphens). Links inside fenced code blocks and to other sites are not checked.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The pages a user reads: the README, `docs/`, the changelog and the crate and script READMEs.
fn pages() -> Vec<PathBuf> {
    let root = root();
    let mut pages: Vec<PathBuf> = [
        "README.md",
        "CHANGELOG.md",
        "certifier/README.md",
        "launch_scripts/README.md",
        "msg/README.md",
    ]
    .iter()
    .map(|p| root.join(p))
    .collect();
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/ exists")
        .map(|e| e.expect("readable docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
}

/// The lines outside fenced code blocks.
fn prose(text: &str) -> Vec<&str> {
    let mut fenced = false;
    text.lines()
        .filter(|line| {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                return false;
            }
            !fenced
        })
        .collect()
}

/// The targets of the inline links `[text](target)` of one line.
fn link_targets(line: &str) -> Vec<String> {
    let mut targets = Vec::new();
    let mut rest = line;
    while let Some(start) = rest.find("](") {
        let after = &rest[start + 2..];
        match after.find(')') {
            Some(end) => {
                targets.push(after[..end].trim().to_string());
                rest = &after[end + 1..];
            }
            None => break,
        }
    }
    targets
}

/// GitHub's anchor of a heading's text.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown file's headings (a repeated heading gets `-1`, `-2`, ...).
fn anchors(file: &Path) -> HashSet<String> {
    let text = std::fs::read_to_string(file).unwrap_or_default();
    let mut seen = HashSet::new();
    for line in prose(&text) {
        let Some(heading) = line.strip_prefix('#') else {
            continue;
        };
        let base = slug(heading.trim_start_matches('#'));
        let mut anchor = base.clone();
        let mut n = 0;
        while !seen.insert(anchor.clone()) {
            n += 1;
            anchor = format!("{base}-{n}");
        }
    }
    seen
}

/// What is wrong with one link of `page`, if anything.
fn dead_link(page: &Path, target: &str) -> Option<String> {
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let (path, anchor) = match target.split_once('#') {
        Some((path, anchor)) => (path, Some(anchor)),
        None => (target, None),
    };
    let file = if path.is_empty() {
        page.to_path_buf()
    } else {
        page.parent().expect("a page has a folder").join(path)
    };
    if !file.exists() {
        return Some(format!("{target}: no such file {}", file.display()));
    }
    let anchor = anchor?;
    let is_markdown = file.extension().is_some_and(|e| e == "md");
    (is_markdown && !anchors(&file).contains(anchor)).then(|| {
        format!(
            "{target}: no heading with anchor #{anchor} in {}",
            file.display()
        )
    })
}

#[test]
fn every_relative_link_of_the_documentation_resolves() {
    let mut dead = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("readable page");
        for (number, line) in prose(&text).iter().enumerate() {
            for target in link_targets(line) {
                checked += 1;
                if let Some(problem) = dead_link(&page, &target) {
                    dead.push(format!(
                        "{} (prose line {}): {problem}",
                        page.display(),
                        number + 1
                    ));
                }
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} links found: is the parser broken?"
    );
    assert!(dead.is_empty(), "dead links:\n{}", dead.join("\n"));
}

#[test]
fn a_missing_file_and_a_missing_anchor_are_dead_links() {
    let readme = root().join("README.md");
    assert!(dead_link(&readme, "docs/no_such_page.md").is_some());
    assert!(dead_link(&readme, "docs/runtime.md#no-such-heading").is_some());
    assert!(dead_link(&readme, "docs/runtime.md#lockstep").is_none());
    assert!(dead_link(&readme, "https://example.org/x.md").is_none());
}

#[test]
fn anchors_follow_githubs_rule() {
    assert_eq!(
        slug(" Faults: what the system does"),
        "faults-what-the-system-does"
    );
    assert_eq!(
        slug("Interoperability evidence (tests/ros/rclpy_interop.rs)"),
        "interoperability-evidence-testsrosrclpy_interoprs"
    );
    assert_eq!(
        slug("N = 1,000: what made it run"),
        "n--1000-what-made-it-run"
    );
}
