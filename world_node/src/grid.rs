//! Neighbour search with a uniform grid: every pair of agents closer than a radius r in
//! O(N + pairs in neighbouring cells), not O(N^2).
//!
//! Cells have side r on the first min(n, 3) coordinates (a pair closer than r in R^n is
//! closer than r in any projection, so those coordinates are enough; more would give 3^n
//! neighbouring cells). A pair closer than r lies in the same or in adjacent cells, so each
//! cell is compared with itself and with its "forward" neighbours (offsets o in {-1, 0, 1}^m
//! whose first non-zero entry is positive): every pair once.
//!
//! The cells are kept as a list sorted by their integer coordinates; for a fixed offset o
//! the target key + o grows with the key (lexicographic order is kept by adding a constant
//! vector), so one cursor per offset walks the list once: no hashing, no allocation once the
//! buffers have grown. Agents move little per step, so the previous step's order is nearly
//! sorted and the sort is close to linear.
//!
//! The distance of a pair is |x_i - x_j| summed over k = 0..n in order, the very expression
//! (and so the very bits) of [`crate::World::distance`] and of the all-pairs search it
//! replaces: decisions taken on it (hysteresis, minimum distance) do not change.

/// Grid coordinates of a cell (unused coordinates 0).
type Key = [i64; 3];

/// Reusable buffers of the search.
#[derive(Clone, Debug, Default)]
pub struct PairGrid {
    /// (cell, agent), sorted; kept between calls as the next sort's nearly sorted input.
    agents: Vec<(Key, u32)>,
    /// (cell, start, end) into `agents`.
    cells: Vec<(Key, usize, usize)>,
    /// One cursor into `cells` per forward offset.
    cursors: Vec<usize>,
    /// The forward offsets of the grid's dimension (computed once).
    offsets: Vec<Key>,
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

/// The offsets o in {-1, 0, 1}^m (padded to 3 with zeros) whose first non-zero entry is
/// positive.
fn forward_offsets(m: usize) -> Vec<Key> {
    let mut out = Vec::new();
    let range = |k: usize| if k < m { -1..=1 } else { 0..=0 };
    for a in range(0) {
        for b in range(1) {
            for c in range(2) {
                let o = [a, b, c];
                if o.iter().find(|&&v| v != 0).is_some_and(|&v| v > 0) {
                    out.push(o);
                }
            }
        }
    }
    out
}

fn add(k: Key, o: Key) -> Key {
    [
        k[0].saturating_add(o[0]),
        k[1].saturating_add(o[1]),
        k[2].saturating_add(o[2]),
    ]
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
                let target = add(key, *o);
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
        let cell_of = |i: usize| -> Key {
            let mut k = [0i64; 3];
            for (d, slot) in k.iter_mut().enumerate().take(dim.min(3)) {
                // `as` saturates; a non-finite coordinate lands in an extreme cell.
                *slot = (positions[i * dim + d] / side).floor() as i64;
            }
            k
        };
        if self.agents.len() != n {
            self.agents = (0..n as u32).map(|i| (cell_of(i as usize), i)).collect();
        } else {
            for entry in &mut self.agents {
                entry.0 = cell_of(entry.1 as usize);
            }
        }
        // (cell, id) pairs are distinct, so the order is fully determined. Most steps no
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
    fn no_agents_or_one_agent_means_no_pairs() {
        let mut grid = PairGrid::default();
        let mut out = vec![(0, 1, 0.0)];
        grid.pairs_within(&[], 2, 1.0, &mut out);
        assert!(out.is_empty());
        grid.pairs_within(&[1.0, 2.0], 2, 1.0, &mut out);
        assert!(out.is_empty());
    }
}
