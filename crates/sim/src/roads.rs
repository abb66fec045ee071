//! The road graph of the default maze: centre lines of the corridors.
use crate::geometry::P2;

/// A road network: junction/corner nodes and the centre-line polylines between them.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGraph {
    /// Node positions, metres.
    pub nodes: Vec<P2>,
    /// Roads; each polyline runs from `nodes[a]` to `nodes[b]`.
    pub edges: Vec<RoadEdge>,
}

/// One road between two nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadEdge {
    /// Start node.
    pub a: usize,
    /// End node.
    pub b: usize,
    /// Centre line from `a` to `b`, metres (first point = `nodes[a]`, last = `nodes[b]`).
    pub line: Vec<P2>,
}

/// A quadratic Bézier from `p` to `q` whose control point is the midpoint pushed `bow` metres to the
/// left of `p → q`, sampled about every 5 cm.
fn bowed(p: P2, q: P2, bow: f64) -> Vec<P2> {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    let len = dx.hypot(dy);
    let c = [(p[0] + q[0]) / 2.0 - bow * dy / len, (p[1] + q[1]) / 2.0 + bow * dx / len];
    let n = if bow == 0.0 { 1 } else { (len / 0.05).ceil().max(2.0) as usize };
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            let (a, b, w) = ((1.0 - t) * (1.0 - t), 2.0 * t * (1.0 - t), t * t);
            [a * p[0] + b * c[0] + w * q[0], a * p[1] + b * c[1] + w * q[1]]
        })
        .collect()
}

impl RoadGraph {
    /// The iRat-like road maze in a 3.0 × 2.4 m arena: an irregular outer ring (some roads bowed),
    /// a cross road (an X junction in the middle, four T junctions on the ring) and one diagonal
    /// across the bottom-right block, which turns two of the Ts into Xs. Five junctions, five loops,
    /// ≈ 15 m of centre line; corridors ≥ 0.7 m apart so blocks of wall stand between them. The
    /// diagonal meets the ring at 31°–37°, so it is driven only with turns ≤ 61°
    /// (0 → 1 → 3 → 4 and back).
    pub fn irat_like() -> Self {
        let nodes = vec![
            [0.30, 0.30], // 0 P0 corner
            [1.50, 0.22], // 1 P1 X (cross road and diagonal meet the bottom road)
            [2.70, 0.35], // 2 P2 corner
            [2.78, 1.20], // 3 P3 X (cross road and diagonal meet the right road)
            [2.65, 2.10], // 4 P4 corner
            [1.50, 2.18], // 5 P5 T
            [0.28, 2.05], // 6 P6 corner
            [0.22, 1.20], // 7 P7 T
            [1.50, 1.20], // 8 C  X junction
        ];
        let spec: [(usize, usize, f64); 13] = [
            (0, 1, -0.06),
            (1, 2, 0.0),
            (2, 3, 0.08),
            (3, 4, 0.0),
            (4, 5, 0.07),
            (5, 6, 0.0),
            (6, 7, -0.07),
            (7, 0, 0.0),
            (7, 8, 0.0),
            (8, 3, 0.05),
            (1, 8, 0.0),
            (8, 5, -0.06),
            (1, 3, 0.0),
        ];
        let edges = spec.iter().map(|&(a, b, bow)| RoadEdge { a, b, line: bowed(nodes[a], nodes[b], bow) }).collect();
        RoadGraph { nodes, edges }
    }

    /// Number of roads at each node.
    pub fn degree(&self, node: usize) -> usize {
        self.edges.iter().filter(|e| e.a == node || e.b == node).count()
    }

    /// Nodes where three or more roads meet (T and X junctions).
    pub fn junctions(&self) -> Vec<usize> {
        (0..self.nodes.len()).filter(|&n| self.degree(n) >= 3).collect()
    }

    /// The centre-line polylines, one per road.
    pub fn centre_lines(&self) -> Vec<Vec<P2>> {
        self.edges.iter().map(|e| e.line.clone()).collect()
    }

    /// Total centre-line length, metres.
    pub fn length(&self) -> f64 {
        self.edges.iter().map(|e| crate::geometry::polyline_length(&e.line)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn maze_has_the_designed_topology() {
        let g = RoadGraph::irat_like();
        assert_eq!(g.junctions().len(), 5);
        assert_eq!(g.degree(8), 4);
        // Euler: faces = E − V + 2 (outer face included) → E − V + 1 loops.
        assert_eq!(g.edges.len() + 1 - g.nodes.len(), 5);
        let len = g.length();
        assert!((12.0..16.0).contains(&len), "{len}");
        for e in &g.edges {
            assert_eq!(e.line[0], g.nodes[e.a]);
            assert!(crate::geometry::dist(*e.line.last().unwrap(), g.nodes[e.b]) < 1e-12);
        }
    }
}
