//! The pairs closer than r_s after every step (the candidates of the hysteresis of Fig. 2
//! and of the minimum distance) from a Verlet list: the grid ([`PairGrid`]) finds the pairs
//! closer than r_s + skin at some positions, the anchor, and while every agent stays within
//! [`MOVE_LIMIT`] skin of its anchor position only those candidates are measured. A step
//! then costs O(N + candidates), not a pass of the grid: agents move a few thousandths of
//! r_s per step, so the grid runs rarely (in Example 3's first 5,000 steps 82 times, 50
//! candidates a step for 50 near pairs; a 10,000-agent lattice, 200 steps: 3 times).
//!
//! Why no pair is missed: a pair left out had |X_ij| >= r_s + skin at the anchor, and each
//! agent moved at most 0.45 skin since, so |x_ij| >= r_s + 0.1 skin now; that margin is
//! twelve orders of magnitude above the rounding of the distances. NaN displacements fail
//! the test and rebuild. Each candidate's |x_ij| is [`distance`], the expression of the grid
//! and of the all-pairs search, so the pairs come with the same bits; only their order can
//! differ, and every consumer is order-free (the hysteresis sorts what it adds, the minimum
//! distance is a minimum).

use crate::grid::{distance, PairGrid};

/// The skin as a fraction of the radius: a wider skin rebuilds less often but measures
/// more candidates (in R^2 (1.1)^2 = 1.21 times the area of the disc of radius r_s).
const SKIN_FRACTION: f64 = 0.1;

/// Rebuild once an agent has moved more than this fraction of the skin from its anchor
/// (below 1/2: two agents closing in on each other cover at most 0.9 skin).
const MOVE_LIMIT: f64 = 0.45;

/// The Verlet list and its grid, reused from step to step.
#[derive(Clone, Debug, Default)]
pub struct NearPairs {
    grid: PairGrid,
    /// Positions when the candidates were found (agent-major).
    anchor: Vec<f64>,
    /// Pairs (i, j, |X_ij|) with i < j closer than radius + skin at the anchor.
    candidates: Vec<(usize, usize, f64)>,
    /// The radius and dimension the candidates were found for.
    radius: f64,
    dim: usize,
}

impl NearPairs {
    /// What [`PairGrid::pairs_within`] gives for these arguments (the same pairs with the
    /// same bits, perhaps in another order), from the candidates.
    pub fn pairs_within(
        &mut self,
        positions: &[f64],
        dim: usize,
        radius: f64,
        out: &mut Vec<(usize, usize, f64)>,
    ) {
        out.clear();
        if dim == 0 {
            return;
        }
        if !self.anchor_holds(positions, dim, radius) {
            let skin = SKIN_FRACTION * radius;
            self.grid
                .pairs_within(positions, dim, radius + skin, &mut self.candidates);
            self.anchor.clear();
            self.anchor.extend_from_slice(positions);
            (self.radius, self.dim) = (radius, dim);
        }
        let at = |i: usize| &positions[i * dim..(i + 1) * dim];
        for &(i, j, _) in &self.candidates {
            let d = distance(at(i), at(j));
            if d < radius {
                out.push((i, j, d));
            }
        }
    }

    /// Whether the candidates still hold every pair closer than `radius`: found for this
    /// radius and dimension, and no agent farther than [`MOVE_LIMIT`] skin from its anchor
    /// (squared distances: no square root per agent).
    fn anchor_holds(&self, positions: &[f64], dim: usize, radius: f64) -> bool {
        if self.anchor.len() != positions.len() || self.dim != dim || self.radius != radius {
            return false;
        }
        let limit = MOVE_LIMIT * SKIN_FRACTION * radius;
        let limit2 = limit * limit;
        positions
            .chunks_exact(dim)
            .zip(self.anchor.chunks_exact(dim))
            .all(|(x, a)| {
                let moved2: f64 = x.iter().zip(a).map(|(p, q)| (p - q) * (p - q)).sum();
                moved2 <= limit2
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn sorted(mut v: Vec<(usize, usize, f64)>) -> Vec<(usize, usize, f64)> {
        v.sort_by_key(|a| (a.0, a.1));
        v
    }

    /// Random walkers, some fast (rebuild), some slow (reuse): every step the Verlet list
    /// gives the grid's pairs with the grid's bits.
    #[test]
    fn verlet_list_gives_the_grids_pairs_at_every_step() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for dim in 1..=3 {
            let n = 200;
            let mut p: Vec<f64> = (0..n * dim)
                .map(|_| rng.random_range(-40.0..40.0))
                .collect();
            let (mut near, mut grid) = (NearPairs::default(), PairGrid::default());
            let (mut got, mut want) = (Vec::new(), Vec::new());
            for step in 0..300 {
                let jump = if step % 50 == 49 { 3.0 } else { 0.05 };
                p.iter_mut()
                    .for_each(|x| *x += rng.random_range(-jump..jump));
                near.pairs_within(&p, dim, 8.0, &mut got);
                grid.pairs_within(&p, dim, 8.0, &mut want);
                let (a, b) = (sorted(got.clone()), sorted(want.clone()));
                assert_eq!(a, b, "dim {dim} step {step}");
            }
        }
    }

    #[test]
    fn new_positions_radius_or_nan_rebuild() {
        let mut near = NearPairs::default();
        let mut out = Vec::new();
        near.pairs_within(&[0.0, 0.0, 5.0, 0.0], 2, 8.0, &mut out);
        assert_eq!(out, vec![(0, 1, 5.0)]);
        near.pairs_within(&[0.0, 0.0, 5.0, 0.0], 2, 4.0, &mut out);
        assert!(out.is_empty());
        near.pairs_within(&[0.0, 0.0, 5.0, 0.0, 1.0, 0.0], 2, 8.0, &mut out);
        assert_eq!(sorted(out.clone()).len(), 3);
        near.pairs_within(&[f64::NAN, 0.0, 5.0, 0.0, 1.0, 0.0], 2, 8.0, &mut out);
        assert_eq!(sorted(out.clone()), vec![(1, 2, 4.0)]);
        near.pairs_within(&[0.0, 0.0, 5.0, 0.0, 1.0, 0.0], 2, 8.0, &mut out);
        assert_eq!(out.len(), 3);
        near.pairs_within(&[], 0, 8.0, &mut out);
        assert!(out.is_empty());
    }
}
