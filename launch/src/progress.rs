//! The progress line shown while a run goes on: the latest `world: k/K steps (p%), rate, ETA`
//! line of the world's log.

/// The latest progress line in `log` (from `world: ` to the end of its line), if any.
pub fn latest_progress(log: &str) -> Option<&str> {
    log.lines().rev().find_map(progress_in)
}

/// `world: k/K steps...` within one line.
fn progress_in(line: &str) -> Option<&str> {
    line.match_indices("world: ").find_map(|(at, _)| {
        let rest = &line[at + "world: ".len()..];
        let rest = skip_digits(rest).strip_prefix('/')?;
        skip_digits(rest)
            .starts_with(" steps")
            .then_some(&line[at..])
    })
}

fn skip_digits(s: &str) -> &str {
    s.trim_start_matches(|c: char| c.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latest_progress_line_wins() {
        let log = "INFO world: 100/1000 steps (10%), 900 steps/s, ETA 1 s\n\
                   INFO world: certificate received\n\
                   \u{1b}[2mINFO\u{1b}[0m world: 200/1000 steps (20%), 950 steps/s, ETA 1 s\n\
                   INFO agent: done\n";
        assert_eq!(
            latest_progress(log),
            Some("world: 200/1000 steps (20%), 950 steps/s, ETA 1 s")
        );
    }

    #[test]
    fn no_progress_line_is_none() {
        assert_eq!(latest_progress("world: starting\nworld: 3 agents\n"), None);
        assert_eq!(latest_progress(""), None);
    }
}
