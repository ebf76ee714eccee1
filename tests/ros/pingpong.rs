//! The transport benchmark's `pingpong` (launch_scripts/bench_runtime.sh, issue 11): two
//! processes in a namespace of their own exchange rounds and `ping` prints the round trips.

use std::time::Duration;

use crate::common::*;

#[test]
fn pingpong_times_every_round() {
    let p = bin("pingpong");
    let script = format!(
        "'{p}' pong & pong=$!; '{p}' ping --rounds 50 --warmup 5 || exit; wait $pong",
        p = p.display()
    );
    let o = in_netns(&script, Duration::from_secs(120));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{o:?}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    assert_eq!(v["rounds"], 50, "{out}");
    let (median, p99) = (
        v["median_us"].as_f64().unwrap(),
        v["p99_us"].as_f64().unwrap(),
    );
    assert!(0.0 < median && median <= p99, "{out}");
}

#[test]
fn pingpong_refuses_zero_rounds() {
    ensure_built();
    let o = std::process::Command::new(bin("pingpong"))
        .args(["ping", "--rounds", "0"])
        .output()
        .expect("run pingpong");
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--rounds"),
        "{o:?}"
    );
}
