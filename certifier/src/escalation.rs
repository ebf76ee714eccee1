//! The hierarchy tried before answering `inconclusive` (issue #13).
//!
//! Two restrictions of the margin program can lose a certificate that exists:
//! - **term sparsity** (structured default): a coefficient whose target vanishes gets no free
//!   Gram entries, which forbids the splits (delta, -delta) between the entries that produce
//!   it (`sos::gram_constraint`). A 16-cycle with node-1 weights 1 +- t1 loses 0.011 -> -0.94;
//! - **constant multipliers** (Theorem 1's examples, d_R = 0): with weights of degree >= 2 the
//!   Putinar certificate L - gamma I - sum R_i s_i = SOS often needs R_i of degree 2 (an odd
//!   degree, e.g. a cubic weight, can never be SOS with constant R_i and quadratic s_i).
//!
//! So when level 0 neither certifies nor is refuted, the margin program (eq. 12's Lemma 3
//! form with P = I/2, the same quantity as level 0's margin) is solved again on the rungs
//! of [`rungs`], cheapest first, until one certifies, a rung would exceed the time budget,
//! or the Gram basis gets too large. Every rung is a valid program, so its verified value is
//! a lower bound too; the best one is reported.

use std::time::Instant;

use formation_core::Poly;

use crate::basis::SymMatPoly;
use crate::lifted::{build_lifted_margin, lifted_dims, MeanLift};
use crate::memory;
use crate::monomials::{half_degree, power_vector_len};
use crate::options::MAX_BASIS_LEN;
use crate::problems::{build_margin, Sparsity};
use crate::report::CertifyError;
/// The report of a rung is the certificate report's (`hierarchy`).
pub use crate::report::RungReport;
use crate::rounding::DataRounding;
use crate::sdp::SolveSettings;
use crate::solve::{solve_built, Solved};
use crate::verify::verify_margin;

/// A margin program's restriction: multipliers R_i of degree 2 `half_r`, term sparsity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rung {
    pub half_r: u32,
    pub term_sparsity: bool,
    /// The structured program (term sparsity is one of its options; the dense margin
    /// program of the paper formulation has none).
    pub structured: bool,
    /// The layout of R_i and S (always dense in the paper formulation).
    pub layout: Sparsity,
}

impl Rung {
    pub fn describe(&self) -> String {
        let term = match (self.structured, self.term_sparsity) {
            (false, _) => "",
            (true, true) => ", term sparsity on",
            (true, false) => ", term sparsity off",
        };
        let layout = if self.structured && self.layout == Sparsity::Dense {
            ", dense R_i and S"
        } else {
            ""
        };
        format!("r_degree {}{term}{layout}", 2 * self.half_r)
    }
}

/// The rungs above `level0`: term sparsity off first (about 3x the cost on the ring), then,
/// when `dense_ok` (a small Gram matrix), dense R_i and S (restricting them to L_g's pattern
/// lost 3.6% on an 8-cycle grounded at node 5: 0.11077 against 0.11489), then multipliers
/// of degree 2 and 4 above level 0 on the least restricted layout.
pub fn rungs(level0: Rung, dense_ok: bool) -> Vec<Rung> {
    let mut exact = Rung {
        term_sparsity: false,
        ..level0
    };
    let mut out = Vec::new();
    if level0.term_sparsity {
        out.push(exact);
    }
    if level0.structured && level0.layout != Sparsity::Dense && dense_ok {
        exact.layout = Sparsity::Dense;
        out.push(exact);
    }
    for k in 1..=2 {
        out.push(Rung {
            half_r: level0.half_r + k,
            ..exact
        });
    }
    out
}

/// Everything needed to build the margin program at any rung.
pub struct MarginProgram<'a> {
    /// L_hat, or L itself with `tree` (the lifted lambda_2 program).
    pub lhat: &'a SymMatPoly,
    /// Its data's proven rounding (module `rounding`; None: nothing is certified).
    pub rounding: Option<&'a DataRounding>,
    pub tree: Option<&'a MeanLift>,
    pub constraints: &'a [Poly],
    pub bounds: &'a [(f64, f64)],
    pub solver: &'a SolveSettings,
    /// The certificate tolerance (an accepted point is not solved again, see `solve_built`).
    pub tol: f64,
    /// Largest Gram dimension allowed for a dense layout (the paper formulation's limit).
    pub max_dense_gram: usize,
}

impl MarginProgram<'_> {
    /// Monomials per Gram row at this rung: l(r, d_H), d_H = ceil(deg / 2).
    pub fn basis_len(&self, rung: &Rung) -> usize {
        let mut deg = self.lhat.degree();
        for s in self.constraints {
            deg = deg.max(2 * rung.half_r + s.degree());
        }
        power_vector_len(self.lhat.nvars, half_degree(deg))
    }

    /// Why this rung cannot be built (too large), if so.
    pub fn refusal(&self, rung: &Rung) -> Option<String> {
        let l = self.basis_len(rung);
        if l > MAX_BASIS_LEN {
            return Some(format!(
                "{l} monomials per Gram row (limit {MAX_BASIS_LEN})"
            ));
        }
        let dense = self.lhat.dim.saturating_mul(l);
        if rung.layout == Sparsity::Dense && dense > self.max_dense_gram {
            return Some(format!(
                "a dense {dense}-row Gram matrix (limit {})",
                self.max_dense_gram
            ));
        }
        // The blocks before building (module `memory`).
        let dims = match self.tree {
            Some(tree) => lifted_dims(self.lhat, tree, self.constraints, rung.half_r),
            None => memory::margin_dims(self.lhat, l, rung.layout),
        };
        memory::check(&dims, memory::available_bytes(), self.advice(rung)).err()
    }

    /// What a memory refusal suggests at this rung.
    fn advice(&self, rung: &Rung) -> memory::Advice {
        let d_r = rung.half_r;
        if rung.structured || self.tree.is_some() {
            memory::Advice::Structured { d_r }
        } else {
            memory::Advice::Paper { d_p: 0, d_r }
        }
    }

    pub(crate) fn solve(&self, rung: &Rung) -> Result<Solved, CertifyError> {
        let built = match self.tree {
            Some(tree) => build_lifted_margin(
                self.lhat,
                tree,
                self.constraints,
                rung.half_r,
                rung.term_sparsity,
            ),
            None => build_margin(
                self.lhat,
                self.constraints,
                rung.half_r,
                rung.layout,
                rung.term_sparsity,
            ),
        };
        let settings = (self.solver, self.advice(rung));
        solve_built(built, settings, self.tol, &|b, x| {
            verify_margin(b, x, self.constraints, self.bounds, self.rounding)
        })
    }
}

/// Predicted cost of `next` from the last solve: interior-point work grows like the cube of
/// the Gram block size, and dropping term sparsity cost about 3x on the ring family.
fn predicted_seconds(last: f64, last_len: usize, next_len: usize, drops_term: bool) -> f64 {
    let ratio = next_len as f64 / last_len.max(1) as f64;
    last * ratio.powi(3) * if drops_term { 3.0 } else { 1.0 }
}

/// Solves the rungs in order until `good` accepts one (called with its index), the
/// predicted cost would leave `started + budget_seconds`, or the rungs run out. `last`
/// is the level-0 solve (its seconds and rung) the predictions start from.
pub(crate) fn climb(
    program: &MarginProgram<'_>,
    rungs: &[Rung],
    last: (f64, Rung),
    started: Instant,
    budget_seconds: f64,
    good: impl Fn(usize, &Solved) -> bool,
) -> Result<(Vec<RungReport>, Vec<Solved>), CertifyError> {
    let (mut last_seconds, mut last_rung) = last;
    let mut reports = Vec::new();
    let mut solved = Vec::new();
    for (k, rung) in rungs.iter().enumerate() {
        let report = |outcome: String, verified, seconds| RungReport {
            r_degree: 2 * rung.half_r,
            term_sparsity: rung.term_sparsity,
            outcome,
            verified,
            seconds,
        };
        if let Some(why) = program.refusal(rung) {
            reports.push(report(format!("not run: {why}"), None, 0.0));
            break;
        }
        let predicted = predicted_seconds(
            last_seconds,
            program.basis_len(&last_rung),
            program.basis_len(rung),
            last_rung.term_sparsity && !rung.term_sparsity,
        );
        let left = budget_seconds - started.elapsed().as_secs_f64();
        if predicted > left {
            reports.push(report(
                format!(
                    "not run: predicted {predicted:.1} s, {:.1} s of the budget left",
                    left.max(0.0)
                ),
                None,
                0.0,
            ));
            break;
        }
        let t = Instant::now();
        let s = program.solve(rung)?;
        let seconds = t.elapsed().as_secs_f64();
        reports.push(report(
            s.sol.status_text(),
            s.ver.as_ref().map(|v| v.verified),
            seconds,
        ));
        let stop = good(k, &s);
        solved.push(s);
        (last_seconds, last_rung) = (seconds, *rung);
        if stop {
            break;
        }
    }
    Ok((reports, solved))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn term_sparsity_goes_first_then_degrees() {
        let level0 = |term_sparsity, structured, layout| Rung {
            half_r: 0,
            term_sparsity,
            structured,
            layout,
        };
        let r = rungs(level0(true, true, Sparsity::Cliques), false);
        assert_eq!(r.len(), 3);
        assert_eq!(r[0].describe(), "r_degree 0, term sparsity off");
        assert_eq!(r[2].describe(), "r_degree 4, term sparsity off");
        let r = rungs(level0(true, true, Sparsity::Cliques), true);
        assert_eq!(r.len(), 4);
        assert_eq!(
            r[1].describe(),
            "r_degree 0, term sparsity off, dense R_i and S"
        );
        assert_eq!(r[3].layout, Sparsity::Dense);
        let r = rungs(level0(false, false, Sparsity::Dense), true);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].describe(), "r_degree 2");
    }

    #[test]
    fn predicted_cost_grows_with_the_cube_of_the_basis() {
        assert_eq!(predicted_seconds(1.0, 3, 6, false), 8.0);
        assert_eq!(predicted_seconds(1.0, 3, 3, true), 3.0);
    }
}
