//! From the raw file to a validated [`Scenario`]: every rule of the format, each error naming
//! its field.

use std::collections::BTreeSet;

use super::design;
use super::raw::*;
use super::types::*;
use crate::poly::Poly;
use crate::vector::{close_pairs, distance, norm, sub};

pub(super) fn build(raw: RawScenario) -> Result<Scenario, ScenarioError> {
    if raw.name.trim().is_empty() {
        return err("name", "must not be empty");
    }
    let dimension = check_dimension(raw.model.dimension)?;
    let radii = check_radii(&raw.model)?;
    // All the scenario's polynomials share one expansion budget (poly::MAX_EXPANSION).
    let mut budget = crate::poly::MAX_EXPANSION;
    let (parameters, constraints, constraint_texts) =
        check_parameters(&raw.uncertainty, &mut budget)?;
    let bounds = check_bounds(&raw.uncertainty, parameters.len())?;
    let (constraints, constraint_texts) =
        box_if_unconstrained(constraints, constraint_texts, &parameters, &bounds)?;
    let theta = check_theta(
        &raw.uncertainty,
        &bounds,
        (&parameters, &constraints, &constraint_texts),
    )?;
    let agents = check_agents(&raw.agents, dimension)?;
    // Every pair closer than r_s at t0 (d_s < r_z <= r_s - epsilon, so this holds all the
    // pairs the edge and separation rules look at), without comparing all pairs.
    let positions: Vec<&[f64]> = agents.iter().map(|a| a.position.as_slice()).collect();
    let close = close_pairs(&positions, radii.r_s);
    // Before any edge rule: two agents on one spot are an overlap, not a missing weight.
    check_initial_separation(&agents, &radii, &close)?;
    let edges = check_edges(
        &raw.graph,
        &parameters,
        &agents,
        &radii,
        &close,
        &mut budget,
    )?;
    let formation_edges = check_formation(&raw.formation, &edges, agents.len())?;
    let (dt, t_final, record_every) = check_simulation(&raw.simulation)?;

    let mut scenario = Scenario {
        name: raw.name,
        description: raw.description,
        dimension,
        radii,
        mu1: 0.0,
        mu2: 0.0,
        u_max: check_u_max(raw.model.u_max)?,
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
        digest: String::new(),
    };
    check_formation_geometry(&scenario)?;
    scenario.warnings = assumption3_warnings(&scenario);
    design::resolve_mu(&mut scenario, raw.model.mu_1, raw.model.mu_2)?;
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

fn check_u_max(u_max: Option<f64>) -> Result<Option<f64>, ScenarioError> {
    match u_max {
        Some(u) if !(u.is_finite() && u > 0.0) => {
            err("model.u_max", format!("must be a positive number, got {u}"))
        }
        u => Ok(u),
    }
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

fn check_parameters(u: &RawUncertainty, budget: &mut u64) -> Result<Parameters, ScenarioError> {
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
        let p = Poly::parse_within(text, &u.parameters, budget)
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

/// With no constraint, Omega is the box `bounds` (else Omega would be all of R^r, which no
/// certificate can cover and where the witness search walked off to theta = (-254, -153)):
/// each parameter t in [lo, hi] gets the constraint (hi - t) * (t - lo) >= 0 (eq. 3), a
/// quadratic, so that the certificate's constant multipliers can use it.
fn box_if_unconstrained(
    constraints: Vec<Poly>,
    texts: Vec<String>,
    parameters: &[String],
    bounds: &[(f64, f64)],
) -> Result<(Vec<Poly>, Vec<String>), ScenarioError> {
    if !constraints.is_empty() {
        return Ok((constraints, texts));
    }
    let mut polys = Vec::new();
    let mut out = Vec::new();
    for (name, &(lo, hi)) in parameters.iter().zip(bounds) {
        let text = format!("({hi} - {name})*({name} - ({lo}))");
        let p =
            Poly::parse(&text, parameters).or_else(|e| err("uncertainty.bounds", e.to_string()))?;
        polys.push(p);
        out.push(text);
    }
    Ok((polys, out))
}

fn check_theta(
    u: &RawUncertainty,
    bounds: &[(f64, f64)],
    omega: (&[String], &[Poly], &[String]),
) -> Result<Vec<f64>, ScenarioError> {
    let theta = match &u.theta {
        Some(t) => t.clone(),
        None => bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect(),
    };
    match theta_problem(&theta, bounds.len(), omega) {
        Some(reason) => err("uncertainty.theta", reason),
        None => Ok(theta),
    }
}

/// Why `theta` cannot be a realised theta of `n_params` parameters in Omega (`names` the
/// parameters, `constraints` and their `texts`); `None` when it can. One rule for the
/// scenario file's `uncertainty.theta` and a command line's `--theta`.
///
/// Membership is decided in exact arithmetic on the texts (module `exact`): in `f64` the
/// expanded constraint of a narrow Omega far from 0 cancels (a box [47.98, 47.98 + 1.6e-9]
/// written (hi - t)(t - lo) evaluates to a negative number at its own midpoint), which refused
/// valid scenarios, and a theta just outside Omega could pass.
pub fn theta_problem(
    theta: &[f64],
    n_params: usize,
    (names, constraints, texts): (&[String], &[Poly], &[String]),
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
    let outside = |text: &str, value: String| {
        format!("{theta:?} is outside Omega: constraint '{text}' evaluates to {value}")
    };
    constraints.iter().zip(texts).find_map(|(c, text)| {
        match crate::exact::value_at(text, names, theta) {
            Ok(v) => crate::exact::negative(&v).then(|| outside(text, crate::exact::show(&v))),
            // A text beyond the exact parser's limits: its f64 value decides.
            Err(_) => {
                let v = c.eval(theta);
                (v < 0.0).then(|| outside(text, v.to_string()))
            }
        }
    })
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

/// `close`: the pairs closer than r_s at t0, as [`close_pairs`] gives them.
fn check_edges(
    g: &RawGraph,
    names: &[String],
    agents: &[AgentInit],
    radii: &Radii,
    close: &[(usize, usize, f64)],
    budget: &mut u64,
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
        let weight = Poly::parse_within(&e.weight, names, budget)
            .or_else(|pe| err(format!("{field}.weight"), pe.to_string()))?;
        let d = distance(&agents[i].position, &agents[j].position);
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
            Poly::parse_within(text, names, budget)
                .or_else(|pe| err("graph.default_weight", pe.to_string()))?,
        ),
        None => None,
    };
    for &(i, j, d) in close {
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
        if edges.binary_search_by_key(&(i, j), |e| (e.i, e.j)).is_err() {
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
    let mut neighbours = vec![Vec::new(); n];
    for &(a, b) in edges {
        neighbours[a].push(b);
        neighbours[b].push(a);
    }
    let mut reached = vec![false; n];
    let mut stack = vec![0];
    reached[0] = true;
    while let Some(v) = stack.pop() {
        for &other in &neighbours[v] {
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

/// `close`: the pairs closer than r_s at t0 (d_s < r_s), in (i, j) order. The first pair
/// at d_s or closer is refused, named by its first agent's field (`agents[i].position`).
fn check_initial_separation(
    agents: &[AgentInit],
    radii: &Radii,
    close: &[(usize, usize, f64)],
) -> Result<(), ScenarioError> {
    let Some(&(i, j, d)) = close.iter().find(|&&(_, _, d)| d <= radii.d_s) else {
        return Ok(());
    };
    let field = format!("agents[{i}].position");
    let (a, b) = (i + 1, j + 1);
    if d == 0.0 {
        let at = &agents[i].position;
        return err(
            field,
            format!(
                "agents {a} and {b} start at the same position {at:?}; agents must start \
                 more than d_s = {} apart",
                radii.d_s
            ),
        );
    }
    err(
        field,
        format!(
            "agents {a} and {b} start {d:.4} apart, closer than d_s = {}",
            radii.d_s
        ),
    )
}

/// Assumption 3 (r_s - |tau_ij| > d_s + |tau_ij| for all pairs) cannot hold for every pair
/// of a collision-free formation in general (errata item 3): report, do not refuse.
fn assumption3_warnings(s: &Scenario) -> Vec<String> {
    let limit = 0.5 * (s.radii.r_s - s.radii.d_s);
    let mut violating = 0;
    let mut worst: f64 = 0.0;
    let n = s.n_agents();
    // All pairs, as the assumption is stated (counted, with the largest |tau_ij|), but
    // without allocating.
    for i in 0..n {
        for j in i + 1..n {
            let tau = distance(&s.agents[i].offset, &s.agents[j].offset);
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

/// The most steps one run may take (t_final / dt): a bound on the run's length and its files.
pub const MAX_STEPS: f64 = 1e9;

/// Why (dt, t_final) cannot be a run's step and horizon, naming which is wrong (`Err` is
/// (`"dt"` or `"t_final"`, reason)); one rule for the scenario file and `--dt`/`--t-final`.
pub fn horizon_problem(dt: f64, t_final: f64) -> Result<(), (&'static str, String)> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(("dt", format!("must be a positive number, got {dt}")));
    }
    if !(t_final.is_finite() && t_final >= dt) {
        return Err((
            "t_final",
            format!("must be a number >= dt = {dt}, got {t_final}"),
        ));
    }
    if t_final / dt > MAX_STEPS {
        return Err((
            "t_final",
            format!("more than {MAX_STEPS:e} steps of dt = {dt}: choose a larger dt or a shorter horizon"),
        ));
    }
    Ok(())
}

fn check_simulation(sim: &RawSimulation) -> Result<(f64, f64, Option<usize>), ScenarioError> {
    if let Err((which, reason)) = horizon_problem(sim.dt, sim.t_final) {
        return err(format!("simulation.{which}"), reason);
    }
    match sim.record_every {
        Some(k) if k < 1 => err("simulation.record_every", format!("must be >= 1, got {k}")),
        k => Ok((sim.dt, sim.t_final, k.map(|k| k as usize))),
    }
}
