//! Neighbour search with a uniform grid: every pair of agents closer than a radius r in
//! O(N + pairs in neighbouring cells), not O(N^2).
//!
//! Cells have side r on the first min(n, 3) coordinates (a pair closer than r in R^n is
//! closer than r in any projection, so those coordinates are enough; more would give 3^n
//! neighbouring cells). A pair closer than r lies in the same or in adjacent cells, so each
//! cell is compared with itself and with its "forward" neighbours (offsets o in {-1, 0, 1}^m
//! whose first non-zero entry is positive): every pair once.
//!
//! The cells are kept as a list sorted by their key; for a fixed offset o the target key + o
//! grows with the key, so one cursor per offset walks the list once: no hashing, no
//! allocation once the buffers have grown. Agents move little per step, so the previous
//! step's order is nearly sorted and the sort is close to linear.
//!
//! A key packs a cell's m <= 3 integer coordinates into one u64, 21 bits each, counted from
//! the smallest cell of the step plus one and clamped to [1, 2^21 - 2]: adding an offset in
//! {-1, 0, 1} then never carries into the next field, so key + o is one integer addition and
//! the numeric order of keys is the lexicographic order of the cells. The clamp is monotone
//! and never widens a gap, so agents in the same or adjacent cells still are (a team spread
//! over more than 2^21 cells, about 10^7 r_s, or a non-finite coordinate, only merges far
//! cells: more candidates, the same pairs). One word per key, not three: at N = 50 the
//! profile put most of the search on comparing three-word keys rebuilt on the stack (a
//! store-forwarding stall per cell and offset).
//!
//! The distance of a pair is |x_i - x_j| summed over k = 0..n in order, the very expression
//! (and so the very bits) of [`crate::World::distance`] and of the all-pairs search it
//! replaces: decisions taken on it (hysteresis, minimum distance) do not change.

/// Bits per packed cell coordinate (three fit in a u64).
const FIELD_BITS: u32 = 21;
/// The largest packed coordinate; 0 and 2^21 - 1 stay free for the offsets -1 and +1.
const FIELD_MAX: i64 = (1 << FIELD_BITS) - 2;

/// Reusable buffers of the search.
#[derive(Clone, Debug, Default)]
pub struct PairGrid {
    /// Each agent's cell in integer coordinates (unused coordinates 0), by agent id.
    cell_of: Vec<[i64; 3]>,
    /// (key, agent), sorted; kept between calls as the next sort's nearly sorted input.
    agents: Vec<(u64, u32)>,
    /// (key, start, end) into `agents`.
    cells: Vec<(u64, usize, usize)>,
    /// One cursor into `cells` per forward offset.
    cursors: Vec<usize>,
    /// The forward offsets of the grid's dimension as key increments (computed once).
    offsets: Vec<u64>,
    offsets_dim: usize,
}

/// |a - b| summed in coordinate order.
#[inline]
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    for k in 0..a.len() {
        let d = a[k] - b[k];
        s += d * d;
    }
    s.sqrt()
}

/// `q.floor() as i64` (saturating, NaN to 0) without the call to libm's floor, which the
/// baseline x86-64 target has no instruction for: truncation rounds up exactly the negative
/// non-integers, and a q beyond 2^52 in magnitude is an integer already.
#[inline]
fn floor_i64(q: f64) -> i64 {
    let t = q as i64;
    if (t as f64) > q {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The offsets o in {-1, 0, 1}^m (padded to 3 with zeros) whose first non-zero entry is
/// positive, as increments of a packed key.
fn forward_offsets(m: usize) -> Vec<u64> {
    let mut out = Vec::new();
    let range = |k: usize| if k < m { -1..=1 } else { 0..=0 };
    for a in range(0) {
        for b in range(1) {
            for c in range(2) {
                let o: [i64; 3] = [a, b, c];
                if o.iter().find(|&&v| v != 0).is_some_and(|&v| v > 0) {
                    let step = (a << (2 * FIELD_BITS)) + (b << FIELD_BITS) + c;
                    out.push(step as u64);
                }
            }
        }
    }
    out
}

/// The key of `cell`, each coordinate counted from `low` (the smallest of the step) plus one.
fn pack(cell: [i64; 3], low: [i64; 3]) -> u64 {
    let field = |k: usize| {
        cell[k]
            .saturating_sub(low[k])
            .saturating_add(1)
            .min(FIELD_MAX) as u64
    };
    (field(0) << (2 * FIELD_BITS)) | (field(1) << FIELD_BITS) | field(2)
}

impl PairGrid {
    /// Every pair (i, j, |x_i - x_j|) with i < j and |x_i - x_j| < `radius` into `out`
    /// (cleared first), in no particular order. `positions` is agent-major with `dim`
    /// coordinates per agent.
    pub fn pairs_within(
        &mut self,
        positions: &[f64],
        dim: usize,
        radius: f64,
        out: &mut Vec<(usize, usize, f64)>,
    ) {
        out.clear();
        let n = positions.len().checked_div(dim).unwrap_or(0);
        self.sort_into_cells(positions, dim, n, radius);
        if self.offsets.is_empty() || self.offsets_dim != dim.min(3) {
            self.offsets_dim = dim.min(3);
            self.offsets = forward_offsets(self.offsets_dim);
        }
        self.cursors.clear();
        self.cursors.resize(self.offsets.len(), 0);
        let at = |i: u32| &positions[i as usize * dim..(i as usize + 1) * dim];
        let mut emit = |a: u32, b: u32| {
            let d = distance(at(a), at(b));
            if d < radius {
                let (i, j) = if a < b { (a, b) } else { (b, a) };
                out.push((i as usize, j as usize, d));
            }
        };
        for c in 0..self.cells.len() {
            let (key, start, end) = self.cells[c];
            for x in start..end {
                for y in x + 1..end {
                    emit(self.agents[x].1, self.agents[y].1);
                }
            }
            for (o, cursor) in self.offsets.iter().zip(self.cursors.iter_mut()) {
                let target = key + o;
                while *cursor < self.cells.len() && self.cells[*cursor].0 < target {
                    *cursor += 1;
                }
                let Some(&(k2, s2, e2)) = self.cells.get(*cursor) else {
                    continue;
                };
                if k2 != target {
                    continue;
                }
                for x in start..end {
                    for y in s2..e2 {
                        emit(self.agents[x].1, self.agents[y].1);
                    }
                }
            }
        }
    }

    /// Assigns every agent its cell and groups the agents by cell.
    fn sort_into_cells(&mut self, positions: &[f64], dim: usize, n: usize, side: f64) {
        let m = dim.min(3);
        self.cell_of.clear();
        self.cell_of.extend((0..n).map(|i| {
            let mut k = [0i64; 3];
            for (d, slot) in k.iter_mut().enumerate().take(m) {
                *slot = floor_i64(positions[i * dim + d] / side);
            }
            k
        }));
        let low = self.cell_of.iter().fold([i64::MAX; 3], |low, c| {
            [low[0].min(c[0]), low[1].min(c[1]), low[2].min(c[2])]
        });
        if self.agents.len() != n {
            self.agents = (0..n as u32).map(|i| (0, i)).collect();
        }
        for entry in &mut self.agents {
            entry.0 = pack(self.cell_of[entry.1 as usize], low);
        }
        // (key, id) pairs are distinct, so the order is fully determined. Most steps no
        // agent changes cell and the check is all the work.
        if !self.agents.is_sorted() {
            self.agents.sort_unstable();
        }
        self.cells.clear();
        let mut start = 0;
        for x in 1..=self.agents.len() {
            if x == self.agents.len() || self.agents[x].0 != self.agents[start].0 {
                self.cells.push((self.agents[start].0, start, x));
                start = x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute(positions: &[f64], dim: usize, r: f64) -> Vec<(usize, usize, f64)> {
        let n = positions.len() / dim;
        let mut out = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let d = distance(
                    &positions[i * dim..(i + 1) * dim],
                    &positions[j * dim..(j + 1) * dim],
                );
                if d < r {
                    out.push((i, j, d));
                }
            }
        }
        out
    }

    #[test]
    fn forward_offsets_cover_each_neighbouring_cell_once() {
        assert_eq!(forward_offsets(1).len(), 1);
        assert_eq!(forward_offsets(2).len(), 4);
        assert_eq!(forward_offsets(3).len(), 13);
    }

    #[test]
    fn grid_finds_exactly_the_pairs_of_the_all_pairs_search_in_any_dimension() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for dim in 1..=5 {
            let mut grid = PairGrid::default();
            for round in 0..4 {
                // Clustered points, negative coordinates, points on cell boundaries.
                let n = 300;
                let mut p: Vec<f64> = (0..n * dim)
                    .map(|_| rng.random_range(-30.0..30.0))
                    .collect();
                p[0] = 8.0;
                p[dim] = 16.0 - 1e-12;
                let r = 8.0;
                let mut got = Vec::new();
                grid.pairs_within(&p, dim, r, &mut got);
                got.sort_by_key(|a| (a.0, a.1));
                assert_eq!(got, brute(&p, dim, r), "dim {dim} round {round}");
            }
        }
    }

    #[test]
    fn floor_without_libm_is_floor() {
        let edge = [
            0.5, -0.5, 2.0, -2.0, 1e-300, -1e-300, 4.5e15, -4.5e15, 0.0, -0.0,
        ];
        let far = [
            9.3e18,
            -9.3e18,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let awkward = [
            f64::NAN,
            f64::MAX,
            f64::MIN,
            9.223372036854775e18,
            -9.223372036854776e18,
        ];
        for q in edge.into_iter().chain(far).chain(awkward) {
            assert_eq!(floor_i64(q), q.floor() as i64, "{q}");
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let q: f64 = rng.random_range(-1e6..1e6);
            assert_eq!(floor_i64(q), q.floor() as i64, "{q}");
        }
    }

    #[test]
    fn far_apart_and_non_finite_positions_still_give_every_pair() {
        // Clusters 1e300 apart span more cells than a key field holds: the clamp merges
        // far cells, which must cost candidates only, never a pair.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut p = Vec::new();
        for centre in [-1e300, -3e7, 0.0, 2.5e7, 1e300] {
            for _ in 0..20 {
                p.push(centre + rng.random_range(-20.0..20.0));
                p.push(rng.random_range(-20.0..20.0));
            }
        }
        p.extend([f64::NAN, 0.0, f64::INFINITY, 1.0, f64::NEG_INFINITY, 1.0]);
        let mut grid = PairGrid::default();
        let mut got = Vec::new();
        grid.pairs_within(&p, 2, 8.0, &mut got);
        got.sort_by_key(|a| (a.0, a.1));
        assert_eq!(got, brute(&p, 2, 8.0));
        assert!(got.len() > 100, "{}", got.len());
    }

    #[test]
    fn no_agents_or_one_agent_means_no_pairs() {
        let mut grid = PairGrid::default();
        let mut out = vec![(0, 1, 0.0)];
        grid.pairs_within(&[], 2, 1.0, &mut out);
        assert!(out.is_empty());
        grid.pairs_within(&[1.0, 2.0], 2, 1.0, &mut out);
        assert!(out.is_empty());
    }
}
