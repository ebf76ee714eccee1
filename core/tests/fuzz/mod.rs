//! Shared by the corpus replay and the mutation tests (also `formation_certifier`'s, by path):
//! the corpus of `launch_scripts/fuzz.sh` and a seeded, structure-aware mutator.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The files of one target's corpus (`core/tests/fuzz_corpus/TARGET`), sorted by name.
pub fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../core/tests/fuzz_corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

/// Values that have found bugs in input checks before: limits, their neighbours, specials.
const VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "64",
    "65",
    "200",
    "201",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "-0.0",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967295",
    "1e9",
    "9e6",
];

/// Fragments of the scenario and polynomial grammars.
const TOKENS: &[&str] = &[
    "(",
    ")",
    "^64",
    "^2",
    "*(1 + t1 + t2)",
    " + t1",
    " - t2",
    "/0",
    "t3",
    "[",
    "]",
    "=",
    "\"",
    ",",
    "\n[[agents]]\nposition = [0.0, 0.0]\nvelocity = [0.0, 0.0]\noffset = [0.0, 0.0]\n",
    "\ndefault_weight = \"1\"\n",
    "((((",
    "))))",
    "-",
    "θ",
];

/// `text` with 1 to 3 random edits: a number replaced by one of [`VALUES`], a token of
/// [`TOKENS`] inserted, a line deleted, duplicated or swapped, a byte changed, or a splice
/// of `other`.
pub fn mutate(rng: &mut ChaCha8Rng, text: &[u8], other: &[u8]) -> Vec<u8> {
    let mut out = text.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        let len = out.len().max(1);
        match rng.random_range(0..7) {
            0 => {
                // A run of digits (with '.', 'e', '-') replaced by a value.
                let at = rng.random_range(0..len).min(out.len());
                if let Some(start) = (at..out.len()).find(|&k| out[k].is_ascii_digit()) {
                    let end = (start..out.len())
                        .find(|&k| !(out[k].is_ascii_digit() || b".e-+".contains(&out[k])))
                        .unwrap_or(out.len());
                    let v = VALUES[rng.random_range(0..VALUES.len())].as_bytes();
                    out.splice(start..end, v.iter().copied());
                }
            }
            1 => {
                let at = rng.random_range(0..=out.len());
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                out.splice(at..at, t.iter().copied());
            }
            2..=4 => {
                let mut lines: Vec<Vec<u8>> =
                    out.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
                let a = rng.random_range(0..lines.len());
                let b = rng.random_range(0..lines.len());
                match rng.random_range(0..3) {
                    0 => {
                        lines.remove(a);
                    }
                    1 => {
                        let l = lines[a].clone();
                        lines.insert(b, l);
                    }
                    _ => lines.swap(a, b),
                }
                out = lines.join(&b'\n');
            }
            5 => {
                if !out.is_empty() {
                    let at = rng.random_range(0..out.len());
                    out[at] = rng.random();
                }
            }
            _ => {
                let cut = rng.random_range(0..=out.len());
                let from = rng.random_range(0..=other.len());
                out.truncate(cut);
                out.extend_from_slice(&other[from..]);
            }
        }
    }
    out
}

/// Corpus files above this size are replayed, not mutated (the test stays short).
pub const MAX_MUTATED_LEN: usize = 4096;

/// `count` mutants of the corpus of `target`, deterministic for a `seed`, each given to `f`.
/// Files above [`MAX_MUTATED_LEN`] bytes and `heavy_*` files (0.1 to 0.3 s each: expansions
/// near the limits) are replayed, not mutated, so that the test stays short.
pub fn for_mutants(target: &str, seed: u64, count: usize, mut f: impl FnMut(&[u8])) {
    let mut files = corpus(target);
    files.retain(|(path, bytes)| {
        let heavy = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("heavy_"));
        bytes.len() <= MAX_MUTATED_LEN && !heavy
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..count {
        let a = &files[rng.random_range(0..files.len())].1;
        let b = &files[rng.random_range(0..files.len())].1;
        f(&mutate(&mut rng, a, b));
    }
}
