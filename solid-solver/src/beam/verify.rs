//! Verification of the beam (`beam-solver verify`, `./fsi verify beam` →
//! `results/verify/beam.json`, entries of [`ipc_schema::report`]). Every checked entry
//! carries a relative `tolerance` and `pass`, `newton_iterations_max` is reported only; the
//! command fails (non-zero exit, a table of the failures) if any entry fails.
//!
//! | case | quantity | reference | tolerance |
//! |---|---|---|---|
//! | `freefree`, `cantilever` | `f1`–`f3` | Euler–Bernoulli (β_n L)²/(2π L²) √(D/(ρt)), plane-strain D | 0.5 % |
//! | `freefree`, `cantilever` | `f1_timoshenko`–`f3_timoshenko` | EB with the first-order Timoshenko correction (below) | 0.05 % |
//! | `cantilever` | `tip_deflection` | Euler–Bernoulli P L³/(3D) | 0.1 % |
//! | `cantilever` | `tip_deflection_timoshenko` | P L³/(3D) + shear P L/(kGt) | 1e-6 (the beam's own kinematics: exact to round-off) |
//! | `large_rotation` | `tip_ux`, `tip_uy`, `tip_rotation` | the continuum solid (9-node SVK, plane strain) on the same load | 2 % |
//! | `large_rotation` | `tip_rotation_elastica` | inextensible elastica ([`crate::verify::elastica_tip_rotation`]) | 1 % |
//! | `large_rotation` | `newton_iterations_max` | – | reported |
//!
//! The sheet is the paper's 1 m × 0.01 m with case-1 ice (E = 1.6 GPa, ν = 0.4,
//! ρ = 905 kg/m³), plane strain.
//!
//! **Timoshenko correction.** Shear flexibility and rotary inertia lower the frequencies of
//! the Euler–Bernoulli beam; to first order in r² = t²/12 (Rayleigh quotient with the EB mode
//! w):  ω²_T/ω²_EB = 1 − r² (∫w'²/∫w² + (E'/(kG)) ∫w'''²/∫w''²), both ratios ≈ β_n² (equal
//! for a simply supported beam). Here E'/(kG) = 4.0, and the correction is −0.05 %, −0.12 %,
//! −0.25 % for the free–free f1–f3 (β_n L = 4.73, 7.85, 11.0) and −0.01 %, −0.07 %, −0.20 % for
//! the clamped–free ones: within the 0.5 % the EB comparison allows, and the FE result is
//! checked against the corrected value more tightly.

use super::config::{BeamConfig, Fixed, Probe};
use super::model::Beam;
use crate::verify::{BETA_L_CLAMPED_FREE, BETA_L_FREE_FREE, ICE, SHEET, elastica_tip_rotation};
use crate::{Solid, SolidConfig};
use ipc_schema::report::{Entry, Tolerance, VerifyReport};
use nalgebra::DMatrix;
use std::f64::consts::PI;
use std::path::Path;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// A beam entry (the shared [`Entry`]): within the relative `tolerance` of `reference`, or
/// reported only (`tolerance` `None`).
fn entry(
    case: &str,
    quantity: &str,
    value: f64,
    reference: Option<f64>,
    unit: &str,
    tolerance: Option<f64>,
) -> Entry {
    let e = Entry::new(case, quantity, value, reference, unit);
    match tolerance {
        Some(t) => e.within(Tolerance::Relative(t)),
        None => e,
    }
}

/// The paper's sheet with case-1 ice, `elements` elements.
pub fn sheet(elements: usize) -> BeamConfig {
    let (e, nu, rho) = ICE;
    BeamConfig::sheet(SHEET.0, SHEET.1, elements, rho, e, nu)
}

fn clamp_left(cfg: &mut BeamConfig) {
    cfg.fixed.push(Fixed {
        patch: Some("left".into()),
        point: None,
        components: crate::config::HeldComponents::Xy,
    });
}

/// Euler–Bernoulli frequencies (Hz) for β_n L.
pub fn euler_bernoulli(cfg: &BeamConfig, beta_l: &[f64; 3]) -> [f64; 3] {
    let (d, l) = (cfg.bending_stiffness(), cfg.length);
    beta_l.map(|b| b * b / (2.0 * PI * l * l) * (d / (cfg.density * cfg.thickness)).sqrt())
}

/// First-order Timoshenko factor ω_T/ω_EB of the modes β_n L (see the module
/// documentation), from the EB mode shapes integrated by Simpson's rule.
pub fn timoshenko_factor(cfg: &BeamConfig, beta_l: &[f64; 3], clamped: bool) -> [f64; 3] {
    let l = cfg.length;
    let r2 = cfg.thickness.powi(2) / 12.0;
    let ratio = cfg.plane_modulus() / (cfg.shear_correction * cfg.shear_modulus());
    beta_l.map(|bl| {
        let b = bl / l;
        let (ch, c, sh, s) = (bl.cosh(), bl.cos(), bl.sinh(), bl.sin());
        // w = A(bx) + σ B(bx); derivatives k = 0..3 of cosh ± cos, sinh ± sin.
        let (sg, sigma) = if clamped {
            (-1.0, (ch + c) / (sh + s))
        } else {
            (1.0, (ch - c) / (sh - s))
        };
        let deriv = |x: f64, k: usize| -> f64 {
            let z = b * x;
            let (ch, sh, c, s) = (z.cosh(), z.sinh(), z.cos(), z.sin());
            // d^k/dz^k of cosh z + sg cos z and of sinh z + sg sin z
            let a = [ch + sg * c, sh - sg * s, ch - sg * c, sh + sg * s][k];
            let bb = [sh + sg * s, ch + sg * c, sh - sg * s, ch - sg * c][k];
            b.powi(k as i32) * (a - sigma * bb)
        };
        let n = 4000;
        let h = l / n as f64;
        let integral = |k: usize| -> f64 {
            (0..=n)
                .map(|i| {
                    let w = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    w * deriv(i as f64 * h, k).powi(2)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        let (i0, i1, i2, i3) = (integral(0), integral(1), integral(2), integral(3));
        (1.0 - r2 * (i1 / i0 + ratio * i3 / i2)).sqrt()
    })
}

/// The `count` lowest natural frequencies (Hz) of the beam at its reference state, by a dense
/// symmetric eigen-solve of L⁻¹ K L⁻ᵀ (M = L Lᵀ) on the free DOFs.
///
/// # Errors
/// A mass matrix that is not positive definite.
pub fn natural_frequencies(beam: &mut Beam, count: usize) -> Result<Vec<f64>, BoxError> {
    let n = beam.n_dofs();
    let k = beam.stiffness(&vec![0.0; n]);
    let m = beam.mass().clone();
    let free: Vec<usize> = (0..n).filter(|&d| !beam.held()[d]).collect();
    let nf = free.len();
    let kd = DMatrix::from_fn(nf, nf, |i, j| k.get(free[i], free[j]));
    let md = DMatrix::from_fn(nf, nf, |i, j| m.get(free[i], free[j]));
    let chol = md
        .cholesky()
        .ok_or("beam mass matrix is not positive definite")?;
    let l = chol.l();
    let linv = l
        .clone()
        .try_inverse()
        .ok_or("beam mass matrix factor is singular")?;
    let a = &linv * kd * linv.transpose();
    let a = 0.5 * (&a + a.transpose());
    let mut w2: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
    w2.sort_by(f64::total_cmp);
    Ok(w2
        .iter()
        .take(count)
        .map(|&w| w.max(0.0).sqrt() / (2.0 * PI))
        .collect())
}

/// (FE frequencies, Euler–Bernoulli frequencies, Timoshenko factors) of three modes.
pub type Frequencies = ([f64; 3], [f64; 3], [f64; 3]);

/// First three bending frequencies (Hz), free–free or clamped–free, with the Euler–Bernoulli
/// references and the first-order Timoshenko factors.
///
/// # Errors
/// Eigen-solver failures, or rigid modes not where expected.
pub fn sheet_frequencies(elements: usize, clamped: bool) -> Result<Frequencies, BoxError> {
    let mut cfg = sheet(elements);
    if clamped {
        clamp_left(&mut cfg);
    }
    let (beta, rigid) = if clamped {
        (&BETA_L_CLAMPED_FREE, 0)
    } else {
        (&BETA_L_FREE_FREE, 3)
    };
    let reference = euler_bernoulli(&cfg, beta);
    let factor = timoshenko_factor(&cfg, beta, clamped);
    let mut beam = Beam::new(cfg)?;
    let f = natural_frequencies(&mut beam, rigid + 3)?;
    if f.iter().take(rigid).any(|&fr| fr > 1e-3 * reference[0]) {
        return Err(format!("free-free beam: expected 3 rigid modes, got {f:?} Hz").into());
    }
    Ok(([f[rigid], f[rigid + 1], f[rigid + 2]], reference, factor))
}

/// Index of the interface point at the centre of the right end face.
fn right_end_centre(beam: &Beam) -> Option<usize> {
    let last = beam.n_nodes() - 1;
    beam.outline()
        .iter()
        .position(|p| p.node == last && p.eta == 0.0)
}

/// Clamped–free sheet under a dead transverse end load P = `load` D/L² at the centre of the
/// right end face (through the interface), in `steps` static load steps: tip displacement
/// (u_x, u_y) of the end face's centre, tip rotation (degrees), Newton iterations per step.
///
/// # Errors
/// Solver failures.
pub fn beam_cantilever(
    elements: usize,
    load: f64,
    steps: usize,
) -> Result<([f64; 2], f64, Vec<usize>), BoxError> {
    let mut cfg = sheet(elements);
    clamp_left(&mut cfg);
    let p = load * cfg.bending_stiffness() / cfg.length.powi(2);
    let (l, t) = (cfg.length, cfg.thickness);
    cfg.probe.push(Probe {
        name: "tip".into(),
        position: [l, 0.5 * t],
    });
    let mut beam = Beam::new(cfg)?;
    let k = right_end_centre(&beam).ok_or("no right end face in the interface")?;
    let mut f = vec![0.0; 2 * beam.outline().len()];
    f[2 * k + 1] = -p;
    beam.set_interface_nodal_forces(&f)?;
    let mut its = Vec::new();
    for s in 1..=steps {
        let rep = beam.static_step(s as f64 / steps as f64)?;
        tracing::debug!(
            "load step {s}: residuals {:?} increments {:?}",
            rep.residuals,
            rep.increments
        );
        its.push(rep.iterations);
    }
    let v = beam.probe_values(beam.state())[0];
    let rot = beam.state().u[beam.n_dofs() - 1].to_degrees();
    Ok(([v[0], v[1]], rot, its))
}

/// The continuum solid's cantilever of the same load (uniform end traction −P/t on `right`,
/// as `crate::verify::large_rotation`): tip displacement of the end face's centre and the
/// rotation of the end section (bottom to top corner), degrees.
///
/// # Errors
/// Solver failures.
pub fn continuum_cantilever(
    cells: [usize; 2],
    load: f64,
    steps: usize,
) -> Result<([f64; 2], f64), BoxError> {
    let (e, nu, rho) = ICE;
    let mut cfg = SolidConfig::rectangle(SHEET.0, SHEET.1, cells, rho, e, nu);
    cfg.fixed.push(crate::config::Fixed {
        patch: Some("left".into()),
        point: None,
        components: crate::config::HeldComponents::Xy,
    });
    let p = load * cfg.bending_stiffness() / cfg.length.powi(2);
    cfg.traction.push(crate::config::Traction {
        patch: "right".into(),
        x: "0".into(),
        y: format!("{}", -p / cfg.thickness),
    });
    let (l, t) = (cfg.length, cfg.thickness);
    for (name, y) in [("mid", 0.5 * t), ("bottom", 0.0), ("top", t)] {
        cfg.probe.push(crate::config::Probe {
            name: name.into(),
            position: [l, y],
        });
    }
    let mut solid = Solid::new(cfg)?;
    for k in 1..=steps {
        solid.static_step(k as f64 / steps as f64)?;
    }
    let v = solid.probe_values(solid.state());
    let (dx, dy) = (v[2][0] - v[1][0], t + v[2][1] - v[1][1]);
    Ok(([v[0][0], v[0][1]], -dx.atan2(dy).to_degrees()))
}

/// Sizes of [`run_all`].
#[derive(Debug, Clone, Copy)]
pub struct Sizes {
    /// Number of beam elements of every beam case.
    pub elements: usize,
    /// Continuum mesh (cells along x, through the thickness) of the continuum cantilever the
    /// large-rotation case is compared with.
    pub continuum: [usize; 2],
}

impl Sizes {
    /// The paper's continuum mesh (100 x 4) and 50 beam elements.
    pub fn full() -> Self {
        Sizes {
            elements: 50,
            continuum: [100, 4],
        }
    }
    /// A coarser continuum for a quick pass.
    pub fn quick() -> Self {
        Sizes {
            elements: 50,
            continuum: [50, 2],
        }
    }
}

/// Dead end load of the large-rotation case, P L²/D (tip rotation 69.6°).
pub const LARGE_LOAD: f64 = 5.0;

/// Runs every case, writing `out` as it goes.
///
/// # Errors
/// A case that cannot be run (the entries so far stay written).
pub fn run_all(out: &Path, sizes: Sizes) -> Result<VerifyReport, BoxError> {
    let mut report = VerifyReport::create(out)?;
    for (case, clamped) in [("freefree", false), ("cantilever", true)] {
        let (f, r, factor) = sheet_frequencies(sizes.elements, clamped)?;
        for i in 0..3 {
            let q = format!("f{}", i + 1);
            report.push(entry(case, &q, f[i], Some(r[i]), "Hz", Some(5e-3)))?;
        }
        for i in 0..3 {
            let q = format!("f{}_timoshenko", i + 1);
            let rt = r[i] * factor[i];
            report.push(entry(case, &q, f[i], Some(rt), "Hz", Some(5e-4)))?;
        }
    }
    // Small end load: tip deflection 1e-4 L (geometric nonlinearity ~1e-8).
    let cfg = sheet(sizes.elements);
    let small = 3.0e-4;
    let (tip, _, _) = beam_cantilever(sizes.elements, small, 1)?;
    let p = small * cfg.bending_stiffness() / cfg.length.powi(2);
    let eb = -p * cfg.length.powi(3) / (3.0 * cfg.bending_stiffness());
    let shear = -p * cfg.length / (cfg.shear_correction * cfg.shear_modulus() * cfg.thickness);
    report.push(entry(
        "cantilever",
        "tip_deflection",
        tip[1],
        Some(eb),
        "m",
        Some(1e-3),
    ))?;
    report.push(entry(
        "cantilever",
        "tip_deflection_timoshenko",
        tip[1],
        Some(eb + shear),
        "m",
        Some(1e-6),
    ))?;

    let steps = 10;
    let (bt, brot, its) = beam_cantilever(sizes.elements, LARGE_LOAD, steps)?;
    let t0 = std::time::Instant::now();
    let (ct, crot) = continuum_cantilever(sizes.continuum, LARGE_LOAD, steps)?;
    tracing::info!(
        "continuum cantilever {}x{}: {:.1} s",
        sizes.continuum[0],
        sizes.continuum[1],
        t0.elapsed().as_secs_f64()
    );
    let case = "large_rotation";
    report.push(entry(case, "tip_ux", bt[0], Some(ct[0]), "m", Some(0.02)))?;
    report.push(entry(case, "tip_uy", bt[1], Some(ct[1]), "m", Some(0.02)))?;
    report.push(entry(
        case,
        "tip_rotation",
        brot.abs(),
        Some(crot.abs()),
        "deg",
        Some(0.02),
    ))?;
    report.push(entry(
        case,
        "tip_rotation_elastica",
        brot.abs(),
        Some(elastica_tip_rotation(LARGE_LOAD).abs()),
        "deg",
        Some(0.01),
    ))?;
    let max = its.iter().copied().max().unwrap_or(0) as f64;
    report.push(entry(case, "newton_iterations_max", max, None, "1", None))?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Free–free and clamped–free f1–f3 within 0.5 % of Euler–Bernoulli and within 0.05 % of
    /// the Timoshenko-corrected values, on 20 elements.
    #[test]
    fn frequencies_match_beam_theory() {
        for clamped in [false, true] {
            let (f, r, factor) = sheet_frequencies(20, clamped).unwrap();
            for i in 0..3 {
                let eb = (f[i] / r[i] - 1.0).abs();
                let tb = (f[i] / (r[i] * factor[i]) - 1.0).abs();
                assert!(
                    eb < 5e-3,
                    "clamped {clamped} f{}: {} vs {}",
                    i + 1,
                    f[i],
                    r[i]
                );
                assert!(tb < 5e-4, "clamped {clamped} f{}: {tb}", i + 1);
            }
        }
    }

    /// Small end load: tip deflection P L³/(3D) + P L/(kGt) (Timoshenko), to 1e-6.
    #[test]
    fn static_cantilever_small_load() {
        let cfg = sheet(10);
        let load = 3e-4;
        let (tip, _, its) = beam_cantilever(10, load, 1).unwrap();
        let d = cfg.bending_stiffness();
        let p = load * d / cfg.length.powi(2);
        let eb = -p * cfg.length.powi(3) / (3.0 * d);
        let shear = -p * cfg.length / (cfg.shear_correction * cfg.shear_modulus() * cfg.thickness);
        assert!(
            (tip[1] / (eb + shear) - 1.0).abs() < 1e-6,
            "{tip:?} {eb} {shear}"
        );
        assert!((tip[1] / eb - 1.0).abs() < 2e-4, "{tip:?} {eb}");
        assert!(its.len() == 1 && its[0] <= 3, "{its:?}");
    }

    /// Large rotation: the tip rotation matches the inextensible elastica within 0.5 %, and
    /// Newton converges quadratically (few iterations per load step).
    #[test]
    fn large_rotation_matches_elastica() {
        let (_, rot, its) = beam_cantilever(20, LARGE_LOAD, 10).unwrap();
        eprintln!("tip rotation {rot} deg, Newton iterations {its:?}");
        let reference = elastica_tip_rotation(LARGE_LOAD);
        assert!(rot.abs() > 45.0, "{rot}");
        assert!(
            (rot.abs() / reference.abs() - 1.0).abs() < 5e-3,
            "{rot} vs {reference}"
        );
        assert!(its.iter().all(|&k| k <= 10), "{its:?}");
    }

    #[test]
    fn entry_verdict() {
        let pass = |v: f64| entry("c", "q", v, Some(1.0), "1", Some(5e-3)).pass;
        assert_eq!(pass(1.004), Some(true));
        assert_eq!(pass(1.006), Some(false));
        assert_eq!(pass(f64::NAN), Some(false));
        let e = entry("c", "q", 3.0, None, "1", None);
        assert_eq!((e.tolerance, e.pass), (None, None));
        assert_eq!(
            entry("c", "q", 1.0, Some(1.0), "1", Some(5e-3)).tolerance,
            Some(Tolerance::Relative(5e-3))
        );
    }
}
