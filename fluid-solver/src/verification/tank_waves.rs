//! The tank verification: wave height at two gauges, wavelength, and reflection from the
//! absorption zone, from a gauge record of a run with waves.
//!
//! * **Checked** (`tank_case01`, `tank_case19`: waves of paper cases 1 and 19 in a tank
//!   without ice at the paper's resolution): `H_gauge1` 1 m after the generation zone,
//!   `H_gauge2` 1 m before the absorption zone, the `wavelength` from the phase slope of a
//!   gauge array, and the `reflection` of the absorption zone, the amplitude ratio
//!   |a_R| / |a_I| (incident and reflected waves separated over the array by
//!   `wave_analysis`, whose energy ratio is the square), over the last 4 periods.
//! * **Reference:** the target height H of `[waves]`; the linear dispersion relation
//!   ω² = g k tanh(k h); no reflection (0).
//! * **Tolerance:** acceptance: relative 3 % on the heights, relative 1 % on the
//!   wavelength, absolute 0.03 on the reflection, at the paper's resolution: the errors a
//!   coupled run inherits in the waves that reach the ice.

use super::harmonic::complex_amplitude;
use crate::config::probes::Gauge;
use crate::io::probes::GaugeRecord;
use crate::waves::WavesConfig;
use num_complex::Complex64;
use wave_analysis::separation::separate;

/// Tank verification figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TankCheck {
    /// Wave height at gauge1, twice the first-harmonic amplitude (m).
    pub h_gauge1: f64,
    /// Wave height at gauge2, twice the first-harmonic amplitude (m).
    pub h_gauge2: f64,
    /// Wavelength 2π / k from the least-squares phase slope over the gauge array (m).
    pub wavelength: f64,
    /// Wavelength 2π / k of the `k_theory` given (m).
    pub wavelength_theory: f64,
    /// Amplitude reflection coefficient |a_R| / |a_I| of the incident/reflected split
    /// ([`wave_analysis::separation::separate`]; NaN if the fit is singular).
    pub reflection_amplitude: f64,
}

/// Analyses the record: gauges 0 and 1 are gauge1 and gauge2, gauges 2.. an array with
/// spacing below λ/2 between them (for the phase slope and the incident/reflected split,
/// least squares on Z(x) = a_I e^{ikx} + a_R e^{−ikx}).
pub fn analyse(rec: &GaugeRecord, omega: f64, k_theory: f64, t0: f64) -> TankCheck {
    analyse_window(rec, omega, k_theory, t0, f64::INFINITY)
}

/// [`analyse`] on the samples with t0 ≤ t < t1.
pub fn analyse_window(rec: &GaugeRecord, omega: f64, k_theory: f64, t0: f64, t1: f64) -> TankCheck {
    let z: Vec<(f64, f64)> = (0..rec.names.len())
        .map(|g| complex_amplitude(&rec.window(g, t0, t1), omega))
        .collect();
    let h = |g: usize| 2.0 * z[g].0.hypot(z[g].1);
    // phase slope over the array: η ~ cos(kx − ωt) → Z = A e^{ikx}, arg Z grows with k x
    let arr: Vec<usize> = (2..rec.names.len()).collect();
    let mut ph: Vec<(f64, f64)> = Vec::new();
    let mut last = 0.0;
    for (j, &g) in arr.iter().enumerate() {
        let mut p = z[g].1.atan2(z[g].0);
        if j > 0 {
            while p - last > std::f64::consts::PI {
                p -= 2.0 * std::f64::consts::PI;
            }
            while p - last < -std::f64::consts::PI {
                p += 2.0 * std::f64::consts::PI;
            }
        }
        last = p;
        ph.push((rec.x[g], p));
    }
    let n = ph.len() as f64;
    let (sx, sy) = ph.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for p in &ph {
        sxy += (p.0 - mx) * (p.1 - my);
        sxx += (p.0 - mx) * (p.0 - mx);
    }
    let k_meas = sxy / sxx;
    // incident / reflected split with the theoretical k (wave_analysis's separation: its
    // first harmonics are c with η = Re{c e^{iωt}}, the conjugates of ours, a + i b with
    // η = a cos ωt + b sin ωt)
    let positions: Vec<f64> = arr.iter().map(|&g| rec.x[g]).collect();
    let coef: Vec<Complex64> = arr
        .iter()
        .map(|&g| Complex64::new(z[g].0, -z[g].1))
        .collect();
    let reflection_amplitude = separate(&positions, &coef, k_theory)
        .map(|s| s.reflection_amplitude())
        .unwrap_or(f64::NAN);
    TankCheck {
        h_gauge1: h(0),
        h_gauge2: h(1),
        wavelength: 2.0 * std::f64::consts::PI / k_meas,
        wavelength_theory: 2.0 * std::f64::consts::PI / k_theory,
        reflection_amplitude,
    }
}

/// Gauges of the verification: gauge1 1 m after the generation zone, gauge2 1 m before the
/// absorption zone, and an array λ/8 apart from gauge1 to gauge2 (phase slope over several
/// wavelengths, and the incident/reflected separation: at λ/4 a right-going component of
/// wavenumber 3k would read as a reflected one, e^{3ikx_j} = e^{−ikx_j}).
pub fn verification_gauges(waves: &WavesConfig, wavelength: f64) -> Vec<Gauge> {
    let g1 = waves.generation_zone[1] + 1.0;
    let g2 = waves.absorption_zone[0] - 1.0;
    let mut g = vec![
        Gauge {
            name: "gauge1".into(),
            x: g1,
        },
        Gauge {
            name: "gauge2".into(),
            x: g2,
        },
    ];
    let n = ((g2 - g1) / (0.125 * wavelength)).floor() as usize;
    for j in 0..=n {
        g.push(Gauge {
            name: format!("array{j}"),
            x: g1 + j as f64 * 0.125 * wavelength,
        });
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analysis_recovers_incident_and_reflected_waves() {
        let (k, w) = (2.0 * std::f64::consts::PI, 7.85);
        let xs: Vec<f64> = [3.0, 8.0]
            .into_iter()
            .chain((0..8).map(|j| 8.0 - (7 - j) as f64 / 8.0))
            .collect();
        let mut rec = GaugeRecord {
            names: (0..xs.len()).map(|j| format!("g{j}")).collect(),
            x: xs.clone(),
            time: Vec::new(),
            eta: Vec::new(),
        };
        for n in 0..2000 {
            let t = n as f64 * 0.002;
            rec.time.push(t);
            rec.eta.push(
                xs.iter()
                    .map(|&x| {
                        0.0125 * (k * x - w * t).cos() + 0.0005 * (-k * x - w * t + 0.3).cos()
                    })
                    .collect(),
            );
        }
        let c = analyse(&rec, w, k, 0.0);
        assert!((c.reflection_amplitude - 0.04).abs() < 1e-6, "{c:?}");
        assert!((c.wavelength - 1.0).abs() < 0.02, "{c:?}");
        assert!((c.h_gauge1 / 0.025 - 1.0).abs() < 0.05, "{c:?}");
    }
}
