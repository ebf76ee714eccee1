//! The distributed controller (16): agent i's input from its own state, the states of its
//! current neighbours N_i^s(t) and the link weights G_ij(t, theta) it is given.
//!
//! u_i = - sum_{j in N_i^sf} grad_{y_i} Psi^e_ij      (alpha^e: keep formation edges)
//!       - sum_{j in N_i^sz} grad_{y_i} Psi^c_ij      (alpha^c: avoid collisions)
//!       - sum_{j in N_i^s}  G_ij y_ij                (beta^y: formation consensus)
//!       - sum_{j in N_i^s}  G_ij rho_ij              (beta^rho: velocity consensus)
//!
//! N_i^sf are the current neighbours that are formation neighbours; N_i^sz the current
//! neighbours closer than r_z (all of them, formation or not: errata item 6). This is the
//! one function every agent process calls, and the in-process simulation calls it too, so
//! both runs compute bit-identical inputs when fed the same neighbours in the same order.

use std::borrow::Borrow;

use formation_core::Scenario;

use crate::barrier::{psi_c_gradient_factor, psi_e_gradient_factor};

/// The design data of (13), (14), (16) shared by all agents.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerParams {
    pub r_s: f64,
    pub r_z: f64,
    pub d_s: f64,
    pub mu1: f64,
    pub mu2: f64,
}

impl ControllerParams {
    pub fn from_scenario(s: &Scenario) -> Self {
        ControllerParams {
            r_s: s.radii.r_s,
            r_z: s.radii.r_z,
            d_s: s.radii.d_s,
            mu1: s.mu1,
            mu2: s.mu2,
        }
    }
}

/// Agent i's own state and formation offset tau_i.
#[derive(Clone, Copy, Debug)]
pub struct OwnState<'a> {
    pub position: &'a [f64],
    pub velocity: &'a [f64],
    pub offset: &'a [f64],
}

/// One current neighbour j in N_i^s(t), as agent i senses it.
#[derive(Clone, Copy, Debug)]
pub struct Neighbor<'a> {
    /// 0-based agent id; callers pass neighbours sorted by id.
    pub id: usize,
    pub position: &'a [f64],
    pub velocity: &'a [f64],
    pub offset: &'a [f64],
    /// G_ij(t, theta) of the link.
    pub weight: f64,
    /// Whether (i, j) is in E^f.
    pub formation: bool,
}

/// Writes u_i of eq. (16) into `out` (length n). Pass neighbours in ascending id order
/// (a slice, or an iterator of `Neighbor`s) so that every caller sums in the same order
/// and gets bit-identical results. No allocation.
pub fn control_input<'a, I>(p: &ControllerParams, own: &OwnState, neighbors: I, out: &mut [f64])
where
    I: IntoIterator,
    I::Item: Borrow<Neighbor<'a>>,
{
    // The same sum, compiled with n known for the planar and spatial teams (the loops over
    // coordinates unrolled, no bounds checks): every operation and its order as for any n,
    // so the bits are those of the general case.
    match out.len() {
        2 => sum_over_neighbors::<2, _>(p, own, neighbors, out),
        3 => sum_over_neighbors::<3, _>(p, own, neighbors, out),
        _ => sum_over_neighbors::<0, _>(p, own, neighbors, out),
    }
}

/// (16) summed neighbour by neighbour in the given order; `N` the dimension, or 0 for
/// "the length of `out`".
#[inline(always)]
fn sum_over_neighbors<'a, const N: usize, I>(
    p: &ControllerParams,
    own: &OwnState,
    neighbors: I,
    out: &mut [f64],
) where
    I: IntoIterator,
    I::Item: Borrow<Neighbor<'a>>,
{
    let n = if N == 0 { out.len() } else { N };
    let (xi, vi, ti) = (&own.position[..n], &own.velocity[..n], &own.offset[..n]);
    let out = &mut out[..n];
    out.fill(0.0);
    let mut previous_id = None;
    for nb in neighbors {
        let nb = nb.borrow();
        debug_assert!(
            previous_id < Some(nb.id),
            "neighbours not in ascending id order"
        );
        previous_id = Some(nb.id);
        let (xj, vj, tj) = (&nb.position[..n], &nb.velocity[..n], &nb.offset[..n]);
        let mut x2 = 0.0; // |x_ij|^2
        let mut y2 = 0.0; // |y_ij|^2
        let mut t2 = 0.0; // |tau_ij|^2
        for k in 0..n {
            let x = xi[k] - xj[k];
            let tau = ti[k] - tj[k];
            let y = x - tau;
            x2 += x * x;
            y2 += y * y;
            t2 += tau * tau;
        }
        let (d, t) = (x2.sqrt(), t2.sqrt());
        // Coefficient of y_ij: consensus weight plus the connectivity barrier's pull.
        let mut ky = nb.weight;
        if nb.formation {
            ky += psi_e_gradient_factor(y2.sqrt(), p.r_s - t, p.mu1);
        }
        // Coefficient of x_ij: the collision barrier, active inside r_z.
        let kx = if d < p.r_z {
            psi_c_gradient_factor(d, t, p.d_s, p.mu2)
        } else {
            0.0
        };
        for (k, u) in out.iter_mut().enumerate() {
            let x = xi[k] - xj[k];
            let y = x - (ti[k] - tj[k]);
            let rho = vi[k] - vj[k];
            *u -= ky * y + kx * x + nb.weight * rho;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::{psi_c, psi_e};

    fn params() -> ControllerParams {
        ControllerParams {
            r_s: 8.0,
            r_z: 2.5,
            d_s: 1.875,
            mu1: 50.0,
            mu2: 50.0,
        }
    }

    fn nb<'a>(
        id: usize,
        x: &'a [f64],
        v: &'a [f64],
        tau: &'a [f64],
        w: f64,
        f: bool,
    ) -> Neighbor<'a> {
        Neighbor {
            id,
            position: x,
            velocity: v,
            offset: tau,
            weight: w,
            formation: f,
        }
    }

    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    #[test]
    fn no_neighbours_means_no_input() {
        let own = OwnState {
            position: &[1.0, 2.0],
            velocity: &[3.0, 0.0],
            offset: &[0.0, 0.0],
        };
        let mut u = [9.0, 9.0];
        control_input(&params(), &own, &[], &mut u);
        assert_eq!(u, [0.0, 0.0]);
    }

    #[test]
    fn at_the_formation_with_equal_velocities_the_input_vanishes() {
        // x_ij = tau_ij, rho_ij = 0, outside r_z: every term of (16) is zero.
        let own = OwnState {
            position: &[3.0, 0.0],
            velocity: &[1.0, 1.0],
            offset: &[3.0, 0.0],
        };
        let x = [0.0, 0.0];
        let v = [1.0, 1.0];
        let tau = [0.0, 0.0];
        let mut u = [1.0, 1.0];
        control_input(&params(), &own, &[nb(1, &x, &v, &tau, 2.5, true)], &mut u);
        assert!(norm(&u) < 1e-15, "{u:?}");
    }

    #[test]
    fn consensus_terms_are_weighted_differences() {
        // A non-formation neighbour beyond r_z: u = -G (y_ij + rho_ij).
        let own = OwnState {
            position: &[5.0, 0.0],
            velocity: &[0.5, 0.0],
            offset: &[0.0, 0.0],
        };
        let (x, v, tau) = ([0.0, 1.0], [0.0, -1.0], [1.0, 0.0]);
        let mut u = [0.0; 2];
        control_input(&params(), &own, &[nb(3, &x, &v, &tau, 2.0, false)], &mut u);
        // y_ij = x_ij - tau_ij = (5, -1) - (-1, 0) = (6, -1); rho_ij = (0.5, 1).
        assert!((u[0] - -2.0 * (6.0 + 0.5)).abs() < 1e-12);
        assert!((u[1] - -2.0 * (-1.0 + 1.0)).abs() < 1e-12);
    }

    /// u_i is minus the gradient in y_i of the pair potential Psi^e + Psi^c + G |y|^2 / 2,
    /// plus the damping -G rho_ij: check against finite differences of that potential.
    #[test]
    fn input_is_the_negative_gradient_of_the_pair_potential() {
        let p = params();
        let tau_i = [2.0, 0.5];
        let tau_j = [0.0, 0.0];
        let xj = [0.0, 0.0];
        let v = [0.0, 0.0];
        let w = 1.7;
        let tau = [tau_i[0] - tau_j[0], tau_i[1] - tau_j[1]];
        let potential = |xi: &[f64]| {
            let x = [xi[0] - xj[0], xi[1] - xj[1]];
            let y = [x[0] - tau[0], x[1] - tau[1]];
            let d = norm(&x);
            let mut phi = psi_e(norm(&y), p.r_s - norm(&tau), p.mu1) + 0.5 * w * norm(&y).powi(2);
            if d < p.r_z {
                phi += psi_c(d, norm(&tau), p.d_s, p.mu2);
            }
            phi
        };
        // Inside r_z (collision term active) and outside it.
        for xi in [[2.2, 0.3], [1.4, -1.2], [4.0, 3.0]] {
            let own = OwnState {
                position: &xi,
                velocity: &v,
                offset: &tau_i,
            };
            let mut u = [0.0; 2];
            control_input(&p, &own, &[nb(0, &xj, &v, &tau_j, w, true)], &mut u);
            let h = 1e-6;
            for k in 0..2 {
                let (mut a, mut b) = (xi, xi);
                a[k] += h;
                b[k] -= h;
                let fd = -(potential(&a) - potential(&b)) / (2.0 * h);
                assert!(
                    (u[k] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                    "{xi:?}: {u:?} vs {fd}"
                );
            }
        }
    }

    #[test]
    fn collision_term_pushes_apart_inside_r_z_and_is_off_outside() {
        let p = params();
        let (xj, v, tau0) = ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]);
        // Formation offset 3 apart along x; agents 2.0 apart: barrier pushes i away (+x).
        let own = OwnState {
            position: &[2.0, 0.0],
            velocity: &v,
            offset: &[3.0, 0.0],
        };
        let mut with_weight_zero = [0.0; 2];
        control_input(
            &p,
            &own,
            &[nb(0, &xj, &v, &tau0, 0.0, false)],
            &mut with_weight_zero,
        );
        assert!(with_weight_zero[0] > 0.0);
        let own_far = OwnState {
            position: &[2.6, 0.0],
            velocity: &v,
            offset: &[3.0, 0.0],
        };
        let mut far = [0.0; 2];
        control_input(&p, &own_far, &[nb(0, &xj, &v, &tau0, 0.0, false)], &mut far);
        assert_eq!(far, [0.0, 0.0]);
    }

    /// The planar and spatial specialisations give the general sum's bits: random states
    /// with formation neighbours and neighbours inside r_z, in 1 to 4 dimensions.
    #[test]
    fn specialised_dimensions_give_the_general_bits() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = |lo: f64, hi: f64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            lo + (hi - lo) * (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for dim in 1..=4 {
            for _ in 0..500 {
                let mut draw = |lo, hi| (0..dim).map(|_| uniform(lo, hi)).collect::<Vec<_>>();
                let (xi, vi, ti) = (draw(-3.0, 3.0), draw(-2.0, 2.0), draw(-4.0, 4.0));
                let states: Vec<_> = (0..5)
                    .map(|_| (draw(-3.0, 3.0), draw(-2.0, 2.0), draw(-4.0, 4.0)))
                    .collect();
                let weights = draw(0.5, 3.0);
                let nbs: Vec<_> = states
                    .iter()
                    .enumerate()
                    .map(|(j, (x, v, t))| nb(j, x, v, t, weights[j % dim], j % 2 == 0))
                    .collect();
                let own = OwnState {
                    position: &xi,
                    velocity: &vi,
                    offset: &ti,
                };
                let (mut fast, mut general) = (vec![0.0; dim], vec![0.0; dim]);
                control_input(&params(), &own, &nbs, &mut fast);
                sum_over_neighbors::<0, _>(&params(), &own, &nbs, &mut general);
                let bits = |u: &[f64]| u.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&general), "dim {dim}");
            }
        }
    }

    #[test]
    fn works_in_any_dimension() {
        let own = OwnState {
            position: &[1.0],
            velocity: &[0.0],
            offset: &[0.0],
        };
        let mut u = [0.0];
        control_input(
            &params(),
            &own,
            &[nb(1, &[5.0], &[0.0], &[0.0], 1.0, false)],
            &mut u,
        );
        assert!((u[0] - 4.0).abs() < 1e-12);
        let own3 = OwnState {
            position: &[1.0, 0.0, 0.0],
            velocity: &[0.0; 3],
            offset: &[0.0; 3],
        };
        let mut u3 = [0.0; 3];
        control_input(
            &params(),
            &own3,
            &[nb(1, &[0.0, 4.0, 0.0], &[0.0; 3], &[0.0; 3], 1.0, false)],
            &mut u3,
        );
        assert!((u3[0] + 1.0).abs() < 1e-12 && (u3[1] - 4.0).abs() < 1e-12 && u3[2] == 0.0);
    }
}
