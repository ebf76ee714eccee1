//! The transport benchmark `swarmbench` (launch_scripts/bench_transport.sh, issue 11): a hub
//! and six spokes in a namespace of their own run Example 2's traffic over DDS, and over
//! Zenoh when the binary was built with it; the hub prints the steps it timed.

use std::time::Duration;

use crate::common::*;

/// Hub and `n` spokes over `transport`, `steps` steps timed: the hub's output and status.
fn run(transport: &str, n: u32, steps: u32) -> std::process::Output {
    let b = bin("swarmbench");
    let script = format!(
        "for i in $(seq 0 {last}); do '{b}' --transport {transport} --spokes {n} --neighbors 2 spoke --id $i & done; \
         '{b}' --transport {transport} --spokes {n} --neighbors 2 hub --steps {steps} || exit; wait",
        b = b.display(),
        last = n - 1
    );
    in_netns(&script, Duration::from_secs(120))
}

fn assert_timed(o: &std::process::Output, steps: u64) {
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{o:?}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    assert_eq!(v["steps"], steps, "{out}");
    let (median, p99) = (
        v["median_us"].as_f64().unwrap(),
        v["p99_us"].as_f64().unwrap(),
    );
    assert!(0.0 < median && median <= p99, "{out}");
    assert!(v["steps_per_second"].as_f64().unwrap() > 0.0, "{out}");
}

#[test]
fn six_spokes_over_dds_answer_every_step() {
    assert_timed(&run("dds", 6, 50), 50);
}

#[test]
fn six_spokes_over_zenoh_answer_every_step_or_zenoh_is_named_missing() {
    let o = run("zenoh", 6, 50);
    let err = String::from_utf8_lossy(&o.stderr);
    if err.contains("built without Zenoh") {
        // The default build (the `zenoh` feature is off): refused at once, exit 2, naming the flag.
        assert!(err.contains("--transport"), "{err}");
        assert!(!o.status.success(), "{o:?}");
        return;
    }
    assert_timed(&o, 50);
}

#[test]
fn swarmbench_refuses_more_neighbours_than_spokes() {
    ensure_built();
    let o = std::process::Command::new(bin("swarmbench"))
        .args(["--spokes", "3", "--neighbors", "3", "hub"])
        .output()
        .expect("run swarmbench");
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--neighbors"),
        "{o:?}"
    );
}
