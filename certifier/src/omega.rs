//! Omega's shape in exact arithmetic: intervals, ellipsoids and whether Omega lies inside
//! `uncertainty.bounds`, each a claim about the constraint texts as written.
//!
//! - [`Univariate`]: a constraint c0 + c1 t + c2 t^2 >= 0 in one parameter whose set is an
//!   interval (c2 <= 0). Its ends are roots; [`Univariate::enclosure`] rounds them outward to
//!   doubles, checking each candidate end x exactly (x <= r1 iff x <= vertex and q(x) <= 0).
//!   The textbook formula in floating point cancelled the box [47.98, 47.9800016099] to its
//!   midpoint.
//! - [`Ellipsoid`]: one constraint alpha + b . theta - theta^T A theta >= 0 with A positive
//!   definite, and a map theta = c + R phi (c, R doubles) proven to cover it: with
//!   s(c + R phi) = s0 + g . phi - phi^T H phi (s0 = s(c), g = R^T (b - 2 A c), H = R^T A R,
//!   all exact) and H >= h I, s <= s0 + |g| rho - h rho^2 for rho = |phi|, which is < 0 for
//!   every rho > 1 when h > 0, |g| <= 2 h and s0 + |g| <= h. So every theta of Omega is
//!   c + R phi with |phi| <= 1. R is computed from A in floating point, refined once against
//!   the exact H (a thin ellipsoid, axes 1 and 1e7, lost 1% of its long axis to the
//!   eigenvalue solver) and, if the check still fails, enlarged by 1 + eta.
//! - [`containment`]: Omega inside `bounds` (what the sampling and the SDP verification
//!   assume), proven from the intervals or the ellipsoid, refuted by an exact point of Omega
//!   outside the box, or neither.

use formation_core::exact::{self, down, rational, show, up};
use formation_core::{ExactPoly, Scenario};
use nalgebra::DMatrix;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};

type Q = BigRational;

/// The doubles as exact rationals (finite by construction where it is used).
fn q(x: f64) -> Q {
    rational(x).unwrap_or_else(Zero::zero)
}

/// A constraint in one parameter whose set is an interval (possibly a half-line).
#[derive(Clone, Debug)]
pub struct Univariate {
    pub param: usize,
    /// c0 + c1 t + c2 t^2, c2 <= 0.
    coef: [Q; 3],
}

impl Univariate {
    /// The constraint `s` as one, when it is (degree <= 2 in one parameter, c2 <= 0).
    pub fn of(s: &ExactPoly, r: usize) -> Option<Self> {
        let mut var = None;
        let mut coef = [Q::zero(), Q::zero(), Q::zero()];
        for (m, c) in s.terms() {
            let d = m.iter().sum::<u32>() as usize;
            if d > 2 {
                return None;
            }
            if d > 0 {
                let k = (0..r).find(|&k| m[k] > 0)?;
                if m[k] as usize != d || var.is_some_and(|v| v != k) {
                    return None;
                }
                var = Some(k);
            }
            coef[d] += c;
        }
        let param = var?;
        let linear_only = coef[2].is_zero() && coef[1].is_zero();
        (!linear_only && !coef[2].is_positive()).then_some(Univariate { param, coef })
    }

    fn value(&self, x: &Q) -> Q {
        let [c0, c1, c2] = &self.coef;
        c0 + x * (c1 + c2 * x)
    }

    /// Doubles (lo, hi) with the exact set inside [lo, hi] (infinite for a half-line);
    /// `None` when the set is empty.
    pub fn enclosure(&self) -> Option<(f64, f64)> {
        let [c0, c1, c2] = &self.coef;
        if c2.is_zero() {
            // c0 + c1 t >= 0: one exact root.
            let root = -c0 / c1;
            return Some(if c1.is_positive() {
                (down(&root), f64::INFINITY)
            } else {
                (f64::NEG_INFINITY, up(&root))
            });
        }
        let disc = c1 * c1 - Q::from_integer(4.into()) * c2 * c0;
        if disc.is_negative() {
            return None;
        }
        let vertex = -c1 / (Q::from_integer(2.into()) * c2);
        let (r1, r2) = self.float_roots(&disc);
        let lo = self.walk(r1.min(down(&vertex)), &vertex, -1.0);
        let hi = self.walk(r2.max(up(&vertex)), &vertex, 1.0);
        Some((lo, hi))
    }

    /// Floating-point roots by the stable formula (no cancellation between -c1 and the root
    /// of the discriminant): a starting point only.
    fn float_roots(&self, disc: &Q) -> (f64, f64) {
        let [c0, c1, c2] = self.coef.clone().map(|c| c.to_f64().unwrap_or(f64::NAN));
        let d = disc.to_f64().unwrap_or(f64::NAN).sqrt();
        let big = -0.5 * (c1 + c1.signum() * d);
        let (a, b) = (big / c2, c0 / big);
        (a.min(b), a.max(b))
    }

    /// From `x`, steps away from the vertex (direction `dir`) with doubling steps until x is
    /// outside the open set: q(x) <= 0 on the far side of the vertex, so x bounds a root.
    fn walk(&self, mut x: f64, vertex: &Q, dir: f64) -> f64 {
        if x.is_nan() {
            x = if dir < 0.0 { down(vertex) } else { up(vertex) };
        }
        let mut step = f64::EPSILON * x.abs().max(f64::MIN_POSITIVE);
        for _ in 0..2_100 {
            if !x.is_finite() {
                return dir * f64::INFINITY;
            }
            let xq = q(x);
            let beyond = if dir < 0.0 {
                &xq <= vertex
            } else {
                &xq >= vertex
            };
            if beyond && !self.value(&xq).is_positive() {
                return x;
            }
            x += dir * step;
            step *= 2.0;
        }
        dir * f64::INFINITY
    }

    /// Whether the set lies inside [lo, hi], exactly.
    pub fn within(&self, lo: &Q, hi: &Q) -> bool {
        let [_, c1, c2] = &self.coef;
        if c2.is_zero() {
            return false; // a half-line
        }
        let vertex = -c1 / (Q::from_integer(2.into()) * c2);
        lo <= &vertex
            && &vertex <= hi
            && !self.value(lo).is_positive()
            && !self.value(hi).is_positive()
    }
}

/// A verified ellipsoid: every theta with s(theta) >= 0 is `center + map phi`, |phi| <= 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Ellipsoid {
    pub center: Vec<f64>,
    /// R by rows.
    pub map: Vec<Vec<f64>>,
    /// The enlargement 1 + eta that the proof needed (0 when none).
    pub eta: f64,
}

/// How much larger than computed the map may be made before the cells give up.
const ETAS: [f64; 6] = [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3];

/// alpha, b and A of s = alpha + b . theta - theta^T A theta, when s has degree 2.
fn quadratic_parts(s: &ExactPoly, r: usize) -> Option<(Q, Vec<Q>, Vec<Vec<Q>>)> {
    if s.degree() != 2 {
        return None;
    }
    let mut alpha = Q::zero();
    let mut b = vec![Q::zero(); r];
    let mut a = vec![vec![Q::zero(); r]; r];
    let half = Q::new(1.into(), 2.into());
    for (m, c) in s.terms() {
        let vars: Vec<usize> = (0..r)
            .flat_map(|k| std::iter::repeat_n(k, m[k] as usize))
            .collect();
        match vars[..] {
            [] => alpha += c,
            [k] => b[k] += c,
            [k, l] if k == l => a[k][k] -= c,
            [k, l] => {
                a[k][l] -= &c * &half;
                a[l][k] -= &c * &half;
            }
            _ => return None,
        }
    }
    Some((alpha, b, a))
}

/// Whether the symmetric `m` is positive semidefinite (`strict`: definite), exactly, by
/// symmetric elimination (a zero pivot needs a zero column below it).
fn psd(m: &[Vec<Q>], strict: bool) -> bool {
    let mut m = m.to_vec();
    let n = m.len();
    for k in 0..n {
        let p = m[k][k].clone();
        if p.is_negative() || (strict && p.is_zero()) {
            return false;
        }
        if p.is_zero() {
            if (k + 1..n).any(|i| !m[i][k].is_zero()) {
                return false;
            }
            continue;
        }
        let pivot_row = m[k].clone();
        for row in m.iter_mut().skip(k + 1) {
            let f = &row[k] / &p;
            for (x, y) in row.iter_mut().zip(&pivot_row).skip(k + 1) {
                *x -= &f * y;
            }
        }
    }
    true
}

/// A^-1 v for a positive definite A (Gauss elimination in rationals).
fn solve(a: &[Vec<Q>], v: &[Q]) -> Vec<Q> {
    let n = v.len();
    let mut m: Vec<Vec<Q>> = a
        .iter()
        .zip(v)
        .map(|(row, x)| {
            let mut row = row.clone();
            row.push(x.clone());
            row
        })
        .collect();
    for k in 0..n {
        let pivot_row = m[k].clone();
        for (i, row) in m.iter_mut().enumerate() {
            if i != k && !row[k].is_zero() {
                let f = &row[k] / &pivot_row[k];
                for (x, y) in row.iter_mut().zip(&pivot_row).skip(k) {
                    *x -= &f * y;
                }
            }
        }
    }
    (0..n).map(|k| &m[k][n] / &m[k][k]).collect()
}

fn to_f64_matrix(m: &[Vec<Q>]) -> DMatrix<f64> {
    let n = m.len();
    DMatrix::from_fn(n, n, |i, j| m[i][j].to_f64().unwrap_or(f64::NAN))
}

/// R^T M R for R given by rows in doubles, exactly.
fn congruence(r_rows: &[Vec<f64>], m: &[Vec<Q>]) -> Vec<Vec<Q>> {
    let n = m.len();
    let r: Vec<Vec<Q>> = r_rows
        .iter()
        .map(|row| row.iter().map(|&x| q(x)).collect())
        .collect();
    let mr: Vec<Vec<Q>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (0..n).map(|k| &m[i][k] * &r[k][j]).sum())
                .collect()
        })
        .collect();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (0..n).map(|k| &r[k][i] * &mr[k][j]).sum())
                .collect()
        })
        .collect()
}

impl Ellipsoid {
    /// The ellipsoid of constraint `s`: `Ok(None)` when `s` is not one (not of degree 2, A
    /// not positive definite, or an empty or one-point set); `Err` when it is one but no map
    /// could be proven to cover it.
    pub fn of(s: &ExactPoly, r: usize) -> Result<Option<Self>, String> {
        let Some((alpha, b, a)) = quadratic_parts(s, r) else {
            return Ok(None);
        };
        if r == 0 || !psd(&a, true) {
            return Ok(None);
        }
        // Centre c = A^-1 b / 2, rounded; s0 = s(c) exactly (no cancellation of alpha and
        // c^T A c: radius 2^-13 at (300, 10) lost the radius to it).
        let half = Q::new(1.into(), 2.into());
        let center: Vec<f64> = solve(&a, &b)
            .iter()
            .map(|x| exact::down(&(x * &half)))
            .collect();
        let (s0, grad) = centred(&alpha, &b, &a, &center);
        if !s0.is_positive() {
            return Ok(None);
        }
        let level = s0.to_f64().unwrap_or(f64::NAN);
        let map = refined_map(&a, level);
        for eta in ETAS {
            let scaled: Vec<Vec<f64>> = map
                .iter()
                .map(|row| row.iter().map(|x| x * (1.0 + eta)).collect())
                .collect();
            if covers(&scaled, &a, &grad, &s0) {
                return Ok(Some(Ellipsoid {
                    center,
                    map: scaled,
                    eta,
                }));
            }
        }
        Err(format!(
            "the map theta = c + R phi onto the ellipsoid could not be proven to cover it (c = {center:?}), even enlarged by 1e-3"
        ))
    }

    /// Whether the box of `theta_k in [c_k - |R_k|, c_k + |R_k|]` (R_k row k of the map),
    /// which contains the ellipsoid, lies inside [lo, hi] per parameter, exactly.
    pub fn within(&self, bounds: &[(Q, Q)]) -> bool {
        self.center
            .iter()
            .zip(&self.map)
            .zip(bounds)
            .all(|((&c, row), (lo, hi))| {
                let reach: Q = row.iter().map(|&x| q(x) * q(x)).sum();
                let (below, above) = (q(c) - lo, hi - q(c));
                !below.is_negative()
                    && !above.is_negative()
                    && &below * &below >= reach
                    && &above * &above >= reach
            })
    }
}

/// s0 = s(c) and the gradient b - 2 A c of s at the double `center`, exactly.
fn centred(alpha: &Q, b: &[Q], a: &[Vec<Q>], center: &[f64]) -> (Q, Vec<Q>) {
    let cq: Vec<Q> = center.iter().map(|&x| q(x)).collect();
    let ac: Vec<Q> = a
        .iter()
        .map(|row| row.iter().zip(&cq).map(|(x, y)| x * y).sum())
        .collect();
    let s0 = alpha + b.iter().zip(&cq).map(|(x, y)| x * y).sum::<Q>()
        - cq.iter().zip(&ac).map(|(x, y)| x * y).sum::<Q>();
    let two = Q::from_integer(2.into());
    let grad = b.iter().zip(&ac).map(|(bk, ack)| bk - &two * ack).collect();
    (s0, grad)
}

/// R = sqrt(level) A^(-1/2) in doubles (exactly rho I for a ball), then once refined: with
/// H0 = R^T A R exact and C the Cholesky factor of H0 / level, R C^-T maps the unit ball onto
/// the ellipsoid up to rounding of a well-conditioned matrix.
fn refined_map(a: &[Vec<Q>], level: f64) -> Vec<Vec<f64>> {
    let r = a.len();
    let is_ball = (0..r).all(|k| {
        (0..r).all(|l| {
            if k == l {
                a[k][k] == a[0][0]
            } else {
                a[k][l].is_zero()
            }
        })
    });
    let af = to_f64_matrix(a);
    if is_ball {
        let rho = (level / af[(0, 0)]).sqrt();
        return (0..r)
            .map(|k| (0..r).map(|l| if k == l { rho } else { 0.0 }).collect())
            .collect();
    }
    let eig = nalgebra::SymmetricEigen::new(af);
    let inv_sqrt =
        nalgebra::DVector::from_iterator(r, eig.eigenvalues.iter().map(|&e| (level / e).sqrt()));
    let m = &eig.eigenvectors * DMatrix::from_diagonal(&inv_sqrt) * eig.eigenvectors.transpose();
    let rows: Vec<Vec<f64>> = (0..r)
        .map(|k| (0..r).map(|l| m[(k, l)]).collect())
        .collect();
    let h0 = to_f64_matrix(&congruence(&rows, a)) / level;
    let Some(chol) = h0.cholesky() else {
        return rows;
    };
    // R C^-T = (C^-1 R^T)^T.
    let Some(c_inv) = chol.l().try_inverse() else {
        return rows;
    };
    let refined = m * c_inv.transpose();
    (0..r)
        .map(|k| (0..r).map(|l| refined[(k, l)]).collect())
        .collect()
}

/// The covering proof of the module docs for the map `r_rows` (exact in every step).
fn covers(r_rows: &[Vec<f64>], a: &[Vec<Q>], grad: &[Q], s0: &Q) -> bool {
    let n = a.len();
    let h = congruence(r_rows, a);
    let r: Vec<Vec<Q>> = r_rows
        .iter()
        .map(|row| row.iter().map(|&x| q(x)).collect())
        .collect();
    let g: Vec<Q> = (0..n)
        .map(|l| (0..n).map(|k| &r[k][l] * &grad[k]).sum())
        .collect();
    let g2: Q = g.iter().map(|x| x * x).sum();
    let hf = to_f64_matrix(&h);
    let lam = nalgebra::SymmetricEigen::new(hf).eigenvalues.min();
    [0.0, 1e-12, 1e-6].into_iter().any(|shrink| {
        let hmin = q(lam * (1.0 - shrink));
        if !hmin.is_positive() {
            return false;
        }
        let shifted: Vec<Vec<Q>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            &h[i][j] - &hmin
                        } else {
                            h[i][j].clone()
                        }
                    })
                    .collect()
            })
            .collect();
        let room = &hmin - s0;
        psd(&shifted, false)
            && g2 <= Q::from_integer(4.into()) * &hmin * &hmin
            && !room.is_negative()
            && g2 <= &room * &room
    })
}

/// Whether Omega lies inside `uncertainty.bounds`.
#[derive(Clone, Debug, PartialEq)]
pub enum Containment {
    /// Proven, and how.
    Proven(String),
    /// Neither proven nor refuted: why not.
    Unproven(String),
    /// An exact point of Omega outside the box.
    Refuted(String),
}

/// Omega inside `bounds`? See the module docs.
pub fn containment(s: &Scenario) -> Containment {
    let bounds = s.exact_bounds();
    let exact = match s.exact_constraints() {
        Ok(e) => e,
        Err(why) => return Containment::Unproven(why),
    };
    let r = s.n_params();
    if let Some(how) = proven_inside(&exact, &bounds, r) {
        return Containment::Proven(how);
    }
    if let Some(why) = point_outside(s) {
        return Containment::Refuted(why);
    }
    let texts: Vec<String> = s
        .constraint_texts
        .iter()
        .map(|t| format!("'{t}'"))
        .collect();
    Containment::Unproven(format!(
        "Omega inside uncertainty.bounds is assumed, not proven: the constraints {} are not per-parameter intervals or one ellipsoid inside the box",
        texts.join(", ")
    ))
}

fn proven_inside(exact: &[ExactPoly], bounds: &[(Q, Q)], r: usize) -> Option<String> {
    if let [one] = exact {
        if let Ok(Some(e)) = Ellipsoid::of(one, r) {
            return e
                .within(bounds)
                .then(|| "an ellipsoid whose bounding box lies inside the bounds".to_string());
        }
    }
    let mut bounded = vec![false; r];
    for s in exact {
        if let Some(u) = Univariate::of(s, r) {
            let (lo, hi) = &bounds[u.param];
            bounded[u.param] |= u.within(lo, hi);
        }
    }
    bounded
        .iter()
        .all(|&b| b)
        .then(|| "every parameter bounded by an interval constraint inside the bounds".to_string())
}

/// Distances beyond a face of the box, in box widths, at which a point is tried.
const PROBES: [f64; 6] = [1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3];

/// An exact point of Omega just outside the box, probed from the realised theta along each
/// axis; the message names the constraints (all hold there).
fn point_outside(s: &Scenario) -> Option<String> {
    for k in 0..s.n_params() {
        let (lo, hi) = s.bounds[k];
        for f in PROBES {
            for t in [hi + f * (hi - lo), lo - f * (hi - lo)] {
                let mut theta = s.theta.clone();
                theta[k] = t;
                let values: Option<Vec<Q>> = s
                    .constraint_texts
                    .iter()
                    .map(|text| exact::value_at(text, &s.parameters, &theta).ok())
                    .collect();
                let Some(values) = values else { continue };
                if values.iter().all(|v| !v.is_negative()) {
                    let shown: Vec<String> = s
                        .constraint_texts
                        .iter()
                        .zip(&values)
                        .map(|(text, v)| format!("'{text}' = {}", show(v)))
                        .collect();
                    return Some(format!(
                        "Omega is not inside uncertainty.bounds: theta = {theta:?} satisfies every constraint ({}) in exact arithmetic but lies outside bounds[{k}] = [{lo}, {hi}]; the certifier's checks hold only inside the bounds: add a constraint that bounds {} or widen the bounds",
                        shown.join(", "),
                        s.parameters[k]
                    ));
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_traits::One;

    fn names(r: usize) -> Vec<String> {
        (1..=r).map(|k| format!("t{k}")).collect()
    }

    fn exact(text: &str, r: usize) -> ExactPoly {
        ExactPoly::parse(text, &names(r)).unwrap()
    }

    /// The box of the tester's case as one quadratic: its ends, rounded outward, not its
    /// midpoint (what the textbook formula gave).
    #[test]
    fn a_narrow_box_quadratic_keeps_its_ends() {
        let u = Univariate::of(&exact("(47.9800016099 - t1)*(t1 - (47.98))", 1), 1).unwrap();
        let (lo, hi) = u.enclosure().unwrap();
        let (lo_q, hi_q) = (
            exact::decimal("47.98").unwrap(),
            exact::decimal("47.9800016099").unwrap(),
        );
        assert!(q(lo) <= lo_q && q(hi) >= hi_q, "{lo} {hi}");
        assert!(hi - lo < 1.61e-6 && hi - lo > 1.60e-6, "{}", hi - lo);
        assert!(u.within(&lo_q, &hi_q));
        assert!(!u.within(&(&lo_q + Q::new(1.into(), 10_i64.pow(12).into())), &hi_q));
        // Linear ends are exact roots rounded outward; a half-line is never within.
        let l = Univariate::of(&exact("1 - 3*t1", 1), 1).unwrap();
        assert_eq!(
            l.enclosure(),
            Some((f64::NEG_INFINITY, up(&Q::new(1.into(), 3.into()))))
        );
        assert!(!l.within(&-Q::one(), &Q::one()));
        // Two half-lines (t1^2 >= 0.25) are not an interval.
        assert!(Univariate::of(&exact("t1^2 - 0.25", 1), 1).is_none());
    }

    /// A thin rotated ellipse (axes 1 and 1e7) and a tiny ball far from the origin: the map is
    /// proven to cover each, and the covering check fails for a map 1% too short.
    #[test]
    fn ellipsoid_maps_are_proven_to_cover() {
        let thin = "1 - 0.9126678074548399965948419776395894587039947509765625*t1^2 - 0.56464247339502959821544436636031605303287506103515625*t1*t2 - 0.0873321925451699676568040331403608433902263641357421875*t2^2";
        let far = "0.0000000149011611938476562500 - (t1 - 300)^2 - (t2 - 10)^2";
        for text in [thin, far, "1 - t1^2 - t2^2 - t3^2"] {
            let r = if text.contains("t3") { 3 } else { 2 };
            let s = exact(text, r);
            let e = Ellipsoid::of(&s, r).unwrap().unwrap();
            assert!(e.eta <= 1e-9, "{text}: eta {}", e.eta);
            let (alpha, b, a) = quadratic_parts(&s, r).unwrap();
            let (s0, grad) = centred(&alpha, &b, &a, &e.center);
            let short: Vec<Vec<f64>> = e
                .map
                .iter()
                .map(|row| row.iter().map(|x| x * 0.99).collect())
                .collect();
            assert!(!covers(&short, &a, &grad, &s0), "{text}");
        }
        // The unit ball keeps R = I exactly.
        let e = Ellipsoid::of(&exact("1 - t1^2 - t2^2", 2), 2)
            .unwrap()
            .unwrap();
        assert_eq!((e.map, e.eta), (vec![vec![1.0, 0.0], vec![0.0, 1.0]], 0.0));
        assert_eq!(Ellipsoid::of(&exact("1 - t1^2 + t2^2", 2), 2), Ok(None));
    }
}
