//! Dispersion relations of linear water waves in water of finite depth.
//!
//! * Open water: ω² = g k tanh(k h); its evanescent modes k = i κ with κ tan(κ h) = −ω²/g.
//! * Flexural-gravity waves under a floating thin elastic plate (zero draft, plate inertia):
//!   (D k⁴ + ρ_w g − ρ_i t ω²) k tanh(k h) = ρ_w ω², D = E t³ / (12 (1 − ν²)).
//!   Besides the propagating root k₀ > 0 it has two complex roots with positive real part
//!   (±a + i b, b > 0, when written with Im k > 0) and infinitely many imaginary ones.
//!
//! Roots are returned in the convention of waves e^{i(k x − ω t)}: decaying modes have
//! Im k > 0 so that e^{i k x} decays for x → +∞.

use num_complex::Complex64;
use std::f64::consts::PI;

/// Errors of the root finders (bad parameters; a root finder that did not converge).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DispersionError {
    /// A parameter outside its allowed range.
    #[error("{name} = {value} is not allowed: {allowed}")]
    BadParameter {
        /// Name of the parameter (or expression of parameters) at fault.
        name: &'static str,
        /// The value given, in the parameter's SI unit.
        value: f64,
        /// What is allowed, e.g. "a finite number > 0".
        allowed: &'static str,
    },
    /// A root finder that did not converge.
    #[error("{what} did not converge: {detail}")]
    NoConvergence {
        /// Which root was sought, e.g. "open-water wavenumber".
        what: &'static str,
        /// The equation solved, or the parameters of the failed search.
        detail: String,
    },
}

fn positive(name: &'static str, value: f64) -> Result<f64, DispersionError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(DispersionError::BadParameter {
            name,
            value,
            allowed: "a finite number > 0",
        })
    }
}

/// Real propagating wavenumber k (1/m) of open water: the root of ω² = g k tanh(k h).
///
/// `depth = f64::INFINITY` gives the deep-water k = ω²/g. Robust for every k h: with
/// x = ω² h / g and y = k h, the root of y tanh y = x lies in [max(x, √x), x / tanh(max(x, √x))]
/// (since tanh y < 1 and tanh y < y), and a Newton iteration is kept inside that bracket.
/// Panics never; for invalid input (non-positive or non-finite ω, g; non-positive depth) it
/// returns NaN — use [`try_open_water_wavenumber`] for an error message.
pub fn open_water_wavenumber(omega: f64, depth: f64, g: f64) -> f64 {
    try_open_water_wavenumber(omega, depth, g).unwrap_or(f64::NAN)
}

/// [`open_water_wavenumber`] with errors that name the bad parameter.
pub fn try_open_water_wavenumber(omega: f64, depth: f64, g: f64) -> Result<f64, DispersionError> {
    let omega = positive("omega", omega)?;
    let g = positive("g", g)?;
    if depth == f64::INFINITY {
        return Ok(omega * omega / g);
    }
    let h = positive("depth", depth)?;
    // ω² h / g under- or overflows for absurd ω (a period of 1e308 s gives 0): refused
    // here rather than bracketing a root in [0, NaN]
    let x = omega * omega * h / g;
    if !(x.is_finite() && x >= f64::MIN_POSITIVE) {
        return Err(DispersionError::BadParameter {
            name: "omega^2 depth / g",
            value: x,
            allowed: "a normal finite number > 0 (omega, depth or g out of range)",
        });
    }
    let y = solve_y_tanh_y(x)?;
    Ok(y / h)
}

/// Root y > 0 of y tanh(y) = x (x > 0), bracketed Newton.
fn solve_y_tanh_y(x: f64) -> Result<f64, DispersionError> {
    let mut lo = x.max(x.sqrt());
    let mut hi = x / lo.tanh();
    if hi <= lo {
        return Ok(lo);
    }
    // Eckart's approximation as the first guess, clipped into the bracket.
    let mut y = (x / x.tanh().sqrt()).clamp(lo, hi);
    for _ in 0..200 {
        let t = y.tanh();
        let f = y * t - x;
        if f == 0.0 {
            return Ok(y);
        }
        if f > 0.0 {
            hi = y;
        } else {
            lo = y;
        }
        let df = t + y * (1.0 - t * t);
        let mut next = y - f / df;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - y).abs() <= 1e-15 * y.max(1e-300) || hi - lo <= 4.0 * f64::EPSILON * hi {
            return Ok(next);
        }
        y = next;
    }
    Err(DispersionError::NoConvergence {
        what: "open-water wavenumber",
        detail: format!("y tanh y = {x}"),
    })
}

/// Open-water wavelength λ = 2π / k (m).
pub fn open_water_wavelength(omega: f64, depth: f64, g: f64) -> f64 {
    2.0 * PI / open_water_wavenumber(omega, depth, g)
}

/// Group velocity c_g = (ω / k) (1/2) (1 + 2 k h / sinh(2 k h)) of open water (m/s).
pub fn open_water_group_velocity(omega: f64, depth: f64, g: f64) -> f64 {
    let k = open_water_wavenumber(omega, depth, g);
    let kh2 = 2.0 * k * depth;
    let n = if kh2 > 700.0 || depth == f64::INFINITY {
        0.5
    } else {
        0.5 * (1.0 + kh2 / kh2.sinh())
    };
    n * omega / k
}

/// The first `n` evanescent open-water roots κ_m (1/m), m = 1..n: κ tan(κ h) = −ω²/g with
/// κ_m in ((m − ½)π/h, mπ/h). The modes are k = i κ_m (decaying as e^{−κ x}).
pub fn open_water_evanescent(
    omega: f64,
    depth: f64,
    g: f64,
    n: usize,
) -> Result<Vec<f64>, DispersionError> {
    let omega = positive("omega", omega)?;
    let g = positive("g", g)?;
    let h = positive("depth", depth)?;
    let sigma = omega * omega / g;
    imaginary_roots(h, n, |_| (sigma, 0.0)).ok_or_else(|| DispersionError::NoConvergence {
        what: "open-water evanescent roots",
        detail: format!("ω²h/g = {}", sigma * h),
    })
}

/// The first `n` roots κ > 0 of κ tan(κ h) = −s(κ) with s > 0, one or more in each interval
/// ((m − ½)π/h, mπ/h). Written as κ h = mπ − δ, δ ∈ (0, π/2), the relation is
/// G(δ) = δ − atan(s(κ)/κ) = 0 with G(0) < 0 < G(π/2): solved for δ, so κ keeps full
/// relative precision even when κ h is within rounding of mπ (large κ under a stiff plate).
/// `s` returns (s(κ), ds/dκ).
fn imaginary_roots(h: f64, n: usize, s: impl Fn(f64) -> (f64, f64)) -> Option<Vec<f64>> {
    let mut roots = Vec::with_capacity(n);
    let mut m = 1usize;
    while roots.len() < n {
        let mpi = m as f64 * PI;
        let kappa = |d: f64| (mpi - d) / h;
        let g = |d: f64| {
            let q = kappa(d);
            d - (s(q).0 / q).atan()
        };
        let dg = |d: f64| {
            let q = kappa(d);
            let (sv, ds) = s(q);
            let u = sv / q;
            let du = (ds * q - sv) / (q * q);
            1.0 + du / (1.0 + u * u) / h
        };
        const GRID: usize = 16;
        let mut found = 0;
        for j in 0..GRID {
            let lo = 0.5 * PI * j as f64 / GRID as f64;
            let hi = 0.5 * PI * (j + 1) as f64 / GRID as f64;
            let (glo, ghi) = (g(lo), g(hi));
            if glo == 0.0 || glo.signum() != ghi.signum() {
                let d = bracketed_newton(g, dg, lo, hi)?;
                if roots.len() < n {
                    roots.push(kappa(d));
                }
                found += 1;
            }
        }
        if found != 1 {
            tracing::warn!(
                interval = m,
                found,
                "unusual number of imaginary dispersion roots in ((m-1/2)π/h, mπ/h)"
            );
        }
        if found == 0 {
            return None;
        }
        m += 1;
    }
    Some(roots)
}

/// Newton's method kept inside [a, b] where f(a), f(b) have opposite signs (bisection
/// whenever Newton would leave the bracket).
fn bracketed_newton(
    f: impl Fn(f64) -> f64,
    df: impl Fn(f64) -> f64,
    a: f64,
    b: f64,
) -> Option<f64> {
    let (mut lo, mut hi) = (a, b);
    let flo = f(lo);
    let fhi = f(hi);
    if flo == 0.0 {
        return Some(lo);
    }
    if fhi == 0.0 {
        return Some(hi);
    }
    if flo.signum() == fhi.signum() {
        return None;
    }
    let rising = fhi > 0.0;
    let mut y = 0.5 * (lo + hi);
    for _ in 0..300 {
        let fy = f(y);
        if fy == 0.0 {
            return Some(y);
        }
        if (fy > 0.0) == rising {
            hi = y;
        } else {
            lo = y;
        }
        let mut next = y - fy / df(y);
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - y).abs() <= 1e-15 * y.abs().max(1e-300)
            || hi - lo <= 4.0 * f64::EPSILON * hi.abs()
        {
            return Some(next);
        }
        y = next;
    }
    None
}

/// A floating thin elastic plate (zero draft) on water: all SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plate {
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (–).
    pub poisson: f64,
    /// Ice density ρ_i (kg/m³).
    pub density: f64,
    /// Thickness t (m).
    pub thickness: f64,
}

impl Plate {
    /// Flexural rigidity D = E t³ / (12 (1 − ν²)) (N m).
    pub fn rigidity(&self) -> f64 {
        self.youngs_modulus * self.thickness.powi(3) / (12.0 * (1.0 - self.poisson * self.poisson))
    }

    /// Mass per unit area m = ρ_i t (kg/m²).
    pub fn mass(&self) -> f64 {
        self.density * self.thickness
    }
}

/// Parameters of the flexural-gravity dispersion relation
/// (D k⁴ + ρ_w g − m ω²) k tanh(k h) = ρ_w ω².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlexuralGravity {
    /// Flexural rigidity D (N m).
    pub rigidity: f64,
    /// Plate mass per unit area m = ρ_i t (kg/m²).
    pub mass: f64,
    /// Water density ρ_w (kg/m³).
    pub rho_w: f64,
    /// Gravitational acceleration g (m/s²).
    pub g: f64,
    /// Water depth under the plate h (m).
    pub depth: f64,
    /// Angular frequency ω (rad/s).
    pub omega: f64,
}

/// tanh of a complex number without overflow for large |Re z|.
pub fn ctanh(z: Complex64) -> Complex64 {
    if z.re > 20.0 {
        Complex64::new(1.0, 0.0)
    } else if z.re < -20.0 {
        Complex64::new(-1.0, 0.0)
    } else {
        z.tanh()
    }
}

impl FlexuralGravity {
    /// Parameters for `plate` on water of density `rho_w` (kg/m³) and depth `depth` (m), with
    /// gravity `g` (m/s²) and angular frequency `omega` (rad/s).
    pub fn new(plate: &Plate, rho_w: f64, g: f64, depth: f64, omega: f64) -> Self {
        FlexuralGravity {
            rigidity: plate.rigidity(),
            mass: plate.mass(),
            rho_w,
            g,
            depth,
            omega,
        }
    }

    fn validate(&self) -> Result<(), DispersionError> {
        positive("omega", self.omega)?;
        positive("g", self.g)?;
        positive("rho_w", self.rho_w)?;
        positive("depth", self.depth)?;
        if !(self.rigidity.is_finite() && self.rigidity >= 0.0) {
            return Err(DispersionError::BadParameter {
                name: "rigidity",
                value: self.rigidity,
                allowed: "a finite number >= 0",
            });
        }
        if !(self.mass.is_finite() && self.mass >= 0.0) {
            return Err(DispersionError::BadParameter {
                name: "mass",
                value: self.mass,
                allowed: "a finite number >= 0",
            });
        }
        let a = self.restoring();
        if a <= 0.0 {
            return Err(DispersionError::BadParameter {
                name: "mass",
                value: self.mass,
                allowed: "m ω² < ρ_w g (a plate so heavy or a wave so short that buoyancy no longer restores it is not modelled)",
            });
        }
        Ok(())
    }

    /// ρ_w g − m ω² (Pa/m).
    fn restoring(&self) -> f64 {
        self.rho_w * self.g - self.mass * self.omega * self.omega
    }

    /// Residual of the dispersion relation scaled by ρ_w ω²:
    /// f(k) = (D k⁴ + ρ_w g − m ω²) k tanh(k h) / (ρ_w ω²) − 1.
    pub fn residual(&self, k: Complex64) -> Complex64 {
        let w2 = self.rho_w * self.omega * self.omega;
        (self.rigidity * k.powi(4) + self.restoring()) * k * ctanh(k * self.depth) / w2 - 1.0
    }

    fn residual_and_derivative(&self, k: Complex64) -> (Complex64, Complex64) {
        let w2 = self.rho_w * self.omega * self.omega;
        let h = self.depth;
        let t = ctanh(k * h);
        let p = self.rigidity * k.powi(4) + self.restoring();
        let dp = 4.0 * self.rigidity * k.powi(3);
        let f = p * k * t / w2 - 1.0;
        let df = (dp * k * t + p * t + p * k * h * (1.0 - t * t)) / w2;
        (f, df)
    }

    /// Propagating root k₀ > 0 (1/m). F(k) = (D k⁴ + a) k tanh(k h) − ρ_w ω² increases
    /// monotonically from −ρ_w ω² for a = ρ_w g − m ω² > 0: one bracketed root.
    pub fn propagating(&self) -> Result<f64, DispersionError> {
        self.validate()?;
        let w2 = self.rho_w * self.omega * self.omega;
        let (d, a, h) = (self.rigidity, self.restoring(), self.depth);
        let f = |k: f64| (d * k.powi(4) + a) * k * (k * h).tanh() - w2;
        let df = |k: f64| {
            let t = (k * h).tanh();
            4.0 * d * k.powi(4) * t + (d * k.powi(4) + a) * (t + k * h * (1.0 - t * t))
        };
        // Upper bound: the open-water root of the lighter relation a k tanh(kh) = ρ_w ω².
        let hi0 = solve_y_tanh_y(w2 * h / a)? / h;
        let mut hi = hi0 * 1.0000001 + 1e-12;
        let mut lo = 0.0;
        // The root is ≤ hi0 since D k⁴ ≥ 0; widen only if rounding says otherwise.
        while f(hi) < 0.0 {
            lo = hi;
            hi *= 2.0;
        }
        bracketed_newton(f, df, lo, hi).ok_or_else(|| DispersionError::NoConvergence {
            what: "flexural-gravity propagating root",
            detail: format!("{self:?}"),
        })
    }

    /// Flexural-gravity wavelength 2π / k₀ (m).
    pub fn wavelength(&self) -> Result<f64, DispersionError> {
        Ok(2.0 * PI / self.propagating()?)
    }

    /// The two complex roots with Im k > 0 (the pair ±a + i b; returned as [a + i b, −a + i b]
    /// with a > 0). Requires D > 0. Newton on the full relation starts from the deep-water
    /// quintic D k⁵ + (ρ_w g − m ω²) k − ρ_w ω² = 0 when its root has Re(k) h ≥ 3, from the
    /// shallow-water cubic in k², (D k⁴ + ρ_w g − m ω²) h k² = ρ_w ω², when its root has
    /// |k| h ≤ 0.3, and otherwise follows the deep-water root in depth, in steps that shrink
    /// whenever the root moves by more than a tenth of itself in one step.
    pub fn complex_pair(&self) -> Result<[Complex64; 2], DispersionError> {
        self.validate()?;
        if self.rigidity <= 0.0 {
            return Err(DispersionError::BadParameter {
                name: "rigidity",
                value: self.rigidity,
                allowed: "D > 0 for the complex roots",
            });
        }
        let fail = |detail: String| DispersionError::NoConvergence {
            what: "flexural-gravity complex root",
            detail,
        };
        // The relation is even in k and real on the real axis, so −conj(k) is a root with k:
        // the mirror root −a + ib is as good as a + ib. Accept only a root off both axes.
        let accept = |k: Complex64| {
            let k = Complex64::new(k.re.abs(), k.im);
            (k.re > 1e-6 * k.norm() && k.im > 1e-6 * k.norm() && self.residual(k).norm() < 1e-9)
                .then_some(k)
        };
        let newton = |fg: &FlexuralGravity, k: Complex64| {
            newton_complex(|k| fg.residual_and_derivative(k), k, 1e-13, 100)
        };
        let a = self.restoring();
        let h = self.depth;
        // Deep-water quintic in the scaled variable z = k ℓ, ℓ = (D/a)^{1/4}:
        // z⁵ + z − s = 0, s = ρ_w ω² ℓ / a.
        let ell = (self.rigidity / a).powf(0.25);
        let s = self.rho_w * self.omega * self.omega * ell / a;
        let quintic = |z: Complex64| (z.powi(5) + z - s, 5.0 * z.powi(4) + 1.0);
        let z = quintic_upper_root(s).ok_or_else(|| fail(format!("quintic z⁵ + z = {s}")))?;
        let k_deep = newton_complex(quintic, z, 1e-14, 50).unwrap_or(z) / ell;
        if k_deep.re * h >= 3.0
            && let Some(k) = newton(self, k_deep).and_then(accept)
        {
            return Ok([k, Complex64::new(-k.re, k.im)]);
        }
        // Shallow-water cubic in q = k² ℓ²: q³ + q − σ = 0, σ = ρ_w ω² ℓ² / (a h).
        let shallow_guess = |depth: f64| {
            let sigma = self.rho_w * self.omega * self.omega * ell * ell / (a * depth);
            cubic_upper_root(sigma).map(|q| q.sqrt() / ell)
        };
        if let Some(k_shallow) = shallow_guess(h)
            && k_shallow.norm() * h <= 0.3
            && let Some(k) = newton(self, k_shallow).and_then(accept)
        {
            return Ok([k, Complex64::new(-k.re, k.im)]);
        }
        // Follow a root in log-depth from `from` to the actual depth.
        let follow = |from: f64, mut k: Complex64| -> Option<Complex64> {
            let (mut log_h, log_target) = (from.ln(), h.ln());
            let dir = if log_target < log_h { -1.0 } else { 1.0 };
            let mut step = 0.05;
            let mut this = *self;
            while (log_target - log_h) * dir > 0.0 {
                let next = if dir < 0.0 {
                    (log_h - step).max(log_target)
                } else {
                    (log_h + step).min(log_target)
                };
                this.depth = next.exp();
                match newton(&this, k) {
                    Some(kn) if (kn - k).norm() <= 0.1 * k.norm() => {
                        k = Complex64::new(kn.re.abs(), kn.im);
                        log_h = next;
                        step = (step * 1.5).min(0.05);
                    }
                    _ => {
                        step *= 0.5;
                        if step < 1e-7 {
                            return None;
                        }
                    }
                }
            }
            accept(k)
        };
        // From deep water, where Re(k) h = 20 ...
        if let Some(k) = follow((20.0 / k_deep.re).max(h), k_deep) {
            return Ok([k, Complex64::new(-k.re, k.im)]);
        }
        // ... or from shallow water, where |k| h ≤ 0.1.
        let mut h_s = h;
        for _ in 0..60 {
            match shallow_guess(h_s) {
                Some(k) if k.norm() * h_s > 0.1 => h_s *= 0.5,
                _ => break,
            }
        }
        let mut shallow = *self;
        shallow.depth = h_s;
        if let Some(k) = shallow_guess(h_s)
            .and_then(|k| newton(&shallow, k))
            .and_then(|k| follow(h_s, k))
        {
            return Ok([k, Complex64::new(-k.re, k.im)]);
        }
        Err(fail(format!(
            "no complex root with Re k > 0, Im k > 0 found from deep ({k_deep}) or shallow water (the pair may lie on the imaginary axis for this heavy plate)"
        )))
    }

    /// The first `n` imaginary roots k = i κ_m (κ_m > 0, 1/m):
    /// κ tan(κ h) = −ρ_w ω² / (D κ⁴ + ρ_w g − m ω²). Each interval ((m − ½)π/h, mπ/h) is
    /// searched for sign changes on a fine grid, so a root is not missed if two share it.
    pub fn imaginary(&self, n: usize) -> Result<Vec<f64>, DispersionError> {
        self.validate()?;
        let w2 = self.rho_w * self.omega * self.omega;
        let (d, a) = (self.rigidity, self.restoring());
        imaginary_roots(self.depth, n, |q| {
            let p = d * q.powi(4) + a;
            (w2 / p, -w2 * 4.0 * d * q.powi(3) / (p * p))
        })
        .ok_or_else(|| DispersionError::NoConvergence {
            what: "flexural-gravity imaginary roots",
            detail: format!("{self:?}"),
        })
    }
}

/// The root of z⁵ + z − s = 0 (s > 0) with Re z > 0, Im z > 0, by Durand–Kerner iteration
/// for all five roots.
fn quintic_upper_root(s: f64) -> Option<Complex64> {
    let p = |z: Complex64| z.powi(5) + z - s;
    let radius = 1.0 + s.abs().max(1.0);
    let seed = Complex64::from_polar(1.0, 0.4);
    let mut z: Vec<Complex64> = (0..5).map(|i| seed.powi(i) * radius * 0.5).collect();
    for _ in 0..500 {
        let mut change = 0.0f64;
        for i in 0..5 {
            let mut den = Complex64::new(1.0, 0.0);
            for j in 0..5 {
                if i != j {
                    den *= z[i] - z[j];
                }
            }
            let dz = p(z[i]) / den;
            z[i] -= dz;
            change = change.max(dz.norm() / z[i].norm().max(1e-300));
        }
        if change < 1e-15 {
            break;
        }
    }
    z.into_iter()
        .filter(|z| z.re > 0.0 && z.im > 1e-9 * z.norm() && p(*z).norm() < 1e-8 * (1.0 + s))
        .max_by(|a, b| a.im.total_cmp(&b.im))
}

/// The root of q³ + q − σ = 0 (σ > 0) with Im q > 0, in closed form: the cubic has one
/// real root r > 0 and the pair (−r ± i √(3r² + 4))/2.
fn cubic_upper_root(sigma: f64) -> Option<Complex64> {
    // Real root by Cardano (depressed cubic with p = 1, q = −σ: discriminant > 0).
    let d = (sigma * sigma / 4.0 + 1.0 / 27.0).sqrt();
    let r = (sigma / 2.0 + d).cbrt() + (sigma / 2.0 - d).cbrt();
    (r.is_finite() && r > 0.0).then(|| Complex64::new(-r / 2.0, (3.0 * r * r + 4.0).sqrt() / 2.0))
}

/// Newton's method for a complex function with damping (step halved while |f| grows).
fn newton_complex(
    f: impl Fn(Complex64) -> (Complex64, Complex64),
    mut z: Complex64,
    tol: f64,
    max_iter: usize,
) -> Option<Complex64> {
    let (mut fz, mut dfz) = f(z);
    for _ in 0..max_iter {
        if !(fz.norm().is_finite() && dfz.norm() > 0.0) {
            return None;
        }
        let step = fz / dfz;
        let mut lambda = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let trial = z - step * lambda;
            let (ft, dft) = f(trial);
            if ft.norm().is_finite() && ft.norm() < fz.norm() * (1.0 - 1e-4 * lambda) {
                z = trial;
                fz = ft;
                dfz = dft;
                accepted = true;
                break;
            }
            lambda *= 0.5;
        }
        if step.norm() * lambda <= tol * z.norm().max(1e-300) || fz.norm() < 1e-15 {
            return Some(z);
        }
        if !accepted {
            // No decrease possible: at the root to rounding if the residual is tiny.
            return (fz.norm() < 1e-10).then_some(z);
        }
    }
    (fz.norm() < 1e-10).then_some(z)
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    fn residual_open(omega: f64, k: f64, h: f64) -> f64 {
        (G * k * (k * h).tanh() - omega * omega) / (omega * omega)
    }

    #[test]
    fn open_water_root_satisfies_relation_for_all_kh() {
        // From very shallow (kh ~ 1e-4) to very deep (kh ~ 1e4).
        for &h in &[1e-4, 1e-2, 0.1, 0.3, 0.9, 5.0, 100.0, 1e4] {
            for &period in &[0.3, 0.7, 1.0, 2.0, 10.0, 60.0] {
                let omega = 2.0 * PI / period;
                let k = open_water_wavenumber(omega, h, G);
                assert!(k > 0.0 && k.is_finite(), "h={h} T={period}");
                assert!(residual_open(omega, k, h).abs() < 1e-13, "h={h} T={period}");
            }
        }
    }

    /// Absurd but finite input (a period of 1e308 s, found by the fluid's case fuzzing)
    /// gives an error, not a panic.
    #[test]
    fn extreme_frequencies_are_refused_without_a_panic() {
        for omega in [2.0 * PI / 1e308, 1e-200, 1e200] {
            let r = try_open_water_wavenumber(omega, 0.3, G);
            assert!(r.is_err(), "omega {omega}: {r:?}");
            assert!(open_water_wavenumber(omega, 0.3, G).is_nan());
        }
    }

    #[test]
    fn open_water_limits() {
        let omega = 2.0 * PI / 0.8;
        let deep = open_water_wavenumber(omega, 1e3, G);
        assert!((deep - omega * omega / G).abs() < 1e-12 * deep);
        assert_eq!(
            open_water_wavenumber(omega, f64::INFINITY, G),
            omega * omega / G
        );
        let h = 1e-5;
        let shallow = open_water_wavenumber(omega, h, G);
        assert!((shallow - omega / (G * h).sqrt()).abs() < 1e-3 * shallow);
    }

    #[test]
    fn open_water_wavelengths_of_reference_tanks() {
        // linear_water_waves.json: waves2Foam waveFlume (h 0.4 m, T 2 s) λ = 3.695 m;
        // Proteus regularWaves (h 1 m, T 3 s) λ = 8.693 m, both with g = 9.81.
        let l1 = open_water_wavelength(2.0 * PI / 2.0, 0.4, G);
        let l2 = open_water_wavelength(2.0 * PI / 3.0, 1.0, G);
        assert!((l1 - 3.695).abs() < 5e-4, "{l1}");
        assert!((l2 - 8.693).abs() < 5e-4, "{l2}");
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        assert!(open_water_wavenumber(-1.0, 1.0, G).is_nan());
        assert!(open_water_wavenumber(1.0, 0.0, G).is_nan());
        let e = try_open_water_wavenumber(1.0, -2.0, G).unwrap_err();
        assert_eq!(
            e.to_string(),
            "depth = -2 is not allowed: a finite number > 0"
        );
    }

    #[test]
    fn evanescent_roots_lie_in_their_intervals_and_satisfy_relation() {
        let omega = 2.0 * PI / 0.7;
        let h = 0.3;
        let roots = open_water_evanescent(omega, h, G, 50).unwrap();
        for (m, &q) in roots.iter().enumerate() {
            let m = (m + 1) as f64;
            assert!(q * h > (m - 0.5) * PI && q * h < m * PI);
            let r = q * (q * h).tan() + omega * omega / G;
            assert!(r.abs() < 1e-8 * q, "mode {m}: {r}");
        }
    }

    fn case19() -> FlexuralGravity {
        let plate = Plate {
            youngs_modulus: 870e6,
            poisson: 0.3,
            density: 910.0,
            thickness: 0.01,
        };
        FlexuralGravity::new(&plate, 1000.0, G, 0.3, 2.0 * PI / 0.7)
    }

    #[test]
    fn flexural_roots_satisfy_relation() {
        let fg = case19();
        let k0 = fg.propagating().unwrap();
        assert!(fg.residual(Complex64::new(k0, 0.0)).norm() < 1e-12);
        // Stiffer than open water: longer wave.
        assert!(k0 < open_water_wavenumber(fg.omega, fg.depth, G));
        let [c1, c2] = fg.complex_pair().unwrap();
        assert!(fg.residual(c1).norm() < 1e-10 && fg.residual(c2).norm() < 1e-10);
        assert!(c1.re > 0.0 && c1.im > 0.0);
        // The tanh form amplifies rounding for large κ (D κ⁵ / ρ_w ω² ~ 1e6): check instead
        // that the relation changes sign within a relative 1e-12 of each root.
        for q in fg.imaginary(30).unwrap() {
            let lo = fg.residual(Complex64::new(0.0, q * (1.0 - 1e-12))).re;
            let hi = fg.residual(Complex64::new(0.0, q * (1.0 + 1e-12))).re;
            assert!(lo * hi < 0.0, "{q}: {lo} {hi}");
        }
    }

    #[test]
    fn flexural_tends_to_open_water_as_plate_vanishes() {
        let mut fg = case19();
        fg.rigidity = 1e-12;
        fg.mass = 0.0;
        let k0 = fg.propagating().unwrap();
        let kw = open_water_wavenumber(fg.omega, fg.depth, G);
        assert!((k0 - kw).abs() < 1e-9 * kw);
        let plate_ev = fg.imaginary(5).unwrap();
        let open_ev = open_water_evanescent(fg.omega, fg.depth, G, 5).unwrap();
        for (a, b) in plate_ev.iter().zip(&open_ev) {
            assert!((a - b).abs() < 1e-6 * b);
        }
    }

    #[test]
    fn complex_pair_over_depths_and_stiffness() {
        for &h in &[0.05, 0.3, 0.9, 10.0] {
            for &e in &[1e6, 870e6, 1.6e9, 1e11] {
                let plate = Plate {
                    youngs_modulus: e,
                    poisson: 0.3,
                    density: 910.0,
                    thickness: 0.01,
                };
                let fg = FlexuralGravity::new(&plate, 1000.0, G, h, 2.0 * PI / 0.8);
                let [c, _] = fg.complex_pair().unwrap();
                assert!(fg.residual(c).norm() < 1e-10, "h={h} E={e}: {c}");
            }
        }
    }

    #[test]
    fn too_heavy_plate_is_rejected() {
        let mut fg = case19();
        fg.mass = 1e6;
        let e = fg.propagating().unwrap_err();
        assert!(e.to_string().starts_with("mass = 1000000 is not allowed"));
    }
}
