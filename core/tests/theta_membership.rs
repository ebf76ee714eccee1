//! The realised theta's membership in Omega is decided exactly, on the constraint texts: a
//! narrow box far from 0 (the outside tester's `box_falsewit_cycle30`, Omega = [47.98,
//! 47.9800016099] written (hi - t)(t - lo)) cancels in f64, so its own points looked outside
//! (valid scenarios refused) and points just outside looked inside.

use formation_core::exact;
use formation_core::Scenario;

const BOX: &str = include_str!("../../certifier/tests/cases/box_falsewit_cycle30.toml");

fn with_theta(theta: &str) -> Result<Scenario, String> {
    let line = "theta = [47.980000804949995]\n";
    assert!(BOX.contains(line), "the case file changed");
    let text = BOX.replace(line, &format!("theta = [{theta}]\n"));
    Scenario::from_toml_str(&text).map_err(|e| e.to_string())
}

/// Points spread over the narrow box are all accepted, though the f64 value of the expanded
/// constraint is negative at some of them (the check that would have refused them).
#[test]
fn every_point_of_a_narrow_far_box_is_inside() {
    let s = with_theta("47.980000804949995").unwrap();
    let (lo, hi) = s.bounds[0];
    let mut negative_in_f64 = 0;
    for k in 1..200 {
        let t = lo + (hi - lo) * k as f64 / 200.0;
        if s.constraints[0].eval(&[t]) < 0.0 {
            negative_in_f64 += 1;
        }
        assert_eq!(s.theta_problem(&[t]), None, "t = {t}");
        assert!(with_theta(&format!("{t:?}")).is_ok(), "t = {t}");
    }
    assert!(
        negative_in_f64 > 0,
        "f64 never cancelled below 0: the test shows nothing"
    );
}

/// The tester's false witness, 1e-7 below the box: its constraint value is negative exactly
/// and rounds to 0 in f64, which let it pass as a realised theta. Refused, with the exact value.
#[test]
fn a_point_just_outside_is_refused_with_its_exact_value() {
    let t = 47.97999990099922;
    let s = with_theta("47.980000804949995").unwrap();
    let exact = exact::value_at(&s.constraint_texts[0], &s.parameters, &[t]).unwrap();
    assert!(exact::negative(&exact));
    let why = s.theta_problem(&[t]).expect("outside Omega");
    assert!(why.contains("is outside Omega: constraint"), "{why}");
    assert!(why.contains(&exact::show(&exact)), "{why}");
    let err = with_theta(&format!("{t:?}")).unwrap_err();
    assert!(
        err.contains("uncertainty.theta") && err.contains("outside Omega"),
        "{err}"
    );
}
