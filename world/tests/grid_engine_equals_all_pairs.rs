//! The grid engine (neighbour search in cells of side r_s, metrics over edges and near
//! pairs) takes the very decisions and gives the very numbers of the all-pairs engine it
//! replaced, step by step and bit for bit: the edge changes (in order), the edge set, the
//! minimum distance, the collision-barrier switch-ons, the formation error and first
//! break. Teams that move fast enough to switch edges and enter r_z, below and above the
//! dense-connectivity limit.

use formation_core::Scenario;
use formation_world::generate::{swarm_toml, SwarmSpec};
use formation_world::metrics::{connectivity, RunMetrics, DENSE_CONNECTIVITY_MAX};
use formation_world::{EdgeSet, World};

/// What the all-pairs engine observed after a step.
#[derive(Debug, Default, PartialEq)]
struct Reference {
    min_distance: f64,
    activations: usize,
    active: Vec<(usize, usize)>,
    formation_error: f64,
    first_break: Option<(usize, usize)>,
}

impl Reference {
    fn observe(&mut self, w: &World) {
        let n = w.n_agents();
        let mut active = Vec::new();
        let mut err: f64 = 0.0;
        for i in 0..n {
            for j in i + 1..n {
                let d = w.distance(i, j);
                self.min_distance = self.min_distance.min(d);
                let linked = w.edges().contains(i, j);
                if linked && d < w.params().r_z {
                    if !self.active.contains(&(i, j)) {
                        self.activations += 1;
                    }
                    active.push((i, j));
                }
                if w.is_formation_pair(i, j) {
                    let y: f64 = (0..w.dimension())
                        .map(|k| {
                            (w.position(i)[k] - w.offset(i)[k] - w.position(j)[k] + w.offset(j)[k])
                                .powi(2)
                        })
                        .sum::<f64>()
                        .sqrt();
                    err = err.max(y);
                    if !linked && self.first_break.is_none() {
                        self.first_break = Some((i, j));
                    }
                }
            }
        }
        self.active = active;
        self.formation_error = err;
    }
}

fn swarm(n: usize, seed: u64, speed: f64) -> Scenario {
    let spec = SwarmSpec {
        seed,
        speed,
        ..SwarmSpec::new(n)
    };
    let mut s = Scenario::from_toml_str(&swarm_toml(&spec).unwrap()).unwrap();
    // Neighbouring columns head for each other: pairs enter r_z and Psi^c switches on.
    for a in &mut s.agents {
        let column = (a.offset[0] / 5.0).round() as i64;
        a.velocity[0] += if column % 2 == 0 { 12.0 } else { -12.0 };
    }
    s
}

fn run_both(s: &Scenario, steps: usize) -> (usize, usize) {
    let mut world = World::new(s, &s.theta);
    let mut reference = EdgeSet::new(
        s.n_agents(),
        s.radii.r_s,
        s.radii.epsilon,
        &s.weights_at(&s.theta),
    );
    let mut metrics = RunMetrics::new(&world, s.radii.d_s, s.radii.r_z);
    let mut observed = Reference {
        min_distance: f64::INFINITY,
        ..Default::default()
    };
    observed.observe(&world);
    let mut inputs = vec![0.0; s.n_agents() * s.dimension];
    let mut events = 0;
    for step in 0..steps {
        world.all_inputs(&mut inputs);
        let changes = world.step(&inputs);
        let expected = reference.update(|i, j| world.distance(i, j));
        assert_eq!(changes, expected, "step {step}");
        events += changes.added.len() + changes.removed.len();
        metrics.observe_step(&world, &changes);
        observed.observe(&world);
        assert_eq!(
            metrics.min_distance.to_bits(),
            observed.min_distance.to_bits()
        );
        assert_eq!(metrics.collision_barrier_activations, observed.activations);
        assert_eq!(
            metrics.formation_error.to_bits(),
            observed.formation_error.to_bits()
        );
        assert_eq!(
            metrics.first_formation_break.map(|(_, i, j)| (i, j)),
            observed.first_break
        );
    }
    let mine: Vec<_> = world.edges().edges().collect();
    let theirs: Vec<_> = reference.edges().collect();
    assert_eq!(mine, theirs);
    (events, observed.activations)
}

#[test]
fn a_fast_team_below_the_dense_limit_switches_edges_exactly_as_over_all_pairs() {
    let s = swarm(60, 3, 15.0);
    let (events, activations) = run_both(&s, 300);
    // The comparison means something only if edges switched and barriers switched on.
    assert!(
        events > 20,
        "{events} edge events, {activations} activations"
    );
    assert!(
        activations > 0,
        "{events} edge events, {activations} activations"
    );
}

#[test]
fn a_fast_team_above_the_dense_limit_switches_edges_exactly_as_over_all_pairs() {
    let s = swarm(DENSE_CONNECTIVITY_MAX + 72, 5, 15.0);
    let (events, activations) = run_both(&s, 200);
    assert!(
        events > 20,
        "{events} edge events, {activations} activations"
    );
    assert!(
        activations > 0,
        "{events} edge events, {activations} activations"
    );
}

#[test]
fn the_sparse_connectivity_of_a_large_team_agrees_with_the_dense_solve() {
    let s = swarm(400, 1, 1.0);
    let world = World::new(&s, &s.theta);
    let edges: Vec<_> = world.edges().edges().collect();
    let dense = formation_core::graph::restricted_min_eigenvalue(
        &formation_core::graph::laplacian(s.n_agents(), edges),
    );
    let sparse = connectivity(&world);
    assert!(
        (dense - sparse).abs() < 1e-9 * dense.abs().max(1.0),
        "{dense} vs {sparse}"
    );
}
