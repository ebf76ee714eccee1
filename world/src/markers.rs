//! The live view: the world as a `visualization_msgs/MarkerArray` (RViz2, Foxglove), built
//! by a pure function of the world and the scenario; `world_node run` only publishes it.
//!
//! Namespaces and ids are fixed, so each array replaces the last one in place: agent I is
//! id I in `agents`, `safety` and `sensing`; the three edge kinds are ids 0, 1, 2 of
//! `edges` (an empty kind is sent as DELETE); the first array of a run starts with a
//! DELETEALL, so nothing of an earlier run stays on screen.
//!
//! | ns | what | shape | colour |
//! |---|---|---|---|
//! | `agents` | body, radius r_a (Fig. 2) | disc (sphere in 3-D) | blue |
//! | `safety` | radius d_s / 2 around each agent: two regions overlap iff \|x_ij\| < d_s (Problem 1's safety) | translucent disc | red |
//! | `sensing` | radius r_s (optional) | faint disc | grey |
//! | `edges` 0 | edges of E(t) in E^f | lines | green |
//! | `edges` 1 | other edges of E(t0) | lines | light grey |
//! | `edges` 2 | edges added after t0 (weight 1) | lines | orange |
//! | `ghost` | the desired formation x_i = c + tau_i - mean(tau), c the centroid | translucent discs | lavender |
//! | `ghost_edges` | E^f of the ghost | translucent lines | lavender |
//! | `labels` | agent I's id `I` (as in `agent_I`), on top of its disc | text facing the viewer | white |
//! | `critical` 0 | bridges under uncertainty of the latest robust margin (`--edge-events`) | wide lines under the edges | red |
//! | `critical` 1 | its other links whose loss drops the certified margin most | wide lines under the edges | yellow |
//!
//! Positions use the first three coordinates (z = 0 in 2-D, y = z = 0 in 1-D).
//!
//! The `critical` lists are drawn only when the scene has a [`CriticalHighlight`] (a world
//! that follows `/formation/margin`); a margin names the links of the graph it was certified
//! for, which can lag E(t) by a few steps, so only those still in E(t) are drawn.
//!
//! Size: the labels add one TEXT_VIEW_FACING marker per agent, 232 bytes of CDR each: an
//! array of Example 2 at t0 grows from 5,593 to 6,985 bytes, Example 3's from 40,537 to
//! 52,137 (`labels_cost_a_few_hundred_bytes_per_agent` prints them).

use formation_core::Scenario;
use formation_msgs::builtin_interfaces::Time;
use formation_msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use formation_msgs::std_msgs::{ColorRGBA, Header};
use formation_msgs::visualization_msgs::{Marker, MarkerArray};
use formation_msgs::RobustMargin;

use crate::World;

/// The frame every marker is in.
pub const FRAME: &str = "world";

/// Edge kinds, the ids of their `edges` markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeKind {
    /// In E^f (Assumption 2: E^f is a subset of E(t0)).
    Formation = 0,
    /// In E(t0), not in E^f.
    Initial = 1,
    /// Not in E(t0): added by the hysteresis after t0 (weight 1).
    Added = 2,
}

impl EdgeKind {
    pub const ALL: [EdgeKind; 3] = [EdgeKind::Formation, EdgeKind::Initial, EdgeKind::Added];

    pub fn color(self) -> ColorRGBA {
        match self {
            EdgeKind::Formation => rgba(0.1, 0.75, 0.2, 1.0),
            EdgeKind::Initial => rgba(0.7, 0.7, 0.7, 1.0),
            EdgeKind::Added => rgba(1.0, 0.55, 0.0, 1.0),
        }
    }
}

pub const AGENT_COLOR: ColorRGBA = rgba(0.15, 0.35, 1.0, 1.0);
pub const SAFETY_COLOR: ColorRGBA = rgba(1.0, 0.2, 0.2, 0.25);
pub const SENSING_COLOR: ColorRGBA = rgba(0.5, 0.5, 0.5, 0.06);
pub const GHOST_COLOR: ColorRGBA = rgba(0.6, 0.55, 1.0, 0.35);
pub const BRIDGE_COLOR: ColorRGBA = rgba(0.9, 0.1, 0.1, 0.8);
pub const WEAKEST_COLOR: ColorRGBA = rgba(1.0, 0.85, 0.0, 0.8);
/// White on the blue disc: readable on RViz2's dark grey and on Foxglove's light and dark themes.
pub const LABEL_COLOR: ColorRGBA = rgba(1.0, 1.0, 1.0, 1.0);

const fn rgba(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

/// Thickness of the discs in 2-D (m) and width of the lines, as fractions of r_a.
const DISC_HEIGHT: f64 = 0.05;
const LINE_WIDTH: f64 = 0.08;
/// Width of the `critical` lines, as a fraction of r_a: a halo around the edge's own line.
const HALO_WIDTH: f64 = 0.3;
/// Height of a label's capital letters, as a fraction of r_a: two digits fit in the disc.
const LABEL_HEIGHT: f64 = 0.9;

/// What the markers need of the scenario besides the world: radii, E(t0), what to draw.
#[derive(Clone, Debug)]
pub struct MarkerScene {
    pub r_a: f64,
    pub d_s: f64,
    pub r_s: f64,
    pub dimension: usize,
    /// E(t0) as (i, j), i < j, sorted.
    pub initial_edges: Vec<(usize, usize)>,
    /// Draw the sensing circles r_s.
    pub sensing: bool,
    /// The critical links of the latest robust margin; `None`: the `critical` lists are not
    /// drawn (a world that follows no margin).
    pub critical: Option<CriticalHighlight>,
}

/// The critical links a robust margin named (module [`formation_certifier::margin`]), as
/// 0-based pairs (i, j), i < j.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CriticalHighlight {
    /// Edges whose loss disconnects the graph for some theta in Omega.
    pub bridges: Vec<(usize, usize)>,
    /// The other links among those whose loss drops the certified margin most.
    pub weakest: Vec<(usize, usize)>,
}

impl CriticalHighlight {
    /// From a `/formation/margin` message's 1-based id lists (`critical_*` lists the
    /// bridges too). An id 0 or a pair of lists of unequal lengths (a malformed message)
    /// costs only its pairs.
    pub fn from_message(m: &RobustMargin) -> CriticalHighlight {
        let pairs = |is: &[u32], js: &[u32]| -> Vec<(usize, usize)> {
            is.iter()
                .zip(js)
                .filter_map(|(&i, &j)| {
                    let (i, j) = ((i as usize).checked_sub(1)?, (j as usize).checked_sub(1)?);
                    (i != j).then_some((i.min(j), i.max(j)))
                })
                .collect()
        };
        let bridges = pairs(&m.bridge_i, &m.bridge_j);
        let weakest = pairs(&m.critical_i, &m.critical_j)
            .into_iter()
            .filter(|e| !bridges.contains(e))
            .collect();
        CriticalHighlight { bridges, weakest }
    }
}

impl MarkerScene {
    pub fn new(s: &Scenario, sensing: bool) -> MarkerScene {
        let mut initial_edges: Vec<(usize, usize)> = s
            .edges
            .iter()
            .map(|e| (e.i.min(e.j), e.i.max(e.j)))
            .collect();
        initial_edges.sort_unstable();
        MarkerScene {
            r_a: s.radii.r_a,
            d_s: s.radii.d_s,
            r_s: s.radii.r_s,
            dimension: s.dimension,
            initial_edges,
            sensing,
            critical: None,
        }
    }

    /// The kind of the current edge (i, j), i < j.
    pub fn kind(&self, world: &World, i: usize, j: usize) -> EdgeKind {
        if world.is_formation_pair(i, j) {
            EdgeKind::Formation
        } else if self.initial_edges.binary_search(&(i, j)).is_ok() {
            EdgeKind::Initial
        } else {
            EdgeKind::Added
        }
    }
}

/// The markers of the world now; `first` (the run's first array) prepends a DELETEALL.
pub fn markers(world: &World, scene: &MarkerScene, first: bool) -> MarkerArray {
    let header = Header {
        stamp: Time::from_secs_f64(world.time()),
        frame_id: FRAME.to_string(),
    };
    let base = Marker {
        header,
        pose: Pose {
            orientation: Quaternion {
                w: 1.0,
                ..Quaternion::default()
            },
            ..Pose::default()
        },
        ..Marker::default()
    };
    let mut out = Vec::with_capacity(5 * world.n_agents() + 5);
    if first {
        out.push(Marker {
            action: Marker::DELETEALL,
            ..base.clone()
        });
    }
    let points: Vec<Point> = (0..world.n_agents())
        .map(|i| point(world.position(i)))
        .collect();
    let h = DISC_HEIGHT * scene.r_a;
    discs(
        &mut out,
        &base,
        scene,
        "agents",
        &points,
        scene.r_a,
        h,
        AGENT_COLOR,
    );
    let below = |p: &Point, dz: f64| Point { z: p.z - dz, ..*p };
    let lower: Vec<Point> = points.iter().map(|p| below(p, h)).collect();
    discs(
        &mut out,
        &base,
        scene,
        "safety",
        &lower,
        scene.d_s / 2.0,
        h,
        SAFETY_COLOR,
    );
    if scene.sensing {
        let lowest: Vec<Point> = points.iter().map(|p| below(p, 2.0 * h)).collect();
        discs(
            &mut out,
            &base,
            scene,
            "sensing",
            &lowest,
            scene.r_s,
            h,
            SENSING_COLOR,
        );
    }
    if let Some(links) = &scene.critical {
        critical(&mut out, &base, world, scene, links, &points);
    }
    edges(&mut out, &base, world, scene, &points);
    ghost(&mut out, &base, world, scene);
    labels(&mut out, &base, scene, &points, h);
    MarkerArray { markers: out }
}

/// Agent I's id as text, id I of `labels`: in 2-D just above the disc's top face (drawn over
/// it), in 3-D above the sphere (which would hide it).
fn labels(out: &mut Vec<Marker>, base: &Marker, scene: &MarkerScene, at: &[Point], h: f64) {
    let lift = if scene.dimension <= 2 {
        h
    } else {
        scene.r_a * (1.0 + LABEL_HEIGHT)
    };
    for (i, p) in at.iter().enumerate() {
        let mut m = base.clone();
        m.ns = "labels".to_string();
        m.id = (i + 1) as i32;
        m.r#type = Marker::TEXT_VIEW_FACING;
        m.pose.position = Point {
            z: p.z + lift,
            ..*p
        };
        m.scale.z = LABEL_HEIGHT * scene.r_a;
        m.color = LABEL_COLOR;
        m.text = (i + 1).to_string();
        out.push(m);
    }
}

/// The first three coordinates of `x` (missing ones 0).
fn point(x: &[f64]) -> Point {
    let c = |k: usize| x.get(k).copied().unwrap_or(0.0);
    Point {
        x: c(0),
        y: c(1),
        z: c(2),
    }
}

/// One disc (2-D: flat cylinder; else sphere) of `radius` per point, ids 1..=N in `ns`.
#[allow(clippy::too_many_arguments)]
fn discs(
    out: &mut Vec<Marker>,
    base: &Marker,
    scene: &MarkerScene,
    ns: &str,
    at: &[Point],
    radius: f64,
    height: f64,
    color: ColorRGBA,
) {
    let flat = scene.dimension <= 2;
    let (kind, z) = if flat {
        (Marker::CYLINDER, height)
    } else {
        (Marker::SPHERE, 2.0 * radius)
    };
    for (i, p) in at.iter().enumerate() {
        let mut m = base.clone();
        m.ns = ns.to_string();
        m.id = (i + 1) as i32;
        m.r#type = kind;
        m.pose.position = p.clone();
        m.scale = Vector3 {
            x: 2.0 * radius,
            y: 2.0 * radius,
            z,
        };
        m.color = color.clone();
        out.push(m);
    }
}

/// One LINE_LIST per edge kind (ids 0, 1, 2 of `edges`); an empty kind is a DELETE.
fn edges(out: &mut Vec<Marker>, base: &Marker, world: &World, scene: &MarkerScene, at: &[Point]) {
    let mut lists: [Vec<Point>; 3] = Default::default();
    for (i, j, _) in world.edges().edges() {
        let list = &mut lists[scene.kind(world, i, j) as usize];
        list.push(at[i].clone());
        list.push(at[j].clone());
    }
    for (kind, points) in EdgeKind::ALL.into_iter().zip(lists) {
        out.push(line_list(
            base,
            "edges",
            kind as i32,
            points,
            kind.color(),
            scene,
        ));
    }
}

/// The highlighted links still in E(t), ids 0 (bridges) and 1 (weakest) of `critical`, wider
/// than the edges and drawn first so that each edge's own colour stays visible inside.
fn critical(
    out: &mut Vec<Marker>,
    base: &Marker,
    world: &World,
    scene: &MarkerScene,
    links: &CriticalHighlight,
    at: &[Point],
) {
    let n = world.n_agents();
    let current = |list: &[(usize, usize)]| -> Vec<Point> {
        list.iter()
            .filter(|&&(i, j)| i < n && j < n && world.edges().contains(i, j))
            .flat_map(|&(i, j)| [at[i].clone(), at[j].clone()])
            .collect()
    };
    for (id, list, color) in [
        (0, &links.bridges, BRIDGE_COLOR),
        (1, &links.weakest, WEAKEST_COLOR),
    ] {
        let mut m = line_list(base, "critical", id, current(list), color, scene);
        m.scale.x = HALO_WIDTH * scene.r_a;
        out.push(m);
    }
}

fn line_list(
    base: &Marker,
    ns: &str,
    id: i32,
    points: Vec<Point>,
    color: ColorRGBA,
    scene: &MarkerScene,
) -> Marker {
    let mut m = base.clone();
    m.ns = ns.to_string();
    m.id = id;
    m.r#type = Marker::LINE_LIST;
    m.action = if points.is_empty() {
        Marker::DELETE
    } else {
        Marker::ADD
    };
    m.points = points;
    m.scale.x = LINE_WIDTH * scene.r_a;
    m.color = color;
    m
}

/// The desired formation around the centroid: x_i* = c + tau_i - mean(tau), where E^f's
/// formation error |x_ij - tau_ij| (Problem 1) is zero; the agents cover it at convergence.
pub fn ghost_positions(world: &World) -> Vec<Point> {
    let (n, dim) = (world.n_agents(), world.dimension());
    let mut shift = vec![0.0; dim];
    for i in 0..n {
        for (d, s) in shift.iter_mut().enumerate() {
            *s += (world.position(i)[d] - world.offset(i)[d]) / n as f64;
        }
    }
    (0..n)
        .map(|i| {
            let x: Vec<f64> = (0..dim).map(|d| shift[d] + world.offset(i)[d]).collect();
            point(&x)
        })
        .collect()
}

fn ghost(out: &mut Vec<Marker>, base: &Marker, world: &World, scene: &MarkerScene) {
    let at = ghost_positions(world);
    let h = DISC_HEIGHT * scene.r_a;
    discs(out, base, scene, "ghost", &at, scene.r_a, h, GHOST_COLOR);
    let points = world
        .formation_edges()
        .iter()
        .flat_map(|&(i, j)| [at[i].clone(), at[j].clone()])
        .collect();
    out.push(line_list(
        base,
        "ghost_edges",
        0,
        points,
        GHOST_COLOR,
        scene,
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        Scenario::load(std::path::Path::new(&path)).unwrap()
    }

    fn example2() -> Scenario {
        scenario("example2")
    }

    fn world(s: &Scenario) -> World {
        World::new(s, &s.theta)
    }

    fn find<'a>(a: &'a MarkerArray, ns: &str, id: i32) -> &'a Marker {
        a.markers
            .iter()
            .find(|m| m.ns == ns && m.id == id)
            .unwrap_or_else(|| panic!("no marker {ns}/{id}"))
    }

    #[test]
    fn counts_ids_and_frame() {
        let s = example2();
        let w = world(&s);
        let a = markers(&w, &MarkerScene::new(&s, false), false);
        // 6 agents, 6 safety regions, 3 edge kinds, 6 ghosts, 1 ghost edge list, 6 labels.
        assert_eq!(a.markers.len(), 6 + 6 + 3 + 6 + 1 + 6);
        assert!(a.markers.iter().all(|m| m.header.frame_id == "world"));
        assert!(a.markers.iter().all(|m| m.pose.orientation.w == 1.0));
        for i in 1..=6 {
            let m = find(&a, "agents", i);
            assert_eq!(m.r#type, Marker::CYLINDER);
            assert_eq!(m.pose.position.x, w.position(i as usize - 1)[0]);
            assert_eq!(m.pose.position.y, w.position(i as usize - 1)[1]);
            assert_eq!((m.pose.position.z, m.scale.x), (0.0, 1.5));
            assert_eq!(find(&a, "safety", i).scale.x, s.radii.d_s);
        }
        let with_sensing = markers(&w, &MarkerScene::new(&s, true), true);
        assert_eq!(with_sensing.markers.len(), a.markers.len() + 6 + 1);
        assert_eq!(with_sensing.markers[0].action, Marker::DELETEALL);
        assert_eq!(find(&with_sensing, "sensing", 3).scale.x, 2.0 * s.radii.r_s);
    }

    /// The same world gives the same (ns, id) list whatever the step: RViz replaces in place.
    #[test]
    fn ids_are_stable_and_unique() {
        let s = example2();
        let mut w = world(&s);
        let scene = MarkerScene::new(&s, true);
        let ids = |a: &MarkerArray| -> Vec<(String, i32)> {
            a.markers.iter().map(|m| (m.ns.clone(), m.id)).collect()
        };
        let before = ids(&markers(&w, &scene, false));
        let mut set = before.clone();
        set.sort();
        set.dedup();
        assert_eq!(set.len(), before.len(), "duplicate (ns, id)");
        w.step(&[0.1; 12]);
        assert_eq!(ids(&markers(&w, &scene, false)), before);
    }

    #[test]
    fn edges_are_coloured_by_kind() {
        let s = example2();
        let w = world(&s);
        let mut scene = MarkerScene::new(&s, false);
        assert_eq!(scene.initial_edges.len(), 5);
        let a = markers(&w, &scene, false);
        let f = find(&a, "edges", 0);
        assert_eq!((f.action, f.points.len()), (Marker::ADD, 10));
        assert_eq!(f.color, EdgeKind::Formation.color());
        assert_eq!(find(&a, "edges", 1).action, Marker::DELETE);
        assert_eq!(find(&a, "edges", 2).action, Marker::DELETE);
        // Edge 1-2 of a world whose E^f is empty: an initial edge; not in E(t0): added.
        let mut s2 = s.clone();
        s2.formation_edges.clear();
        let w2 = world(&s2);
        let a2 = markers(&w2, &scene, false);
        assert_eq!(find(&a2, "edges", 1).points.len(), 10);
        assert_eq!(find(&a2, "edges", 1).color, EdgeKind::Initial.color());
        scene.initial_edges.retain(|&e| e != (0, 1));
        let a3 = markers(&w2, &scene, false);
        let added = find(&a3, "edges", 2);
        assert_eq!(
            added.points,
            vec![point(w.position(0)), point(w.position(1))]
        );
        assert_eq!(added.color, EdgeKind::Added.color());
        let colors: Vec<ColorRGBA> = EdgeKind::ALL.iter().map(|k| k.color()).collect();
        assert!(colors[0] != colors[1] && colors[1] != colors[2] && colors[0] != colors[2]);
    }

    /// A margin's links are drawn under E(t) in `critical` (bridges id 0, the others id 1),
    /// only those still in E(t); a malformed message loses its bad pairs, nothing else; a
    /// scene without a highlight draws no `critical` list.
    #[test]
    fn critical_links_are_highlighted_while_they_are_edges() {
        let s = example2();
        let w = world(&s);
        // Example 2's E(t0) is the tree 1-2, 2-3, 3-4, 3-5, 5-6: (1, 6) is not an edge.
        let edges: Vec<(usize, usize)> = w.edges().edges().map(|(i, j, _)| (i, j)).collect();
        let (a, b) = (edges[0], edges[1]);
        let message = RobustMargin {
            bridge_i: vec![a.0 as u32 + 1, 0],
            bridge_j: vec![a.1 as u32 + 1, 3],
            critical_i: vec![a.1 as u32 + 1, b.0 as u32 + 1, 1, 7],
            critical_j: vec![a.0 as u32 + 1, b.1 as u32 + 1, 6],
            ..RobustMargin::default()
        };
        let links = CriticalHighlight::from_message(&message);
        assert_eq!(links.bridges, vec![a]);
        assert_eq!(links.weakest, vec![b, (0, 5)]);
        let mut scene = MarkerScene::new(&s, false);
        let plain = markers(&w, &scene, false);
        assert!(plain.markers.iter().all(|m| m.ns != "critical"));
        scene.critical = Some(links);
        let lit = markers(&w, &scene, false);
        assert_eq!(lit.markers.len(), plain.markers.len() + 2);
        let bridges = find(&lit, "critical", 0);
        assert_eq!(bridges.action, Marker::ADD);
        assert_eq!(
            bridges.points,
            vec![point(w.position(a.0)), point(w.position(a.1))]
        );
        assert_eq!(bridges.color, BRIDGE_COLOR);
        assert!(bridges.scale.x > find(&lit, "edges", 0).scale.x);
        // (1, 6) is not in E(t0): only b is drawn.
        let weakest = find(&lit, "critical", 1);
        assert_eq!(weakest.points.len(), 2);
        assert_eq!(weakest.color, WEAKEST_COLOR);
        // An empty highlight (no margin yet) deletes both lists.
        scene.critical = Some(CriticalHighlight::default());
        let none = markers(&w, &scene, false);
        assert_eq!(find(&none, "critical", 0).action, Marker::DELETE);
        assert_eq!(find(&none, "critical", 1).action, Marker::DELETE);
    }

    /// The ghost keeps the offsets tau_i and the agents' centroid.
    #[test]
    fn ghost_is_the_formation_around_the_centroid() {
        let s = example2();
        let w = world(&s);
        let g = ghost_positions(&w);
        let mean = |f: &dyn Fn(usize) -> f64| (0..6).map(f).sum::<f64>() / 6.0;
        let cx = mean(&|i| w.position(i)[0]);
        assert!((mean(&|i| g[i].x) - cx).abs() < 1e-12);
        let d = (g[0].x - g[1].x) - (w.offset(0)[0] - w.offset(1)[0]);
        assert!(d.abs() < 1e-12);
        assert!(g.iter().all(|p| p.z == 0.0));
    }

    /// One text per agent, its 1-based id, on top of its disc; stable ids (RViz replaces).
    #[test]
    fn every_agent_has_a_label_with_its_id() {
        let s = example2();
        let w = world(&s);
        let a = markers(&w, &MarkerScene::new(&s, false), false);
        let labels: Vec<&Marker> = a.markers.iter().filter(|m| m.ns == "labels").collect();
        assert_eq!(labels.len(), 6);
        for (i, m) in labels.iter().enumerate() {
            assert_eq!(
                (m.id, m.text.as_str()),
                ((i + 1) as i32, &*(i + 1).to_string())
            );
            assert_eq!(
                (m.r#type, m.action),
                (Marker::TEXT_VIEW_FACING, Marker::ADD)
            );
            let disc = find(&a, "agents", m.id);
            assert_eq!(m.pose.position.x, disc.pose.position.x);
            assert_eq!(m.pose.position.y, disc.pose.position.y);
            // Above the disc's top face (z = h / 2), so it is drawn over it.
            assert!(m.pose.position.z > disc.pose.position.z + disc.scale.z / 2.0);
            assert!(m.scale.z > 0.0 && m.scale.z < 2.0 * s.radii.r_a);
        }
        let mut s3 = s.clone();
        s3.dimension = 3;
        let scene3 = MarkerScene::new(&s3, false);
        let m = markers(&w, &scene3, false);
        assert!(
            find(&m, "labels", 1).pose.position.z > s.radii.r_a,
            "above the sphere"
        );
    }

    /// CDR bytes of one array with and without the labels (what `world_run.json` reports as
    /// `final_bytes`), printed for Examples 2 and 3; the labels cost at most 320 bytes each.
    #[test]
    fn labels_cost_a_few_hundred_bytes_per_agent() {
        for name in ["example2", "example3"] {
            let s = scenario(name);
            let a = markers(&world(&s), &MarkerScene::new(&s, false), false);
            let size = |a: &MarkerArray| formation_record::encode_cdr(a).unwrap().len() - 4;
            let without = MarkerArray {
                markers: a
                    .markers
                    .iter()
                    .filter(|m| m.ns != "labels")
                    .cloned()
                    .collect(),
            };
            let (before, after) = (size(&without), size(&a));
            let per_label = (after - before) as f64 / s.n_agents() as f64;
            println!(
                "{name}: {before} bytes without labels, {after} with ({per_label:.0} a label)"
            );
            assert!(after > before && per_label < 320.0, "{name}: {per_label}");
        }
    }
}
