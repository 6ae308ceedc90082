//! Linear theory of a finite floating thin elastic plate in water of finite depth.
//!
//! Zero draft, free edges, plate on 0 ≤ x ≤ L, incident wave from x → −∞. Potential
//! Φ = Re{φ(x, z) e^{−iωt}}, z ∈ [−h, 0]. Eigenfunction matching (in the line of Fox & Squire
//! 1994 and Kohout & Meylan et al. 2007):
//!
//! * open water, x < 0: φ = e^{i k₀ x} ψ₀ + Σ_m R_m e^{−i k_m x} ψ_m;
//!   x > L: φ = Σ_m T_m e^{i k_m (x − L)} ψ_m, with ψ_m = cosh k_m(z + h) / cosh k_m h and
//!   k_m tanh k_m h = ω²/g (m = 0 real, m = 1..N imaginary: k_m = i κ_m);
//! * under the plate: φ = Σ_n [a_n e^{i p_n x} + b_n e^{−i p_n (x − L)}] χ_n,
//!   χ_n = cosh p_n(z + h) / cosh p_n h, (D p⁴ + ρ_w g − m ω²) p tanh p h = ρ_w ω²
//!   (n = 0 real, n = 1, 2 the complex pair, n ≥ 3 imaginary; N + 3 modes).
//!
//! Continuity of φ and φ_x at x = 0 and x = L is projected onto ψ_l, l = 0..N, using
//! ∫ψ_m ψ_l dz = A_l δ_ml and ∫χ_n ψ_l dz = B_nl = (τ_n − ω²/g)/(p_n² − k_l²) with
//! τ_n = p_n tanh p_n h = ρ_w ω² / (D p_n⁴ + ρ_w g − m ω²). Eliminating R and T leaves
//!
//!   Σ_n B_nl [(k_l + p_n) a_n + (k_l − p_n) e^{i p_n L} b_n] = 2 k₀ A₀ δ_l0,
//!   Σ_n B_nl [(k_l − p_n) e^{i p_n L} a_n + (k_l + p_n) b_n] = 0,
//!
//! closed by the free-edge conditions w'' = w''' = 0 at both edges, with the plate
//! displacement w = (i/ω) φ_z(x, 0) = (i/ω) Σ τ_n [a_n e^{i p_n x} + b_n e^{−i p_n (x − L)}].
//! The reflection and transmission energy coefficients are R = |R₀|², T = |T₀|²
//! (same medium on both sides).

use crate::dispersion::{DispersionError, FlexuralGravity, Plate, open_water_evanescent};
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

/// A finite floating plate problem, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateProblem {
    /// The ice plate (elastic properties, density, thickness).
    pub plate: Plate,
    /// Plate length L (m).
    pub length: f64,
    /// Water depth h (m).
    pub depth: f64,
    /// Wave period (s).
    pub period: f64,
    /// Water density ρ_w (kg/m³).
    pub rho_w: f64,
    /// Gravitational acceleration g (m/s²).
    pub g: f64,
}

/// Errors of the linear theory.
#[derive(Debug, thiserror::Error)]
pub enum TheoryError {
    /// A root finder of the dispersion relations failed.
    #[error(transparent)]
    Dispersion(#[from] DispersionError),
    /// A problem parameter outside its allowed range.
    #[error("{name} = {value} is not allowed: {allowed}")]
    BadParameter {
        /// Name of the parameter at fault.
        name: &'static str,
        /// The value given, in the parameter's SI unit.
        value: f64,
        /// What is allowed, e.g. "a finite number > 0".
        allowed: &'static str,
    },
    /// The linear matching system is singular; holds N (0 for [`shallow_water_rt`]).
    #[error("the matching system is singular (N = {0} evanescent modes)")]
    Singular(usize),
}

/// Solution of [`PlateProblem`] with a given number of modes.
#[derive(Debug, Clone)]
pub struct PlateSolution {
    /// Evanescent open-water modes N (the plate has N + 3 modes).
    pub evanescent: usize,
    /// Complex reflection coefficient R₀ of the free-surface elevation.
    pub r0: Complex64,
    /// Complex transmission coefficient T₀.
    pub t0: Complex64,
    /// Reflection energy coefficient |R₀|².
    pub r: f64,
    /// Transmission energy coefficient |T₀|².
    pub t: f64,
    /// Open-water wavenumber k₀ (1/m).
    pub k_open: f64,
    /// Plate propagating wavenumber p₀ (1/m).
    pub k_plate: f64,
    /// Plate roots p_n (1/m).
    pub plate_roots: Vec<Complex64>,
    /// τ_n = p_n tanh(p_n h).
    tau: Vec<Complex64>,
    /// Plate mode coefficients a_n, b_n.
    a: Vec<Complex64>,
    b: Vec<Complex64>,
    omega: f64,
    g: f64,
    length: f64,
}

impl PlateSolution {
    /// Complex plate displacement W(x) per unit incident elevation amplitude, at
    /// 0 ≤ x ≤ L from the weather edge, phase relative to the incident crest at x = 0:
    /// W(x) = (g/ω²) Σ τ_n [a_n e^{i p_n x} + b_n e^{−i p_n (x − L)}].
    pub fn displacement(&self, x: f64) -> Complex64 {
        let i = Complex64::i();
        let s: Complex64 = self
            .plate_roots
            .iter()
            .zip(&self.tau)
            .zip(self.a.iter().zip(&self.b))
            .map(|((p, tau), (a, b))| {
                tau * (a * (i * p * x).exp() + b * (-i * p * (x - self.length)).exp())
            })
            .sum();
        s * (self.g / (self.omega * self.omega))
    }

    /// |R + T − 1|.
    pub fn energy_error(&self) -> f64 {
        (self.r + self.t - 1.0).abs()
    }
}

/// A converged solution and the convergence history.
#[derive(Debug, Clone)]
pub struct Converged {
    /// The solution at the last N tried.
    pub solution: PlateSolution,
    /// (N, R, T) for each N tried.
    pub history: Vec<(usize, f64, f64)>,
    /// max(|ΔR|, |ΔT|) between the last two N.
    pub change: f64,
}

fn sech(z: Complex64) -> Complex64 {
    if z.re.abs() > 300.0 {
        Complex64::new(0.0, 0.0)
    } else {
        1.0 / z.cosh()
    }
}

impl PlateProblem {
    /// Angular frequency ω = 2π / period (rad/s).
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.period
    }

    /// Parameters of the flexural-gravity dispersion relation of this problem.
    pub fn fg(&self) -> FlexuralGravity {
        FlexuralGravity::new(&self.plate, self.rho_w, self.g, self.depth, self.omega())
    }

    fn validate(&self) -> Result<(), TheoryError> {
        let checks = [
            ("length", self.length),
            ("depth", self.depth),
            ("period", self.period),
            ("rho_w", self.rho_w),
            ("g", self.g),
        ];
        for (name, value) in checks {
            if !(value.is_finite() && value > 0.0) {
                return Err(TheoryError::BadParameter {
                    name,
                    value,
                    allowed: "a finite number > 0",
                });
            }
        }
        let p = &self.plate;
        let checks = [
            ("youngs_modulus", p.youngs_modulus),
            ("density", p.density),
            ("thickness", p.thickness),
        ];
        for (name, value) in checks {
            if !(value.is_finite() && value > 0.0) {
                return Err(TheoryError::BadParameter {
                    name,
                    value,
                    allowed: "a finite number > 0",
                });
            }
        }
        if !(p.poisson.is_finite() && p.poisson > -1.0 && p.poisson < 0.5) {
            return Err(TheoryError::BadParameter {
                name: "poisson",
                value: p.poisson,
                allowed: "-1 < nu < 0.5",
            });
        }
        Ok(())
    }

    /// Solves the matching problem with N evanescent open-water modes (N + 3 plate modes).
    pub fn solve(&self, n: usize) -> Result<PlateSolution, TheoryError> {
        self.validate()?;
        let fg = self.fg();
        self.solve_with(&fg, n)
    }

    /// As [`PlateProblem::solve`] with given dispersion parameters (lets tests scale D and m
    /// freely).
    pub fn solve_with(&self, fg: &FlexuralGravity, n: usize) -> Result<PlateSolution, TheoryError> {
        let omega = fg.omega;
        let h = fg.depth;
        let g = fg.g;
        let sigma = omega * omega / g;
        let i = Complex64::i();
        let k0 = crate::dispersion::try_open_water_wavenumber(omega, h, g)?;
        let mut k: Vec<Complex64> = vec![Complex64::new(k0, 0.0)];
        k.extend(
            open_water_evanescent(omega, h, g, n)?
                .into_iter()
                .map(|q| Complex64::new(0.0, q)),
        );
        let p0 = fg.propagating()?;
        let mut p: Vec<Complex64> = vec![Complex64::new(p0, 0.0)];
        p.extend(fg.complex_pair()?);
        p.extend(fg.imaginary(n)?.into_iter().map(|q| Complex64::new(0.0, q)));
        let a_coef = fg.rigidity;
        let restoring = fg.rho_w * g - fg.mass * omega * omega;
        let tau: Vec<Complex64> = p
            .iter()
            .map(|pn| fg.rho_w * omega * omega / (a_coef * pn.powi(4) + restoring))
            .collect();
        let a_norm: Vec<Complex64> = k
            .iter()
            .map(|kl| {
                let s = sech(kl * h);
                s * s * (h / 2.0) + crate::dispersion::ctanh(kl * h) / (kl * 2.0)
            })
            .collect();
        let b_mat = |nn: usize, l: usize| (tau[nn] - sigma) / (p[nn] * p[nn] - k[l] * k[l]);
        let e: Vec<Complex64> = p.iter().map(|pn| (i * pn * self.length).exp()).collect();
        let np = p.len();
        let size = 2 * np;
        let mut m = DMatrix::<Complex64>::zeros(size, size);
        let mut rhs = DVector::<Complex64>::zeros(size);
        for l in 0..=n {
            for nn in 0..np {
                let bnl = b_mat(nn, l);
                m[(l, nn)] = bnl * (k[l] + p[nn]);
                m[(l, np + nn)] = bnl * (k[l] - p[nn]) * e[nn];
                m[(n + 1 + l, nn)] = bnl * (k[l] - p[nn]) * e[nn];
                m[(n + 1 + l, np + nn)] = bnl * (k[l] + p[nn]);
            }
        }
        rhs[0] = 2.0 * k0 * a_norm[0];
        // Free edges: w'' = 0, w''' = 0 at x = 0 and x = L (rows 2N+2 .. 2N+5); each row is
        // scaled by p₀^{-2} or p₀^{-3} for conditioning.
        let base = 2 * (n + 1);
        for nn in 0..np {
            let t = tau[nn];
            let q2 = (p[nn] / p0).powi(2);
            let q3 = (p[nn] / p0).powi(3);
            m[(base, nn)] = t * q2;
            m[(base, np + nn)] = t * q2 * e[nn];
            m[(base + 1, nn)] = t * q3;
            m[(base + 1, np + nn)] = -t * q3 * e[nn];
            m[(base + 2, nn)] = t * q2 * e[nn];
            m[(base + 2, np + nn)] = t * q2;
            m[(base + 3, nn)] = t * q3 * e[nn];
            m[(base + 3, np + nn)] = -t * q3;
        }
        // Equilibrate rows then columns (max-norm 1): the plate modes span magnitudes from
        // e^{-κ L} to 1, and partial pivoting alone loses accuracy for large N.
        for r in 0..size {
            let s = (0..size).map(|c| m[(r, c)].norm()).fold(0.0, f64::max);
            if s > 0.0 {
                for c in 0..size {
                    m[(r, c)] /= s;
                }
                rhs[r] /= s;
            }
        }
        let mut col_scale = vec![1.0; size];
        for (c, cs) in col_scale.iter_mut().enumerate() {
            let s = (0..size).map(|r| m[(r, c)].norm()).fold(0.0, f64::max);
            if s > 0.0 {
                *cs = s;
                for r in 0..size {
                    m[(r, c)] /= s;
                }
            }
        }
        let mut x = m.lu().solve(&rhs).ok_or(TheoryError::Singular(n))?;
        for (c, cs) in col_scale.iter().enumerate() {
            x[c] /= *cs;
        }
        let a: Vec<Complex64> = (0..np).map(|j| x[j]).collect();
        let b: Vec<Complex64> = (0..np).map(|j| x[np + j]).collect();
        // R₀ A₀ = Σ (a_n + b_n E_n) B_n0 − A₀;  T₀ A₀ = Σ (a_n E_n + b_n) B_n0.
        let mut r_sum = Complex64::new(0.0, 0.0);
        let mut t_sum = Complex64::new(0.0, 0.0);
        for nn in 0..np {
            let bn0 = b_mat(nn, 0);
            r_sum += (a[nn] + b[nn] * e[nn]) * bn0;
            t_sum += (a[nn] * e[nn] + b[nn]) * bn0;
        }
        let r0 = r_sum / a_norm[0] - 1.0;
        let t0 = t_sum / a_norm[0];
        Ok(PlateSolution {
            evanescent: n,
            r0,
            t0,
            r: r0.norm_sqr(),
            t: t0.norm_sqr(),
            k_open: k0,
            k_plate: p0,
            plate_roots: p,
            tau,
            a,
            b,
            omega,
            g,
            length: self.length,
        })
    }

    /// Solves with N = 8, 16, 32, … until R and T change by less than `tol` between two
    /// successive N (or N reaches `max_n`).
    pub fn solve_converged(&self, tol: f64, max_n: usize) -> Result<Converged, TheoryError> {
        let mut n = 8usize;
        let mut history = Vec::new();
        let mut prev: Option<PlateSolution> = None;
        loop {
            let s = self.solve(n)?;
            history.push((n, s.r, s.t));
            if let Some(pr) = &prev {
                let change = (s.r - pr.r).abs().max((s.t - pr.t).abs());
                if change < tol || n * 2 > max_n {
                    return Ok(Converged {
                        solution: s,
                        history,
                        change,
                    });
                }
            }
            prev = Some(s);
            n *= 2;
        }
    }
}

/// Long-wave (shallow-water) limit of the same problem, solved directly as an ODE system:
/// an independent check of [`PlateProblem::solve`] for k h ≪ 1.
///
/// With φ(x) independent of depth, mass conservation gives the surface velocity
/// −iω w = −h φ″ and the plate obeys D w⁗ + (ρ_w g − m ω²) w = iωρ_w φ, so under the plate
/// φ = Σ_j c_j e^{i p_j x} over the six roots of (D p⁴ + ρ_w g − m ω²) h p² = ρ_w ω²
/// (a cubic in p²), and in open water k² g h = ω². φ and φ′ are continuous at both edges
/// and w″ = w‴ = 0 there. Returns (R, T) = (|R₀|², |T₀|²).
pub fn shallow_water_rt(fg: &FlexuralGravity, length: f64) -> Result<(f64, f64), TheoryError> {
    let (omega, h, g) = (fg.omega, fg.depth, fg.g);
    let i = Complex64::i();
    let k = omega / (g * h).sqrt();
    let a = fg.rho_w * g - fg.mass * omega * omega;
    // s³ + (a/D) s − ρ ω²/(D h) = 0, s = p²: roots by Durand–Kerner.
    let (c1, c0) = (
        a / fg.rigidity,
        -fg.rho_w * omega * omega / (fg.rigidity * h),
    );
    let poly = |z: Complex64| (z * z + c1) * z + c0;
    let seed = Complex64::from_polar(1.0, 0.4);
    let scale = c1.abs().sqrt().max(c0.abs().cbrt()).max(1e-12);
    let mut s: Vec<Complex64> = (0..3).map(|j| seed.powi(j) * scale).collect();
    for _ in 0..500 {
        for j in 0..3 {
            let mut den = Complex64::new(1.0, 0.0);
            for l in 0..3 {
                if l != j {
                    den *= s[j] - s[l];
                }
            }
            let step = poly(s[j]) / den;
            s[j] -= step;
        }
    }
    // Roots p = √s with Im p ≥ 0 (e^{ipx} decays to the right); −p give the other three.
    let p: Vec<Complex64> = s
        .iter()
        .map(|sj| {
            let r = sj.sqrt();
            if r.im < 0.0 || (r.im == 0.0 && r.re < 0.0) {
                -r
            } else {
                r
            }
        })
        .collect();
    // Unknowns: R, T, c⁺_j (of e^{i p_j x}), c⁻_j (of e^{−i p_j (x − L)}).
    let mut m = DMatrix::<Complex64>::zeros(8, 8);
    let mut rhs = DVector::<Complex64>::zeros(8);
    let e: Vec<Complex64> = p.iter().map(|pj| (i * pj * length).exp()).collect();
    let one = Complex64::new(1.0, 0.0);
    // x = 0: 1 + R = Σ (c⁺ + c⁻ E);  k (1 − R) = Σ p (c⁺ − c⁻ E).
    m[(0, 0)] = -one;
    rhs[0] = one;
    m[(1, 0)] = one * k;
    rhs[1] = one * k;
    // x = L: T = Σ (c⁺ E + c⁻);  k T = Σ p (c⁺ E − c⁻).
    m[(2, 1)] = -one;
    m[(3, 1)] = -one * k;
    for j in 0..3 {
        let (pj, ej) = (p[j], e[j]);
        m[(0, 2 + j)] = one;
        m[(0, 5 + j)] = ej;
        m[(1, 2 + j)] = pj;
        m[(1, 5 + j)] = -pj * ej;
        m[(2, 2 + j)] = ej;
        m[(2, 5 + j)] = one;
        m[(3, 2 + j)] = pj * ej;
        m[(3, 5 + j)] = -pj;
        // w ∝ Σ p² (c⁺ e^{ipx} + c⁻ e^{−ip(x−L)}): w″ ∝ Σ p⁴ (c⁺ + c⁻ E) and
        // w‴ ∝ Σ p⁵ (c⁺ − c⁻ E) at x = 0, with E on the other terms at x = L.
        let (p4, p5) = ((pj / k).powi(4), (pj / k).powi(5));
        m[(4, 2 + j)] = p4;
        m[(4, 5 + j)] = p4 * ej;
        m[(5, 2 + j)] = p5;
        m[(5, 5 + j)] = -p5 * ej;
        m[(6, 2 + j)] = p4 * ej;
        m[(6, 5 + j)] = p4;
        m[(7, 2 + j)] = p5 * ej;
        m[(7, 5 + j)] = -p5;
    }
    let x = m.lu().solve(&rhs).ok_or(TheoryError::Singular(0))?;
    Ok((x[0].norm_sqr(), x[1].norm_sqr()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case19() -> PlateProblem {
        PlateProblem {
            plate: Plate {
                youngs_modulus: 870e6,
                poisson: 0.3,
                density: 910.0,
                thickness: 0.01,
            },
            length: 1.0,
            depth: 0.3,
            period: 0.7,
            rho_w: 1000.0,
            g: 9.81,
        }
    }

    #[test]
    fn energy_is_conserved() {
        for n in [4, 16, 40] {
            let s = case19().solve(n).unwrap();
            assert!(s.energy_error() < 1e-8, "N={n}: R={} T={}", s.r, s.t);
        }
    }

    #[test]
    fn symmetric_plate_reflection_and_transmission_are_in_quadrature() {
        // A lossless scatterer symmetric about x = L/2 has R₀ T₀* + R₀* T₀ = 0 (with R₀ at
        // x = 0 and T₀ at x = L): a check on the phases, not implied by |R₀|² + |T₀|² = 1.
        for period in [0.6, 0.7, 1.0, 1.4] {
            let p = PlateProblem { period, ..case19() };
            let s = p.solve(32).unwrap();
            let q = (s.r0 * s.t0.conj()).re;
            assert!(q.abs() < 1e-10, "T={period}: {q}");
        }
    }

    #[test]
    fn agrees_with_the_shallow_water_limit() {
        // Long waves on shallow water under a plate whose roots all have |p| h ≪ 1 (D p⁴ ~
        // ρ_w g at p ~ k): the full theory must approach the depth-averaged one, with an
        // O((kh)²) gap, while R is far from 0.
        let mut gaps = Vec::new();
        for (h, period, e, length) in [(0.02, 10.0, 5e9, 4.0), (0.01, 20.0, 5e10, 6.0)] {
            let p = PlateProblem {
                plate: Plate {
                    youngs_modulus: e,
                    poisson: 0.3,
                    density: 910.0,
                    thickness: 0.05,
                },
                length,
                depth: h,
                period,
                rho_w: 1000.0,
                g: 9.81,
            };
            let fg = p.fg();
            let full = p.solve(64).unwrap();
            let (r, t) = shallow_water_rt(&fg, p.length).unwrap();
            let kh = full.k_open * h;
            println!(
                "h={h} kh={kh:.4}: R full {} shallow {r}, T full {} shallow {t}",
                full.r, full.t
            );
            assert!((r + t - 1.0).abs() < 1e-9, "shallow R + T = {}", r + t);
            assert!(r > 0.05, "R = {r}: not a useful check");
            assert!(
                (full.r - r).abs() < 2e-3 * r,
                "h={h}: full R={} shallow R={r} (kh={kh})",
                full.r
            );
            gaps.push((full.r - r).abs() / r);
        }
        // kh falls 2.8-fold: the relative gap (5e-4, then 5e-5) must fall like (kh)².
        assert!(gaps[1] < gaps[0] / 4.0, "{gaps:?}");
    }

    #[test]
    fn robust_over_a_wide_parameter_range() {
        // Stiffness over five decades, thickness, depth from very shallow to deep, periods
        // from short to long: every solvable case conserves energy.
        let mut solved = 0;
        for e in [1e6, 1e8, 1e10, 1e11] {
            for t in [0.002, 0.02, 0.2] {
                for h in [0.05, 0.3, 3.0, 50.0] {
                    for period in [0.4, 1.0, 3.0, 12.0] {
                        let p = PlateProblem {
                            plate: Plate {
                                youngs_modulus: e,
                                poisson: 0.3,
                                density: 910.0,
                                thickness: t,
                            },
                            length: 1.0,
                            depth: h,
                            period,
                            rho_w: 1000.0,
                            g: 9.81,
                        };
                        match p.solve(16) {
                            Ok(s) => {
                                assert!(
                                    s.energy_error() < 1e-8,
                                    "E={e} t={t} h={h} T={period}: R={} T={}",
                                    s.r,
                                    s.t
                                );
                                solved += 1;
                            }
                            Err(TheoryError::Dispersion(DispersionError::BadParameter {
                                name: "mass",
                                ..
                            })) => {}
                            Err(err) => panic!("E={e} t={t} h={h} T={period}: {err}"),
                        }
                    }
                }
            }
        }
        assert!(solved > 150, "{solved}");
    }

    #[test]
    fn converges_in_modes() {
        let c = case19().solve_converged(1e-6, 256).unwrap();
        assert!(c.change < 1e-6, "{:?}", c.history);
    }

    #[test]
    fn vanishing_plate_reflects_nothing() {
        let p = case19();
        let mut last = f64::INFINITY;
        let mut t_last = 0.0;
        for eps in [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6] {
            let mut fg = p.fg();
            fg.rigidity *= eps;
            fg.mass *= eps;
            let s = p.solve_with(&fg, 20).unwrap();
            assert!(s.r < last, "eps={eps}: R={}", s.r);
            last = s.r;
            t_last = s.t;
            assert!(s.energy_error() < 1e-8);
        }
        // The vanishing plate follows the incident wave: W(x) = e^{i k₀ x} per unit amplitude.
        let mut fg = p.fg();
        fg.rigidity *= 1e-6;
        fg.mass *= 1e-6;
        // Within a few ℓ = (D/ρ_w g)^{1/4} (1.7 mm here) of a free edge the plate cannot bend,
        // which changes W there by O(k ℓ) ≈ 0.014: converged in N, it is physics, not error.
        let s = p.solve_with(&fg, 20).unwrap();
        for x in [0.0, 0.25, 0.5, 0.75, 1.0] {
            let w = s.displacement(x);
            let expect = Complex64::from_polar(1.0, s.k_open * x);
            let tol = if x == 0.0 || x == 1.0 { 1e-2 } else { 1e-3 };
            assert!((w - expect).norm() < tol, "x={x}: W={w}, expected {expect}");
        }
        // R falls like (D, m)²: 1.3e-9 at a millionth of the ice's stiffness and mass.
        assert!(
            last < 1e-8 && (t_last - 1.0).abs() < 1e-8,
            "R={last} T={t_last}"
        );
    }
}
