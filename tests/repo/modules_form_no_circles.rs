//! No two top-level modules of a library crate use each other, directly or through others:
//! module A naming an item of module B (`crate::b::..`, `super::..` up to the crate root, a
//! name the root re-exports from B) is an edge A -> B, and the edges of every crate form no
//! circle, so each module can be read and tested on top of the ones it uses. Unit tests count
//! too; comments, doc links and strings do not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The library crates of the workspace (directories with `src/lib.rs`).
const CRATES: [&str; 9] = [
    "core",
    "agent",
    "world",
    "certifier",
    "msg",
    "ros",
    "record",
    "launch",
    "netem",
];

/// Where an edge was seen: file and line.
type Edges = BTreeMap<(String, String), (PathBuf, usize)>;

#[test]
fn no_library_crate_has_a_module_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut found = Vec::new();
    for krate in CRATES {
        let edges = crate_edges(&root.join(krate).join("src"));
        for circle in circles(&edges) {
            found.push(describe(krate, &circle, &edges));
        }
    }
    assert!(found.is_empty(), "module circles:\n{}", found.join("\n"));
}

#[test]
fn a_circle_through_super_and_a_re_export_is_found() {
    // The check above can fail: `a` reaches `b` through the root's re-export of `B`, `b`
    // reaches `c` from an inline module two levels down, `c` reaches `a`.
    let lib = "mod a;\nmod b;\nmod c;\npub use b::B;\n";
    let files = [
        ("a.rs", "use crate::{B, d};\nfn f() -> B { todo!() }\n"),
        ("b.rs", "mod inner { fn g() { super::super::c::h(); } }\n"),
        ("c/mod.rs", "// crate::b is only a comment\nmod x;\n"),
        (
            "c/x.rs",
            "fn h() { let _ = \"crate::b\"; super::super::a::f(); }\n",
        ),
    ];
    let tops = top_modules(lib);
    let exports = re_exports(lib, &tops);
    let mut edges = Edges::new();
    for (path, text) in files {
        file_edges(Path::new(path), text, &tops, &exports, &mut edges);
    }
    let pairs: Vec<_> = edges.keys().map(|(a, b)| format!("{a}->{b}")).collect();
    assert_eq!(pairs, ["a->b", "b->c", "c->a"]);
    assert_eq!(circles(&edges), [vec!["a", "b", "c"]]);
}

/// The edges between the top-level modules of the crate whose sources are in `src`.
fn crate_edges(src: &Path) -> Edges {
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("read lib.rs");
    let tops = top_modules(&lib);
    let exports = re_exports(&lib, &tops);
    let mut edges = Edges::new();
    for file in rust_files(src) {
        let text = std::fs::read_to_string(&file).expect("read a source file");
        let relative = file.strip_prefix(src).expect("below src");
        file_edges(relative, &text, &tops, &exports, &mut edges);
    }
    edges
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).expect("read a source directory") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            files.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        }
    }
    files.sort();
    files
}

/// The modules the crate root declares (`mod x;` or `mod x { .. }`).
fn top_modules(lib: &str) -> BTreeSet<String> {
    let tokens = tokens(lib);
    let mut depth = 0;
    let mut tops = BTreeSet::new();
    for (k, t) in tokens.iter().enumerate() {
        match t.text.as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            "mod" if depth == 0 => {
                if let Some(name) = tokens.get(k + 1) {
                    tops.insert(name.text.clone());
                }
            }
            _ => {}
        }
    }
    tops
}

/// The names the root brings in from its own modules (`pub use b::{B, C as D};`), and the
/// module each comes from.
fn re_exports(lib: &str, tops: &BTreeSet<String>) -> BTreeMap<String, String> {
    let tokens = tokens(lib);
    let mut names = BTreeMap::new();
    for (k, t) in tokens.iter().enumerate() {
        let from = match tokens.get(k + 1) {
            Some(m) if t.text == "use" && tops.contains(&m.text) => m.text.clone(),
            _ => continue,
        };
        let mut last: Option<String> = None;
        let mut alias = false;
        for u in tokens[k + 2..].iter().take_while(|u| u.text != ";") {
            if u.text == "as" {
                alias = true;
            } else if is_ident(&u.text) && u.text != "self" {
                if alias {
                    names.remove(last.as_deref().unwrap_or_default());
                    alias = false;
                }
                names.insert(u.text.clone(), from.clone());
                last = Some(u.text.clone());
            }
        }
    }
    names
}

/// Adds the edges of one file (`relative` to `src`).
fn file_edges(
    relative: &Path,
    text: &str,
    tops: &BTreeSet<String>,
    exports: &BTreeMap<String, String>,
    edges: &mut Edges,
) {
    let parts: Vec<String> = relative
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let file_top = match parts.as_slice() {
        [lib] if lib == "lib.rs" => None,
        [one] => Some(one.trim_end_matches(".rs").to_string()),
        [dir, ..] => Some(dir.clone()),
        [] => None,
    };
    // How deep the file's own module is below the root: `a.rs` and `a/mod.rs` 1, `a/b.rs` 2.
    let file_depth = parts.len() - usize::from(parts.last().is_some_and(|p| p == "mod.rs"));
    let file_depth = if file_top.is_none() { 0 } else { file_depth };
    let tokens = tokens(text);
    let mut braces = 0;
    let mut inline: Vec<(usize, String)> = Vec::new();
    for k in 0..tokens.len() {
        match tokens[k].text.as_str() {
            "mod" if tokens.get(k + 2).is_some_and(|t| t.text == "{") => {
                inline.push((braces + 1, tokens[k + 1].text.clone()));
            }
            "{" => braces += 1,
            "}" => {
                if inline.last().is_some_and(|(at, _)| *at == braces) {
                    inline.pop();
                }
                braces -= 1;
            }
            "crate" | "super" if path_start(&tokens, k) => {
                let owner = file_top
                    .clone()
                    .or_else(|| inline.first().map(|(_, name)| name.clone()));
                let Some(owner) = owner else { continue };
                let here = file_depth + inline.len();
                for name in root_names(&tokens, k, here) {
                    let target = if tops.contains(&name) {
                        Some(name)
                    } else {
                        exports.get(&name).cloned()
                    };
                    if let Some(target) = target.filter(|t| *t != owner) {
                        let at = (relative.to_path_buf(), tokens[k].line);
                        edges.entry((owner.clone(), target)).or_insert(at);
                    }
                }
            }
            _ => {}
        }
    }
}

/// `crate` or `super` that starts a path (not `pub(crate)`, not `a::super`).
fn path_start(tokens: &[Token], k: usize) -> bool {
    tokens.get(k + 1).is_some_and(|t| t.text == "::") && !(k > 0 && tokens[k - 1].text == "::")
}

/// The names a path starting at token `k` takes from the crate root (none when its `super`s
/// stay inside the module at depth `here`): `crate::a::..` gives `a`, `crate::{a, b::c}`
/// gives `a` and `b`.
fn root_names(tokens: &[Token], k: usize, here: usize) -> Vec<String> {
    let mut k = k;
    let mut level = here;
    if tokens[k].text == "crate" {
        level = 0;
        k += 2;
    } else {
        while tokens.get(k).is_some_and(|t| t.text == "super")
            && tokens.get(k + 1).is_some_and(|t| t.text == "::")
        {
            level = level.saturating_sub(1);
            k += 2;
        }
    }
    match tokens.get(k) {
        Some(_) if level != 0 => Vec::new(),
        Some(t) if t.text == "{" => group_heads(tokens, k),
        Some(t) if is_ident(&t.text) => vec![t.text.clone()],
        _ => Vec::new(),
    }
}

/// The first name of each item of the group `{ .. }` opening at token `k`.
fn group_heads(tokens: &[Token], k: usize) -> Vec<String> {
    let mut heads = Vec::new();
    let mut depth = 0;
    let mut item_start = true;
    for t in &tokens[k..] {
        match t.text.as_str() {
            "{" => {
                depth += 1;
                continue;
            }
            "}" => {
                depth -= 1;
                if depth == 0 {
                    break;
                }
            }
            "," if depth == 1 => {
                item_start = true;
                continue;
            }
            _ => {}
        }
        if depth == 1 && item_start && is_ident(&t.text) {
            heads.push(t.text.clone());
        }
        item_start = false;
    }
    heads
}

/// The modules on a circle, each circle sorted (strongly connected components of more than
/// one module).
fn circles(edges: &Edges) -> Vec<Vec<String>> {
    let reach = |from: &str| {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from.to_string()];
        while let Some(m) = todo.pop() {
            for (a, b) in edges.keys() {
                if *a == m && seen.insert(b.clone()) {
                    todo.push(b.clone());
                }
            }
        }
        seen
    };
    let modules: BTreeSet<&String> = edges.keys().flat_map(|(a, b)| [a, b]).collect();
    let reached: BTreeMap<&String, BTreeSet<String>> =
        modules.iter().map(|m| (*m, reach(m))).collect();
    let mut found: BTreeSet<Vec<String>> = BTreeSet::new();
    for m in &modules {
        let circle: Vec<String> = modules
            .iter()
            .filter(|o| reached[m].contains(**o) && reached[**o].contains(*m))
            .map(|o| (*o).clone())
            .collect();
        if circle.len() > 1 {
            found.insert(circle);
        }
    }
    found.into_iter().collect()
}

fn describe(krate: &str, circle: &[String], edges: &Edges) -> String {
    let inside: Vec<String> = edges
        .iter()
        .filter(|((a, b), _)| circle.contains(a) && circle.contains(b))
        .map(|((a, b), (file, line))| format!("{a} -> {b} ({}:{line})", file.display()))
        .collect();
    format!("{krate}: {}", inside.join(", "))
}

struct Token {
    text: String,
    line: usize,
}

fn is_ident(text: &str) -> bool {
    text.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

/// Identifiers, `::` and single punctuation characters of Rust source, with their lines;
/// comments, strings and character literals dropped.
fn tokens(text: &str) -> Vec<Token> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            i = skip_block_comment(&chars, i, &mut line);
        } else if c == '"' || (c == 'r' && raw_string_at(&chars, i + 1)) {
            i = skip_string(&chars, i, &mut line);
        } else if c == '\'' {
            i = skip_char_literal(&chars, i);
        } else if c.is_alphanumeric() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            // `b"..."`, `br#"..."#`: the prefix of a byte string.
            if word == "b" && chars.get(i) == Some(&'"') || word == "br" && raw_string_at(&chars, i)
            {
                i = skip_string(&chars, i - usize::from(word == "br"), &mut line);
                continue;
            }
            out.push(Token { text: word, line });
        } else if c == ':' && next == Some(':') {
            out.push(Token {
                text: "::".into(),
                line,
            });
            i += 2;
        } else {
            out.push(Token {
                text: c.to_string(),
                line,
            });
            i += 1;
        }
    }
    out
}

/// A raw string's `#`s and quote start at `i` (`r"`, `r#"`; not the raw identifier `r#type`).
fn raw_string_at(chars: &[char], i: usize) -> bool {
    let hashes = chars[i..].iter().take_while(|&&c| c == '#').count();
    chars.get(i + hashes) == Some(&'"')
}

fn skip_block_comment(chars: &[char], mut i: usize, line: &mut usize) -> usize {
    let mut depth = 0;
    while i < chars.len() {
        if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
            depth += 1;
            i += 2;
        } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
            depth -= 1;
            i += 2;
            if depth == 0 {
                return i;
            }
        } else {
            *line += usize::from(chars[i] == '\n');
            i += 1;
        }
    }
    i
}

/// Past a string literal starting at `i`: `"..."` with escapes, or raw `r#".."#`.
fn skip_string(chars: &[char], mut i: usize, line: &mut usize) -> usize {
    let raw = chars[i] == 'r';
    if raw {
        i += 1;
    }
    let hashes = chars[i..].iter().take_while(|&&c| c == '#').count();
    i += hashes + 1;
    while i < chars.len() {
        let c = chars[i];
        *line += usize::from(c == '\n');
        if !raw && c == '\\' {
            *line += usize::from(chars.get(i + 1) == Some(&'\n'));
            i += 2;
            continue;
        }
        i += 1;
        if c == '"'
            && chars[i..]
                .iter()
                .take(hashes)
                .filter(|&&h| h == '#')
                .count()
                == hashes
        {
            return i + hashes;
        }
    }
    i
}

/// Past a character literal at `i` (`'a'`, `'\n'`, `'\u{..}'`), or just past the quote of
/// a lifetime (`'a`).
fn skip_char_literal(chars: &[char], i: usize) -> usize {
    if chars.get(i + 1) == Some(&'\\') {
        // The escaped character is at i + 2; the closing quote is the next one after it.
        let close = chars
            .get(i + 3..)
            .and_then(|r| r.iter().position(|&c| c == '\''));
        return close.map_or(chars.len(), |p| i + 4 + p);
    }
    if chars.get(i + 2) == Some(&'\'') {
        return i + 3;
    }
    i + 1
}
