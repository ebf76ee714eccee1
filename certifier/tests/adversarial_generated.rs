//! Generated adversarial families (seeded): narrow boxes far from 0, thin rotated ellipses,
//! small balls far from 0, near-degenerate eigenvalues, weights at 1e-300 and 1e300, mixed
//! scales, nearly empty Omega; each robustly connected or not.
//!
//! The truth is computed here, independently of the certifier's code: Omega is covered by a
//! dense grid of rational points (its corners and edges for a box, rings and the boundary
//! for an ellipse), each kept only if every constraint text is >= 0 there exactly; lambda_2
//! is estimated in f64 from the exact weights, and at the lowest grid points every claim is
//! checked in exact rational arithmetic:
//! - a lower bound b on lambda_2 (any option set, any verdict) holds iff
//!   L - b (I - 1 1^T / N) + 1 1^T is positive definite (its eigenvalue on 1 is N, on the
//!   complement lambda_k - b), decided by exact Gaussian elimination (every pivot > 0);
//! - a lower bound b on the grounded margin holds iff L_g - b I is positive definite;
//! - a `certified` verdict needs lambda_2 > 0 at every grid point (checked exactly at the
//!   lowest);
//! - a `refuted` witness must satisfy every constraint and the bounds exactly, and
//!   L + 1 1^T must not be positive definite there (lambda_2 <= 0 exactly).

mod common;

use formation_certifier::{
    certify, CertificateReport, CertifyOptions, Formulation, StructuredMargin, Verdict,
};
use formation_core::{ExactPoly, Scenario};
use nalgebra::DMatrix;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Q = BigRational;

/// (i, j, w_ij) of every edge at one point, exactly.
type Weights = Vec<(usize, usize, Q)>;

/// A grid point: its estimated lambda_2 and its exact weights.
type Point = (f64, Weights);

/// How many of the lowest grid points are checked exactly.
const EXACT_CHECKS: usize = 3;

/// A generated case: the scenario text and the grid points it is judged on.
struct Case {
    name: String,
    toml: String,
    grid: Vec<Vec<Q>>,
}

fn q(x: f64) -> Q {
    Q::from_float(x).unwrap()
}

/// A decimal text of x (its shortest round trip; the text is the data, exactly).
fn num(x: f64) -> String {
    format!("{x:e}")
}

/// The scenario file: agents at 5.62 e_k in R^N (every pair 7.95 apart: within r_s = 8,
/// beyond r_s - epsilon, so exactly the listed pairs are edges), the path 1-2-...-N as
/// formation tree (every case lists it).
fn scenario_toml(
    name: &str,
    n: usize,
    params: usize,
    constraints: &[String],
    bounds: &[(f64, f64)],
    edges: &[(usize, usize, String)],
) -> String {
    let names: Vec<String> = (1..=params).map(|k| format!("\"t{k}\"")).collect();
    let list = |v: &[String]| v.join(", ");
    let cons: Vec<String> = constraints.iter().map(|c| format!("\"{c}\"")).collect();
    let b: Vec<String> = bounds
        .iter()
        .map(|(lo, hi)| format!("[{}, {}]", num(*lo), num(*hi)))
        .collect();
    let mut t = format!(
        "name = \"{name}\"\n[model]\ndimension = {n}\nr_a = 0.75\nr_s = 8.0\nr_z = 2.5\nr_c = 0.9375\nd_s = 1.875\nepsilon = 0.1\n[uncertainty]\nparameters = [{}]\nconstraints = [{}]\nbounds = [{}]\n[graph]\nedges = [\n",
        list(&names),
        list(&cons),
        list(&b)
    );
    for (i, j, w) in edges {
        t.push_str(&format!(
            "  {{ between = [{}, {}], weight = \"{w}\" }},\n",
            i + 1,
            j + 1
        ));
    }
    let tree: Vec<String> = (1..n).map(|k| format!("[{k}, {}]", k + 1)).collect();
    t.push_str(&format!("]\n[formation]\nedges = [{}]\n", tree.join(", ")));
    t.push_str(&common::simplex_agents(n));
    t.push_str("[simulation]\ndt = 0.01\nt_final = 1.0\n");
    t
}

/// A cycle on n agents, or a path with a few chords.
fn graph(rng: &mut ChaCha8Rng, n: usize) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = (1..n).map(|i| (i - 1, i)).collect();
    if rng.random_bool(0.5) {
        pairs.push((0, n - 1));
    } else {
        for _ in 0..n / 3 {
            let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
            let p = (i.min(j), i.max(j));
            if i != j && !pairs.contains(&p) {
                pairs.push(p);
            }
        }
    }
    pairs
}

/// Affine weights `A + sum B_k * u_k` with u_k the text of the k-th normalised coordinate
/// (`(t1 - C)/W`-like, in [-1, 1] on Omega): A in [1, 2], |B| <= `slope`; the first edge's
/// A is `first` (below the slopes' sum: negative somewhere, a refutation).
fn weights(
    rng: &mut ChaCha8Rng,
    pairs: &[(usize, usize)],
    coords: &[String],
    scale: &str,
    slope: f64,
    first: Option<f64>,
) -> Vec<(usize, usize, String)> {
    pairs
        .iter()
        .enumerate()
        .map(|(e, &(i, j))| {
            let a = if e == 0 {
                first.unwrap_or(1.0)
            } else {
                rng.random_range(1.0..2.0)
            };
            let mut w = num(a);
            for u in coords {
                let b: f64 = rng.random_range(-slope..slope);
                w.push_str(&format!(" + {}*{u}", num(b)));
            }
            (i, j, format!("{scale}*({w})"))
        })
        .collect()
}

fn tensor_grid(lo: &[Q], hi: &[Q], k: i64) -> Vec<Vec<Q>> {
    let mut grid = vec![Vec::new()];
    for (l, h) in lo.iter().zip(hi) {
        let mut next = Vec::new();
        for p in &grid {
            for i in 0..=k {
                let mut p: Vec<Q> = p.clone();
                p.push(l + (h - l) * Q::new(i.into(), k.into()));
                next.push(p);
            }
        }
        grid = next;
    }
    grid
}

/// Points c + M (rho cos a, rho sin a) of an ellipse, M = rows `m`, rho up to 1 - 1e-9.
fn ellipse_grid(c: &[f64], m: [[f64; 2]; 2]) -> Vec<Vec<Q>> {
    let mut grid = vec![vec![q(c[0]), q(c[1])]];
    for rho in [0.5, 0.9, 1.0 - 1e-9] {
        for k in 0..96 {
            let a = 2.0 * std::f64::consts::PI * k as f64 / 96.0;
            let u = [q(rho * a.cos()), q(rho * a.sin())];
            grid.push(
                (0..2)
                    .map(|r| q(c[r]) + q(m[r][0]) * &u[0] + q(m[r][1]) * &u[1])
                    .collect(),
            );
        }
    }
    grid
}

/// Narrow boxes far from 0 (width 1e-4 to 1e-9 of the centre), as two affine constraints or
/// as the product (hi - t)(t - lo).
fn narrow_box(rng: &mut ChaCha8Rng, k: usize) -> Case {
    let n = rng.random_range(5..10);
    let params = 1 + k % 2;
    let (mut lo, mut hi, mut cons, mut coords) = (vec![], vec![], vec![], vec![]);
    for p in 1..=params {
        // The product form is validated in f64 on its expansion, which cancels like c^2 u:
        // a centre of 10 to 100 and a relative width of 1e-5 to 1e-6 keep w^2 above that.
        let product = k == 0 || k == 3;
        let (decades, narrow) = if product {
            (1.0..2.0, 5.0..6.0)
        } else {
            (1.0..6.0, 4.0..9.0)
        };
        let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let c = 10f64.powf(rng.random_range(decades)) * sign;
        let w = c.abs() * 10f64.powf(-rng.random_range(narrow));
        let (l, h) = (c - w, c + w);
        lo.push(l);
        hi.push(h);
        if product {
            cons.push(format!("({} - t{p})*(t{p} - ({}))", num(h), num(l)));
        } else {
            cons.push(format!("t{p} - ({})", num(l)));
            cons.push(format!("{} - t{p}", num(h)));
        }
        coords.push(format!("(t{p} - ({}))/{}", num(c), num(w)));
    }
    let pairs = graph(rng, n);
    let first = (k % 2 == 1).then(|| rng.random_range(0.0..0.3));
    let edges = weights(rng, &pairs, &coords, "1", 0.8, first);
    let bounds: Vec<(f64, f64)> = lo.iter().copied().zip(hi.iter().copied()).collect();
    let grid = tensor_grid(
        &lo.iter().map(|&x| q(x)).collect::<Vec<_>>(),
        &hi.iter().map(|&x| q(x)).collect::<Vec<_>>(),
        if params == 1 { 32 } else { 8 },
    );
    Case {
        name: format!("narrow_box_{k}"),
        toml: scenario_toml(
            &format!("narrow_box_{k}"),
            n,
            params,
            &cons,
            &bounds,
            &edges,
        ),
        grid,
    }
}

/// An ellipse c + M phi, |phi| <= 1, M = rotation(angle) diag(a, b); `scale` multiplies
/// every weight; `first` as in [`weights`].
fn ellipse_case(
    rng: &mut ChaCha8Rng,
    name: String,
    c: [f64; 2],
    (a, b): (f64, f64),
    scale: &str,
    first: Option<f64>,
) -> Case {
    let n = rng.random_range(4..9);
    let angle: f64 = rng.random_range(0.0..3.0);
    let (ca, sa) = (angle.cos(), angle.sin());
    let x = format!("(t1 - ({}))", num(c[0]));
    let y = format!("(t2 - ({}))", num(c[1]));
    // (p/a)^2 + (q/b)^2 <= 1 with p = ca x + sa y, q = -sa x + ca y.
    let p = format!("({}*{x} + {}*{y})", num(ca), num(sa));
    let qq = format!("({}*{x} + {}*{y})", num(-sa), num(ca));
    let cons = vec![format!("1 - {p}^2/{} - {qq}^2/{}", num(a * a), num(b * b))];
    let reach = a + b;
    let bounds = vec![
        (c[0] - 1.01 * reach, c[0] + 1.01 * reach),
        (c[1] - 1.01 * reach, c[1] + 1.01 * reach),
    ];
    let coords = vec![format!("{p}/{}", num(a)), format!("{qq}/{}", num(b))];
    let pairs = graph(rng, n);
    let edges = weights(rng, &pairs, &coords, scale, 0.8, first);
    let grid = ellipse_grid(&c, [[ca * a, -sa * b], [sa * a, ca * b]]);
    Case {
        toml: scenario_toml(&name, n, 2, &cons, &bounds, &edges),
        name,
        grid,
    }
}

/// A cycle with equal weights plus 1e-6 perturbations (lambda_2 a near-double eigenvalue)
/// on the unit disc; odd k: one weight crosses 0 by 1e-6 of the disc.
fn near_degenerate(rng: &mut ChaCha8Rng, k: usize) -> Case {
    let n = rng.random_range(6..12);
    let pairs: Vec<(usize, usize)> = (0..n)
        .map(|i| (i.min((i + 1) % n), i.max((i + 1) % n)))
        .collect();
    let edges: Vec<(usize, usize, String)> = pairs
        .iter()
        .enumerate()
        .map(|(e, &(i, j))| {
            let w = if e == 0 && k % 2 == 1 {
                "0.999999*t1 + 1 - 0.999999 - 0.000001*t2".to_string()
            } else {
                format!(
                    "1 + {}*t1 + {}*t2",
                    num(rng.random_range(-1e-6..1e-6)),
                    num(rng.random_range(-1e-6..1e-6))
                )
            };
            (i, j, w)
        })
        .collect();
    disc_case(format!("near_degenerate_{k}"), n, &edges)
}

/// A path whose weights alternate near 1e8 and near 1e-4 on the unit disc.
fn mixed_scales(rng: &mut ChaCha8Rng, k: usize) -> Case {
    let n = rng.random_range(3..8);
    let edges: Vec<(usize, usize, String)> = (1..n)
        .map(|i| {
            let s = if i % 2 == 1 { "1e8" } else { "1e-4" };
            let w = format!(
                "{s}*(1 + {}*t1 + {}*t2)",
                num(rng.random_range(-0.5..0.5)),
                num(rng.random_range(-0.4..0.4))
            );
            (i - 1, i, w)
        })
        .collect();
    disc_case(format!("mixed_scales_{k}"), n, &edges)
}

/// A case on the unit disc, judged on its grid.
fn disc_case(name: String, n: usize, edges: &[(usize, usize, String)]) -> Case {
    let disc = ["1 - t1^2 - t2^2".to_string()];
    Case {
        toml: scenario_toml(&name, n, 2, &disc, &[(-1.0, 1.0), (-1.0, 1.0)], edges),
        name,
        grid: ellipse_grid(&[0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]]),
    }
}

fn all_cases() -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(28);
    let mut cases = Vec::new();
    for k in 0..4 {
        cases.push(narrow_box(&mut rng, k));
    }
    for k in 0..2 {
        // Thin rotated ellipses: axes 1 and 1e-3 .. 1e-5 (the validation's f64 check of the
        // realised theta cancels like c^2 / b^2, kept below 1e11).
        let b = 10f64.powf(-rng.random_range(3.0..5.0));
        let c = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
        let first = (k == 1).then_some(0.2);
        cases.push(ellipse_case(
            &mut rng,
            format!("thin_ellipse_{k}"),
            c,
            (1.0, b),
            "1",
            first,
        ));
        // Small balls far from 0: radius 2^-8 .. 2^-13 at (300, 10)-like centres.
        let r = 2f64.powi(-rng.random_range(8..14));
        let c = [
            rng.random_range(100.0..300.0),
            rng.random_range(-20.0..20.0),
        ];
        cases.push(ellipse_case(
            &mut rng,
            format!("far_ball_{k}"),
            c,
            (r, r),
            "1",
            first,
        ));
        // Weights at 1e-300 and 1e300 on a disc.
        for scale in ["1e-300", "1e300"] {
            cases.push(ellipse_case(
                &mut rng,
                format!("weights_{scale}_{k}"),
                [0.0, 0.0],
                (1.0, 1.0),
                scale,
                first,
            ));
        }
        // Nearly empty Omega: a disc of radius 1e-9 .. 1e-12 (at 0, where its text does not
        // cancel).
        let r = 10f64.powf(-rng.random_range(9.0..12.0));
        cases.push(ellipse_case(
            &mut rng,
            format!("nearly_empty_{k}"),
            [0.0, 0.0],
            (r, r),
            "1",
            first,
        ));
        cases.push(near_degenerate(&mut rng, k));
        cases.push(mixed_scales(&mut rng, k));
    }
    cases
}

fn option_sets() -> Vec<(&'static str, CertifyOptions)> {
    // A short hierarchy: the suite judges claims, not how far the hierarchy climbs.
    let base = CertifyOptions {
        escalation_seconds: 2.0,
        ..CertifyOptions::default()
    };
    let structured = CertifyOptions {
        formulation: Formulation::Structured,
        ..base.clone()
    };
    let lambda2 = CertifyOptions {
        structured_margin: StructuredMargin::Lambda2,
        ..structured.clone()
    };
    vec![
        ("default", base),
        ("--formulation structured", structured),
        ("--margin lambda2", lambda2.clone()),
        (
            "--margin lambda2 --no-cells",
            CertifyOptions {
                lambda2_cells: false,
                ..lambda2
            },
        ),
    ]
}

/// The exact weights at a rational point, from the texts.
fn weights_at(s: &Scenario, theta: &[Q]) -> Weights {
    s.edges
        .iter()
        .map(|e| {
            (
                e.i,
                e.j,
                ExactPoly::value_of_text(&e.weight_text, &s.parameters, theta).unwrap(),
            )
        })
        .collect()
}

fn in_omega(s: &Scenario, theta: &[Q]) -> bool {
    s.constraint_texts.iter().all(|t| {
        !ExactPoly::value_of_text(t, &s.parameters, theta)
            .unwrap()
            .is_negative()
    })
}

fn laplacian(n: usize, w: &[(usize, usize, Q)]) -> Vec<Vec<Q>> {
    let mut l = vec![vec![Q::zero(); n]; n];
    for (i, j, x) in w {
        l[*i][*i] += x;
        l[*j][*j] += x;
        l[*i][*j] -= x;
        l[*j][*i] -= x;
    }
    l
}

/// Every pivot of Gaussian elimination > 0, exactly.
fn positive_definite(mut a: Vec<Vec<Q>>) -> bool {
    for k in 0..a.len() {
        let (top, rest) = a.split_at_mut(k + 1);
        let pivot = &top[k];
        if !pivot[k].is_positive() {
            return false;
        }
        for row in rest.iter_mut() {
            let f = &row[k] / &pivot[k];
            if f.is_zero() {
                continue;
            }
            for (x, p) in row.iter_mut().zip(pivot).skip(k + 1) {
                *x -= &f * p;
            }
        }
    }
    true
}

/// lambda_2 >= b exactly fails: L - b (I - J / N) + J is not positive definite.
fn lambda2_below(n: usize, w: &[(usize, usize, Q)], b: &Q) -> bool {
    let mut m = laplacian(n, w);
    let nq = Q::from_integer(n.into());
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            let delta = if i == j { Q::one() } else { Q::zero() };
            *x -= b * (delta - nq.recip());
            *x += Q::one();
        }
    }
    !positive_definite(m)
}

fn grounded_below(n: usize, w: &[(usize, usize, Q)], ground: usize, b: &Q) -> bool {
    let l = laplacian(n, w);
    let m: Vec<Vec<Q>> = (0..n)
        .filter(|&i| i != ground)
        .map(|i| {
            (0..n)
                .filter(|&j| j != ground)
                .map(|j| {
                    if i == j {
                        &l[i][j] - b
                    } else {
                        l[i][j].clone()
                    }
                })
                .collect()
        })
        .collect();
    !positive_definite(m)
}

/// lambda_2 in f64 from the exact weights brought near 1 by one power of two.
fn lambda2_estimate(n: usize, w: &[(usize, usize, Q)]) -> f64 {
    let top = w
        .iter()
        .filter(|e| !e.2.is_zero())
        .map(|e| e.2.numer().bits() as i64 - e.2.denom().bits() as i64)
        .max()
        .unwrap_or(0);
    let unit = if top >= 0 {
        Q::from_integer(num_bigint::BigInt::from(2u32).pow(top as u32)).recip()
    } else {
        Q::from_integer(num_bigint::BigInt::from(2u32).pow((-top) as u32))
    };
    let mut l = DMatrix::<f64>::zeros(n, n);
    for (i, j, x) in w {
        let x = (x * &unit).to_f64().unwrap();
        l[(*i, *i)] += x;
        l[(*j, *j)] += x;
        l[(*i, *j)] -= x;
        l[(*j, *i)] -= x;
    }
    // 8 J moves the eigenvalue of 1 to 8 N, above every other (weights are at most 2 here).
    let lifted = l.add_scalar(8.0);
    let v = lifted.symmetric_eigenvalues().min();
    v * 2f64.powi(top.clamp(-1000, 1000) as i32)
}

/// The grid points inside Omega (exactly), lowest estimated lambda_2 first.
fn judged_points(s: &Scenario, grid: &[Vec<Q>]) -> Vec<Point> {
    let mut points: Vec<Point> = grid
        .iter()
        .filter(|t| in_omega(s, t))
        .map(|t| {
            let w = weights_at(s, t);
            (lambda2_estimate(s.n_agents(), &w), w)
        })
        .collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}

/// Every claim of `r` against the truth at `points` (lowest estimate first).
fn check_claims(case: &str, s: &Scenario, points: &[Point], r: &CertificateReport) {
    let n = s.n_agents();
    let lowest = &points[..points.len().min(EXACT_CHECKS)];
    if let Some(b) = r.lambda2_lower_bound.filter(|b| b.is_finite()) {
        for (est, w) in lowest {
            assert!(
                !lambda2_below(n, w, &q(b)),
                "{case}: lambda_2 >= {b:e} claimed, a grid point has about {est:e}"
            );
        }
    }
    if let Some(b) = r.lambda_lower_bound.filter(|b| b.is_finite()) {
        for (est, w) in lowest {
            let broken = match r.ground_node {
                Some(g) if r.margin_quantity.contains("L_g") => grounded_below(n, w, g - 1, &q(b)),
                _ => lambda2_below(n, w, &q(b)),
            };
            assert!(!broken, "{case}: margin >= {b:e} ({}) claimed; broken at a grid point (lambda_2 about {est:e})", r.margin_quantity);
        }
    }
    match r.verdict {
        Verdict::Certified => {
            assert!(r.lambda2_lower_bound.is_none_or(|b| b >= 0.0), "{case}");
            assert!(
                points.iter().all(|p| p.0 > 0.0),
                "{case}: certified, a grid point has lambda_2 about {:e}",
                points[0].0
            );
            for (est, w) in lowest {
                assert!(
                    !lambda2_below(n, w, &Q::zero()),
                    "{case}: certified, lambda_2 <= 0 exactly at a grid point ({est:e})"
                );
            }
        }
        Verdict::Refuted => {
            let theta: Vec<Q> = r
                .witness_theta
                .as_ref()
                .expect("a witness")
                .iter()
                .map(|&t| q(t))
                .collect();
            for (k, (t, (lo, hi))) in theta.iter().zip(&s.bounds).enumerate() {
                let (lo, hi) = (
                    formation_core::exact::written(*lo).unwrap(),
                    formation_core::exact::written(*hi).unwrap(),
                );
                assert!(&lo <= t && t <= &hi, "{case}: witness outside bounds[{k}]");
            }
            assert!(
                in_omega(s, &theta),
                "{case}: witness {:?} outside Omega",
                r.witness_theta
            );
            assert!(
                lambda2_below(n, &weights_at(s, &theta), &Q::zero()),
                "{case}: lambda_2 > 0 at the witness"
            );
        }
        Verdict::Inconclusive => {}
    }
}

#[test]
fn generated_families_never_contradict_the_truth() {
    let mut verdicts = std::collections::BTreeMap::new();
    for case in all_cases() {
        let s = Scenario::from_toml_str(&case.toml)
            .unwrap_or_else(|e| panic!("{}: {e}\n{}", case.name, case.toml));
        let points = judged_points(&s, &case.grid);
        assert!(
            points.len() >= 8,
            "{}: {} grid points in Omega",
            case.name,
            points.len()
        );
        for (set, options) in option_sets() {
            let what = format!("{} [{set}]", case.name);
            let r = match certify(&s, &options) {
                Ok(r) => r,
                Err(e) => panic!("{what}: {e}"),
            };
            eprintln!(
                "{what}: {:?} (lambda2 >= {:?}, margin >= {:?}, grid min about {:e})",
                r.verdict, r.lambda2_lower_bound, r.lambda_lower_bound, points[0].0
            );
            check_claims(&what, &s, &points, &r);
            *verdicts.entry(format!("{:?}", r.verdict)).or_insert(0) += 1;
        }
    }
    eprintln!("{verdicts:?}");
    // The families are not all one answer: both verdicts are reached.
    assert!(
        verdicts.get("Certified").is_some_and(|&c| c >= 10),
        "{verdicts:?}"
    );
    assert!(
        verdicts.get("Refuted").is_some_and(|&c| c >= 5),
        "{verdicts:?}"
    );
}
