//! The margin tests' own lambda_2, independent of the certifier: the Laplacian of a graph
//! whose edges are uncertain since t0 (their weight from the scenario's polynomial) or
//! added later (weight 1), and nalgebra's symmetric eigenvalues.

use std::collections::BTreeMap;

use formation_core::Scenario;
use nalgebra::DMatrix;

/// The second smallest Laplacian eigenvalue at theta of `graph` ((i, j) -> uncertain since
/// t0) without the edge `cut`.
pub fn lambda2(
    s: &Scenario,
    graph: &BTreeMap<(usize, usize), bool>,
    cut: Option<(usize, usize)>,
    theta: &[f64],
) -> f64 {
    let n = s.n_agents();
    let mut l = DMatrix::<f64>::zeros(n, n);
    for (&(i, j), &uncertain) in graph.iter().filter(|(e, _)| Some(**e) != cut) {
        let w = if uncertain {
            let e = s.edges.iter().find(|e| (e.i, e.j) == (i, j)).unwrap();
            e.weight.eval(theta)
        } else {
            1.0
        };
        l[(i, i)] += w;
        l[(j, j)] += w;
        l[(i, j)] -= w;
        l[(j, i)] -= w;
    }
    let mut ev: Vec<f64> = l.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    ev[1]
}
