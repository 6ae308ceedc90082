//! VTK output for ParaView: one `<name>_<k>.vtu` (unstructured grid of polygons in the
//! z = 0 plane, the current, moved mesh) per output time and a `<name>.pvd` collection that
//! is rewritten after each, so a stopped run keeps a readable series. Cell data: `alpha`,
//! `U` (m/s), `p` (total pressure, Pa), `p_rgh` (Pa). The files are written by the writer
//! every participant shares, [`ipc_schema::vtk`]; this module gives it the cells.

use crate::mesh::Mesh;
use crate::solver::Solver;
pub use ipc_schema::vtk::Series;
use ipc_schema::vtk::{CellType, Data, Grid};

/// Point loop of each cell, counter-clockwise (faces are oriented with the owner on the
/// left of `p0 -> p1`).
pub fn cell_polygons(m: &Mesh) -> Vec<Vec<usize>> {
    let mut edges: Vec<Vec<(usize, usize)>> = vec![Vec::new(); m.n_cells];
    for f in 0..m.n_faces() {
        let [a, b] = m.faces[f];
        edges[m.owner[f]].push((a, b));
        if f < m.n_internal() {
            edges[m.neighbour[f]].push((b, a));
        }
    }
    edges
        .into_iter()
        .map(|e| {
            let mut loop_ = Vec::with_capacity(e.len());
            if let Some(&(start, mut next)) = e.first() {
                loop_.push(start);
                while next != start && loop_.len() < e.len() {
                    loop_.push(next);
                    match e.iter().find(|(a, _)| *a == next) {
                        Some(&(_, b)) => next = b,
                        None => break,
                    }
                }
            }
            loop_
        })
        .collect()
}

/// The `.vtu` text of the solver's current fields on the current (moved) mesh.
pub fn vtu(s: &Solver) -> String {
    let m = &s.mesh;
    let polys = cell_polygons(m);
    let connectivity: Vec<usize> = polys.iter().flatten().copied().collect();
    let offsets = polys
        .iter()
        .scan(0, |end, p| {
            *end += p.len();
            Some(*end)
        })
        .collect();
    let pressure = s.pressure();
    Grid::new(&m.points, &connectivity, offsets, CellType::Polygon).vtu(
        &[],
        &[
            Data::Scalar("alpha", &s.state.alpha),
            Data::Vector("U", &s.state.u),
            Data::Scalar("p", &pressure),
            Data::Scalar("p_rgh", &s.state.p_rgh),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_of_a_box_are_closed_quads() {
        let m = crate::mesh::blockmesh::box_mesh(1.0, 1.0, 3, 2, true);
        let polys = cell_polygons(&m);
        assert_eq!(polys.len(), 6);
        for (c, p) in polys.iter().enumerate() {
            assert_eq!(p.len(), 4, "cell {c}: {p:?}");
            // shoelace area = cell volume (counter-clockwise: positive)
            let a: f64 = (0..4)
                .map(|k| {
                    let (u, v) = (m.points[p[k]], m.points[p[(k + 1) % 4]]);
                    0.5 * (u[0] * v[1] - v[0] * u[1])
                })
                .sum();
            assert!((a - m.volumes[c]).abs() < 1e-12, "cell {c}: {a}");
        }
    }
}
