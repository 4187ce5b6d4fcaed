//! The optimal reference of Table I: a shortest path over a state lattice in (x, y, θ) with
//! the fix covariance propagated along its edges.
//!
//! **The cost.** A path's cost is the position uncertainty integrated along it,
//! `J = ∫ Tr Ξ(p) ds`, with Ξ of eq. (9) at the noise-free ranges (σρ² of the condition),
//! computed segment by segment with the trapezoidal rule ([`CostModel::segment`]). It does not
//! depend on how finely a path is sampled beyond the quadrature, it grows with the path's
//! length (so it also stands for the time to the goal) and with its uncertainty. The paper's
//! graph weights (the maximum EKF trace along an edge plus its time steps) are not additive in
//! a form we could reproduce from the text; this one is, and [`dijkstra`] and
//! [`bellman_ford`] both apply.
//!
//! **The lattice.** Nodes are (cell, heading) with 16 headings, the directions of the 16
//! smallest lattice vectors ((1,0), (2,1), (1,1), (1,2), ...); an edge moves to the next cell
//! along a heading that differs from the current one by at most one step (bounded curvature,
//! the unicycle's forward motion). Along each edge the ObF's covariance is propagated: the
//! position block is Ξ at the new node and the heading variance is the chord variance (19)
//! of the edge, `5σω²Ts²/4 + ũ(Ξa + Ξb)ũᵀ/ℓ²`; the worst of them along the optimal path are
//! the columns of Table I.
//!
//! **The APF paths.** As the paper builds its graph from Monte Carlo trajectories, the true
//! paths of the first APF runs are added as chains of nodes from the start to the goal. The
//! optimum is therefore never worse than those APF runs on this cost, and the property test
//! below checks that the search finds it (Dijkstra and Bellman-Ford agree, and neither is
//! above the cost of an APF path in the graph).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::{Matrix2, Vector2};
use obf_estimator::ranges::PlanarRange;
use obf_estimator::wls::covariance_at;
use uwbnav_types::LaunchFile;

use crate::campaign::ReferenceConfig;

/// What a path costs: `Tr Ξ` along it.
#[derive(Debug, Clone)]
pub struct CostModel {
    anchors: Vec<PlanarRange>,
    /// `5 σω² Ts² / 4`, the odometry part of the chord heading variance (19).
    heading_floor: f64,
}

impl CostModel {
    /// The model of a launch file (its anchors and σρ, σω, Ts).
    pub fn from_launch(lf: &LaunchFile) -> Self {
        let var = lf.noise.range_std * lf.noise.range_std;
        let anchors = lf
            .anchors
            .iter()
            .map(|a| PlanarRange::new(Vector2::new(a.x, a.y), 0.0, var))
            .collect();
        let s = lf.noise.omega_std * lf.rates.ts;
        Self {
            anchors,
            heading_floor: 1.25 * s * s,
        }
    }

    /// Ξ at `p` (None where the geometry is degenerate).
    pub fn xi(&self, p: Vector2<f64>) -> Option<Matrix2<f64>> {
        covariance_at(p, &self.anchors).ok()
    }

    /// `Tr Ξ(p)`, +∞ where the geometry is degenerate.
    pub fn density(&self, p: Vector2<f64>) -> f64 {
        self.xi(p).map_or(f64::INFINITY, |x| x.trace())
    }

    /// Cost of the straight segment `a → b`: `|b - a| (Tr Ξ(a) + Tr Ξ(b)) / 2`.
    pub fn segment(&self, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
        let l = (b - a).norm();
        if l == 0.0 {
            return 0.0;
        }
        l * 0.5 * (self.density(a) + self.density(b))
    }

    /// Chord heading variance (19) of the segment `a → b`.
    pub fn heading_variance(&self, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
        let d = b - a;
        let l2 = d.norm_squared();
        match (self.xi(a), self.xi(b)) {
            (Some(xa), Some(xb)) if l2 > 0.0 => {
                let u = Vector2::new(d.y, -d.x);
                self.heading_floor + (u.transpose() * (xa + xb) * u)[0] / (l2 * l2)
            }
            _ => f64::INFINITY,
        }
    }

    /// Cost of a sampled path closed to `goal`, summed from the start in order (the same
    /// sum the graph search makes along a chain).
    pub fn path_cost(&self, path: &[Vector2<f64>], goal: Vector2<f64>) -> f64 {
        let mut c = 0.0;
        for w in path.windows(2) {
            c += self.segment(w[0], w[1]);
        }
        match path.last() {
            Some(&end) => c + self.segment(end, goal),
            None => f64::NAN,
        }
    }
}

/// A directed graph with non-negative edge weights.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    /// Node positions.
    pub pos: Vec<Vector2<f64>>,
    /// Out-edges: (target, weight).
    pub adj: Vec<Vec<(u32, f64)>>,
}

impl Graph {
    /// Add a node.
    pub fn add_node(&mut self, p: Vector2<f64>) -> usize {
        self.pos.push(p);
        self.adj.push(Vec::new());
        self.pos.len() - 1
    }
    /// Add an edge (ignored when its weight is not finite).
    pub fn add_edge(&mut self, a: usize, b: usize, w: f64) {
        if w.is_finite() {
            self.adj[a].push((b as u32, w));
        }
    }
    /// Number of edges.
    pub fn edges(&self) -> usize {
        self.adj.iter().map(Vec::len).sum()
    }
}

#[derive(PartialEq)]
struct Item(f64, u32);
impl Eq for Item {}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

fn walk_back(pred: &[u32], src: usize, dst: usize) -> Vec<usize> {
    let mut path = vec![dst];
    let mut n = dst;
    while n != src {
        n = pred[n] as usize;
        path.push(n);
        if path.len() > pred.len() {
            break;
        }
    }
    path.reverse();
    path
}

/// The distances from `src` and the predecessors of a shortest-path search.
struct Tree {
    dist: Vec<f64>,
    pred: Vec<u32>,
}

impl Tree {
    fn new(g: &Graph, src: usize) -> Self {
        let n = g.pos.len();
        let mut dist = vec![f64::INFINITY; n];
        dist[src] = 0.0;
        Self {
            dist,
            pred: vec![u32::MAX; n],
        }
    }

    /// Relax the edge `(v, w)` out of `u`, whose distance is `du`: `v`'s new distance when
    /// the edge shortens it.
    #[inline]
    fn relax(&mut self, u: usize, du: f64, (v, w): (u32, f64)) -> Option<f64> {
        let nd = du + w;
        if nd < self.dist[v as usize] {
            self.dist[v as usize] = nd;
            self.pred[v as usize] = u as u32;
            Some(nd)
        } else {
            None
        }
    }

    /// The cost and the node sequence to `dst`, or None if unreachable.
    fn path(&self, src: usize, dst: usize) -> Option<(f64, Vec<usize>)> {
        self.dist[dst]
            .is_finite()
            .then(|| (self.dist[dst], walk_back(&self.pred, src, dst)))
    }
}

/// Dijkstra from `src` to `dst`: the cost and the node sequence, or None if unreachable.
pub fn dijkstra(g: &Graph, src: usize, dst: usize) -> Option<(f64, Vec<usize>)> {
    let mut t = Tree::new(g, src);
    let mut heap = BinaryHeap::new();
    heap.push(Item(0.0, src as u32));
    while let Some(Item(d, u)) = heap.pop() {
        let u = u as usize;
        if d > t.dist[u] {
            continue;
        }
        if u == dst {
            break;
        }
        for &edge in &g.adj[u] {
            if let Some(nd) = t.relax(u, d, edge) {
                heap.push(Item(nd, edge.0));
            }
        }
    }
    t.path(src, dst)
}

/// Bellman-Ford from `src` to `dst` (the paper's algorithm), stopping when a sweep changes
/// nothing.
pub fn bellman_ford(g: &Graph, src: usize, dst: usize) -> Option<(f64, Vec<usize>)> {
    let n = g.pos.len();
    let mut t = Tree::new(g, src);
    for _ in 0..n {
        let mut changed = false;
        for u in 0..n {
            let du = t.dist[u];
            if !du.is_finite() {
                continue;
            }
            for &edge in &g.adj[u] {
                changed |= t.relax(u, du, edge).is_some();
            }
        }
        if !changed {
            break;
        }
    }
    t.path(src, dst)
}

/// The 16 lattice headings, in angular order.
pub const HEADINGS: [(i32, i32); 16] = [
    (1, 0),
    (2, 1),
    (1, 1),
    (1, 2),
    (0, 1),
    (-1, 2),
    (-1, 1),
    (-2, 1),
    (-1, 0),
    (-2, -1),
    (-1, -1),
    (-1, -2),
    (0, -1),
    (1, -2),
    (1, -1),
    (2, -1),
];

/// The figures of the optimal reference that a condition's row carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceFigures {
    /// Optimal cost by Dijkstra.
    pub cost: f64,
    /// Optimal cost by Bellman-Ford.
    pub cost_bellman_ford: f64,
    /// Worst `σx` along the optimal path, m.
    pub px: f64,
    /// Worst `σy`, m.
    pub py: f64,
    /// Worst chord heading `σθ` along the optimal path's edges, rad.
    pub ptheta: f64,
    /// Length of the optimal path, m.
    pub length: f64,
    /// The optimum runs along an APF path rather than the lattice.
    pub via_apf: bool,
}

/// The optimal reference of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceResult {
    /// Its figures.
    pub figures: ReferenceFigures,
    /// Nodes of the graph.
    pub nodes: usize,
    /// Edges of the graph.
    pub edges: usize,
    /// The optimal path.
    pub path: Vec<Vector2<f64>>,
}

/// Build the lattice graph (plus `apf` chains) and search it.
pub fn reference(
    lf: &LaunchFile,
    model: &CostModel,
    cfg: &ReferenceConfig,
    apf: &[Vec<Vector2<f64>>],
) -> ReferenceResult {
    let h = cfg.resolution;
    let [ax0, ay0, ax1, ay1] = cfg.area;
    let start = Vector2::new(lf.start.x, lf.start.y);
    let goal = Vector2::new(lf.goal.x, lf.goal.y);
    // put the start on the grid
    let x0 = start.x - ((start.x - ax0) / h).floor() * h;
    let y0 = start.y - ((start.y - ay0) / h).floor() * h;
    let nx = (((ax1 - x0) / h).floor() as i64 + 1).max(1) as usize;
    let ny = (((ay1 - y0) / h).floor() as i64 + 1).max(1) as usize;
    let cell_pos = |i: usize, j: usize| Vector2::new(x0 + i as f64 * h, y0 + j as f64 * h);
    let density: Vec<f64> = (0..nx * ny)
        .map(|c| model.density(cell_pos(c % nx, c / nx)))
        .collect();
    let nq = HEADINGS.len();
    let mut g = Graph::default();
    for c in 0..nx * ny {
        let p = cell_pos(c % nx, c / nx);
        for _ in 0..nq {
            g.add_node(p);
        }
    }
    let id = |i: usize, j: usize, q: usize| (j * nx + i) * nq + q;
    for j in 0..ny {
        for i in 0..nx {
            if !density[j * nx + i].is_finite() {
                continue;
            }
            for q in 0..nq {
                for dq in [nq - 1, 0, 1] {
                    let q2 = (q + dq) % nq;
                    let (di, dj) = HEADINGS[q2];
                    let (i2, j2) = (i as i64 + di as i64, j as i64 + dj as i64);
                    if i2 < 0 || j2 < 0 || i2 >= nx as i64 || j2 >= ny as i64 {
                        continue;
                    }
                    let (i2, j2) = (i2 as usize, j2 as usize);
                    let l = h * ((di * di + dj * dj) as f64).sqrt();
                    let w = l * 0.5 * (density[j * nx + i] + density[j2 * nx + i2]);
                    g.add_edge(id(i, j, q), id(i2, j2, q2), w);
                }
            }
        }
    }
    let src = g.add_node(start);
    let dst = g.add_node(goal);
    let si = ((start.x - x0) / h).round().clamp(0.0, (nx - 1) as f64) as usize;
    let sj = ((start.y - y0) / h).round().clamp(0.0, (ny - 1) as f64) as usize;
    let gi = ((goal.x - x0) / h).round().clamp(0.0, (nx - 1) as f64) as usize;
    let gj = ((goal.y - y0) / h).round().clamp(0.0, (ny - 1) as f64) as usize;
    for q in 0..nq {
        g.add_edge(src, id(si, sj, q), model.segment(start, cell_pos(si, sj)));
        g.add_edge(id(gi, gj, q), dst, model.segment(cell_pos(gi, gj), goal));
    }
    let lattice_nodes = dst + 1;
    for path in apf {
        let mut prev = src;
        let mut prev_p = start;
        for &p in path.iter().skip(1) {
            let n = g.add_node(p);
            g.add_edge(prev, n, model.segment(prev_p, p));
            prev = n;
            prev_p = p;
        }
        g.add_edge(prev, dst, model.segment(prev_p, goal));
    }
    let d = dijkstra(&g, src, dst);
    let b = bellman_ford(&g, src, dst);
    let (cost, nodes) = d.unwrap_or((f64::INFINITY, Vec::new()));
    let cost_bf = b.map_or(f64::INFINITY, |b| b.0);
    let path: Vec<Vector2<f64>> = nodes.iter().map(|&n| g.pos[n]).collect();
    let (mut px, mut py, mut pt, mut length) = (0.0f64, 0.0f64, 0.0f64, 0.0);
    for (k, p) in path.iter().enumerate() {
        if let Some(x) = model.xi(*p) {
            px = px.max(x[(0, 0)].max(0.0).sqrt());
            py = py.max(x[(1, 1)].max(0.0).sqrt());
        }
        if k > 0 && (p - path[k - 1]).norm() > 0.0 {
            length += (p - path[k - 1]).norm();
            pt = pt.max(model.heading_variance(path[k - 1], *p).sqrt());
        }
    }
    ReferenceResult {
        figures: ReferenceFigures {
            cost,
            cost_bellman_ford: cost_bf,
            px,
            py,
            ptheta: pt,
            length,
            via_apf: nodes.iter().any(|&n| n >= lattice_nodes),
        },
        nodes: g.pos.len(),
        edges: g.edges(),
        path,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::simulate;

    fn graph_line() -> Graph {
        let mut g = Graph::default();
        for i in 0..4 {
            g.add_node(Vector2::new(i as f64, 0.0));
        }
        g.add_edge(0, 1, 1.0);
        g.add_edge(1, 3, 5.0);
        g.add_edge(0, 2, 2.0);
        g.add_edge(2, 3, 1.5);
        g
    }

    #[test]
    fn dijkstra_and_bellman_ford_find_the_shortest_path() {
        let g = graph_line();
        let d = dijkstra(&g, 0, 3).unwrap();
        let b = bellman_ford(&g, 0, 3).unwrap();
        assert_eq!(d, (3.5, vec![0, 2, 3]));
        assert_eq!(b, d);
        assert!(dijkstra(&g, 3, 0).is_none());
    }

    fn launch(anchors: &[(f64, f64)], goal: (f64, f64), sr: f64, potential: &str) -> LaunchFile {
        let a: Vec<String> = anchors
            .iter()
            .enumerate()
            .map(|(i, (x, y))| format!("{{ id = {}, x = {x}, y = {y} }}", i + 1))
            .collect();
        LaunchFile::from_toml_str(
            &format!(
                "anchors = [{}]\nstart = {{ x = 1.0, y = 1.0 }}\ngoal = {{ x = {}, y = {} }}\n\
                 [noise]\nrange_std = {sr}\n[planner]\npotential = \"{potential}\"\n\
                 alpha = {{ schedule = \"exponential\", phi = 0.1, tau = 0.15 }}\n\
                 v_max = 2.5\nmax_steps = 150\n",
                a.join(", "),
                goal.0,
                goal.1
            ),
            "t.toml",
        )
        .unwrap()
    }

    #[test]
    fn the_lattice_alone_finds_a_path_and_the_straight_line_is_not_better_than_optimal() {
        let lf = launch(
            &[(-0.5, -0.5), (10.5, -0.5), (10.5, 10.5), (-0.5, 10.5)],
            (10.0, 10.0),
            0.3,
            "tm",
        );
        let m = CostModel::from_launch(&lf);
        let cfg = ReferenceConfig {
            area: [0.0, 0.0, 11.0, 11.0],
            resolution: 0.5,
            apf_paths: 0,
        };
        let r = reference(&lf, &m, &cfg, &[]).figures;
        assert!(r.cost.is_finite());
        assert!((r.cost - r.cost_bellman_ford).abs() <= 1e-9 * r.cost);
        assert!(!r.via_apf);
        // the diagonal is a lattice path (heading (1,1)): the optimum can only be cheaper
        let diag: Vec<Vector2<f64>> = (0..=18)
            .map(|k| Vector2::new(1.0 + 0.5 * k as f64, 1.0 + 0.5 * k as f64))
            .collect();
        let straight = m.path_cost(&diag, Vector2::new(10.0, 10.0));
        assert!(r.cost <= straight + 1e-12, "{} vs {straight}", r.cost);
        assert!(r.px > 0.0 && r.ptheta > 0.0);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]
        /// The optimal reference is never worse than an APF run on its own cost, and the two
        /// searches agree.
        #[test]
        fn optimum_is_never_worse_than_the_apf(
            ax in proptest::collection::vec((-1.0f64..11.0, -1.0f64..11.0), 4),
            gx in 3.0f64..10.0, gy in 3.0f64..10.0,
            sr in 0.05f64..0.5,
            gm in proptest::bool::ANY,
            run in 0u64..1000,
        ) {
            let spread = uwbnav_types::config::anchor_spread_ratio(
                &ax.iter().map(|&(x, y)| uwbnav_types::AnchorConfig { id: 0, x, y, z: 0.0, bias: 0.0 })
                    .collect::<Vec<_>>()).unwrap_or(0.0);
            proptest::prop_assume!(spread > 0.05);
            let ok_gap = ax.iter().enumerate().all(|(i, a)| ax[..i].iter()
                .all(|b| (a.0 - b.0).hypot(a.1 - b.1) > 0.5));
            proptest::prop_assume!(ok_gap);
            let lf = launch(&ax, (gx, gy), sr, if gm { "gm" } else { "tm" });
            let m = CostModel::from_launch(&lf);
            let mut path = Vec::new();
            let r = simulate(&lf, 3, run, Some(&m), Some(&mut path));
            proptest::prop_assume!(r.path_cost.is_finite());
            proptest::prop_assert_eq!(m.path_cost(&path, Vector2::new(gx, gy)), r.path_cost);
            let cfg = ReferenceConfig { area: [-1.0, -1.0, 12.0, 12.0], resolution: 0.5, apf_paths: 1 };
            let opt = reference(&lf, &m, &cfg, &[path]).figures;
            proptest::prop_assert!(opt.cost <= r.path_cost, "optimum {} > APF {}", opt.cost, r.path_cost);
            proptest::prop_assert!((opt.cost - opt.cost_bellman_ford).abs() <= 1e-9 * opt.cost,
                "dijkstra {} vs bellman-ford {}", opt.cost, opt.cost_bellman_ford);
        }
    }
}
