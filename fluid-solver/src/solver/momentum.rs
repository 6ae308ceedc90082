//! The momentum equation: its matrix (time derivative, convection, diffusion), the face
//! force flux of the predictor and the velocity gradient.

use super::Convection;
use super::Solver;
use super::state::Failures;
use crate::fvm;
use crate::linalg;
use crate::linalg::MeshPattern;
use crate::mesh::{Mesh, dot, sub};
use crate::parallel;

/// Time-derivative coefficients and the state one step back.
pub(super) struct TimeTerms {
    pub(super) coef: [f64; 3],
    pub(super) prev: Option<(Vec<[f64; 2]>, Vec<f64>)>,
    /// Density of the time derivative, per cell, where it is not ρⁿ⁺¹ (trapezoidal step).
    pub(super) rho: Option<Vec<f64>>,
}

/// Momentum matrix diagonal and right-hand side of a cell while the face loops add to it:
/// `b[d][0]` is the sum; a face's contribution adds its `b[d][0]`, then its `b[d][1]`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MomAcc {
    pub(super) diag: f64,
    pub(super) b: [[f64; 2]; 2],
}

impl fvm::Acc for MomAcc {
    #[inline(always)]
    fn add(&mut self, o: MomAcc) {
        self.diag += o.diag;
        for d in 0..2 {
            self.b[d][0] = self.b[d][0] + o.b[d][0] + o.b[d][1];
        }
    }
}

pub(super) struct MomentumEq {
    pub(super) a: MeshPattern,
    pub(super) diag: Vec<f64>,
    pub(super) up: Vec<f64>,
    pub(super) lo: Vec<f64>,
    pub(super) b: [Vec<f64>; 2],
}

impl Solver {
    pub(super) fn grad_u(&self, u: &[[f64; 2]]) -> [Vec<[f64; 2]>; 2] {
        let ni = self.mesh.n_internal();
        let nf = self.mesh.n_faces();
        let b: Vec<[f64; 2]> = (ni..nf).map(|f| self.u_boundary(u, f)).collect();
        fvm::grad_components(&self.mesh, u, &b)
    }

    /// Face pressure-plus-buoyancy force flux `(−(g·x_f)∇_f ρ − ∇_f p_rgh)|S|` on every face
    /// (zero on walls, where the flux is imposed).
    pub(super) fn face_force_flux(&self) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        let pr = &self.state.p_rgh;
        let k_grad = self
            .settings
            .non_orthogonal_correctors
            .map(|_| self.non_orthogonal_part(pr));
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let orth = -m.delta_coeff[f]
                        * ((pr[n] - pr[o])
                            + self.gh(m.face_centres[f]) * (self.rho[n] - self.rho[o]));
                    match &k_grad {
                        Some(kg) => orth - kg[f],
                        None => orth,
                    }
                } else if !self.is_wall(f) {
                    let o = m.owner[f];
                    -m.delta_coeff[f] * (self.p_rgh_boundary(f) - pr[o])
                } else {
                    0.0
                }
            },
        )
    }

    /// `μ (∇U)ᵀ_f · S_f` on boundary face `f`. The face gradient's normal part is the face's
    /// own normal gradient, `(U_b − U_P)/|d|` where the velocity is given and zero where it
    /// has zero gradient; its tangential part is the owner's on inlets and open boundaries
    /// (as OpenFOAM's boundary gradient) and zero on walls. On a no-slip wall the velocity's
    /// tangential derivatives are those of the wall's motion: zero for a fixed wall (where
    /// the owner's, half a cell off, made CFD1's drag 0.4 % higher on level 2 and the quick
    /// FSI1's u_y(A) 0.4 % lower on level 1), μ times the rotation rate for a turning one
    /// (the flag, the bending ice), negligible beside the pressure.
    fn boundary_transpose(&self, gu: &[Vec<[f64; 2]>; 2], u: &[[f64; 2]], f: usize) -> [f64; 2] {
        let m = &self.mesh;
        let o = m.owner[f];
        let s = m.face_areas[f];
        let n = [s[0] / m.face_mag[f], s[1] / m.face_mag[f]];
        let ub = self.u_boundary(u, f);
        // g[k][d] = ∂u_k/∂x_d on the face
        let g: [[f64; 2]; 2] = std::array::from_fn(|k| {
            let go = if self.is_wall(f) && !self.is_inlet(f) {
                [0.0; 2]
            } else {
                gu[k][o]
            };
            let sn = (ub[k] - u[o][k]) * m.delta_coeff[f];
            let fix = sn - dot(n, go);
            [go[0] + n[0] * fix, go[1] + n[1] * fix]
        });
        let mu = self.mu[o];
        std::array::from_fn(|d| mu * (g[0][d] * s[0] + g[1][d] * s[1]))
    }

    pub(super) fn momentum_matrix(
        &self,
        mut pat: MeshPattern,
        dt: f64,
        ddt: &TimeTerms,
        u_old: &[[f64; 2]],
        rho_old: &[f64],
        rho_phi: &[f64],
    ) -> MomentumEq {
        let m = &self.mesh;
        let ni = m.n_internal();
        // the time derivative's part of each cell's row, where the face sums start
        let ddt_part = {
            #[inline(always)]
            |c: usize| {
                let mut acc = MomAcc::default();
                let v = m.volumes[c];
                let rho_t = ddt.rho.as_deref().unwrap_or(&self.rho);
                // ALE: ρ V_new U_new − ρ_old V_old U_old (old volume from the swept fluxes)
                let [a0, a1, a2] = ddt.coef;
                acc.diag = a0 * rho_t[c] * v / dt;
                let v_old = self.v_old[c];
                for d in 0..2 {
                    acc.b[d][0] = if let Some((u_prev, _)) = &ddt.prev {
                        // BDF2 in convective form, ρⁿ⁺¹ (a0 Uⁿ⁺¹ + a1 Uⁿ + a2 Uⁿ⁻¹) / dt: the
                        // conservative form with the explicit (Euler) α transport is not
                        // mass-consistent at the interface and amplifies waves
                        -(rho_t[c] * v * (a1 * u_old[c][d] + a2 * u_prev[c][d]) / dt)
                    } else if self.settings.time_scheme.euler_cn() {
                        -(a1 * rho_t[c] * v * u_old[c][d] / dt)
                    } else {
                        -(a1 * rho_old[c] * v_old * u_old[c][d] / dt)
                    };
                }
                acc
            }
        };
        let convective = ddt.prev.is_some() || self.settings.time_scheme.euler_cn();
        // implicit share of the convection: ½ with Crank–Nicolson, else all
        let theta = if ddt.prev.is_none() && self.settings.time_scheme.euler_cn() {
            0.5
        } else {
            1.0
        };
        let u = &self.state.u;
        let gu = self.grad_u(u);
        // the explicit half of Crank–Nicolson convection is of Uⁿ; the current iterate is
        // Uⁿ on the first outer iteration, not on the trapezoidal step's second
        let gu_old = (theta < 1.0 && u_old != u.as_slice()).then(|| self.grad_u(u_old));
        let ue = if gu_old.is_some() { u_old } else { u };
        let conv = self.settings.convection;
        let non_orth = self.settings.non_orthogonal_correctors.is_some();
        /// θ F, μ_f and μ_f δ_f of internal face f.
        #[inline(always)]
        fn face_coeffs(m: &Mesh, mu: &[f64], rho_phi: &[f64], theta: f64, f: usize) -> [f64; 3] {
            let (o, n) = (m.owner[f], m.neighbour[f]);
            let w = m.weights[f];
            let fl = theta * rho_phi[f];
            let muf = w * mu[o] + (1.0 - w) * mu[n];
            [fl, muf, muf * m.delta_coeff[f]]
        }
        let coeffs = |f: usize| face_coeffs(m, &self.mu, rho_phi, theta, f);
        let [up, lo] = parallel::par_columns(
            ni,
            #[inline(always)]
            |f| {
                let [fl, _, dcoef] = coeffs(f);
                [fl.min(0.0) - dcoef, -fl.max(0.0) - dcoef]
            },
        );
        let wall_or_outflow = |f: usize| {
            let o = m.owner[f];
            let mut a = MomAcc::default();
            // the transpose part on the boundary face, explicit: without it a cell on an
            // inlet, outlet or open top with shear feels Σ (∇Uᵀ)·S of its other faces
            let t = self.boundary_transpose(&gu, u, f);
            for d in 0..2 {
                a.b[d][1] = t[d];
            }
            if self.is_wall(f) {
                let dcoef = self.mu[o] * m.delta_coeff[f];
                a.diag = dcoef;
                let uw = self.wall_u[f - ni];
                for d in 0..2 {
                    a.b[d][0] = dcoef * uw[d];
                }
                if self.is_inlet(f) {
                    // the flux through it carries the given velocity, F U_in; in convective
                    // form less U_P F, its implicit share θ
                    let fl = rho_phi[f];
                    for d in 0..2 {
                        a.b[d][0] -= fl * uw[d];
                    }
                    if convective {
                        a.diag -= theta * fl;
                        for d in 0..2 {
                            a.b[d][0] += (1.0 - theta) * fl * ue[o][d];
                        }
                    }
                }
            } else if !convective {
                let fl = rho_phi[f];
                if fl >= 0.0 {
                    a.diag = fl;
                } else {
                    for d in 0..2 {
                        a.b[d][0] = -(fl * u[o][d]);
                    }
                }
            }
            a
        };
        let mut acc = fvm::face_sums(
            m,
            ddt_part,
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let w = m.weights[f];
                let fl_all = rho_phi[f];
                let [fl, muf, dcoef] = coeffs(f);
                let mut ao = MomAcc {
                    diag: fl.max(0.0) + dcoef,
                    ..Default::default()
                };
                let mut an = MomAcc {
                    diag: (-fl).max(0.0) + dcoef,
                    ..Default::default()
                };
                let xf = m.face_centres[f];
                // the cell upwind of the face for this face's flux
                let up_cell = if fl >= 0.0 { o } else { n };
                for d in 0..2 {
                    let uud = u[up_cell][d];
                    let ho = |u: &[[f64; 2]], gu: &[Vec<[f64; 2]>; 2]| match conv {
                        Convection::Upwind => u[up_cell][d],
                        Convection::Linear => w * u[o][d] + (1.0 - w) * u[n][d],
                        Convection::LinearUpwind => {
                            u[up_cell][d] + dot(gu[d][up_cell], sub(xf, m.cell_centres[up_cell]))
                        }
                    };
                    let uho = ho(u, &gu);
                    // implicit θ F u_upwind(new); explicit θ F (u_HO − u_upwind) (iterate)
                    // + (1 − θ) F u_HO (of Uⁿ)
                    let uho_e = gu_old.as_ref().map_or(uho, |g| ho(u_old, g));
                    let corr = fl * (uho - uud) + (fl_all - fl) * uho_e;
                    // transpose part ∇·(μ ∇Uᵀ), explicit
                    let s = m.face_areas[f];
                    let gt = [
                        w * gu[0][o][d] + (1.0 - w) * gu[0][n][d],
                        w * gu[1][o][d] + (1.0 - w) * gu[1][n][d],
                    ];
                    let mut t = muf * (gt[0] * s[0] + gt[1] * s[1]);
                    if non_orth {
                        // the non-orthogonal part of the face gradient of U_d, explicit
                        let k = fvm::non_orthogonal_vector(m, f);
                        let g = [
                            w * gu[d][o][0] + (1.0 - w) * gu[d][n][0],
                            w * gu[d][o][1] + (1.0 - w) * gu[d][n][1],
                        ];
                        t += muf * (k[0] * g[0] + k[1] * g[1]);
                    }
                    ao.b[d] = [-corr, t];
                    an.b[d] = [corr, -t];
                }
                (ao, an)
            },
            Some(&wall_or_outflow),
            |_, a| a,
        );
        if convective {
            // convective form ρ DU/Dt: subtract U_P Σ_f F_f (zero-gradient atmosphere faces
            // then contribute nothing)
            fvm::scatter_faces(
                m,
                &mut acc,
                #[inline(always)]
                |f| {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let mut ao = MomAcc {
                        diag: -(theta * rho_phi[f]),
                        ..Default::default()
                    };
                    let mut an = MomAcc {
                        diag: theta * rho_phi[f],
                        ..Default::default()
                    };
                    if theta < 1.0 {
                        for d in 0..2 {
                            ao.b[d][0] = (1.0 - theta) * rho_phi[f] * ue[o][d];
                            an.b[d][0] = -((1.0 - theta) * rho_phi[f] * ue[n][d]);
                        }
                    }
                    (ao, an)
                },
                None,
            );
        }
        let [diag, b0, b1] = parallel::par_columns(m.n_cells, |c| {
            let a = &acc[c];
            [a.diag, a.b[0][0], a.b[1][0]]
        });
        let b = [b0, b1];
        pat.fill(&diag, &up, &lo);
        MomentumEq {
            a: pat,
            diag,
            up,
            lo,
            b,
        }
    }
}

impl Solver {
    /// The time terms of the momentum: the derivative's weights, `(a0 φⁿ⁺¹ + a1 φⁿ + a2
    /// φⁿ⁻¹) / dt`, variable-step BDF2 or Euler, with BDF2's tⁿ⁻¹ fields (`prev`: BDF2's
    /// history is used).
    pub(super) fn time_terms(&self, moved: bool, dt: f64, u_old: &[[f64; 2]]) -> TimeTerms {
        // on a moving mesh BDF2 for one phase only (the two-phase α step's Euler mesh flux
        // and BDF2 momentum are not mass-consistent)
        let history = self.settings.time_scheme.bdf2()
            && !(moved && self.settings.two_phase)
            && self.state.dt_prev > 0.0
            && self.state.u_prev.len() == u_old.len()
            && self.state.alpha_prev.len() == u_old.len();
        let coef = if history {
            let w = dt / self.state.dt_prev;
            [(1.0 + 2.0 * w) / (1.0 + w), -(1.0 + w), w * w / (1.0 + w)]
        } else {
            [1.0, -1.0, 0.0]
        };
        let ph = self.settings.phases;
        let prev: Option<(Vec<[f64; 2]>, Vec<f64>)> = history.then(|| {
            let rp = self
                .state
                .alpha_prev
                .iter()
                .map(|&a| {
                    let a = if self.settings.two_phase {
                        a.clamp(0.0, 1.0)
                    } else {
                        1.0
                    };
                    a * ph.rho_water + (1.0 - a) * ph.rho_air
                })
                .collect();
            (self.state.u_prev.clone(), rp)
        });
        TimeTerms {
            coef,
            prev,
            rho: None,
        }
    }

    /// The momentum predictor: both components' right-hand sides (with the pressure force
    /// reconstructed from the faces) and initial guesses, each in one pass; then a
    /// Gauss–Seidel solve per component. Returns the sweeps.
    pub(super) fn momentum_predictor(&mut self, eq: &MomentumEq, failures: &mut Failures) -> usize {
        let mut iterations = 0;
        let force = self.face_force_flux();
        let g = fvm::reconstruct(&self.mesh, &self.recon_inv, &force);
        let vol = &self.mesh.volumes;
        let nc = self.mesh.n_cells;
        let bs = parallel::par_columns(
            nc,
            #[inline(always)]
            |c| [eq.b[0][c] + g[c][0] * vol[c], eq.b[1][c] + g[c][1] * vol[c]],
        );
        let u = &self.state.u;
        let mut xs = parallel::par_columns(nc, |c| u[c]);
        for ((x, b), name) in xs.iter_mut().zip(&bs).zip(["momentum_x", "momentum_y"]) {
            let st = linalg::gauss_seidel(&eq.a.csr, x, b, 1e-4, self.settings.u_tol, 50);
            failures.check(name, &st);
            iterations += st.iterations;
        }
        let [x0, x1] = &xs;
        parallel::for_each_par(&mut self.state.u, |c, uc| *uc = [x0[c], x1[c]]);
        iterations
    }
}
