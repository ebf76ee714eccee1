//! The certifier's input checks ([`formation_certifier::check_input`]) on the fuzzing corpus of
//! `launch_scripts/fuzz.sh` (target `certify_input`: 4 option bytes, then a scenario) and on
//! seeded mutants of it: refused with an error naming the field, or planned, never a panic.

#[path = "../../core/tests/fuzz/mod.rs"]
mod fuzz;

use formation_certifier::{check_input, CertifyError, CertifyOptions, Formulation};
use formation_core::Scenario;

/// A degree byte: small values as they are, the top few near u32::MAX (as `fuzz/src/lib.rs`).
fn degree(b: u8) -> u32 {
    if b >= 240 {
        u32::MAX - u32::from(255 - b)
    } else {
        u32::from(b)
    }
}

/// The AFL++ target's body: `Some(error)` when the checks refuse a scenario that loads.
fn certify_input(data: &[u8]) -> Option<CertifyError> {
    let (head, text) = (data.get(..4)?, std::str::from_utf8(data.get(4..)?).ok()?);
    let s = Scenario::from_toml_str(text).ok()?;
    let options = CertifyOptions {
        formulation: [
            Formulation::Auto,
            Formulation::Paper,
            Formulation::Structured,
        ][usize::from(head[0] % 3)],
        p_degree: degree(head[1]),
        r_degree: degree(head[2]),
        ground_node: (head[3] != 0).then(|| usize::from(head[3] - 1)),
        ..CertifyOptions::default()
    };
    let e = check_input(&s, &options).err()?;
    assert!(
        matches!(&e, CertifyError::BadInput { field, reason } if !field.is_empty() && !reason.is_empty()),
        "{e}"
    );
    Some(e)
}

#[test]
fn the_corpus_is_planned_or_refused_naming_the_field() {
    for (path, bytes) in fuzz::corpus("certify_input") {
        let outcome = certify_input(&bytes).map(|e| e.to_string());
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        match name.as_str() {
            // --p-degree 4294967295 overflowed 2 * d_p (a panic in debug, a wrapped degree
            // and then a hang in release).
            "p_degree_max" => assert_eq!(
                outcome.as_deref(),
                Some("p_degree: 4294967295 is above the limit 64")
            ),
            "heavy_degree64" => assert!(outcome.unwrap().contains("above the limit 200")),
            "example2" | "example3" => assert_eq!(outcome, None),
            _ => {}
        }
    }
}

#[test]
fn mutants_of_the_corpus_are_planned_or_refused_naming_the_field() {
    fuzz::for_mutants("certify_input", 7, 3_000, |m| {
        certify_input(m);
    });
}
