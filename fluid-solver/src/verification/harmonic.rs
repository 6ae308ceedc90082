//! The first harmonic of a sampled signal (wave gauges, forces).

/// First-harmonic complex amplitude Z = a + i b of `η ≈ a cos ωt + b sin ωt + c`: least
/// squares with each sample weighted by its share of the time, (t₊ − t₋)/2, so that the
/// fit is that of the signal over the window and not of where the samples crowd. The
/// adaptive step clusters them by wave phase (1.3–2.8 ms within a period on the
/// paper-resolution case-1 tank), and with equal weights the wave's harmonics then leak
/// into the first: H there read 0.45 % high (1.0339 against 1.0293 of the target).
pub fn complex_amplitude(samples: &[(f64, f64)], omega: f64) -> (f64, f64) {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    let n = samples.len();
    for (k, &(t, y)) in samples.iter().enumerate() {
        let (before, after) = (
            samples[k.saturating_sub(1)].0,
            samples[(k + 1).min(n - 1)].0,
        );
        let w = 0.5 * (after - before);
        let v = nalgebra::Vector3::new((omega * t).cos(), (omega * t).sin(), 1.0);
        m += w * v * v.transpose();
        r += w * v * y;
    }
    match m.lu().solve(&r) {
        Some(x) => (x[0], x[1]),
        None => (f64::NAN, f64::NAN),
    }
}

/// Amplitude of the harmonic of angular frequency `omega` in samples (t, y): see
/// [`complex_amplitude`].
pub fn harmonic_amplitude(samples: &[(f64, f64)], omega: f64) -> f64 {
    let (a, b) = complex_amplitude(samples, omega);
    a.hypot(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_harmonic_ignores_where_the_samples_crowd() {
        // a wave with a 10 % second harmonic, sampled three times as densely near its crests
        // as near its troughs (as the adaptive step does)
        let w = 2.0 * std::f64::consts::PI / 0.8;
        let eta = |t: f64| 0.0125 * (w * t).cos() + 0.00125 * (2.0 * w * t).cos();
        let (mut t, mut samples) = (0.0, Vec::new());
        while t < 3.2 {
            samples.push((t, eta(t)));
            t += 0.001 * (2.0 - (w * t).cos());
        }
        let (a, b) = complex_amplitude(&samples, w);
        assert!((a.hypot(b) / 0.0125 - 1.0).abs() < 1e-4, "{a} {b}");
    }
}
