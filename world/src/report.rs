//! The one-screen report of a distributed run (`world_node report --run DIR`, printed and kept
//! as `report.txt` by `launch.sh`), from the run's machine-readable files: `processes.json`
//! (launch.sh), `summary.json` and `world_run.json` (the world), `certificate_report.json`
//! (the certifier). A missing or partial file leaves its lines out or says `n/a`; nothing in
//! them can make the report fail but an unreadable `processes.json`. [`launch_tables`] gives
//! the same files' facts as tables for `report.html` (`plot::html`).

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

pub fn read_json(path: &Path) -> Option<Value> {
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
    significant(x, 4)
}

/// `digits` significant digits, fixed or scientific by magnitude (like C's `%.{digits}g`;
/// trailing zeros of a fixed number dropped): for people; the JSON keeps full precision.
pub fn significant(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = digits.max(1);
    let exponent = x.abs().log10().floor() as i32;
    if !(-4..digits as i32).contains(&exponent) {
        return format!("{x:.prec$e}", prec = digits - 1);
    }
    let decimals = (digits as i32 - 1 - exponent).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Significant digits of the numbers in `report.html` (the JSON files keep full precision).
pub const HTML_DIGITS: usize = 5;

/// A table of `report.html`: its title, the column names (none: name-value rows), and rows
/// of cells as text.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    fn pairs(title: &str, rows: Vec<(&str, String)>) -> Table {
        Table {
            title: title.into(),
            header: Vec::new(),
            rows: rows
                .into_iter()
                .map(|(k, v)| vec![k.to_string(), v])
                .collect(),
        }
    }
}

/// The launch's files of a run folder, parsed; `None` without `processes.json` (a run of
/// `world_node simulate`).
pub struct LaunchFiles {
    pub processes: Value,
    pub summary: Option<Value>,
    pub world: Option<Value>,
    pub certificate: Option<Value>,
}

impl LaunchFiles {
    pub fn read(dir: &Path) -> Option<LaunchFiles> {
        Some(LaunchFiles {
            processes: read_json(&dir.join("processes.json"))?,
            summary: read_json(&dir.join("summary.json")),
            world: read_json(&dir.join("world_run.json")),
            certificate: read_json(&dir.join("certificate_report.json")),
        })
    }

    /// What the launch knows, as tables: the certificate and its margin, the processes with
    /// their exit codes, every restart with its cause, the commands the world rejected.
    pub fn tables(&self) -> Vec<Table> {
        let mut tables = Vec::new();
        if let Some(c) = &self.certificate {
            tables.push(certificate_table(c, self.summary.as_ref()));
        }
        tables.push(launch_table(&self.processes, self.world.as_ref()));
        tables.push(process_table(&self.processes));
        if let Some(t) = restart_table(&self.processes["restarts"]) {
            tables.push(t);
        }
        tables.push(command_table(self.summary.as_ref(), self.world.as_ref()));
        tables
    }
}

/// `x` at [`HTML_DIGITS`] significant digits, `n/a` when it is not a number.
fn html_number(v: &Value) -> String {
    v.as_f64()
        .map_or("n/a".to_string(), |x| significant(x, HTML_DIGITS))
}

fn html_vector(v: &Value) -> String {
    match v.as_array() {
        Some(items) => {
            let parts: Vec<String> = items.iter().map(html_number).collect();
            format!("[{}]", parts.join(", "))
        }
        None => "n/a".into(),
    }
}

/// What an exit code means (`formation_core::Exit`), or the signal that killed the process.
pub fn exit_meaning(code: Option<i64>) -> String {
    let Some(code) = code else {
        return "never reaped".into();
    };
    let known = i32::try_from(code)
        .ok()
        .and_then(formation_core::Exit::from_code);
    match known {
        Some(e) => e.meaning().to_string(),
        None if code > 128 => format!("killed by signal {}", code - 128),
        None => "not a code of the exit table".into(),
    }
}

fn certificate_table(c: &Value, summary: Option<&Value>) -> Table {
    let verdict = text(&c["verdict"]).to_uppercase();
    let method = format!(
        "{} ({} formulation)",
        text(&c["certified_by"]),
        text(&c["formulation"])
    );
    let bound = format!(
        "c* = {} (verified {})",
        html_number(&c["c_star"]),
        html_number(&c["c_star_verified"])
    );
    let margin = format!(
        "{} >= {} (upper bound {}, gap {})",
        text(&c["margin_quantity"]),
        html_number(&c["lambda_lower_bound"]),
        html_number(&c["lambda_upper_bound"]),
        html_number(&c["gap"])
    );
    let lambda2 = format!(
        "[{}, {}] ({})",
        html_number(&c["lambda2_lower_bound"]),
        html_number(&c["lambda2_upper_bound"]),
        text(&c["lambda2_source"])
    );
    let mut rows = vec![
        ("verdict", verdict),
        ("method", method),
        ("bound", bound),
        ("margin", margin),
        ("lambda_2 over Omega at t0", lambda2),
    ];
    if c["witness_theta"].is_array() {
        let witness = format!(
            "theta = {}, lambda_2 = {}",
            html_vector(&c["witness_theta"]),
            html_number(&c["witness_lambda"])
        );
        rows.push(("witness", witness));
    }
    if let Some(s) = summary {
        let run = format!(
            "{} at t = {} s, theta = {}",
            html_number(&s["min_algebraic_connectivity"]),
            html_number(&s["min_algebraic_connectivity_time"]),
            html_vector(&s["theta"])
        );
        rows.push(("smallest lambda_2 of the run", run));
        if s["robust_margin_min"].is_number() {
            let robust = format!(
                "{} at t = {} s",
                html_number(&s["robust_margin_min"]),
                html_number(&s["robust_margin_min_time"])
            );
            rows.push(("smallest certified margin of the run", robust));
        }
    }
    let solve = format!(
        "{} s ({}, {} iterations)",
        html_number(&c["solve_seconds"]),
        text(&c["solver_status"]),
        c["iterations"]
    );
    rows.push(("solve", solve));
    Table::pairs("Certificate", rows)
}

fn launch_table(p: &Value, world: Option<&Value>) -> Table {
    let flags: Vec<&str> = ["isolated", "hosts", "secure"]
        .into_iter()
        .filter(|k| p[*k].as_bool() == Some(true))
        .collect();
    let mut options = if flags.is_empty() {
        "none".to_string()
    } else {
        flags.join(", ")
    };
    if let Some(impair) = p["impair"].as_str().filter(|i| !i.is_empty()) {
        let _ = write!(options, "; impair {impair}");
    }
    let code = p["exit_code"].as_i64();
    let mut rows = vec![
        ("mode", text(&p["mode"])),
        (
            "agents, processes",
            format!("{}, {}", p["agents"], p["processes"]),
        ),
        ("options", options),
        (
            "wall time",
            format!("{} s", html_number(&p["wall_seconds"])),
        ),
        (
            "launch exit code",
            format!("{} ({})", p["exit_code"], exit_meaning(code)),
        ),
    ];
    if let Some(w) = world {
        let speed = format!(
            "{} steps/s over {} s of stepping",
            html_number(&w["steps_per_second"]),
            html_number(&w["run_wall_seconds"])
        );
        rows.push(("world", speed));
        if let Some(step) = w["resumed_at_step"].as_u64() {
            let resumed = format!("incarnation {} resumed at step {step}", w["incarnation"]);
            rows.push(("world restarts", resumed));
        }
    }
    Table::pairs("Launch", rows)
}

/// One row per process in start order (exit code, its meaning, restarts); consecutive agents
/// that ended alike without a restart share a row.
fn process_table(p: &Value) -> Table {
    let empty = serde_json::Map::new();
    let mut codes: Vec<(&String, Option<i64>)> = p["exit_codes"]
        .as_object()
        .unwrap_or(&empty)
        .iter()
        .map(|(name, code)| (name, code.as_i64()))
        .collect();
    // The parsed object is sorted by name: the certifier and the world first (as launched),
    // then the agents by id.
    codes.sort_by_key(|(name, _)| launch_order(name));
    let restarts = |name: &str| {
        p["restarts"]
            .as_array()
            .map_or(0, |l| l.iter().filter(|r| r["name"] == name).count())
    };
    let alike = |k: usize, code| {
        codes[k].0.starts_with("agent_") && codes[k].1 == code && restarts(codes[k].0) == 0
    };
    let mut rows = Vec::new();
    let mut k = 0;
    while k < codes.len() {
        let (name, code) = codes[k];
        let mut end = k + 1;
        if alike(k, code) {
            while end < codes.len() && alike(end, code) {
                end += 1;
            }
        }
        let label = match end - k {
            1 => name.clone(),
            count => format!("{name} to {} ({count})", codes[end - 1].0),
        };
        rows.push(process_row(label, code, restarts(name)));
        k = end;
    }
    Table {
        title: "Processes".into(),
        header: ["process", "exit code", "meaning", "restarts"]
            .map(String::from)
            .into(),
        rows,
    }
}

/// Sort key of a process name: certifier, world, other processes, then agent_1, agent_2, ...
fn launch_order(name: &str) -> (u8, u64, String) {
    match name {
        "certifier" => (0, 0, String::new()),
        "world" => (1, 0, String::new()),
        _ => match name
            .strip_prefix("agent_")
            .and_then(|id| id.parse::<u64>().ok())
        {
            Some(id) => (3, id, String::new()),
            None => (2, 0, name.to_string()),
        },
    }
}

fn process_row(name: String, code: Option<i64>, restarts: usize) -> Vec<String> {
    let shown = code.map_or("none".to_string(), |c| c.to_string());
    let meaning = if code == Some(0) {
        "ok".to_string()
    } else {
        exit_meaning(code)
    };
    vec![name, shown, meaning, restarts.to_string()]
}

/// Every restart launch.sh made: the process, the exit code of the incarnation that ended,
/// when (since the launch) and why (`crashed`, or `frozen`: the watchdog killed it).
fn restart_table(restarts: &Value) -> Option<Table> {
    let list = restarts.as_array().filter(|l| !l.is_empty())?;
    let rows = list
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let code = r["exit_code"].as_i64();
            let cause = r["cause"].as_str().unwrap_or("n/a");
            vec![
                (k + 1).to_string(),
                text(&r["name"]),
                format!("{} ({})", r["exit_code"], exit_meaning(code)),
                html_number(&r["at_seconds"]),
                cause.to_string(),
            ]
        })
        .collect();
    Some(Table {
        title: format!("Restarts ({})", list.len()),
        header: ["#", "process", "exit code", "at (s)", "cause"]
            .map(String::from)
            .into(),
        rows,
    })
}

/// The commands the world rejected, per agent and reason (summary.json), and in real time
/// what the world did with late commands (world_run.json `realtime`, summary.json
/// `braked_steps`).
fn command_table(summary: Option<&Value>, world: Option<&Value>) -> Table {
    let mut rows: Vec<Vec<String>> = Vec::new();
    let rejected = summary.and_then(|s| s["rejected_commands"].as_object());
    for (agent, reasons) in rejected.into_iter().flatten() {
        for (reason, count) in reasons.as_object().into_iter().flatten() {
            rows.push(vec![
                agent.clone(),
                format!("rejected: {reason}"),
                count.to_string(),
            ]);
        }
    }
    if rows.is_empty() {
        let none = if rejected.is_some() { "0" } else { "n/a" };
        rows.push(vec!["all".into(), "rejected".into(), none.into()]);
    }
    let braked = summary.and_then(|s| s["braked_steps"].as_object());
    for (agent, steps) in braked.into_iter().flatten() {
        rows.push(vec![
            agent.clone(),
            "steps braked (command overdue)".into(),
            steps.to_string(),
        ]);
    }
    if let Some(rt) = world.map(|w| &w["realtime"]).filter(|r| r.is_object()) {
        for (key, what) in [
            (
                "stale_agent_steps",
                "agent-steps on a command older than the step",
            ),
            ("late_steps", "steps behind real time"),
            ("stalls", "stalls"),
            ("skipped_seconds", "seconds skipped"),
        ] {
            rows.push(vec!["all".into(), what.into(), html_number(&rt[key])]);
        }
    }
    Table {
        title: "Commands".into(),
        header: ["agent", "what", "count"].map(String::from).into(),
        rows,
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
        assert_eq!(significant(0.00000000000004568942077156486, 4), "4.569e-14");
        assert_eq!(significant(3.444_123_456, 6), "3.44412");
        assert_eq!(significant(60.0, 4), "60");
        assert_eq!(significant(f64::NAN, 4), "NaN");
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
