//! The one-screen report of a distributed run (`world_node report --run DIR`, printed and kept
//! as `report.txt` by `launch.sh`), from the run's machine-readable files: `processes.json`
//! (launch.sh), `summary.json` and `world_run.json` (the world), `certificate_report.json`
//! (the certifier). A missing or partial file leaves its lines out or says `n/a`; nothing in
//! them can make the report fail but an unreadable `processes.json`.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

/// The report of the run in `dir`.
pub fn run_report(dir: &Path) -> Result<String, String> {
    let procs = read_json(&dir.join("processes.json"))
        .ok_or_else(|| format!("--run: no readable processes.json in {}", dir.display()))?;
    let summary = read_json(&dir.join("summary.json"));
    let world = read_json(&dir.join("world_run.json"));
    let cert = read_json(&dir.join("certificate_report.json"));
    Ok(render(
        &dir.display().to_string(),
        &procs,
        summary.as_ref(),
        world.as_ref(),
        cert.as_ref(),
    ))
}

fn read_json(path: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// The report text from the parsed files (`dir` names the run folder in the last line).
pub fn render(
    dir: &str,
    procs: &Value,
    summary: Option<&Value>,
    world: Option<&Value>,
    cert: Option<&Value>,
) -> String {
    let mut out = String::new();
    let isolated = if procs["isolated"].as_bool() == Some(true) {
        ", isolated"
    } else {
        ""
    };
    line(
        &mut out,
        format!(
            "formation run: {} agents, {} processes, mode {}{isolated}",
            procs["agents"],
            procs["processes"],
            text(&procs["mode"])
        ),
    );
    if let Some(c) = cert {
        certificate_lines(&mut out, c);
    }
    match summary {
        Some(s) => summary_lines(&mut out, s),
        None => no_summary_line(&mut out, &procs["exit_codes"]["world"]),
    }
    if let Some(w) = world {
        line(
            &mut out,
            format!(
                "  speed           {} steps/s over {} s of stepping",
                fixed(&w["steps_per_second"], 0),
                fixed(&w["run_wall_seconds"], 2)
            ),
        );
    }
    line(
        &mut out,
        format!(
            "  wall time       {} s (start to last exit)",
            fixed(&procs["wall_seconds"], 2)
        ),
    );
    exit_code_line(&mut out, &procs["exit_codes"]);
    restarts_line(&mut out, &procs["restarts"]);
    line(
        &mut out,
        format!("  files           {dir}/summary.json, trajectory.csv, logs/, report.txt"),
    );
    out
}

fn certificate_lines(out: &mut String, c: &Value) {
    let mut l = format!(
        "  certificate     {}",
        c["verdict"].as_str().unwrap_or("?").to_uppercase()
    );
    if let Some(c_star) = c["c_star"].as_f64() {
        let _ = write!(l, " (c* = {}", general(c_star));
        if let Some(lb) = c["lambda_lower_bound"].as_f64() {
            let _ = write!(l, ", lambda lower bound {}", general(lb));
        }
        l.push(')');
    }
    line(out, l);
    if c["certified"].as_bool() != Some(true) && c["witness_theta"].is_array() {
        line(
            out,
            format!(
                "  witness theta   {} (lambda_2 = {})",
                c["witness_theta"], c["witness_lambda"]
            ),
        );
    }
}

fn summary_lines(out: &mut String, s: &Value) {
    let yn = |v: &Value, want: bool| match v.as_bool() {
        Some(b) if b == want => "yes",
        Some(_) => "NO",
        None => "n/a",
    };
    line(
        out,
        format!(
            "  steps           {} of dt = {} to t = {}",
            s["steps"],
            s["dt"],
            fixed(&s["t_final"], 3)
        ),
    );
    if let Some(reason) = s["stop_reason"].as_str().filter(|r| !r.is_empty()) {
        line(out, format!("  STOPPED         {reason}"));
    }
    if let Some(violation) = serde_json::from_value::<crate::Summary>(s.clone())
        .ok()
        .and_then(|summary| summary.violation())
    {
        line(out, format!("  VIOLATED        {violation}"));
    }
    if let Some(rejected) = s["rejected_commands"].as_object().filter(|m| !m.is_empty()) {
        let items: Vec<String> = rejected
            .iter()
            .map(|(agent, reasons)| {
                let by_reason: Vec<String> = reasons
                    .as_object()
                    .into_iter()
                    .flatten()
                    .map(|(r, c)| format!("{c} {r}"))
                    .collect();
                format!("{agent}: {}", by_reason.join(", "))
            })
            .collect();
        line(out, format!("  REJECTED        {}", items.join("; ")));
    }
    line(
        out,
        format!(
            "  no collision    {} (min distance {}, d_s = {})",
            yn(&s["collision"], false),
            fixed(&s["min_distance"], 4),
            s["d_s"]
        ),
    );
    line(
        out,
        format!("  connected       {}", yn(&s["connected_throughout"], true)),
    );
    line(
        out,
        format!(
            "  formation kept  {}; final formation error {}",
            yn(&s["formation_edges_kept"], true),
            scientific(&s["final_formation_error"], 3)
        ),
    );
    line(
        out,
        format!("  max |u_i|       {}", fixed(&s["max_input_norm"], 4)),
    );
}

/// Every crash and restart launch.sh made, with the crash's exit code and time.
fn restarts_line(out: &mut String, restarts: &Value) {
    let Some(list) = restarts.as_array().filter(|l| !l.is_empty()) else {
        return;
    };
    let items: Vec<String> = list
        .iter()
        .map(|r| {
            format!(
                "{} (exit {} at {} s)",
                r["name"].as_str().unwrap_or("?"),
                r["exit_code"],
                fixed(&r["at_seconds"], 3)
            )
        })
        .collect();
    line(out, format!("  restarts        {}", items.join(", ")));
}

/// Without summary.json the world did not end its run: say how it ended.
fn no_summary_line(out: &mut String, world: &Value) {
    let how = match world.as_i64() {
        Some(code) if code > 128 => {
            format!("was killed by signal {} (exit {code})", code - 128)
        }
        Some(code) => format!("ended with exit {code}"),
        None => "never ended".to_string(),
    };
    line(
        out,
        format!(
            "  NO SUMMARY      the world {how} before writing summary.json; trajectory.csv \
             holds whole rows up to its last step"
        ),
    );
}

fn exit_code_line(out: &mut String, codes: &Value) {
    let empty = serde_json::Map::new();
    let codes = codes.as_object().unwrap_or(&empty);
    let agents: Vec<&Value> = codes
        .iter()
        .filter(|(k, _)| k.starts_with("agent_"))
        .map(|(_, v)| v)
        .collect();
    let agents_ok = agents.iter().filter(|v| v.as_i64() == Some(0)).count();
    let non_zero: Vec<String> = codes
        .iter()
        .filter(|(_, v)| v.as_i64() != Some(0))
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    let get = |k: &str| codes.get(k).map_or("none".to_string(), Value::to_string);
    let mut l = format!(
        "  exit codes      world {}, certifier {}, agents: {agents_ok} of {} started exit 0",
        get("world"),
        get("certifier"),
        agents.len()
    );
    if !non_zero.is_empty() {
        let _ = write!(l, "; non-zero: {}", non_zero.join(", "));
    }
    line(out, l);
}

fn line(out: &mut String, l: String) {
    out.push_str(&l);
    out.push('\n');
}

fn text(v: &Value) -> String {
    v.as_str().map_or_else(|| v.to_string(), str::to_string)
}

/// `x` with `decimals` decimals, or `n/a` when it is not a number (null: not finite).
fn fixed(v: &Value, decimals: usize) -> String {
    v.as_f64()
        .map_or("n/a".to_string(), |x| format!("{x:.decimals$}"))
}

fn scientific(v: &Value, decimals: usize) -> String {
    v.as_f64()
        .map_or("n/a".to_string(), |x| format!("{x:.decimals$e}"))
}

/// Four significant digits, fixed or scientific by magnitude (like C's `%.4g`).
fn general(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let exponent = x.abs().log10().floor() as i32;
    if !(-4..4).contains(&exponent) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - exponent).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn procs() -> Value {
        json!({
            "processes": 8, "agents": 6, "mode": "lockstep", "isolated": true,
            "wall_seconds": 9.5, "exit_code": 0,
            "exit_codes": {"certifier": 0, "world": 0, "agent_1": 0, "agent_2": 5}
        })
    }

    #[test]
    fn general_has_four_significant_digits() {
        assert_eq!(general(0.2439), "0.2439");
        assert_eq!(general(0.45308974), "0.4531");
        assert_eq!(general(2725.0), "2725");
        assert_eq!(general(-0.0021), "-0.0021");
        assert_eq!(general(9.2e6), "9.200e6");
        assert_eq!(general(1.0), "1");
    }

    #[test]
    fn full_report() {
        let summary = json!({
            "steps": 6000, "dt": 0.01, "t_final": 60.0, "stop_reason": null,
            "collision": false, "min_distance": 3.444, "d_s": 1.875,
            "connected_throughout": true, "formation_edges_kept": true,
            "final_formation_error": 4.6e-14, "max_input_norm": 12.5
        });
        let world = json!({"steps_per_second": 700.4, "run_wall_seconds": 8.57});
        let cert = json!({"verdict": "certified", "certified": true, "c_star": 0.2439,
                          "lambda_lower_bound": 0.4530897, "witness_theta": null});
        let r = render("out/x", &procs(), Some(&summary), Some(&world), Some(&cert));
        let want = "\
formation run: 6 agents, 8 processes, mode lockstep, isolated
  certificate     CERTIFIED (c* = 0.2439, lambda lower bound 0.4531)
  steps           6000 of dt = 0.01 to t = 60.000
  no collision    yes (min distance 3.4440, d_s = 1.875)
  connected       yes
  formation kept  yes; final formation error 4.600e-14
  max |u_i|       12.5000
  speed           700 steps/s over 8.57 s of stepping
  wall time       9.50 s (start to last exit)
  exit codes      world 0, certifier 0, agents: 1 of 2 started exit 0; non-zero: agent_2 5
  files           out/x/summary.json, trajectory.csv, logs/, report.txt
";
        assert_eq!(r, want);
    }

    #[test]
    fn refusal_names_the_witness_and_null_metrics_do_not_break_it() {
        let cert = json!({"verdict": "refuted", "certified": false, "c_star": -0.0021,
                          "lambda_lower_bound": null, "witness_theta": [-0.906, -0.424],
                          "witness_lambda": -2.5711});
        // A run stopped on a non-finite input leaves null metrics (JSON has no NaN).
        let summary = json!({"steps": 3, "dt": 0.01, "t_final": 0.03,
                             "stop_reason": "agent 1: u is not finite", "collision": null,
                             "min_distance": null, "d_s": 1.875, "connected_throughout": null,
                             "formation_edges_kept": null, "final_formation_error": null,
                             "max_input_norm": null});
        let r = render("d", &procs(), Some(&summary), None, Some(&cert));
        assert!(
            r.contains("  certificate     REFUTED (c* = -0.0021)\n"),
            "{r}"
        );
        assert!(
            r.contains("  witness theta   [-0.906,-0.424] (lambda_2 = -2.5711)\n"),
            "{r}"
        );
        assert!(
            r.contains("  STOPPED         agent 1: u is not finite\n"),
            "{r}"
        );
        assert!(
            r.contains("  no collision    n/a (min distance n/a, d_s = 1.875)\n"),
            "{r}"
        );
        assert!(!r.contains("speed"), "{r}");
    }

    #[test]
    fn rejected_commands_are_listed_per_agent_and_reason() {
        let summary = json!({"steps": 10, "dt": 0.01, "t_final": 0.1, "d_s": 1.875,
                             "rejected_commands": {"agent_1": {"non_finite": 2, "too_large": 1},
                                                   "agent_3": {"wrong_id": 4}}});
        let r = render("d", &procs(), Some(&summary), None, None);
        assert!(
            r.contains(
                "  REJECTED        agent_1: 2 non_finite, 1 too_large; agent_3: 4 wrong_id\n"
            ),
            "{r}"
        );
        let clean = json!({"steps": 10, "dt": 0.01, "t_final": 0.1, "rejected_commands": {}});
        assert!(!render("d", &procs(), Some(&clean), None, None).contains("REJECTED"));
    }

    #[test]
    fn restarts_are_listed_with_their_exit_code_and_time() {
        let mut p = procs();
        p["restarts"] = json!([{"name": "agent_3", "exit_code": 137, "at_seconds": 2.5},
                               {"name": "certifier", "exit_code": 1, "at_seconds": 0.25}]);
        let r = render("d", &p, None, None, None);
        assert!(
            r.contains(
                "  restarts        agent_3 (exit 137 at 2.500 s), certifier (exit 1 at 0.250 s)\n"
            ),
            "{r}"
        );
        assert!(!render("d", &procs(), None, None, None).contains("restarts"));
    }

    #[test]
    fn a_world_killed_before_its_summary_is_named() {
        let mut p = procs();
        p["exit_codes"]["world"] = json!(137);
        let r = render("d", &p, None, None, None);
        assert!(
            r.contains("  NO SUMMARY      the world was killed by signal 9 (exit 137) before"),
            "{r}"
        );
    }

    #[test]
    fn only_processes_json_is_required() {
        let dir = std::env::temp_dir().join(format!("report_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(run_report(&dir).unwrap_err().contains("processes.json"));
        std::fs::write(dir.join("processes.json"), procs().to_string()).unwrap();
        std::fs::write(dir.join("summary.json"), "{ not json").unwrap();
        let r = run_report(&dir).unwrap();
        assert!(r.starts_with("formation run: 6 agents"), "{r}");
        assert!(!r.contains("no collision"), "{r}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
