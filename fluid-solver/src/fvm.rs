//! Finite-volume operators on the mesh: face interpolation, Gauss gradients and the
//! face-to-cell reconstruction used for the pressure and buoyancy forces.

use crate::mesh::Mesh;

/// Gauss gradient `∇φ_P = (1/V) Σ_f φ_f S_f` of a cell field with boundary face values
/// `bvals` (indexed by boundary face number `f - n_internal`).
pub fn grad(mesh: &Mesh, phi: &[f64], bvals: &[f64]) -> Vec<[f64; 2]> {
    let ni = mesh.n_internal();
    let mut g = vec![[0.0; 2]; mesh.n_cells];
    for f in 0..ni {
        let (o, n) = (mesh.owner[f], mesh.neighbour[f]);
        let w = mesh.weights[f];
        let pf = w * phi[o] + (1.0 - w) * phi[n];
        let s = mesh.face_areas[f];
        g[o][0] += pf * s[0];
        g[o][1] += pf * s[1];
        g[n][0] -= pf * s[0];
        g[n][1] -= pf * s[1];
    }
    for f in ni..mesh.n_faces() {
        let o = mesh.owner[f];
        let pf = bvals[f - ni];
        let s = mesh.face_areas[f];
        g[o][0] += pf * s[0];
        g[o][1] += pf * s[1];
    }
    for c in 0..mesh.n_cells {
        let v = mesh.volumes[c];
        g[c][0] /= v;
        g[c][1] /= v;
    }
    g
}

/// Inverse of `Σ_f S_f S_fᵀ / |S_f|` per cell: the reconstruction `G_P` of a face field
/// `F_f` (flux-like, `F_f ≈ G·S_f`) is `G_P = (Σ S Sᵀ/|S|)⁻¹ Σ_f S_f F_f / |S_f|`, exact for a
/// uniform `G`.
pub fn reconstruct_inverse(mesh: &Mesh) -> Vec<[f64; 3]> {
    let mut t = vec![[0.0; 3]; mesh.n_cells];
    for f in 0..mesh.n_faces() {
        let s = mesh.face_areas[f];
        let m = mesh.face_mag[f];
        let e = [s[0] * s[0] / m, s[0] * s[1] / m, s[1] * s[1] / m];
        let mut add = |c: usize| {
            t[c][0] += e[0];
            t[c][1] += e[1];
            t[c][2] += e[2];
        };
        add(mesh.owner[f]);
        if f < mesh.n_internal() {
            add(mesh.neighbour[f]);
        }
    }
    t.iter()
        .map(|&[a, b, d]| {
            let det = a * d - b * b;
            [d / det, -b / det, a / det]
        })
        .collect()
}

/// Reconstructs a cell vector field from face values `flux` (one per face, in the face's
/// owner-to-neighbour sense).
pub fn reconstruct(mesh: &Mesh, inv: &[[f64; 3]], flux: &[f64]) -> Vec<[f64; 2]> {
    let mut r = vec![[0.0; 2]; mesh.n_cells];
    for f in 0..mesh.n_faces() {
        let s = mesh.face_areas[f];
        let q = flux[f] / mesh.face_mag[f];
        let o = mesh.owner[f];
        r[o][0] += s[0] * q;
        r[o][1] += s[1] * q;
        if f < mesh.n_internal() {
            let n = mesh.neighbour[f];
            r[n][0] += s[0] * q;
            r[n][1] += s[1] * q;
        }
    }
    for c in 0..mesh.n_cells {
        let [a, b, d] = inv[c];
        let [x, y] = r[c];
        r[c] = [a * x + b * y, b * x + d * y];
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blockmesh;

    #[test]
    fn gradient_and_reconstruction_exact_for_linear_fields() {
        let m = blockmesh::box_mesh(2.0, 1.0, 7, 5, true);
        let f = |x: [f64; 2]| 3.0 * x[0] - 2.0 * x[1] + 1.0;
        let phi: Vec<f64> = m.cell_centres.iter().map(|&c| f(c)).collect();
        let ni = m.n_internal();
        let b: Vec<f64> = (ni..m.n_faces()).map(|k| f(m.face_centres[k])).collect();
        for g in grad(&m, &phi, &b) {
            assert!(
                (g[0] - 3.0).abs() < 1e-12 && (g[1] + 2.0).abs() < 1e-12,
                "{g:?}"
            );
        }
        let inv = reconstruct_inverse(&m);
        let flux: Vec<f64> = m
            .face_areas
            .iter()
            .map(|s| 1.5 * s[0] - 0.5 * s[1])
            .collect();
        for g in reconstruct(&m, &inv, &flux) {
            assert!((g[0] - 1.5).abs() < 1e-12 && (g[1] + 0.5).abs() < 1e-12);
        }
    }
}
