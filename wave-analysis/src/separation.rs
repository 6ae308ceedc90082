//! Incident/reflected wave separation from two or more gauges (Goda & Suzuki 1976 for two,
//! the least-squares method of Mansard & Funke 1980 for three or more), at one frequency.
//!
//! With the first-harmonic complex amplitudes c_p of gauges at x_p (η ≈ Re{c_p e^{iωt}}),
//! an incident wave a_I cos(k x − ω t + φ_I) contributes I e^{−i k x} and a reflected wave
//! a_R cos(k x + ω t + φ_R) contributes Z e^{+i k x}:
//!
//!   c_p = I e^{−i k x_p} + Z e^{i k x_p} + ε_p,
//!
//! solved for I, Z by least squares (exactly for two gauges). The energy reflection
//! coefficient is |Z|² / |I|². The 2-gauge system is singular when k Δx = nπ (Δx a multiple
//! of λ/2); Goda & Suzuki advise 0.05 < Δx/λ < 0.45 (mod ½), and a warning is given outside.

use num_complex::Complex64;

/// Incident and reflected complex amplitudes.
#[derive(Debug, Clone, PartialEq)]
pub struct Separated {
    /// Incident complex amplitude I (m), phase at x = 0.
    pub incident: Complex64,
    /// Reflected complex amplitude Z (m), phase at x = 0.
    pub reflected: Complex64,
    /// Energy reflection coefficient |Z|²/|I|² (the R of the study, paper eq. 23; the
    /// amplitude ratio is [`Separated::reflection_amplitude`]).
    pub reflection_energy: f64,
    /// Warnings about the gauge spacing.
    pub warnings: Vec<String>,
}

impl Separated {
    /// Amplitude reflection coefficient |Z|/|I|, the square root of the energy's (an
    /// absorption zone's figure of merit).
    pub fn reflection_amplitude(&self) -> f64 {
        self.reflection_energy.sqrt()
    }
}

/// Spacing checks: for each pair, Δx/λ mod ½ within [0.05, 0.45].
pub fn spacing_warnings(positions: &[f64], k: f64) -> Vec<String> {
    let lambda = 2.0 * std::f64::consts::PI / k;
    let mut w = Vec::new();
    for (i, &a) in positions.iter().enumerate() {
        for &b in &positions[i + 1..] {
            let d = (b - a).abs() / lambda;
            let r = d.rem_euclid(0.5);
            if !(0.05..=0.45).contains(&r) {
                w.push(format!(
                    "gauges at x = {a} m and {b} m are {d:.3} wavelengths apart, near a multiple of half a wavelength (Goda & Suzuki advise 0.05 < Δx/λ < 0.45 mod 1/2): the separation is ill-posed"
                ));
            }
        }
    }
    w
}

/// Separates incident and reflected waves of wavenumber k from gauges at `positions` (m)
/// with first-harmonic amplitudes `coef`. Needs at least two gauges at distinct positions.
pub fn separate(positions: &[f64], coef: &[Complex64], k: f64) -> Result<Separated, String> {
    if positions.len() != coef.len() || positions.len() < 2 {
        return Err(format!(
            "separation needs two or more gauges with one amplitude each (got {} positions, {} amplitudes)",
            positions.len(),
            coef.len()
        ));
    }
    let i = Complex64::i();
    // Normal equations of min Σ |c_p − I u_p − Z v_p|², u = e^{−ikx}, v = e^{ikx}.
    let (mut uu, mut uv, mut vv) = (0.0, Complex64::default(), 0.0);
    let (mut uc, mut vc) = (Complex64::default(), Complex64::default());
    for (&x, &c) in positions.iter().zip(coef) {
        let u = (-i * k * x).exp();
        let v = (i * k * x).exp();
        uu += u.norm_sqr();
        vv += v.norm_sqr();
        uv += u.conj() * v;
        uc += u.conj() * c;
        vc += v.conj() * c;
    }
    let det = uu * vv - uv.norm_sqr();
    if det.abs() < 1e-10 * uu * vv {
        return Err(format!(
            "the gauges at {positions:?} m cannot separate waves of wavelength {:.4} m (spacing a multiple of half a wavelength)",
            2.0 * std::f64::consts::PI / k
        ));
    }
    // [uu uv; conj(uv) vv] [I; Z] = [uc; vc].
    let incident = (uc * vv - uv * vc) / det;
    let reflected = (vc * uu - uv.conj() * uc) / det;
    let reflection_energy = reflected.norm_sqr() / incident.norm_sqr().max(1e-300);
    Ok(Separated {
        incident,
        reflected,
        reflection_energy,
        warnings: spacing_warnings(positions, k),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::{Window, analyse};
    use std::f64::consts::PI;

    /// Incident + reflected regular waves sampled in time at the gauges, then separated.
    fn synthetic(positions: &[f64], noise: f64) -> Separated {
        let (a_i, a_r, period, depth) = (0.0085, 0.0034, 0.7, 0.3);
        let omega = 2.0 * PI / period;
        let k = crate::dispersion::open_water_wavenumber(omega, depth, 9.81);
        let dt = 0.005;
        let t: Vec<f64> = (0..4000).map(|n| n as f64 * dt).collect();
        let w = Window::whole_periods(2.0, 18.0, period, "test".into()).unwrap();
        let coef: Vec<Complex64> = positions
            .iter()
            .enumerate()
            .map(|(p, &x)| {
                let v: Vec<f64> = t
                    .iter()
                    .map(|&t| {
                        a_i * (k * x - omega * t + 0.4).cos()
                            + a_r * (k * x + omega * t - 1.1).cos()
                            + noise * (7.3 * t + p as f64).sin()
                            + 0.2 * a_i * (2.0 * (k * x - omega * t)).cos()
                    })
                    .collect();
                analyse(&t, &v, &w).unwrap().first_harmonic
            })
            .collect();
        separate(positions, &coef, k).unwrap()
    }

    #[test]
    fn two_gauges_recover_amplitudes_within_one_percent() {
        let s = synthetic(&[2.0, 2.2], 0.0);
        assert!((s.incident.norm() - 0.0085).abs() < 0.01 * 0.0085, "{s:?}");
        assert!((s.reflected.norm() - 0.0034).abs() < 0.01 * 0.0034, "{s:?}");
        assert!(s.warnings.is_empty());
        let r = s.reflection_energy;
        assert!((r - (0.0034f64 / 0.0085).powi(2)).abs() < 0.02 * r);
        assert_eq!(s.reflection_amplitude(), r.sqrt());
    }

    #[test]
    fn three_gauges_least_squares_with_noise() {
        let s = synthetic(&[2.0, 2.15, 2.42], 3e-4);
        assert!((s.incident.norm() - 0.0085).abs() < 0.01 * 0.0085, "{s:?}");
        assert!((s.reflected.norm() - 0.0034).abs() < 0.01 * 0.0034, "{s:?}");
    }

    #[test]
    fn half_wavelength_spacing_warns_or_refuses() {
        let k = crate::dispersion::open_water_wavenumber(2.0 * PI / 0.7, 0.3, 9.81);
        let half = PI / k;
        let w = spacing_warnings(&[1.0, 1.0 + 1.01 * half], k);
        assert_eq!(w.len(), 1);
        assert!(
            w[0].contains("near a multiple of half a wavelength"),
            "{}",
            w[0]
        );
        let c = [Complex64::new(1.0, 0.0); 2];
        let e = separate(&[1.0, 1.0 + 2.0 * half], &c, k).unwrap_err();
        assert!(e.contains("cannot separate"), "{e}");
    }
}
