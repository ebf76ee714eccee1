//! Scale invariance: the certifier works on normalised data and reports in the scenario's
//! units.
//!
//! Every tolerance of the pipeline (certify_tol, witness_tol, the solver's, the slacks of the
//! verification and of the cells) is absolute, so without this a scenario whose weights are
//! all near 1e-300 (or 1e300), or whose Omega is a box of width 1e-9 at 4.8e1, meets them
//! at another scale than Examples 2 and 3. [`Normalised::of`] rewrites the scenario, in exact
//! rational arithmetic on its texts, as
//! - theta = c + h phi coordinate by coordinate, with c and h the centre and half widths of
//!   `uncertainty.bounds` as written, so that the bounds become [-1, 1]^r (exact: c and h
//!   are rationals, the polynomials are substituted exactly and written back as exact
//!   texts);
//! - every weight divided by 2^e, 2^e near the middle (in log2) of the weights' sizes (a
//!   weight's size: its largest coefficient): the weights scale by a power of two, exact in
//!   binary, and lambda_2, every SDP's optimum and every bound scale by 2^-e with them (the
//!   Laplacian is linear in the weights, Theorem 1's c* and the margins are homogeneous of
//!   degree 1). The middle keeps mixed scales (1e8 and 1e-4) as far from 1 on both sides
//!   as they were: dividing by the smallest put 1e12 entries before the solver, whose margin
//!   SDP then ended DualInfeasible;
//! - certify_tol and witness_tol multiplied by 2^t, 2^(e + t) the smallest weight's size:
//!   the tolerances are relative to the smallest weight (lambda_2 is at most about it on a
//!   sparse graph; relative to the largest, weights of 1e8 and 1e-4 could not certify);
//! - every constraint divided by a power of two near its largest coefficient (Omega is the
//!   same set).
//!
//! Data of ordinary size is left as written: the weights when their scales are within
//! [2^-4, 2^4] (Examples 2 and 3, the ring: e = t = 0), a constraint whose largest
//! coefficient is, the parameters when the bounds are already [-1, 1]^r. The tolerances
//! therefore mean what they always did for weights of order 1.
//!
//! The report is mapped back by [`crate::certify()`]: bounds times 2^e (a lower bound rounded
//! down where that product is not exact), thetas by theta = c + h phi, and a witness proven
//! again (module [`crate::proof`]) on the scenario's own texts at the point it is reported at.

use formation_core::exact::{
    self, affine_substitution, exact_text, log2_magnitude, power_of_two, rational,
};
use formation_core::{ExactPoly, Scenario};
use num_rational::BigRational;
use num_traits::{One, ToPrimitive, Zero};

/// Weights and constraints whose scale 2^k has |k| at most this are left as written.
pub const ORDINARY_SCALE_LOG2: i64 = 4;

/// A scenario rewritten on normalised data, and the map back.
#[derive(Clone, Debug)]
pub struct Normalised {
    /// The rewritten scenario: bounds [-1, 1]^r, weights of order 1.
    pub scenario: Scenario,
    /// The weights were divided by 2^`weight_exponent`.
    pub weight_exponent: i32,
    /// The tolerances (certify_tol, witness_tol) apply to the normalised data times
    /// 2^`tolerance_exponent` (<= 0): relative to the smallest weight's size.
    pub tolerance_exponent: i32,
    /// theta = centre + half phi (exact).
    centre: Vec<BigRational>,
    half: Vec<BigRational>,
    /// What was changed, for the report.
    pub summary: NormalisationSummary,
}

/// The normalisation in the report (`--json`: `normalisation`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NormalisationSummary {
    /// The weights were divided by 2^this (0: as written).
    pub weight_exponent: i32,
    /// certify_tol and witness_tol were multiplied by 2^this for the normalised data.
    pub tolerance_exponent: i32,
    /// theta = theta_centre + theta_half_width * phi, phi in [-1, 1]^r (rounded to f64).
    pub theta_centre: Vec<f64>,
    pub theta_half_width: Vec<f64>,
    /// Powers of two the constraints were divided by (0: as written).
    pub constraint_exponents: Vec<i32>,
}

impl Normalised {
    /// The normalised scenario, `Ok(None)` when the data is already normalised, or why it
    /// cannot be formed (a text that does not parse exactly).
    pub fn of(s: &Scenario) -> Result<Option<Normalised>, String> {
        let r = s.n_params();
        let (centre, half): (Vec<BigRational>, Vec<BigRational>) = s
            .exact_bounds()
            .into_iter()
            .map(|(lo, hi)| {
                let two = BigRational::from_integer(2.into());
                (&(&lo + &hi) / &two, &(&hi - &lo) / &two)
            })
            .unzip();
        if half.iter().any(Zero::is_zero) {
            return Err("a parameter's bounds are a single point: not normalised".into());
        }
        let moved = !(centre.iter().all(Zero::is_zero) && half.iter().all(One::is_one));
        let substitute = |p: ExactPoly| {
            if moved {
                affine_substitution(&p, &centre, &half)
            } else {
                p
            }
        };
        let weights: Vec<ExactPoly> = s.exact_weights()?.into_iter().map(substitute).collect();
        let constraints: Vec<ExactPoly> =
            s.exact_constraints()?.into_iter().map(substitute).collect();
        let sizes: Vec<i64> = weights.iter().filter_map(size_log2).collect();
        let (smallest, largest) = (sizes.iter().min(), sizes.iter().max());
        // The data's scale: the middle of the weights' sizes (in log2), so that mixed scales
        // (1e8 and 1e-4) stay as far from 1 on both sides as they were; the tolerances'
        // scale: the smallest weight's.
        let middle = smallest.zip(largest).map(|(a, b)| (a + b).div_euclid(2));
        let weight_exponent = ordinary_or(middle);
        let tolerance_exponent = ordinary_or(smallest.copied()) - weight_exponent;
        let constraint_exponents: Vec<i64> = constraints
            .iter()
            .map(|c| ordinary_or(size_log2(c)))
            .collect();
        let unchanged = weight_exponent == 0 && tolerance_exponent == 0;
        if !moved && unchanged && constraint_exponents.iter().all(|&e| e == 0) {
            return Ok(None);
        }
        let mut out = s.clone();
        for (edge, w) in out.edges.iter_mut().zip(&weights) {
            let w = w.scale(power_of_two(-weight_exponent));
            edge.weight_text = exact_text(&w, &s.parameters);
            edge.weight = exact::rounded(&w);
        }
        out.constraint_texts.clear();
        out.constraints.clear();
        for (c, &e) in constraints.iter().zip(&constraint_exponents) {
            let c = c.scale(power_of_two(-e));
            out.constraint_texts.push(exact_text(&c, &s.parameters));
            out.constraints.push(exact::rounded(&c));
        }
        out.bounds = vec![(-1.0, 1.0); r];
        let back = Normalised {
            scenario: out,
            weight_exponent: weight_exponent as i32,
            tolerance_exponent: tolerance_exponent as i32,
            summary: NormalisationSummary {
                weight_exponent: weight_exponent as i32,
                tolerance_exponent: tolerance_exponent as i32,
                theta_centre: centre
                    .iter()
                    .map(|c| c.to_f64().unwrap_or(f64::NAN))
                    .collect(),
                theta_half_width: half
                    .iter()
                    .map(|h| h.to_f64().unwrap_or(f64::NAN))
                    .collect(),
                constraint_exponents: constraint_exponents.iter().map(|&e| e as i32).collect(),
            },
            centre,
            half,
        };
        let theta = back.to_phi(&s.theta);
        let mut back = back;
        back.scenario.theta = theta;
        Ok(Some(back))
    }

    /// phi of a theta (nearest doubles, clamped to [-1, 1]).
    pub fn to_phi(&self, theta: &[f64]) -> Vec<f64> {
        theta
            .iter()
            .enumerate()
            .map(|(k, &t)| {
                let q = rational(t).unwrap_or_else(Zero::zero);
                let phi = (q - &self.centre[k]) / &self.half[k];
                phi.to_f64().unwrap_or(0.0).clamp(-1.0, 1.0)
            })
            .collect()
    }

    /// The exact theta = c + h phi of a phi.
    pub fn to_theta_exact(&self, phi: &[f64]) -> Vec<BigRational> {
        phi.iter()
            .enumerate()
            .map(|(k, &p)| {
                let p = rational(p).unwrap_or_else(Zero::zero);
                &self.centre[k] + &self.half[k] * p
            })
            .collect()
    }

    /// theta of a phi, each coordinate the nearest double.
    pub fn to_theta(&self, phi: &[f64]) -> Vec<f64> {
        self.to_theta_exact(phi)
            .iter()
            .map(|q| q.to_f64().unwrap_or(f64::NAN))
            .collect()
    }

    /// theta of a phi, each coordinate the double next to the exact value on the side of
    /// the centre (so that a point of a box stays in it; the witness's first try).
    pub fn to_theta_inward(&self, phi: &[f64]) -> Vec<f64> {
        self.to_theta_exact(phi)
            .iter()
            .zip(&self.centre)
            .map(|(q, c)| if q > c { exact::down(q) } else { exact::up(q) })
            .collect()
    }

    /// A value of the normalised data in the scenario's units (times 2^e), rounded to the
    /// nearest.
    pub fn value(&self, x: f64) -> f64 {
        times_power_of_two(x, self.weight_exponent)
    }

    /// A lower bound of the normalised data in the scenario's units: times 2^e, rounded
    /// down when the product is not exact (underflow into subnormal numbers).
    pub fn lower_bound(&self, x: f64) -> f64 {
        let y = times_power_of_two(x, self.weight_exponent);
        let exact = rational(x).map(|q| q * power_of_two(self.weight_exponent as i64));
        match (exact, rational(y)) {
            (Some(want), Some(got)) if got > want => exact::next_down(y),
            (Some(_), Some(_)) => y,
            // Not finite (or the product overflowed): a bound of -inf bounds nothing.
            _ => f64::NEG_INFINITY,
        }
    }
}

/// log2 of a polynomial's largest coefficient (to within one); `None` for 0.
fn size_log2(p: &ExactPoly) -> Option<i64> {
    p.terms().filter_map(|(_, c)| log2_magnitude(&c)).max()
}

/// The exponent to divide by: 0 for an ordinary scale (or none at all), else the scale's.
fn ordinary_or(k: Option<i64>) -> i64 {
    match k {
        Some(k) if k.abs() > ORDINARY_SCALE_LOG2 => k,
        _ => 0,
    }
}

/// x 2^e in two halves (each factor a normal double for |e| <= 2,000).
fn times_power_of_two(x: f64, e: i32) -> f64 {
    let half = e / 2;
    x * 2f64.powi(half) * 2f64.powi(e - half)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(weights: &[&str], constraint: &str, bounds: &str) -> Scenario {
        let mut t = String::from("name = \"n\"\n[model]\ndimension = 2\nr_a = 0.75\nr_s = 8.0\nr_z = 2.5\nr_c = 0.9375\nd_s = 1.875\nepsilon = 0.1\n");
        t.push_str(&format!("[uncertainty]\nparameters = [\"t1\", \"t2\"]\nconstraints = [\"{constraint}\"]\nbounds = {bounds}\n"));
        t.push_str("[graph]\nedges = [\n");
        for (k, w) in weights.iter().enumerate() {
            t.push_str(&format!(
                "  {{ between = [{}, {}], weight = \"{w}\" }},\n",
                k + 1,
                k + 2
            ));
        }
        let tree: Vec<String> = (1..=weights.len())
            .map(|k| format!("[{k}, {}]", k + 1))
            .collect();
        t.push_str(&format!("]\n[formation]\nedges = [{}]\n", tree.join(", ")));
        // 5 apart in a line: exactly the listed neighbours are within r_s = 8.
        for k in 0..=weights.len() {
            t.push_str(&format!(
                "[[agents]]\nposition = [{x}.0, 0.0]\nvelocity = [0.0, 0.0]\noffset = [{x}.0, 0.0]\n",
                x = 5 * k
            ));
        }
        t.push_str("[simulation]\ndt = 0.01\nt_final = 1.0\n");
        Scenario::from_toml_str(&t).unwrap()
    }

    #[test]
    fn ordinary_data_is_left_as_written() {
        let s = scenario(&["3 + 2*t1", "2"], "1 - t1^2 - t2^2", "[[-1, 1], [-1, 1]]");
        assert!(Normalised::of(&s).unwrap().is_none());
    }

    /// Weights of 1e-300 on a small far ball: the rewritten data has weights of order 1 and
    /// bounds [-1, 1]^2, the weights' values are the originals' over 2^e exactly, and the
    /// maps back are exact where the numbers allow.
    #[test]
    fn tiny_weights_on_a_far_ball_become_order_one() {
        let s = scenario(
            &["1e-300 + 1e-301*t1", "1e-300 - 1e-301*t2"],
            "0.0000000149011611938 - (t1 - 300)^2 - (t2 - 10)^2",
            "[[299.99, 300.01], [9.99, 10.01]]",
        );
        let n = Normalised::of(&s).unwrap().unwrap();
        assert!(
            (-1000..=-990).contains(&n.weight_exponent),
            "{}",
            n.weight_exponent
        );
        assert_eq!(n.scenario.bounds, vec![(-1.0, 1.0); 2]);
        // The smallest weight's largest coefficient (edge 2-3 is -1e-303 phi2 here) is near
        // the tolerances' unit 2^t, the largest (3.1e-299) near 2^-t: the middle is 1.
        let smallest = n
            .scenario
            .edges
            .iter()
            .map(|e| e.weight.terms().map(|(_, c)| c.abs()).fold(0.0, f64::max))
            .fold(f64::INFINITY, f64::min);
        let unit = 2f64.powi(n.tolerance_exponent);
        assert!(
            (0.25..=4.0).contains(&(smallest / unit)),
            "{smallest} {unit}"
        );
        let phi = [0.5, -0.25];
        let theta = n.to_theta_exact(&phi);
        let names = &s.parameters;
        for (orig, norm) in s.edges.iter().zip(&n.scenario.edges) {
            let w = ExactPoly::value_of_text(&orig.weight_text, names, &theta).unwrap();
            let p: Vec<BigRational> = phi.iter().map(|&x| rational(x).unwrap()).collect();
            let v = ExactPoly::value_of_text(&norm.weight_text, names, &p).unwrap();
            assert_eq!(v * power_of_two(n.weight_exponent as i64), w);
        }
        // theta near 300 is rounded to 6e-14, 6e-12 of the half width 0.01.
        let back = n.to_phi(&n.to_theta(&phi));
        assert!(
            back.iter().zip(phi).all(|(b, p)| (b - p).abs() < 1e-11),
            "{back:?}"
        );
        // A lower bound that underflows is rounded down, one that does not is exact.
        assert_eq!(n.lower_bound(1.0), 2f64.powi(n.weight_exponent));
        let x = (1.0 + f64::EPSILON) * 2f64.powi(-60);
        let exact = rational(x).unwrap() * power_of_two(n.weight_exponent as i64);
        let lower = n.lower_bound(x);
        assert!(
            rational(lower).unwrap() <= exact && lower > 0.0,
            "{lower:e}"
        );
    }
}
