//! SIGTERM while `certifier_node run` is solving its SDP stops the process at once with exit
//! 143, instead of when the solve ends (a 300-agent ring takes several seconds to certify).

use std::time::Duration;

use crate::common::*;

#[test]
fn certifier_stops_within_two_seconds_of_sigterm_while_solving() {
    let _machine = whole_machine();
    let out = out_dir("certifier_stops_on_signal");
    let script = format!(
        r#"
O={out}
B="$ROOT/target/release"
"$B/certifier_node" generate-ring --n 300 >"$O/ring300.toml" || exit 90
"$B/certifier_node" run --scenario "$O/ring300.toml" >"$O/certifier.log" 2>&1 &
P=$!
# Wait (bounded) until the solve has started, as its log says.
for _ in $(seq 600); do grep -q "certifying" "$O/certifier.log" && break; sleep 0.05; done
grep -q "certifying" "$O/certifier.log" || exit 91
start=$(date +%s%N)
kill -TERM $P
wait $P; echo $? >"$O/rc"
echo $(( ($(date +%s%N) - start) / 1000000 )) >"$O/ms"
"#,
        out = out.display()
    );
    let o = in_netns(&script, Duration::from_secs(120));
    let log = std::fs::read_to_string(out.join("certifier.log")).unwrap_or_default();
    let ctx = format!(
        "script: {:?}\nstderr:\n{}\ncertifier.log:\n{log}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let read = |name: &str| -> i64 {
        std::fs::read_to_string(out.join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}\n{ctx}"))
            .trim()
            .parse()
            .unwrap_or(-1)
    };
    assert_eq!(read("rc"), 143, "{ctx}");
    assert!(
        log.contains("stopped by signal while certifying"),
        "the signal must arrive during the solve:\n{ctx}"
    );
    let ms = read("ms");
    assert!(ms < 2000, "exited {ms} ms after SIGTERM\n{ctx}");
}
