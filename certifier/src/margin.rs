//! The robust connectivity margin of the *current* uncertain graph, re-certified at every
//! edge event (beyond the paper, which certifies G(t0, theta) only).
//!
//! **Which graph.** The world's edge set E(t) of Fig. 2 changes during a run. An edge of
//! E(t0) that has never broken keeps its uncertain weight G_ij(theta); every edge added
//! after t0 weighs 1 and is certain (the paper's Example 2; an initial edge that broke and
//! came back weighs 1 too, as the world weighs it, module `formation_world::edges`). So the graph
//! certified at time t is G(t, theta) = (V, E(t)) with those weights, theta over the same
//! Omega, and the margin is min over Omega of lambda_2(L(t, theta)) (the smallest eigenvalue
//! of L on the complement of 1).
//!
//! **Method** (the fastest sound one that applies, chosen once per run):
//! - *cells* (module [`crate::cells`]): every weight of E(t0) affine and Omega a ball, an
//!   ellipsoid or a box. The added weights (constant 1) are affine and positive, so the
//!   concavity argument holds for every G(t, theta); the answer is exact up to the cells'
//!   verified rounding, never from sampling.
//! - *sos*: otherwise, [`crate::certify`] on the current graph written as a scenario (its
//!   SOS programs, hierarchy, sampling and witness proofs; no second SDP path).
//! - *disconnected*: with weights positive on Omega (the cells' condition) connectivity does
//!   not depend on theta, and a combinatorially disconnected E(t) has lambda_2 = 0 exactly
//!   for every theta: lower = upper = 0 without any eigenvalue.
//!
//! **Warm start** ([`MarginMonitor`], from [`WARM_FROM_AGENTS`] agents): the cells' final
//! mesh of the previous event is kept ([`crate::warm::WarmMesh`]); after an event that
//! only adds edges its old checks stay valid lower bounds, and only the vertices of the
//! cells that bind are checked again.
//!
//! **Critical links** ([`critical_links`]): bridges first (Tarjan, linear time; with
//! weights positive on Omega a bridge's loss disconnects G for every theta, `certain`);
//! then the edges whose loss would drop the certified margin most, screened by the
//! first-order drop w_e(theta*) (v_i - v_j)^2 at the minimiser theta* (v the Fiedler vector)
//! and each candidate certified on G - e by the same method.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use formation_core::graph::{laplacian, restricted_min_eigenvalue};
use formation_core::{Poly, Scenario, UncertainEdge};
use nalgebra::{DMatrix, SymmetricEigen};

use crate::cells::{self, AffineCase};
use crate::{certify, CertifyOptions, Formulation, StructuredMargin};

/// How a margin was obtained (margin.csv's `method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Concavity cells: affine weights, Omega a ball, ellipsoid or box.
    Cells,
    /// The certifier's SOS programs ([`crate::certify`]).
    Sos,
    /// E(t) disconnected with weights positive on Omega: lambda_2 = 0 for every theta.
    Disconnected,
}

impl Method {
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Cells => "cells",
            Method::Sos => "sos",
            Method::Disconnected => "disconnected",
        }
    }
}

/// The margin of one graph.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Margin {
    /// Certified: lambda_2(L(t, theta)) >= lower for every theta in Omega; `None` when
    /// nothing could be proven (an inconclusive SOS answer).
    pub lower: Option<f64>,
    /// A value of lambda_2 at `upper_theta` (the smallest found): min over Omega <= upper.
    pub upper: f64,
    pub upper_theta: Vec<f64>,
    pub method: Method,
    /// |E(t)|.
    pub edges: usize,
    /// Wall-clock seconds of this certification.
    pub compute_seconds: f64,
}

impl Margin {
    /// A margin that is not proven positive: the theory's assumptions failed somewhere
    /// (e.g. a run with `--allow-uncertified`), or the certifier could not prove it.
    pub fn is_alarming(&self) -> bool {
        self.lower.is_none_or(|l| l <= 0.0)
    }
}

/// Agents from which the monitor warm-starts by default. Measured on a loaded machine
/// (docs/margin.md): at N = 1,000 (a lattice's own events, all additions) warm 1.8 s
/// against cold 3.8 s per event; at N = 50 (Example 3, seeded events) warm 9.5 ms against
/// cold 8.8 ms, since a check costs little there and the warm mesh is larger than the one
/// the cold refinement builds. The crossover was not measured; 400 is where the cells'
/// checks turn to the sparse Haar basis (`cells::HAAR_MIN_N`), each one far dearer.
pub const WARM_FROM_AGENTS: usize = 400;

/// Options of the monitor.
#[derive(Clone, Debug, PartialEq)]
pub struct MarginOptions {
    /// The cells' refinement target (the bound within this fraction of the upper bound).
    pub rel_gap: f64,
    /// Reuse the previous event's cells ([`crate::warm::WarmMesh`]) from this many agents
    /// on ([`WARM_FROM_AGENTS`]; 0: always, `usize::MAX`: never).
    pub warm_from_agents: usize,
    /// The certifier's options for the SOS path (its formulation is always `Auto` with
    /// lambda_2 as the structured margin).
    pub sos: CertifyOptions,
}

impl Default for MarginOptions {
    fn default() -> Self {
        MarginOptions {
            rel_gap: cells::DEFAULT_REL_GAP,
            warm_from_agents: WARM_FROM_AGENTS,
            sos: CertifyOptions {
                formulation: Formulation::Auto,
                structured_margin: StructuredMargin::Lambda2,
                escalation_seconds: 10.0,
                ..CertifyOptions::default()
            },
        }
    }
}

/// The weight of an edge of E(t).
#[derive(Clone, Debug, PartialEq)]
enum Weight {
    /// Unbroken since t0: `scenario.edges[k]`'s G_ij(theta).
    Uncertain(usize),
    /// Added after t0: 1.
    Certain,
}

/// Agent pairs (0-based).
pub type Pairs = Vec<(usize, usize)>;

/// E(t) with each edge's weight, 0-based pairs (i < j), sorted (deterministic results).
#[derive(Clone, Debug, PartialEq)]
pub struct CurrentGraph {
    n: usize,
    edges: BTreeMap<(usize, usize), Weight>,
}

impl CurrentGraph {
    /// G(t0, theta): the scenario's edges, all uncertain.
    pub fn initial(s: &Scenario) -> Self {
        let edges = s
            .edges
            .iter()
            .enumerate()
            .map(|(k, e)| (key(e.i, e.j), Weight::Uncertain(k)))
            .collect();
        CurrentGraph {
            n: s.n_agents(),
            edges,
        }
    }

    /// Applies an edge event (pairs in either order): a removed edge loses its uncertain
    /// weight for good, an added one weighs 1.
    pub fn apply(&mut self, added: &[(usize, usize)], removed: &[(usize, usize)]) {
        for &(i, j) in removed {
            self.edges.remove(&key(i, j));
        }
        for &(i, j) in added {
            self.edges.entry(key(i, j)).or_insert(Weight::Certain);
        }
    }

    /// Marks as certain (weight 1) the edges of `certain` that this graph holds as uncertain:
    /// an edge of E(t0) that broke and came back between two graphs seen (a follower that
    /// missed events, or joined late). True when one was.
    fn make_certain(&mut self, certain: &[(usize, usize)]) -> bool {
        let mut changed = false;
        for &(i, j) in certain {
            if let Some(w @ Weight::Uncertain(_)) = self.edges.get_mut(&key(i, j)) {
                *w = Weight::Certain;
                changed = true;
            }
        }
        changed
    }

    /// The event that turns this graph into `edges` (pairs in either order): (added, removed).
    pub fn diff(&self, edges: &[(usize, usize)]) -> (Pairs, Pairs) {
        let new: BTreeSet<(usize, usize)> = edges.iter().map(|&(i, j)| key(i, j)).collect();
        let added = new
            .iter()
            .filter(|e| !self.edges.contains_key(e))
            .copied()
            .collect();
        let removed = self
            .edges
            .keys()
            .filter(|e| !new.contains(e))
            .copied()
            .collect();
        (added, removed)
    }

    pub fn n_agents(&self) -> usize {
        self.n
    }

    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// The pairs of E(t), sorted.
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        self.edges.keys().copied().collect()
    }

    /// The graph without edge `e`.
    fn without(&self, e: (usize, usize)) -> CurrentGraph {
        let mut g = self.clone();
        g.edges.remove(&e);
        g
    }

    /// The weights at `theta` (i, j, w).
    pub fn weights_at(&self, s: &Scenario, theta: &[f64]) -> Vec<(usize, usize, f64)> {
        self.edges
            .iter()
            .map(|(&(i, j), w)| {
                let value = match w {
                    Weight::Uncertain(k) => s.edges[*k].weight.eval(theta),
                    Weight::Certain => 1.0,
                };
                (i, j, value)
            })
            .collect()
    }

    /// The current graph as a scenario (for [`crate::certify`]): the same Omega, its
    /// edges with their weights (added ones "1").
    pub fn as_scenario(&self, s: &Scenario) -> Scenario {
        let r = s.n_params();
        let edges = self
            .edges
            .iter()
            .map(|(&(i, j), w)| match w {
                Weight::Uncertain(k) => s.edges[*k].clone(),
                Weight::Certain => UncertainEdge {
                    i,
                    j,
                    weight: Poly::constant(r, 1.0),
                    weight_text: "1".to_string(),
                },
            })
            .collect();
        Scenario { edges, ..s.clone() }
    }

    /// Whether E(t) connects every agent (ignoring weights).
    pub fn is_connected(&self) -> bool {
        let edges = self.edges.keys().copied();
        formation_core::graph::is_connected(self.n, edges, &mut Vec::new())
    }

    /// The bridges of E(t) (Tarjan's low-link, iterative), sorted.
    pub fn bridges(&self) -> Vec<(usize, usize)> {
        let mut adjacency = vec![Vec::new(); self.n];
        for &(i, j) in self.edges.keys() {
            adjacency[i].push(j);
            adjacency[j].push(i);
        }
        let mut order = vec![usize::MAX; self.n];
        let mut low = vec![0; self.n];
        let mut found = Vec::new();
        let mut clock = 0;
        for start in 0..self.n {
            if order[start] != usize::MAX {
                continue;
            }
            // (vertex, parent, next neighbour index)
            let mut stack = vec![(start, usize::MAX, 0usize)];
            order[start] = clock;
            low[start] = clock;
            clock += 1;
            while let Some(&mut (v, parent, ref mut next)) = stack.last_mut() {
                if let Some(&w) = adjacency[v].get(*next) {
                    *next += 1;
                    if order[w] == usize::MAX {
                        order[w] = clock;
                        low[w] = clock;
                        clock += 1;
                        stack.push((w, v, 0));
                    } else if w != parent {
                        low[v] = low[v].min(order[w]);
                    }
                } else {
                    stack.pop();
                    if parent != usize::MAX {
                        low[parent] = low[parent].min(low[v]);
                        if low[v] > order[parent] {
                            found.push(key(parent, v));
                        }
                    }
                }
            }
        }
        found.sort_unstable();
        found
    }
}

fn key(i: usize, j: usize) -> (usize, usize) {
    (i.min(j), i.max(j))
}

/// How the monitor certifies, decided once from the scenario.
#[derive(Clone, Debug)]
enum Engine {
    /// The scenario's affine case: edges indexed like `scenario.edges`.
    Cells(AffineCase),
    /// Why the cells do not apply.
    Sos(String),
}

/// Follows E(t) through a run and certifies its margin at every change.
pub struct MarginMonitor {
    scenario: Scenario,
    options: MarginOptions,
    engine: Engine,
    graph: CurrentGraph,
    warm: Option<crate::warm::WarmMesh>,
}

impl MarginMonitor {
    /// The monitor of a run of `s`, at G(t0, theta) (nothing certified yet).
    pub fn new(s: &Scenario, options: MarginOptions) -> Self {
        let engine = match AffineCase::of(s) {
            Ok(case) => Engine::Cells(case),
            Err(why) => Engine::Sos(why),
        };
        MarginMonitor {
            scenario: s.clone(),
            options,
            engine,
            graph: CurrentGraph::initial(s),
            warm: None,
        }
    }

    /// Why the SOS programs certify instead of the cells (`None`: the cells do).
    pub fn sos_reason(&self) -> Option<&str> {
        match &self.engine {
            Engine::Sos(why) => Some(why),
            Engine::Cells(_) => None,
        }
    }

    pub fn graph(&self) -> &CurrentGraph {
        &self.graph
    }

    /// The margin of the current graph (warm from the previous call).
    pub fn certify_current(&mut self) -> Margin {
        let start = Instant::now();
        let mut warm = self.warm.take();
        let mut m = self.margin_of(&self.graph, &mut warm);
        if self.graph.n >= self.options.warm_from_agents {
            self.warm = warm;
        }
        m.compute_seconds = start.elapsed().as_secs_f64();
        m
    }

    /// Applies an edge event and certifies the new graph.
    pub fn apply(&mut self, added: &[(usize, usize)], removed: &[(usize, usize)]) -> Margin {
        self.graph.apply(added, removed);
        self.certify_current()
    }

    /// Moves to the edge set `edges` (as a graph message lists it); `None` when it is the
    /// current one.
    pub fn follow(&mut self, edges: &[(usize, usize)]) -> Option<Margin> {
        let (added, removed) = self.graph.diff(edges);
        if added.is_empty() && removed.is_empty() {
            return None;
        }
        Some(self.apply(&added, &removed))
    }

    /// Moves to the edge set of a graph message, each edge with whether it still carries its
    /// uncertain weight (`GraphState::edge_uncertain`): the diff as [`Self::follow`], then the
    /// edges the message says are certain but this graph holds as uncertain become certain
    /// (an event missed in between; the warm state is dropped then). Following every event in
    /// order gives exactly the margins of [`Self::apply`] on each event's changes.
    pub fn follow_flagged(&mut self, edges: &[(usize, usize, bool)]) -> Option<Margin> {
        let pairs: Pairs = edges.iter().map(|&(i, j, _)| (i, j)).collect();
        let certain: Pairs = edges
            .iter()
            .filter(|e| !e.2)
            .map(|&(i, j, _)| (i, j))
            .collect();
        let (added, removed) = self.graph.diff(&pairs);
        self.graph.apply(&added, &removed);
        let missed = self.graph.make_certain(&certain);
        if missed {
            self.warm = None;
        }
        if added.is_empty() && removed.is_empty() && !missed {
            return None;
        }
        Some(self.certify_current())
    }

    /// The margin of `g` by the engine (no warm state is kept for a graph other than the
    /// monitor's: pass `None`).
    fn margin_of(&self, g: &CurrentGraph, warm: &mut Option<crate::warm::WarmMesh>) -> Margin {
        let start = Instant::now();
        let mut m = match &self.engine {
            Engine::Cells(base) => {
                if !g.is_connected() {
                    *warm = None;
                    disconnected(g, self.scenario.n_params())
                } else {
                    self.by_cells(base, g, warm)
                        .unwrap_or_else(|| self.by_sos(g))
                }
            }
            Engine::Sos(_) => self.by_sos(g),
        };
        m.compute_seconds = start.elapsed().as_secs_f64();
        m
    }

    fn by_cells(
        &self,
        base: &AffineCase,
        g: &CurrentGraph,
        warm: &mut Option<crate::warm::WarmMesh>,
    ) -> Option<Margin> {
        let r = self.scenario.n_params();
        let edges = g
            .edges
            .iter()
            .map(|(&(i, j), w)| match w {
                Weight::Uncertain(k) => base.edges[*k].clone(),
                Weight::Certain => (i, j, 1.0, vec![0.0; r]),
            })
            .collect();
        let case = AffineCase {
            n: g.n,
            edges,
            shape: base.shape.clone(),
        };
        let b = crate::warm::lambda2(&case, self.options.rel_gap, warm)?;
        Some(Margin {
            lower: Some(b.lower),
            upper: b.upper,
            upper_theta: b.upper_theta,
            method: Method::Cells,
            edges: g.edge_count(),
            compute_seconds: 0.0,
        })
    }

    fn by_sos(&self, g: &CurrentGraph) -> Margin {
        let s = g.as_scenario(&self.scenario);
        let report = certify(&s, &self.options.sos);
        let (lower, upper, upper_theta) = match report {
            Ok(r) => {
                let (upper, theta) = match (&r.witness_theta, r.witness_lambda) {
                    (Some(t), Some(l)) => (l, t.clone()),
                    _ => match r.lambda2_upper_bound {
                        Some(u) => (u, r.lambda_upper_theta.clone()),
                        None => (r.lambda_upper_bound, r.lambda_upper_theta.clone()),
                    },
                };
                (r.lambda2_lower_bound, upper, theta)
            }
            // A graph the certifier refuses (a size limit): nothing proven, and the
            // sampled value at the realised theta as the upper bound.
            Err(_) => {
                let theta = self.scenario.theta.clone();
                let l = restricted_min_eigenvalue(&laplacian(
                    g.n,
                    g.weights_at(&self.scenario, &theta),
                ));
                (None, l, theta)
            }
        };
        Margin {
            lower,
            upper,
            upper_theta,
            method: Method::Sos,
            edges: g.edge_count(),
            compute_seconds: 0.0,
        }
    }
}

fn disconnected(g: &CurrentGraph, r: usize) -> Margin {
    Margin {
        lower: Some(0.0),
        upper: 0.0,
        upper_theta: vec![0.0; r],
        method: Method::Disconnected,
        edges: g.edge_count(),
        compute_seconds: 0.0,
    }
}

/// What the loss of one edge leaves.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CriticalLink {
    /// 0-based ends, i < j.
    pub i: usize,
    pub j: usize,
    /// The margin of G - e (certified lower bound, or `None`).
    pub lower: Option<f64>,
    pub upper: f64,
    /// Whether losing it disconnects G for some theta in Omega, and how that is known.
    pub bridge: Option<BridgeKind>,
}

/// How an edge is known to be a bridge under uncertainty.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BridgeKind {
    /// A bridge of E(t) with weights positive on Omega: G - e is disconnected for every
    /// theta (combinatorial).
    Certain,
    /// The certified lower bound of G - e is <= 0 where the cells or SOS programs proved it
    /// (a proven witness, or the cells' upper bound <= 0).
    Certified,
    /// Only sampled: G - e has lambda_2 <= 0 at its sampled minimiser, not proven.
    Sampled,
}

impl BridgeKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            BridgeKind::Certain => "certain",
            BridgeKind::Certified => "certified",
            BridgeKind::Sampled => "sampled",
        }
    }
}

/// The team's critical links at the monitor's current graph.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CriticalLinks {
    /// Every edge whose loss disconnects G for some theta (bridges first), sorted.
    pub bridges: Vec<CriticalLink>,
    /// The `k` edges whose loss drops the certified margin most (bridges included, with
    /// margin 0), lowest margin first.
    pub top: Vec<CriticalLink>,
    /// How many non-bridge edges were certified without (the screened candidates).
    pub candidates: usize,
    pub compute_seconds: f64,
}

/// Agents up to which the screening's Fiedler vector is a dense eigenvector (above, only
/// the bridges are reported).
pub const CRITICAL_DENSE_MAX_N: usize = 400;

/// The bridges and the `k` most critical links of the monitor's current graph `margin`
/// was certified for (module docs): `2 k` screened candidates besides the bridges.
pub fn critical_links(monitor: &MarginMonitor, margin: &Margin, k: usize) -> CriticalLinks {
    let start = Instant::now();
    let g = &monitor.graph;
    let s = &monitor.scenario;
    let positive = matches!(monitor.engine, Engine::Cells(_));
    let mut bridges: Vec<CriticalLink> = Vec::new();
    if positive {
        for (i, j) in g.bridges() {
            bridges.push(CriticalLink {
                i,
                j,
                lower: Some(0.0),
                upper: 0.0,
                bridge: Some(BridgeKind::Certain),
            });
        }
    }
    let certain: BTreeSet<(usize, usize)> = bridges.iter().map(|b| (b.i, b.j)).collect();
    let mut screened = Vec::new();
    if g.n <= CRITICAL_DENSE_MAX_N && margin.method != Method::Disconnected {
        let w = g.weights_at(s, &margin.upper_theta);
        let drops = first_order_drops(g.n, &w);
        let mut order: Vec<usize> = (0..w.len())
            .filter(|&e| !certain.contains(&(w[e].0, w[e].1)))
            .collect();
        order.sort_by(|&a, &b| drops[b].total_cmp(&drops[a]));
        // Without weights positive on Omega every edge is a candidate bridge under
        // uncertainty; with them, the screened few.
        let wanted = if positive { 2 * k } else { order.len() };
        for &e in order.iter().take(wanted) {
            let pair = (w[e].0, w[e].1);
            let m = monitor.margin_of(&g.without(pair), &mut None);
            let bridge = if m.upper <= 0.0 {
                Some(
                    if m.lower.is_some_and(|l| l <= 0.0) && m.method != Method::Sos {
                        BridgeKind::Certified
                    } else {
                        BridgeKind::Sampled
                    },
                )
            } else {
                None
            };
            screened.push(CriticalLink {
                i: pair.0,
                j: pair.1,
                lower: m.lower,
                upper: m.upper,
                bridge,
            });
        }
    }
    let candidates = screened.len();
    bridges.extend(screened.iter().filter(|c| c.bridge.is_some()).cloned());
    let mut top: Vec<CriticalLink> = bridges.iter().chain(&screened).cloned().collect();
    top.sort_by(|a, b| {
        let la = a.lower.unwrap_or(f64::NEG_INFINITY);
        let lb = b.lower.unwrap_or(f64::NEG_INFINITY);
        la.total_cmp(&lb).then((a.i, a.j).cmp(&(b.i, b.j)))
    });
    top.dedup_by_key(|c| (c.i, c.j));
    top.truncate(k);
    bridges.sort_by_key(|c| (c.i, c.j));
    bridges.dedup_by_key(|c| (c.i, c.j));
    CriticalLinks {
        bridges,
        top,
        candidates,
        compute_seconds: start.elapsed().as_secs_f64(),
    }
}

/// First-order loss of lambda_2 when edge e goes: w_e (v_i - v_j)^2 for the unit Fiedler
/// vector v of L (exact for a simple lambda_2 to first order in w_e).
fn first_order_drops(n: usize, w: &[(usize, usize, f64)]) -> Vec<f64> {
    let l = laplacian(n, w.iter().copied());
    let shifted: DMatrix<f64> = &l + DMatrix::from_element(n, n, 1e6 / n as f64);
    let eig = SymmetricEigen::new(shifted);
    let k = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k);
    let v = eig.eigenvectors.column(k);
    w.iter()
        .map(|&(i, j, wij)| wij * (v[i] - v[j]).powi(2))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(text: &str) -> Scenario {
        Scenario::from_toml_str(text).unwrap()
    }

    fn example2() -> Scenario {
        example(include_str!("../../scenarios/example2.toml"))
    }

    fn example3() -> Scenario {
        example(include_str!("../../scenarios/example3.toml"))
    }

    #[test]
    fn an_initial_edge_that_broke_and_came_back_weighs_one() {
        let s = example2();
        let mut g = CurrentGraph::initial(&s);
        let theta = [0.5, 0.3];
        let before = g.weights_at(&s, &theta);
        assert_eq!(before[0], (0, 1, 4.0));
        g.apply(&[], &[(1, 0)]);
        assert_eq!(g.edge_count(), 4);
        g.apply(&[(0, 1), (3, 0)], &[]);
        let after = g.weights_at(&s, &theta);
        assert_eq!(after[0], (0, 1, 1.0));
        assert_eq!(after[1], (0, 3, 1.0));
        assert_eq!(g.diff(&[(0, 1), (2, 1)]).1.len(), 4);
        assert_eq!(g.diff(&[(0, 1), (2, 1)]).0, vec![] as Vec<(usize, usize)>);
        let as_s = g.as_scenario(&s);
        assert_eq!(as_s.edges.len(), 6);
        assert_eq!(as_s.edges[0].weight_text, "1");
    }

    #[test]
    fn bridges_of_a_tree_are_all_its_edges_and_a_cycle_has_none() {
        let s = example2();
        let mut g = CurrentGraph::initial(&s);
        assert_eq!(g.bridges(), g.pairs());
        // 1-4 closes the cycle 1-2-3-4: only 3-5 and 5-6 stay bridges.
        g.apply(&[(0, 3)], &[]);
        assert_eq!(g.bridges(), vec![(2, 4), (4, 5)]);
        g.apply(&[], &[(2, 4)]);
        assert!(!g.is_connected());
    }

    /// Example 3's ring through a series of events (chords of weight 1 added, ring edges
    /// lost and one of them back as a certain edge): the warm-started cells give the cold
    /// cells' bound (both verified, within the refinement's 1e-5 of their upper bounds), and
    /// check fewer vertices.
    #[test]
    fn warm_and_cold_cells_agree_through_example3_events() {
        let s = example3();
        let cold_options = MarginOptions {
            warm_from_agents: usize::MAX,
            ..MarginOptions::default()
        };
        let warm_options = MarginOptions {
            warm_from_agents: 0,
            ..MarginOptions::default()
        };
        let mut warm = MarginMonitor::new(&s, warm_options);
        let mut cold = MarginMonitor::new(&s, cold_options);
        assert!(warm.sos_reason().is_none());
        let events: Vec<(Pairs, Pairs)> = vec![
            (vec![], vec![]),
            (vec![(0, 2)], vec![]),
            (vec![(10, 12), (20, 22)], vec![]),
            (vec![], vec![(5, 6)]),
            (vec![(5, 6)], vec![(30, 31)]),
            (vec![], vec![(0, 2)]),
            (vec![(30, 31)], vec![]),
        ];
        for (added, removed) in &events {
            let a = warm.apply(added, removed);
            let b = cold.apply(added, removed);
            let (la, lb) = (a.lower.unwrap(), b.lower.unwrap());
            assert!(la <= b.upper && lb <= a.upper, "{a:?} {b:?}");
            assert!((la - lb).abs() <= 2e-5 * lb, "{la} vs {lb}");
            assert_eq!((a.method, a.edges), (Method::Cells, b.edges));
        }
    }

    /// A weight that is not affine takes the SOS path, and its bound is the certifier's.
    #[test]
    fn a_quadratic_weight_is_certified_by_the_sos_programs() {
        let text = include_str!("../../scenarios/example2.toml")
            .replace("weight = \"2\"", "weight = \"2 + 0.5*t1^2\"");
        let s = example(&text);
        let mut m = MarginMonitor::new(&s, MarginOptions::default());
        assert!(m.sos_reason().unwrap().contains("not affine"));
        let first = m.certify_current();
        assert_eq!(first.method, Method::Sos);
        let lower = first.lower.unwrap();
        assert!(lower > 0.0 && lower <= first.upper, "{first:?}");
        // Closing a cycle with a certain edge cannot lower the margin.
        let next = m.apply(&[(0, 3)], &[]);
        assert!(next.lower.unwrap() > 0.0 && next.upper >= first.upper - 1e-9);
    }

    #[test]
    fn a_disconnected_graph_has_margin_zero_exactly() {
        let s = example2();
        let mut m = MarginMonitor::new(&s, MarginOptions::default());
        let cut = m.apply(&[], &[(4, 5)]);
        assert_eq!(
            (cut.lower, cut.upper, cut.method),
            (Some(0.0), 0.0, Method::Disconnected)
        );
        assert!(cut.is_alarming());
    }
}
