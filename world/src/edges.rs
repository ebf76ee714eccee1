//! The switching edge set E(t) of Fig. 2 with hysteresis: a pair becomes an edge when
//! |x_ij| < r_s - epsilon and stops being one when |x_ij| >= r_s. Edges of the initial
//! uncertain graph carry G_ij(t0, theta); every edge added for t > t0 weighs 1 (paper,
//! Example 2), including an initial edge that broke and came back (our decision: the
//! paper defines G(t0, theta) only for the initial graph).

/// A link of agent i to neighbour `j` with weight G_ij.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    pub j: usize,
    pub weight: f64,
}

/// Weight of edges added after t0.
pub const NEW_EDGE_WEIGHT: f64 = 1.0;

/// Adjacency lists, each sorted by neighbour id.
#[derive(Clone, Debug)]
pub struct EdgeSet {
    adjacency: Vec<Vec<Link>>,
    add_below: f64,
    remove_at: f64,
}

/// Edges that changed in one update, as (i, j) with i < j.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EdgeChanges {
    pub added: Vec<(usize, usize)>,
    pub removed: Vec<(usize, usize)>,
}

impl EdgeChanges {
    pub fn is_empty(&self) -> bool {
        self.added.is_empty() && self.removed.is_empty()
    }
}

impl EdgeSet {
    /// The initial edge set with its realised weights (i, j, G_ij(t0, theta)).
    pub fn new(n: usize, r_s: f64, epsilon: f64, initial: &[(usize, usize, f64)]) -> Self {
        let mut set = EdgeSet {
            adjacency: vec![Vec::new(); n],
            add_below: r_s - epsilon,
            remove_at: r_s,
        };
        for &(i, j, w) in initial {
            set.insert(i, j, w);
        }
        set
    }

    /// Current neighbours of i, sorted by id.
    pub fn neighbors(&self, i: usize) -> &[Link] {
        &self.adjacency[i]
    }

    pub fn contains(&self, i: usize, j: usize) -> bool {
        self.adjacency[i].binary_search_by_key(&j, |l| l.j).is_ok()
    }

    /// All edges (i, j, w) with i < j.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.adjacency.iter().enumerate().flat_map(|(i, links)| {
            links
                .iter()
                .filter(move |l| l.j > i)
                .map(move |l| (i, l.j, l.weight))
        })
    }

    pub fn edge_count(&self) -> usize {
        self.adjacency.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// Applies the hysteresis given the pairs closer than r_s (`near`: (i, j, |x_ij|) with
    /// i < j, any order, every such pair) and `distance(i, j) = |x_ij|` for the current
    /// edges: O(|E| + |near|). Same result as [`EdgeSet::update`] over all pairs: a pair
    /// is added only below r_s - epsilon < r_s (so it is in `near`) and removed only if it
    /// is an edge; `changes` lists pairs in (i, j) order, as the all-pairs loop does.
    pub fn update_near(
        &mut self,
        near: &[(usize, usize, f64)],
        distance: impl Fn(usize, usize) -> f64,
    ) -> EdgeChanges {
        let mut changes = EdgeChanges::default();
        for (i, j, _) in self.edges() {
            if distance(i, j) >= self.remove_at {
                changes.removed.push((i, j));
            }
        }
        for &(i, j, d) in near {
            if d < self.add_below && !self.contains(i, j) {
                changes.added.push((i, j));
            }
        }
        changes.added.sort_unstable();
        for &(i, j) in &changes.removed {
            self.remove(i, j);
        }
        for &(i, j) in &changes.added {
            self.insert(i, j, NEW_EDGE_WEIGHT);
        }
        changes
    }

    /// Applies the hysteresis to every pair, given `distance(i, j) = |x_ij|`: O(N^2), the
    /// reference [`EdgeSet::update_near`] is tested against.
    pub fn update(&mut self, distance: impl Fn(usize, usize) -> f64) -> EdgeChanges {
        let mut changes = EdgeChanges::default();
        let n = self.adjacency.len();
        for i in 0..n {
            for j in i + 1..n {
                let d = distance(i, j);
                let present = self.contains(i, j);
                if present && d >= self.remove_at {
                    self.remove(i, j);
                    changes.removed.push((i, j));
                } else if !present && d < self.add_below {
                    self.insert(i, j, NEW_EDGE_WEIGHT);
                    changes.added.push((i, j));
                }
            }
        }
        changes
    }

    fn insert(&mut self, i: usize, j: usize, w: f64) {
        for (a, b) in [(i, j), (j, i)] {
            let list = &mut self.adjacency[a];
            if let Err(pos) = list.binary_search_by_key(&b, |l| l.j) {
                list.insert(pos, Link { j: b, weight: w });
            }
        }
    }

    fn remove(&mut self, i: usize, j: usize) {
        for (a, b) in [(i, j), (j, i)] {
            let list = &mut self.adjacency[a];
            if let Ok(pos) = list.binary_search_by_key(&b, |l| l.j) {
                list.remove(pos);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hysteresis_adds_below_rs_minus_epsilon_and_removes_at_rs() {
        let mut set = EdgeSet::new(2, 8.0, 0.1, &[]);
        // In the band [r_s - eps, r_s): no new edge.
        assert!(set.update(|_, _| 7.95).is_empty());
        let c = set.update(|_, _| 7.89);
        assert_eq!(c.added, vec![(0, 1)]);
        assert_eq!(
            set.neighbors(0),
            &[Link {
                j: 1,
                weight: NEW_EDGE_WEIGHT
            }]
        );
        // Back in the band: the edge stays.
        assert!(set.update(|_, _| 7.99).is_empty());
        assert!(set.contains(1, 0));
        let c = set.update(|_, _| 8.0);
        assert_eq!(c.removed, vec![(0, 1)]);
        assert!(!set.contains(0, 1));
    }

    #[test]
    fn initial_weights_are_kept_and_a_returning_edge_weighs_one() {
        let mut set = EdgeSet::new(3, 8.0, 0.1, &[(0, 2, 3.5), (0, 1, 2.0)]);
        assert_eq!(
            set.neighbors(0),
            &[Link { j: 1, weight: 2.0 }, Link { j: 2, weight: 3.5 }]
        );
        assert_eq!(set.neighbors(2), &[Link { j: 0, weight: 3.5 }]);
        let far = |i: usize, j: usize| if (i, j) == (0, 2) { 9.0 } else { 5.0 };
        let c = set.update(far);
        assert_eq!(c.removed, vec![(0, 2)]);
        assert_eq!(c.added, vec![(1, 2)]);
        set.update(|_, _| 1.0);
        assert_eq!(set.neighbors(0)[1], Link { j: 2, weight: 1.0 });
        assert_eq!(set.edge_count(), 3);
        let all: Vec<_> = set.edges().collect();
        assert_eq!(all, vec![(0, 1, 2.0), (0, 2, 1.0), (1, 2, 1.0)]);
    }
}
