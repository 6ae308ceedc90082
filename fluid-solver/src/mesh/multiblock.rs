//! Multi-block structured mesher (in the spirit of OpenFOAM's blockMesh): quadrilateral
//! blocks with straight or circular-arc edges, graded, filled by transfinite interpolation,
//! and joined where they share an edge.
//!
//! A block names its four vertices counter-clockwise, `v0 v1 v2 v3`; its `i` direction runs
//! along `v0 → v1` (and `v3 → v2`), its `j` direction along `v0 → v3` (and `v1 → v2`). Each
//! direction has a cell count and a grading (last cell over first cell, along the direction),
//! the same on both edges of the direction, as blockMesh's `simpleGrading`. An edge shared
//! by two blocks is made once: both must give it the same number of cells and the same
//! grading seen along it (an error names the edge otherwise), so the two blocks' points on
//! it are the same points. Edges listed in [`MultiBlock::arcs`] are arcs of a circle about
//! the given centre (both ends at the same radius); the others are straight.
//!
//! Interior points: the block's parameters `ξ, η ∈ [0, 1]` of each point are blended from
//! the point distributions of its four edges (so that grading on opposite edges may differ
//! in spacing, as on an arc against a straight side), and the position is the
//! transfinite (Coons) interpolation of the four edge curves at those parameters. The cells
//! are then numbered by reverse Cuthill–McKee, which keeps the face bandwidth small for the
//! solvers' parallel face loops and smoothers.
//!
//! Every boundary edge of the blocks must belong to one of [`MultiBlock::patches`].

use crate::mesh::blockmesh::{Segment, graded_lines};
use crate::mesh::{Mesh, Patch};
use std::collections::{HashMap, VecDeque};

/// One quadrilateral block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Vertex indices, counter-clockwise (`v0 v1 v2 v3`).
    pub vertices: [usize; 4],
    /// Cells along `i` (`v0 → v1`) and `j` (`v0 → v3`).
    pub cells: [usize; 2],
    /// Last cell over first cell along `i` and along `j` (1 = uniform).
    pub grading: [f64; 2],
}

/// A circular-arc edge between two vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// The two vertices (either order).
    pub ends: [usize; 2],
    /// Centre of the circle (m); the arc is the shorter one between the ends.
    pub centre: [f64; 2],
}

/// The block layout of a mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MultiBlock {
    /// Vertex positions (m).
    pub vertices: Vec<[f64; 2]>,
    /// The blocks.
    pub blocks: Vec<Block>,
    /// The curved edges; all others are straight.
    pub arcs: Vec<Arc>,
    /// Boundary patches: a name and the block edges (vertex pairs, either order) on it.
    pub patches: Vec<(String, Vec<[usize; 2]>)>,
}

/// An edge's points in its canonical direction (lower vertex index first).
struct EdgePoints {
    /// Global point indices, `cells + 1` of them.
    ids: Vec<usize>,
    /// Parameter (0 to 1 along the canonical direction) of each point.
    params: Vec<f64>,
    cells: usize,
    /// Grading seen along the canonical direction.
    grading: f64,
    /// The block that made it, for error messages.
    block: usize,
}

impl MultiBlock {
    /// The curve of edge `a → b` at parameter `u ∈ [0, 1]`.
    fn curve(&self, a: usize, b: usize, u: f64) -> [f64; 2] {
        let (pa, pb) = (self.vertices[a], self.vertices[b]);
        match self
            .arcs
            .iter()
            .find(|e| e.ends == [a, b] || e.ends == [b, a])
        {
            None => [pa[0] + u * (pb[0] - pa[0]), pa[1] + u * (pb[1] - pa[1])],
            Some(arc) => {
                let c = arc.centre;
                let (ra, rb) = ([pa[0] - c[0], pa[1] - c[1]], [pb[0] - c[0], pb[1] - c[1]]);
                let r = 0.5 * (ra[0].hypot(ra[1]) + rb[0].hypot(rb[1]));
                let ta = ra[1].atan2(ra[0]);
                let mut dt = rb[1].atan2(rb[0]) - ta;
                if dt > std::f64::consts::PI {
                    dt -= 2.0 * std::f64::consts::PI;
                } else if dt < -std::f64::consts::PI {
                    dt += 2.0 * std::f64::consts::PI;
                }
                let t = ta + u * dt;
                [c[0] + r * t.cos(), c[1] + r * t.sin()]
            }
        }
    }

    /// Checks the layout: vertex indices, cell counts, gradings, arcs' radii, blocks
    /// counter-clockwise.
    pub fn validate(&self) -> Result<(), String> {
        let nv = self.vertices.len();
        for (k, b) in self.blocks.iter().enumerate() {
            if let Some(v) = b.vertices.iter().find(|&&v| v >= nv) {
                return Err(format!(
                    "block {k}: vertex {v} does not exist ({nv} vertices)"
                ));
            }
            if b.cells.contains(&0) {
                return Err(format!(
                    "block {k}: cells {:?}: each direction needs at least 1",
                    b.cells
                ));
            }
            if b.grading.iter().any(|g| !(g.is_finite() && *g > 0.0)) {
                return Err(format!(
                    "block {k}: grading {:?}: must be finite and positive",
                    b.grading
                ));
            }
            let p = b.vertices.map(|v| self.vertices[v]);
            let area2: f64 = (0..4)
                .map(|i| {
                    let (a, c) = (p[i], p[(i + 1) % 4]);
                    a[0] * c[1] - c[0] * a[1]
                })
                .sum();
            if area2 <= 0.0 {
                return Err(format!(
                    "block {k}: vertices {:?} are not counter-clockwise (signed area {})",
                    b.vertices,
                    0.5 * area2
                ));
            }
        }
        for arc in &self.arcs {
            if arc.ends.iter().any(|&v| v >= nv) {
                return Err(format!("arc {:?}: a vertex does not exist", arc.ends));
            }
            let r = |v: usize| {
                let p = self.vertices[v];
                (p[0] - arc.centre[0]).hypot(p[1] - arc.centre[1])
            };
            let (ra, rb) = (r(arc.ends[0]), r(arc.ends[1]));
            if (ra - rb).abs() > 1e-9 * ra.max(rb) {
                return Err(format!(
                    "arc {:?} about {:?}: its ends lie at radii {ra} and {rb}, not on one circle",
                    arc.ends, arc.centre
                ));
            }
        }
        Ok(())
    }

    /// Builds the mesh.
    pub fn mesh(&self) -> Result<Mesh, String> {
        self.validate()?;
        let mut points: Vec<[f64; 2]> = self.vertices.clone();
        let mut edges: HashMap<[usize; 2], EdgePoints> = HashMap::new();
        // the edges of each block, made once
        for (k, b) in self.blocks.iter().enumerate() {
            let v = b.vertices;
            let sides = [
                (v[0], v[1], b.cells[0], b.grading[0]),
                (v[3], v[2], b.cells[0], b.grading[0]),
                (v[0], v[3], b.cells[1], b.grading[1]),
                (v[1], v[2], b.cells[1], b.grading[1]),
            ];
            for (a, c, n, g) in sides {
                let (key, g) = if a < c {
                    ([a, c], g)
                } else {
                    ([c, a], 1.0 / g)
                };
                if let Some(e) = edges.get(&key) {
                    if e.cells != n || (e.grading - g).abs() > 1e-9 * g {
                        return Err(format!(
                            "edge {}-{}: block {} gives it {} cells graded {}, block {k} {n} cells graded {g} (seen from vertex {} to {})",
                            key[0], key[1], e.block, e.cells, e.grading, key[0], key[1]
                        ));
                    }
                    continue;
                }
                let params = graded_lines(
                    0.0,
                    &[Segment {
                        end: 1.0,
                        cells: n,
                        grading: g,
                    }],
                );
                let mut ids = vec![key[0]];
                for &u in &params[1..n] {
                    ids.push(points.len());
                    points.push(self.curve(key[0], key[1], u));
                }
                ids.push(key[1]);
                edges.insert(
                    key,
                    EdgePoints {
                        ids,
                        params,
                        cells: n,
                        grading: g,
                        block: k,
                    },
                );
            }
        }
        // the point ids and parameters of edge a → b in that direction
        let along = |a: usize, c: usize| -> (Vec<usize>, Vec<f64>) {
            let e = &edges[&[a.min(c), a.max(c)]];
            if a < c {
                (e.ids.clone(), e.params.clone())
            } else {
                (
                    e.ids.iter().rev().copied().collect(),
                    e.params.iter().rev().map(|u| 1.0 - u).collect(),
                )
            }
        };
        // cells of each block as point ids, counter-clockwise
        let mut quads: Vec<[usize; 4]> = Vec::new();
        for b in &self.blocks {
            let [ni, nj] = b.cells;
            let v = b.vertices;
            let (bot, sb) = along(v[0], v[1]);
            let (top, st) = along(v[3], v[2]);
            let (left, sl) = along(v[0], v[3]);
            let (right, sr) = along(v[1], v[2]);
            let mut id = vec![usize::MAX; (ni + 1) * (nj + 1)];
            for i in 0..=ni {
                id[i] = bot[i];
                id[nj * (ni + 1) + i] = top[i];
            }
            for j in 0..=nj {
                id[j * (ni + 1)] = left[j];
                id[j * (ni + 1) + ni] = right[j];
            }
            let corner = v.map(|k| self.vertices[k]);
            for j in 1..nj {
                for i in 1..ni {
                    // parameters blended from the four edges' distributions
                    let (xb, xt, yl, yr) = (sb[i], st[i], sl[j], sr[j]);
                    let den = 1.0 - (xt - xb) * (yr - yl);
                    let xi = (xb + yl * (xt - xb)) / den;
                    let eta = (yl + xb * (yr - yl)) / den;
                    let pb = self.curve(v[0], v[1], xi);
                    let pt = self.curve(v[3], v[2], xi);
                    let pl = self.curve(v[0], v[3], eta);
                    let pr = self.curve(v[1], v[2], eta);
                    let mut p = [0.0; 2];
                    for d in 0..2 {
                        p[d] = (1.0 - eta) * pb[d] + eta * pt[d] + (1.0 - xi) * pl[d] + xi * pr[d]
                            - ((1.0 - xi) * (1.0 - eta) * corner[0][d]
                                + xi * (1.0 - eta) * corner[1][d]
                                + xi * eta * corner[2][d]
                                + (1.0 - xi) * eta * corner[3][d]);
                    }
                    id[j * (ni + 1) + i] = points.len();
                    points.push(p);
                }
            }
            for j in 0..nj {
                for i in 0..ni {
                    let k = j * (ni + 1) + i;
                    quads.push([id[k], id[k + 1], id[k + ni + 2], id[k + ni + 1]]);
                }
            }
        }
        // faces: a cell side seen twice is internal
        let n_cells = quads.len();
        let mut side_of: HashMap<[usize; 2], (usize, [usize; 2])> = HashMap::new();
        let mut internal: Vec<(usize, usize, [usize; 2])> = Vec::new();
        for (c, q) in quads.iter().enumerate() {
            for s in 0..4 {
                let (a, b) = (q[s], q[(s + 1) % 4]);
                let key = [a.min(b), a.max(b)];
                match side_of.remove(&key) {
                    Some((o, pts)) => internal.push((o, c, pts)),
                    None => {
                        side_of.insert(key, (c, [a, b]));
                    }
                }
            }
        }
        // boundary faces by patch, through the block edge each lies on
        let mut edge_patch: HashMap<[usize; 2], usize> = HashMap::new();
        for (k, (name, list)) in self.patches.iter().enumerate() {
            for &[a, b] in list {
                let key = [a.min(b), a.max(b)];
                let Some(e) = edges.get(&key) else {
                    return Err(format!("patch {name}: {a}-{b} is not an edge of any block"));
                };
                for w in e.ids.windows(2) {
                    edge_patch.insert([w[0].min(w[1]), w[0].max(w[1])], k);
                }
            }
        }
        let mut boundary: Vec<Vec<(usize, [usize; 2])>> = vec![Vec::new(); self.patches.len()];
        let mut loose: Vec<[usize; 2]> = side_of.keys().copied().collect();
        loose.sort();
        for key in loose {
            let (c, pts) = side_of[&key];
            let Some(&k) = edge_patch.get(&key) else {
                let (p, q) = (points[key[0]], points[key[1]]);
                return Err(format!(
                    "the boundary face from ({:.6}, {:.6}) to ({:.6}, {:.6}) is in no patch",
                    p[0], p[1], q[0], q[1]
                ));
            };
            boundary[k].push((c, pts));
        }
        // reverse Cuthill–McKee numbering of the cells
        let mut adj = vec![Vec::new(); n_cells];
        for &(a, b, _) in &internal {
            adj[a].push(b);
            adj[b].push(a);
        }
        let new_of = rcm(&adj);
        let mut faces = Vec::new();
        let mut owner = Vec::new();
        let mut neighbour = Vec::new();
        let mut inner: Vec<(usize, usize, [usize; 2])> = internal
            .into_iter()
            .map(|(a, b, pts)| {
                let (na, nb) = (new_of[a], new_of[b]);
                // the points run counter-clockwise around the owner (a's order)
                if na < nb {
                    (na, nb, pts)
                } else {
                    (nb, na, [pts[1], pts[0]])
                }
            })
            .collect();
        inner.sort_by_key(|&(o, n, _)| (o, n));
        for (o, n, pts) in inner {
            faces.push(pts);
            owner.push(o);
            neighbour.push(n);
        }
        let mut patches = Vec::new();
        for (k, list) in boundary.into_iter().enumerate() {
            let start = faces.len();
            let mut list: Vec<_> = list.into_iter().map(|(c, p)| (new_of[c], p)).collect();
            list.sort_by_key(|&(c, p)| (c, p));
            for (c, p) in list {
                faces.push(p);
                owner.push(c);
            }
            let len = faces.len() - start;
            if len > 0 {
                patches.push(Patch {
                    name: self.patches[k].0.clone(),
                    start,
                    len,
                });
            }
        }
        // the points in use (every point of this construction is)
        Ok(Mesh::new(points, faces, owner, neighbour, n_cells, patches))
    }
}

/// Reverse Cuthill–McKee order of a graph: `new_of[old]`.
fn rcm(adj: &[Vec<usize>]) -> Vec<usize> {
    let n = adj.len();
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; n];
    while order.len() < n {
        // start each component at a cell of the least degree
        let start = (0..n)
            .filter(|&c| !seen[c])
            .min_by_key(|&c| adj[c].len())
            .unwrap_or(0);
        let mut queue = VecDeque::from([start]);
        seen[start] = true;
        while let Some(c) = queue.pop_front() {
            order.push(c);
            let mut next: Vec<usize> = adj[c].iter().copied().filter(|&d| !seen[d]).collect();
            next.sort_by_key(|&d| (adj[d].len(), d));
            for d in next {
                seen[d] = true;
                queue.push_back(d);
            }
        }
    }
    let mut new_of = vec![0; n];
    for (k, &c) in order.iter().rev().enumerate() {
        new_of[c] = k;
    }
    new_of
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An annulus quarter-ring in two blocks, with a hole's arc.
    fn ring() -> MultiBlock {
        let r = |a: f64, rad: f64| [rad * a.to_radians().cos(), rad * a.to_radians().sin()];
        MultiBlock {
            vertices: vec![
                r(0.0, 1.0),
                r(0.0, 2.0),
                r(45.0, 1.0),
                r(45.0, 2.0),
                r(90.0, 1.0),
                r(90.0, 2.0),
            ],
            blocks: vec![
                // i radial (out), j around: v0 (0°, r1) v1 (0°, r2) v2 (45°, r2) v3 (45°, r1)
                Block {
                    vertices: [0, 1, 3, 2],
                    cells: [6, 5],
                    grading: [3.0, 1.0],
                },
                Block {
                    vertices: [2, 3, 5, 4],
                    cells: [6, 5],
                    grading: [3.0, 1.0],
                },
            ],
            arcs: vec![
                Arc {
                    ends: [0, 2],
                    centre: [0.0; 2],
                },
                Arc {
                    ends: [2, 4],
                    centre: [0.0; 2],
                },
                Arc {
                    ends: [1, 3],
                    centre: [0.0; 2],
                },
                Arc {
                    ends: [3, 5],
                    centre: [0.0; 2],
                },
            ],
            patches: vec![
                ("inner".into(), vec![[0, 2], [2, 4]]),
                ("outer".into(), vec![[1, 3], [3, 5]]),
                ("sides".into(), vec![[0, 1], [4, 5]]),
            ],
        }
    }

    #[test]
    fn quarter_ring_is_closed_and_joined() {
        let m = ring().mesh().unwrap();
        assert_eq!(m.n_cells, 60);
        // internal faces: per block 5 * 5 (radial lines) + 6 * 4, plus 6 on the shared edge
        assert_eq!(m.n_internal(), 2 * (5 * 5 + 6 * 4) + 6);
        assert!(m.check().unwrap() < 1e-12);
        assert!(m.owners_sorted());
        // the area converges to the ring's quarter, π (4 − 1) / 4, as the arcs' chords do
        let area: f64 = m.volumes.iter().sum();
        let exact = std::f64::consts::PI * 3.0 / 4.0;
        assert!((area - exact).abs() / exact < 0.01, "{area} vs {exact}");
        let len = |n: &str| -> f64 { m.patch(n).unwrap().faces().map(|f| m.face_mag[f]).sum() };
        assert!((len("sides") - 2.0).abs() < 1e-12);
        assert!((len("inner") - std::f64::consts::FRAC_PI_2).abs() < 0.01);
        // grading 3 along the radius: the last cell over the first
        let p = m.patch("sides").unwrap();
        let mut sizes: Vec<(f64, f64)> = p
            .faces()
            .filter(|&f| m.face_centres[f][1].abs() < 1e-12)
            .map(|f| (m.face_centres[f][0], m.face_mag[f]))
            .collect();
        sizes.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!((sizes[5].1 / sizes[0].1 - 3.0).abs() < 1e-9);
        // the cells between the arcs are orthogonal up to the chords' turn
        assert!(m.quality().max_non_orthogonality_deg < 5.0);
    }

    #[test]
    fn bad_layouts_are_named() {
        let mut m = ring();
        m.blocks[1].cells = [7, 5];
        let e = m.mesh().unwrap_err();
        assert!(e.contains("edge 2-3") && e.contains("7 cells"), "{e}");
        let mut m = ring();
        m.blocks[0].vertices = [0, 2, 3, 1];
        assert!(m.mesh().unwrap_err().contains("not counter-clockwise"));
        let mut m = ring();
        m.patches.pop();
        assert!(m.mesh().unwrap_err().contains("in no patch"));
        let mut m = ring();
        m.arcs[0].centre = [0.1, 0.0];
        assert!(m.mesh().unwrap_err().contains("not on one circle"));
    }
}
