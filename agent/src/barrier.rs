//! The Lyapunov-like barrier functions of Section III.B and their analytic gradients.
//!
//! Connectivity, eq. (13), on y_ij = (x_i - tau_i) - (x_j - tau_j) with s = |y_ij|,
//! r_hat = r_s - |tau_ij|, a = r_hat + r_hat^2 / mu_1:
//!   Psi^e(s) = s^2 / (a - s),   grad_{y_i} Psi^e = (2a - s) / (a - s)^2 * y_ij.
//! Psi^e(r_hat) = mu_1: the bounded barrier the energy argument of Theorem 2 relies on.
//!
//! Collision avoidance, eq. (14), on d = |x_ij| = |y_ij + tau_ij|, t = |tau_ij|,
//! b = (d_s - t)^2 / mu_2 - d_s:
//!   Psi^c(d) = (d - t)^2 / (d + b),
//!   grad_{y_i} Psi^c = (d - t)(d + 2b + t) / (d + b)^2 * x_ij / d.
//! Psi^c(d_s) = mu_2. The gradient is along x_ij, not y_ij as eq. (21) writes (errata item 5).

/// Psi^e of eq. (13) at s = |y_ij|.
pub fn psi_e(s: f64, r_hat: f64, mu1: f64) -> f64 {
    let a = r_hat + r_hat * r_hat / mu1;
    s * s / (a - s)
}

/// The scalar k with grad_{y_i} Psi^e = k * y_ij, at s = |y_ij|.
pub fn psi_e_gradient_factor(s: f64, r_hat: f64, mu1: f64) -> f64 {
    let a = r_hat + r_hat * r_hat / mu1;
    (2.0 * a - s) / ((a - s) * (a - s))
}

/// Psi^c of eq. (14) at d = |x_ij|, with t = |tau_ij|.
pub fn psi_c(d: f64, t: f64, d_s: f64, mu2: f64) -> f64 {
    let b = (d_s - t) * (d_s - t) / mu2 - d_s;
    (d - t) * (d - t) / (d + b)
}

/// The scalar k with grad_{y_i} Psi^c = k * x_ij, at d = |x_ij| > 0.
pub fn psi_c_gradient_factor(d: f64, t: f64, d_s: f64, mu2: f64) -> f64 {
    let b = (d_s - t) * (d_s - t) / mu2 - d_s;
    (d - t) * (d + 2.0 * b + t) / ((d + b) * (d + b)) / d
}

#[cfg(test)]
mod tests {
    use super::*;

    const R_HAT: f64 = 4.5;
    const MU: f64 = 37.0;
    const D_S: f64 = 1.875;

    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    /// Central differences of f at v, coordinate by coordinate.
    fn finite_gradient(f: impl Fn(&[f64]) -> f64, v: &[f64]) -> Vec<f64> {
        let h = 1e-6;
        (0..v.len())
            .map(|k| {
                let (mut plus, mut minus) = (v.to_vec(), v.to_vec());
                plus[k] += h;
                minus[k] -= h;
                (f(&plus) - f(&minus)) / (2.0 * h)
            })
            .collect()
    }

    #[test]
    fn psi_e_reaches_mu1_at_the_sensing_boundary() {
        assert!((psi_e(R_HAT, R_HAT, MU) - MU).abs() < 1e-12);
        assert_eq!(psi_e(0.0, R_HAT, MU), 0.0);
    }

    #[test]
    fn psi_c_reaches_mu2_at_the_safety_distance() {
        for t in [2.5, 3.5, 6.0] {
            assert!((psi_c(D_S, t, D_S, MU) - MU).abs() < 1e-10, "t = {t}");
            assert!(psi_c(t, t, D_S, MU).abs() < 1e-15);
        }
    }

    #[test]
    fn psi_e_gradient_matches_finite_differences() {
        for y in [[0.3, -0.2], [1.0, 2.0], [-3.0, 2.5], [0.0, 4.0]] {
            let fd = finite_gradient(|v| psi_e(norm(v), R_HAT, MU), &y);
            let k = psi_e_gradient_factor(norm(&y), R_HAT, MU);
            for c in 0..2 {
                let analytic = k * y[c];
                assert!(
                    (analytic - fd[c]).abs() < 1e-6 * (1.0 + analytic.abs()),
                    "{y:?}"
                );
            }
        }
    }

    #[test]
    fn psi_c_gradient_matches_finite_differences_and_is_along_x() {
        // y_ij with tau_ij fixed; x_ij = y_ij + tau_ij. The derivative is taken in y.
        let tau = [2.0, 1.5];
        let t = norm(&tau);
        for y in [[0.1, -0.4], [-0.5, -0.3], [-1.0, 0.2], [0.4, 0.4]] {
            let x = [y[0] + tau[0], y[1] + tau[1]];
            let f = |v: &[f64]| psi_c(norm(&[v[0] + tau[0], v[1] + tau[1]]), t, D_S, MU);
            let fd = finite_gradient(f, &y);
            let k = psi_c_gradient_factor(norm(&x), t, D_S, MU);
            for c in 0..2 {
                let analytic = k * x[c];
                assert!(
                    (analytic - fd[c]).abs() < 1e-6 * (1.0 + analytic.abs()),
                    "{y:?}"
                );
            }
        }
    }

    #[test]
    fn eq21_gradient_along_y_would_be_wrong() {
        // Errata item 5: with tau not parallel to y, the true gradient (finite differences)
        // is along x_ij = y_ij + tau_ij, not along y_ij as eq. (21) writes.
        let tau = [2.0, 0.0];
        let t = norm(&tau);
        let y = [0.0, -1.5];
        let x = [y[0] + tau[0], y[1] + tau[1]];
        let f = |v: &[f64]| psi_c(norm(&[v[0] + tau[0], v[1] + tau[1]]), t, D_S, MU);
        let g = finite_gradient(f, &y);
        let sin = |a: &[f64], b: &[f64]| (a[0] * b[1] - a[1] * b[0]) / (norm(a) * norm(b));
        assert!(
            norm(&g) > 1e-3,
            "a vanishing gradient proves nothing: {g:?}"
        );
        assert!(sin(&g, &x).abs() < 1e-6, "not along x_ij: {g:?}");
        assert!(sin(&g, &y).abs() > 0.5, "along y_ij after all: {g:?}");
    }
}
