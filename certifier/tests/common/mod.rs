//! Test scenarios and an independent truth: the minimum over Omega of a function of theta by
//! dense sampling (a grid of the bounds box, points outside Omega moved to its boundary), and
//! the eigenvalues it needs computed here, not with the certifier's own code.

#![allow(dead_code)]

use formation_core::Scenario;
use nalgebra::DMatrix;

/// A small scenario on Example 3's radii (r_s = 5, r_z = 2.5): `positions` double as the
/// offsets (y = 0), `edges` are 1-based with weight texts, E^f = `formation`.
pub fn custom(
    positions: &[[f64; 2]],
    edges: &[(usize, usize, &str)],
    formation: &[(usize, usize)],
    params: &[&str],
    constraints: &[&str],
) -> Scenario {
    custom_in(positions, edges, formation, params, constraints, None)
}

/// [`custom`] with an explicit `uncertainty.bounds` box.
pub fn custom_in(
    positions: &[[f64; 2]],
    edges: &[(usize, usize, &str)],
    formation: &[(usize, usize)],
    params: &[&str],
    constraints: &[&str],
    bounds: Option<&[(f64, f64)]>,
) -> Scenario {
    let mut t = String::from("name = \"custom\"\n[model]\ndimension = 2\nr_a = 0.75\nr_s = 5.0\nr_z = 2.5\nr_c = 0.9375\nd_s = 1.875\nepsilon = 0.1\n");
    t.push_str("[uncertainty]\n");
    let q = |v: &[&str]| {
        v.iter()
            .map(|x| format!("\"{x}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    t.push_str(&format!(
        "parameters = [{}]\nconstraints = [{}]\n",
        q(params),
        q(constraints)
    ));
    if let Some(b) = bounds {
        let items: Vec<String> = b.iter().map(|(lo, hi)| format!("[{lo}, {hi}]")).collect();
        t.push_str(&format!("bounds = [{}]\n", items.join(", ")));
    }
    t.push_str("[graph]\nedges = [\n");
    for (i, j, w) in edges {
        t.push_str(&format!(
            "  {{ between = [{i}, {j}], weight = \"{w}\" }},\n"
        ));
    }
    t.push_str("]\n[formation]\nedges = [");
    t.push_str(
        &formation
            .iter()
            .map(|(i, j)| format!("[{i}, {j}]"))
            .collect::<Vec<_>>()
            .join(", "),
    );
    t.push_str("]\n");
    for p in positions {
        t.push_str(&format!(
            "[[agents]]\nposition = [{}, {}]\nvelocity = [0.0, 0.0]\noffset = [{}, {}]\n",
            p[0], p[1], p[0], p[1]
        ));
    }
    t.push_str("[simulation]\ndt = 0.01\nt_final = 1.0\n");
    Scenario::from_toml_str(&t).unwrap_or_else(|e| panic!("{e}\n{t}"))
}

/// Path 1-2-3, 3 apart.
pub fn path3(w12: &str, w23: &str, params: &[&str], constraints: &[&str]) -> Scenario {
    custom(
        &[[0.0, 0.0], [3.0, 0.0], [6.0, 0.0]],
        &[(1, 2, w12), (2, 3, w23)],
        &[(1, 2), (2, 3)],
        params,
        constraints,
    )
}

/// Two agents 3 apart, t in [-1, 1].
pub fn pair(w: &str) -> Scenario {
    custom(
        &[[0.0, 0.0], [3.0, 0.0]],
        &[(1, 2, w)],
        &[(1, 2)],
        &["t"],
        &["1 - t^2"],
    )
}

/// N agents on a circle, neighbours `chord` apart (offset-2 pairs beyond r_s for chord 3
/// and N >= 8), edges (i, i+1) with the given weights (edge k joins k+1 and k+2, 1-based,
/// the last one closes the cycle).
pub fn cycle(weights: &[String], params: &[&str], constraints: &[&str]) -> Scenario {
    let n = weights.len();
    let radius = 3.0 / (2.0 * (std::f64::consts::PI / n as f64).sin());
    let positions: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            [radius * a.cos(), radius * a.sin()]
        })
        .collect();
    let edges: Vec<(usize, usize, &str)> = weights
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let (i, j) = (k + 1, (k + 1) % n + 1);
            (i.min(j), i.max(j), w.as_str())
        })
        .collect();
    let formation: Vec<(usize, usize)> = (1..n).map(|i| (i, i + 1)).collect();
    custom(&positions, &edges, &formation, params, constraints)
}

/// The Laplacian L(theta), built here from the weights.
pub fn laplacian_at(s: &Scenario, theta: &[f64]) -> DMatrix<f64> {
    let n = s.n_agents();
    let mut l = DMatrix::zeros(n, n);
    for e in &s.edges {
        let w = e.weight.eval(theta);
        l[(e.i, e.j)] -= w;
        l[(e.j, e.i)] -= w;
        l[(e.i, e.i)] += w;
        l[(e.j, e.j)] += w;
    }
    l
}

fn min_eig(m: DMatrix<f64>) -> f64 {
    m.symmetric_eigenvalues().min()
}

/// Smallest eigenvalue of L(theta) on the complement of 1, through an orthonormal basis of
/// it from a QR factorisation of [1, e_1, ..., e_(N-1)].
pub fn lambda_on_ones_perp(s: &Scenario, theta: &[f64]) -> f64 {
    let n = s.n_agents();
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        a[(i, 0)] = 1.0;
        if i + 1 < n {
            a[(i, i + 1)] = 1.0;
        }
    }
    let q = a.qr().q();
    let q2 = q.columns(1, n - 1).into_owned();
    min_eig(q2.transpose() * laplacian_at(s, theta) * q2)
}

/// Smallest eigenvalue of the grounded Laplacian (L without row and column `g`, 0-based).
pub fn grounded_lambda(s: &Scenario, g: usize, theta: &[f64]) -> f64 {
    min_eig(laplacian_at(s, theta).remove_row(g).remove_column(g))
}

/// min of `f` over Omega on a grid of `k` points per axis of the bounds box; grid points
/// outside Omega are replaced by the last point of Omega on the segment from the box centre
/// (which must be in Omega), so the boundary is sampled too. Returns (value, theta).
pub fn dense_min(s: &Scenario, k: usize, f: &dyn Fn(&[f64]) -> f64) -> (f64, Vec<f64>) {
    let r = s.n_params();
    let centre: Vec<f64> = s.bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect();
    assert!(s.in_omega(&centre), "the box centre must be in Omega");
    let mut best = (f(&centre), centre.clone());
    let mut index = vec![0usize; r];
    loop {
        let p: Vec<f64> = index
            .iter()
            .zip(&s.bounds)
            .map(|(&i, (lo, hi))| lo + (hi - lo) * i as f64 / (k - 1) as f64)
            .collect();
        let q = if s.in_omega(&p) {
            p
        } else {
            to_boundary(s, &centre, &p)
        };
        let v = f(&q);
        if v < best.0 {
            best = (v, q);
        }
        let mut d = 0;
        loop {
            if d == r {
                return best;
            }
            index[d] += 1;
            if index[d] < k {
                break;
            }
            index[d] = 0;
            d += 1;
        }
    }
}

fn to_boundary(s: &Scenario, from: &[f64], to: &[f64]) -> Vec<f64> {
    let at = |t: f64| -> Vec<f64> { from.iter().zip(to).map(|(a, b)| a + t * (b - a)).collect() };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if s.in_omega(&at(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    at(lo)
}

/// The `[[agents]]` tables of n agents at 5.62 e_k in R^n (offsets 5.06 e_k): every pair
/// 7.95 apart, within r_s = 8 and beyond r_s - epsilon = 7.9, so exactly the listed pairs
/// are edges and any graph on them is valid (the outside tester's layout).
pub fn simplex_agents(n: usize) -> String {
    let mut t = String::new();
    for k in 0..n {
        let unit = |a: f64| {
            let v: Vec<String> = (0..n)
                .map(|l| if l == k { a.to_string() } else { "0.0".into() })
                .collect();
            format!("[{}]", v.join(", "))
        };
        t.push_str(&format!(
            "[[agents]]\nposition = {}\nvelocity = {}\noffset = {}\n",
            unit(5.621498910433052),
            unit(0.0),
            unit(5.059349019389748)
        ));
    }
    t
}
