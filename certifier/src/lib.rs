//! Connectivity certifier for the initial uncertain graph G(t0, theta), theta in Omega
//! (Section III.A of Han & Panagou: Lemma 2, Lemma 3, Theorem 1, eq. 5-12), on Clarabel.
//!
//! [`certify`] answers three questions for a scenario:
//! 1. the paper's certificate (Theorem 1's c*, `Formulation::Paper`), or its structured,
//!    sparse equivalent (`Formulation::Structured`, grounded Laplacian);
//! 2. a certified lower bound on the robust connectivity margin;
//! 3. a sampled upper bound on that margin and, when the graph is not robustly connected, a
//!    witness theta in Omega with its eigenvalue.
//!
//! The verdict is `certified` only from a solved SDP whose a-posteriori verified objective
//! exceeds `certify_tol`; `refuted` only with a witness; `inconclusive` otherwise. Sampling
//! never certifies. See `certifier/README.md` for the decisions (choice of M, where c I
//! is subtracted, the structured form) and the meaning of every reported number.
//!
//! Before anything is built, [`normalise`] rewrites the data exactly (bounds onto [-1, 1]^r,
//! weights by a power of two) so that the absolute tolerances below meet every scenario at
//! the same scale; the report is mapped back to the scenario's units.
//!
//! The root only declares modules and re-exports: `certify` (the orchestration), `options`
//! (what a certificate is asked for), `report` (what it answers, and its errors) and `solve`
//! (the SDPs of level 0, the memory guard, the retries and the verification).
//!
//! Pipeline modules: [`basis`] (M and L_hat, eq. 5), [`monomials`] (phi(r, d), eq. 10),
//! [`sos`] (SMR / Gram assembly with D(delta), eq. 10-11), [`problems`] (eq. 12 and the
//! margin program), [`sdp`] (cone packing and the Clarabel call), [`verify`] (a-posteriori
//! Gram eigenvalues), [`sampling`] (upper bound and witness), [`ring`] (synthetic family).
//! The library has no ROS dependency.

use openblas_src as _;

pub mod basis;
pub mod bench;
pub mod cells;
pub mod escalation;
pub mod floors;
pub mod haar;
pub mod lifted;
pub mod margin;
pub mod memory;
pub mod monomials;
pub mod normalise;
pub mod omega;
pub mod problems;
pub mod proof;
pub mod ring;
pub mod rounding;
pub mod sampling;
pub mod sdp;
pub mod sos;
pub mod sparse_chol;
pub mod sparse_eig;
pub mod verify;
pub mod warm;

mod certify;
mod options;
mod report;
mod solve;

pub use certify::*;
pub use formation_core::Verdict;
pub use options::*;
pub use report::*;
