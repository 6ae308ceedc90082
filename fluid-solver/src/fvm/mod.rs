//! Finite-volume operators on the mesh: the per-cell sums of face contributions that the
//! solver's face loops run through ([`scatter_faces`], [`face_sums`]: on the thread team,
//! bitwise the serial sums on any number of threads), Gauss gradients with linearly
//! interpolated face values ([`grad`], [`grad_components`]) and the face-to-cell
//! reconstruction used for the pressure and buoyancy forces ([`reconstruct`]). The
//! data-parallel loop helpers are in [`crate::parallel`].

use crate::mesh::Mesh;

use crate::parallel::{par_columns, team};

/// A per-cell sum of face contributions.
pub trait Acc: Copy + Send + Sync {
    /// Adds the contribution `o` to `self`.
    fn add(&mut self, o: Self);
}

impl Acc for f64 {
    #[inline(always)]
    fn add(&mut self, o: f64) {
        *self += o;
    }
}

impl<A: Acc, B: Acc> Acc for (A, B) {
    #[inline(always)]
    fn add(&mut self, o: (A, B)) {
        self.0.add(o.0);
        self.1.add(o.1);
    }
}

impl<T: Acc, const N: usize> Acc for [T; N] {
    #[inline(always)]
    fn add(&mut self, o: [T; N]) {
        for (a, b) in self.iter_mut().zip(o) {
            a.add(b);
        }
    }
}

/// `out[owner] += a, out[neighbour] += b` with `(a, b) = internal(f)` for every internal
/// face, then `out[owner] += boundary(f)` for every boundary face, each in face order as a
/// serial loop would, so that the sums are bitwise those of the serial loop on any number
/// of threads. On several threads the cells are split into contiguous pieces
/// ([`team::for_blocks`]); each piece first takes the neighbour side of the faces coming
/// into it from cells before it ([`Mesh::faces_into`]: their `internal(f)` is evaluated
/// there and again in the owner's piece), then the faces its cells own (the owners of the
/// internal faces increase), then its boundary faces.
pub fn scatter_faces<T: Acc>(
    mesh: &Mesh,
    out: &mut [T],
    internal: impl Fn(usize) -> (T, T) + Sync,
    boundary: Option<&(dyn Fn(usize) -> T + Sync)>,
) {
    let n = mesh.n_cells;
    assert_eq!(out.len(), n, "one entry per cell");
    if !crate::parallel::parallel(n) || !mesh.owners_sorted() {
        scatter_serial(mesh, out, &internal, boundary);
        return;
    }
    team::for_blocks(out, |cells, oc| {
        scatter_block(mesh, cells, oc, &internal, boundary);
    });
}

/// [`scatter_faces`] into a new vector whose entries start from `init(c)` and end as
/// `finish(c, sum)`: each piece of cells is initialized, summed and finished in one team
/// job, while its entries are in cache, instead of a pass over the cells before the face
/// loop and another after it. The sums are those of [`scatter_faces`] bitwise.
pub fn face_sums<T: Acc>(
    mesh: &Mesh,
    init: impl Fn(usize) -> T + Sync,
    internal: impl Fn(usize) -> (T, T) + Sync,
    boundary: Option<&(dyn Fn(usize) -> T + Sync)>,
    finish: impl Fn(usize, T) -> T + Sync,
) -> Vec<T> {
    let n = mesh.n_cells;
    if !crate::parallel::parallel(n) || !mesh.owners_sorted() {
        let mut out: Vec<T> = (0..n).map(&init).collect();
        scatter_serial(mesh, &mut out, &internal, boundary);
        for (c, v) in out.iter_mut().enumerate() {
            *v = finish(c, *v);
        }
        return out;
    }
    let mut out: Vec<T> = Vec::with_capacity(n);
    team::for_blocks(&mut out.spare_capacity_mut()[..n], |cells, oc| {
        for (c, v) in cells.clone().zip(oc.iter_mut()) {
            v.write(init(c));
        }
        // SAFETY: every entry of the piece was written just above (MaybeUninit<T> has the
        // layout of T)
        let oc = unsafe { &mut *(std::ptr::from_mut(oc) as *mut [T]) };
        scatter_block(mesh, cells.clone(), oc, &internal, boundary);
        for (c, v) in cells.zip(oc.iter_mut()) {
            *v = finish(c, *v);
        }
    });
    // SAFETY: the pieces of for_blocks cover 0..n, and each wrote all its entries
    unsafe { out.set_len(n) };
    out
}

/// The serial loops of [`scatter_faces`].
fn scatter_serial<T: Acc>(
    mesh: &Mesh,
    out: &mut [T],
    internal: &(impl Fn(usize) -> (T, T) + Sync),
    boundary: Option<&(dyn Fn(usize) -> T + Sync)>,
) {
    let (ni, nf) = (mesh.n_internal(), mesh.n_faces());
    for f in 0..ni {
        let (a, b) = internal(f);
        out[mesh.owner[f]].add(a);
        out[mesh.neighbour[f]].add(b);
    }
    if let Some(bd) = boundary {
        for f in ni..nf {
            out[mesh.owner[f]].add(bd(f));
        }
    }
}

/// The face terms of the cells `cells` (a piece of [`scatter_faces`], owners sorted) added
/// to `oc` (their entries), in the serial loops' order.
#[inline(always)]
fn scatter_block<T: Acc>(
    mesh: &Mesh,
    cells: std::ops::Range<usize>,
    oc: &mut [T],
    internal: &(impl Fn(usize) -> (T, T) + Sync),
    boundary: Option<&(dyn Fn(usize) -> T + Sync)>,
) {
    let (ni, nf) = (mesh.n_internal(), mesh.n_faces());
    let owner = &mesh.owner[..ni];
    let (c0, c1) = (cells.start, cells.end);
    for f in mesh.faces_into(cells) {
        oc[mesh.neighbour[f] - c0].add(internal(f).1);
    }
    let f0 = owner.partition_point(|&o| o < c0);
    let f1 = owner.partition_point(|&o| o < c1);
    for f in f0..f1 {
        let (a, b) = internal(f);
        oc[owner[f] - c0].add(a);
        let nb = mesh.neighbour[f];
        if nb < c1 {
            oc[nb - c0].add(b);
        }
    }
    if let Some(bd) = boundary {
        for f in ni..nf {
            let o = mesh.owner[f];
            if (c0..c1).contains(&o) {
                oc[o - c0].add(bd(f));
            }
        }
    }
}

/// Gauss gradient `∇φ_P = (1/V) Σ_f φ_f S_f` of a cell field with boundary face values
/// `bvals` (indexed by boundary face number `f - n_internal`).
pub fn grad(mesh: &Mesh, phi: &[f64], bvals: &[f64]) -> Vec<[f64; 2]> {
    let [g] = grad_components(mesh, phi.as_chunks().0, bvals.as_chunks().0);
    g
}

/// [`grad`] of each of the `K` components of a cell field, in one pass over the faces.
pub fn grad_components<const K: usize>(
    mesh: &Mesh,
    phi: &[[f64; K]],
    bvals: &[[f64; K]],
) -> [Vec<[f64; 2]>; K] {
    let ni = mesh.n_internal();
    let boundary = |f: usize| {
        let pf = bvals[f - ni];
        let s = mesh.face_areas[f];
        pf.map(|p| [p * s[0], p * s[1]])
    };
    let g = face_sums(
        mesh,
        |_| [[0.0; 2]; K],
        #[inline(always)]
        |f| {
            let (o, n) = (mesh.owner[f], mesh.neighbour[f]);
            let w = mesh.weights[f];
            let s = mesh.face_areas[f];
            let ab: [([f64; 2], [f64; 2]); K] = std::array::from_fn(|k| {
                let pf = w * phi[o][k] + (1.0 - w) * phi[n][k];
                ([pf * s[0], pf * s[1]], [-(pf * s[0]), -(pf * s[1])])
            });
            (ab.map(|x| x.0), ab.map(|x| x.1))
        },
        Some(&boundary),
        #[inline(always)]
        |c, g| {
            let v = mesh.volumes[c];
            g.map(|gc| [gc[0] / v, gc[1] / v])
        },
    );
    par_columns(mesh.n_cells, |c| g[c])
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
    reconstruct_then(
        mesh,
        flux,
        #[inline(always)]
        |c, sum| apply_inverse(inv[c], sum),
    )
}

/// `finish(c, sum)` of the sums `Σ_f S_f F_f / |S_f|` of [`reconstruct`] before the inverse
/// is applied ([`apply_inverse`]), each cell's as soon as its piece is summed
/// ([`face_sums`]; for a caller that uses each cell's value once).
pub fn reconstruct_then(
    mesh: &Mesh,
    flux: &[f64],
    finish: impl Fn(usize, [f64; 2]) -> [f64; 2] + Sync,
) -> Vec<[f64; 2]> {
    let face = |f: usize| {
        let s = mesh.face_areas[f];
        let q = flux[f] / mesh.face_mag[f];
        [s[0] * q, s[1] * q]
    };
    face_sums(
        mesh,
        |_| [0.0; 2],
        #[inline(always)]
        |f| {
            let v = face(f);
            (v, v)
        },
        Some(&face),
        finish,
    )
}

/// A cell's entry of [`reconstruct_inverse`] applied to its sum of [`reconstruct_then`].
#[inline(always)]
pub fn apply_inverse(inv: [f64; 3], sum: [f64; 2]) -> [f64; 2] {
    let [a, b, d] = inv;
    let [x, y] = sum;
    [a * x + b * y, b * x + d * y]
}

/// `k_f = S_f − δ_f d_f` of internal face `f`: the part of the face area vector that the
/// orthogonal gradient `δ_f (x_N − x_P)` (along `d_f`, centre to centre) leaves out.
#[inline(always)]
pub(crate) fn non_orthogonal_vector(m: &crate::mesh::Mesh, f: usize) -> [f64; 2] {
    let (o, n) = (m.owner[f], m.neighbour[f]);
    let d = crate::mesh::sub(m.cell_centres[n], m.cell_centres[o]);
    let s = m.face_areas[f];
    let dc = m.delta_coeff[f];
    [s[0] - dc * d[0], s[1] - dc * d[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::blockmesh;

    #[test]
    fn face_sums_on_several_threads_are_the_serial_ones_bitwise() {
        // large enough for the team (16 384 cells), graded so that the sums round
        let m = blockmesh::box_mesh(1.3, 0.7, 150, 120, true);
        assert!(m.owners_sorted());
        let v: Vec<f64> = m
            .cell_centres
            .iter()
            .map(|c| (7.0 * c[0]).sin() / (1.0 + c[1]))
            .collect();
        let internal = |f: usize| {
            let x = v[m.owner[f]] * m.face_mag[f] + v[m.neighbour[f]] / 3.0;
            ([x, 1.0 / x], [-x, x * x])
        };
        let boundary = |f: usize| [m.face_mag[f] / 7.0, 0.1];
        let sums = || {
            let mut out = vec![[0.0; 2]; m.n_cells];
            scatter_faces(&m, &mut out, internal, Some(&boundary));
            out
        };
        // the same sums from a start value per cell, then finished per cell
        let init = |c: usize| [v[c], 0.5];
        let finish = |c: usize, s: [f64; 2]| [s[0] * m.volumes[c], s[1] - v[c]];
        let fused = || face_sums(&m, init, internal, Some(&boundary), finish);
        let serial = sums();
        let serial_fused = fused();
        let mut by_hand: Vec<[f64; 2]> = (0..m.n_cells).map(init).collect();
        scatter_serial(&m, &mut by_hand, &internal, Some(&boundary));
        let by_hand: Vec<[f64; 2]> = by_hand
            .iter()
            .enumerate()
            .map(|(c, s)| finish(c, *s))
            .collect();
        assert_eq!(serial_fused, by_hand);
        for threads in [2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            assert!(pool.install(|| crate::parallel::parallel(m.n_cells)));
            assert_eq!(pool.install(sums), serial, "{threads} threads");
            assert_eq!(
                pool.install(fused),
                serial_fused,
                "face_sums, {threads} threads"
            );
        }
    }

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
