//! Time series of wave gauges and ice points: CSV input, analysis window, spectra, wave
//! energy (paper eq. 21–22), first-harmonic amplitudes.
//!
//! CSV format (every file this crate reads): a header `time,<name 1>,<name 2>,...`, then one
//! row per sample, comma separated, time in s (increasing, not necessarily uniform), values
//! in m. Lines that are empty or start with `#` are skipped. Gauge files hold the
//! free-surface elevation η above the still-water level; ice-point files the vertical
//! displacement of the point from its rest position; the overwash file the depth of water on
//! top of the ice.

use num_complex::Complex64;
use rustfft::FftPlanner;
use std::path::{Path, PathBuf};

/// Errors of reading or analysing time series.
#[derive(Debug, thiserror::Error)]
pub enum SignalError {
    /// A file that cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A CSV line that breaks the format of the module doc.
    #[error("{}:{line}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Line number (from 1).
        line: usize,
        /// What is wrong with the line.
        message: String,
    },
    /// No usable analysis window (none fits, or it lies outside the record).
    #[error("{0}")]
    Window(String),
    /// A column name that the file does not have.
    #[error("column `{name}` not found in {}; columns are: {}", path.display(), columns.join(", "))]
    NoColumn {
        /// The file.
        path: PathBuf,
        /// The column asked for.
        name: String,
        /// The columns the file has.
        columns: Vec<String>,
    },
}

/// Columns of a CSV file sharing one time axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The file read (used in messages).
    pub path: PathBuf,
    /// Column names after `time`, in file order.
    pub names: Vec<String>,
    /// Sample times (s), strictly increasing.
    pub time: Vec<f64>,
    /// Values of each column (m), in the order of `names`, one per time.
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// Parses the CSV text (see the module doc); `path` is used in messages only.
    pub fn parse(text: &str, path: &Path) -> Result<Table, SignalError> {
        let err = |line: usize, message: String| SignalError::Format {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = lines
            .next()
            .ok_or_else(|| err(1, "empty file: expected a header `time,<names...>`".into()))?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        if names.first().map(String::as_str) != Some("time") || names.len() < 2 {
            return Err(err(
                hline,
                format!("header `{header}`: expected `time,<name>[,<name>...]`"),
            ));
        }
        let names: Vec<String> = names.into_iter().skip(1).collect();
        let mut time = Vec::new();
        let mut columns = vec![Vec::new(); names.len()];
        for (ln, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() + 1 {
                return Err(err(
                    ln,
                    format!(
                        "{} fields, expected {} (time and {} columns)",
                        fields.len(),
                        names.len() + 1,
                        names.len()
                    ),
                ));
            }
            let mut values = fields.iter().map(|f| {
                f.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(ln, format!("`{}` is not a finite number", f.trim())))
            });
            let t = values
                .next()
                .unwrap_or_else(|| Err(err(ln, "no time".into())))?;
            if let Some(&last) = time.last()
                && t <= last
            {
                return Err(err(
                    ln,
                    format!("time {t} does not increase (previous {last})"),
                ));
            }
            time.push(t);
            for (col, v) in columns.iter_mut().zip(values) {
                col.push(v?);
            }
        }
        if time.len() < 2 {
            return Err(err(hline, "fewer than two samples".into()));
        }
        Ok(Table {
            path: path.to_path_buf(),
            names,
            time,
            columns,
        })
    }

    /// Reads and parses a CSV file (see the module doc).
    pub fn read(path: &Path) -> Result<Table, SignalError> {
        let text = std::fs::read_to_string(path).map_err(|source| SignalError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Table::parse(&text, path)
    }

    /// The values of the column `name`; error listing the columns if there is none.
    pub fn column(&self, name: &str) -> Result<&[f64], SignalError> {
        self.names
            .iter()
            .position(|n| n == name)
            .and_then(|i| self.columns.get(i))
            .map(Vec::as_slice)
            .ok_or_else(|| SignalError::NoColumn {
                path: self.path.clone(),
                name: name.to_string(),
                columns: self.names.clone(),
            })
    }
}

/// Writes a CSV with a header line; `rows` are written with full precision.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    std::fs::write(path, s)
}

/// An analysis window [t0, t0 + periods · T] of whole wave periods.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// Start of the window (s).
    pub t0: f64,
    /// Number of whole wave periods in the window.
    pub periods: usize,
    /// Wave period T (s).
    pub period: f64,
    /// Why the window is where it is (printed and written with the results).
    pub reason: String,
}

impl Window {
    /// End of the window t0 + periods · T (s).
    pub fn t1(&self) -> f64 {
        self.t0 + self.periods as f64 * self.period
    }

    /// The largest whole number of periods in [t_start, t_end]; error if not even one fits.
    pub fn whole_periods(
        t_start: f64,
        t_end: f64,
        period: f64,
        reason: String,
    ) -> Result<Window, SignalError> {
        let span = t_end - t_start;
        let periods = if period > 0.0 && span.is_finite() {
            (span / period + 1e-9).floor()
        } else {
            0.0
        };
        if periods < 1.0 {
            return Err(SignalError::Window(format!(
                "no whole wave period of {period} s fits in [{t_start:.3}, {t_end:.3}] s ({reason})"
            )));
        }
        Ok(Window {
            t0: t_start,
            periods: periods as usize,
            period,
            reason,
        })
    }
}

/// Cubic (four-point Lagrange) interpolation of (time, values) at t, linear in the first and
/// last interval, clamped outside: exact for cubics, so resampling a wave record of
/// 20+ samples per period changes its amplitude by less than 1e-5.
pub fn interpolate(time: &[f64], values: &[f64], t: f64) -> f64 {
    let n = time.len().min(values.len());
    if n == 0 {
        return f64::NAN;
    }
    if t <= time[0] {
        return values[0];
    }
    if t >= time[n - 1] {
        return values[n - 1];
    }
    let j = time[..n].partition_point(|&x| x <= t).clamp(1, n - 1);
    if j < 2 || j + 1 >= n {
        let (t0, t1) = (time[j - 1], time[j]);
        let w = (t - t0) / (t1 - t0);
        return values[j - 1] * (1.0 - w) + values[j] * w;
    }
    let idx = [j - 2, j - 1, j, j + 1];
    let mut sum = 0.0;
    for &a in &idx {
        let mut l = 1.0;
        for &b in &idx {
            if a != b {
                l *= (t - time[b]) / (time[a] - time[b]);
            }
        }
        sum += l * values[a];
    }
    sum
}

/// Samples of the series on a uniform grid of `per_period` points per period covering the
/// window exactly (end excluded), by cubic interpolation ([`interpolate`]): the wave
/// frequency then falls on FFT bin `periods` whatever the solver's (possibly adaptive) time
/// step.
pub fn resample(
    time: &[f64],
    values: &[f64],
    window: &Window,
    per_period: usize,
) -> Result<Vec<f64>, SignalError> {
    let (first, last) = match (time.first(), time.last()) {
        (Some(&a), Some(&b)) => (a, b),
        _ => return Err(SignalError::Window("empty series".into())),
    };
    let tol = 1e-9 * window.period;
    if window.t0 < first - tol || window.t1() > last + tol {
        return Err(SignalError::Window(format!(
            "window [{:.3}, {:.3}] s is outside the record [{first:.3}, {last:.3}] s",
            window.t0,
            window.t1()
        )));
    }
    let n = window.periods * per_period;
    let dt = window.period / per_period as f64;
    Ok((0..n)
        .map(|i| interpolate(time, values, window.t0 + i as f64 * dt))
        .collect())
}

/// One-sided spectrum of samples spanning a duration `duration` (s).
#[derive(Debug, Clone)]
pub struct Spectrum {
    /// Frequencies f_j = j / duration (Hz), j = 0..N/2.
    pub freq: Vec<f64>,
    /// Complex amplitudes c_j: η(t) ≈ Σ_j Re{c_j e^{i 2π f_j (t − t0)}} (c_0 is the mean).
    pub coef: Vec<Complex64>,
}

impl Spectrum {
    /// One-sided spectrum (by FFT) of uniformly spaced `samples` covering `duration` (s), end
    /// excluded; phases relative to the first sample.
    pub fn of(samples: &[f64], duration: f64) -> Spectrum {
        let n = samples.len();
        let mut buf: Vec<Complex64> = samples.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        if n > 0 {
            FftPlanner::new().plan_fft_forward(n).process(&mut buf);
        }
        // X_j = Σ_m η_m e^{−2πi jm/N}; for real η, η_m = X_0/N + Σ_j Re{(2 X_j/N) e^{2πi jm/N}}
        // (the Nyquist bin, like the mean, without the factor 2).
        let half = n / 2;
        let coef = (0..=half)
            .map(|j| {
                let x = buf[j] / n as f64;
                if j == 0 || (n.is_multiple_of(2) && j == half) {
                    x
                } else {
                    x * 2.0
                }
            })
            .collect();
        let freq = (0..=half).map(|j| j as f64 / duration).collect();
        Spectrum { freq, coef }
    }

    /// Amplitudes â_j = |c_j| (m).
    pub fn amplitudes(&self) -> Vec<f64> {
        self.coef.iter().map(|c| c.norm()).collect()
    }

    /// Wave energy E = Σ_{j ≥ 1} â_j² / 2 (m²): the discrete form of eq. 21–22,
    /// E = ∫ S(f) df with S the energy density of amplitude components; equal to the
    /// variance of η about its mean (Parseval). The mean (j = 0) is no wave and left out.
    pub fn energy(&self) -> f64 {
        self.coef.iter().skip(1).map(|c| 0.5 * c.norm_sqr()).sum()
    }
}

/// A gauge or ice-point signal analysed over a window.
#[derive(Debug, Clone)]
pub struct Analysed {
    /// Spectrum of the signal resampled over the window.
    pub spectrum: Spectrum,
    /// Complex first-harmonic amplitude at the wave frequency (bin `periods`), phase
    /// relative to t0: η ≈ Re{c e^{iω(t − t0)}}.
    pub first_harmonic: Complex64,
    /// Wave energy over the window (eq. 21–22), m².
    pub energy: f64,
    /// Half the peak-to-peak of the resampled signal in the window (m).
    pub half_peak_to_peak: f64,
    /// Mean over the window (m).
    pub mean: f64,
}

/// Samples per period used for resampling (the Nyquist limit is then 128 harmonics; the
/// sampled peak-to-peak of a sinusoid is then within 1 − cos(π/256) ≈ 8e-5 of the true one).
pub const PER_PERIOD: usize = 256;

/// Analyses (time, values) over `window`: resamples at [`PER_PERIOD`] points per period,
/// then takes the spectrum, first harmonic, energy, half peak-to-peak and mean.
pub fn analyse(time: &[f64], values: &[f64], window: &Window) -> Result<Analysed, SignalError> {
    let samples = resample(time, values, window, PER_PERIOD)?;
    let spectrum = Spectrum::of(&samples, window.periods as f64 * window.period);
    let first_harmonic = spectrum
        .coef
        .get(window.periods)
        .copied()
        .unwrap_or_default();
    let max = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = samples.iter().copied().fold(f64::INFINITY, f64::min);
    let mean = samples.iter().sum::<f64>() / samples.len().max(1) as f64;
    Ok(Analysed {
        energy: spectrum.energy(),
        first_harmonic,
        half_peak_to_peak: 0.5 * (max - min),
        mean,
        spectrum,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sine(a: f64, period: f64, phase: f64, dt: f64, t_end: f64) -> (Vec<f64>, Vec<f64>) {
        let n = (t_end / dt) as usize + 1;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let v = t
            .iter()
            .map(|&t| a * (2.0 * PI * t / period + phase).cos())
            .collect();
        (t, v)
    }

    #[test]
    fn energy_of_a_pure_sinusoid() {
        let (t, v) = sine(0.0085, 0.7, 0.3, 0.7 / 100.0, 20.0);
        let w = Window::whole_periods(2.1, 16.1, 0.7, "test".into()).unwrap();
        assert_eq!(w.periods, 20);
        let a = analyse(&t, &v, &w).unwrap();
        let exact = 0.0085f64.powi(2) / 2.0;
        assert!((a.energy - exact).abs() < 1e-6 * exact, "{}", a.energy);
        assert!((a.first_harmonic.norm() - 0.0085).abs() < 1e-8);
        // Phase relative to t0: cos(ω(t - t0) + ω t0 + 0.3).
        let expect = (2.0 * PI * 2.1 / 0.7 + 0.3).rem_euclid(2.0 * PI);
        assert!((a.first_harmonic.arg().rem_euclid(2.0 * PI) - expect).abs() < 1e-6);
    }

    #[test]
    fn window_not_a_whole_number_of_periods_and_odd_time_step() {
        // dt does not divide the period, and the span offered holds 17.6 periods: the window
        // keeps 17 whole periods and resamples, so there is no leakage.
        let (t, v) = sine(0.02, 0.9, 1.0, 0.0123, 30.0);
        let w = Window::whole_periods(3.0, 3.0 + 17.6 * 0.9, 0.9, "test".into()).unwrap();
        assert_eq!(w.periods, 17);
        let a = analyse(&t, &v, &w).unwrap();
        let exact = 0.02f64.powi(2) / 2.0;
        // Cubic interpolation at 73 samples per period: error ~ (ω dt)⁴ ~ 1e-6.
        assert!(
            (a.energy - exact).abs() < 1e-5 * exact,
            "{}",
            a.energy / exact
        );
        assert!((a.first_harmonic.norm() - 0.02).abs() < 1e-5 * 0.02);
        assert!((a.half_peak_to_peak - 0.02).abs() < 1e-4 * 0.02);
    }

    #[test]
    fn window_errors_are_clear() {
        let e = Window::whole_periods(5.0, 5.5, 0.7, "short record".into()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no whole wave period of 0.7 s fits in [5.000, 5.500] s (short record)"
        );
        let (t, v) = sine(0.01, 1.0, 0.0, 0.01, 5.0);
        let w = Window::whole_periods(2.0, 9.0, 1.0, "x".into()).unwrap();
        let e = analyse(&t, &v, &w).unwrap_err();
        assert!(e.to_string().contains("outside the record"), "{e}");
    }

    #[test]
    fn csv_parsing_and_errors() {
        let p = Path::new("g.csv");
        let t = Table::parse("# c\ntime,front,rear\n0,1,2\n0.5,3,4\n", p).unwrap();
        assert_eq!(t.names, ["front", "rear"]);
        assert_eq!(t.column("rear").unwrap(), &[2.0, 4.0]);
        let e = Table::parse("time,a\n0,1\n0,2\n", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "g.csv:3: time 0 does not increase (previous 0)"
        );
        let e = Table::parse("t,a\n0,1\n", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "g.csv:1: header `t,a`: expected `time,<name>[,<name>...]`"
        );
        let e = Table::parse("time,a\n0,1\n1,x\n", p).unwrap_err();
        assert_eq!(e.to_string(), "g.csv:3: `x` is not a finite number");
        let e = Table::parse("time,a\n0,1\n1,2,3\n", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "g.csv:3: 3 fields, expected 2 (time and 1 columns)"
        );
        assert!(
            t.column("mid")
                .unwrap_err()
                .to_string()
                .contains("columns are: front, rear")
        );
    }
}
