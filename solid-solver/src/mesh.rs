//! Structured mesh of the reference body with 9-node (biquadratic Lagrange) quadrilaterals.
//!
//! The body is the rectangle of the configuration, optionally minus a disc that cuts off its
//! whole left end (`cut_circle`, the Turek–Hron flag attached to its cylinder): then the left
//! edge is the arc x_L(y) = c_x + √(r² − (y − c_y)²). Node rows sit at the graded y
//! positions; in each row the node columns are spread between x_L(y) and the right end at
//! the graded fractions s_i, `x = x_L(y) + s_i (x_R − x_L(y))`. Nodes form a
//! `(2 n_x + 1) x (2 n_y + 1)` grid numbered column by column (short direction first, which
//! keeps the tangent's bandwidth small for a long sheet): `node(i, j) = i (2 n_y + 1) + j`.
//! Without a disc the cells are axis-aligned rectangles.

use crate::config::SolidConfig;
use crate::element;

/// One boundary edge of a patch: its three nodes (end, end, mid) in counter-clockwise order
/// around the body, and its outward unit normal in the reference configuration (of the
/// chord, for a curved edge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Global node indices: end, end, mid (the ends counter-clockwise around the body).
    pub nodes: [usize; 3],
    /// Outward unit normal in the reference configuration (of the chord, for a curved edge).
    pub normal: [f64; 2],
}

/// The mesh: node positions, element connectivity, boundary patches.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Number of cells along x (the length).
    pub nx: usize,
    /// Number of cells along y (through the thickness).
    pub ny: usize,
    /// Column fractions s_i in [0, 1] of the node columns (2 n_x + 1 values).
    pub s: Vec<f64>,
    /// y coordinates of the node rows (2 n_y + 1 values).
    pub ys: Vec<f64>,
    /// Left end x_L(y) of each node row (m): on the disc's arc, or the rectangle's left side.
    pub x_left: Vec<f64>,
    /// Right end x_R = origin x + length (m), the same for every row.
    pub x_right: f64,
    /// Reference positions of the nodes.
    pub nodes: Vec<[f64; 2]>,
    /// Element nodes in tensor order `a = 3 j + i` (i along x, j along y, 0..3).
    pub elements: Vec<[usize; 9]>,
    /// Edges of the patches `bottom`, `right`, `top`, `left` (in [`crate::config::PATCHES`]
    /// order), each list running counter-clockwise.
    pub patches: [Vec<Edge>; 4],
}

/// Cell edges of `n` cells over `[a, a + len]` with last/first size ratio `grading`.
fn graded(a: f64, len: f64, n: usize, grading: f64) -> Vec<f64> {
    let r = if n > 1 {
        grading.powf(1.0 / (n as f64 - 1.0))
    } else {
        1.0
    };
    let sizes: Vec<f64> = (0..n).map(|k| r.powi(k as i32)).collect();
    let total: f64 = sizes.iter().sum();
    let mut edges = Vec::with_capacity(n + 1);
    let mut x = 0.0;
    edges.push(a);
    for s in &sizes {
        x += s / total * len;
        edges.push(a + x);
    }
    // Exact end point, whatever the rounding.
    edges[n] = a + len;
    edges
}

/// Node coordinates along one direction: cell edges with a midpoint between each pair.
fn with_midpoints(edges: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * edges.len() - 1);
    for w in edges.windows(2) {
        out.push(w[0]);
        out.push(0.5 * (w[0] + w[1]));
    }
    out.extend(edges.last());
    out
}

/// Outward normal of the chord from `a` to `b` of a counter-clockwise boundary.
fn chord_normal(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l = (dx * dx + dy * dy).sqrt();
    [dy / l, -dx / l]
}

impl Mesh {
    /// Meshes the body of a validated configuration.
    pub fn new(cfg: &SolidConfig) -> Mesh {
        let [nx, ny] = cfg.cells;
        let s = with_midpoints(&graded(0.0, 1.0, nx, cfg.grading[0]));
        let ys = with_midpoints(&graded(cfg.origin[1], cfg.thickness, ny, cfg.grading[1]));
        let x_right = cfg.origin[0] + cfg.length;
        let x_left: Vec<f64> = ys.iter().map(|&y| cfg.left_end(y)).collect();
        let rows = 2 * ny + 1;
        let id = |i: usize, j: usize| i * rows + j;
        let mut nodes = Vec::with_capacity(s.len() * ys.len());
        for &si in &s {
            for (j, &y) in ys.iter().enumerate() {
                nodes.push([x_left[j] + si * (x_right - x_left[j]), y]);
            }
        }
        let mut elements = Vec::with_capacity(nx * ny);
        for ex in 0..nx {
            for ey in 0..ny {
                let mut conn = [0; 9];
                for j in 0..3 {
                    for i in 0..3 {
                        conn[3 * j + i] = id(2 * ex + i, 2 * ey + j);
                    }
                }
                elements.push(conn);
            }
        }
        let (ni, nj) = (2 * nx, 2 * ny);
        let edge = |n: [usize; 3]| Edge {
            nodes: n,
            normal: chord_normal(nodes[n[0]], nodes[n[1]]),
        };
        let bottom = (0..nx)
            .map(|e| edge([id(2 * e, 0), id(2 * e + 2, 0), id(2 * e + 1, 0)]))
            .collect();
        let right = (0..ny)
            .map(|e| edge([id(ni, 2 * e), id(ni, 2 * e + 2), id(ni, 2 * e + 1)]))
            .collect();
        let top = (0..nx)
            .rev()
            .map(|e| edge([id(2 * e + 2, nj), id(2 * e, nj), id(2 * e + 1, nj)]))
            .collect();
        let left = (0..ny)
            .rev()
            .map(|e| edge([id(0, 2 * e + 2), id(0, 2 * e), id(0, 2 * e + 1)]))
            .collect();
        Mesh {
            nx,
            ny,
            s,
            ys,
            x_left,
            x_right,
            nodes,
            elements,
            patches: [bottom, right, top, left],
        }
    }

    /// Node positions of element `e` (tensor order).
    pub fn element_coords(&self, e: usize) -> [[f64; 2]; 9] {
        self.elements[e].map(|n| self.nodes[n])
    }

    /// Number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Index of patch `name` in [`Mesh::patches`].
    pub fn patch_index(name: &str) -> Option<usize> {
        crate::config::PATCHES.iter().position(|p| *p == name)
    }

    /// Nodes of a patch (each once, counter-clockwise).
    pub fn patch_nodes(&self, patch: usize) -> Vec<usize> {
        let mut out = Vec::new();
        for e in &self.patches[patch] {
            for n in [e.nodes[0], e.nodes[2], e.nodes[1]] {
                if out.last() != Some(&n) {
                    out.push(n);
                }
            }
        }
        out
    }

    /// The node nearest to reference position `p` and its distance.
    pub fn nearest_node(&self, p: [f64; 2]) -> (usize, f64) {
        let d2 = |n: &[f64; 2]| (n[0] - p[0]).powi(2) + (n[1] - p[1]).powi(2);
        let mut best = 0;
        for (k, n) in self.nodes.iter().enumerate() {
            if d2(n) < d2(&self.nodes[best]) {
                best = k;
            }
        }
        (best, d2(&self.nodes[best]).sqrt())
    }

    /// The element containing reference position `p` (a position in the body) and the local
    /// coordinates (ξ, η) in [-1, 1]^2 of `p` in it, by Newton on the isoparametric map.
    pub fn locate(&self, p: [f64; 2]) -> (usize, [f64; 2]) {
        let cell = |v: &[f64], n: usize, c: f64| {
            let mut k = 0;
            while k + 1 < n && c > v[2 * k + 2] {
                k += 1;
            }
            k
        };
        let ey = cell(&self.ys, self.ny, p[1]);
        // Row fraction of p, with the left end interpolated linearly over the cell's rows.
        let (y0, y1) = (self.ys[2 * ey], self.ys[2 * ey + 2]);
        let w = ((p[1] - y0) / (y1 - y0)).clamp(0.0, 1.0);
        let xl = (1.0 - w) * self.x_left[2 * ey] + w * self.x_left[2 * ey + 2];
        let frac = (p[0] - xl) / (self.x_right - xl);
        let ex = cell(&self.s, self.nx, frac);
        let e = ex * self.ny + ey;
        let x = self.element_coords(e);
        let (s0, s1) = (self.s[2 * ex], self.s[2 * ex + 2]);
        let mut xi = [
            (2.0 * (frac - s0) / (s1 - s0) - 1.0).clamp(-1.0, 1.0),
            (2.0 * w - 1.0).clamp(-1.0, 1.0),
        ];
        for _ in 0..20 {
            let n = element::shape(xi[0], xi[1]);
            let (g, _) = element::shape_gradients(xi[0], xi[1], &x);
            let mut pos = [0.0; 2];
            for a in 0..9 {
                pos[0] += n[a] * x[a][0];
                pos[1] += n[a] * x[a][1];
            }
            // ∂ξ/∂X = J⁻¹, and ∇N = J^{-T} ∂N/∂ξ, so J⁻¹ is recovered from ∂ξ/∂X = Σ ξ_a ∇N_a.
            let mut jinv = [[0.0; 2]; 2];
            for (a, ga) in g.iter().enumerate() {
                let xa = [(a % 3) as f64 - 1.0, (a / 3) as f64 - 1.0];
                for k in 0..2 {
                    jinv[k][0] += xa[k] * ga[0];
                    jinv[k][1] += xa[k] * ga[1];
                }
            }
            let r = [p[0] - pos[0], p[1] - pos[1]];
            let d = [
                jinv[0][0] * r[0] + jinv[0][1] * r[1],
                jinv[1][0] * r[0] + jinv[1][1] * r[1],
            ];
            xi = [
                (xi[0] + d[0]).clamp(-1.0, 1.0),
                (xi[1] + d[1]).clamp(-1.0, 1.0),
            ];
            if d[0].abs() + d[1].abs() < 1e-14 {
                break;
            }
        }
        (e, xi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grading_and_patches() {
        let mut cfg = SolidConfig::rectangle(2.0, 0.1, [4, 2], 1.0, 1.0, 0.3);
        cfg.grading = [3.0, 1.0];
        let m = Mesh::new(&cfg);
        assert_eq!(m.n_nodes(), 9 * 5);
        let h: Vec<f64> = (0..4)
            .map(|k| m.nodes[(2 * k + 2) * 5][0] - m.nodes[2 * k * 5][0])
            .collect();
        assert!((h[3] / h[0] - 3.0).abs() < 1e-12);
        assert!((h.iter().sum::<f64>() - 2.0).abs() < 1e-12);
        assert_eq!(m.patches[0].len(), 4);
        assert_eq!(m.patches[1].len(), 2);
        // Counter-clockwise: bottom runs +x, right +y, top -x, left -y, and they join up.
        let first = |p: usize| m.patches[p][0].nodes[0];
        let last = |p: usize| m.patches[p].last().unwrap().nodes[1];
        assert_eq!(last(0), first(1));
        assert_eq!(last(1), first(2));
        assert_eq!(last(2), first(3));
        assert_eq!(last(3), first(0));
        assert_eq!(m.patch_nodes(1).len(), 5);
        let x3 = m.nodes[3 * 5][0];
        let (n, d) = m.nearest_node([x3 + 1e-3, 0.06]);
        assert_eq!(m.nodes[n], [x3, m.ys[2]]);
        assert!((d - (1e-3f64.powi(2) + 0.01f64.powi(2)).sqrt()).abs() < 1e-12);
        let (e, xi) = m.locate([2.0, 0.1]);
        assert_eq!(e, 4 * 2 - 1);
        assert_eq!(xi, [1.0, 1.0]);
    }
}
