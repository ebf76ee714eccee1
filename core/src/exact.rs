//! Exact rational arithmetic on a scenario's numbers, for claims that must be proofs.
//!
//! A scenario's polynomials are decimal texts; their `f64` coefficients ([`crate::Poly`])
//! are roundings of them. Where a claim must hold for the numbers as written (a witness
//! theta lies in Omega, an interval or an ellipsoid contains Omega), the texts are parsed
//! again into [`ExactPoly`] (rational coefficients) or evaluated at a rational point with
//! [`Polynomial::value_of_text`], and an `f64` is read as the exact binary fraction it is
//! ([`rational`]). Results go back to `f64` rounded in the direction that keeps the claim
//! true ([`down`], [`up`]).

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};

use crate::poly::{Coefficient, ExactPoly, PolyParseError, Polynomial};

/// Longest number text (digits and exponent together) parsed exactly: `1e-99999999`
/// parses as 0.0 in `f64`, but 10^99999999 is not worth computing.
pub const MAX_EXACT_DIGITS: i64 = 4_000;

impl Coefficient for BigRational {
    fn zero() -> Self {
        Zero::zero()
    }
    fn one() -> Self {
        One::one()
    }
    fn is_zero(&self) -> bool {
        Zero::is_zero(self)
    }
    fn plus(&self, other: &Self) -> Self {
        self + other
    }
    fn times(&self, other: &Self) -> Self {
        self * other
    }
    fn negated(&self) -> Self {
        -self
    }
    fn recip(&self) -> Option<Self> {
        (!Zero::is_zero(self)).then(|| BigRational::recip(self))
    }
    fn from_decimal(text: &str) -> Option<Self> {
        decimal(text)
    }
}

/// The exact value of a decimal text `digits[.digits][(e|E)[+-]digits]`.
pub fn decimal(text: &str) -> Option<BigRational> {
    let (mantissa, exponent) = match text.find(['e', 'E']) {
        Some(at) => (&text[..at], text[at + 1..].parse::<i64>().ok()?),
        None => (text, 0),
    };
    let (whole, fraction) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let all_digits = |s: &str| s.chars().all(|c| c.is_ascii_digit());
    if whole.len() + fraction.len() == 0 || !all_digits(whole) || !all_digits(fraction) {
        return None;
    }
    let scale = exponent.checked_sub(fraction.len() as i64)?;
    if scale.abs() + (whole.len() + fraction.len()) as i64 > MAX_EXACT_DIGITS {
        return None;
    }
    let digits: BigInt = format!("{whole}{fraction}").parse().ok()?;
    let ten = BigInt::from(10u32).pow(scale.unsigned_abs() as u32);
    Some(if scale >= 0 {
        BigRational::from_integer(digits * ten)
    } else {
        BigRational::new(digits, ten)
    })
}

/// The exact value of a finite `f64`.
pub fn rational(x: f64) -> Option<BigRational> {
    BigRational::from_float(x)
}

/// The decimal an `f64` was most likely written as: its shortest round-trip text (`47.98`
/// for the double nearest 47.98, which is 47.979999999999996...). Scenario fields that TOML
/// reads as numbers (`uncertainty.bounds`) keep no other text.
pub fn written(x: f64) -> Option<BigRational> {
    if !x.is_finite() {
        return None;
    }
    let text = format!("{:e}", x.abs());
    let v = decimal(&text)?;
    Some(if x < 0.0 { -v } else { v })
}

/// The largest `f64` <= `q` (-inf when there is none).
pub fn down(q: &BigRational) -> f64 {
    let mut f = q.to_f64().unwrap_or(0.0);
    if f == f64::INFINITY {
        f = f64::MAX;
    }
    // `to_f64` is within a few units in the last place; step until the claim holds.
    while rational(f).is_some_and(|r| &r > q) {
        f = next_down(f);
    }
    f
}

/// The smallest `f64` >= `q` (+inf when there is none).
pub fn up(q: &BigRational) -> f64 {
    -down(&-q)
}

/// The next `f64` towards -inf (`f64::next_down`, newer than this crate's rust-version).
pub fn next_down(x: f64) -> f64 {
    if x.is_nan() || x == f64::NEG_INFINITY {
        return x;
    }
    if x == 0.0 {
        return -f64::from_bits(1);
    }
    let bits = x.to_bits();
    f64::from_bits(if x > 0.0 { bits - 1 } else { bits + 1 })
}

/// The next `f64` towards +inf.
pub fn next_up(x: f64) -> f64 {
    -next_down(-x)
}

/// The exact value of the polynomial `text` at the `f64` point `theta`.
pub fn value_at(text: &str, names: &[String], theta: &[f64]) -> Result<BigRational, String> {
    let point: Vec<BigRational> = theta
        .iter()
        .map(|&t| rational(t).ok_or_else(|| format!("theta {theta:?} is not finite")))
        .collect::<Result<_, _>>()?;
    Polynomial::value_of_text(text, names, &point).map_err(|e: PolyParseError| e.to_string())
}

/// `q` as a short decimal for messages (`-1.7e-13`).
pub fn show(q: &BigRational) -> String {
    format!("{:.3e}", q.to_f64().unwrap_or(f64::NAN))
}

/// Whether `q` < 0.
pub fn negative(q: &BigRational) -> bool {
    q.is_negative()
}

/// `p(centre + half * phi)`, coordinate by coordinate, exactly: the polynomial in phi whose
/// values on [-1, 1]^r are those of `p` on the box of that centre and half widths.
pub fn affine_substitution(
    p: &ExactPoly,
    centre: &[BigRational],
    half: &[BigRational],
) -> ExactPoly {
    let r = p.nvars();
    let maps: Vec<ExactPoly> = (0..r)
        .map(|k| {
            let c = Polynomial::constant(r, centre[k].clone());
            let h = Polynomial::variable(r, k).scale(half[k].clone());
            &c + &h
        })
        .collect();
    let mut out = Polynomial::zero(r);
    for (m, c) in p.terms() {
        let mut term = Polynomial::constant(r, c);
        for (k, &e) in m.iter().enumerate() {
            if e > 0 {
                term = &term * &maps[k].pow(e);
            }
        }
        out = &out + &term;
    }
    out
}

/// A text of `p` that parses back to exactly `p` ([`Polynomial::parse`] with `names`):
/// every coefficient an integer or `(numerator/denominator)`.
pub fn exact_text(p: &ExactPoly, names: &[String]) -> String {
    if p.is_zero() {
        return "0".to_string();
    }
    let mut text = String::new();
    for (k, (m, c)) in p.terms().enumerate() {
        let sign = if c.is_negative() { "-" } else { "+" };
        if k == 0 {
            if c.is_negative() {
                text.push('-');
            }
        } else {
            text.push_str(&format!(" {sign} "));
        }
        let a = c.abs();
        let mut factors = vec![if a.is_integer() {
            a.numer().to_string()
        } else {
            format!("({}/{})", a.numer(), a.denom())
        }];
        for (name, &e) in names.iter().zip(m) {
            match e {
                0 => {}
                1 => factors.push(name.clone()),
                _ => factors.push(format!("{name}^{e}")),
            }
        }
        text.push_str(&factors.join("*"));
    }
    text
}

/// `p` with each coefficient rounded to an `f64` (to the nearest, as `to_f64` does).
pub fn rounded(p: &ExactPoly) -> crate::Poly {
    p.map_coefficients(|c| c.to_f64().unwrap_or(0.0))
}

/// 2^e, exactly.
pub fn power_of_two(e: i64) -> BigRational {
    let p = BigRational::from_integer(BigInt::from(2u32).pow(e.unsigned_abs() as u32));
    if e >= 0 {
        p
    } else {
        p.recip()
    }
}

/// floor(log2 |q|) to within one (from the bit lengths; no overflow at any size); `None`
/// for 0.
pub fn log2_magnitude(q: &BigRational) -> Option<i64> {
    if Zero::is_zero(q) {
        return None;
    }
    Some(q.numer().bits() as i64 - q.denom().bits() as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(n: i64, d: i64) -> BigRational {
        BigRational::new(n.into(), d.into())
    }

    #[test]
    fn decimals_are_exact_and_bad_texts_are_refused() {
        assert_eq!(decimal("47.98"), Some(q(4798, 100)));
        assert_eq!(decimal("1e-3"), Some(q(1, 1000)));
        assert_eq!(decimal("2.5E2"), Some(q(250, 1)));
        assert_eq!(decimal(".5"), Some(q(1, 2)));
        assert_eq!(decimal("5."), Some(q(5, 1)));
        for bad in [".", "1.2.3", "e5", "1e", "1e999999999", "-1"] {
            assert_eq!(decimal(bad), None, "{bad}");
        }
        // 47.98 as a double is below 47.98; as written it is 47.98.
        assert!(rational(47.98).unwrap() < q(4798, 100));
        assert_eq!(written(47.98), Some(q(4798, 100)));
        assert_eq!(written(-0.25), Some(q(-1, 4)));
    }

    #[test]
    fn directed_rounding_brackets_the_value() {
        for v in [
            q(1, 3),
            q(-2, 3),
            q(4798, 100),
            q(1, 10_i64.pow(18)),
            q(0, 1),
        ] {
            let (lo, hi) = (down(&v), up(&v));
            assert!(
                rational(lo).unwrap() <= v && v <= rational(hi).unwrap(),
                "{v}"
            );
            assert!(hi == lo || next_up(lo) == hi, "{v}: {lo} {hi}");
        }
        assert_eq!(down(&q(1, 2)), 0.5);
        assert_eq!(next_down(0.0), -f64::from_bits(1));
        assert_eq!(next_up(1.0), 1.0 + f64::EPSILON);
    }

    /// A box's polynomial moved onto [-1, 1] and written as text parses back to itself,
    /// and its values at phi are those of the original at centre + half phi.
    #[test]
    fn affine_substitution_is_exact_and_its_text_parses_back() {
        let names = vec!["t1".to_string(), "t2".to_string()];
        let p = ExactPoly::parse(
            "(47.9800016099 - t1)*(t1 - 47.98) + 1e-300*t2^2 - 3",
            &names,
        )
        .unwrap();
        let centre = [decimal("47.98000080495").unwrap(), q(-1, 3)];
        let half = [decimal("0.00000080495").unwrap(), q(1, 7)];
        let moved = affine_substitution(&p, &centre, &half);
        let text = exact_text(&moved, &names);
        assert_eq!(ExactPoly::parse(&text, &names).unwrap(), moved, "{text}");
        for phi in [[q(-1, 1), q(1, 2)], [q(1, 3), q(-1, 1)], [q(0, 1), q(0, 1)]] {
            let theta: Vec<BigRational> = (0..2).map(|k| &centre[k] + &half[k] * &phi[k]).collect();
            let want = Polynomial::value_of_text(
                "(47.9800016099 - t1)*(t1 - 47.98) + 1e-300*t2^2 - 3",
                &names,
                &theta,
            )
            .unwrap();
            assert_eq!(
                Polynomial::value_of_text(&text, &names, &phi).unwrap(),
                want
            );
        }
        assert_eq!(log2_magnitude(&q(1, 1)), Some(0));
        assert!(
            log2_magnitude(&decimal("1e-300").unwrap()).is_some_and(|e| (-998..=-995).contains(&e))
        );
        assert_eq!(log2_magnitude(&q(0, 1)), None);
    }

    /// The constraint the box [47.98, 47.9800016099] becomes, at the double nearest its lower
    /// end: 0 or rounding noise in f64, negative exactly (the double is below 47.98).
    #[test]
    fn exact_values_of_texts_see_what_rounding_hides() {
        let names = vec!["t1".to_string()];
        let text = "(47.9800016099 - t1)*(t1 - (47.98))";
        let v = value_at(text, &names, &[47.98]).unwrap();
        assert!(negative(&v), "{v}");
        let inside = value_at(text, &names, &[47.980001]).unwrap();
        assert!(!negative(&inside));
        let p = ExactPoly::parse(text, &names).unwrap();
        assert_eq!(p.coeff(&[2]), q(-1, 1));
        assert_eq!(p.coeff(&[1]), decimal("95.9600016099").unwrap());
        assert!(value_at("t1/(1 - 1)", &names, &[1.0]).is_err());
    }
}
