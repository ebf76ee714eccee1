//! Malformed scenarios: each is refused with an error that names the field and the reason.
//! Every case edits the shipped `example2.toml` in one place.

use formation_core::Scenario;

const BASE: &str = include_str!("../../scenarios/example2.toml");

/// (what is wrong, text to replace, replacement, expected field, expected reason fragment)
#[rustfmt::skip]
const CASES: &[(&str, &str, &str, &str, &str)] = &[
    ("TOML syntax", "r_s = 8.0", "r_s = = 8.0", "line 20, column 7", "extra `=`"),
    ("unknown key", "r_z = 2.5", "r_zz = 2.5", "scenario", "unknown field `r_zz`"),
    ("missing section", "[formation]\nedges", "[formationx]\nedges", "scenario", "unknown field `formationx`"),
    ("dimension zero", "dimension = 2", "dimension = 0", "model.dimension", "from 1 to 1000"),
    ("negative radius", "r_s = 8.0", "r_s = -8.0", "model.r_s", "positive"),
    ("r_z beyond r_s - epsilon", "epsilon = 0.1", "epsilon = 6.0", "model.r_z", "r_s - epsilon"),
    ("d_s below 2 r_c", "d_s = 1.875", "d_s = 1.0", "model.d_s", "at least 2 r_c"),
    ("only one mu", "epsilon = 0.1", "epsilon = 0.1\nmu_1 = 100.0", "model.mu_2", "both"),
    ("unknown parameter", "\"4 + t1\"", "\"4 + t3\"", "graph.edges[1].weight", "unknown parameter 't3'"),
    ("weight syntax", "\"4 + t1\"", "\"4 + * t1\"", "graph.edges[1].weight", "column 5"),
    ("duplicate edge", "between = [5, 6]", "between = [4, 3]", "graph.edges[4].between", "duplicate edge [3, 4]"),
    ("self edge", "between = [5, 6]", "between = [6, 6]", "graph.edges[4].between", "self edge"),
    ("id out of range", "between = [5, 6]", "between = [5, 7]", "graph.edges[4].between", "out of range 1..=6"),
    ("edge not in range", "between = [5, 6], weight = \"2\"", "between = [5, 6], weight = \"2\" },\n  { between = [1, 3], weight = \"1\"", "graph.edges[5].between", "not within r_s"),
    ("unlisted pair in range", "  { between = [5, 6], weight = \"2\" },\n", "", "graph.edges", "agents 5 and 6"),
    ("wrong dimension", "position = [6.0, 3.0]", "position = [6.0, 3.0, 1.0]", "agents[1].position", "expected 2 numbers"),
    ("Assumption 2", "[5, 6]]", "[5, 6], [1, 3]]", "formation.edges[5]", "Assumption 2"),
    ("formation not connected", ", [5, 6]]", "]", "formation.edges", "agent 6 is not reached"),
    ("Assumption 1", "offset = [3.5, 0.0]", "offset = [2.5, 3.0]", "agents.offset", "Assumption 1"),
    ("errata item 4", "position = [3.8, -5.86]", "position = [3.8, -5.0]", "agents.position", "errata item 4"),
    ("collision at t0", "position = [-6.0, -10.0]", "position = [-6.0, -5.2]", "agents[4].position", "apart, closer than d_s = 1.875"),
    ("two agents on one spot", "position = [11.0, -1.0]", "position = [0.0, 0.0]", "agents[0].position", "agents 1 and 3 start at the same position [0.0, 0.0]"),
    ("on one spot with an edge", "position = [-6.0, -10.0]", "position = [-5.0, -4.0]", "agents[4].position", "agents 5 and 6 start at the same position"),
    ("theta outside Omega", "theta = [0.5, 0.3]", "theta = [0.9, 0.9]", "uncertainty.theta", "outside Omega"),
    ("theta length", "theta = [0.5, 0.3]", "theta = [0.5]", "uncertainty.theta", "expected 2 values"),
    ("bounds", "bounds = [[-1, 1], [-1, 1]]", "bounds = [[1, -1], [-1, 1]]", "uncertainty.bounds[0]", "low < high"),
    ("duplicate parameter", "parameters = [\"t1\", \"t2\"]", "parameters = [\"t1\", \"t1\"]", "uncertainty.parameters[1]", "declared twice"),
    ("constraint syntax", "\"1 - t1^2 - t2^2\"", "\"1 - t1^^2\"", "uncertainty.constraints[0]", "exponent"),
    ("dt zero", "dt = 0.01", "dt = 0.0", "simulation.dt", "positive"),
    ("horizon below dt", "t_final = 60.0", "t_final = 0.001", "simulation.t_final", ">= dt"),
    ("u_max", "\nepsilon = 0.1", "\nu_max = -1.0\nepsilon = 0.1", "model.u_max", "positive"),
    ("too many steps", "t_final = 60.0", "t_final = 2e7", "simulation.t_final", "more than 1e9 steps"),
    ("record_every zero", "t_final = 60.0", "t_final = 60.0\nrecord_every = 0", "simulation.record_every", ">= 1"),
    ("empty name", "name = \"example2\"", "name = \" \"", "name", "must not be empty"),
];

#[test]
fn the_base_scenario_is_valid() {
    let s = Scenario::from_toml_str(BASE).expect("example2.toml must load");
    assert_eq!(s.n_agents(), 6);
}

#[test]
fn every_malformed_scenario_names_its_field_and_reason() {
    assert!(CASES.len() >= 15);
    for (what, from, to, field, reason) in CASES {
        assert!(
            BASE.contains(from),
            "{what}: the base scenario has no '{from}'"
        );
        let text = BASE.replacen(from, to, 1);
        let error = match Scenario::from_toml_str(&text) {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => e,
        };
        let shown = error.to_string();
        assert!(
            error.field.contains(field),
            "{what}: field '{}' (wanted '{field}'): {shown}",
            error.field
        );
        assert!(shown.contains(reason), "{what}: '{shown}' lacks '{reason}'");
    }
}

#[test]
fn a_missing_file_is_an_error_naming_the_path() {
    let e = Scenario::load(std::path::Path::new("/nonexistent/x.toml")).unwrap_err();
    assert!(e.field.contains("/nonexistent/x.toml"));
    assert!(e.reason.contains("cannot read"));
}

#[test]
fn weights_that_would_exhaust_the_tools_are_refused_with_the_field_and_the_limit() {
    let deep = format!("{}3 + 2*t1{}", "(".repeat(100_000), ")".repeat(100_000));
    let huge = "((1 + t1 + t2)^64)^64".to_string();
    for (weight, reason) in [(deep, "nested deeper than 200"), (huge, "degree 4096")] {
        let text = BASE.replacen("\"3 + 2*t1\"", &format!("\"{weight}\""), 1);
        let e = Scenario::from_toml_str(&text).expect_err("refused");
        assert_eq!(e.field, "graph.edges[0].weight", "{e}");
        assert!(e.reason.contains(reason), "{e}");
    }
}
