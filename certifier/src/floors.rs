//! lambda_2 from the weights' floors: no SDP, any polynomial weights, any Omega inside
//! `uncertainty.bounds`.
//!
//! **Why it is sound.** L(theta) = sum_e w_e(theta) L_e with every edge term L_e positive
//! semidefinite, so w_e(theta) >= f_e for every edge and every theta in Omega gives
//! L(theta) - L(f) = sum_e (w_e(theta) - f_e) L_e >= 0 (Loewner order), and on the complement
//! of 1 (Courant-Fischer) lambda_2(L(theta)) >= lambda_2(L(f)) for every theta in Omega. The
//! floors f_e may be negative; only the one fixed Laplacian L(f) is then checked, by the
//! concavity cells' verified vertex check (a Cholesky factorisation with Higham's slack,
//! module [`crate::cells`]) at its single "vertex".
//!
//! **The floors** are interval enclosures of each weight over the box `uncertainty.bounds`
//! (which holds Omega: module [`crate::omega`]), computed in exact rational arithmetic on the
//! weights' texts as written (each monomial's range over the box exactly, the lower ends
//! summed), then rounded down to `f64`: no rounding can raise a floor.
//!
//! **When it is used.** The bound ignores how the weights move together and the shape of
//! Omega, so it is looser than the SDPs and the cells; it is what answers when those would
//! need gigabytes (a complete graph of 70 agents with quadratic weights asks 22.5 GiB of the
//! grounded margin program). Dense graphs are exactly where it is strong: lambda_2 of K_N with
//! weights >= f is N f.

use formation_core::exact::down;
use formation_core::{ExactPoly, Scenario};
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};

use crate::cells::{self, AffineCase, CellsBound, Shape};

/// A closed interval of rationals.
#[derive(Clone, Debug, PartialEq)]
struct Interval {
    lo: BigRational,
    hi: BigRational,
}

impl Interval {
    fn point(q: BigRational) -> Self {
        Interval {
            lo: q.clone(),
            hi: q,
        }
    }

    /// {x^k : x in self}, exactly.
    fn pow(&self, k: u32) -> Self {
        if k == 0 {
            return Interval::point(BigRational::one());
        }
        let (a, b) = (pow(&self.lo, k), pow(&self.hi, k));
        if k % 2 == 1 || !self.lo.is_negative() {
            Interval { lo: a, hi: b }
        } else if !self.hi.is_positive() {
            Interval { lo: b, hi: a }
        } else {
            Interval {
                lo: BigRational::zero(),
                hi: a.max(b),
            }
        }
    }

    /// {x y : x in self, y in other}, exactly.
    fn times(&self, other: &Self) -> Self {
        let products = [
            &self.lo * &other.lo,
            &self.lo * &other.hi,
            &self.hi * &other.lo,
            &self.hi * &other.hi,
        ];
        let lo = products
            .iter()
            .min()
            .cloned()
            .unwrap_or_else(BigRational::zero);
        let hi = products
            .iter()
            .max()
            .cloned()
            .unwrap_or_else(BigRational::zero);
        Interval { lo, hi }
    }
}

fn pow(q: &BigRational, k: u32) -> BigRational {
    (0..k).fold(BigRational::one(), |acc, _| acc * q)
}

/// The smallest value of `p` over the box `bounds` that interval arithmetic proves:
/// min over the box of p >= the returned rational (equal when every variable appears in at
/// most one term with one sign pattern, e.g. affine weights).
pub fn interval_floor(p: &ExactPoly, bounds: &[(BigRational, BigRational)]) -> BigRational {
    let boxes: Vec<Interval> = bounds
        .iter()
        .map(|(lo, hi)| Interval {
            lo: lo.clone(),
            hi: hi.clone(),
        })
        .collect();
    p.terms()
        .map(|(monomial, c)| {
            let range = monomial
                .iter()
                .zip(&boxes)
                .fold(Interval::point(BigRational::one()), |acc, (&k, b)| {
                    acc.times(&b.pow(k))
                });
            if c.is_negative() {
                c * range.hi
            } else {
                c * range.lo
            }
        })
        .fold(BigRational::zero(), |acc, term| acc + term)
}

/// Each edge's floor over the bounds, as an `f64` never above the exact one; the error
/// names the weight that does not parse exactly.
pub fn weight_floors(s: &Scenario) -> Result<Vec<f64>, String> {
    let bounds = s.exact_bounds();
    Ok(s.exact_weights()?
        .iter()
        .map(|w| down(&interval_floor(w, &bounds)))
        .collect())
}

/// The verified bound lambda_2(L(theta)) >= lower for every theta in Omega, from the
/// floors; `None` when L(f) itself has no positive lambda_2 (the floors prove nothing) or a
/// floor is -inf.
pub fn lambda2_by_floors(s: &Scenario) -> Result<Option<(CellsBound, f64)>, String> {
    let floors = weight_floors(s)?;
    if floors.iter().any(|f| !f.is_finite()) {
        return Ok(None);
    }
    let smallest = floors.iter().copied().fold(f64::INFINITY, f64::min);
    let case = AffineCase {
        n: s.n_agents(),
        edges: s
            .edges
            .iter()
            .zip(&floors)
            .map(|(e, &f)| (e.i, e.j, f, Vec::new()))
            .collect(),
        shape: Shape::Box {
            lo: Vec::new(),
            hi: Vec::new(),
        },
    };
    Ok(cells::lambda2_by_cells(&case, cells::DEFAULT_REL_GAP).map(|b| (b, smallest)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(text: &str) -> BigRational {
        match text.strip_prefix('-') {
            Some(positive) => -formation_core::exact::decimal(positive).unwrap(),
            None => formation_core::exact::decimal(text).unwrap(),
        }
    }

    fn poly(text: &str, names: &[&str]) -> ExactPoly {
        let names: Vec<String> = names.iter().map(|n| n.to_string()).collect();
        ExactPoly::parse(text, &names).unwrap()
    }

    #[test]
    fn even_powers_across_zero_start_at_zero() {
        let b = [(q("-2"), q("1"))];
        assert_eq!(interval_floor(&poly("1 + 0.5*t^2", &["t"]), &b), q("1"));
        assert_eq!(interval_floor(&poly("1 - 0.5*t^2", &["t"]), &b), q("-1"));
        assert_eq!(interval_floor(&poly("t^3", &["t"]), &b), q("-8"));
        let neg = [(q("-3"), q("-2"))];
        assert_eq!(interval_floor(&poly("t^2", &["t"]), &neg), q("4"));
    }

    #[test]
    fn affine_floors_are_the_exact_minimum_over_the_box() {
        // 47.98 + 1e-9 wide box far from 0: no cancellation in rationals.
        let b = [(q("47.98"), q("47.980000001")), (q("-1"), q("1"))];
        let p = poly(
            "0.05 + 4969252.737722938*(t1 - 47.98) - 0.25*t2",
            &["t1", "t2"],
        );
        assert_eq!(interval_floor(&p, &b), q("-0.2"));
    }

    #[test]
    fn products_of_variables_take_every_corner() {
        let b = [(q("-1"), q("2")), (q("-3"), q("1"))];
        // t1 t2 over the box: corners -1*-3 = 3, -1*1 = -1, 2*-3 = -6, 2*1 = 2.
        assert_eq!(interval_floor(&poly("t1*t2", &["t1", "t2"]), &b), q("-6"));
        assert_eq!(interval_floor(&poly("-t1*t2", &["t1", "t2"]), &b), q("-3"));
    }

    /// Brute force over a grid never goes below the floor (a sound enclosure).
    #[test]
    fn floors_never_exceed_sampled_values() {
        let names = ["t1", "t2"];
        let b = [(q("-1.5"), q("0.5")), (q("0.25"), q("2"))];
        for text in [
            "1 + t1^2*t2 - 0.3*t2^3",
            "2 - t1*t2 + 0.1*t1^4",
            "(1 + t1)^3 - t2",
        ] {
            let p = poly(text, &names);
            let floor = down(&interval_floor(&p, &b));
            let f = p.map_coefficients(|c| num_traits::ToPrimitive::to_f64(c).unwrap());
            for i in 0..=40 {
                for j in 0..=40 {
                    let t = [-1.5 + 2.0 * i as f64 / 40.0, 0.25 + 1.75 * j as f64 / 40.0];
                    assert!(f.eval(&t) >= floor - 1e-12, "{text} at {t:?}: {floor}");
                }
            }
        }
    }
}
