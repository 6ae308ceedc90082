//! The pressure equation: the face Laplacian, its AMG-preconditioned CG solve, the
//! hydrostatic initial state, the extrapolated initial guess and the PISO correctors.

use super::Solver;
use super::momentum::{MomentumEq, TimeTerms};
use super::state::Failures;
use crate::fvm;
use crate::linalg::{self, Amg, SolveStats};
use crate::mesh::dot;
use crate::parallel;
use std::sync::atomic::{AtomicU64, Ordering};

/// See [`Solver::corrector_faces`].
pub(super) struct CorrectorFaces {
    /// V/A of each cell and face.
    pub(super) rau: Vec<f64>,
    pub(super) rauf: Vec<f64>,
    /// Rhie–Chow time-derivative flux of each internal face.
    pub(super) ddt_corr: Vec<f64>,
    /// Buoyancy flux φ_g of each internal face.
    pub(super) phig: Vec<f64>,
    /// Buoyancy part of the face force of each internal face ([`Solver::face_buoyancy`]).
    pub(super) buoy: Vec<f64>,
    /// The pressure equation's matrix (of `rauf`).
    pub(super) lap: FaceLaplacian,
}

/// A matrix of [`Solver::face_laplacian`].
pub(super) struct FaceLaplacian {
    /// −a_f δ_f of each internal face.
    pub(super) up: Vec<f64>,
    pub(super) diag: Vec<f64>,
    /// The open boundaries' part of the rhs of each cell.
    pub(super) bnd_rhs: Vec<f64>,
    /// Tells the matrices apart (whether the AMG hierarchy holds this one).
    pub(super) id: u64,
}

impl Solver {
    /// Sets p_rgh to the discrete hydrostatic state of the current α (p = 0 at the
    /// atmosphere) and the fluxes to zero. Returns the statistics of its pressure solve; one
    /// that stops short of its tolerance is warned about (the steps then start from a
    /// state a little out of balance, which they correct).
    pub fn set_hydrostatic_p_rgh(&mut self) -> SolveStats {
        // the pressure equation with φ* = φ_g: its solution balances φ_g on every face
        let rau = vec![1.0; self.mesh.n_cells];
        let phig = self.buoyancy_flux(&rau);
        self.p_guess = None;
        // the face force flux is for the velocity correction of a step: none here
        let (_force, stats) = self.solve_pressure(&rau, &phig);
        if !stats.converged {
            tracing::warn!(
                step = self.state.step,
                time = self.state.time,
                solver = "hydrostatic pressure",
                iterations = stats.iterations,
                residual = stats.final_residual,
                tolerance = stats.tolerance,
                "fluid: the initial hydrostatic pressure solve stopped short of its tolerance"
            );
        }
        self.state.phi = vec![0.0; self.mesh.n_faces()];
        self.state.p_rgh_prev.clear();
        stats
    }

    /// The initial guess of a step's first pressure solve: p_rgh extrapolated linearly in
    /// time from this step's start and the one before, `pⁿ + (Δt/Δtⁿ⁻¹)(pⁿ − pⁿ⁻¹)` (None
    /// without history); `state.p_rgh_prev` is advanced to pⁿ. A far smaller first
    /// residual in waves, and fewer pressure iterations a step (measurements:
    /// docs/verification/fluid.md, `Solver::extrapolated_p_rgh`). In a closed box, whose pressure level the solve fixes at the guess's
    /// x[0] ([`Solver::face_laplacian`]), the guess is shifted to keep x[0] = pⁿ[0]: the
    /// level stays where it was instead of drifting on linearly.
    pub(super) fn extrapolated_p_rgh(&mut self, dt: f64) -> Option<Vec<f64>> {
        let st = &mut self.state;
        let nc = st.p_rgh.len();
        if st.p_rgh_prev.len() != nc || st.dt_prev <= 0.0 || nc == 0 {
            st.p_rgh_prev = parallel::par_copy(&st.p_rgh);
            return None;
        }
        let r = dt / st.dt_prev;
        let (p, prev) = (&st.p_rgh, &mut st.p_rgh_prev);
        let shift = if self.closed {
            r * (p[0] - prev[0])
        } else {
            0.0
        };
        let guess = parallel::par_map(nc, |c| p[c] + r * (p[c] - prev[c]) - shift);
        parallel::for_each_par(prev, |c, v| *v = p[c]);
        Some(guess)
    }

    /// Total pressure p = p_rgh + ρ g·(x − x_ref) in each cell.
    pub fn pressure(&self) -> Vec<f64> {
        (0..self.mesh.n_cells)
            .map(|c| self.state.p_rgh[c] + self.rho[c] * self.gh(self.mesh.cell_centres[c]))
            .collect()
    }

    /// Boundary value of p_rgh on boundary face `f`.
    pub(super) fn p_rgh_boundary(&self, f: usize) -> f64 {
        self.p_rgh_boundary_of(&self.state.p_rgh, f)
    }

    /// Boundary value on boundary face `f` of a p_rgh-like field `x`: zero gradient on walls
    /// (and inlets), the hydrostatic p = 0 of the atmosphere elsewhere.
    pub(super) fn p_rgh_boundary_of(&self, x: &[f64], f: usize) -> f64 {
        let o = self.mesh.owner[f];
        if self.is_wall(f) {
            x[o]
        } else {
            -self.rho[o] * self.gh(self.mesh.face_centres[f])
        }
    }

    /// Face buoyancy flux φ_g = −(g·x_f)(ρ_N − ρ_P) δ_f (V/A)_f on internal faces.
    pub(super) fn buoyancy_flux(&self, rau: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    self.buoyancy_flux_face(rau, f)
                } else {
                    0.0
                }
            },
        )
    }

    #[inline]
    pub(super) fn buoyancy_flux_face(&self, rau: &[f64], f: usize) -> f64 {
        let m = &self.mesh;
        let (o, n) = (m.owner[f], m.neighbour[f]);
        let w = m.weights[f];
        let rauf = w * rau[o] + (1.0 - w) * rau[n];
        -self.gh(m.face_centres[f]) * (self.rho[n] - self.rho[o]) * m.delta_coeff[f] * rauf
    }

    /// The matrix of `Σ_f a_f δ_f (x_N − x_P) = Σ_f φ_f` for the face coefficients
    /// `coeff` (a_f), with `boundary(f)` the value of x on the open boundary faces (zero
    /// gradient at walls); in a closed box the level is fixed at x[0]'s. Used by the
    /// pressure equation (built once per outer iteration for all its PISO correctors) and by
    /// the flux correction after mesh motion.
    pub(super) fn face_laplacian(
        &self,
        coeff: &[f64],
        boundary: impl Fn(&Self, usize) -> f64 + Sync,
    ) -> FaceLaplacian {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nc = m.n_cells;
        let up = parallel::par_map(
            ni,
            #[inline(always)]
            |f| -(coeff[f] * m.delta_coeff[f]),
        );
        // [diagonal, open-boundary part of the rhs] of each cell
        let bnd = |f: usize| {
            if self.is_wall(f) {
                [0.0; 2]
            } else {
                let c = coeff[f] * m.delta_coeff[f];
                [c, c * boundary(self, f)]
            }
        };
        let acc = fvm::face_sums(
            m,
            |_| [0.0; 2],
            #[inline(always)]
            |f| {
                let c = coeff[f] * m.delta_coeff[f];
                ([c, 0.0], [c, 0.0])
            },
            Some(&bnd),
            |_, a| a,
        );
        let [mut diag, bnd_rhs] = parallel::par_columns(nc, |c| acc[c]);
        if self.closed {
            // fix the level in cell 0 (consistent: the rhs sums to zero); the rhs gets the
            // other half of this diagonal times x[0] in each solve
            diag[0] *= 2.0;
        }
        static NEXT_ID: AtomicU64 = AtomicU64::new(1);
        FaceLaplacian {
            up,
            diag,
            bnd_rhs,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// Solves `lap` ([`Solver::face_laplacian`]) with the fluxes `phi` for `x` (initial
    /// guess on entry) by the AMG-preconditioned CG, to `rel_tol` of the initial residual
    /// or `abs_tol` (a velocity, [`Settings::p_tol`]). With `better`, the solve starts from
    /// it instead but keeps the tolerance of the start `x` (rel_tol of x's residual). The
    /// matrix goes into the shared pattern and AMG hierarchy unless they hold it already.
    pub(super) fn solve_face_laplacian(
        &mut self,
        lap: &FaceLaplacian,
        phi: &[f64],
        x: &mut [f64],
        rel_tol: f64,
        abs_tol: f64,
        better: Option<Vec<f64>>,
    ) -> SolveStats {
        let m = &self.mesh;
        let nc = m.n_cells;
        // the divergence of phi, then the boundary part of the matrix's rhs
        let mut rhs = fvm::face_sums(
            m,
            |_| 0.0,
            #[inline(always)]
            |f| (-phi[f], phi[f]),
            Some(&|f: usize| -phi[f]),
            #[inline(always)]
            |c, div| div + lap.bnd_rhs[c],
        );
        if self.closed {
            rhs[0] += 0.5 * lap.diag[0] * x[0];
        }
        if self.amg_of != lap.id {
            self.pattern.fill(&lap.diag, &lap.up, &lap.up);
            match &mut self.amg {
                Some(a) => a.update(&self.pattern.csr),
                None => {
                    let saved = self.amg_aggregates.take().and_then(|g| {
                        let amg = Amg::with_aggregates(&self.pattern.csr, &g);
                        if amg.is_none() {
                            tracing::warn!(
                                "the saved AMG aggregates do not fit the pressure matrix; aggregating afresh"
                            );
                        }
                        amg
                    });
                    self.amg = Some(saved.unwrap_or_else(|| Amg::new(&self.pattern.csr)));
                }
            }
            self.amg_of = lap.id;
        }
        // the tolerance is a velocity: the RMS continuity error per cell over a mean face area
        let mut abs = abs_tol * (nc as f64).sqrt() * self.mean_face;
        let mut rel = rel_tol;
        // (a closed box's rhs holds its level from x[0])
        if let Some(b) = better.filter(|b| b.len() == nc && !self.closed) {
            let mut r = vec![0.0; nc];
            let usual = self.pattern.csr.residual(x, &rhs, &mut r);
            if self.pattern.csr.residual(&b, &rhs, &mut r) < usual {
                abs = abs.max(rel * usual);
                rel = 0.0;
                x.copy_from_slice(&b);
            }
        }
        let amg = self.amg.as_mut().expect("built above");
        linalg::pcg_amg(
            &self.pattern.csr,
            amg,
            x,
            &rhs,
            rel,
            abs,
            self.settings.p_max_iterations,
        )
    }

    /// Solves the p_rgh equation `Σ_f (V/A)_f δ_f (p_N − p_P) = Σ_f φ*_f` and returns the
    /// conservative fluxes `φ = φ* − (V/A)_f δ_f Δp` and the face pressure-force flux
    /// `(φ_g − (V/A)_f δ_f Δp)/(V/A)_f` used to correct the cell velocity.
    pub(super) fn solve_pressure(
        &mut self,
        rau: &[f64],
        phi_star: &[f64],
    ) -> (Vec<f64>, SolveStats) {
        let rauf = self.face_rau(rau);
        let lap = self.face_laplacian(&rauf, Self::p_rgh_boundary);
        self.solve_pressure_faces(&rauf, &lap, None, phi_star)
    }

    /// (V/A)_f: linear interpolation on internal faces, the owner's on boundary faces.
    pub(super) fn face_rau(&self, rau: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let w = m.weights[f];
                    w * rau[o] + (1.0 - w) * rau[n]
                } else {
                    rau[m.owner[f]]
                }
            },
        )
    }

    /// The buoyancy part `(g·x_f) (ρ_N − ρ_P) δ_f` of the face force of each internal face.
    pub(super) fn face_buoyancy(&self) -> Vec<f64> {
        let m = &self.mesh;
        parallel::par_map(
            m.n_internal(),
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                self.gh(m.face_centres[f]) * (self.rho[n] - self.rho[o]) * m.delta_coeff[f]
            },
        )
    }

    /// [`Solver::solve_pressure`] with the face coefficients `rauf` ([`Solver::face_rau`]),
    /// their matrix `lap` and, if known, the buoyancy parts of the face forces
    /// ([`Solver::face_buoyancy`]).
    pub(super) fn solve_pressure_faces(
        &mut self,
        rauf: &[f64],
        lap: &FaceLaplacian,
        buoy: Option<&[f64]>,
        phi_star: &[f64],
    ) -> (Vec<f64>, SolveStats) {
        let ni = self.mesh.n_internal();
        let mut p = self
            .p_guess
            .take()
            .unwrap_or_else(|| parallel::par_copy(&self.state.p_rgh));
        let better = self.p_better.take();
        let (rel, abs) = (self.p_rel, self.settings.p_tol);
        // with the non-orthogonal correction: the explicit part k_f·(∇p)_f of the face
        // gradients, from the latest p, moved to the right-hand side; solved n + 1 times
        let mut k_grad: Option<Vec<f64>> = None;
        let stats = match self.settings.non_orthogonal_correctors {
            None => self.solve_face_laplacian(lap, phi_star, &mut p, rel, abs, better),
            Some(n) => {
                let mut better = better;
                let mut stats = None;
                for _ in 0..=n {
                    let kg = self.non_orthogonal_part(&p);
                    let rhs = parallel::par_map(phi_star.len(), |f| {
                        if f < ni {
                            phi_star[f] - rauf[f] * kg[f]
                        } else {
                            phi_star[f]
                        }
                    });
                    stats =
                        Some(self.solve_face_laplacian(lap, &rhs, &mut p, rel, abs, better.take()));
                    k_grad = Some(kg);
                }
                stats.expect("at least one solve")
            }
        };
        let m = &self.mesh;
        self.state.p_rgh = p;
        // φ = φ* − (V/A)_f Δp δ and the face force flux −δ Δp − (g·x_f) δ (ρ_N − ρ_P)
        let pr = &self.state.p_rgh;
        let [phi, force] = parallel::par_columns(
            m.n_faces(),
            #[inline(always)]
            |f| {
                let o = m.owner[f];
                if f < ni {
                    let n = m.neighbour[f];
                    let dp = m.delta_coeff[f] * (pr[n] - pr[o]);
                    let buoy = match buoy {
                        Some(b) => b[f],
                        None => {
                            self.gh(m.face_centres[f])
                                * (self.rho[n] - self.rho[o])
                                * m.delta_coeff[f]
                        }
                    };
                    let dp = match &k_grad {
                        Some(kg) => dp + kg[f],
                        None => dp,
                    };
                    [phi_star[f] - rauf[f] * dp, -dp - buoy]
                } else if !self.is_wall(f) {
                    let dp = m.delta_coeff[f] * (self.p_rgh_boundary(f) - pr[o]);
                    [phi_star[f] - rauf[f] * dp, -dp]
                } else {
                    [phi_star[f], 0.0]
                }
            },
        );
        self.state.phi = phi;
        (force, stats)
    }

    /// The non-orthogonal part `k_f·(∇x)_f` of the face gradient `S_f·∇x` of a p_rgh-like
    /// field `x` on each internal face (zero on boundary faces), `k_f = S_f − δ_f d_f`, with
    /// the Gauss gradient of `x` (boundary values as [`Solver::p_rgh_boundary`]'s)
    /// interpolated to the face.
    pub(super) fn non_orthogonal_part(&self, x: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        let xb: Vec<f64> = (ni..m.n_faces())
            .map(|f| self.p_rgh_boundary_of(x, f))
            .collect();
        let g = fvm::grad(m, x, &xb);
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let w = m.weights[f];
                    let gf = [
                        w * g[o][0] + (1.0 - w) * g[n][0],
                        w * g[o][1] + (1.0 - w) * g[n][1],
                    ];
                    dot(fvm::non_orthogonal_vector(m, f), gf)
                } else {
                    0.0
                }
            },
        )
    }

    /// The face terms of the PISO correctors that stay the same within an outer iteration:
    /// they depend on the momentum matrix's diagonal, ρ and the old levels only.
    pub(super) fn corrector_faces(
        &self,
        dt: f64,
        ddt: &TimeTerms,
        eq: &MomentumEq,
        u_old: &[[f64; 2]],
        phi_old: &[f64],
    ) -> CorrectorFaces {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nc = m.n_cells;
        let rau = parallel::par_map(
            nc,
            #[inline(always)]
            |c| m.volumes[c] / eq.diag[c],
        );
        let [_, a1, a2] = ddt.coef;
        let prev = match &ddt.prev {
            Some((u_prev, _)) if self.state.phi_prev.len() == m.n_faces() => {
                Some((u_prev, &self.state.phi_prev))
            }
            _ => None,
        };
        // [Rhie–Chow time-derivative term, buoyancy flux φ_g] of each internal face
        let [ddt_corr, phig] = parallel::par_columns(
            ni,
            #[inline(always)]
            |f| {
                let s = m.face_areas[f];
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let w = m.weights[f];
                let uof = [
                    w * u_old[o][0] + (1.0 - w) * u_old[n][0],
                    w * u_old[o][1] + (1.0 - w) * u_old[n][1],
                ];
                let diff = phi_old[f] - dot(uof, s);
                let coupling = 1.0 - (diff.abs() / (phi_old[f].abs() + 1e-300)).min(1.0);
                let rho_t = ddt.rho.as_deref().unwrap_or(&self.rho);
                let rhorauf = w * rho_t[o] * rau[o] + (1.0 - w) * rho_t[n] * rau[n];
                let mut corr = -a1 * diff;
                if let Some((u_prev, phi_prev)) = prev {
                    let upf = [
                        w * u_prev[o][0] + (1.0 - w) * u_prev[n][0],
                        w * u_prev[o][1] + (1.0 - w) * u_prev[n][1],
                    ];
                    corr -= a2 * (phi_prev[f] - dot(upf, s));
                }
                [
                    coupling * rhorauf / dt * corr,
                    self.buoyancy_flux_face(&rau, f),
                ]
            },
        );
        let rauf = self.face_rau(&rau);
        CorrectorFaces {
            lap: self.face_laplacian(&rauf, Self::p_rgh_boundary),
            rauf,
            rau,
            ddt_corr,
            phig,
            buoy: self.face_buoyancy(),
        }
    }

    /// The PISO correctors of an outer iteration: each a pressure solve (the last of the
    /// step's last outer iteration to the final tolerance, the others relative), from the
    /// last coupling iteration's solution where `guesses` has one. `at` is (step, outer
    /// iteration, whether it is the last outer iteration). Returns the last solve's figures
    /// (`None` without correctors) and the pressure iterations.
    pub(super) fn piso_correctors(
        &mut self,
        eq: &MomentumEq,
        cf: &CorrectorFaces,
        at: (usize, usize, bool),
        guesses: &mut impl Iterator<Item = Vec<f64>>,
        failures: &mut Failures,
    ) -> (Option<SolveStats>, usize) {
        let (step, outer, last_outer) = at;
        let (mut last_stats, mut iterations) = (None, 0);
        for corr in 0..self.settings.n_corr {
            let last = last_outer && corr + 1 == self.settings.n_corr;
            self.p_rel = if last {
                self.settings.p_final_rel_tol
            } else {
                self.settings.p_rel_tol
            };
            self.p_better = guesses.next();
            let st = self.piso_corrector(eq, cf);
            if self.keep_p_solutions {
                self.p_solutions.push(parallel::par_copy(&self.state.p_rgh));
            }
            tracing::trace!(
                step,
                outer,
                corr,
                iterations = st.iterations,
                initial = st.initial_residual,
                final_residual = st.final_residual,
                "pressure solve"
            );
            failures.check("pressure", &st);
            iterations += st.iterations;
            last_stats = Some(st);
        }
        (last_stats, iterations)
    }

    /// One pressure correction. The Rhie–Chow time term uses the old levels with the
    /// weights of the time derivative: `−(a₁ (φⁿ − Uⁿ_f·S) + a₂ (φⁿ⁻¹ − Uⁿ⁻¹_f·S)) (ρ V/A)_f / dt`
    /// (OpenFOAM's ddtCorr of the backward scheme; Euler: a₁ = −1, a₂ = 0), in `cf`
    /// ([`Solver::corrector_faces`]).
    pub(super) fn piso_corrector(&mut self, eq: &MomentumEq, cf: &CorrectorFaces) -> SolveStats {
        let m = &self.mesh;
        let ni = m.n_internal();
        let u = &self.state.u;
        // H/A per cell
        let hbya = fvm::face_sums(
            m,
            |c| [eq.b[0][c], eq.b[1][c]],
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                (
                    [-(eq.up[f] * u[n][0]), -(eq.up[f] * u[n][1])],
                    [-(eq.lo[f] * u[o][0]), -(eq.lo[f] * u[o][1])],
                )
            },
            None,
            #[inline(always)]
            |c, h| [h[0] / eq.diag[c], h[1] / eq.diag[c]],
        );
        let phi_star = parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                let s = m.face_areas[f];
                if f >= ni {
                    return if self.is_wall(f) {
                        // wall: the flux of the wall's own motion (and an inlet's)
                        self.given_flux(f)
                    } else {
                        dot(hbya[m.owner[f]], s)
                    };
                }
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let w = m.weights[f];
                let hf = [
                    w * hbya[o][0] + (1.0 - w) * hbya[n][0],
                    w * hbya[o][1] + (1.0 - w) * hbya[n][1],
                ];
                let v = dot(hf, s) + cf.ddt_corr[f];
                v + cf.phig[f]
            },
        );
        let (force, stats) =
            self.solve_pressure_faces(&cf.rauf, &cf.lap, Some(&cf.buoy), &phi_star);
        let (rau, inv) = (&cf.rau, &self.recon_inv);
        self.state.u = fvm::reconstruct_then(
            &self.mesh,
            &force,
            #[inline(always)]
            |c, sum| {
                let g = fvm::apply_inverse(inv[c], sum);
                [hbya[c][0] + rau[c] * g[0], hbya[c][1] + rau[c] * g[1]]
            },
        );
        stats
    }
}
