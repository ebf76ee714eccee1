//! Multivariate real polynomials in the uncertain parameter theta (eq. 3).
//!
//! Link weights G_ij(theta) and the constraints s_i(theta) >= 0 that define Omega are
//! polynomials written as text in scenario files (`"3 + 2*t1"`, `"1 - t1^2 - t2^2"`).
//! A [`Poly`] is a sparse map from exponent vectors (monomials) to coefficients over a
//! fixed number of variables; exact zeros are never stored.
//!
//! The coefficients are a [`Coefficient`] field: `f64` for computing ([`Poly`]), exact
//! rationals for proofs ([`ExactPoly`], module [`crate::exact`]): the same text parses into
//! either, so a claim checked on an `ExactPoly` is about the decimal numbers as written.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

/// Exponents of one monomial, one entry per variable: `[2, 0, 1]` is t0^2 * t2.
pub type Monomial = Vec<u32>;

/// The numbers a polynomial's coefficients are: a field with a parser for decimal texts.
pub trait Coefficient: Clone + PartialEq + fmt::Debug {
    fn zero() -> Self;
    fn one() -> Self;
    fn is_zero(&self) -> bool;
    fn plus(&self, other: &Self) -> Self;
    fn times(&self, other: &Self) -> Self;
    fn negated(&self) -> Self;
    /// `1 / self`; `None` for zero.
    fn recip(&self) -> Option<Self>;
    /// The value of a number text (`3`, `0.5`, `1e-3`); `None` when this field cannot hold it.
    fn from_decimal(text: &str) -> Option<Self>;
}

impl Coefficient for f64 {
    fn zero() -> Self {
        0.0
    }
    fn one() -> Self {
        1.0
    }
    fn is_zero(&self) -> bool {
        *self == 0.0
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
        (*self != 0.0).then(|| 1.0 / self)
    }
    fn from_decimal(text: &str) -> Option<Self> {
        text.parse::<f64>().ok().filter(|v| v.is_finite())
    }
}

/// A polynomial in `nvars` variables with coefficients in `C`.
#[derive(Clone, Debug, PartialEq)]
pub struct Polynomial<C> {
    nvars: usize,
    terms: BTreeMap<Monomial, C>,
}

/// A real polynomial in floating point: what every computation uses.
pub type Poly = Polynomial<f64>;

/// The same polynomial with exact rational coefficients (the decimal texts as written).
pub type ExactPoly = Polynomial<num_rational::BigRational>;

/// Deepest nesting of parentheses and signs the parser accepts: it recurses on them, and a
/// deeper text (10^5 parentheses) would overflow the stack.
pub const MAX_NESTING: usize = 200;

/// Largest degree of any polynomial the parser builds, checked before a product or power is
/// expanded (`((1 + t1)^64)^64` is refused, not computed).
pub const MAX_DEGREE: u32 = 64;

/// Most terms of any polynomial the parser builds, bounded before a product or power is
/// expanded (by the number of monomials of that degree, and by the product of the term counts).
pub const MAX_TERMS: usize = 10_000;

/// Above this degree [`Poly::eval`] tabulates the powers of theta once instead of calling
/// `powi` per factor (a degree-64 weight has 2145 terms); at or below it, as always.
const EVAL_TABLE_DEGREE: u32 = 8;

/// Most term multiplications (one per pair of terms multiplied) that expanding products and
/// powers may take, for one polynomial or all those of one scenario together (about 0.3 s;
/// `(1 + t1 + t2)^64` takes 1.4e5). Without it, a text of sums of products that cancel could
/// expand for minutes within the degree and term limits.
pub const MAX_EXPANSION: u64 = 4_000_000;

/// A polynomial text that does not parse: `position` is the 1-based character column.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("at column {position}: {message}")]
pub struct PolyParseError {
    pub position: usize,
    pub message: String,
}

impl<C: Coefficient> Polynomial<C> {
    /// The zero polynomial.
    pub fn zero(nvars: usize) -> Self {
        Polynomial {
            nvars,
            terms: BTreeMap::new(),
        }
    }

    /// The constant polynomial `c`.
    pub fn constant(nvars: usize, c: C) -> Self {
        let mut p = Polynomial::zero(nvars);
        p.add_term(vec![0; nvars], c);
        p
    }

    /// The polynomial `t_index`.
    ///
    /// # Panics
    /// If `index >= nvars` (a programming error, never user input).
    pub fn variable(nvars: usize, index: usize) -> Self {
        assert!(
            index < nvars,
            "variable index {index} out of range for {nvars} variables"
        );
        let mut exponents = vec![0; nvars];
        exponents[index] = 1;
        let mut p = Polynomial::zero(nvars);
        p.add_term(exponents, C::one());
        p
    }

    /// Number of variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }

    /// True when no term is stored.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// Total degree; 0 for constants and for the zero polynomial.
    pub fn degree(&self) -> u32 {
        self.terms.keys().map(|m| m.iter().sum()).max().unwrap_or(0)
    }

    /// The coefficient of a monomial (0 when absent).
    pub fn coeff(&self, monomial: &[u32]) -> C {
        self.terms.get(monomial).cloned().unwrap_or_else(C::zero)
    }

    /// The stored terms, in lexicographic order of the exponent vectors.
    pub fn terms(&self) -> impl Iterator<Item = (&Monomial, C)> {
        self.terms.iter().map(|(m, c)| (m, c.clone()))
    }

    /// `self * c`.
    pub fn scale(&self, c: C) -> Self {
        let mut p = Polynomial::zero(self.nvars);
        for (m, v) in &self.terms {
            p.add_term(m.clone(), v.times(&c));
        }
        p
    }

    /// The polynomial with these terms (equal monomials summed, zeros dropped).
    pub fn from_terms(nvars: usize, terms: impl IntoIterator<Item = (Monomial, C)>) -> Self {
        let mut p = Polynomial::zero(nvars);
        for (m, c) in terms {
            debug_assert_eq!(m.len(), nvars);
            p.add_term(m, c);
        }
        p
    }

    /// The same monomials with each coefficient mapped by `f` (zeros dropped).
    pub fn map_coefficients<D: Coefficient>(&self, f: impl Fn(&C) -> D) -> Polynomial<D> {
        Polynomial::from_terms(
            self.nvars,
            self.terms.iter().map(|(m, c)| (m.clone(), f(c))),
        )
    }

    /// `self^k`.
    pub fn pow(&self, k: u32) -> Self {
        let mut acc = Polynomial::constant(self.nvars, C::one());
        for _ in 0..k {
            acc = &acc * self;
        }
        acc
    }

    /// `self += k * other`, in place.
    fn add_scaled(&mut self, other: &Self, k: &C) {
        for (m, c) in &other.terms {
            self.add_term(m.clone(), k.times(c));
        }
    }

    fn add_term(&mut self, monomial: Monomial, c: C) {
        use std::collections::btree_map::Entry;
        if c.is_zero() {
            return;
        }
        match self.terms.entry(monomial) {
            Entry::Occupied(mut e) => {
                let sum = e.get().plus(&c);
                if sum.is_zero() {
                    e.remove();
                } else {
                    *e.get_mut() = sum;
                }
            }
            Entry::Vacant(e) => {
                e.insert(c);
            }
        }
    }

    /// Parses `text` with the variable names `names` (index = position in `names`).
    ///
    /// Grammar: sums and differences of products of powers; numbers like `3`, `0.5`,
    /// `1e-3`; `^` takes a non-negative integer exponent; `/` divides by a non-zero
    /// constant; parentheses group. Multiplication is explicit (`2*t1`, not `2t1`).
    pub fn parse(text: &str, names: &[String]) -> Result<Self, PolyParseError> {
        Self::parse_within(text, names, &mut MAX_EXPANSION.clone())
    }

    /// [`Polynomial::parse`] spending at most `*budget` term multiplications on products
    /// and powers, and taking what it spent off `*budget`: the polynomials of one scenario
    /// share one budget of [`MAX_EXPANSION`].
    pub fn parse_within(
        text: &str,
        names: &[String],
        budget: &mut u64,
    ) -> Result<Self, PolyParseError> {
        run_parser(text, names, None, budget)
    }

    /// The value of the polynomial `text` at `point` (one value per name), computed on the
    /// text itself without expanding it: each name stands for its value, so only constants
    /// are ever multiplied.
    pub fn value_of_text(text: &str, names: &[String], point: &[C]) -> Result<C, PolyParseError> {
        let zero = vec![0; names.len()];
        run_parser(text, names, Some(point), &mut MAX_EXPANSION.clone()).map(|p| p.coeff(&zero))
    }
}

impl Poly {
    /// Value at `theta` (length `nvars`).
    pub fn eval(&self, theta: &[f64]) -> f64 {
        debug_assert_eq!(theta.len(), self.nvars);
        let degree = self.degree();
        if degree > EVAL_TABLE_DEGREE {
            // One table of powers t_k^e, then a product of lookups per term.
            let row = degree as usize + 1;
            let mut powers = vec![1.0; theta.len() * row];
            for (k, &t) in theta.iter().enumerate() {
                for e in 1..row {
                    powers[k * row + e] = powers[k * row + e - 1] * t;
                }
            }
            return self
                .terms
                .iter()
                .map(|(m, c)| {
                    m.iter()
                        .enumerate()
                        .fold(*c, |acc, (k, &e)| acc * powers[k * row + e as usize])
                })
                .sum();
        }
        self.terms
            .iter()
            .map(|(m, c)| {
                m.iter()
                    .zip(theta)
                    .fold(*c, |acc, (&e, &t)| acc * t.powi(e as i32))
            })
            .sum()
    }
}

/// Runs the parser on `text`; with a `point`, each name stands for its value there.
fn run_parser<C: Coefficient>(
    text: &str,
    names: &[String],
    point: Option<&[C]>,
    budget: &mut u64,
) -> Result<Polynomial<C>, PolyParseError> {
    let mut parser = Parser {
        chars: text.chars().collect(),
        pos: 0,
        names,
        point,
        depth: 0,
        budget,
    };
    parser.skip_ws();
    if parser.peek().is_none() {
        return Err(parser.error("empty polynomial"));
    }
    let p = parser.expr()?;
    parser.skip_ws();
    match parser.peek() {
        None => Ok(p),
        Some(c) => Err(parser.error(format!("unexpected '{c}'"))),
    }
}

impl<C: Coefficient> Add for &Polynomial<C> {
    type Output = Polynomial<C>;
    fn add(self, rhs: &Polynomial<C>) -> Polynomial<C> {
        assert_eq!(
            self.nvars, rhs.nvars,
            "adding polynomials over different variables"
        );
        let mut p = self.clone();
        for (m, c) in &rhs.terms {
            p.add_term(m.clone(), c.clone());
        }
        p
    }
}

impl<C: Coefficient> Sub for &Polynomial<C> {
    type Output = Polynomial<C>;
    fn sub(self, rhs: &Polynomial<C>) -> Polynomial<C> {
        self + &(-rhs)
    }
}

impl<C: Coefficient> Neg for &Polynomial<C> {
    type Output = Polynomial<C>;
    fn neg(self) -> Polynomial<C> {
        self.scale(C::one().negated())
    }
}

impl<C: Coefficient> Mul for &Polynomial<C> {
    type Output = Polynomial<C>;
    fn mul(self, rhs: &Polynomial<C>) -> Polynomial<C> {
        assert_eq!(
            self.nvars, rhs.nvars,
            "multiplying polynomials over different variables"
        );
        let mut p = Polynomial::zero(self.nvars);
        for (ma, ca) in &self.terms {
            for (mb, cb) in &rhs.terms {
                let m: Monomial = ma.iter().zip(mb).map(|(a, b)| a + b).collect();
                p.add_term(m, ca.times(cb));
            }
        }
        p
    }
}

impl fmt::Display for Poly {
    /// Writes `2*t0^2 - t0*t1 + 0.5` with variables named `t0, t1, ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.terms.is_empty() {
            return write!(f, "0");
        }
        let mut terms: Vec<_> = self.terms.iter().collect();
        // Highest degree first reads naturally.
        terms.sort_by_key(|(m, _)| std::cmp::Reverse(m.iter().sum::<u32>()));
        for (k, (m, c)) in terms.into_iter().enumerate() {
            let sign = if *c < 0.0 { "-" } else { "+" };
            if k == 0 {
                if *c < 0.0 {
                    write!(f, "-")?;
                }
            } else {
                write!(f, " {sign} ")?;
            }
            let factors: Vec<String> = m
                .iter()
                .enumerate()
                .filter(|(_, e)| **e > 0)
                .map(|(i, e)| {
                    if *e == 1 {
                        format!("t{i}")
                    } else {
                        format!("t{i}^{e}")
                    }
                })
                .collect();
            let magnitude = c.abs();
            if factors.is_empty() {
                write!(f, "{magnitude}")?;
            } else if magnitude == 1.0 {
                write!(f, "{}", factors.join("*"))?;
            } else {
                write!(f, "{magnitude}*{}", factors.join("*"))?;
            }
        }
        Ok(())
    }
}

struct Parser<'a, C> {
    chars: Vec<char>,
    pos: usize,
    names: &'a [String],
    /// When set, each name stands for its value here (see [`Polynomial::value_of_text`]).
    point: Option<&'a [C]>,
    /// Current nesting of parentheses and unary signs (see [`MAX_NESTING`]).
    depth: usize,
    /// Term multiplications still allowed (see [`MAX_EXPANSION`]).
    budget: &'a mut u64,
}

/// The number of monomials of degree <= `degree` in `nvars` variables, C(degree + nvars,
/// nvars), saturating at `usize::MAX`.
fn monomials_up_to(degree: u32, nvars: usize) -> usize {
    let mut c: u128 = 1;
    for k in 1..=nvars as u128 {
        c = c * (degree as u128 + k) / k;
        if c > usize::MAX as u128 {
            return usize::MAX;
        }
    }
    c as usize
}

/// How many variables occur in any of `polys`.
fn used_vars<C>(polys: &[&Polynomial<C>]) -> usize {
    let nvars = polys.first().map_or(0, |p| p.nvars);
    (0..nvars)
        .filter(|&k| polys.iter().any(|p| p.terms.keys().any(|m| m[k] > 0)))
        .count()
}

impl<C: Coefficient> Parser<'_, C> {
    fn error(&self, message: impl Into<String>) -> PolyParseError {
        PolyParseError {
            position: self.pos + 1,
            message: message.into(),
        }
    }

    fn peek(&self) -> Option<char> {
        self.chars.get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        while self.peek().is_some_and(char::is_whitespace) {
            self.pos += 1;
        }
    }

    fn eat(&mut self, c: char) -> bool {
        self.skip_ws();
        if self.peek() == Some(c) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn nvars(&self) -> usize {
        self.names.len()
    }

    /// Refuses a polynomial of `degree` with at most `terms` terms above the limits, before
    /// it is built.
    /// `vars`: the operands' variables (those that occur), which bound the result's monomials.
    fn check_size(
        &self,
        at: usize,
        degree: u64,
        terms: usize,
        vars: usize,
    ) -> Result<(), PolyParseError> {
        let error = |message: String| PolyParseError {
            position: at + 1,
            message,
        };
        if degree > u64::from(MAX_DEGREE) {
            return Err(error(format!(
                "the expanded polynomial has degree {degree}, above the limit {MAX_DEGREE}"
            )));
        }
        let bound = terms.min(monomials_up_to(degree as u32, vars));
        if bound > MAX_TERMS {
            return Err(error(format!(
                "the expanded polynomial may have {bound} terms, above the limit {MAX_TERMS}"
            )));
        }
        Ok(())
    }

    /// Runs `f` one nesting level deeper, refusing texts nested beyond [`MAX_NESTING`].
    fn nested<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, PolyParseError>,
    ) -> Result<T, PolyParseError> {
        if self.depth >= MAX_NESTING {
            return Err(self.error(format!(
                "nested deeper than {MAX_NESTING} parentheses or signs"
            )));
        }
        self.depth += 1;
        let out = f(self);
        self.depth -= 1;
        out
    }

    /// expr := term (('+' | '-') term)*
    fn expr(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        let mut acc = self.term()?;
        loop {
            if self.eat('+') {
                let rhs = self.term()?;
                acc.add_scaled(&rhs, &C::one());
            } else if self.eat('-') {
                let rhs = self.term()?;
                acc.add_scaled(&rhs, &C::one().negated());
            } else {
                return Ok(acc);
            }
            if acc.terms.len() > MAX_TERMS {
                return Err(self.error(format!(
                    "the polynomial has more than {MAX_TERMS} terms (the limit) here"
                )));
            }
        }
    }

    /// Takes the `cost` of the product about to be expanded at `at` off the budget, or
    /// refuses it.
    fn spend(&mut self, at: usize, cost: u64) -> Result<(), PolyParseError> {
        if cost > *self.budget {
            return Err(PolyParseError {
                position: at + 1,
                message: format!(
                    "expanding this needs {cost} more term multiplications, beyond the \
                     {MAX_EXPANSION} that all the polynomials of a scenario may use together \
                     ({} left)",
                    self.budget
                ),
            });
        }
        *self.budget -= cost;
        Ok(())
    }

    /// term := unary (('*' | '/') unary)*
    fn term(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        let mut acc = self.unary()?;
        loop {
            if self.eat('*') {
                let at = self.pos - 1; // the '*'
                let rhs = self.unary()?;
                let degree = u64::from(acc.degree()) + u64::from(rhs.degree());
                let terms = acc.terms.len().saturating_mul(rhs.terms.len());
                self.check_size(at, degree, terms, used_vars(&[&acc, &rhs]))?;
                self.spend(at, (acc.terms.len() as u64) * (rhs.terms.len() as u64))?;
                acc = &acc * &rhs;
            } else if self.eat('/') {
                self.skip_ws();
                let at = self.pos;
                let divisor = self.unary()?;
                if divisor.degree() > 0 {
                    self.pos = at;
                    return Err(self.error("division is only by a constant"));
                }
                let Some(inverse) = divisor.coeff(&vec![0; self.nvars()]).recip() else {
                    self.pos = at;
                    return Err(self.error("division by zero"));
                };
                acc = acc.scale(inverse);
            } else {
                return Ok(acc);
            }
        }
    }

    /// unary := ('-' | '+') unary | power
    fn unary(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        if self.eat('-') {
            return Ok(-&self.nested(Self::unary)?);
        }
        if self.eat('+') {
            return self.nested(Self::unary);
        }
        self.power()
    }

    /// power := atom ('^' integer)?
    fn power(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        let base = self.atom()?;
        if !self.eat('^') {
            return Ok(base);
        }
        self.skip_ws();
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(self.error("expected a non-negative integer exponent after '^'"));
        }
        let digits: String = self.chars[start..self.pos].iter().collect();
        let k: u32 = digits.parse().map_err(|_| PolyParseError {
            position: start + 1,
            message: format!("exponent {digits} is too large"),
        })?;
        if k > 64 {
            return Err(PolyParseError {
                position: start + 1,
                message: format!("exponent {k} is larger than 64"),
            });
        }
        let degree = u64::from(base.degree()) * u64::from(k);
        let terms = base.terms.len().saturating_pow(k);
        self.check_size(start, degree, terms, used_vars(&[&base]))?;
        // base^k by k products, each charged before it is expanded.
        let mut acc = Polynomial::constant(base.nvars, C::one());
        for _ in 0..k {
            self.spend(start, (acc.terms.len() as u64) * (base.terms.len() as u64))?;
            acc = &acc * &base;
        }
        Ok(acc)
    }

    /// atom := number | name | '(' expr ')'
    fn atom(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        self.skip_ws();
        match self.peek() {
            None => Err(self.error("unexpected end of polynomial")),
            Some('(') => self.nested(|p| {
                p.pos += 1;
                let inner = p.expr()?;
                if !p.eat(')') {
                    return Err(p.error("expected ')'"));
                }
                Ok(inner)
            }),
            Some(c) if c.is_ascii_digit() || c == '.' => self.number(),
            Some(c) if c.is_alphabetic() || c == '_' => self.name(),
            Some(c) => Err(self.error(format!("unexpected '{c}'"))),
        }
    }

    fn number(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit() || c == '.') {
            self.pos += 1;
        }
        // An exponent part: 1e-3, 2E+5.
        if matches!(self.peek(), Some('e' | 'E')) {
            let save = self.pos;
            self.pos += 1;
            if matches!(self.peek(), Some('+' | '-')) {
                self.pos += 1;
            }
            if self.peek().is_some_and(|c| c.is_ascii_digit()) {
                while self.peek().is_some_and(|c| c.is_ascii_digit()) {
                    self.pos += 1;
                }
            } else {
                self.pos = save;
            }
        }
        let text: String = self.chars[start..self.pos].iter().collect();
        match C::from_decimal(&text) {
            Some(v) => Ok(Polynomial::constant(self.nvars(), v)),
            None => Err(PolyParseError {
                position: start + 1,
                message: format!("bad number '{text}'"),
            }),
        }
    }

    fn name(&mut self) -> Result<Polynomial<C>, PolyParseError> {
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_alphanumeric() || c == '_') {
            self.pos += 1;
        }
        let name: String = self.chars[start..self.pos].iter().collect();
        match self.names.iter().position(|n| *n == name) {
            Some(i) => Ok(match self.point {
                Some(point) => Polynomial::constant(self.nvars(), point[i].clone()),
                None => Polynomial::variable(self.nvars(), i),
            }),
            None => Err(PolyParseError {
                position: start + 1,
                message: format!(
                    "unknown parameter '{name}' (declared: {})",
                    if self.names.is_empty() {
                        "none".to_string()
                    } else {
                        self.names.join(", ")
                    }
                ),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Vec<String> {
        vec!["t1".into(), "t2".into()]
    }

    #[test]
    fn parses_and_evaluates_weights_of_example_2() {
        let p = Poly::parse("2*t1^2 - t1*t2 + 0.5", &names()).unwrap();
        assert_eq!(p.degree(), 2);
        assert_eq!(p.coeff(&[2, 0]), 2.0);
        assert_eq!(p.coeff(&[1, 1]), -1.0);
        assert_eq!(p.coeff(&[0, 0]), 0.5);
        assert_eq!(p.coeff(&[0, 2]), 0.0);
        assert!((p.eval(&[0.5, -2.0]) - (0.5 + 1.0 + 0.5)).abs() < 1e-15);
    }

    #[test]
    fn products_powers_and_parentheses_expand() {
        let p = Poly::parse("(1 + t1)^2 - 2*(t1 + t2)/4", &names()).unwrap();
        // 1 + 2 t1 + t1^2 - 0.5 t1 - 0.5 t2
        assert_eq!(p.coeff(&[0, 0]), 1.0);
        assert_eq!(p.coeff(&[1, 0]), 1.5);
        assert_eq!(p.coeff(&[2, 0]), 1.0);
        assert_eq!(p.coeff(&[0, 1]), -0.5);
    }

    #[test]
    fn cancelling_terms_leave_no_zero_entries() {
        let p = Poly::parse("t1 - t1 + 3", &names()).unwrap();
        assert_eq!(p.terms().count(), 1);
        assert_eq!(p.degree(), 0);
        let z = Poly::parse("t1*t2 - t2*t1", &names()).unwrap();
        assert!(z.is_zero());
    }

    #[test]
    fn arithmetic_matches_evaluation() {
        let a = Poly::parse("3 + 2*t1", &names()).unwrap();
        let b = Poly::parse("t2^2 - t1", &names()).unwrap();
        let theta = [0.3, -0.7];
        let (va, vb) = (a.eval(&theta), b.eval(&theta));
        assert!(((&a * &b).eval(&theta) - va * vb).abs() < 1e-14);
        assert!(((&a + &b).eval(&theta) - (va + vb)).abs() < 1e-14);
        assert!(((&a - &b).eval(&theta) - (va - vb)).abs() < 1e-14);
        assert_eq!((&a * &b).degree(), 3);
    }

    #[test]
    fn scientific_numbers_parse() {
        let p = Poly::parse("1e-3*t1 + 2.5E2", &names()).unwrap();
        assert_eq!(p.coeff(&[1, 0]), 1e-3);
        assert_eq!(p.coeff(&[0, 0]), 250.0);
    }

    #[test]
    fn display_round_trips_through_parse() {
        let p = Poly::parse("2*t1^2 - t1*t2 + 0.5 - t2", &names()).unwrap();
        let text = p.to_string();
        let renamed: Vec<String> = vec!["t0".into(), "t1".into()];
        assert_eq!(Poly::parse(&text, &renamed).unwrap(), p);
    }

    #[test]
    fn deep_nesting_is_refused_without_recursing_into_it() {
        let deep = format!("{}t1{}", "(".repeat(100_000), ")".repeat(100_000));
        let err = Poly::parse(&deep, &names()).unwrap_err();
        assert_eq!(err.position, MAX_NESTING + 1, "{err}");
        assert!(err.message.contains("nested deeper than 200"), "{err}");
        let signs = format!("{}t1", "- ".repeat(100_000));
        assert!(Poly::parse(&signs, &names())
            .unwrap_err()
            .message
            .contains("nested"));
        // Within the limit, as before.
        let ok = format!("{}t1{}", "(".repeat(150), ")".repeat(150));
        assert_eq!(
            Poly::parse(&ok, &names()).unwrap(),
            Poly::parse("t1", &names()).unwrap()
        );
    }

    #[test]
    fn products_and_powers_are_bounded_before_they_are_expanded() {
        // Degree 64 in two variables: 2145 terms, within the limits, as before.
        let p = Poly::parse("(1 + t1 + t2)^64", &names()).unwrap();
        assert_eq!(p.degree(), 64);
        assert_eq!(p.terms().count(), monomials_up_to(64, 2));
        // Degree 40 in 4 variables may have C(44, 4) = 135751 terms: refused.
        let four: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
        let err = Poly::parse("(1 + a + b + c + d)^40", &four).unwrap_err();
        assert!(err.message.contains("may have 135751 terms"), "{err}");
        assert_eq!(monomials_up_to(3, 0), 1);
        assert_eq!(monomials_up_to(u32::MAX, 40), usize::MAX);
        // Only the variables that occur count: declaring a third does not refuse it.
        let three: Vec<String> = ["t1", "t2", "t3"].map(String::from).to_vec();
        assert_eq!(
            Poly::parse("(1 + t1 + t2)^64", &three)
                .unwrap()
                .terms()
                .count(),
            2145
        );
    }

    /// Products that cancel keep every partial result within the degree and term limits,
    /// yet repeated they expanded for minutes; sums grew past the term limit unchecked.
    #[test]
    fn the_expansion_work_is_bounded_per_polynomial_and_per_scenario() {
        let product = "(1 + t1 + t2)^32*(1 + t1 + t2)^32";
        let cancelling = vec![format!("{product} - {product}"); 8].join(" + ");
        let err = Poly::parse(&cancelling, &names()).unwrap_err();
        assert!(err.message.contains("term multiplications"), "{err}");
        assert!(err.message.contains("4000000"), "{err}");
        // One budget shared by several parses: the second product no longer fits.
        let mut budget = 400_000;
        Poly::parse_within(product, &names(), &mut budget).unwrap();
        assert!(budget < 100_000, "{budget}");
        assert!(Poly::parse_within(product, &names(), &mut budget).is_err());
        let three: Vec<String> = ["t1", "t2", "t3"].map(String::from).to_vec();
        let sum = "(1+t1+t2)^64 + (1+t1+t3)^64 + (1+t2+t3)^64 + t1*t2*t3*(1+t1+t2)^61 + \
                   t1*t2*t3^2*(1+t1+t3)^60 + t1^2*t2*t3*(1+t2+t3)^60";
        let err = Poly::parse(sum, &three).unwrap_err();
        assert!(err.message.contains("more than 10000 terms"), "{err}");
    }

    #[test]
    fn high_degree_evaluation_by_a_table_of_powers_matches_powi() {
        let p = Poly::parse("(0.5 + t1 - 0.25*t2)^20", &names()).unwrap();
        for theta in [[0.3f64, -0.7], [1.0, 1.0], [-0.9, 0.2]] {
            let direct: f64 = p
                .terms()
                .map(|(m, c)| c * theta[0].powi(m[0] as i32) * theta[1].powi(m[1] as i32))
                .sum();
            assert!((p.eval(&theta) - direct).abs() <= 1e-12 * direct.abs().max(1.0));
        }
    }

    #[test]
    fn errors_name_the_column_and_the_reason() {
        let cases = [
            ("3 + 2*t3", 7, "unknown parameter 't3'"),
            ("3 + ", 5, "unexpected end"),
            ("2t1", 2, "unexpected 't'"),
            ("t1^x", 4, "non-negative integer exponent"),
            ("(t1 + 1", 8, "expected ')'"),
            ("t1 / t2", 6, "only by a constant"),
            ("t1 / 0", 6, "division by zero"),
            ("", 1, "empty"),
            ("3 # 4", 3, "unexpected '#'"),
            (
                "((1 + t1 + t2)^64)^64",
                20,
                "degree 4096, above the limit 64",
            ),
            (
                "(1 + t1)^40 * (1 + t2)^40",
                13,
                "degree 80, above the limit 64",
            ),
        ];
        for (text, column, fragment) in cases {
            let err = Poly::parse(text, &names()).unwrap_err();
            assert_eq!(err.position, column, "{text}: {err}");
            assert!(err.message.contains(fragment), "{text}: {err}");
        }
    }
}
