//! A frozen agent answers again: agent 3 of a lockstep Example 2 run is stopped (SIGSTOP) for
//! 1 s and continued (SIGCONT) ten times in a row. After each freeze the run goes on (the
//! trajectory grows), it completes with exit 0, and its result equals `world_node simulate`
//! bit for bit. (RustDDS's event loops used to end on the EINTR that epoll_wait returns after
//! SIGCONT, and the agent never answered again: third_party/rustdds/PATCHES.md.)

use std::time::Duration;

use crate::common::*;

const FREEZES: usize = 10;

#[test]
fn frozen_agent_answers_again_and_the_run_is_unchanged() {
    // Progress is read from trajectory.csv's size (about 850 bytes a step, written in 64 kB
    // blocks, recorder::WRITE_CHUNK): 40 kB more after each freeze is the next block, about
    // 75 steps.
    let fault = format!(
        r#"
if grown_past 50000; then
  P=$(pgrep -P $L -f -- "agent_node --scenario .* --id 3( |$)")
  for k in $(seq 1 {FREEZES}); do
    size=$(stat -c %s "$O/trajectory.csv")
    kill -STOP $P; sleep 1; kill -CONT $P
    grown_past $((size + 40000)) || {{ echo "no progress after freeze $k" >"$O.stuck"; break; }}
    echo $k >>"$O.freezes"
  done
fi
"#
    );
    let r = launch_with_fault(
        "frozen_agent",
        "--step-timeout 5",
        &fault,
        Duration::from_secs(300),
    );
    let ctx = format!("{}\nstuck: {:?}", r.ctx, r.marker("stuck"));
    let freezes = r.marker("freezes").unwrap_or_default().lines().count();
    assert_eq!(
        freezes, FREEZES,
        "the run did not go on after every freeze\n{ctx}"
    );
    assert_eq!(r.rc, "0", "{ctx}");
    r.assert_nothing_left();
    assert_equals_simulate(&r.out, "frozen_agent_simulate", &[]);
}
