//! Square matrix representation (SMR) of matrix polynomials, eq. (10)-(11), and the Gram
//! constraint "a matrix polynomial is SOS" as an affine PSD block.
//!
//! A symmetric matrix polynomial F(theta) of size s is SOS iff F = Phi(S) :=
//! (phi(theta) (x) I_s)^T S (phi(theta) (x) I_s) with S >= 0 (eq. 11). We index the Gram
//! matrix node-major, row (a, i) = a * l + i for matrix row a and monomial phi_i, which is a
//! symmetric permutation of the paper's phi (x) I_s order (monomial-major) and changes nothing
//! but the sparsity pattern Clarabel sees.
//!
//! Coefficient matching: for every entry (a, b), a <= b, and monomial alpha,
//!   sum over Gram entries S[(a,i),(b,j)] with phi_i * phi_j = theta^alpha of m * S = F_ab[alpha]
//! (m = 2 for the two mirror entries of a diagonal block, else 1). Each of these equations
//! with k entries gets k - 1 free variables, the paper's delta, the parameterisation D(delta)
//! of the SMR null space (eq. 10-11: Example 1's C(delta) is the 2 delta / -delta split of
//! t^2 between (t, t) and (1, t^2)), chained so that no entry has more than two of them
//! ([`chained_split`]). S is then an
//! affine function of the decision variables, every identity F = Phi(S) holds exactly for any
//! value of them, and no equality rows are needed; the solver only sees S >= 0.
//!
//! Identically zero rows (a diagonal Gram entry that is alone in its coefficient equation
//! with a zero right-hand side must be 0, so its whole row is 0 in a PSD S) are removed,
//! repeatedly, before the block is built: they would otherwise make the SDP lack a strictly
//! feasible point (the cause of the NumericalError noted for dense formulations).
//!
//! A `pattern` restricts the off-diagonal blocks (a, b) of S to the listed pairs: other
//! blocks are structural zeros (a restriction, so still a valid certificate).

use std::collections::{BTreeMap, BTreeSet};

use formation_core::{Monomial, Poly};

use crate::basis::SymMatPoly;
use crate::monomials::mono_add;
use crate::sdp::{LinExpr, PsdBlock, SdpProblem};

/// A polynomial whose coefficients are affine in the decision variables.
pub type AffPoly = BTreeMap<Monomial, LinExpr>;

/// A symmetric matrix of [`AffPoly`]; upper triangle (a <= b).
#[derive(Clone, Debug, Default)]
pub struct AffMat {
    pub dim: usize,
    pub entries: BTreeMap<(usize, usize), AffPoly>,
}

fn add_to(p: &mut AffPoly, m: Monomial, e: &LinExpr, k: f64) {
    p.entry(m).or_default().add_scaled(e, k);
}

impl AffMat {
    pub fn new(dim: usize) -> Self {
        AffMat {
            dim,
            entries: BTreeMap::new(),
        }
    }
    fn get(&self, a: usize, b: usize) -> Option<&AffPoly> {
        self.entries.get(&(a.min(b), a.max(b)))
    }
    /// `self += k * data`.
    pub fn add_data(&mut self, data: &SymMatPoly, k: f64) {
        for (&key, p) in &data.entries {
            let slot = self.entries.entry(key).or_default();
            for (m, c) in p.terms() {
                add_to(slot, m.clone(), &LinExpr::constant(c), k);
            }
        }
    }
    /// `self += k * other * s(theta)` for a scalar polynomial s.
    pub fn add_times_poly(&mut self, other: &AffMat, s: &Poly, k: f64) {
        for (&key, p) in &other.entries {
            let slot = self.entries.entry(key).or_default();
            for (m1, e) in p {
                for (m2, c) in s.terms() {
                    add_to(slot, mono_add(m1, m2), e, k * c);
                }
            }
        }
    }
    /// `self += k * var * I` at monomial `m` (e.g. the constant term).
    pub fn add_identity_var(&mut self, var: usize, m: &Monomial, k: f64) {
        for a in 0..self.dim {
            let slot = self.entries.entry((a, a)).or_default();
            add_to(slot, m.clone(), &LinExpr::var(var, 1.0), k);
        }
    }
    pub fn normalize(&mut self) {
        for p in self.entries.values_mut() {
            for e in p.values_mut() {
                e.normalize();
            }
            p.retain(|_, e| !e.is_zero());
        }
        self.entries.retain(|_, p| !p.is_empty());
    }
}

/// P L_hat + L_hat^T P for symmetric P (affine) and symmetric data L_hat: the left side of
/// eq. (6) and the first part of H in eq. (9).
pub fn lyapunov_product(p: &AffMat, lhat: &SymMatPoly) -> AffMat {
    let n = p.dim;
    // Rows of L_hat as lists, for sparsity.
    let mut lrows: Vec<Vec<(usize, &Poly)>> = vec![Vec::new(); n];
    for (&(a, b), poly) in &lhat.entries {
        lrows[a].push((b, poly));
        if a != b {
            lrows[b].push((a, poly));
        }
    }
    let mut out = AffMat::new(n);
    for a in 0..n {
        for b in a..n {
            let slot = out.entries.entry((a, b)).or_default();
            // (P L)_ab = sum_c P_ac L_cb, and (P L)_ba = sum_c P_bc L_ca.
            for (x, y) in [(a, b), (b, a)] {
                for &(c, l) in &lrows[y] {
                    if let Some(pxc) = p.get(x, c) {
                        for (m1, e) in pxc {
                            for (m2, coef) in l.terms() {
                                add_to(slot, mono_add(m1, m2), e, coef);
                            }
                        }
                    }
                }
            }
        }
    }
    out.normalize();
    out
}

/// The upper-triangle entries of an s x s matrix Gram block with l monomials per node, as
/// (a, i, b, j, multiplicity): node pair a <= b (off-diagonal pairs only inside `pattern`),
/// monomials i, j (j >= i on the diagonal), and how often the entry appears in Phi(X) (2 for
/// an off-diagonal entry of a diagonal node block, whose mirror is not listed).
fn gram_entries(
    s: usize,
    l: usize,
    pattern: Option<&BTreeSet<(usize, usize)>>,
) -> impl Iterator<Item = (usize, usize, usize, usize, f64)> + '_ {
    (0..s)
        .flat_map(move |a| (a..s).map(move |b| (a, b)))
        .filter(move |&(a, b)| a == b || pattern.is_none_or(|p| p.contains(&(a, b))))
        .flat_map(move |(a, b)| {
            (0..l).flat_map(move |i| {
                let j0 = if a == b { i } else { 0 };
                (j0..l).map(move |j| (a, i, b, j, if a == b && i != j { 2.0 } else { 1.0 }))
            })
        })
}

/// A Gram-matrix decision variable X >= 0 with basis `monos` for an s x s matrix polynomial:
/// adds one variable per upper entry in the pattern, the PSD block, and returns Phi(X)
/// (eq. 11) and the block's index in `problem.blocks`.
pub fn gram_variable(
    problem: &mut SdpProblem,
    name: &str,
    s: usize,
    monos: &[Monomial],
    pattern: Option<&BTreeSet<(usize, usize)>>,
) -> (AffMat, usize) {
    let l = monos.len();
    let mut block = PsdBlock::new(name, s * l);
    let mut poly = AffMat::new(s);
    for (a, i, b, j, mult) in gram_entries(s, l, pattern) {
        let v = problem.new_var(format!("{name}[{a},{i};{b},{j}]"));
        block
            .entries
            .insert((a * l + i, b * l + j), LinExpr::var(v, 1.0));
        let slot = poly.entries.entry((a, b)).or_default();
        add_to(
            slot,
            mono_add(&monos[i], &monos[j]),
            &LinExpr::var(v, 1.0),
            mult,
        );
    }
    problem.blocks.push(block);
    (poly, problem.blocks.len() - 1)
}

/// What [`gram_constraint`] built.
#[derive(Clone, Debug, Default)]
pub struct GramInfo {
    /// Indices of the PSD blocks in `problem.blocks` (one, or one per clique).
    pub blocks: Vec<usize>,
    /// Gram dimension s * l before and after removing identically zero rows.
    pub full_dim: usize,
    pub dim: usize,
    pub removed_rows: usize,
    /// Number of free SMR parameters delta.
    pub deltas: usize,
    /// Coefficient equations that no Gram entry can absorb (added as equality rows).
    pub unmatched: usize,
    /// Dimensions of the clique blocks (empty without a decomposition).
    pub clique_dims: Vec<usize>,
    /// The Gram rows (of the full s * l numbering) each block of `blocks` holds, in the
    /// block's order.
    pub block_rows: Vec<Vec<usize>>,
}

/// How the Gram matrix is laid out.
#[derive(Clone, Debug, Default)]
pub enum GramLayout<'a> {
    /// One dense block.
    #[default]
    Dense,
    /// One block; off-diagonal node pairs outside `pattern` are structural zeros (Clarabel's
    /// chordal decomposition sees them).
    Sparse(&'a BTreeSet<(usize, usize)>),
    /// S = sum over the cliques of a chordal extension (minimum degree, computed here) of the
    /// Gram rows' own sparsity graph of E_C^T X_C E_C with X_C >= 0 (Agler's theorem; fill
    /// entries of S stay 0 through free splits across cliques).
    Chordal(&'a BTreeSet<(usize, usize)>),
    /// S = sum over cliques C of E_C^T X_C E_C with X_C >= 0 (Agler's theorem; exact for a
    /// chordal pattern). `pattern` must be chordal with maximal cliques `cliques` (node sets).
    Cliques {
        pattern: &'a BTreeSet<(usize, usize)>,
        cliques: &'a [Vec<usize>],
    },
}

/// Adds "target(theta) = Phi(S) with S - identity_var * I >= 0" (or S >= 0 without
/// `identity_var`), S parameterised as in the module docs.
///
/// `identity_var` is the Gram-space c of Theorem 1 (eq. 12): c I_{(N-1) l} subtracted from
/// the Gram matrix, which in polynomial space is c * phi^T phi * I = c (1 + |theta|^2 + ...) I.
/// It needs a single block (Dense or Sparse layout).
///
/// The steps: group the Gram entries by the coefficient equation of eq. (11) they enter,
/// remove the identically zero rows, drop the vanishing equations (term sparsity), lay out
/// the PSD block(s), keep a chordal extension's fill at 0, solve every equation by a chained
/// split of its right-hand side (the deltas of D(delta)), then send the blocks.
pub fn gram_constraint(
    problem: &mut SdpProblem,
    name: &str,
    target: &AffMat,
    monos: &[Monomial],
    layout: GramLayout<'_>,
    identity_var: Option<usize>,
    term_sparse: bool,
) -> GramInfo {
    assert!(
        identity_var.is_none()
            || !matches!(layout, GramLayout::Cliques { .. } | GramLayout::Chordal(_)),
        "Gram-space identity needs a single block"
    );
    let (l, full_dim) = (monos.len(), target.dim * monos.len());
    let mut groups = coefficient_groups(target.dim, monos, layout_pattern(&layout));
    // Identically zero rows (only when nothing is subtracted from the diagonal).
    let removed = match identity_var {
        None => identically_zero_rows(&groups, target),
        Some(_) => BTreeSet::new(),
    };
    if term_sparse {
        drop_vanishing_coefficients(&mut groups, target);
    }
    let (row_sets, fill) = container_rows(&layout, &groups, &removed, full_dim, l);
    let mut containers = Containers::new(name, &layout, &row_sets, full_dim);
    containers.keep_fill_at_zero(problem, name, &fill);
    let mut info = GramInfo {
        blocks: Vec::new(),
        full_dim,
        dim: full_dim - removed.len(),
        removed_rows: removed.len(),
        deltas: 0,
        unmatched: 0,
        clique_dims: Vec::new(),
        block_rows: row_sets,
    };
    let equations = (&groups, &removed);
    match_coefficients(problem, name, target, equations, &mut containers, &mut info);
    require_unproducible_to_vanish(problem, target, &groups, &mut info);
    push_blocks(problem, containers.blocks, identity_var, &mut info);
    info
}

/// A coefficient equation of eq. (11): entry (a, b), a <= b, of the target at monomial alpha.
type CoefficientKey = (usize, usize, Monomial);

/// The coefficient equations and the Gram entries each one sums.
type Equations = BTreeMap<CoefficientKey, Vec<GramEntry>>;

/// The off-diagonal node pairs a layout allows (None: all of them).
fn layout_pattern<'a>(layout: &GramLayout<'a>) -> Option<&'a BTreeSet<(usize, usize)>> {
    match layout {
        GramLayout::Dense => None,
        GramLayout::Sparse(p) | GramLayout::Chordal(p) => Some(*p),
        GramLayout::Cliques { pattern, .. } => Some(*pattern),
    }
}

/// The index layout: every Gram entry S[(a, i), (b, j)] that `pattern` allows, at row
/// (a, i) -> a l + i (node-major, module docs), grouped by the equation phi_i phi_j =
/// theta^alpha of entry (a, b) it enters (eq. 11), with its multiplicity.
fn coefficient_groups(
    s: usize,
    monos: &[Monomial],
    pattern: Option<&BTreeSet<(usize, usize)>>,
) -> Equations {
    let l = monos.len();
    let mut groups = Equations::new();
    for (a, i, b, j, mult) in gram_entries(s, l, pattern) {
        groups
            .entry((a, b, mono_add(&monos[i], &monos[j])))
            .or_default()
            .push(((a * l + i, b * l + j), mult));
    }
    groups
}

/// An equation's right-hand side: the target's coefficient, normalised (0 when absent).
fn coefficient_rhs(target: &AffMat, key: &CoefficientKey) -> LinExpr {
    let mut e = target
        .entries
        .get(&(key.0, key.1))
        .and_then(|p| p.get(&key.2))
        .cloned()
        .unwrap_or_else(LinExpr::zero);
    e.normalize();
    e
}

/// The identically zero rows (module docs): a diagonal entry alone in its equation with a
/// zero right-hand side is 0 in every feasible S, and so is its row (S >= 0); each removal
/// can leave another entry alone, hence the repetition.
fn identically_zero_rows(groups: &Equations, target: &AffMat) -> BTreeSet<usize> {
    let mut removed: BTreeSet<usize> = BTreeSet::new();
    loop {
        let mut changed = false;
        for (key, entries) in groups {
            if key.0 != key.1 {
                continue;
            }
            let live: Vec<_> = entries
                .iter()
                .filter(|((r, c), _)| !removed.contains(r) && !removed.contains(c))
                .collect();
            if live.len() == 1 {
                let ((r, c), _) = live[0];
                if r == c && coefficient_rhs(target, key).is_zero() {
                    removed.insert(*r);
                    changed = true;
                }
            }
        }
        if !changed {
            return removed;
        }
    }
}

/// Term sparsity: a coefficient that must vanish gets no free Gram entries (all of its
/// entries are 0). A restriction, so the certificate stays valid; it removes the
/// cross-monomial blocks (theta_k, theta_l) between nodes, so that S splits into much
/// smaller cliques.
fn drop_vanishing_coefficients(groups: &mut Equations, target: &AffMat) {
    groups.retain(|key, _| !coefficient_rhs(target, key).is_zero());
}

/// The Gram block(s): the rows of S each PSD block holds, and the fill pairs of a chordal
/// extension, which stay 0 in S (Agler's theorem). One block of the live rows (Dense and
/// Sparse layouts); the node cliques' blocks split by the entries they use
/// ([`split_clique_blocks`]); or the cliques of a chordal extension of the Gram rows' graph.
fn container_rows(
    layout: &GramLayout<'_>,
    groups: &Equations,
    removed: &BTreeSet<usize>,
    full_dim: usize,
    l: usize,
) -> (Vec<Vec<usize>>, Vec<(usize, usize)>) {
    match layout {
        GramLayout::Cliques { cliques, .. } => {
            let node_rows: Vec<Vec<usize>> = cliques
                .iter()
                .map(|c| {
                    let mut rows: Vec<usize> = c
                        .iter()
                        .flat_map(|&a| (0..l).map(move |i| a * l + i))
                        .collect();
                    rows.retain(|r| !removed.contains(r));
                    rows.sort_unstable();
                    rows
                })
                .collect();
            split_clique_blocks(&node_rows, &live_entries(groups, removed))
        }
        GramLayout::Chordal(_) => {
            let edges = live_entries(groups, removed);
            let (ext, cliques) = chordal_extension(full_dim, &edges);
            let fill = ext.difference(&edges).copied().collect();
            let rows = cliques
                .into_iter()
                .map(|mut c| {
                    c.retain(|r| !removed.contains(r));
                    c
                })
                .filter(|c| !c.is_empty())
                .collect();
            (rows, fill)
        }
        _ => {
            let rows = (0..full_dim).filter(|r| !removed.contains(r)).collect();
            (vec![rows], Vec::new())
        }
    }
}

/// The PSD blocks being filled, and where each Gram row sits in them.
struct Containers {
    blocks: Vec<PsdBlock>,
    /// `local[k][r]`: Gram row r's index in block k (`usize::MAX` where it is not held).
    local: Vec<Vec<usize>>,
    /// `holders[r]`: the blocks holding Gram row r.
    holders: Vec<Vec<usize>>,
}

impl Containers {
    /// Empty blocks with the rows `row_sets` (named `name`, or `name.C<k>` when several).
    fn new(name: &str, layout: &GramLayout<'_>, row_sets: &[Vec<usize>], full_dim: usize) -> Self {
        let mut out = Containers {
            blocks: Vec::new(),
            local: Vec::new(),
            holders: vec![Vec::new(); full_dim],
        };
        for (k, rows) in row_sets.iter().enumerate() {
            let mut idx = vec![usize::MAX; full_dim];
            for (next, &r) in rows.iter().enumerate() {
                out.holders[r].push(k);
                idx[r] = next;
            }
            let block_name = if row_sets.len() == 1 {
                name.to_string()
            } else {
                format!("{name}.C{k}")
            };
            let mut block = PsdBlock::new(block_name, rows.len());
            block.presplit = matches!(layout, GramLayout::Cliques { .. });
            out.blocks.push(block);
            out.local.push(idx);
        }
        out
    }

    /// Gram entry (r, c) in every block holding both rows: (block, (local row, local col)),
    /// upper triangle.
    fn places(&self, r: usize, c: usize) -> impl Iterator<Item = (usize, (usize, usize))> + '_ {
        self.holders[r]
            .iter()
            .copied()
            .filter(move |k| r == c || self.holders[c].contains(k))
            .map(move |k| {
                let (lr, lc) = (self.local[k][r], self.local[k][c]);
                (k, (lr.min(lc), lr.max(lc)))
            })
    }

    /// Agler: a fill entry of a chordal extension is 0 in S, split freely across the blocks
    /// that hold it.
    fn keep_fill_at_zero(&mut self, problem: &mut SdpProblem, name: &str, fill: &[(usize, usize)]) {
        for &(r, c) in fill {
            let places: Vec<_> = self.places(r, c).collect();
            if places.len() > 1 {
                let ones = vec![1.0; places.len()];
                let label = format!("{name}.fill[{r},{c}]");
                let parts = chained_split(problem, &label, &LinExpr::zero(), &ones);
                for (&(k, at), e) in places.iter().zip(parts) {
                    self.blocks[k].entries.insert(at, e);
                }
            }
        }
    }
}

/// The coefficient-matching equalities (eq. 11), solved by construction: the entries of
/// each equation in the live rows of the blocks become a chained split of its right-hand
/// side ([`chained_split`]: k entries, k - 1 deltas of D(delta)); an equation with no such
/// entry and a non-zero right-hand side is an equality row.
fn match_coefficients(
    problem: &mut SdpProblem,
    name: &str,
    target: &AffMat,
    (groups, removed): (&Equations, &BTreeSet<usize>),
    containers: &mut Containers,
    info: &mut GramInfo,
) {
    for (key, entries) in groups {
        let rhs = coefficient_rhs(target, key);
        // Expand to container entries: (container, local row, local col, multiplicity).
        let live: Vec<(usize, usize, usize, f64)> = entries
            .iter()
            .filter(|((r, c), _)| !removed.contains(r) && !removed.contains(c))
            .flat_map(|&((r, c), m)| {
                containers
                    .places(r, c)
                    .map(move |(k, (lr, lc))| (k, lr, lc, m))
            })
            .collect();
        if live.is_empty() {
            if !rhs.is_zero() {
                problem.equalities.push(rhs);
                info.unmatched += 1;
            }
            continue;
        }
        let (k0, r0, c0, _) = live[0];
        let mults: Vec<f64> = live.iter().map(|t| t.3).collect();
        let label = format!("{name}.delta[{k0}:{r0},{c0}]");
        info.deltas += live.len() - 1;
        for (&(k, r, c, _), e) in live
            .iter()
            .zip(chained_split(problem, &label, &rhs, &mults))
        {
            if !e.is_zero() {
                containers.blocks[k].entries.insert((r, c), e);
            }
        }
    }
}

/// Target coefficients that no Gram entry can produce (no equation in `groups`) must
/// vanish: an equality row each, unless identically 0.
fn require_unproducible_to_vanish(
    problem: &mut SdpProblem,
    target: &AffMat,
    groups: &Equations,
    info: &mut GramInfo,
) {
    for (&(a, b), p) in &target.entries {
        for (m, e) in p {
            if !groups.contains_key(&(a, b, m.clone())) {
                let mut e = e.clone();
                e.normalize();
                if !e.is_zero() {
                    problem.equalities.push(e);
                    info.unmatched += 1;
                }
            }
        }
    }
}

/// Sends the blocks to `problem`: the Gram-space c of eq. (12) subtracted from every
/// diagonal, entries normalised and exact zeros dropped; a decomposition's block sizes go
/// into `clique_dims`.
fn push_blocks(
    problem: &mut SdpProblem,
    blocks: Vec<PsdBlock>,
    identity_var: Option<usize>,
    info: &mut GramInfo,
) {
    let decomposed = blocks.len() > 1;
    for mut block in blocks {
        if let Some(c) = identity_var {
            for k in 0..block.dim {
                block.entries.entry((k, k)).or_default().add_var(c, -1.0);
            }
        }
        for e in block.entries.values_mut() {
            e.normalize();
        }
        block.entries.retain(|_, e| !e.is_zero());
        if decomposed {
            info.clique_dims.push(block.dim);
        }
        problem.blocks.push(block);
        info.blocks.push(problem.blocks.len() - 1);
    }
}

/// The entries e_0 .. e_(k-1) of one equation sum_i m_i e_i = rhs (a coefficient equation
/// of eq. 11 over the blocks that hold its Gram entries, or a fill entry's 0 split across
/// cliques) as affine functions of k - 1 new free variables, the deltas of D(delta), in a
/// chain: e_0 = (rhs - d_1) / m_0, e_i = (d_i - d_(i+1)) / m_i, e_(k-1) = d_(k-1) / m_(k-1).
/// Any solution of the equation is reached (the same null space as "e_0 = rhs - the sum of
/// the others", in another basis), and every e_i has at most two deltas: an equation shared
/// by thousands of clique blocks (the ring's hub node, in every clique) then puts no dense
/// row into Clarabel's KKT system, whose AMD ordering took 19% of the ring's N = 1,000 solve.
fn chained_split(
    problem: &mut SdpProblem,
    name: &str,
    rhs: &LinExpr,
    mults: &[f64],
) -> Vec<LinExpr> {
    let k = mults.len();
    let d: Vec<usize> = (1..k)
        .map(|i| problem.new_var(format!("{name}[{i}]")))
        .collect();
    (0..k)
        .map(|i| {
            let mut e = if i == 0 {
                rhs.clone()
            } else {
                LinExpr::var(d[i - 1], 1.0)
            };
            if i + 1 < k {
                e.add_var(d[i], -1.0);
            }
            e.scaled(1.0 / mults[i])
        })
        .collect()
}

/// A Gram entry of a coefficient equation: ((row, col) of S, multiplicity).
type GramEntry = ((usize, usize), f64);

/// The off-diagonal Gram entries (r, c), r < c, that some coefficient equation of `groups`
/// uses (the others are 0: term sparsity, or outside the pattern).
fn live_entries<K>(
    groups: &BTreeMap<K, Vec<GramEntry>>,
    removed: &BTreeSet<usize>,
) -> BTreeSet<(usize, usize)> {
    groups
        .values()
        .flatten()
        .map(|&(rc, _)| rc)
        .filter(|&(r, c)| r != c && !removed.contains(&r) && !removed.contains(&c))
        .map(|(r, c)| (r.min(c), r.max(c)))
        .collect()
}

/// Splits each node clique's Gram block (its sorted rows in `node_rows`) by the entries it
/// really uses (`live`): the maximal cliques of a chordal extension of that pattern inside
/// the block (Agler's theorem again, so exact), and the extension's fill pairs, which
/// [`gram_constraint`] keeps at 0 in S. With term sparsity the ring's 16-row blocks have no
/// (theta_k, theta_l) entries and no (1, theta_k) entries on fill pairs of L_g's extension:
/// Clarabel's own decomposition of them, which costs O(cones x variables) to set up (10.7 s
/// of a 22 s solve at N = 1,000), is then not needed ([`PsdBlock::presplit`]).
fn split_clique_blocks(
    node_rows: &[Vec<usize>],
    live: &BTreeSet<(usize, usize)>,
) -> (Vec<Vec<usize>>, Vec<(usize, usize)>) {
    let mut sets: BTreeSet<Vec<usize>> = BTreeSet::new();
    let mut fill: BTreeSet<(usize, usize)> = BTreeSet::new();
    for rows in node_rows {
        let local: BTreeSet<(usize, usize)> = (0..rows.len())
            .flat_map(|x| (x + 1..rows.len()).map(move |y| (x, y)))
            .filter(|&(x, y)| live.contains(&(rows[x], rows[y])))
            .collect();
        let (ext, cliques) = chordal_extension(rows.len(), &local);
        fill.extend(ext.difference(&local).map(|&(x, y)| (rows[x], rows[y])));
        sets.extend(
            cliques
                .into_iter()
                .map(|c| c.into_iter().map(|x| rows[x]).collect::<Vec<_>>()),
        );
    }
    (sets.into_iter().collect(), fill.into_iter().collect())
}

/// A chordal extension of the graph on `n` nodes with off-diagonal `pattern` (pairs a < b),
/// by greedy minimum-degree elimination (ties: lowest index), and its maximal cliques.
/// Returns (extended pattern, cliques).
///
/// On the grounded ring this is a fan: cliques of 4 nodes that all hold the last node (the
/// wrap-around edge). A Cuthill-McKee elimination order avoids the hub but gives larger
/// cliques and was slower (ring N = 1,000: 94 s of CPU against 11 s); what the hub did cost,
/// dense delta rows, [`chained_split`] removes.
pub fn chordal_extension(
    n: usize,
    pattern: &BTreeSet<(usize, usize)>,
) -> (BTreeSet<(usize, usize)>, Vec<Vec<usize>>) {
    let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    for &(a, b) in pattern {
        adj[a].insert(b);
        adj[b].insert(a);
    }
    let mut extended = pattern.clone();
    let mut eliminated = vec![false; n];
    let mut candidates: Vec<Vec<usize>> = Vec::new();
    for _ in 0..n {
        let v = (0..n)
            .filter(|&v| !eliminated[v])
            .min_by_key(|&v| (adj[v].len(), v))
            .expect("a node is left");
        let nb: Vec<usize> = adj[v].iter().copied().collect();
        for (x, &a) in nb.iter().enumerate() {
            for &b in &nb[x + 1..] {
                if adj[a].insert(b) {
                    adj[b].insert(a);
                    extended.insert((a.min(b), a.max(b)));
                }
            }
        }
        for &a in &nb {
            adj[a].remove(&v);
        }
        let mut clique = nb;
        clique.push(v);
        clique.sort_unstable();
        candidates.push(clique);
        eliminated[v] = true;
        adj[v].clear();
    }
    // Keep the maximal ones.
    let mut cliques: Vec<Vec<usize>> = Vec::new();
    candidates.sort_by_key(|c| std::cmp::Reverse(c.len()));
    for c in candidates {
        let contained = cliques
            .iter()
            .any(|big| c.iter().all(|x| big.binary_search(x).is_ok()));
        if !contained {
            cliques.push(c);
        }
    }
    cliques.sort();
    (extended, cliques)
}

/// Phi(S) for a numeric Gram matrix S in node-major order (tests and verification).
pub fn phi_of(
    smat: &nalgebra::DMatrix<f64>,
    s: usize,
    monos: &[Monomial],
    theta: &[f64],
) -> nalgebra::DMatrix<f64> {
    let l = monos.len();
    let phi: Vec<f64> = monos
        .iter()
        .map(|m| {
            m.iter()
                .zip(theta)
                .map(|(&e, &t)| t.powi(e as i32))
                .product()
        })
        .collect();
    let mut out = nalgebra::DMatrix::zeros(s, s);
    for a in 0..s {
        for b in 0..s {
            let mut v = 0.0;
            for i in 0..l {
                for j in 0..l {
                    v += phi[i] * smat[(a * l + i, b * l + j)] * phi[j];
                }
            }
            out[(a, b)] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monomials::power_vector;
    use crate::sdp::SolveSettings;

    #[test]
    fn a_chained_split_solves_its_equation_with_two_deltas_per_entry() {
        let mut problem = SdpProblem::default();
        let g = problem.new_var("gamma");
        let mut rhs = LinExpr::constant(0.7);
        rhs.add_var(g, -1.0);
        let mults = [1.0, 2.0, 2.0, 1.0, 2.0];
        let parts = chained_split(&mut problem, "t", &rhs, &mults);
        assert_eq!(problem.nvars, 1 + mults.len() - 1, "k - 1 deltas");
        for e in &parts[1..] {
            assert!(e.terms.len() <= 2 && e.constant == 0.0, "{e:?}");
        }
        // The equation holds whatever the deltas and gamma are.
        for x in [[0.0, 0.0, 0.0, 0.0, 0.0], [0.3, -1.0, 2.0, 0.5, -4.0]] {
            let sum: f64 = parts.iter().zip(mults).map(|(e, m)| m * e.eval(&x)).sum();
            assert!((sum - rhs.eval(&x)).abs() < 1e-14, "{sum}");
        }
        // And every solution is reached: e_1..e_(k-1) can take any values.
        let one = chained_split(&mut SdpProblem::default(), "t", &rhs, &[1.0]);
        assert_eq!(one[0], rhs);
    }

    fn data(dim: usize, nvars: usize, entries: &[((usize, usize), &str)]) -> SymMatPoly {
        let names: Vec<String> = (0..nvars).map(|k| format!("t{k}")).collect();
        SymMatPoly {
            dim,
            nvars,
            entries: entries
                .iter()
                .map(|(k, t)| (*k, Poly::parse(t, &names).unwrap()))
                .collect(),
        }
    }

    /// Example 1 of the paper: f = 7 t^4 + 2 t^3 + 4 t^2 + 6 t + 9 with phi = (1, t, t^2):
    /// any value of the free parameter reproduces f exactly.
    #[test]
    fn smr_reproduces_example1_for_any_delta() {
        let f = data(1, 1, &[((0, 0), "7*t0^4 + 2*t0^3 + 4*t0^2 + 6*t0 + 9")]);
        let mut target = AffMat::new(1);
        target.add_data(&f, 1.0);
        let mut p = SdpProblem::default();
        let monos = power_vector(1, 2);
        let info = gram_constraint(&mut p, "S", &target, &monos, GramLayout::Dense, None, false);
        assert_eq!(info.dim, 3);
        assert_eq!(info.deltas, 1); // Example 1 has exactly one delta.
        for delta in [-3.0, 0.0, 2.5] {
            let x = vec![delta; p.nvars];
            let smat = p.blocks[info.blocks[0]].eval(&x);
            for t in [-1.3, 0.0, 0.7, 2.0] {
                let got = phi_of(&smat, 1, &monos, &[t])[(0, 0)];
                let want = 7.0 * t.powi(4) + 2.0 * t.powi(3) + 4.0 * t * t + 6.0 * t + 9.0;
                assert!((got - want).abs() < 1e-9);
            }
        }
    }

    /// A zero diagonal coefficient forces its Gram row out: 1 + 0 * t^2 in basis (1, t).
    #[test]
    fn identically_zero_rows_are_removed() {
        let f = data(2, 1, &[((0, 0), "1"), ((1, 1), "2 + t0^2")]);
        let mut target = AffMat::new(2);
        target.add_data(&f, 1.0);
        let mut p = SdpProblem::default();
        let info = gram_constraint(
            &mut p,
            "S",
            &target,
            &power_vector(1, 1),
            GramLayout::Dense,
            None,
            false,
        );
        assert_eq!(info.full_dim, 4);
        assert_eq!(info.removed_rows, 1);
        assert_eq!(info.dim, 3);
    }

    /// max gamma s.t. [[2 + t, 1], [1, 2 - t]] - gamma I = Phi(S) + R (1 - t^2): the
    /// minimum over |t| <= 1 of lambda_min is 2 - sqrt(2) (at t = +-1: eigenvalues of
    /// [[3,1],[1,1]] are 2 +- sqrt 2) -- a known answer for the whole assembly.
    #[test]
    fn matrix_sos_margin_known_answer() {
        let f = data(
            2,
            1,
            &[((0, 0), "2 + t0"), ((0, 1), "1"), ((1, 1), "2 - t0")],
        );
        let names = vec!["t0".to_string()];
        let s = Poly::parse("1 - t0^2", &names).unwrap();
        let mut p = SdpProblem::default();
        let gamma = p.new_var("gamma");
        p.objective = vec![(gamma, -1.0)];
        let (r, _) = gram_variable(&mut p, "R", 2, &power_vector(1, 0), None);
        let mut target = AffMat::new(2);
        target.add_data(&f, 1.0);
        target.add_identity_var(gamma, &vec![0], -1.0);
        target.add_times_poly(&r, &s, -1.0);
        target.normalize();
        gram_constraint(
            &mut p,
            "S",
            &target,
            &power_vector(1, 1),
            GramLayout::Dense,
            None,
            false,
        );
        let sol = p.solve(&SolveSettings::default()).expect("valid problem");
        assert!(sol.has_point(), "{:?}", sol.status);
        let want = 2.0 - 2f64.sqrt();
        assert!(
            (sol.x[gamma] - want).abs() < 1e-6,
            "gamma = {}",
            sol.x[gamma]
        );
    }

    /// A 5-cycle is not chordal: minimum degree adds 2 chords and leaves 3 triangles; a
    /// path is already chordal (cliques = its edges).
    #[test]
    fn chordal_extension_of_cycle_and_path() {
        let cycle: BTreeSet<(usize, usize)> = [(0, 1), (1, 2), (2, 3), (3, 4), (0, 4)]
            .into_iter()
            .collect();
        let (ext, cliques) = chordal_extension(5, &cycle);
        assert_eq!(ext.len(), 7);
        assert_eq!(cliques.len(), 3);
        assert!(cliques.iter().all(|c| c.len() == 3));
        for &(a, b) in &ext {
            assert!(cliques.iter().any(|c| c.contains(&a) && c.contains(&b)));
        }
        let path: BTreeSet<(usize, usize)> = [(0, 1), (1, 2), (2, 3)].into_iter().collect();
        let (ext, cliques) = chordal_extension(4, &path);
        assert_eq!(ext, path);
        assert_eq!(cliques, vec![vec![0, 1], vec![1, 2], vec![2, 3]]);
    }

    /// The clique layout (Agler) gives the same optimum as one dense block on the 2 x 2
    /// known-answer problem with a path pattern.
    #[test]
    fn clique_layout_matches_dense_on_known_answer() {
        let f = data(
            3,
            1,
            &[
                ((0, 0), "2 + t0"),
                ((0, 1), "1"),
                ((1, 1), "2 - t0"),
                ((1, 2), "1"),
                ((2, 2), "3"),
            ],
        );
        let names = vec!["t0".to_string()];
        let s = Poly::parse("1 - t0^2", &names).unwrap();
        let solve = |clique: bool| {
            let pattern: BTreeSet<(usize, usize)> = [(0, 1), (1, 2)].into_iter().collect();
            let cliques = vec![vec![0, 1], vec![1, 2]];
            let mut p = SdpProblem::default();
            let gamma = p.new_var("gamma");
            p.objective = vec![(gamma, -1.0)];
            let (r, _) = gram_variable(&mut p, "R", 3, &power_vector(1, 0), Some(&pattern));
            let mut target = AffMat::new(3);
            target.add_data(&f, 1.0);
            target.add_identity_var(gamma, &vec![0], -1.0);
            target.add_times_poly(&r, &s, -1.0);
            target.normalize();
            let layout = if clique {
                GramLayout::Cliques {
                    pattern: &pattern,
                    cliques: &cliques,
                }
            } else {
                GramLayout::Sparse(&pattern)
            };
            let info = gram_constraint(
                &mut p,
                "S",
                &target,
                &power_vector(1, 1),
                layout,
                None,
                false,
            );
            let sol = p.solve(&SolveSettings::default()).expect("valid problem");
            assert!(sol.has_point());
            (sol.x[gamma], info.blocks.len())
        };
        let (dense, nb) = solve(false);
        let (clq, nc) = solve(true);
        assert_eq!((nb, nc), (1, 2));
        assert!((dense - clq).abs() < 1e-6, "{dense} vs {clq}");
    }

    #[test]
    fn lyapunov_product_matches_dense() {
        let l = data(2, 1, &[((0, 0), "2 + t0"), ((0, 1), "-1"), ((1, 1), "3")]);
        let mut p = SdpProblem::default();
        let (pm, blk) = gram_variable(&mut p, "P", 2, &power_vector(1, 0), None);
        let h = lyapunov_product(&pm, &l);
        let x: Vec<f64> = (0..p.nvars).map(|k| 0.3 + k as f64).collect();
        let pv = p.blocks[blk].eval(&x);
        let t = 0.4;
        let lv = l.eval(&[t]);
        let want = &pv * &lv + &lv * &pv;
        for (&(a, b), poly) in &h.entries {
            let got: f64 = poly
                .iter()
                .map(|(m, e)| e.eval(&x) * t.powi(m[0] as i32))
                .sum();
            assert!((got - want[(a, b)]).abs() < 1e-12);
        }
    }
}
