//! The fuzzing corpus (`core/tests/fuzz_corpus`, seeds and every input AFL++ ever flagged,
//! `launch_scripts/fuzz.sh`) replayed without AFL, and a short seeded mutation run over it:
//! every input loads or is refused with an error naming a field (or column) and a reason.
//! The bodies are those of the AFL++ targets (`fuzz/src/lib.rs`).

mod fuzz;

use formation_core::poly::Poly;
use formation_core::{Scenario, ScenarioError};

/// Target (a): `Some(error)` for a refused scenario, `None` for one that loads (or non-UTF-8).
fn scenario(bytes: &[u8]) -> Option<ScenarioError> {
    let e = Scenario::from_toml_str(std::str::from_utf8(bytes).ok()?).err()?;
    assert!(!e.field.is_empty() && !e.reason.is_empty(), "{e:?}");
    Some(e)
}

/// Target (b): the first byte picks 2 or 3 parameter names.
fn poly(bytes: &[u8]) -> Option<String> {
    let (&first, rest) = bytes.split_first()?;
    let names: Vec<String> = ["t1", "t2", "t3"][..2 + usize::from(first & 1)]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let e = Poly::parse(std::str::from_utf8(rest).ok()?, &names).err()?;
    assert!(e.position >= 1 && !e.message.is_empty(), "{e:?}");
    Some(e.to_string())
}

/// Corpus files that must be refused: (file stem, field, fragment of the reason).
#[rustfmt::skip]
const REFUSED: &[(&str, &str, &str)] = &[
    ("deep_nesting", "graph.edges[0].weight", "nested deeper than 200"),
    ("deep_signs", "graph.edges[0].weight", "nested deeper than 200"),
    ("heavy_degree4096", "graph.edges[0].weight", "degree 4096, above the limit 64"),
    ("degree80_product", "graph.edges[0].weight", "degree 80, above the limit 64"),
    ("exponent_too_large", "graph.edges[0].weight", "too large"),
    ("t_final_2e7", "simulation.t_final", "more than 1e9 steps"),
    ("t_final_huge", "simulation.t_final", "more than 1e9 steps"),
    ("dt_tiny", "simulation.t_final", "more than 1e9 steps"),
    ("nan_position", "agents[1].position", "must be finite"),
    ("inf_r_s", "model.r_s", "positive"),
    ("agents_on_top", "agents[0].position", "start at the same position"),
    ("empty_omega", "uncertainty.theta", "outside Omega"),
    ("id_huge", "graph.edges[4].between", "out of range"),
    ("id_negative", "graph.edges[4].between", "out of range"),
    ("heavy_cancelling_products", "graph.edges[0].weight", "term multiplications"),
    ("heavy_constraint_tiny_omega", "model.mu_1", "above the limit 1e8"),
];

fn stem(p: &std::path::Path) -> &str {
    p.file_stem().unwrap().to_str().unwrap()
}

#[test]
fn every_scenario_of_the_corpus_loads_or_names_its_field() {
    let files = fuzz::corpus("scenario");
    assert!(files.len() >= 20);
    for (path, bytes) in &files {
        let outcome = scenario(bytes);
        if let Some(&(_, field, reason)) = REFUSED.iter().find(|r| r.0 == stem(path)) {
            let e = outcome.unwrap_or_else(|| panic!("{}: accepted", path.display()));
            assert!(
                e.field.contains(field) && e.reason.contains(reason),
                "{}: {e}",
                path.display()
            );
        }
    }
    for (name, ..) in REFUSED {
        assert!(
            files.iter().any(|(p, _)| stem(p) == *name),
            "{name} missing"
        );
    }
}

#[test]
fn every_polynomial_of_the_corpus_parses_or_names_its_column() {
    let files = fuzz::corpus("poly");
    assert!(files.len() >= 10);
    for (path, bytes) in &files {
        let outcome = poly(bytes);
        let expect = |fragment: &str| {
            let e = outcome
                .clone()
                .unwrap_or_else(|| panic!("{}: accepted", path.display()));
            assert!(e.contains(fragment), "{}: {e}", path.display());
        };
        match stem(path) {
            "deep_nesting" | "deep_signs" => expect("nested deeper than 200"),
            "heavy_degree4096" => expect("degree 4096"),
            "heavy_cancelling_products" => expect("term multiplications"),
            "heavy_many_monomials" => expect("more than 10000 terms"),
            _ => {}
        }
    }
}

/// About 1 s in release: 60,000 mutants of every corpus file, seeded (a failure names its seed and
/// index, and `fuzz::for_mutants` regenerates the input).
#[test]
fn mutants_of_the_corpus_load_or_name_their_field() {
    let mut refused = 0;
    fuzz::for_mutants("scenario", 12, 20_000, |m| {
        refused += usize::from(scenario(m).is_some());
    });
    assert!(
        refused > 300,
        "the mutants should mostly be refused: {refused}"
    );
    let mut parsed = 0;
    fuzz::for_mutants("poly", 12, 40_000, |m| {
        parsed += usize::from(poly(m).is_none());
    });
    assert!(parsed > 1_000, "some mutants should parse: {parsed}");
}
