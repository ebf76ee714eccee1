//! Scenario files: one TOML file describes a whole run (agent model, uncertainty, initial
//! uncertain graph, desired formation, initial states, integration settings).
//!
//! [`Scenario::from_toml_str`] parses and validates; every error names the offending field
//! (`graph.edges[2].weight`, `agents[4].position`, ...) and says why. Agent ids are 1-based
//! in files, as in the paper, and 0-based in memory.
//!
//! Decisions on the paper's silences (also in the README):
//! - The initial edge set E(t0) is exactly the listed `graph.edges`. A listed edge must be
//!   within sensing range (|x_ij(t0)| < r_s). An unlisted pair closer than r_s - epsilon
//!   would be an edge under the hysteresis of Fig. 2 with no stated weight, so it is an
//!   error unless `graph.default_weight` gives one; an unlisted pair in [r_s - epsilon, r_s)
//!   is legitimately not (yet) an edge.
//! - The realised theta defaults to the midpoint of the sampling box `uncertainty.bounds`
//!   (itself defaulting to [-1, 1] per parameter), and must lie in Omega.
//! - The formation graph E^f must connect all agents: preserving it is what keeps G(t)
//!   connected (Theorem 2).

use std::collections::BTreeSet;
use std::fmt;
use std::path::Path;

use serde::Deserialize;

use crate::design;
use crate::poly::Poly;

/// A scenario that failed to load: the field at fault and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    pub field: String,
    pub reason: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

fn err<T>(field: impl Into<String>, reason: impl Into<String>) -> Result<T, ScenarioError> {
    Err(ScenarioError {
        field: field.into(),
        reason: reason.into(),
    })
}

/// Radii and distances of the agent model (Fig. 2).
#[derive(Clone, Debug, PartialEq)]
pub struct Radii {
    /// Body radius r_a.
    pub r_a: f64,
    /// Sensing (communication) range r_s.
    pub r_s: f64,
    /// Radius r_z within which collision avoidance is active.
    pub r_z: f64,
    /// Collision-avoidance region r_c.
    pub r_c: f64,
    /// Safety distance d_s.
    pub d_s: f64,
    /// Hysteresis epsilon: edges are added below r_s - epsilon, removed at r_s.
    pub epsilon: f64,
}

/// How mu_1 and mu_2 were obtained.
#[derive(Clone, Debug, PartialEq)]
pub enum MuSource {
    /// Both given in the scenario.
    Given,
    /// Computed from our reading of Remark 2 (see [`design::remark2_mu_max`]).
    Remark2 { mu_max: f64 },
}

/// One edge of the initial uncertain graph G(t0, theta), 0-based ends with `i < j`.
#[derive(Clone, Debug, PartialEq)]
pub struct UncertainEdge {
    pub i: usize,
    pub j: usize,
    pub weight: Poly,
    /// The weight as written in the file (or the default weight's text).
    pub weight_text: String,
}

/// Initial state and formation offset tau_i of one agent.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentInit {
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub offset: Vec<f64>,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Position dimension n.
    pub dimension: usize,
    pub radii: Radii,
    pub mu1: f64,
    pub mu2: f64,
    pub mu_source: MuSource,
    pub parameters: Vec<String>,
    /// The s_i(theta) >= 0 that define Omega (eq. 3).
    pub constraints: Vec<Poly>,
    pub constraint_texts: Vec<String>,
    /// A box known to contain Omega, used for sampling it.
    pub bounds: Vec<(f64, f64)>,
    /// The theta the world applies to the link weights.
    pub theta: Vec<f64>,
    pub agents: Vec<AgentInit>,
    pub edges: Vec<UncertainEdge>,
    /// Formation edges E^f, 0-based with `i < j`, sorted.
    pub formation_edges: Vec<(usize, usize)>,
    pub dt: f64,
    pub t_final: f64,
    pub record_every: usize,
    /// Findings that do not refuse the scenario (Assumption 3, errata item 3).
    pub warnings: Vec<String>,
}

// ---------------------------------------------------------------------------------------
// The file format, as serde sees it.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    description: String,
    model: RawModel,
    #[serde(default)]
    uncertainty: RawUncertainty,
    graph: RawGraph,
    formation: RawFormation,
    agents: Vec<RawAgent>,
    simulation: RawSimulation,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    dimension: i64,
    r_a: f64,
    r_s: f64,
    r_z: f64,
    r_c: f64,
    d_s: f64,
    epsilon: f64,
    mu_1: Option<f64>,
    mu_2: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawUncertainty {
    #[serde(default)]
    parameters: Vec<String>,
    #[serde(default)]
    constraints: Vec<String>,
    bounds: Option<Vec<Vec<f64>>>,
    theta: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGraph {
    default_weight: Option<String>,
    #[serde(default)]
    edges: Vec<RawEdge>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEdge {
    between: Vec<i64>,
    weight: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    edges: Vec<Vec<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAgent {
    position: Vec<f64>,
    velocity: Vec<f64>,
    offset: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    dt: f64,
    t_final: f64,
    #[serde(default = "one")]
    record_every: i64,
}

fn one() -> i64 {
    1
}

// ---------------------------------------------------------------------------------------

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).or_else(|e| {
            err(
                path.display().to_string(),
                format!("cannot read the scenario file: {e}"),
            )
        })?;
        Scenario::from_toml_str(&text)
    }

    /// Parses and validates scenario text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).or_else(|e: toml::de::Error| {
            let field = match e.span() {
                Some(span) => {
                    let (line, col) = line_col(text, span.start);
                    format!("scenario (line {line}, column {col})")
                }
                None => "scenario".to_string(),
            };
            err(field, e.message().to_string())
        })?;
        build(raw)
    }

    /// Number of agents N.
    pub fn n_agents(&self) -> usize {
        self.agents.len()
    }

    /// Number of uncertain parameters r.
    pub fn n_params(&self) -> usize {
        self.parameters.len()
    }

    /// The initial weights G_ij(t0, theta) at a given theta, as (i, j, w) with i < j.
    pub fn weights_at(&self, theta: &[f64]) -> Vec<(usize, usize, f64)> {
        self.edges
            .iter()
            .map(|e| (e.i, e.j, e.weight.eval(theta)))
            .collect()
    }

    /// True when theta satisfies every s_i(theta) >= 0.
    pub fn in_omega(&self, theta: &[f64]) -> bool {
        self.constraints.iter().all(|s| s.eval(theta) >= 0.0)
    }

    /// tau_i - tau_j.
    pub fn tau_ij(&self, i: usize, j: usize) -> Vec<f64> {
        sub(&self.agents[i].offset, &self.agents[j].offset)
    }

    /// True when (i, j) is a formation edge (either order).
    pub fn is_formation_edge(&self, i: usize, j: usize) -> bool {
        let key = (i.min(j), i.max(j));
        self.formation_edges.binary_search(&key).is_ok()
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

pub(crate) fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

pub(crate) fn norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn build(raw: RawScenario) -> Result<Scenario, ScenarioError> {
    if raw.name.trim().is_empty() {
        return err("name", "must not be empty");
    }
    let dimension = check_dimension(raw.model.dimension)?;
    let radii = check_radii(&raw.model)?;
    let (parameters, constraints, constraint_texts) = check_parameters(&raw.uncertainty)?;
    let bounds = check_bounds(&raw.uncertainty, parameters.len())?;
    let theta = check_theta(&raw.uncertainty, &bounds, &constraints, &constraint_texts)?;
    let agents = check_agents(&raw.agents, dimension)?;
    let edges = check_edges(&raw.graph, &parameters, &agents, &radii)?;
    let formation_edges = check_formation(&raw.formation, &edges, agents.len())?;
    let (dt, t_final, record_every) = check_simulation(&raw.simulation)?;

    let mut scenario = Scenario {
        name: raw.name,
        description: raw.description,
        dimension,
        radii,
        mu1: 0.0,
        mu2: 0.0,
        mu_source: MuSource::Given,
        parameters,
        constraints,
        constraint_texts,
        bounds,
        theta,
        agents,
        edges,
        formation_edges,
        dt,
        t_final,
        record_every,
        warnings: Vec::new(),
    };
    check_formation_geometry(&scenario)?;
    check_initial_separation(&scenario)?;
    scenario.warnings = assumption3_warnings(&scenario);
    resolve_mu(&mut scenario, raw.model.mu_1, raw.model.mu_2)?;
    Ok(scenario)
}

fn check_dimension(dimension: i64) -> Result<usize, ScenarioError> {
    if !(1..=1000).contains(&dimension) {
        return err(
            "model.dimension",
            format!("must be an integer from 1 to 1000, got {dimension}"),
        );
    }
    Ok(dimension as usize)
}

fn check_radii(m: &RawModel) -> Result<Radii, ScenarioError> {
    for (name, v) in [
        ("r_a", m.r_a),
        ("r_s", m.r_s),
        ("r_z", m.r_z),
        ("r_c", m.r_c),
        ("d_s", m.d_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return err(
                format!("model.{name}"),
                format!("must be a positive number, got {v}"),
            );
        }
    }
    if !(m.epsilon.is_finite() && m.epsilon >= 0.0) {
        return err(
            "model.epsilon",
            format!("must be a number >= 0, got {}", m.epsilon),
        );
    }
    if m.r_c < m.r_a {
        return err(
            "model.r_c",
            format!(
                "the collision region r_c = {} must contain the body r_a = {}",
                m.r_c, m.r_a
            ),
        );
    }
    if m.d_s < 2.0 * m.r_c {
        return err(
            "model.d_s",
            format!(
                "the safety distance d_s = {} must be at least 2 r_c = {}",
                m.d_s,
                2.0 * m.r_c
            ),
        );
    }
    if m.r_z <= m.d_s {
        return err(
            "model.r_z",
            format!(
                "r_z = {} must exceed d_s = {}, or collision avoidance never acts",
                m.r_z, m.d_s
            ),
        );
    }
    if m.r_z > m.r_s - m.epsilon {
        return err(
            "model.r_z",
            format!(
                "r_z = {} must not exceed r_s - epsilon = {} (Fig. 2: epsilon in [0, r_s - r_z])",
                m.r_z,
                m.r_s - m.epsilon
            ),
        );
    }
    for (name, v) in [("mu_1", m.mu_1), ("mu_2", m.mu_2)] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return err(
                    format!("model.{name}"),
                    format!("must be a positive number, got {v}"),
                );
            }
        }
    }
    if m.mu_1.is_some() != m.mu_2.is_some() {
        return err(
            "model.mu_2",
            "give both mu_1 and mu_2, or neither (then Remark 2 sets them)",
        );
    }
    Ok(Radii {
        r_a: m.r_a,
        r_s: m.r_s,
        r_z: m.r_z,
        r_c: m.r_c,
        d_s: m.d_s,
        epsilon: m.epsilon,
    })
}

type Parameters = (Vec<String>, Vec<Poly>, Vec<String>);

fn check_parameters(u: &RawUncertainty) -> Result<Parameters, ScenarioError> {
    let mut seen = BTreeSet::new();
    for (k, name) in u.parameters.iter().enumerate() {
        let field = format!("uncertainty.parameters[{k}]");
        let valid = name
            .chars()
            .next()
            .is_some_and(|c| c.is_alphabetic() || c == '_')
            && name.chars().all(|c| c.is_alphanumeric() || c == '_');
        if !valid {
            return err(
                field,
                format!("'{name}' is not a name (letters, digits, '_')"),
            );
        }
        if !seen.insert(name.clone()) {
            return err(field, format!("'{name}' is declared twice"));
        }
    }
    let mut constraints = Vec::new();
    for (k, text) in u.constraints.iter().enumerate() {
        let p = Poly::parse(text, &u.parameters)
            .or_else(|e| err(format!("uncertainty.constraints[{k}]"), e.to_string()))?;
        constraints.push(p);
    }
    Ok((u.parameters.clone(), constraints, u.constraints.clone()))
}

fn check_bounds(u: &RawUncertainty, r: usize) -> Result<Vec<(f64, f64)>, ScenarioError> {
    let Some(bounds) = &u.bounds else {
        return Ok(vec![(-1.0, 1.0); r]);
    };
    if bounds.len() != r {
        return err(
            "uncertainty.bounds",
            format!(
                "expected one [low, high] per parameter ({r}), got {}",
                bounds.len()
            ),
        );
    }
    bounds
        .iter()
        .enumerate()
        .map(|(k, b)| match b.as_slice() {
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => Ok((*lo, *hi)),
            _ => err(
                format!("uncertainty.bounds[{k}]"),
                format!("expected [low, high] with low < high, got {b:?}"),
            ),
        })
        .collect()
}

fn check_theta(
    u: &RawUncertainty,
    bounds: &[(f64, f64)],
    constraints: &[Poly],
    texts: &[String],
) -> Result<Vec<f64>, ScenarioError> {
    let theta = match &u.theta {
        Some(t) => t.clone(),
        None => bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect(),
    };
    match theta_problem(&theta, bounds.len(), constraints, texts) {
        Some(reason) => err("uncertainty.theta", reason),
        None => Ok(theta),
    }
}

/// Why `theta` cannot be a realised theta of `n_params` parameters in the Omega of
/// `constraints` (their `texts` name them in the message); `None` when it can. One rule for
/// the scenario file's `uncertainty.theta` and a command line's `--theta`.
pub fn theta_problem(
    theta: &[f64],
    n_params: usize,
    constraints: &[Poly],
    texts: &[String],
) -> Option<String> {
    if theta.len() != n_params {
        return Some(format!(
            "expected {n_params} values (one per parameter), got {}",
            theta.len()
        ));
    }
    if let Some(v) = theta.iter().find(|v| !v.is_finite()) {
        return Some(format!("values must be finite, got {v}"));
    }
    constraints.iter().zip(texts).find_map(|(c, text)| {
        let v = c.eval(theta);
        (v < 0.0)
            .then(|| format!("{theta:?} is outside Omega: constraint '{text}' evaluates to {v}"))
    })
}

impl Scenario {
    /// Why `theta` cannot be this scenario's realised theta (see [`theta_problem`]).
    pub fn theta_problem(&self, theta: &[f64]) -> Option<String> {
        theta_problem(
            theta,
            self.n_params(),
            &self.constraints,
            &self.constraint_texts,
        )
    }
}

fn check_vector(field: String, v: &[f64], n: usize) -> Result<Vec<f64>, ScenarioError> {
    if v.len() != n {
        return err(
            field,
            format!("expected {n} numbers (model.dimension), got {}", v.len()),
        );
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return err(field, format!("values must be finite, got {x}"));
    }
    Ok(v.to_vec())
}

fn check_agents(raw: &[RawAgent], n: usize) -> Result<Vec<AgentInit>, ScenarioError> {
    if raw.len() < 2 {
        return err(
            "agents",
            format!("need at least 2 agents, got {}", raw.len()),
        );
    }
    raw.iter()
        .enumerate()
        .map(|(k, a)| {
            let f = |name: &str| format!("agents[{k}].{name}");
            Ok(AgentInit {
                position: check_vector(f("position"), &a.position, n)?,
                velocity: check_vector(f("velocity"), &a.velocity, n)?,
                offset: check_vector(f("offset"), &a.offset, n)?,
            })
        })
        .collect()
}

/// A 1-based pair from the file, checked and turned into a 0-based (min, max).
fn check_pair(field: &str, pair: &[i64], n: usize) -> Result<(usize, usize), ScenarioError> {
    let [a, b] = pair else {
        return err(
            field,
            format!("expected two agent ids [i, j], got {pair:?}"),
        );
    };
    for id in [a, b] {
        if *id < 1 || *id > n as i64 {
            return err(field, format!("agent id {id} is out of range 1..={n}"));
        }
    }
    if a == b {
        return err(field, format!("self edge [{a}, {b}]"));
    }
    let (i, j) = ((*a - 1) as usize, (*b - 1) as usize);
    Ok((i.min(j), i.max(j)))
}

fn distance(agents: &[AgentInit], i: usize, j: usize) -> f64 {
    norm(&sub(&agents[i].position, &agents[j].position))
}

fn check_edges(
    g: &RawGraph,
    names: &[String],
    agents: &[AgentInit],
    radii: &Radii,
) -> Result<Vec<UncertainEdge>, ScenarioError> {
    let mut edges = Vec::new();
    let mut seen = BTreeSet::new();
    for (k, e) in g.edges.iter().enumerate() {
        let field = format!("graph.edges[{k}]");
        let (i, j) = check_pair(&format!("{field}.between"), &e.between, agents.len())?;
        if !seen.insert((i, j)) {
            return err(
                format!("{field}.between"),
                format!("duplicate edge [{}, {}]", i + 1, j + 1),
            );
        }
        let weight = Poly::parse(&e.weight, names)
            .or_else(|pe| err(format!("{field}.weight"), pe.to_string()))?;
        let d = distance(agents, i, j);
        if d >= radii.r_s {
            return err(
                format!("{field}.between"),
                format!(
                    "agents {} and {} are {d:.4} apart at t0, not within r_s = {}",
                    i + 1,
                    j + 1,
                    radii.r_s
                ),
            );
        }
        edges.push(UncertainEdge {
            i,
            j,
            weight,
            weight_text: e.weight.clone(),
        });
    }
    let default = match &g.default_weight {
        Some(text) => Some(
            Poly::parse(text, names).or_else(|pe| err("graph.default_weight", pe.to_string()))?,
        ),
        None => None,
    };
    for i in 0..agents.len() {
        for j in i + 1..agents.len() {
            let d = distance(agents, i, j);
            if seen.contains(&(i, j)) || d >= radii.r_s - radii.epsilon {
                continue;
            }
            match (&default, &g.default_weight) {
                (Some(w), Some(text)) => edges.push(UncertainEdge {
                    i,
                    j,
                    weight: w.clone(),
                    weight_text: text.clone(),
                }),
                _ => {
                    return err(
                        "graph.edges",
                        format!(
                            "agents {} and {} are {d:.4} apart at t0, within r_s - epsilon = {}, \
                             so they form an edge, but no weight is listed for it \
                             (list it, or set graph.default_weight)",
                            i + 1,
                            j + 1,
                            radii.r_s - radii.epsilon
                        ),
                    )
                }
            }
        }
    }
    edges.sort_by_key(|e| (e.i, e.j));
    Ok(edges)
}

fn check_formation(
    f: &RawFormation,
    edges: &[UncertainEdge],
    n: usize,
) -> Result<Vec<(usize, usize)>, ScenarioError> {
    let mut set = BTreeSet::new();
    for (k, pair) in f.edges.iter().enumerate() {
        let field = format!("formation.edges[{k}]");
        let (i, j) = check_pair(&field, pair, n)?;
        if !set.insert((i, j)) {
            return err(
                field,
                format!("duplicate formation edge [{}, {}]", i + 1, j + 1),
            );
        }
        // Assumption 2: the desired topology is contained in the initial graph.
        if !edges.iter().any(|e| (e.i, e.j) == (i, j)) {
            return err(
                field,
                format!(
                    "Assumption 2: formation edge [{}, {}] is not an edge of the initial graph",
                    i + 1,
                    j + 1
                ),
            );
        }
    }
    let list: Vec<(usize, usize)> = set.into_iter().collect();
    if let Some(isolated) = first_unreached(n, &list) {
        return err(
            "formation.edges",
            format!(
                "the formation graph must connect all agents (Theorem 2 preserves it to keep \
                 G(t) connected); agent {} is not reached from agent 1",
                isolated + 1
            ),
        );
    }
    Ok(list)
}

/// The first node not reachable from node 0, if any.
fn first_unreached(n: usize, edges: &[(usize, usize)]) -> Option<usize> {
    let mut reached = vec![false; n];
    let mut stack = vec![0];
    reached[0] = true;
    while let Some(v) = stack.pop() {
        for &(a, b) in edges {
            let other = if a == v {
                b
            } else if b == v {
                a
            } else {
                continue;
            };
            if !reached[other] {
                reached[other] = true;
                stack.push(other);
            }
        }
    }
    reached.iter().position(|r| !r)
}

/// Assumption 1 and the barrier precondition of errata item 4, on every formation pair.
fn check_formation_geometry(s: &Scenario) -> Result<(), ScenarioError> {
    let r = &s.radii;
    for &(i, j) in &s.formation_edges {
        let pair = format!("formation edge [{}, {}]", i + 1, j + 1);
        let tau = norm(&s.tau_ij(i, j));
        if tau < r.r_z || tau > r.r_s - r.epsilon {
            return err(
                "agents.offset",
                format!(
                    "Assumption 1: {pair} wants |tau_ij| = {tau:.4}, outside [r_z, r_s - epsilon] = [{}, {}]",
                    r.r_z,
                    r.r_s - r.epsilon
                ),
            );
        }
        let y0 = norm(&sub(
            &sub(&s.agents[i].position, &s.agents[i].offset),
            &sub(&s.agents[j].position, &s.agents[j].offset),
        ));
        if y0 >= r.r_s - tau {
            return err(
                "agents.position",
                format!(
                    "{pair} starts with |y_ij(t0)| = {y0:.4} >= r_s - |tau_ij| = {:.4}: the \
                     connectivity barrier (13) would not contain it (errata item 4)",
                    r.r_s - tau
                ),
            );
        }
    }
    Ok(())
}

fn check_initial_separation(s: &Scenario) -> Result<(), ScenarioError> {
    for i in 0..s.n_agents() {
        for j in i + 1..s.n_agents() {
            let d = distance(&s.agents, i, j);
            if d <= s.radii.d_s {
                return err(
                    "agents.position",
                    format!(
                        "agents {} and {} start {d:.4} apart, not beyond d_s = {}",
                        i + 1,
                        j + 1,
                        s.radii.d_s
                    ),
                );
            }
        }
    }
    Ok(())
}

/// Assumption 3 (r_s - |tau_ij| > d_s + |tau_ij| for all pairs) cannot hold for every pair
/// of a collision-free formation in general (errata item 3): report, do not refuse.
fn assumption3_warnings(s: &Scenario) -> Vec<String> {
    let limit = 0.5 * (s.radii.r_s - s.radii.d_s);
    let mut violating = 0;
    let mut worst: f64 = 0.0;
    let n = s.n_agents();
    for i in 0..n {
        for j in i + 1..n {
            let tau = norm(&s.tau_ij(i, j));
            if tau >= limit {
                violating += 1;
                worst = worst.max(tau);
            }
        }
    }
    if violating == 0 {
        return Vec::new();
    }
    vec![format!(
        "Assumption 3 (|tau_ij| < (r_s - d_s)/2 = {limit:.4}) fails for {violating} of {} pairs \
         (largest |tau_ij| = {worst:.4}); the paper's examples cannot satisfy it either \
         (errata item 3), so the run goes on",
        n * (n - 1) / 2
    )]
}

fn check_simulation(sim: &RawSimulation) -> Result<(f64, f64, usize), ScenarioError> {
    if !(sim.dt.is_finite() && sim.dt > 0.0) {
        return err(
            "simulation.dt",
            format!("must be a positive number, got {}", sim.dt),
        );
    }
    if !(sim.t_final.is_finite() && sim.t_final >= sim.dt) {
        return err(
            "simulation.t_final",
            format!("must be a number >= dt = {}, got {}", sim.dt, sim.t_final),
        );
    }
    if sim.t_final / sim.dt > 1e9 {
        return err(
            "simulation.t_final",
            "more than 1e9 steps: choose a larger dt or a shorter horizon",
        );
    }
    if sim.record_every < 1 {
        return err(
            "simulation.record_every",
            format!("must be >= 1, got {}", sim.record_every),
        );
    }
    Ok((sim.dt, sim.t_final, sim.record_every as usize))
}

fn resolve_mu(s: &mut Scenario, mu1: Option<f64>, mu2: Option<f64>) -> Result<(), ScenarioError> {
    if let (Some(m1), Some(m2)) = (mu1, mu2) {
        s.mu1 = m1;
        s.mu2 = m2;
        s.mu_source = MuSource::Given;
        return Ok(());
    }
    let mu_max = design::remark2_mu_max(s);
    if !(mu_max.is_finite() && mu_max > 0.0) {
        return err(
            "model.mu_1",
            format!("Remark 2 gives no usable mu_max ({mu_max}); set mu_1 and mu_2"),
        );
    }
    s.mu1 = design::MU_MARGIN * mu_max;
    s.mu2 = design::MU_MARGIN * mu_max;
    s.mu_source = MuSource::Remark2 { mu_max };
    Ok(())
}
