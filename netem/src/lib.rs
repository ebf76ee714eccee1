//! Delay, jitter and reordering for `launch.sh --impair`, as `tc qdisc ... netem` would give
//! them: the kernels of these machines have no `sch_netem`, so an iptables NFQUEUE rule hands
//! each arriving packet to `link_impair`, which holds it in a [`DelayLine`] and accepts it when
//! it is due. Pure logic here (unit-tested); the netlink shell is `main.rs`.

use rand::Rng;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

/// netem's `delay D J reorder P`: each packet waits `D` plus a uniform draw in `[-J, J]`
/// (so, as with netem, jitter alone reorders packets), except that with probability `P` a
/// packet goes at once, overtaking the delayed ones (netem's `reorder`, which also needs a
/// delay to mean anything).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impairment {
    pub delay: Duration,
    pub jitter: Duration,
    pub reorder: f64,
}

/// Why an [`Impairment`] is refused; the message names the field.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ImpairmentError {
    #[error(
        "jitter: {jitter:?} exceeds the delay {delay:?} (a packet cannot leave before it arrives)"
    )]
    JitterAboveDelay { delay: Duration, jitter: Duration },
    #[error("reorder: {0} is not a probability in [0, 1)")]
    ReorderNotProbability(f64),
    #[error("reorder: needs a delay (reordered packets overtake delayed ones)")]
    ReorderWithoutDelay,
}

impl Impairment {
    pub fn new(delay: Duration, jitter: Duration, reorder: f64) -> Result<Self, ImpairmentError> {
        if jitter > delay {
            return Err(ImpairmentError::JitterAboveDelay { delay, jitter });
        }
        if !(0.0..1.0).contains(&reorder) {
            return Err(ImpairmentError::ReorderNotProbability(reorder));
        }
        if reorder > 0.0 && delay.is_zero() {
            return Err(ImpairmentError::ReorderWithoutDelay);
        }
        Ok(Self {
            delay,
            jitter,
            reorder,
        })
    }

    /// How long one packet waits.
    pub fn draw(&self, rng: &mut impl Rng) -> Duration {
        if self.reorder > 0.0 && rng.random_bool(self.reorder) {
            return Duration::ZERO;
        }
        if self.jitter.is_zero() {
            return self.delay;
        }
        let jitter = self.jitter.as_secs_f64();
        let offset = rng.random_range(-jitter..=jitter);
        Duration::from_secs_f64((self.delay.as_secs_f64() + offset).max(0.0))
    }
}

/// Packets held until they are due, released in order of due time (ties in order of
/// arrival, so a constant delay never reorders).
#[derive(Debug)]
pub struct DelayLine<T> {
    heap: BinaryHeap<Reverse<Held<T>>>,
    arrivals: u64,
}

/// One held packet, ordered by (due, arrival number) only.
#[derive(Debug)]
struct Held<T> {
    due: Instant,
    number: u64,
    item: T,
}

impl<T> Held<T> {
    fn key(&self) -> (Instant, u64) {
        (self.due, self.number)
    }
}

impl<T> PartialEq for Held<T> {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl<T> Eq for Held<T> {}

impl<T> PartialOrd for Held<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl<T> Ord for Held<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key().cmp(&other.key())
    }
}

impl<T> Default for DelayLine<T> {
    fn default() -> Self {
        Self {
            heap: BinaryHeap::new(),
            arrivals: 0,
        }
    }
}

impl<T> DelayLine<T> {
    pub fn push(&mut self, due: Instant, item: T) {
        let number = self.arrivals;
        self.arrivals += 1;
        self.heap.push(Reverse(Held { due, number, item }));
    }

    /// When the next packet is due, if any is held.
    pub fn next_due(&self) -> Option<Instant> {
        self.heap.peek().map(|Reverse(held)| held.due)
    }

    /// The next packet due at or before `now`.
    pub fn pop_due(&mut self, now: Instant) -> Option<T> {
        if self.next_due()? > now {
            return None;
        }
        self.heap.pop().map(|Reverse(held)| held.item)
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn bad_settings_are_refused_naming_the_field() {
        let err = Impairment::new(MS, 2 * MS, 0.0).unwrap_err();
        assert!(err.to_string().starts_with("jitter:"), "{err}");
        let err = Impairment::new(MS, MS, 1.0).unwrap_err();
        assert!(err.to_string().starts_with("reorder:"), "{err}");
        let err = Impairment::new(MS, MS, f64::NAN).unwrap_err();
        assert!(err.to_string().starts_with("reorder:"), "{err}");
        assert_eq!(
            Impairment::new(Duration::ZERO, Duration::ZERO, 0.05),
            Err(ImpairmentError::ReorderWithoutDelay)
        );
    }

    #[test]
    fn delays_stay_within_the_jitter_and_average_the_delay() {
        let impairment = Impairment::new(2 * MS, MS, 0.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let draws: Vec<f64> = (0..10_000)
            .map(|_| impairment.draw(&mut rng).as_secs_f64())
            .collect();
        assert!(draws.iter().all(|d| (0.001..=0.003).contains(d)));
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        assert!((mean - 0.002).abs() < 2e-5, "mean {mean}");
        // Uniform on [1, 3] ms: about a quarter below 1.5 ms.
        let low = draws.iter().filter(|d| **d < 0.0015).count();
        assert!((2300..2700).contains(&low), "{low} of 10000 below 1.5 ms");
    }

    #[test]
    fn reorder_sends_that_share_at_once() {
        let impairment = Impairment::new(2 * MS, Duration::ZERO, 0.05).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let draws: Vec<Duration> = (0..20_000).map(|_| impairment.draw(&mut rng)).collect();
        let at_once = draws.iter().filter(|d| d.is_zero()).count();
        assert!((900..1100).contains(&at_once), "{at_once} of 20000 at once");
        assert!(draws.iter().all(|d| d.is_zero() || *d == 2 * MS));
    }

    #[test]
    fn the_line_releases_by_due_time_and_keeps_arrival_order_on_ties() {
        let t0 = Instant::now();
        let mut line = DelayLine::default();
        line.push(t0 + 3 * MS, "c");
        line.push(t0 + MS, "a");
        line.push(t0 + 3 * MS, "d");
        line.push(t0 + 2 * MS, "b");
        assert_eq!(line.next_due(), Some(t0 + MS));
        assert_eq!(line.pop_due(t0), None);
        let mut out = Vec::new();
        while let Some(item) = line.pop_due(t0 + 3 * MS) {
            out.push(item);
        }
        assert_eq!(out, ["a", "b", "c", "d"]);
        assert!(line.is_empty());
        assert_eq!(line.next_due(), None);
    }
}
