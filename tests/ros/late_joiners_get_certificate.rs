//! Late joiners get the certificate: the certifier publishes it once (reliable,
//! transient-local) before any other process exists; the world and the six agents start
//! afterwards, receive it on matching, and the run completes.

use std::time::Duration;

use crate::common::*;

#[test]
fn late_joiners_get_certificate() {
    let out = out_dir("late_joiners");
    let script = format!(
        r#"
O={out}
B="$ROOT/target/release"
S="$ROOT/scenarios/example2.toml"
"$B/certifier_node" run --scenario "$S" >"$O/certifier.log" 2>&1 &
C=$!
for i in $(seq 1 1200); do grep -q "published on" "$O/certifier.log" && break; sleep 0.1; done
grep -q "published on" "$O/certifier.log" || {{ echo "certifier never published" >&2; kill $C; exit 1; }}
"$B/world_node" run --scenario "$S" --out "$O" --t-final 1 >"$O/world.log" 2>&1 &
W=$!
P=()
for i in 1 2 3 4 5 6; do "$B/agent_node" --scenario "$S" --id $i >"$O/agent_$i.log" 2>&1 & P+=($!); done
wait $W; echo $? >"$O/world.rc"
for p in "${{P[@]}}"; do wait $p; echo $? >>"$O/agents.rc"; done
wait $C; echo $? >"$O/certifier.rc"
"#,
        out = out.display()
    );
    let o = in_netns(&script, Duration::from_secs(240));
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_default();
    let ctx = format!(
        "stderr:\n{}\ncertifier.log:\n{}\nworld.log:\n{}",
        String::from_utf8_lossy(&o.stderr),
        tail(&read("certifier.log"), 20),
        tail(&read("world.log"), 20)
    );
    assert!(o.status.success(), "{ctx}");
    assert_eq!(read("world.rc").trim(), "0", "{ctx}");
    assert_eq!(
        read("agents.rc").lines().collect::<Vec<_>>(),
        vec!["0"; 6],
        "{ctx}"
    );
    assert_eq!(read("certifier.rc").trim(), "0", "{ctx}");
    assert!(read("world.log").contains("certificate received"), "{ctx}");
    for i in 1..=6 {
        assert!(
            read(&format!("agent_{i}.log")).contains("certificate received"),
            "agent {i}\n{ctx}"
        );
    }
    assert_eq!(read_json(&out.join("summary.json"))["steps"], 100);
}
