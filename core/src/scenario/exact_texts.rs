//! The scenario's polynomials and bounds with exact rational coefficients, parsed again from
//! the texts as written ([`crate::exact`]), for the certifier's proofs.

use num_rational::BigRational;
use num_traits::Zero;

use super::types::Scenario;
use crate::exact::written;
use crate::poly::ExactPoly;

impl Scenario {
    /// The constraints s_i(theta) >= 0 with exact coefficients, parsed again from their
    /// texts; the error names the constraint.
    pub fn exact_constraints(&self) -> Result<Vec<ExactPoly>, String> {
        self.constraint_texts
            .iter()
            .enumerate()
            .map(|(k, text)| {
                ExactPoly::parse(text, &self.parameters)
                    .map_err(|e| format!("uncertainty.constraints[{k}] '{text}': {e}"))
            })
            .collect()
    }

    /// The edge weights with exact coefficients, in the order of `edges`.
    pub fn exact_weights(&self) -> Result<Vec<ExactPoly>, String> {
        self.edges
            .iter()
            .map(|e| {
                ExactPoly::parse(&e.weight_text, &self.parameters).map_err(|err| {
                    format!(
                        "the weight of {}-{} '{}': {err}",
                        e.i + 1,
                        e.j + 1,
                        e.weight_text
                    )
                })
            })
            .collect()
    }

    /// `uncertainty.bounds` as written, exactly (see [`written`]).
    pub fn exact_bounds(&self) -> Vec<(BigRational, BigRational)> {
        self.bounds
            .iter()
            .map(|&(lo, hi)| {
                // Validation keeps only finite bounds, so `written` always has a value.
                let w = |x: f64| written(x).unwrap_or_else(Zero::zero);
                (w(lo), w(hi))
            })
            .collect()
    }
}
