//! Progress of long work (`simulate`, `sweep`): a bar with rate and ETA when stderr is a
//! terminal (indicatif), else a plain line every [`LINE_SECONDS`], nothing with `--quiet`;
//! work in stages of unknown length (`certifier_node certify`): [`Stages`].
//! Callers report every [`TICK_EVERY`] steps or so, so the hot loop pays one comparison a
//! step; the bar and the lines are behind a mutex (sweeps report from many threads).

use std::fmt::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// How progress is shown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar redrawn in place (stderr is a terminal).
    Bar,
    /// A plain line every [`LINE_SECONDS`] (stderr is a file or a pipe).
    Lines,
    /// Nothing (`--quiet`, and library callers by default).
    #[default]
    Quiet,
}

impl ProgressMode {
    /// `--quiet` wins; else a bar on a terminal, plain lines otherwise.
    pub fn choose(quiet: bool, stderr_is_terminal: bool) -> ProgressMode {
        match (quiet, stderr_is_terminal) {
            (true, _) => ProgressMode::Quiet,
            (false, true) => ProgressMode::Bar,
            (false, false) => ProgressMode::Lines,
        }
    }

    /// For this process's stderr.
    pub fn for_stderr(quiet: bool) -> ProgressMode {
        use std::io::IsTerminal;
        ProgressMode::choose(quiet, std::io::stderr().is_terminal())
    }
}

/// Seconds between two plain lines.
pub const LINE_SECONDS: f64 = 5.0;

/// Steps between two reports of a run's loop.
pub const TICK_EVERY: u64 = 1024;

/// The plain progress line: `label: done/total unit (p%), rate unit/s, ETA`.
pub fn plain_line(label: &str, unit: &str, done: u64, total: u64, elapsed: f64) -> String {
    let share = if total == 0 {
        100.0
    } else {
        100.0 * done as f64 / total as f64
    };
    let rate = if elapsed > 0.0 {
        done as f64 / elapsed
    } else {
        0.0
    };
    let rate_text = rate_text(rate);
    let eta = if rate > 0.0 && done < total {
        format!("ETA {}", seconds_text((total - done) as f64 / rate))
    } else {
        "ETA -".into()
    };
    format!("{label}: {done}/{total} {unit} ({share:.0}%), {rate_text} {unit}/s, {eta}")
}

/// A rate as the plain line and the bar print it: two decimals below 10 a second (`0.17`),
/// whole units from there on (`386981`), whatever the estimator's own precision.
pub fn rate_text(rate: f64) -> String {
    if rate < 10.0 {
        format!("{rate:.2}")
    } else {
        format!("{rate:.0}")
    }
}

fn seconds_text(s: f64) -> String {
    match s {
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.0} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

/// The bar's style: `label [====>   ] pos/len unit rate unit/s ETA eta`, the rate through
/// [`rate_text`] (indicatif's own `{per_sec}` prints `386,980.7896/s`).
fn bar_style(label: &str, unit: &str) -> Option<ProgressStyle> {
    let template =
        format!("{label} [{{bar:40}}] {{pos}}/{{len}} {unit} {{rate}} {unit}/s ETA {{eta}}");
    let style = ProgressStyle::with_template(&template).ok()?;
    let rate = |state: &ProgressState, w: &mut dyn Write| {
        let _ = w.write_str(&rate_text(state.per_sec()));
    };
    Some(style.with_key("rate", rate).progress_chars("=> "))
}

/// The progress of one piece of work of `total` units.
pub struct Progress {
    mode: ProgressMode,
    label: String,
    unit: &'static str,
    total: u64,
    started: Instant,
    bar: Option<ProgressBar>,
    /// When the last plain line was printed.
    last_line: Mutex<Instant>,
}

impl Progress {
    pub fn new(mode: ProgressMode, label: &str, unit: &'static str, total: u64) -> Progress {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            if let Some(style) = bar_style(label, unit) {
                bar.set_style(style);
            }
            bar
        });
        let now = Instant::now();
        Progress {
            mode,
            label: label.into(),
            unit,
            total,
            started: now,
            bar,
            last_line: Mutex::new(now),
        }
    }

    /// `done` units are done.
    pub fn update(&self, done: u64) {
        match self.mode {
            ProgressMode::Quiet => {}
            ProgressMode::Bar => {
                if let Some(bar) = &self.bar {
                    bar.set_position(done);
                }
            }
            ProgressMode::Lines => {
                let Ok(mut last) = self.last_line.lock() else {
                    return;
                };
                if last.elapsed() >= Duration::from_secs_f64(LINE_SECONDS) {
                    *last = Instant::now();
                    eprintln!("{}", self.line(done));
                }
            }
        }
    }

    /// A note above the bar (or a line of its own).
    pub fn note(&self, text: &str) {
        match (&self.bar, self.mode) {
            (Some(bar), _) => bar.println(text),
            (None, ProgressMode::Lines) => eprintln!("{text}"),
            _ => {}
        }
    }

    fn line(&self, done: u64) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        plain_line(&self.label, self.unit, done, self.total, elapsed)
    }

    /// The work ended after `done` units: the bar is cleared, plain mode prints a last line.
    pub fn finish(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        if self.mode == ProgressMode::Lines {
            eprintln!("{}", self.line(done));
        }
    }
}

/// The plain line of a stage: `label: what (at 1.2 s)`.
pub fn stage_line(label: &str, what: &str, elapsed: f64) -> String {
    format!("{label}: {what} (at {elapsed:.1} s)")
}

/// Progress of work in named stages of unknown length (`certifier_node certify`): a spinner
/// with the stage and the elapsed time on a terminal, a line per stage otherwise.
pub struct Stages {
    mode: ProgressMode,
    label: String,
    started: Instant,
    spinner: Option<ProgressBar>,
}

impl Stages {
    pub fn new(mode: ProgressMode, label: &str) -> Stages {
        let spinner = (mode == ProgressMode::Bar).then(|| {
            let s = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            if let Ok(style) =
                ProgressStyle::with_template(&format!("{label} {{spinner}} {{msg}} ({{elapsed}})"))
            {
                s.set_style(style);
            }
            s.enable_steady_tick(Duration::from_millis(200));
            s
        });
        Stages {
            mode,
            label: label.into(),
            started: Instant::now(),
            spinner,
        }
    }

    /// The work enters stage `what`.
    pub fn begin(&self, what: &str) {
        match (&self.spinner, self.mode) {
            (Some(s), _) => s.set_message(what.to_string()),
            (None, ProgressMode::Lines) => {
                let elapsed = self.started.elapsed().as_secs_f64();
                eprintln!("{}", stage_line(&self.label, what, elapsed));
            }
            _ => {}
        }
    }

    /// The work is done: the spinner is cleared.
    pub fn finish(&self) {
        if let Some(s) = &self.spinner {
            s.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_silences_and_a_terminal_gets_the_bar_else_plain_lines() {
        assert_eq!(ProgressMode::choose(true, true), ProgressMode::Quiet);
        assert_eq!(ProgressMode::choose(true, false), ProgressMode::Quiet);
        assert_eq!(ProgressMode::choose(false, true), ProgressMode::Bar);
        assert_eq!(ProgressMode::choose(false, false), ProgressMode::Lines);
        assert_eq!(ProgressMode::default(), ProgressMode::Quiet);
    }

    #[test]
    fn a_plain_line_gives_the_count_share_rate_and_eta() {
        assert_eq!(
            plain_line("simulate", "steps", 2000, 80000, 2.0),
            "simulate: 2000/80000 steps (2%), 1000 steps/s, ETA 78 s"
        );
        assert_eq!(
            plain_line("sweep", "runs", 10, 1000, 60.0),
            "sweep: 10/1000 runs (1%), 0.17 runs/s, ETA 99 min"
        );
        assert_eq!(
            plain_line("sweep", "runs", 5, 5, 1.0),
            "sweep: 5/5 runs (100%), 5.00 runs/s, ETA -"
        );
        assert_eq!(
            plain_line("simulate", "steps", 0, 10, 0.0),
            "simulate: 0/10 steps (0%), 0.00 steps/s, ETA -"
        );
    }

    #[test]
    fn a_rate_prints_whole_units_from_ten_a_second() {
        assert_eq!(rate_text(386_980.789_6), "386981");
        assert_eq!(rate_text(10.4), "10");
        assert_eq!(rate_text(9.996), "10.00");
        assert_eq!(rate_text(0.1666), "0.17");
        assert_eq!(rate_text(0.0), "0.00");
    }

    /// A terminal that keeps what is written to it.
    #[derive(Debug, Default, Clone)]
    struct Screen(std::sync::Arc<Mutex<String>>);

    impl indicatif::TermLike for Screen {
        fn width(&self) -> u16 {
            200
        }
        fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn write_line(&self, s: &str) -> std::io::Result<()> {
            self.write_str(s)?;
            self.write_str("\n")
        }
        fn write_str(&self, s: &str) -> std::io::Result<()> {
            self.0.lock().unwrap().push_str(s);
            Ok(())
        }
        fn clear_line(&self) -> std::io::Result<()> {
            Ok(())
        }
        fn flush(&self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_bar_prints_the_rate_in_whole_steps_a_second() {
        let screen = Screen::default();
        let target = ProgressDrawTarget::term_like(Box::new(screen.clone()));
        let bar = ProgressBar::with_draw_target(Some(1_000_000), target);
        bar.set_style(bar_style("simulate", "steps").expect("the template parses"));
        bar.set_position(386_981);
        bar.finish();
        let text = screen.0.lock().unwrap().clone();
        let line = text.lines().last().expect("the bar drew a line");
        assert!(line.starts_with("simulate ["), "{line}");
        let after = line.split("386981/1000000 steps ").nth(1).expect("pos/len");
        let (rate, rest) = after.split_once(' ').expect("a rate");
        assert!(rate.bytes().all(|b| b.is_ascii_digit()), "{line}");
        assert!(rest.starts_with("steps/s ETA "), "{line}");
    }

    #[test]
    fn a_stage_line_names_the_stage_and_when_it_began() {
        assert_eq!(
            stage_line("certify", "level 0: the structured SDPs", 1.25),
            "certify: level 0: the structured SDPs (at 1.2 s)"
        );
    }
}
