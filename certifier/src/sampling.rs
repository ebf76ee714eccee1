//! Sampled upper bounds and refutation witnesses: minimise a function of theta over Omega by
//! sampling (the core's deterministic `omega_samples`) and refining the best samples with a
//! derivative-free pattern search that stays in Omega.
//!
//! Moves that leave Omega are pulled back towards an interior point (the mean of the
//! samples, or the realised theta) by bisection, so the search can slide along a curved
//! boundary (minima of lambda_min over a ball are on the sphere). Every returned point is
//! checked with `Scenario::in_omega`. None of this certifies anything: it gives the upper
//! bound min_k f(theta_k) and, when f <= 0 somewhere, a witness.

use formation_core::scenario::design::omega_samples;
use formation_core::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The best point found.
#[derive(Clone, Debug, PartialEq)]
pub struct Minimum {
    pub theta: Vec<f64>,
    pub value: f64,
    pub evaluations: usize,
}

/// Sampling effort.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchBudget {
    pub samples: usize,
    pub starts: usize,
    pub max_iterations: usize,
    /// Stop refining when the step is below this fraction of the box size.
    pub min_step: f64,
    pub seed: u64,
}

/// From this many agents on, the certifier evaluates the sampled quantities with a sparse
/// Cholesky factor and Lanczos (module `sparse_eig`), O(N) per point on the ring family,
/// instead of dense N x N eigenvalue problems (O(N^3): 198 s of a 269 s certificate at
/// N = 1,000, issue 13).
pub const SPARSE_SAMPLING_MIN_N: usize = 64;

/// Up to this many agents a point where the sparse factor fails is evaluated densely.
pub const DENSE_FALLBACK_MAX_N: usize = 3000;

impl SearchBudget {
    /// The default effort for an N-agent scenario. Below [`SPARSE_SAMPLING_MIN_N`] every
    /// sample costs a dense N x N eigenvalue problem, so the count falls like 1/N^2 (4096
    /// up to N = 30); from it on a point costs O(N), and the count falls like 1/N with a
    /// floor of 512, so the sampling's total cost grows linearly (not quadratically) in N.
    pub fn for_size(n: usize) -> Self {
        let samples = if n <= 30 {
            4096
        } else if n < SPARSE_SAMPLING_MIN_N {
            ((4096.0 * (30.0 / n as f64).powi(2)) as usize).max(128)
        } else {
            ((4096.0 * 30.0 / n as f64) as usize).max(512)
        };
        let starts = if n <= 30 {
            4
        } else if n <= 120 {
            2
        } else {
            1
        };
        SearchBudget {
            samples,
            starts,
            max_iterations: 300,
            min_step: 1e-9,
            seed: 0,
        }
    }
}

/// Minimises `f` over Omega.
pub fn minimise_over_omega(
    s: &Scenario,
    f: &dyn Fn(&[f64]) -> f64,
    budget: SearchBudget,
) -> Minimum {
    let mut evaluations = 0;
    let mut eval = |t: &[f64]| {
        evaluations += 1;
        f(t)
    };
    let r = s.n_params();
    let samples = omega_samples(s, budget.samples, budget.seed);
    if r == 0 {
        let v = eval(&s.theta);
        return Minimum {
            theta: s.theta.clone(),
            value: v,
            evaluations: 1,
        };
    }
    let mut scored: Vec<(f64, Vec<f64>)> = samples.iter().map(|t| (eval(t), t.clone())).collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Interior point for pull-backs.
    let mean: Vec<f64> = (0..r)
        .map(|k| samples.iter().map(|t| t[k]).sum::<f64>() / samples.len() as f64)
        .collect();
    let center = if s.in_omega(&mean) {
        mean
    } else {
        s.theta.clone()
    };
    let width = s.bounds.iter().map(|(lo, hi)| hi - lo).fold(0.0, f64::max);
    let mut rng = ChaCha8Rng::seed_from_u64(budget.seed ^ 0x5eed);
    let mut best = (scored[0].0, scored[0].1.clone());
    let mut starts: Vec<Vec<f64>> = Vec::new();
    for (_, t) in &scored {
        if starts.len() >= budget.starts {
            break;
        }
        let far = starts.iter().all(|u| dist(u, t) > 0.05 * width);
        if far {
            starts.push(t.clone());
        }
    }
    for start in starts {
        let mut x = start.clone();
        let mut fx = eval(&x);
        let mut h = 0.25 * width;
        for _ in 0..budget.max_iterations {
            if h < budget.min_step * width {
                break;
            }
            let mut dirs: Vec<Vec<f64>> = Vec::new();
            for k in 0..r {
                let mut d = vec![0.0; r];
                d[k] = 1.0;
                dirs.push(d.clone());
                d[k] = -1.0;
                dirs.push(d);
            }
            for _ in 0..2 {
                let d: Vec<f64> = (0..r).map(|_| rng.random_range(-1.0..1.0)).collect();
                let n = d.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
                dirs.push(d.iter().map(|v| v / n).collect());
            }
            let mut improved = false;
            for d in dirs {
                let trial: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + h * b).collect();
                let Some(y) = pull_back(s, &center, &trial) else {
                    continue;
                };
                let fy = eval(&y);
                if fy < fx {
                    x = y;
                    fx = fy;
                    improved = true;
                }
            }
            if !improved {
                h *= 0.5;
            }
        }
        if fx < best.0 {
            best = (fx, x);
        }
    }
    debug_assert!(s.in_omega(&best.1));
    Minimum {
        theta: best.1,
        value: best.0,
        evaluations,
    }
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// `trial` if in Omega, else the last point of Omega on the segment center -> trial.
fn pull_back(s: &Scenario, center: &[f64], trial: &[f64]) -> Option<Vec<f64>> {
    if s.in_omega(trial) {
        return Some(trial.to_vec());
    }
    if !s.in_omega(center) {
        return None;
    }
    let at = |t: f64| -> Vec<f64> {
        center
            .iter()
            .zip(trial)
            .map(|(c, x)| c + t * (x - c))
            .collect()
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if s.in_omega(&at(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p = at(lo);
    s.in_omega(&p).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/example2.toml"
        ))
        .unwrap();
        Scenario::from_toml_str(&text).unwrap()
    }

    /// min of a linear function over the unit disc: -|(2, 1)| at -(2, 1)/sqrt 5.
    #[test]
    fn finds_boundary_minimum_of_linear_function() {
        let s = scenario();
        let f = |t: &[f64]| 2.0 * t[0] + t[1];
        let m = minimise_over_omega(
            &s,
            &f,
            SearchBudget {
                samples: 200,
                ..SearchBudget::for_size(6)
            },
        );
        assert!((m.value + 5f64.sqrt()).abs() < 1e-6, "{m:?}");
        assert!((m.theta[0] + 2.0 / 5f64.sqrt()).abs() < 1e-3);
        assert!(s.in_omega(&m.theta));
    }
}
