//! Scale invariance (module `normalise`): scaling every weight by 10^k, k from -300 to 300,
//! or moving Omega far from 0 and shrinking it, gives the same verdict and the same bounds
//! relative to the scale, on Examples 2 and 3 and the ring of 50, with every formulation and
//! margin of the CLI that runs on them in seconds.
//!
//! The copies are made on the scenario texts (each weight `w` becomes `1e{k}*(w)`; each
//! parameter t becomes `((t - C)/H)` in every weight and constraint, the bounds
//! [C - H, C + H]), so the exact data of a copy is the original's, scaled or moved, exactly.

use formation_certifier::{
    certify, CertificateReport, CertifyOptions, Formulation, StructuredMargin, Verdict,
};
use formation_core::Scenario;

/// Bounds of a copy divided by its scale agree with the original's to this, relative: the
/// normalised data of a copy differs from the original's by a factor 10^k / 2^e in [1/2, 2]
/// and by the rounding of its coefficients (1e-16), so only the solver's path differs.
/// Measured: at most 6.9e-7 (Example 3's grounded SDP), 1e-7 (the lifted program), 1e-13
/// (the cells); the claim keeps a factor 14 above the largest.
const BOUND_RTOL: f64 = 1e-5;

const EXPONENTS: [i32; 9] = [-300, -200, -100, -10, 0, 10, 100, 200, 300];

fn load(name: &str) -> String {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

/// Each `weight = "..."` text of the scenario rewritten by `f`.
fn map_weights(toml: &str, f: impl Fn(&str) -> String) -> String {
    let mut out = String::new();
    let mut rest = toml;
    while let Some(at) = rest.find("weight = \"") {
        let start = at + "weight = \"".len();
        let end = start + rest[start..].find('"').unwrap();
        out.push_str(&rest[..start]);
        out.push_str(&f(&rest[start..end]));
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

fn scaled(toml: &str, k: i32) -> Scenario {
    Scenario::from_toml_str(&map_weights(toml, |w| format!("1e{k}*({w})"))).unwrap()
}

/// Every parameter name in `text` replaced by `((name - (C))/H)`.
fn substitute(text: &str, names: &[String], c: &[&str], h: &str) -> String {
    let mut out = String::new();
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        if chars[i].is_ascii_alphabetic() || chars[i] == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            match names.iter().position(|n| *n == word) {
                Some(k) => out.push_str(&format!("(({word} - ({}))/{h})", c[k])),
                None => out.push_str(&word),
            }
        } else {
            out.push(chars[i]);
            i += 1;
        }
    }
    out
}

/// Omega moved to centre `c` and shrunk by `h` (every original parameter t = (t' - c)/h).
fn moved(toml: &str, c: &[&str], h: &str) -> Scenario {
    let base = Scenario::from_toml_str(toml).unwrap();
    let names = base.parameters.clone();
    let text = map_weights(toml, |w| substitute(w, &names, c, h));
    let constraints: Vec<String> = base
        .constraint_texts
        .iter()
        .map(|t| format!("\"{}\"", substitute(t, &names, c, h)))
        .collect();
    let cf: Vec<f64> = c.iter().map(|x| x.parse().unwrap()).collect();
    let hf: f64 = h.parse().unwrap();
    let bounds: Vec<String> = base
        .bounds
        .iter()
        .zip(&cf)
        .map(|((lo, hi), c)| format!("[{}, {}]", c + hf * lo, c + hf * hi))
        .collect();
    let theta: Vec<String> = base
        .theta
        .iter()
        .zip(&cf)
        .map(|(t, c)| format!("{}", c + hf * t))
        .collect();
    let mut out = String::new();
    for line in text.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        match key {
            "constraints" => out.push_str(&format!("constraints = [{}]", constraints.join(", "))),
            "bounds" => out.push_str(&format!("bounds = [{}]", bounds.join(", "))),
            "theta" => out.push_str(&format!("theta = [{}]", theta.join(", "))),
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    Scenario::from_toml_str(&out).unwrap()
}

fn option_sets(n_agents: usize) -> Vec<(&'static str, CertifyOptions)> {
    let lambda2 = CertifyOptions {
        formulation: Formulation::Structured,
        structured_margin: StructuredMargin::Lambda2,
        ..CertifyOptions::default()
    };
    let mut sets = vec![
        ("default", CertifyOptions::default()),
        (
            "--formulation structured",
            CertifyOptions {
                formulation: Formulation::Structured,
                ..CertifyOptions::default()
            },
        ),
        ("--margin lambda2", lambda2.clone()),
    ];
    if n_agents <= 10 {
        // The paper formulation and the lifted program run in seconds only on Example 2.
        sets.push((
            "--formulation paper",
            CertifyOptions {
                formulation: Formulation::Paper,
                ..CertifyOptions::default()
            },
        ));
        sets.push((
            "--margin lambda2 --no-cells",
            CertifyOptions {
                lambda2_cells: false,
                ..lambda2
            },
        ));
    }
    sets
}

/// The bounds compared across copies, each divided by the copy's scale.
fn bounds(r: &CertificateReport, scale: f64) -> Vec<(&'static str, Option<f64>)> {
    let per = |v: Option<f64>| v.map(|x| x / scale);
    vec![
        ("lambda_lower_bound", per(r.lambda_lower_bound)),
        ("lambda2_lower_bound", per(r.lambda2_lower_bound)),
        ("c_star_verified", per(r.c_star_verified)),
        ("lambda_upper_bound", per(Some(r.lambda_upper_bound))),
    ]
}

fn assert_same(what: &str, reference: &CertificateReport, r: &CertificateReport, scale: f64) {
    assert_eq!(r.verdict, reference.verdict, "{what}: verdict");
    assert_eq!(r.formulation, reference.formulation, "{what}: formulation");
    for ((name, a), (_, b)) in bounds(reference, 1.0).into_iter().zip(bounds(r, scale)) {
        match (a, b) {
            (Some(a), Some(b)) => assert!(
                (a - b).abs() <= BOUND_RTOL * a.abs().max(1e-300),
                "{what}: {name} {b} (per scale) against {a}"
            ),
            (None, None) => {}
            _ => panic!("{what}: {name} {b:?} (per scale) against {a:?}"),
        }
    }
}

/// The copies of one scenario: every 10^k of [`EXPONENTS`], and Omega moved and shrunk to
/// each of `places` (centre, half width). Omega at 300 of half width 1e-9 cancels like
/// c^2 / h^2 ~ 1e23 in f64: the scenario's validation (the realised theta in Omega) and the
/// certifier both read the texts exactly.
fn check_family(name: &str, places: &[(&[&str], &str)]) {
    let toml = load(name);
    let original = Scenario::from_toml_str(&toml).unwrap();
    for (set, options) in option_sets(original.n_agents()) {
        let reference = certify(&original, &options).unwrap();
        assert_ne!(reference.verdict, Verdict::Refuted, "{name} [{set}]");
        let mut worst: f64 = 0.0;
        for k in EXPONENTS {
            let r = certify(&scaled(&toml, k), &options).unwrap();
            let scale = 10f64.powi(k);
            assert_same(&format!("{name} [{set}] 1e{k}"), &reference, &r, scale);
            if let (Some(a), Some(b)) = (reference.lambda_lower_bound, r.lambda_lower_bound) {
                worst = worst.max((a - b / scale).abs() / a.abs());
            }
        }
        for (centre, h) in places {
            let r = certify(&moved(&toml, centre, h), &options).unwrap();
            assert_same(
                &format!("{name} [{set}] moved to {centre:?}, h = {h}"),
                &reference,
                &r,
                1.0,
            );
            if let Some(theta) = &r.witness_theta {
                panic!("{name} [{set}]: a witness {theta:?} in a robustly connected case");
            }
        }
        eprintln!("{name} [{set}]: {:?}, largest relative difference of the lower bound across k {worst:.2e}", reference.verdict);
    }
}

#[test]
fn example2_is_scale_invariant() {
    check_family(
        "example2",
        &[
            (&["300", "-40"], "0.001"),
            (&["3", "-4"], "0.00001"),
            (&["47.98", "-300"], "0.000000001"),
        ],
    );
}

#[test]
fn example3_is_scale_invariant() {
    check_family(
        "example3",
        &[
            (&["300", "-40", "7"], "0.001"),
            (&["3", "-4", "0.7"], "0.00001"),
        ],
    );
}

#[test]
fn ring50_is_scale_invariant() {
    check_family(
        "ring50_certify",
        &[
            (&["500", "0.5", "-25"], "0.001"),
            (&["3", "0.5", "-2"], "0.00001"),
        ],
    );
}

/// The weights at 1e-300 and 1e300 of a refuted case (the printed Example 2, whose G35 is
/// negative on half of the disc) are refuted with a witness proven on the copy's own texts.
#[test]
fn printed_example2_is_refuted_at_every_scale() {
    let toml = load("example2_printed");
    for k in EXPONENTS {
        let s = scaled(&toml, k);
        let r = certify(&s, &CertifyOptions::default()).unwrap();
        assert_eq!(r.verdict, Verdict::Refuted, "1e{k}");
        let theta = r.witness_theta.clone().unwrap();
        let proof = formation_certifier::proof::prove_witness(&s, &theta).unwrap();
        assert!(
            proof.disconnected || proof.lambda_bound < 0.0,
            "1e{k}: {proof:?}"
        );
    }
    let s = moved(&toml, &["3", "-4"], "0.00001");
    let r = certify(&s, &CertifyOptions::default()).unwrap();
    assert_eq!(r.verdict, Verdict::Refuted);
    let theta = r.witness_theta.clone().unwrap();
    assert!(
        formation_certifier::proof::prove_witness(&s, &theta).is_ok(),
        "{theta:?}"
    );
}
