//! The volume fraction: the explicit bounded (MULES-type) VOF step and the mass flux
//! it gives the momentum equation.

use super::Solver;
use super::momentum::TimeTerms;
use super::step::Start;
use crate::fvm;
use crate::mesh::{dot, sub};
use crate::parallel;

/// The largest and smallest value of a cell's neighbourhood while a face loop collects them.
#[derive(Debug, Clone, Copy)]
pub(super) struct MaxMin(pub(super) [f64; 2]);

impl MaxMin {
    /// Of no value: leaves the extrema as they are.
    const NONE: MaxMin = MaxMin([f64::NEG_INFINITY, f64::INFINITY]);
}

impl fvm::Acc for MaxMin {
    #[inline(always)]
    fn add(&mut self, o: MaxMin) {
        self.0 = [self.0[0].max(o.0[0]), self.0[1].min(o.0[1])];
    }
}

impl Solver {
    /// The α phase of a step: the explicit VOF step (two phases) and the mass flux of the
    /// momentum's convection (with one phase, relative to the mesh flux).
    pub(super) fn alpha_phase(&mut self, s: &Start, ddt: &TimeTerms) -> Vec<f64> {
        if self.settings.two_phase {
            // With BDF2 momentum the explicit α step takes the flux extrapolated to the
            // middle of the step, φⁿ + (ω/2)(φⁿ − φⁿ⁻¹) (Adams–Bashforth): with φⁿ alone the
            // free surface (explicit) and momentum (BDF2) together amplify an oscillation by
            // ~3% per wave period at 160 steps per period; Euler momentum with φⁿ is the
            // neutral symplectic pair.
            let extrapolate = ddt.prev.is_some() && self.state.phi_prev.len() == s.phi.len();
            if extrapolate {
                let r = 0.5 * s.dt / self.state.dt_prev;
                for (p, q) in self.state.phi.iter_mut().zip(&self.state.phi_prev) {
                    *p += r * (*p - q);
                }
            }
            let alpha_phi = self.advect_alpha(s.dt);
            let mut rho_phi = parallel::filled(self.mesh.n_faces(), 0.0);
            self.mass_flux(&alpha_phi, &mut rho_phi);
            if extrapolate {
                self.state.phi.clone_from(&s.phi);
            }
            self.update_properties();
            rho_phi
        } else {
            self.single_phase_mass_flux(&s.mesh_flux)
        }
    }

    /// The trapezoidal step's second outer iteration: α again from αⁿ with the mean flux
    /// ½ (φⁿ + φⁿ⁺¹) of the last iterate (SSP-RK2 on a fixed mesh), its mass flux into
    /// `rho_phi` and the properties.
    pub(super) fn alpha_again(&mut self, s: &Start, rho_phi: &mut [f64]) {
        self.state.alpha.clone_from(&s.alpha);
        let latest = parallel::par_copy(&self.state.phi);
        for (p, q) in self.state.phi.iter_mut().zip(&s.phi_alpha) {
            *p = 0.5 * (*p + q);
        }
        let mut alpha_phi = self.advect_alpha(s.dt);
        if !s.moved {
            // SSP-RK2 (Heun) in α: αⁿ⁺¹ = ½ (αⁿ + α₂), α₂ the second Euler stage
            // from α₁; bounded as a convex combination of bounded stages
            let f2 = self.advect_alpha(s.dt);
            for (a, a0) in self.state.alpha.iter_mut().zip(&s.alpha) {
                *a = 0.5 * (*a + a0);
            }
            for (f1, f2) in alpha_phi.iter_mut().zip(&f2) {
                *f1 = 0.5 * (*f1 + f2);
            }
        }
        self.mass_flux(&alpha_phi, rho_phi);
        self.state.phi = latest;
        self.update_properties();
    }

    /// Mass flux relative to the mesh of every face from the water-volume flux `alpha_phi`
    /// of the α step and the volume flux it was advected with (`state.phi`).
    pub(super) fn mass_flux(&self, alpha_phi: &[f64], rho_phi: &mut [f64]) {
        let ph = self.settings.phases;
        parallel::for_each_par(
            rho_phi,
            #[inline(always)]
            |f, r| {
                *r = alpha_phi[f] * (ph.rho_water - ph.rho_air)
                    + (self.state.phi[f] - self.mesh_phi[f]) * ph.rho_air
            },
        );
    }

    /// Explicit bounded VOF step (sub-cycled); returns the time-averaged α flux per face.
    pub(super) fn advect_alpha(&mut self, dt: f64) -> Vec<f64> {
        let nsub = self.settings.alpha_subcycles.max(1);
        let h = dt / nsub as f64;
        let nf = self.mesh.n_faces();
        let nc = self.mesh.n_cells;
        let mut total = parallel::filled(nf, 0.0);
        for k in 0..nsub {
            // volumes change linearly over the step (constant mesh flux)
            let vol = |c: usize, j: usize| {
                let r = j as f64 / nsub as f64;
                (1.0 - r) * self.v_old[c] + r * self.mesh.volumes[c]
            };
            let v0 = parallel::par_map(
                nc,
                #[inline(always)]
                |c| vol(c, k),
            );
            let v1 = parallel::par_map(
                nc,
                #[inline(always)]
                |c| vol(c, k + 1),
            );
            let fl = self.alpha_flux_limited(h, &v0, &v1);
            let m = &self.mesh;
            let alpha = &self.state.alpha;
            self.state.alpha = fvm::face_sums(
                m,
                |_| 0.0,
                #[inline(always)]
                |f| (fl[f], -fl[f]),
                Some(&|f: usize| fl[f]),
                #[inline(always)]
                |c, div| (alpha[c] * v0[c] - h * div) / v1[c],
            );
            parallel::for_each_par(
                &mut total,
                #[inline(always)]
                |f, t| *t += fl[f] / nsub as f64,
            );
        }
        total
    }

    /// Limited α flux (flux-corrected transport): `F = F_upwind + λ (F_HO − F_upwind)` with
    /// Zalesak's λ keeping each cell within the extrema of its neighbourhood and [0, 1].
    pub(super) fn alpha_flux_limited(&self, h: f64, v0: &[f64], v1: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nf = m.n_faces();
        let nc = m.n_cells;
        let a = &self.state.alpha;
        let phi = parallel::par_map(
            nf,
            #[inline(always)]
            |f| self.state.phi[f] - self.mesh_phi[f],
        );
        // boundary α: inflow air at the atmosphere, water at an inlet, zero gradient
        // otherwise
        let ab: Vec<f64> = (ni..nf)
            .map(|f| {
                if self.is_inlet(f) {
                    1.0
                } else if !self.is_wall(f) && phi[f] < 0.0 {
                    0.0
                } else {
                    a[m.owner[f]]
                }
            })
            .collect();
        let ga = fvm::grad(m, a, &ab);
        // [low-order flux, antidiffusive flux] of each face
        let la = parallel::par_map(
            nf,
            #[inline(always)]
            |f| {
                if f >= ni {
                    return [phi[f] * ab[f - ni], 0.0];
                }
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let fl = phi[f];
                let (c, d) = if fl >= 0.0 { (o, n) } else { (n, o) };
                let au = a[c];
                let low = fl * au;
                // van Leer TVD face value
                let dx = sub(m.cell_centres[d], m.cell_centres[c]);
                let delta = a[d] - au;
                let r = if delta.abs() > 1e-12 {
                    2.0 * dot(ga[c], dx) / delta - 1.0
                } else {
                    0.0
                };
                let lim = (r + r.abs()) / (1.0 + r.abs());
                let wc = if c == o {
                    m.weights[f]
                } else {
                    1.0 - m.weights[f]
                };
                let ahigh = au + lim * (1.0 - wc) * delta;
                // interface compression: φ_r = c_α |φ| n̂·S/|S|
                let gf = [
                    m.weights[f] * ga[o][0] + (1.0 - m.weights[f]) * ga[n][0],
                    m.weights[f] * ga[o][1] + (1.0 - m.weights[f]) * ga[n][1],
                ];
                // (not hypot: no overflow to guard against here, and glibc's took 2 % of
                // a step)
                let gm = (gf[0] * gf[0] + gf[1] * gf[1]).sqrt();
                let mut comp = 0.0;
                if gm > 1e-8 / m.face_mag[f] {
                    let nhat = dot(gf, m.face_areas[f]) / (gm * m.face_mag[f]);
                    let phir = self.settings.c_alpha * fl.abs() * nhat;
                    let (ap, am) = if phir >= 0.0 {
                        (a[o], 1.0 - a[n])
                    } else {
                        (a[n], 1.0 - a[o])
                    };
                    comp = phir * ap.clamp(0.0, 1.0) * am.clamp(0.0, 1.0);
                }
                [low, fl * ahigh + comp - low]
            },
        );
        // Zalesak limiter: the extrema of each cell's neighbourhood, and [Σ low-order
        // outflux, Σ antidiffusive influx, Σ antidiffusive outflux]
        let acc = fvm::face_sums(
            m,
            |c| (MaxMin([a[c], a[c]]), [0.0; 3]),
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let [low, anti] = la[f];
                // anti > 0 takes α out of o into n
                let (so, sn) = if anti > 0.0 {
                    ([low, 0.0, anti], [-low, anti, 0.0])
                } else {
                    ([low, -anti, 0.0], [-low, 0.0, -anti])
                };
                ((MaxMin([a[n], a[n]]), so), (MaxMin([a[o], a[o]]), sn))
            },
            Some(&|f: usize| (MaxMin::NONE, [la[f][0], 0.0, 0.0])),
            |_, v| v,
        );
        // [R+, R−] of each cell
        let rpm = parallel::par_map(
            nc,
            #[inline(always)]
            |c| {
                let (MaxMin([amax, amin]), [div_low, pp, pm]) = acc[c];
                let v = v1[c];
                let alow = (a[c] * v0[c] - h * div_low) / v;
                let qp = (amax.min(1.0) - alow).max(0.0) * v / h;
                let qm = (alow - amin.max(0.0)).max(0.0) * v / h;
                let rp = if pp > 0.0 { (qp / pp).min(1.0) } else { 0.0 };
                let rm = if pm > 0.0 { (qm / pm).min(1.0) } else { 0.0 };
                [rp, rm]
            },
        );
        parallel::par_map(
            nf,
            #[inline(always)]
            |f| {
                let [low, anti] = la[f];
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let lam = if anti > 0.0 {
                        rpm[o][1].min(rpm[n][0])
                    } else {
                        rpm[o][0].min(rpm[n][1])
                    };
                    low + lam * anti
                } else {
                    low
                }
            },
        )
    }
}
