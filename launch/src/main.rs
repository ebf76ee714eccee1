//! `formation_launch PLAN.json`: runs the plan `launch_scripts/launch.sh` wrote (and execs
//! into, so this is the pid the user started, or netns.sh's child under --isolated). It
//! starts every process, feeds what it sees (exits, the run's files, heartbeats, the clock,
//! SIGINT/SIGTERM) to the supervision rules (`formation_launch::rules`) and carries out their
//! actions; at the end it writes OUT/processes.json, prints the report (`world_node report`,
//! kept as OUT/report.txt) and draws the figures (`world_node plot`).
//!
//! Every process is spawned from the main thread, the only thread there is: a node's
//! PR_SET_PDEATHSIG fires when the thread that forked it ends, so no other thread may spawn.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Read, Seek, SeekFrom, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicI32, Ordering};
use std::time::{Duration, Instant};

use formation_core::heartbeat::Heartbeat;
use formation_core::Exit;
use formation_launch::progress::latest_progress;
use formation_launch::record::Processes;
use formation_launch::rules::{look, signal_code};
use formation_launch::{Action, Event, Files, Plan, ProcessSpec, Sig, Supervisor};

/// How often the supervisor looks at its processes and files.
const POLL: Duration = Duration::from_millis(100);
/// How often the progress line is refreshed.
const PROGRESS_EVERY: Duration = Duration::from_secs(1);
/// The tail of the world's log searched for the progress line.
const PROGRESS_TAIL_BYTES: u64 = 64 * 1024;
/// The code of a process that could not be started (a shell's "cannot execute").
const CANNOT_EXECUTE: i32 = 127;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path] = args.as_slice() else {
        eprintln!("usage: formation_launch PLAN.json (written by launch_scripts/launch.sh)");
        return Exit::BadInput.into();
    };
    let plan = match std::fs::read_to_string(path)
        .map_err(|e| e.to_string())
        .and_then(|text| Plan::parse(&text))
    {
        Ok(plan) => plan,
        Err(e) => {
            eprintln!("launch.sh: error: plan {path}: {e}");
            return Exit::BadInput.into();
        }
    };
    install_signal_handlers();
    let code = Run::new(plan).supervise();
    ExitCode::from(u8::try_from(code).unwrap_or(Exit::Failure.code()))
}

/// The first of SIGINT / SIGTERM received (0: none yet).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    let _ = SIGNAL.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
}

fn install_signal_handlers() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores into an atomic (async-signal-safe); a handler, unlike
        // an ignored or blocked signal, is reset to the default in the children at exec.
        unsafe {
            libc::signal(signal, on_signal as *const () as libc::sighandler_t);
        }
    }
}

/// The running supervision: the plan, the rules, the children.
struct Run {
    plan: Plan,
    sup: Supervisor,
    children: BTreeMap<String, Child>,
    /// The last heartbeat seen of each process.
    beats: BTreeMap<String, Heartbeat>,
    /// Processes that could not be started, for the rules at the next look.
    failed_starts: Vec<String>,
    start: Instant,
    shown_progress: String,
}

impl Run {
    fn new(plan: Plan) -> Run {
        let names: Vec<String> = plan.processes.iter().map(|p| p.name.clone()).collect();
        let (sup, first) =
            Supervisor::start(plan.policy.clone(), &names, &plan.out.display().to_string());
        let mut run = Run {
            plan,
            sup,
            children: BTreeMap::new(),
            beats: BTreeMap::new(),
            failed_starts: Vec::new(),
            start: Instant::now(),
            shown_progress: String::new(),
        };
        run.carry_out(first);
        run
    }

    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Feeds events to the rules until they finish the run; then writes what it leaves.
    fn supervise(mut self) -> i32 {
        let mut progress_at = Instant::now();
        let code = loop {
            let events = self.events();
            let mut finished = None;
            for event in events {
                let actions = self.sup.handle(event);
                finished = finished.or(self.carry_out(actions));
            }
            if let Some(code) = finished {
                break code;
            }
            if progress_at.elapsed() >= PROGRESS_EVERY {
                progress_at = Instant::now();
                self.show_progress();
            }
            std::thread::sleep(POLL);
        };
        self.end_progress();
        self.leave_files();
        code
    }

    /// What happened since the last look: a signal, new heartbeats, exits, the clock with
    /// the run's files.
    fn events(&mut self) -> Vec<Event> {
        let now = self.now();
        let signal = received_signal();
        let beats = self.new_beats(now);
        let exits = self.exits(now);
        let out = &self.plan.out;
        let files = Files {
            certificate: out.join("certificate.json").exists(),
            world_run: out.join("world_run.json").exists(),
        };
        look(now, signal, beats, files, exits)
    }

    /// The heartbeats that changed since the last look.
    fn new_beats(&mut self, now: f64) -> Vec<Event> {
        let mut events = Vec::new();
        for p in &self.plan.processes {
            let Some(beat) = p.heartbeat.as_deref().and_then(read_heartbeat) else {
                continue;
            };
            if self.beats.get(&p.name) != Some(&beat) {
                self.beats.insert(p.name.clone(), beat.clone());
                events.push(Event::Beat {
                    name: p.name.clone(),
                    beat,
                    now,
                });
            }
        }
        events
    }

    /// The children that ended, reaped (so their pids are never signalled again), and the
    /// processes that could not start.
    fn exits(&mut self, now: f64) -> Vec<Event> {
        let mut ended: Vec<(String, i32)> = self
            .failed_starts
            .drain(..)
            .map(|name| (name, CANNOT_EXECUTE))
            .collect();
        for (name, child) in &mut self.children {
            if let Ok(Some(status)) = child.try_wait() {
                let code = status
                    .code()
                    .or(status.signal().map(signal_code))
                    .unwrap_or(i32::from(Exit::Failure.code()));
                ended.push((name.clone(), code));
            }
        }
        for (name, _) in &ended {
            self.children.remove(name);
        }
        ended
            .into_iter()
            .map(|(name, code)| Event::Exited { name, code, now })
            .collect()
    }

    /// Carries out `actions`; the run's code once they finish it.
    fn carry_out(&mut self, actions: Vec<Action>) -> Option<i32> {
        let mut finished = None;
        for action in actions {
            match action {
                Action::Spawn {
                    name,
                    resume,
                    append_log,
                } => self.spawn(&name, resume, append_log),
                Action::Signal { name, sig } => self.signal(&name, sig),
                Action::Escalate { name } => {
                    if let Some(child) = self.children.get(&name) {
                        eprintln!(
                            "launch.sh: {name} (pid {}) ignored SIGTERM; SIGKILL",
                            child.id()
                        );
                    }
                    self.signal(&name, Sig::Kill);
                }
                Action::Say(text) => {
                    self.end_progress();
                    eprintln!("launch.sh: {text}");
                }
                Action::Note { name, text } => {
                    if let Some(spec) = self.spec(&name) {
                        let _ = append_line(&spec.log, &text);
                    }
                }
                Action::Finish { code } => finished = Some(code),
            }
        }
        finished
    }

    fn spec(&self, name: &str) -> Option<&ProcessSpec> {
        self.plan.processes.iter().find(|p| p.name == name)
    }

    /// Starts `name` with its output into its log. A process that cannot start is reported
    /// to the rules as having ended with 127 at the next look (a shell's "cannot execute").
    fn spawn(&mut self, name: &str, resume: bool, append_log: bool) {
        let Some(spec) = self.spec(name).cloned() else {
            return;
        };
        self.beats.remove(name);
        if let Some(hb) = &spec.heartbeat {
            // A beat of the previous incarnation is not this one's.
            let _ = std::fs::remove_file(hb);
        }
        match start(&spec, resume, append_log) {
            Ok(child) => {
                self.children.insert(name.to_string(), child);
            }
            Err(e) => {
                eprintln!("launch.sh: {name}: cannot start {}: {e}", spec.argv[0]);
                self.failed_starts.push(name.to_string());
            }
        }
    }

    fn signal(&mut self, name: &str, sig: Sig) {
        let Some(child) = self.children.get(name) else {
            return;
        };
        let signal = match sig {
            Sig::Term => libc::SIGTERM,
            Sig::Kill => libc::SIGKILL,
        };
        let Ok(pid) = libc::pid_t::try_from(child.id()) else {
            return;
        };
        // SAFETY: kill(2) on our own unreaped child: the pid cannot have been reused.
        unsafe {
            libc::kill(pid, signal);
        }
    }

    /// The world's latest progress line, in place on a terminal, else when it changed.
    fn show_progress(&mut self) {
        if self.plan.quiet {
            return;
        }
        let Some(log) = self.spec("world").map(|s| s.log.clone()) else {
            return;
        };
        let tail = read_tail(&log, PROGRESS_TAIL_BYTES).unwrap_or_default();
        let Some(line) = latest_progress(&tail) else {
            return;
        };
        if line == self.shown_progress {
            return;
        }
        self.shown_progress = line.to_string();
        if stderr_is_terminal() {
            eprint!("\r\x1b[Klaunch.sh: {line}");
        } else {
            eprintln!("launch.sh: {line}");
        }
    }

    /// Ends an in-place progress line before other output.
    fn end_progress(&mut self) {
        if !self.shown_progress.is_empty() && stderr_is_terminal() {
            eprintln!();
            self.shown_progress.clear();
        }
    }

    /// processes.json, the files of the run's lifetime removed, the report and the figures.
    fn leave_files(&self) {
        let out = &self.plan.out;
        let record = Processes::of(&self.sup, &self.plan.run, self.now());
        let path = out.join("processes.json");
        if let Err(e) = write_atomically(&path, &record.to_json()) {
            eprintln!("launch.sh: error: {}: {e}", path.display());
        }
        for f in &self.plan.remove_at_end {
            let _ = std::fs::remove_file(f);
        }
        self.report();
    }

    /// `world_node report` on stdout and into report.txt; the figures when the world
    /// integrated; the recording's line.
    fn report(&self) {
        let out = &self.plan.out;
        let report = Command::new(&self.plan.world_node)
            .args(["report", "--run"])
            .arg(out)
            .stderr(Stdio::inherit())
            .output();
        let mut text = report
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default();
        let nonempty = |f: &str| std::fs::metadata(out.join(f)).is_ok_and(|m| m.len() > 0);
        if nonempty("trajectory.csv") && nonempty("summary.json") && self.plot() {
            text.push_str(&format!(
                "  figures         {}/report.html (snapshots, paths, distances, lambda_2, |u_i|, W: SVG and PNG)\n",
                out.display()
            ));
        }
        if nonempty("run.mcap") {
            text.push_str(&format!(
                "  recording       {}/run.mcap (MCAP: Foxglove, ros2 bag, launch_scripts/read_mcap.py)\n",
                out.display()
            ));
        }
        // A closed stdout (`| head`) must not stop the report file.
        let mut stdout = std::io::stdout();
        let _ = stdout
            .write_all(text.as_bytes())
            .and_then(|()| stdout.flush());
        let path = out.join("report.txt");
        if let Err(e) = std::fs::write(&path, &text) {
            eprintln!("launch.sh: error: {}: {e}", path.display());
        }
    }

    /// `world_node plot --run OUT`, its output into logs/plot.log; true if it succeeded.
    fn plot(&self) -> bool {
        let out = &self.plan.out;
        let Ok(log) = File::create(out.join("logs").join("plot.log")) else {
            return false;
        };
        let Ok(log2) = log.try_clone() else {
            return false;
        };
        Command::new(&self.plan.world_node)
            .args(["plot", "--run"])
            .arg(out)
            .stdout(log)
            .stderr(log2)
            .status()
            .is_ok_and(|s| s.success())
    }
}

/// Starts one process: stdout and stderr into its log, stdin inherited, asking the kernel for
/// SIGTERM should this supervisor die (the nodes ask again themselves; this also covers the
/// wrappers of --hosts and the rclpy agents). The world's next incarnation gets `--resume`.
fn start(spec: &ProcessSpec, resume: bool, append_log: bool) -> std::io::Result<Child> {
    let log = OpenOptions::new()
        .create(true)
        .append(append_log)
        .write(true)
        .truncate(!append_log)
        .open(&spec.log)?;
    let argv = if resume {
        spec.argv_resuming()
    } else {
        spec.argv.clone()
    };
    let mut cmd = Command::new(&argv[0]);
    cmd.args(&argv[1..]).stdout(log.try_clone()?).stderr(log);
    // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    cmd.spawn()
}

fn received_signal() -> Option<Exit> {
    match SIGNAL.load(Ordering::SeqCst) {
        libc::SIGINT => Some(Exit::Sigint),
        libc::SIGTERM => Some(Exit::Sigterm),
        _ => None,
    }
}

fn read_heartbeat(path: &Path) -> Option<Heartbeat> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// The last `bytes` of a file, as text.
fn read_tail(path: &Path, bytes: u64) -> std::io::Result<String> {
    let mut f = File::open(path)?;
    let len = f.metadata()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(bytes)))?;
    let mut buf = Vec::new();
    f.read_to_end(&mut buf)?;
    Ok(String::from_utf8_lossy(&buf).into_owned())
}

fn append_line(path: &Path, text: &str) -> std::io::Result<()> {
    let mut f = OpenOptions::new().append(true).create(true).open(path)?;
    writeln!(f, "{text}")
}

/// Whole or absent: a temporary name in the same folder, then renamed.
fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let written = std::fs::write(&tmp, text).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}
