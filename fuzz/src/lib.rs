//! What each AFL++ target does with one input; the same bodies replay the corpus in the
//! workspace's tests (`core/tests/fuzz_corpus.rs`, `certifier/tests/fuzz_corpus.rs`).
//!
//! A target passes when it returns: `Ok` or an error naming a field and a reason. A panic,
//! an abort, more than 1 s or more than 500 MB is a finding (`launch_scripts/fuzz.sh`).

use formation_certifier::{check_input, CertifyOptions, Formulation};
use formation_core::poly::Poly;
use formation_core::Scenario;

/// (a) Scenario text.
pub fn scenario(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Err(e) = Scenario::from_toml_str(text) {
            assert!(!e.field.is_empty() && !e.reason.is_empty(), "{e:?}");
        }
    }
}

/// (b) Polynomial text; the first byte picks 2 or 3 parameter names.
pub fn poly(data: &[u8]) {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let names: Vec<String> = ["t1", "t2", "t3"][..2 + usize::from(first & 1)]
        .iter()
        .map(|s| s.to_string())
        .collect();
    if let Ok(text) = std::str::from_utf8(rest) {
        if let Err(e) = Poly::parse(text, &names) {
            assert!(e.position >= 1 && !e.message.is_empty(), "{e:?}");
        }
    }
}

/// (c) The certifier's input checks: 4 option bytes (formulation, p_degree, r_degree, ground
/// node), then a scenario text; a scenario that loads goes through [`check_input`].
pub fn certify_input(data: &[u8]) {
    if data.len() < 4 {
        return;
    }
    let Ok(text) = std::str::from_utf8(&data[4..]) else {
        return;
    };
    let Ok(s) = Scenario::from_toml_str(text) else {
        return;
    };
    let options = options(&data[..4]);
    if let Err(e) = check_input(&s, &options) {
        assert!(!e.to_string().is_empty());
    }
}

/// A degree byte: small values as they are, the top few near u32::MAX.
fn degree(b: u8) -> u32 {
    if b >= 240 {
        u32::MAX - u32::from(255 - b)
    } else {
        u32::from(b)
    }
}

/// The options the first 4 bytes of a certifier input choose.
pub fn options(bytes: &[u8]) -> CertifyOptions {
    CertifyOptions {
        formulation: match bytes[0] % 3 {
            0 => Formulation::Auto,
            1 => Formulation::Paper,
            _ => Formulation::Structured,
        },
        p_degree: degree(bytes[1]),
        r_degree: degree(bytes[2]),
        ground_node: (bytes[3] != 0).then(|| usize::from(bytes[3] - 1)),
        ..CertifyOptions::default()
    }
}
