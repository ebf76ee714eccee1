//! The memory guard (module `memory`) on cases built in code, without solving anything: a
//! perturbed complete graph K70 and a 401-agent ring with 400 chords under the structured
//! formulation are refused before their programs are built, and the refusal never suggests
//! the formulation already in use; where the concavity cells apply they answer first.

mod common;

use std::collections::BTreeMap;
use std::fmt::Write;

use formation_certifier::basis::SymMatPoly;
use formation_certifier::memory::{self, Advice};
use formation_certifier::problems::{build_margin, Sparsity};
use formation_certifier::{certify, CertifyError, CertifyOptions, Formulation, StructuredMargin};
use formation_core::{Poly, Scenario};

/// The machine of the reports: 22.9 GiB available (24,000,000 kB of MemAvailable).
const AVAILABLE: u64 = 24_000_000 << 10;

fn names(r: usize) -> Vec<String> {
    (1..=r).map(|k| format!("t{k}")).collect()
}

/// L_g (node 0 grounded) of the graph `edges` on n agents, edge e weighted
/// 1 + 0.1 t_(e mod r + 1).
fn grounded(n: usize, edges: &[(usize, usize)], r: usize) -> SymMatPoly {
    let names = names(r);
    let mut entries: BTreeMap<(usize, usize), Poly> = BTreeMap::new();
    let row = |v: usize| v.checked_sub(1);
    for (e, &(i, j)) in edges.iter().enumerate() {
        let w = Poly::parse(&format!("1 + 0.1*t{}", e % r + 1), &names).unwrap();
        for (x, y, sign) in [
            (row(i), row(i), 1.0),
            (row(j), row(j), 1.0),
            (row(i), row(j), -1.0),
        ] {
            if let (Some(x), Some(y)) = (x, y) {
                let slot = entries
                    .entry((x.min(y), x.max(y)))
                    .or_insert_with(|| Poly::zero(r));
                *slot = &*slot + &w.scale(sign);
            }
        }
    }
    SymMatPoly {
        dim: n - 1,
        nvars: r,
        entries,
    }
}

fn complete(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .collect()
}

/// A ring of n agents and `chords` chords drawn by a fixed linear congruential generator.
fn ring_with_chords(n: usize, chords: usize) -> Vec<(usize, usize)> {
    let mut edges: Vec<(usize, usize)> = (0..n)
        .map(|i| (i.min((i + 1) % n), i.max((i + 1) % n)))
        .collect();
    let mut state: u64 = 12345;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize % n
    };
    while edges.len() < n + chords {
        let (i, j) = (next(), next());
        let e = (i.min(j), i.max(j));
        if i != j && !edges.contains(&e) {
            edges.push(e);
        }
    }
    edges
}

/// Refused under the structured formulation (or the lifted program) at --r-degree 0: neither
/// the option in use nor a degree already 0 is suggested.
fn assert_structured_refusal(err: &str) {
    assert!(err.starts_with("the SDP ("), "{err}");
    assert!(!err.contains("--formulation structured"), "{err}");
    assert!(err.contains("already in use"), "{err}");
    assert!(!err.contains("--r-degree"), "{err}");
}

/// K70, two parameters (3 monomials per node): one clique of 69 nodes, 207 rows before term
/// sparsity. Refused before building; the built program (70 blocks of at most 104 rows) is
/// refused too, by the same advice.
#[test]
fn k70_structured_is_refused_and_never_told_to_use_structured() {
    let lg = grounded(70, &complete(70), 2);
    let dims = memory::margin_dims(&lg, 3, Sparsity::Cliques);
    assert_eq!(dims, vec![207]);
    let err = memory::check(&dims, Some(AVAILABLE), Advice::Structured { d_r: 0 }).unwrap_err();
    assert_structured_refusal(&err);
    let names = names(2);
    let disc = Poly::parse("1 - t1^2 - t2^2", &names).unwrap();
    let built = build_margin(&lg, &[disc], 0, Sparsity::Cliques, true);
    let built_dims = built.problem.solver_psd_dims();
    assert!(built_dims.iter().all(|&d| d <= 207), "{built_dims:?}");
    let err =
        memory::check(&built_dims, Some(AVAILABLE), Advice::Structured { d_r: 0 }).unwrap_err();
    assert_structured_refusal(&err);
}

/// K70 with one parameter: level 0 (one clique of 138 rows, about 4.5 GiB, measured within 3%
/// at N = 50) may run on that machine; the hierarchy's r_degree 2 (207 rows, 22.4 GiB, all
/// but 0.5 GiB of it) is refused, where it used to start.
#[test]
fn k70_with_one_parameter_runs_level0_but_not_the_r_degree_2_rung() {
    let lg = grounded(70, &complete(70), 1);
    let level0 = memory::margin_dims(&lg, 2, Sparsity::Cliques);
    assert!(memory::check(&level0, Some(AVAILABLE), Advice::Structured { d_r: 0 }).is_ok());
    let need = memory::estimated_bytes(&level0) as f64 / (1u64 << 30) as f64;
    assert!((4.0..5.0).contains(&need), "{need} GiB");
    let rung = memory::margin_dims(&lg, 3, Sparsity::Cliques);
    assert!(
        memory::estimated_bytes(&rung) < AVAILABLE,
        "below all of it ..."
    );
    let err = memory::check(&rung, Some(AVAILABLE), Advice::Structured { d_r: 0 }).unwrap_err();
    assert_structured_refusal(&err);
}

/// 401 agents, a ring and 400 random chords, two parameters: the chordal extension's cliques
/// alone ask for about 456 GiB; refused from L_g's pattern, without building the program
/// (which took 1.7 GB and 6 s).
#[test]
fn ring401_with_400_chords_is_refused_from_its_cliques() {
    let edges = ring_with_chords(401, 400);
    assert_eq!(edges.len(), 801);
    let lg = grounded(401, &edges, 2);
    let dims = memory::margin_dims(&lg, 3, Sparsity::Cliques);
    let need = memory::estimated_bytes(&dims);
    assert!(need > 10 * AVAILABLE, "{need}");
    let err = memory::check(&dims, Some(AVAILABLE), Advice::Structured { d_r: 0 }).unwrap_err();
    assert_structured_refusal(&err);
}

/// The same refusal through `certify` on a K70 scenario with `--no-cells`: bad input before any SDP
/// is built, whatever memory this machine has (the clique alone needs 22 GiB; skipped above
/// 28 GiB free).
#[test]
fn certify_refuses_a_k70_scenario_under_structured() {
    if memory::available_bytes().is_none_or(|b| b > 28 << 30) {
        eprintln!("skipped: more than 28 GiB available, the guard would let it run");
        return;
    }
    let s = complete_scenario(70, |e| format!("1 + 0.{}*t{}", 1 + e % 5, 1 + e % 2));
    // Without the cells (which answer K70 first, test below) the SDP is all there is.
    let options = CertifyOptions {
        formulation: Formulation::Structured,
        lambda2_cells: false,
        ..CertifyOptions::default()
    };
    match certify(&s, &options) {
        Err(CertifyError::BadInput { field, reason }) => {
            assert_eq!(field, "scenario");
            assert_structured_refusal(&reason);
        }
        other => panic!("{other:?}"),
    }
}

/// The lifted lambda_2 program (`--margin lambda2 --no-cells`) on K70 is refused before it is
/// built too (it was estimated only after 2.5 s and 174 MB of building), and the estimate
/// from the lifted pattern bounds the blocks actually built.
#[test]
fn the_lifted_program_is_estimated_before_it_is_built() {
    use formation_certifier::basis::laplacian_poly;
    use formation_certifier::lifted::{build_lifted_margin, lifted_dims, MeanLift};
    let s = complete_scenario(70, |e| format!("1 + 0.{}*t{}", 1 + e % 5, 1 + e % 2));
    let laplacian = laplacian_poly(&s);
    let order: Vec<usize> = (0..70).collect();
    let tree = MeanLift::balanced(&order);
    let dims = lifted_dims(&laplacian, &tree, &s.constraints, 0);
    let need = memory::estimated_bytes(&dims);
    if memory::available_bytes().is_none_or(|b| (b as f64) * memory::USABLE_SHARE > need as f64) {
        eprintln!(
            "skipped: this machine could hold {} for the lifted K70",
            memory::human(need)
        );
        return;
    }
    let options = CertifyOptions {
        structured_margin: StructuredMargin::Lambda2,
        lambda2_cells: false,
        ..CertifyOptions::default()
    };
    let started = std::time::Instant::now();
    match certify(&s, &options) {
        Err(CertifyError::BadInput { field, reason }) => {
            assert_eq!(field, "scenario");
            assert_structured_refusal(&reason);
        }
        other => panic!("{other:?}"),
    }
    eprintln!("refused in {:.2} s", started.elapsed().as_secs_f64());
    // A smaller team, to build: the estimate is an upper bound on every built block.
    let small = complete_scenario(12, |e| format!("1 + 0.{}*t{}", 1 + e % 5, 1 + e % 2));
    let laplacian = laplacian_poly(&small);
    let order: Vec<usize> = (0..12).collect();
    let tree = MeanLift::balanced(&order);
    let estimated = lifted_dims(&laplacian, &tree, &small.constraints, 0);
    let built = build_lifted_margin(&laplacian, &tree, &small.constraints, 0, true);
    let largest = estimated.iter().max().copied().unwrap_or(0);
    let built_dims = built.problem.solver_psd_dims();
    assert!(
        built_dims.iter().all(|&d| d <= largest),
        "{built_dims:?} vs {estimated:?}"
    );
    assert!(memory::estimated_bytes(&built_dims) <= memory::estimated_bytes(&estimated));
}

/// A complete graph in R^n: agents at 5.62 e_k, every pair 7.95 apart (within r_s = 8), each
/// edge weighted `weight(e)`, two parameters on the unit disc.
fn complete_scenario(n: usize, weight: impl Fn(usize) -> String) -> Scenario {
    let mut t = String::new();
    writeln!(
        t,
        "name = \"k{n}\"\n[model]\ndimension = {n}\nr_a = 0.75\nr_s = 8.0\nr_z = 2.5"
    )
    .unwrap();
    t.push_str("r_c = 0.9375\nd_s = 1.875\nepsilon = 0.1\n[uncertainty]\n");
    t.push_str("parameters = [\"t1\", \"t2\"]\nconstraints = [\"1 - t1^2 - t2^2\"]\n");
    t.push_str("bounds = [[-1.0, 1.0], [-1.0, 1.0]]\n[graph]\nedges = [\n");
    for (e, (i, j)) in complete(n).into_iter().enumerate() {
        let w = weight(e);
        writeln!(
            t,
            "  {{ between = [{}, {}], weight = \"{w}\" }},",
            i + 1,
            j + 1
        )
        .unwrap();
    }
    let path: Vec<String> = (1..n).map(|k| format!("[{k}, {}]", k + 1)).collect();
    writeln!(t, "]\n[formation]\nedges = [{}]", path.join(", ")).unwrap();
    t.push_str(&common::simplex_agents(n));
    t.push_str("[simulation]\ndt = 0.01\nt_final = 1.0\n");
    Scenario::from_toml_str(&t).unwrap()
}

/// The estimate that decides whether the cells go first in the default mode
/// (`CELLS_FIRST_BYTES`): the ring of 300 stays on its SDP (a few hundred MiB), the ring of
/// 3,000 (1.86 GB by the SDP) and K70 (one clique of 69 nodes) do not. Nothing is solved.
#[test]
fn the_cells_go_first_exactly_where_the_sdp_is_estimated_above_a_gibibyte() {
    use formation_certifier::basis::{default_ground_node, reduced_laplacian, BasisKind};
    use formation_certifier::CELLS_FIRST_BYTES;
    let estimate = |s: &Scenario, l: usize| {
        let node = default_ground_node(s);
        let lg = reduced_laplacian(s, BasisKind::Grounded { node });
        memory::estimated_bytes(&memory::margin_dims(&lg, l, Sparsity::Cliques))
    };
    let ring = |n| {
        let text = formation_certifier::ring::ring_scenario_toml(n).unwrap();
        Scenario::from_toml_str(&text).unwrap()
    };
    let (r300, r3000) = (estimate(&ring(300), 4), estimate(&ring(3000), 4));
    assert!(r300 < CELLS_FIRST_BYTES, "{r300}");
    assert!(r3000 > CELLS_FIRST_BYTES, "{r3000}");
    let k70 = complete_scenario(70, |e| format!("1 + 0.{}*t{}", 1 + e % 5, 1 + e % 2));
    assert!(estimate(&k70, 3) > 10 * CELLS_FIRST_BYTES);
}

/// K70 in the default mode and under `--formulation structured` (weights perturbed edge by
/// edge): answered by the concavity cells, which never build the 22 GiB clique, saying why.
#[test]
fn k70_is_certified_by_the_cells_without_building_its_sdp() {
    let perturbed = complete_scenario(70, |e| {
        let a = 1.0 + 0.01 * ((e * 37) % 17) as f64;
        let b = 0.05 + 0.01 * ((e * 11) % 13) as f64;
        format!("{a} + {b}*t{} - 0.03*t{}", 1 + e % 2, 2 - e % 2)
    });
    for options in [
        CertifyOptions::default(),
        CertifyOptions {
            formulation: Formulation::Structured,
            ..CertifyOptions::default()
        },
    ] {
        let r = certify(&perturbed, &options).unwrap();
        assert_eq!(r.formulation, "cells", "{:?}", r.notes);
        assert_eq!(r.verdict, formation_certifier::Verdict::Certified);
        assert!(r.lambda_lower_bound.is_some_and(|b| b > 0.0));
        let why = r.notes.iter().find(|n| n.contains("would need about"));
        assert!(why.is_some_and(|n| n.contains("GiB")), "{:?}", r.notes);
    }
}

/// K70 with quadratic weights 1 + c t_k^2 (c in 0.1..0.5): the concavity cells do not apply
/// and the grounded SDP would need 22.5 GiB, which used to end in a refusal. The weights'
/// floors (module `floors`) answer without an SDP: every weight is >= 1 on the box, so
/// lambda_2 >= lambda_2(K70) = 70, which is also the exact minimum (theta = 0, every weight 1).
#[test]
fn a_k70_with_quadratic_weights_is_certified_by_its_weights_floors() {
    let s = complete_scenario(70, |e| format!("1 + 0.{}*t{}^2", 1 + e % 5, 1 + e % 2));
    let r = certify(&s, &CertifyOptions::default()).unwrap();
    assert_eq!(
        r.verdict,
        formation_core::Verdict::Certified,
        "{:?}",
        r.notes
    );
    assert_eq!(r.formulation, "floors");
    let lower = r.lambda2_lower_bound.unwrap();
    assert!((70.0 * (1.0 - 1e-8)..=70.0).contains(&lower), "{lower}");
    // The sampled upper bound is a value of lambda_2 at a point of Omega (it was 64.2, below
    // the true minimum, before the sparse Lanczos kept its basis in 1-perp).
    assert!(r.lambda_upper_bound >= lower, "{}", r.lambda_upper_bound);
    assert_eq!(r.sdp_size.psd_dims, Vec::<usize>::new());
}

/// The same K70 with agent 70's edges weighted 0.5 t1 + 0.1 t2^2 (< 0 for t1 < 0): the
/// sampled witness proves the refutation, and level 0's 22.5 GiB SDP is not attempted (it
/// used to be refused by the memory guard: exit 2 where the answer is exit 4).
#[test]
fn a_k70_refuted_by_its_witness_solves_no_sdp() {
    let s = complete_scenario(70, |e| {
        if complete(70)[e].1 == 69 {
            "0.5*t1 + 0.1*t2^2".to_string()
        } else {
            format!("1 + 0.{}*t{}^2", 1 + e % 5, 1 + e % 2)
        }
    });
    let r = certify(&s, &CertifyOptions::default()).unwrap();
    assert_eq!(r.verdict, formation_core::Verdict::Refuted, "{:?}", r.notes);
    let w = r.witness_theta.clone().unwrap();
    assert!(s.in_omega(&w) && w[0] < 0.0, "{w:?}");
    assert!(r.witness_lambda_bound.unwrap() < 0.0);
    assert_eq!(r.solver_status, "none (no SDP)");
    assert!(
        r.notes.iter().any(|n| n.contains("is not solved")),
        "{:?}",
        r.notes
    );
}

/// Floors that prove nothing certify nothing: agent 70's weights 1 + 2 t1 t2 are >= 0 on the
/// unit disc but their floor over the box is -1, so L(floors) has no positive lambda_2 and
/// the SDP is next, which the guard refuses on this machine (skipped above 28 GiB free).
#[test]
fn floors_that_prove_nothing_leave_it_to_the_sdp() {
    if memory::available_bytes().is_none_or(|b| b > 28 << 30) {
        eprintln!("skipped: more than 28 GiB available, the guard would let it run");
        return;
    }
    let s = complete_scenario(70, |e| {
        if complete(70)[e].1 == 69 {
            "1 + 2*t1*t2".to_string()
        } else {
            format!("1 + 0.{}*t{}^2", 1 + e % 5, 1 + e % 2)
        }
    });
    match certify(&s, &CertifyOptions::default()) {
        Err(CertifyError::BadInput { field, reason }) => {
            assert_eq!(field, "scenario");
            assert_structured_refusal(&reason);
        }
        other => panic!("{other:?}"),
    }
}
