//! Relaxation-zone wave generation and absorption (waves2Foam, paper eq. 1–5).
//!
//! In a zone, after each step of length Δt,
//! `φ = w^(Δt/τ) φ_computed + (1 − w^(Δt/τ)) φ_target`, with
//! `w(σ) = 1 − (exp(σ^3.5) − 1)/(e − 1)`, σ = 0 at the zone's edge towards the computed
//! domain and σ = 1 at the tank end, and τ the relaxation time (`relaxation_time`, default
//! T/100). waves2Foam applies w itself each step (τ = Δt): its zones then stiffen as Δt
//! shrinks, and reflect more; with a fixed τ they act the same at any Δt.
//!
//! The measurements behind the choices below are in docs/verification/fluid.md, section
//! "Relaxation zones (the header of fluid-solver/src/waves/mod.rs)".
//!
//! The absorption zone relaxes U and α by default (`absorption_fields`), with its own τ if
//! `absorption_relaxation_time` is set. The standing component the tank verification
//! measured with the first-order (euler-cn) step does not come from this zone: the fields
//! it relaxes, its τ and its length hardly change it; it grows towards the generation zone
//! and with time, and the second-order step (`time_scheme = "trapezoidal"`, see
//! `TimeScheme::Trapezoidal`) removes it.
//!
//! The generation zone relaxes U only by default (`generation_fields = "velocity"`), towards
//! the target velocity times the computed α; `"velocity+alpha"` relaxes α too, as waves2Foam
//! does. With the first-order step that left a standing pattern growing towards the zone;
//! with the trapezoidal one both are clean. Masking the target velocity with the target α
//! instead of the computed one left a disturbance after the zone that reads as a
//! reflection.
//!
//! The height a zone generates depends on its strength and length: a weak or short zone
//! generates waves higher than its target. The tank verification uses 1 λ and T/400 in the
//! generation zone, and keeps T/100 in the absorption zone (T/400 there reflects more).
//!
//! Where the excess comes from: outside the zone the free wave's horizontal velocity near
//! the trough level is below linear theory for its measured η, where the reversed potential
//! flow of the air above is smeared into the water. The zone imposes linear theory; where
//! its rate −ln w / τ is below ω (σ below about 0.5 at T/100, 0.36 at T/400) the free wave
//! and the target differ and the difference leaves with the wave, less so the stronger the
//! zone. Tried and left out: relaxing the zone's air towards its potential flow instead of
//! rest, and letting the next step's fluxes follow the relaxed U (the Rhie–Chow time term
//! measured against the unrelaxed U; waves2Foam leaves φ as it is, as here); neither made
//! the excess smaller.
//!
//! Generation target: Stokes waves (first or second order) with a ramp
//! `r(t) = ½(1 − cos(π t / t_ramp))`; absorption target: still water.
//!
//! Linear Stokes (z = y − h from the still-water level, θ = kx − ωt):
//! `η = H/2 cos θ`, `u = (πH/T) cosh k(z+h)/sinh kh cos θ`, `v = (πH/T) sinh k(z+h)/sinh kh sin θ`,
//! `ω² = g k tanh kh` (solved by Newton in `wave_analysis::dispersion`).
//! Second order adds `(πH²/8λ) cosh kh (2 + cosh 2kh)/sinh³kh cos 2θ` to η and
//! `(3/16) ω k H² cosh 2k(z+h)/sinh⁴kh (cos 2θ, sin 2θ)` to U (Dean & Dalrymple 1991).

use crate::solver::Solver;
use ipc_schema::case::{CaseError, require};
use serde::Deserialize;

/// `[waves]` of the case file.
///
/// ```toml
/// [waves]
/// theory = "stokes1"            # "stokes1" or "stokes2"; default "stokes1"
/// height = 0.025                # H (m), > 0
/// period = 0.8                  # T (s), > 0
/// ramp_time = 1.6               # ramp-up time (s), >= 0; default 2 T
/// generation_zone = [0.0, 2.0]  # x range (m), starting at the tank's left end
/// absorption_zone = [9.0, 12.0] # x range (m), ending at the tank's right end
/// generation_fields = "velocity" # relaxed in the generation zone: "velocity" or
///                               # "velocity+alpha" (waves2Foam); default "velocity"
/// relaxation_time = 0.008       # τ (s), > 0: a step of Δt relaxes by w^(Δt/τ); default T/100
/// absorption_fields = "velocity+alpha" # relaxed in the absorption zone: "velocity" or
///                               # "velocity+alpha"; default "velocity+alpha"
/// absorption_relaxation_time = 0.008 # τ of the absorption zone (s), > 0; default relaxation_time
/// ```
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WavesConfig {
    /// Wave theory, default "stokes1".
    #[serde(default)]
    pub theory: WaveTheory,
    /// Wave height H (m).
    pub height: f64,
    /// Wave period T (s).
    pub period: f64,
    /// Ramp-up time (s), default 2 T.
    pub ramp_time: Option<f64>,
    /// Generation zone [x0, x1] (m).
    pub generation_zone: [f64; 2],
    /// Absorption zone [x0, x1] (m).
    pub absorption_zone: [f64; 2],
    /// Fields relaxed in the generation zone: "velocity" (default) or "velocity+alpha".
    #[serde(default = "d_generation_fields")]
    pub generation_fields: RelaxedFields,
    /// Relaxation time τ (s) of both zones, default T/100.
    pub relaxation_time: Option<f64>,
    /// Fields relaxed in the absorption zone: "velocity+alpha" (default) or "velocity".
    #[serde(default = "d_absorption_fields")]
    pub absorption_fields: RelaxedFields,
    /// Relaxation time of the absorption zone (s), default `relaxation_time`.
    pub absorption_relaxation_time: Option<f64>,
}

/// Miche's breaking steepness in deep water, H / λ = 0.142 (× tanh(k h) at depth h).
pub const MICHE: f64 = 0.142;

/// `waves.theory`: the wave the zones impose.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
pub enum WaveTheory {
    /// `"stokes1"`: linear (Airy) waves.
    #[default]
    #[serde(rename = "stokes1")]
    Stokes1,
    /// `"stokes2"`: second-order Stokes waves.
    #[serde(rename = "stokes2")]
    Stokes2,
}

/// `waves.generation_fields`, `waves.absorption_fields`: what a relaxation zone relaxes.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
pub enum RelaxedFields {
    /// `"velocity"`: U alone.
    #[serde(rename = "velocity")]
    Velocity,
    /// `"velocity+alpha"`: U and α.
    #[serde(rename = "velocity+alpha")]
    VelocityAlpha,
}

fn d_generation_fields() -> RelaxedFields {
    RelaxedFields::Velocity
}
fn d_absorption_fields() -> RelaxedFields {
    RelaxedFields::VelocityAlpha
}

impl WavesConfig {
    /// The waves of the paper's case 1 (H = 0.025 m, T = 0.8 s, linear, ramped over two
    /// periods) with zones 0–2 m and 9–12 m of a 12 m tank: the fluid's benchmark and the
    /// tests' waves.
    pub fn case1() -> WavesConfig {
        WavesConfig {
            theory: WaveTheory::Stokes1,
            height: 0.025,
            period: 0.8,
            ramp_time: Some(1.6),
            generation_zone: [0.0, 2.0],
            absorption_zone: [9.0, 12.0],
            generation_fields: RelaxedFields::Velocity,
            relaxation_time: None,
            absorption_fields: RelaxedFields::VelocityAlpha,
            absorption_relaxation_time: None,
        }
    }

    /// Checks the values against the tank (length, still-water depth) and the ice extent,
    /// if any.
    ///
    /// A wave that cannot exist is refused here, before any mesh is built: its height must be
    /// below the depth, and below the breaking limit of Miche (1944), H / λ < 0.142 tanh(k h)
    /// with λ and k from the linear dispersion relation at `depth` (the limit of a regular
    /// wave of permanent form; beyond it the wave breaks, and the run failed much later with
    /// "volume fraction out of bounds").
    pub fn validate(
        &self,
        length: f64,
        depth: f64,
        ice: Option<(f64, f64)>,
    ) -> Result<(), CaseError> {
        let pos = |v: f64, f: &str| require(v.is_finite() && v > 0.0, f, v, "must be > 0");
        pos(self.height, "waves.height")?;
        pos(self.period, "waves.period")?;
        require(
            self.height < depth,
            "waves.height",
            self.height,
            &format!("must be below the still-water depth fluid.tank.depth = {depth} m"),
        )?;
        let omega = 2.0 * std::f64::consts::PI / self.period;
        let k = wave_analysis::dispersion::open_water_wavenumber(omega, depth, 9.81);
        let lambda = 2.0 * std::f64::consts::PI / k;
        let limit = MICHE * (k * depth).tanh() * lambda;
        require(
            k.is_finite() && k > 0.0 && self.height < limit,
            "waves.height",
            self.height,
            &format!(
                "must be below the breaking limit of Miche, H < 0.142 tanh(k h) λ = {limit:.4} m \
                 for waves.period = {} s in fluid.tank.depth = {depth} m (λ = {lambda:.4} m, \
                 H/λ = {:.4} > {:.4})",
                self.period,
                self.height / lambda,
                MICHE * (k * depth).tanh()
            ),
        )?;
        if let Some(tau) = self.relaxation_time {
            pos(tau, "waves.relaxation_time")?;
        }
        if let Some(tau) = self.absorption_relaxation_time {
            pos(tau, "waves.absorption_relaxation_time")?;
        }
        if let Some(r) = self.ramp_time {
            require(
                r.is_finite() && r >= 0.0,
                "waves.ramp_time",
                r,
                "must be >= 0",
            )?;
        }
        let [g0, g1] = self.generation_zone;
        let [a0, a1] = self.absorption_zone;
        let show = |z: [f64; 2]| format!("[{}, {}]", z[0], z[1]);
        require(
            g0.abs() < 1e-12 && g1 > g0 && g1 < length,
            "waves.generation_zone",
            show(self.generation_zone),
            &format!("must be [0, x1] with 0 < x1 < tank length {length}"),
        )?;
        require(
            (a1 - length).abs() < 1e-9 && a0 < a1 && a0 > g1,
            "waves.absorption_zone",
            show(self.absorption_zone),
            &format!("must be [x0, {length}] with x0 after the generation zone's end {g1}"),
        )?;
        if let Some((i0, i1)) = ice {
            require(
                i0 > g1,
                "waves.generation_zone",
                show(self.generation_zone),
                &format!("overlaps the ice sheet starting at x = {i0}"),
            )?;
            require(
                i1 < a0,
                "waves.absorption_zone",
                show(self.absorption_zone),
                &format!("overlaps the ice sheet ending at x = {i1}"),
            )?;
        }
        Ok(())
    }
}

/// A regular Stokes wave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StokesWave {
    /// Wave height H, crest to trough of the first-order wave (m).
    pub height: f64,
    /// Period T (s).
    pub period: f64,
    /// Still-water depth h (m).
    pub depth: f64,
    /// Angular frequency ω = 2π / T (rad/s).
    pub omega: f64,
    /// Wavenumber k from the linear dispersion relation ω² = g k tanh(k h) (rad/m).
    pub k: f64,
    /// Second-order Stokes terms added to η and U.
    pub second_order: bool,
    /// Length of the half-cosine ramp of the amplitude from 0 at t = 0 (s).
    pub ramp_time: f64,
    /// sinh(k h), for the velocities.
    sinh_kh: f64,
}

impl StokesWave {
    /// The wave of height `height` (m) and period `period` (s) in depth `depth` (m), with k
    /// from the dispersion relation at g = 9.81 m/s², ramped in over `ramp_time` (s).
    pub fn new(height: f64, period: f64, depth: f64, second_order: bool, ramp_time: f64) -> Self {
        let omega = 2.0 * std::f64::consts::PI / period;
        let k = wave_analysis::dispersion::open_water_wavenumber(omega, depth, 9.81);
        StokesWave {
            height,
            period,
            depth,
            omega,
            k,
            second_order,
            ramp_time,
            sinh_kh: (k * depth).sinh(),
        }
    }

    /// Wavelength 2π / k (m).
    pub fn wavelength(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.k
    }

    fn ramp(&self, t: f64) -> f64 {
        if t >= self.ramp_time {
            1.0
        } else {
            0.5 * (1.0 - (std::f64::consts::PI * t / self.ramp_time).cos())
        }
    }

    /// Free-surface elevation above the still-water level at `x` (m) and `t` (s), in m.
    pub fn eta(&self, x: f64, t: f64) -> f64 {
        let th = self.k * x - self.omega * t;
        let (kh, h) = (self.k * self.depth, self.height);
        let mut e = 0.5 * h * th.cos();
        if self.second_order {
            let lam = self.wavelength();
            e += std::f64::consts::PI * h * h / (8.0 * lam) * kh.cosh() * (2.0 + (2.0 * kh).cosh())
                / kh.sinh().powi(3)
                * (2.0 * th).cos();
        }
        self.ramp(t) * e
    }

    /// Velocity at (x, y), y from the bottom (evaluated at most at the surface).
    pub fn velocity(&self, x: f64, y: f64, t: f64) -> [f64; 2] {
        self.velocity_below_surface(x, y.min(self.depth + self.eta(x, t)).max(0.0), t)
    }

    /// [`StokesWave::velocity`] at a height `zh` above the bottom that the caller has
    /// already limited to the surface (the relaxation zones, which know the elevation).
    fn velocity_below_surface(&self, x: f64, zh: f64, t: f64) -> [f64; 2] {
        let th = self.k * x - self.omega * t;
        let (k, w) = (self.k, self.omega);
        let a = std::f64::consts::PI * self.height / self.period / self.sinh_kh;
        let mut u = [
            a * (k * zh).cosh() * th.cos(),
            a * (k * zh).sinh() * th.sin(),
        ];
        if self.second_order {
            let b = 3.0 / 16.0 * w * k * self.height * self.height / self.sinh_kh.powi(4);
            u[0] += b * (2.0 * k * zh).cosh() * (2.0 * th).cos();
            u[1] += b * (2.0 * k * zh).sinh() * (2.0 * th).sin();
        }
        let r = self.ramp(t);
        [r * u[0], r * u[1]]
    }
}

/// waves2Foam weight `w(σ) = 1 − (exp(σ^3.5) − 1)/(e − 1)`.
pub fn weight(sigma: f64) -> f64 {
    let s = sigma.clamp(0.0, 1.0);
    1.0 - ((s.powf(3.5)).exp() - 1.0) / (std::f64::consts::E - 1.0)
}

/// Relaxation zones of a tank.
#[derive(Debug, Clone)]
pub struct Relaxation {
    /// The target wave of the generation zone (the absorption zone's target is still water).
    pub wave: StokesWave,
    /// (cell, weight, is generation zone) of every cell in a zone.
    cells: Vec<(usize, f64, bool)>,
    /// y range of each zone cell (rectangular cells of the block mesh).
    yrange: Vec<[f64; 2]>,
    /// α is relaxed in the generation zone too.
    generation_alpha: bool,
    /// α is relaxed in the absorption zone too.
    absorption_alpha: bool,
    /// Relaxation times τ (s) of the generation and the absorption zone.
    tau: [f64; 2],
    /// The step length dt and each zone cell's factor w^(dt/τ) for it: computed again only
    /// when the step changes (a pow per zone cell and step was 0.7 % of a bench-tank step).
    factors: (f64, Vec<f64>),
}

impl Relaxation {
    /// The zones of `cfg` on the solver's mesh, for still-water depth `depth` (m): the cells
    /// whose centre lies before the generation zone's end or after the absorption zone's
    /// start, with their waves2Foam weights; the ramp defaults to 2 T, τ to T / 100.
    pub fn new(s: &Solver, cfg: &WavesConfig, depth: f64) -> Relaxation {
        let ramp = cfg.ramp_time.unwrap_or(2.0 * cfg.period);
        let wave = StokesWave::new(
            cfg.height,
            cfg.period,
            depth,
            cfg.theory == WaveTheory::Stokes2,
            ramp,
        );
        let m = &s.mesh;
        let [g0, g1] = cfg.generation_zone;
        let [a0, a1] = cfg.absorption_zone;
        let mut lo = vec![f64::INFINITY; m.n_cells];
        let mut hi = vec![f64::NEG_INFINITY; m.n_cells];
        for f in 0..m.n_faces() {
            for &p in &m.faces[f] {
                let y = m.points[p][1];
                for c in [Some(m.owner[f]), m.neighbour.get(f).copied()]
                    .into_iter()
                    .flatten()
                {
                    lo[c] = lo[c].min(y);
                    hi[c] = hi[c].max(y);
                }
            }
        }
        let mut cells = Vec::new();
        let mut yrange = Vec::new();
        for c in 0..m.n_cells {
            let x = m.cell_centres[c][0];
            let zone = if x < g1 {
                Some(((g1 - x) / (g1 - g0), true))
            } else if x > a0 {
                Some(((x - a0) / (a1 - a0), false))
            } else {
                None
            };
            if let Some((sigma, generating)) = zone {
                cells.push((c, weight(sigma), generating));
                yrange.push([lo[c], hi[c]]);
            }
        }
        Relaxation {
            wave,
            cells,
            yrange,
            generation_alpha: cfg.generation_fields == RelaxedFields::VelocityAlpha,
            absorption_alpha: cfg.absorption_fields == RelaxedFields::VelocityAlpha,
            tau: {
                let t = cfg.relaxation_time.unwrap_or(cfg.period / 100.0);
                [t, cfg.absorption_relaxation_time.unwrap_or(t)]
            },
            factors: (f64::NAN, Vec::new()),
        }
    }

    /// Relaxes U and α towards their targets at time t, after a step of `dt`.
    pub fn apply(&mut self, s: &mut Solver, t: f64, dt: f64) {
        if self.factors.0 != dt || self.factors.1.len() != self.cells.len() {
            let (cells, tau) = (&self.cells, self.tau);
            let f = crate::parallel::par_map(cells.len(), |k| {
                let (_, w, generating) = cells[k];
                w.powf(dt / tau[usize::from(!generating)])
            });
            self.factors = (dt, f);
        }
        let factors = &self.factors.1;
        let depth = self.wave.depth;
        let state = &s.state;
        let cell_centres = &s.mesh.cell_centres;
        // the relaxed (α, U) of every zone cell, in parallel; then written back
        let relaxed = crate::parallel::par_map(self.cells.len(), |k| {
            let (c, _, generating) = self.cells[k];
            let w = factors[k];
            let x = cell_centres[c];
            let [y0, y1] = self.yrange[k];
            let (level, vel) = if generating {
                let eta = depth + self.wave.eta(x[0], t);
                let zh = x[1].min(eta).max(0.0);
                (eta, self.wave.velocity_below_surface(x[0], zh, t))
            } else {
                (depth, [0.0, 0.0])
            };
            let a_t = ((level - y0) / (y1 - y0)).clamp(0.0, 1.0);
            // the target velocity applies to the water in the cell: the target's where α is
            // relaxed too, the computed one where it is not (masking with the target α there
            // relaxes a computed crest that stands above the target surface towards rest)
            let water = if generating && !self.generation_alpha {
                state.alpha[c].clamp(0.0, 1.0)
            } else {
                a_t
            };
            let u_t = [water * vel[0], water * vel[1]];
            let mut a = state.alpha[c];
            if (generating && self.generation_alpha) || (!generating && self.absorption_alpha) {
                a = w * a + (1.0 - w) * a_t;
            }
            let u = state.u[c];
            (
                a,
                [w * u[0] + (1.0 - w) * u_t[0], w * u[1] + (1.0 - w) * u_t[1]],
            )
        });
        for (&(c, _, _), &(a, u)) in self.cells.iter().zip(&relaxed) {
            s.state.alpha[c] = a;
            s.state.u[c] = u;
        }
        s.update_properties();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_ends_and_dispersion() {
        assert!((weight(0.0) - 1.0).abs() < 1e-15);
        assert!(weight(1.0).abs() < 1e-15);
        assert!(weight(0.5) > 0.5);
        let w = StokesWave::new(0.025, 0.8, 0.9, false, 0.0);
        // ω² = g k tanh(k h)
        let r = w.omega * w.omega - 9.81 * w.k * (w.k * 0.9).tanh();
        assert!(r.abs() < 1e-10);
        assert!((w.wavelength() - 1.0).abs() < 0.01, "{}", w.wavelength());
        // linear velocity at the surface crest: πH/T coth kh
        let u = w.velocity(0.0, 0.9, 0.0);
        let c = std::f64::consts::PI * 0.025 / 0.8 / (w.k * 0.9).tanh();
        assert!((u[0] - c).abs() < 1e-12 && u[1].abs() < 1e-12);
    }

    /// The string choices are serde enums: a case file's unknown choice is refused as it is
    /// read, with the key, the value and the choices.
    #[test]
    fn an_unknown_choice_is_refused_with_its_key_and_the_choices() {
        let read = |extra: &str| {
            let text = format!(
                "[waves]\nheight = 0.025\nperiod = 0.8\ngeneration_zone = [0.0, 1.0]\n\
                 absorption_zone = [9.0, 12.0]\n{extra}"
            );
            ipc_schema::case::required_section::<WavesConfig>(
                &text,
                "waves",
                std::path::Path::new("case.toml"),
            )
        };
        let c = read("").unwrap();
        assert_eq!(
            (c.theory, c.generation_fields, c.absorption_fields),
            (
                WaveTheory::Stokes1,
                RelaxedFields::Velocity,
                RelaxedFields::VelocityAlpha
            )
        );
        let c = read("theory = \"stokes2\"\ngeneration_fields = \"velocity+alpha\"\n").unwrap();
        assert_eq!(c.theory, WaveTheory::Stokes2);
        assert_eq!(c.generation_fields, RelaxedFields::VelocityAlpha);
        for (line, key, allowed) in [
            ("theory = \"airy\"", "theory", "`stokes1` or `stokes2`"),
            (
                "generation_fields = \"alpha\"",
                "generation_fields",
                "`velocity` or `velocity+alpha`",
            ),
            (
                "absorption_fields = \"none\"",
                "absorption_fields",
                "`velocity` or `velocity+alpha`",
            ),
        ] {
            let e = read(&format!("{line}\n")).unwrap_err().to_string();
            let value = line.split('"').nth(1).unwrap();
            assert!(
                e.contains(key) && e.contains(value) && e.contains(allowed),
                "{e}"
            );
        }
    }

    #[test]
    fn zones_are_validated() {
        let mut c = WavesConfig {
            ramp_time: None,
            ..WavesConfig::case1()
        };
        c.validate(12.0, 0.9, Some((5.0, 6.0))).unwrap();
        let e = c
            .validate(12.0, 0.9, Some((1.5, 2.5)))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("waves.generation_zone = [0, 2]: overlaps the ice"),
            "{e}"
        );
        c.absorption_zone = [9.0, 11.0];
        let e = c.validate(12.0, 0.9, None).unwrap_err().to_string();
        assert!(e.contains("waves.absorption_zone = [9, 11]"), "{e}");
        c.absorption_zone = [9.0, 12.0];
        c.relaxation_time = Some(0.0);
        let e = c.validate(12.0, 0.9, None).unwrap_err().to_string();
        assert!(e.contains("waves.relaxation_time = 0: must be > 0"), "{e}");
        c.relaxation_time = None;
        c.absorption_relaxation_time = Some(-1.0);
        let e = c.validate(12.0, 0.9, None).unwrap_err().to_string();
        assert!(
            e.contains("waves.absorption_relaxation_time = -1: must be > 0"),
            "{e}"
        );
    }

    /// Class "physically impossible waves": higher than the water is deep, or steeper than
    /// Miche's breaking limit; refused with the field, the value and the limit.
    #[test]
    fn impossible_waves_are_refused() {
        let mut c = WavesConfig {
            ramp_time: None,
            ..WavesConfig::case1()
        };
        c.validate(12.0, 0.9, None).unwrap();
        c.height = 1.2;
        let e = c.validate(12.0, 0.9, None).unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid value waves.height = 1.2: must be below the still-water depth \
             fluid.tank.depth = 0.9 m"
        );
        // T = 0.8 s in 0.9 m: deep water, λ ≈ 1.0 m, limit ≈ 0.142 m
        c.height = 0.15;
        let e = c.validate(12.0, 0.9, None).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "invalid value waves.height = 0.15: must be below the breaking limit of Miche, \
                 H < 0.142 tanh(k h) λ = 0.14"
            ),
            "{e}"
        );
        c.height = 0.13;
        c.validate(12.0, 0.9, None).unwrap();
        // shallow water: the limit falls with the depth (T = 3 s in 0.1 m: about 0.087 m)
        c.height = 0.095;
        c.period = 3.0;
        let e = c.validate(12.0, 0.1, None).unwrap_err().to_string();
        assert!(e.contains("breaking limit of Miche"), "{e}");
    }
}
