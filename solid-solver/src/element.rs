//! The 9-node biquadratic quadrilateral in total Lagrangian form with St. Venant–Kirchhoff
//! material (paper eqs. 13–17).
//!
//! Per Gauss point, with ∇ the gradient in the reference configuration:
//! F = I + (∇u)^T, E = ½(FᵀF − I), S = Λ tr(E) I + 2G E, P = F S (first Piola–Kirchhoff),
//! internal force f_a = ∫ P ∇N_a dV, strain energy W = ½Λ (tr E)² + G E:E, and the consistent
//! tangent K_ab^{ik} = ∫ ∇N_aJ A_{iJ,kL} ∇N_bL dV with A_{iJ,kL} = F_iI C_IJKL F_kK + S_JL δ_ik
//! (material plus geometric stiffness; C the St. Venant–Kirchhoff elasticity tensor).
//! Quadratic shape functions represent a linearly varying bending strain exactly, so the
//! element does not lock in bending for thin sheets (verified by the cantilever tests); the
//! full 3x3 Gauss rule integrates its mass and stiffness without hourglass modes.
//!
//! [`internal`] is the reference kernel of one element; [`internal_batch`] does the same
//! operations on [`LANES`] elements at once, one per SIMD lane, for the assembly.

/// 1D Gauss–Legendre rule with 3 points on [-1, 1]: (positions, weights).
pub const GAUSS3: ([f64; 3], [f64; 3]) = (
    [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4],
    [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0],
);

/// Quadratic Lagrange polynomials on the nodes -1, 0, 1 and their derivatives.
pub fn lagrange(s: f64) -> ([f64; 3], [f64; 3]) {
    (
        [0.5 * s * (s - 1.0), 1.0 - s * s, 0.5 * s * (s + 1.0)],
        [s - 0.5, -2.0 * s, s + 0.5],
    )
}

/// Shape functions N_a(ξ, η) of the 9 nodes (tensor order a = 3 j + i).
pub fn shape(xi: f64, eta: f64) -> [f64; 9] {
    let (lx, _) = lagrange(xi);
    let (ly, _) = lagrange(eta);
    let mut n = [0.0; 9];
    for j in 0..3 {
        for i in 0..3 {
            n[3 * j + i] = lx[i] * ly[j];
        }
    }
    n
}

/// Reference-configuration gradients ∇N_a at (ξ, η) of the element with node positions `x`
/// (tensor order), and det J of the isoparametric map X(ξ, η) = Σ N_a x_a.
pub fn shape_gradients(xi: f64, eta: f64, x: &[[f64; 2]; 9]) -> ([[f64; 2]; 9], f64) {
    let (lx, dx) = lagrange(xi);
    let (ly, dy) = lagrange(eta);
    let mut local = [[0.0; 2]; 9];
    // J = ∂X/∂(ξ, η): j[i][k] = ∂X_i/∂ξ_k
    let mut j = [[0.0; 2]; 2];
    for b in 0..3 {
        for a in 0..3 {
            let n = 3 * b + a;
            local[n] = [dx[a] * ly[b], lx[a] * dy[b]];
            for i in 0..2 {
                j[i][0] += x[n][i] * local[n][0];
                j[i][1] += x[n][i] * local[n][1];
            }
        }
    }
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    // ∇N = J^{-T} ∂N/∂ξ
    let inv = [
        [j[1][1] / det, -j[0][1] / det],
        [-j[1][0] / det, j[0][0] / det],
    ];
    let mut g = [[0.0; 2]; 9];
    for n in 0..9 {
        g[n] = [
            inv[0][0] * local[n][0] + inv[1][0] * local[n][1],
            inv[0][1] * local[n][0] + inv[1][1] * local[n][1],
        ];
    }
    (g, det)
}

/// Node positions (tensor order) of an axis-aligned h_x x h_y cell centred at the origin.
pub fn rectangle(h: [f64; 2]) -> [[f64; 2]; 9] {
    let mut x = [[0.0; 2]; 9];
    for j in 0..3 {
        for i in 0..3 {
            x[3 * j + i] = [0.5 * h[0] * (i as f64 - 1.0), 0.5 * h[1] * (j as f64 - 1.0)];
        }
    }
    x
}

/// St. Venant–Kirchhoff constants (G, Λ) of the 2D model (plane stress already folded into Λ).
#[derive(Debug, Clone, Copy)]
pub struct Material {
    /// Shear modulus G (the Lamé μ), Pa.
    pub mu: f64,
    /// Lamé constant Λ of the 2D model (Pa): λ in plane strain, 2λμ/(λ + 2μ) in plane stress.
    pub lambda: f64,
}

/// Integration data of one element: ∇N_a and the weight w = det J · w_gauss per Gauss point.
#[derive(Debug, Clone)]
pub struct ElementGeometry {
    /// Reference gradients ∇N_a (1/m) by Gauss point g = 3 q + p (p along ξ, q along η),
    /// node a (tensor order) and component (x, y).
    pub grad: [[[f64; 2]; 9]; 9],
    /// Weight w = det J · w_p w_q of each Gauss point (m², the area it stands for).
    pub weight: [f64; 9],
}

impl ElementGeometry {
    /// From the element's node positions (tensor order).
    pub fn new(x: &[[f64; 2]; 9]) -> Self {
        let (pts, wts) = GAUSS3;
        let mut grad = [[[0.0; 2]; 9]; 9];
        let mut weight = [0.0; 9];
        for q in 0..3 {
            for p in 0..3 {
                let g = 3 * q + p;
                let (gr, det) = shape_gradients(pts[p], pts[q], x);
                grad[g] = gr;
                weight[g] = wts[p] * wts[q] * det;
            }
        }
        ElementGeometry { grad, weight }
    }
}

/// Displacement gradient H = Σ_a u_a ⊗ ∇N_a (row i, column J); F = I + H.
#[inline(always)]
pub fn displacement_gradient(grad: &[[f64; 2]; 9], ue: &[f64; 18]) -> [[f64; 2]; 2] {
    let mut f = [[0.0, 0.0], [0.0, 0.0]];
    for (a, g) in grad.iter().enumerate() {
        let (ux, uy) = (ue[2 * a], ue[2 * a + 1]);
        f[0][0] += ux * g[0];
        f[0][1] += ux * g[1];
        f[1][0] += uy * g[0];
        f[1][1] += uy * g[1];
    }
    f
}

/// F = I + H.
#[inline(always)]
pub fn deformation_gradient(h: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [[1.0 + h[0][0], h[0][1]], [h[1][0], 1.0 + h[1][1]]]
}

/// Green–Lagrange strain and second Piola–Kirchhoff stress (symmetric, as [11, 22, 12]) from
/// the displacement gradient H.
#[inline(always)]
pub fn strain_stress(h: &[[f64; 2]; 2], m: Material) -> ([f64; 3], [f64; 3]) {
    // E = ½(H + Hᵀ + HᵀH), computed from H rather than from FᵀF − I, so that small strains
    // keep their digits (FᵀF − I cancels to ~1e-16 absolute, not small next to the bending
    // strains of a thin sheet, and it sets the floor of the Newton residual).
    let e = [
        h[0][0] + 0.5 * (h[0][0] * h[0][0] + h[1][0] * h[1][0]),
        h[1][1] + 0.5 * (h[0][1] * h[0][1] + h[1][1] * h[1][1]),
        0.5 * (h[0][1] + h[1][0] + h[0][0] * h[0][1] + h[1][0] * h[1][1]),
    ];
    let tr = e[0] + e[1];
    let s = [
        m.lambda * tr + 2.0 * m.mu * e[0],
        m.lambda * tr + 2.0 * m.mu * e[1],
        2.0 * m.mu * e[2],
    ];
    (e, s)
}

/// Strain energy density W = ½Λ (tr E)² + G E:E.
#[inline(always)]
pub fn energy_density(e: &[f64; 3], m: Material) -> f64 {
    let tr = e[0] + e[1];
    0.5 * m.lambda * tr * tr + m.mu * (e[0] * e[0] + e[1] * e[1] + 2.0 * e[2] * e[2])
}

/// Cauchy stress σ = F S Fᵀ / det F (as [xx, yy, xy]).
pub fn cauchy(f: &[[f64; 2]; 2], s: &[f64; 3]) -> [f64; 3] {
    let sm = [[s[0], s[2]], [s[2], s[1]]];
    let mut fs = [[0.0; 2]; 2];
    for i in 0..2 {
        for k in 0..2 {
            fs[i][k] = f[i][0] * sm[0][k] + f[i][1] * sm[1][k];
        }
    }
    let det = f[0][0] * f[1][1] - f[0][1] * f[1][0];
    let sig = |i: usize, j: usize| (fs[i][0] * f[j][0] + fs[i][1] * f[j][1]) / det;
    [sig(0, 0), sig(1, 1), sig(0, 1)]
}

/// Internal force `fe` (added to) and strain energy of one element; with `ke`, also its
/// tangent (row-major 18x18, added to).
pub fn internal(
    geo: &ElementGeometry,
    m: Material,
    ue: &[f64; 18],
    fe: &mut [f64; 18],
    ke: Option<&mut [f64; 324]>,
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features `internal_avx2` is compiled for.
            return unsafe { internal_avx2(geo, m, ue, fe, ke) };
        }
    }
    internal_kernel(geo, m, ue, fe, ke)
}

/// [`internal`] compiled for AVX2 + FMA (the tangent loops vectorize 4 wide): the element
/// kernel is the largest cost of a time step of the ice mesh.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn internal_avx2(
    geo: &ElementGeometry,
    m: Material,
    ue: &[f64; 18],
    fe: &mut [f64; 18],
    ke: Option<&mut [f64; 324]>,
) -> f64 {
    internal_kernel(geo, m, ue, fe, ke)
}

#[inline(always)]
fn internal_kernel(
    geo: &ElementGeometry,
    m: Material,
    ue: &[f64; 18],
    fe: &mut [f64; 18],
    mut ke: Option<&mut [f64; 324]>,
) -> f64 {
    let l = m.lambda;
    let mut energy = 0.0;
    for g in 0..9 {
        let grad = &geo.grad[g];
        let w = geo.weight[g];
        let h = displacement_gradient(grad, ue);
        let f = deformation_gradient(&h);
        let (e, s) = strain_stress(&h, m);
        energy += w * energy_density(&e, m);
        // P = F S
        let p = [
            [
                f[0][0] * s[0] + f[0][1] * s[2],
                f[0][0] * s[2] + f[0][1] * s[1],
            ],
            [
                f[1][0] * s[0] + f[1][1] * s[2],
                f[1][0] * s[2] + f[1][1] * s[1],
            ],
        ];
        for (a, dn) in grad.iter().enumerate() {
            fe[2 * a] += w * (p[0][0] * dn[0] + p[0][1] * dn[1]);
            fe[2 * a + 1] += w * (p[1][0] * dn[0] + p[1][1] * dn[1]);
        }
        let Some(k) = ke.as_deref_mut() else {
            continue;
        };
        // K_ab^{ik} = w Σ_{J,L} ∇N_aJ A_{iJ,kL} ∇N_bL with the spatial-material tensor
        // A_{iJ,kL} = Σ_{I,K} F_iI C_IJKL F_kK + S_JL δ_ik
        //           = Λ F_iJ F_kL + G (F Fᵀ)_ik δ_JL + G F_iL F_kJ + S_JL δ_ik.
        let ff = [
            [
                f[0][0] * f[0][0] + f[0][1] * f[0][1],
                f[0][0] * f[1][0] + f[0][1] * f[1][1],
            ],
            [
                f[1][0] * f[0][0] + f[1][1] * f[0][1],
                f[1][0] * f[1][0] + f[1][1] * f[1][1],
            ],
        ];
        let sm = [[s[0], s[2]], [s[2], s[1]]];
        let mut at = [[[[0.0; 2]; 2]; 2]; 2]; // at[i][jj][kk][ll] = w A_{iJ,kL}
        for i in 0..2 {
            for jj in 0..2 {
                for kk in 0..2 {
                    for ll in 0..2 {
                        let mut v = l * f[i][jj] * f[kk][ll] + m.mu * f[i][ll] * f[kk][jj];
                        if jj == ll {
                            v += m.mu * ff[i][kk];
                        }
                        if i == kk {
                            v += sm[jj][ll];
                        }
                        at[i][jj][kk][ll] = w * v;
                    }
                }
            }
        }
        for a in 0..9 {
            let ga = grad[a];
            // q[i][k][L] = Σ_J ∇N_aJ A_{iJ,kL}
            let mut q = [[[0.0; 2]; 2]; 2];
            for i in 0..2 {
                for kk in 0..2 {
                    for ll in 0..2 {
                        q[i][kk][ll] = ga[0] * at[i][0][kk][ll] + ga[1] * at[i][1][kk][ll];
                    }
                }
            }
            let (r0, r1) = ((2 * a) * 18, (2 * a + 1) * 18);
            for bb in a..9 {
                let gb = grad[bb];
                let c = 2 * bb;
                k[r0 + c] += q[0][0][0] * gb[0] + q[0][0][1] * gb[1];
                k[r0 + c + 1] += q[0][1][0] * gb[0] + q[0][1][1] * gb[1];
                k[r1 + c] += q[1][0][0] * gb[0] + q[1][0][1] * gb[1];
                k[r1 + c + 1] += q[1][1][0] * gb[0] + q[1][1][1] * gb[1];
            }
        }
    }
    if let Some(k) = ke {
        // The tangent of a hyperelastic solid is symmetric: mirror the upper triangle.
        for r in 1..18 {
            for c in 0..r {
                k[r * 18 + c] = k[c * 18 + r];
            }
        }
    }
    energy
}

/// Elements per batch of [`internal_batch`]: one per SIMD lane (a 512-bit register, or two
/// 256-bit ones).
pub const LANES: usize = 8;

/// One value per element of a batch.
pub type Lanes = [f64; LANES];

/// Entries of the packed upper triangle of an 18x18 element matrix.
pub const UPPER: usize = 171;

/// Row and column (p ≤ q) of each packed upper-triangle entry, row by row.
pub const UPPER_PQ: [(usize, usize); UPPER] = {
    let mut t = [(0, 0); UPPER];
    let (mut k, mut p) = (0, 0);
    while p < 18 {
        let mut q = p;
        while q < 18 {
            t[k] = (p, q);
            k += 1;
            q += 1;
        }
        p += 1;
    }
    t
};

/// Index in the packed upper triangle of entry (p, q), p ≤ q: row p starts at
/// Σ_{i<p} (18 − i) and holds columns p..18.
#[inline(always)]
const fn upper_index(p: usize, q: usize) -> usize {
    p * (35 - p) / 2 + q
}

/// [`ElementGeometry`] of up to [`LANES`] elements, lane by lane (unused lanes zero).
#[derive(Debug, Clone)]
pub struct GeometryBatch {
    /// ∇N_a per Gauss point, node a, component, lane.
    pub grad: [[[Lanes; 2]; 9]; 9],
    /// [`ElementGeometry::weight`] per Gauss point, lane (m²).
    pub weight: [Lanes; 9],
}

impl GeometryBatch {
    /// The batch of `geos` (at most [`LANES`]).
    pub fn new(geos: &[&ElementGeometry]) -> Self {
        let mut b = GeometryBatch {
            grad: [[[[0.0; LANES]; 2]; 9]; 9],
            weight: [[0.0; LANES]; 9],
        };
        for (x, geo) in geos.iter().take(LANES).enumerate() {
            for g in 0..9 {
                b.weight[g][x] = geo.weight[g];
                for a in 0..9 {
                    for d in 0..2 {
                        b.grad[g][a][d][x] = geo.grad[g][a][d];
                    }
                }
            }
        }
        b
    }
}

/// [`internal`] for a batch of elements at once, one per lane: the same operations in the
/// same order on each lane (force and energy equal those of [`internal`] to the last bit; the
/// tangent's sums are fused multiply-adds where the CPU has them), with the lanes in SIMD
/// registers (AVX-512 intrinsics, or arrays the compiler vectorizes). The tangent is the
/// packed upper triangle ([`UPPER_PQ`]). Returns the energy per lane.
pub fn internal_batch(
    geo: &GeometryBatch,
    m: Material,
    ue: &[Lanes; 18],
    fe: &mut [Lanes; 18],
    ke: Option<&mut [Lanes; UPPER]>,
) -> Lanes {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the features the function is compiled for.
            return unsafe { internal_batch_avx512(geo, m, ue, fe, ke) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: as above.
            return unsafe { internal_batch_avx2(geo, m, ue, fe, ke) };
        }
    }
    internal_batch_kernel::<V<false>>(geo, m, ue, fe, ke)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn internal_batch_avx512(
    geo: &GeometryBatch,
    m: Material,
    ue: &[Lanes; 18],
    fe: &mut [Lanes; 18],
    ke: Option<&mut [Lanes; UPPER]>,
) -> Lanes {
    internal_batch_kernel::<Z>(geo, m, ue, fe, ke)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn internal_batch_avx2(
    geo: &GeometryBatch,
    m: Material,
    ue: &[Lanes; 18],
    fe: &mut [Lanes; 18],
    ke: Option<&mut [Lanes; UPPER]>,
) -> Lanes {
    internal_batch_kernel::<V<true>>(geo, m, ue, fe, ke)
}

/// One value per lane of a batch, with lane-by-lane arithmetic: `+` and `*` each one
/// rounding, [`Simd::mul_add`] fused or not by the implementation.
trait Simd:
    Copy + std::ops::Add<Output = Self> + std::ops::Mul<Output = Self> + std::ops::AddAssign
{
    fn splat(v: f64) -> Self;
    fn load(x: &Lanes) -> Self;
    fn store(self, x: &mut Lanes);
    /// self · b + c.
    fn mul_add(self, b: Self, c: Self) -> Self;
}

/// Lanes as an array, the arithmetic as loops over the lanes (vectorized by the compiler
/// where it can); `mul_add` in one rounding when `FUSED` (only where compiled for FMA).
#[derive(Clone, Copy)]
struct V<const FUSED: bool>(Lanes);

impl<const FUSED: bool> Simd for V<FUSED> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        V([v; LANES])
    }

    #[inline(always)]
    fn load(x: &Lanes) -> Self {
        V(*x)
    }

    #[inline(always)]
    fn store(self, x: &mut Lanes) {
        *x = self.0;
    }

    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        let mut r = [0.0; LANES];
        for x in 0..LANES {
            r[x] = if FUSED {
                self.0[x].mul_add(b.0[x], c.0[x])
            } else {
                self.0[x] * b.0[x] + c.0[x]
            };
        }
        V(r)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const FUSED: bool> std::ops::$tr for V<FUSED> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = [0.0; LANES];
                for x in 0..LANES {
                    r[x] = self.0[x] $op o.0[x];
                }
                V(r)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Mul, mul, *);

impl<const FUSED: bool> std::ops::AddAssign for V<FUSED> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// Lanes in an AVX-512 register: used only inside [`internal_batch_avx512`], which runs only
/// on CPUs with AVX-512F (the intrinsics are inlined into it). The compiler's vectorization of
/// the array lanes [`V`] spilled, gathered and fell back to scalar code there.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Z(std::arch::x86_64::__m512d);

#[cfg(target_arch = "x86_64")]
impl Simd for Z {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: only used where AVX-512F is available (see the type).
        Z(unsafe { std::arch::x86_64::_mm512_set1_pd(v) })
    }

    #[inline(always)]
    fn load(x: &Lanes) -> Self {
        // SAFETY: 8 readable values; AVX-512F as above.
        Z(unsafe { std::arch::x86_64::_mm512_loadu_pd(x.as_ptr()) })
    }

    #[inline(always)]
    fn store(self, x: &mut Lanes) {
        // SAFETY: 8 writable values; AVX-512F as above.
        unsafe { std::arch::x86_64::_mm512_storeu_pd(x.as_mut_ptr(), self.0) }
    }

    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        // SAFETY: AVX-512F as above.
        Z(unsafe { std::arch::x86_64::_mm512_fmadd_pd(self.0, b.0, c.0) })
    }
}

#[cfg(target_arch = "x86_64")]
impl std::ops::Add for Z {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        // SAFETY: AVX-512F as above.
        Z(unsafe { std::arch::x86_64::_mm512_add_pd(self.0, o.0) })
    }
}

#[cfg(target_arch = "x86_64")]
impl std::ops::Mul for Z {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        // SAFETY: AVX-512F as above.
        Z(unsafe { std::arch::x86_64::_mm512_mul_pd(self.0, o.0) })
    }
}

#[cfg(target_arch = "x86_64")]
impl std::ops::AddAssign for Z {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// The operations of [`internal_kernel`], term for term and in the same order, on lanes `S`;
/// the tangent's sums are `S::mul_add` (the force and energy stay the same to the last bit).
#[inline(always)]
fn internal_batch_kernel<S: Simd>(
    geo: &GeometryBatch,
    m: Material,
    ue: &[Lanes; 18],
    fe: &mut [Lanes; 18],
    mut ke: Option<&mut [Lanes; UPPER]>,
) -> Lanes {
    let l = S::splat(m.lambda);
    let mu = S::splat(m.mu);
    let two_mu = S::splat(2.0 * m.mu);
    let half = S::splat(0.5);
    let half_l = S::splat(0.5 * m.lambda);
    let one = S::splat(1.0);
    let two = S::splat(2.0);
    let zero = S::splat(0.0);
    let mut energy = zero;
    for g in 0..9 {
        let grad: [[S; 2]; 9] =
            std::array::from_fn(|a| [S::load(&geo.grad[g][a][0]), S::load(&geo.grad[g][a][1])]);
        let w = S::load(&geo.weight[g]);
        // H = Σ_a u_a ⊗ ∇N_a (displacement_gradient).
        let mut h = [[zero; 2]; 2];
        for (a, dn) in grad.iter().enumerate() {
            let (ux, uy) = (S::load(&ue[2 * a]), S::load(&ue[2 * a + 1]));
            h[0][0] += ux * dn[0];
            h[0][1] += ux * dn[1];
            h[1][0] += uy * dn[0];
            h[1][1] += uy * dn[1];
        }
        let f = [[one + h[0][0], h[0][1]], [h[1][0], one + h[1][1]]];
        // strain_stress and energy_density.
        let e = [
            h[0][0] + half * (h[0][0] * h[0][0] + h[1][0] * h[1][0]),
            h[1][1] + half * (h[0][1] * h[0][1] + h[1][1] * h[1][1]),
            half * (h[0][1] + h[1][0] + h[0][0] * h[0][1] + h[1][0] * h[1][1]),
        ];
        let tr = e[0] + e[1];
        let s = [
            l * tr + two_mu * e[0],
            l * tr + two_mu * e[1],
            two_mu * e[2],
        ];
        energy += w * (half_l * tr * tr + mu * (e[0] * e[0] + e[1] * e[1] + two * e[2] * e[2]));
        // P = F S
        let p = [
            [
                f[0][0] * s[0] + f[0][1] * s[2],
                f[0][0] * s[2] + f[0][1] * s[1],
            ],
            [
                f[1][0] * s[0] + f[1][1] * s[2],
                f[1][0] * s[2] + f[1][1] * s[1],
            ],
        ];
        for (a, dn) in grad.iter().enumerate() {
            (S::load(&fe[2 * a]) + w * (p[0][0] * dn[0] + p[0][1] * dn[1])).store(&mut fe[2 * a]);
            (S::load(&fe[2 * a + 1]) + w * (p[1][0] * dn[0] + p[1][1] * dn[1]))
                .store(&mut fe[2 * a + 1]);
        }
        let Some(k) = ke.as_deref_mut() else {
            continue;
        };
        let ff = [
            [
                f[0][0] * f[0][0] + f[0][1] * f[0][1],
                f[0][0] * f[1][0] + f[0][1] * f[1][1],
            ],
            [
                f[1][0] * f[0][0] + f[1][1] * f[0][1],
                f[1][0] * f[1][0] + f[1][1] * f[1][1],
            ],
        ];
        let sm = [[s[0], s[2]], [s[2], s[1]]];
        // at[i][jj][kk][ll] = w A_{iJ,kL}
        let mut at = [[[[zero; 2]; 2]; 2]; 2];
        for i in 0..2 {
            for jj in 0..2 {
                for kk in 0..2 {
                    for ll in 0..2 {
                        let mut v = l * f[i][jj] * f[kk][ll] + mu * f[i][ll] * f[kk][jj];
                        if jj == ll {
                            v += mu * ff[i][kk];
                        }
                        if i == kk {
                            v += sm[jj][ll];
                        }
                        at[i][jj][kk][ll] = w * v;
                    }
                }
            }
        }
        for a in 0..9 {
            let ga = grad[a];
            // q[i][kk][ll] = Σ_J ∇N_aJ A_{iJ,kL}
            let mut q = [[[zero; 2]; 2]; 2];
            for i in 0..2 {
                for kk in 0..2 {
                    for ll in 0..2 {
                        q[i][kk][ll] = ga[1].mul_add(at[i][1][kk][ll], ga[0] * at[i][0][kk][ll]);
                    }
                }
            }
            // K_ab^{ik} += Σ_L q[i][k][L] ∇N_bL
            let term = |i: usize, kk: usize, gb: &[S; 2], k: &mut Lanes| {
                let v = q[i][kk][0].mul_add(gb[0], S::load(k));
                q[i][kk][1].mul_add(gb[1], v).store(k);
            };
            // Rows 2a and 2a + 1 of the packed upper triangle, from their diagonals: row 2a
            // holds (2a, 2a), (2a, 2a + 1), then two entries per later node; row 2a + 1
            // holds (2a + 1, 2a + 1), then two per later node. (The entry (2a + 1, 2a) of
            // block (a, a) is below the diagonal and left out.)
            let start = upper_index(2 * a, 2 * a);
            let len0 = 18 - 2 * a;
            let (row0, rest) = k[start..].split_at_mut(len0);
            let row1 = &mut rest[..len0 - 1];
            let gb = &grad[a];
            term(0, 0, gb, &mut row0[0]);
            term(0, 1, gb, &mut row0[1]);
            term(1, 1, gb, &mut row1[0]);
            let later = &grad[a + 1..];
            for (pair, gb) in row0[2..].chunks_exact_mut(2).zip(later) {
                term(0, 0, gb, &mut pair[0]);
                term(0, 1, gb, &mut pair[1]);
            }
            for (pair, gb) in row1[1..].chunks_exact_mut(2).zip(later) {
                term(1, 0, gb, &mut pair[0]);
                term(1, 1, gb, &mut pair[1]);
            }
        }
    }
    let mut out = [0.0; LANES];
    energy.store(&mut out);
    out
}

/// Consistent mass per unit density, M_ab = ∫ N_a N_b dV (the same for both components).
pub fn mass(x: &[[f64; 2]; 9]) -> [[f64; 9]; 9] {
    let (pts, wts) = GAUSS3;
    let mut m = [[0.0; 9]; 9];
    for q in 0..3 {
        for p in 0..3 {
            let n = shape(pts[p], pts[q]);
            let (_, det) = shape_gradients(pts[p], pts[q], x);
            let w = wts[p] * wts[q] * det;
            for a in 0..9 {
                for b in 0..9 {
                    m[a][b] += w * n[a] * n[b];
                }
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_u() -> [f64; 18] {
        let mut u = [0.0; 18];
        for (k, v) in u.iter_mut().enumerate() {
            *v = 0.01 * ((k as f64) * 1.7).sin();
        }
        u
    }

    #[test]
    fn force_is_energy_gradient_and_tangent_is_force_gradient() {
        let geo = ElementGeometry::new(&rectangle([0.3, 0.1]));
        let m = Material {
            mu: 2.0,
            lambda: 3.0,
        };
        let u = sample_u();
        let mut f = [0.0; 18];
        let mut k = [0.0; 324];
        internal(&geo, m, &u, &mut f, Some(&mut k));
        let h = 1e-6;
        for d in 0..18 {
            let (mut up, mut um) = (u, u);
            up[d] += h;
            um[d] -= h;
            let (mut fp, mut fm) = ([0.0; 18], [0.0; 18]);
            let ep = internal(&geo, m, &up, &mut fp, None);
            let em = internal(&geo, m, &um, &mut fm, None);
            let fd = (ep - em) / (2.0 * h);
            assert!(
                (fd - f[d]).abs() < 1e-6 * (1.0 + f[d].abs()),
                "{d}: {fd} {}",
                f[d]
            );
            for r in 0..18 {
                let kd = (fp[r] - fm[r]) / (2.0 * h);
                let kv = k[r * 18 + d];
                assert!(
                    (kd - kv).abs() < 1e-5 * (1.0 + kv.abs()),
                    "{r},{d}: {kd} {kv}"
                );
            }
        }
    }

    #[test]
    fn batch_kernel_equals_the_element_kernel_lane_by_lane() {
        // Distorted cells, one per lane but the last (an unused lane).
        let geos: Vec<ElementGeometry> = (0..LANES - 1)
            .map(|e| {
                let mut x = rectangle([0.3 + 0.01 * e as f64, 0.1]);
                x[8][0] += 0.02 * e as f64;
                x[4][1] -= 0.003 * e as f64;
                ElementGeometry::new(&x)
            })
            .collect();
        let refs: Vec<&ElementGeometry> = geos.iter().collect();
        let batch = GeometryBatch::new(&refs);
        let m = Material {
            mu: 2.0,
            lambda: 3.0,
        };
        let mut ue = [[0.0; LANES]; 18];
        for (d, row) in ue.iter_mut().enumerate() {
            for (x, v) in row.iter_mut().enumerate() {
                *v = 0.02 * ((d * 7 + x * 3) as f64 * 0.9).sin();
            }
        }
        let (mut fb, mut kb) = ([[0.0; LANES]; 18], [[0.0; LANES]; UPPER]);
        let eb = internal_batch(&batch, m, &ue, &mut fb, Some(&mut kb));
        let mut fb_only = [[0.0; LANES]; 18];
        let eb_only = internal_batch(&batch, m, &ue, &mut fb_only, None);
        for (x, geo) in geos.iter().enumerate() {
            let u: [f64; 18] = std::array::from_fn(|d| ue[d][x]);
            let (mut f, mut k) = ([0.0; 18], [0.0; 324]);
            let e = internal(geo, m, &u, &mut f, Some(&mut k));
            assert_eq!(e, eb[x]);
            assert_eq!(e, eb_only[x]);
            for d in 0..18 {
                assert_eq!(f[d], fb[d][x]);
                assert_eq!(f[d], fb_only[d][x]);
            }
            // The tangent's sums may be fused multiply-adds: equal to rounding.
            let scale = k.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (t, &(p, q)) in UPPER_PQ.iter().enumerate() {
                let d = (k[p * 18 + q] - kb[t][x]).abs();
                assert!(d <= 1e-14 * scale, "lane {x} entry ({p}, {q}): {d}");
                assert_eq!(upper_index(p, q), t);
            }
        }
        // The portable lanes (the path of a CPU without AVX-512): the same force and energy,
        // the tangent equal to rounding.
        let (mut fp, mut kp) = ([[0.0; LANES]; 18], [[0.0; LANES]; UPPER]);
        let ep = internal_batch_kernel::<V<false>>(&batch, m, &ue, &mut fp, Some(&mut kp));
        assert_eq!(ep, eb);
        assert_eq!(fp, fb);
        let scale = kb.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in kp.iter().flatten().zip(kb.iter().flatten()) {
            assert!((a - b).abs() <= 1e-14 * scale);
        }
        let x = LANES - 1;
        assert!(eb[x] == 0.0 && fb.iter().all(|r| r[x] == 0.0) && kb.iter().all(|r| r[x] == 0.0));
    }

    #[test]
    fn rigid_rotation_is_stress_free_and_mass_sums_to_area() {
        let geo = ElementGeometry::new(&rectangle([0.3, 0.1]));
        let m = Material {
            mu: 2.0,
            lambda: 3.0,
        };
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let mut u = [0.0; 18];
        for j in 0..3 {
            for i in 0..3 {
                let (x, y) = (0.15 * (i as f64 - 1.0), 0.05 * (j as f64 - 1.0));
                let a = 3 * j + i;
                u[2 * a] = c * x - s * y - x + 0.2;
                u[2 * a + 1] = s * x + c * y - y;
            }
        }
        let mut f = [0.0; 18];
        let e = internal(&geo, m, &u, &mut f, None);
        assert!(
            e.abs() < 1e-14 && f.iter().all(|v| v.abs() < 1e-13),
            "{e} {f:?}"
        );
        let total: f64 = mass(&rectangle([0.3, 0.1])).iter().flatten().sum();
        assert!((total - 0.03).abs() < 1e-14);
    }
}
