//! Lid-driven square cavity (single phase), compared with Ghia, Ghia & Shin (1982).
//!
//! Unit square, lid `u = 1` at y = 1, `Re = U L / ν`; run in time with PISO until the
//! velocity change per unit time falls below a tolerance (steady state).
//!
//! * **Checked:** u(x = 0.5, y) on the vertical and v(x, y = 0.5) on the horizontal centre
//!   line at Ghia's 17 + 17 points, and their largest deviations `max_dev_u`, `max_dev_v`.
//! * **Reference:** Ghia, Ghia & Shin, J. Comput. Phys. 48 (1982) 387–411, Tables I and II
//!   (Re = 100 and 1000 copied into `data/ghia_1982.json`, with their sources). At another
//!   Re the profiles are reported at the same points without reference.
//! * **Tolerance:** absolute [`MAX_DEVIATION`] = 0.02 (lid speed 1) on every point, the acceptance
//!   criterion on the 128 × 128 mesh: Ghia's values are themselves a numerical solution
//!   (129 × 129 multigrid, 5 decimals), and 0.02 leaves room for the discretisation error of
//!   either (the unit test below meets it already on 32 cells at Re 100).

use crate::mesh::blockmesh;
use crate::solver::{Convection, PatchKind, Phases, Settings, SolveError, Solver};

/// Ghia et al. (1982) Tables I and II, copied into `data/ghia_1982.json`.
pub const GHIA_JSON: &str = include_str!("../../data/ghia_1982.json");

/// Reference centre-line profiles at one Reynolds number.
#[derive(Debug, Clone, PartialEq)]
pub struct GhiaProfiles {
    /// (y, u(x = 0.5, y))
    pub u_vs_y: Vec<(f64, f64)>,
    /// (x, v(x, y = 0.5))
    pub v_vs_x: Vec<(f64, f64)>,
}

/// Largest deviation from Ghia's profiles that passes (lid speed 1).
pub const MAX_DEVIATION: f64 = 0.02;

/// Name of the cavity case at `re` in the report: `cavity_re100`, ...
pub fn case_name(re: f64) -> String {
    if re == re.round() {
        format!("cavity_re{}", re as i64)
    } else {
        format!("cavity_re{re}")
    }
}

/// Ghia's sample points (the same at every Re they tabulate), with Re = 100's values: where
/// the profiles of a Re without reference are reported.
pub fn ghia_points() -> Option<GhiaProfiles> {
    ghia(100.0)
}

/// Ghia's profiles for `re` (as tabulated in `data/ghia_1982.json`: 100 and 1000), or
/// `None`.
pub fn ghia(re: f64) -> Option<GhiaProfiles> {
    if re != re.round() {
        return None;
    }
    let v: serde_json::Value = serde_json::from_str(GHIA_JSON).ok()?;
    let key = format!("{}", re as i64);
    let read = |name: &str| -> Option<Vec<(f64, f64)>> {
        v["values"][name][&key]
            .as_array()?
            .iter()
            .map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
            .collect()
    };
    Some(GhiaProfiles {
        u_vs_y: read("u_vs_y")?,
        v_vs_x: read("v_vs_x")?,
    })
}

/// Settings of a cavity run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CavityRun {
    /// Reynolds number U L / ν (lid speed 1, side 1).
    pub reynolds: f64,
    /// Cells along each side (n × n mesh).
    pub cells: usize,
    /// Time step (lid speed 1, side 1).
    pub dt: f64,
    /// Largest simulated time.
    pub t_max: f64,
    /// Steady when max |ΔU| / dt falls below this.
    pub steady_tol: f64,
}

/// Result: the computed profiles at Ghia's points and the deviations.
#[derive(Debug, Clone, PartialEq)]
pub struct CavityResult {
    /// (y, computed u, Ghia's u) on the vertical centre line x = 0.5.
    pub u_at_y: Vec<(f64, f64, f64)>,
    /// (x, computed v, Ghia's v) on the horizontal centre line y = 0.5.
    pub v_at_x: Vec<(f64, f64, f64)>,
    /// Largest |computed − Ghia| of `u_at_y` (lid speed 1).
    pub max_dev_u: f64,
    /// Largest |computed − Ghia| of `v_at_x` (lid speed 1).
    pub max_dev_v: f64,
    /// Simulated time at the end (steady state or `t_max`).
    pub time: f64,
    /// Steps taken.
    pub steps: usize,
    /// max |ΔU| / dt of the last step (compare with `steady_tol`).
    pub residual: f64,
}

/// Builds the cavity solver.
pub fn solver(re: f64, n: usize) -> Solver {
    let mesh = blockmesh::cavity(1.0, n);
    let kinds = mesh
        .patches
        .iter()
        .map(|p| PatchKind::Wall {
            velocity: if p.name == "lid" {
                [1.0, 0.0]
            } else {
                [0.0, 0.0]
            },
        })
        .collect();
    let settings = Settings {
        two_phase: false,
        phases: Phases {
            rho_water: 1.0,
            mu_water: 1.0 / re,
            rho_air: 1.0,
            mu_air: 1.0 / re,
        },
        gravity: [0.0, 0.0],
        convection: Convection::Linear,
        n_corr: 2,
        p_tol: 1e-10,
        ..Settings::default()
    };
    Solver::new(mesh, kinds, settings)
}

/// Piecewise-linear interpolation of sorted samples at `x`.
fn interp(samples: &[(f64, f64)], x: f64) -> f64 {
    let k = samples
        .partition_point(|s| s.0 < x)
        .clamp(1, samples.len() - 1);
    let (a, b) = (samples[k - 1], samples[k]);
    a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
}

/// Runs the cavity to steady state and samples the centre lines.
pub fn run(cfg: &CavityRun, reference: &GhiaProfiles) -> Result<CavityResult, SolveError> {
    let n = cfg.cells;
    let mut s = solver(cfg.reynolds, n);
    let mut residual = f64::INFINITY;
    let mut steps = 0;
    while s.state.time < cfg.t_max - 1e-12 {
        let old = s.state.u.clone();
        s.step(cfg.dt)?;
        steps += 1;
        residual = old
            .iter()
            .zip(&s.state.u)
            .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
            .fold(0.0, f64::max)
            / cfg.dt;
        if steps % 200 == 0 {
            tracing::info!(re = cfg.reynolds, time = s.state.time, residual, "cavity");
        }
        if residual < cfg.steady_tol {
            break;
        }
    }
    // cells are numbered row-major (i fastest); centre line x = 0.5 lies between columns
    let u = &s.state.u;
    let idx = |i: usize, j: usize| j * n + i;
    let h = 1.0 / n as f64;
    let centre =
        |i0: usize, i1: usize, j: usize, d: usize| 0.5 * (u[idx(i0, j)][d] + u[idx(i1, j)][d]);
    let (a, b) = if n.is_multiple_of(2) {
        (n / 2 - 1, n / 2)
    } else {
        (n / 2, n / 2)
    };
    let mut uy = vec![(0.0, 0.0)];
    for j in 0..n {
        uy.push(((j as f64 + 0.5) * h, centre(a, b, j, 0)));
    }
    uy.push((1.0, 1.0));
    let mut vx = vec![(0.0, 0.0)];
    for i in 0..n {
        // swap roles: y = 0.5 between rows a and b
        vx.push((
            (i as f64 + 0.5) * h,
            0.5 * (u[idx(i, a)][1] + u[idx(i, b)][1]),
        ));
    }
    vx.push((1.0, 0.0));
    let u_at_y: Vec<(f64, f64, f64)> = reference
        .u_vs_y
        .iter()
        .map(|&(y, r)| (y, interp(&uy, y), r))
        .collect();
    let v_at_x: Vec<(f64, f64, f64)> = reference
        .v_vs_x
        .iter()
        .map(|&(x, r)| (x, interp(&vx, x), r))
        .collect();
    let dev = |l: &[(f64, f64, f64)]| l.iter().map(|p| (p.1 - p.2).abs()).fold(0.0, f64::max);
    Ok(CavityResult {
        max_dev_u: dev(&u_at_y),
        max_dev_v: dev(&v_at_x),
        u_at_y,
        v_at_x,
        time: s.state.time,
        steps,
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ghia_data_is_read() {
        let g = ghia(100.0).unwrap();
        assert_eq!(g.u_vs_y.len(), 17);
        assert_eq!(g.v_vs_x.len(), 17);
        assert!(ghia(1000.0).is_some());
        assert!(ghia(123.0).is_none());
        assert!(ghia(100.4).is_none());
        assert_eq!(case_name(100.0), "cavity_re100");
        assert_eq!(case_name(250.5), "cavity_re250.5");
    }

    #[test]
    fn cavity_re100_32_cells_near_ghia() {
        let g = ghia(100.0).unwrap();
        let cfg = CavityRun {
            reynolds: 100.0,
            cells: 32,
            dt: 0.02,
            t_max: 30.0,
            steady_tol: 1e-5,
        };
        let r = run(&cfg, &g).unwrap();
        assert!(r.residual < 1e-5, "{r:?}");
        // second order at 32 cells: within 0.02 of Ghia (0.02 is the 128-cell criterion)
        assert!(
            r.max_dev_u < MAX_DEVIATION && r.max_dev_v < MAX_DEVIATION,
            "{} {}",
            r.max_dev_u,
            r.max_dev_v
        );
    }
}
