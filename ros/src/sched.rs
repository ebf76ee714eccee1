//! A node's CPU scheduling: `--rt-priority P` (every thread under SCHED_FIFO at P) and
//! `--cpus LIST` (every thread pinned to those CPUs).
//!
//! A robot's computer runs other work beside its controller; at the default policy a build
//! or a logger beside the team delays the world's step and the agents' commands (Example 3
//! at 1x: 0.4% stale agent-steps on a quiet machine, 62% beside builds). Under SCHED_FIFO
//! the node's threads run before every normal-priority process. Both settings are applied
//! to the main thread before any other thread exists ([`Scheduling::apply`], first thing in
//! `main`), so every thread the node starts later (the tokio runtime, RustDDS's event loop)
//! inherits them: Linux threads inherit the creating thread's policy, priority and
//! affinity, and Rust's threads are created with the default (inheriting) attributes.

use crate::bad_input::BadInput;

/// The scheduling flags every node binary accepts.
#[derive(clap::Args, Clone, Debug, Default, PartialEq, Eq)]
pub struct Scheduling {
    /// Run every thread of this node under SCHED_FIFO at this priority (1-99; needs root
    /// or CAP_SYS_NICE, or an RLIMIT_RTPRIO of at least P). For real time on a loaded
    /// machine: the node then runs before every normal process.
    #[arg(long, value_name = "P")]
    pub rt_priority: Option<i32>,
    /// Pin every thread of this node to these CPUs: a list such as `1`, `0-3` or `0,2-3`.
    #[arg(long, value_name = "LIST")]
    pub cpus: Option<String>,
}

impl Scheduling {
    /// Applies the settings to the calling thread (call it before any other thread starts):
    /// the affinity first, then the policy. An error names the flag and the reason.
    /// `realtime`: the node runs in real time. In lockstep the team takes every cycle it is
    /// given, so under SCHED_FIFO it would starve every other process of the machine (the
    /// kernel's RT throttling is off where sched_rt_runtime_us equals the period): refused.
    pub fn apply(&self, realtime: bool) -> Result<(), BadInput> {
        if self.rt_priority.is_some() && !realtime {
            return Err(BadInput::new(
                "--rt-priority",
                "is for --mode realtime: a lockstep team runs flat out and under SCHED_FIFO \
                 would starve every other process of the machine",
            ));
        }
        if let Some(list) = &self.cpus {
            let cpus = parse_cpu_list(list).map_err(|why| BadInput::new("--cpus", why))?;
            pin_to(&cpus).map_err(|why| BadInput::new("--cpus", why))?;
        }
        if let Some(priority) = self.rt_priority {
            check_priority(priority).map_err(|why| BadInput::new("--rt-priority", why))?;
            fifo(priority).map_err(|why| BadInput::new("--rt-priority", why))?;
        }
        if *self != Scheduling::default() {
            let (policy, cpus) = current();
            let policy = if policy == libc::SCHED_FIFO {
                "SCHED_FIFO"
            } else {
                "not SCHED_FIFO"
            };
            tracing::info!(
                "scheduling: {policy}, priority {}, CPUs {cpus:?}",
                priority()
            );
        }
        Ok(())
    }
}

/// The calling thread's policy and the CPUs of its affinity, as the kernel reports them.
pub fn current() -> (i32, Vec<usize>) {
    // SAFETY: reads this thread's policy and affinity into a zeroed set of the right size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set);
        let cpus = (0..libc::CPU_SETSIZE as usize).filter(|&c| libc::CPU_ISSET(c, &set));
        (libc::sched_getscheduler(0), cpus.collect())
    }
}

/// The calling thread's real-time priority (0 under the normal policy).
fn priority() -> i32 {
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_getparam writes one sched_param through the pointer.
    unsafe { libc::sched_getparam(0, &mut param) };
    param.sched_priority
}

/// SCHED_FIFO's priorities on Linux.
const FIFO_PRIORITIES: std::ops::RangeInclusive<i32> = 1..=99;

fn check_priority(priority: i32) -> Result<(), String> {
    if FIFO_PRIORITIES.contains(&priority) {
        Ok(())
    } else {
        Err(format!(
            "must be a SCHED_FIFO priority from 1 to 99, got {priority}"
        ))
    }
}

/// The CPUs of a list in the kernel's cpuset notation (`0-3,6`), sorted, each once.
pub fn parse_cpu_list(list: &str) -> Result<Vec<usize>, String> {
    let cpu = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| format!("'{s}' is not a CPU number (expected a list such as 0-3,6)"))
    };
    let mut cpus = Vec::new();
    for part in list.split(',') {
        match part.split_once('-') {
            Some((lo, hi)) => {
                let (lo, hi) = (cpu(lo)?, cpu(hi)?);
                if lo > hi {
                    return Err(format!("the range {lo}-{hi} is empty"));
                }
                cpus.extend(lo..=hi);
            }
            None => cpus.push(cpu(part)?),
        }
    }
    cpus.sort_unstable();
    cpus.dedup();
    match cpus.iter().find(|&&c| c >= libc::CPU_SETSIZE as usize) {
        Some(c) => Err(format!(
            "CPU {c} is beyond the {} a CPU set holds",
            libc::CPU_SETSIZE
        )),
        None => Ok(cpus),
    }
}

fn pin_to(cpus: &[usize]) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t is an empty set; CPU_SET writes within it (every cpu was
    // checked to be below CPU_SETSIZE); sched_setaffinity reads size_of::<cpu_set_t>()
    // bytes of it.
    let result = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if result == 0 {
        Ok(())
    } else {
        let online = std::thread::available_parallelism().map_or(0, |n| n.get());
        Err(format!(
            "sched_setaffinity refused {cpus:?}: {} (this machine has {online} CPUs, 0-{})",
            std::io::Error::last_os_error(),
            online.saturating_sub(1)
        ))
    }
}

fn fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler reads the sched_param passed by reference.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO at {priority} refused: {} (needs root or CAP_SYS_NICE, or `ulimit -r {priority}`)",
            std::io::Error::last_os_error()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_read_as_the_kernel_writes_them() {
        assert_eq!(parse_cpu_list("1"), Ok(vec![1]));
        assert_eq!(parse_cpu_list("0-3,6"), Ok(vec![0, 1, 2, 3, 6]));
        assert_eq!(parse_cpu_list("2,0-1,1"), Ok(vec![0, 1, 2]));
        assert!(parse_cpu_list("3-1").unwrap_err().contains("3-1 is empty"));
        assert!(parse_cpu_list("a")
            .unwrap_err()
            .contains("'a' is not a CPU number"));
        assert!(parse_cpu_list("").is_err());
        assert!(parse_cpu_list("100000").unwrap_err().contains("beyond"));
    }

    #[test]
    fn a_priority_outside_fifo_is_refused_naming_the_flag() {
        let bad = Scheduling {
            rt_priority: Some(0),
            cpus: None,
        };
        let e = bad.apply(true).unwrap_err();
        assert_eq!(e.flag, "--rt-priority");
        assert!(e.reason.contains("from 1 to 99, got 0"), "{}", e.reason);
    }

    #[test]
    fn fifo_in_lockstep_is_refused_before_anything_changes() {
        let lockstep = Scheduling {
            rt_priority: Some(10),
            cpus: Some("1000".into()),
        };
        let e = lockstep.apply(false).unwrap_err();
        assert_eq!(e.flag, "--rt-priority");
        assert!(e.reason.contains("is for --mode realtime"), "{}", e.reason);
        // Pinning alone is fine in lockstep (it only narrows where the node runs).
        let pinned = Scheduling {
            rt_priority: None,
            cpus: Some("0".into()),
        };
        assert_eq!(
            std::thread::spawn(move || pinned.apply(false))
                .join()
                .unwrap(),
            Ok(())
        );
    }

    #[test]
    fn a_cpu_the_machine_lacks_is_refused_naming_the_flag() {
        let bad = Scheduling {
            rt_priority: None,
            cpus: Some("1000".into()),
        };
        let e = std::thread::spawn(move || bad.apply(true))
            .join()
            .unwrap()
            .unwrap_err();
        assert_eq!(e.flag, "--cpus");
        assert!(
            e.reason.contains("sched_setaffinity refused"),
            "{}",
            e.reason
        );
    }

    /// Applied in one thread, the settings hold in the threads it starts afterwards (as in
    /// a node: applied in main, inherited by the runtime's threads). Run in a thread of its
    /// own so the test harness keeps its policy. Needs root (the suite runs as root); as
    /// another user the refusal must name the flag instead.
    #[test]
    fn threads_started_after_apply_inherit_fifo_and_the_pinning() {
        let outcome = std::thread::spawn(|| {
            let sched = Scheduling {
                rt_priority: Some(1),
                cpus: Some("0".into()),
            };
            sched
                .apply(true)
                .map(|()| std::thread::spawn(current).join().unwrap())
        })
        .join()
        .unwrap();
        // SAFETY: geteuid has no arguments and cannot fail.
        if unsafe { libc::geteuid() } == 0 {
            assert_eq!(outcome, Ok((libc::SCHED_FIFO, vec![0])));
        } else {
            assert_eq!(outcome.unwrap_err().flag, "--rt-priority");
        }
        assert_eq!(
            current().0,
            libc::SCHED_OTHER,
            "the test's own thread is untouched"
        );
    }
}
