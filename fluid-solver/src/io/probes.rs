//! Wave gauges on the block mesh: the free-surface elevation at x is the water height
//! Σ α V / Δx of a mesh column (the cells sharing one x-range), linearly interpolated
//! between the two columns whose centres bracket x.
//!
//! Taking the one column whose x-range holds x instead puts the gauge at that column's
//! centre, up to Δx/2 from where it was asked for: on a λ/4 gauge array that alternating
//! offset reads as a reflected wave (coarse case-1 tank, Δx = 0.02 m, the same fields:
//! R 0.035 from the containing columns, 0.017 at the true positions).
//!
//! A point probe reads U, the total pressure p and α of the cell that holds the point.

use crate::config::probes::Point;
use crate::solver::Solver;
use std::io::Write;

/// Weights of the cells over one gauge: (cell, interpolation weight / column width).
#[derive(Debug, Clone, PartialEq)]
pub struct Column(Vec<(usize, f64)>);

/// Range of every cell along `axis`, from its face points.
pub fn cell_ranges(s: &Solver, axis: usize) -> (Vec<f64>, Vec<f64>) {
    let m = &s.mesh;
    let mut lo = vec![f64::INFINITY; m.n_cells];
    let mut hi = vec![f64::NEG_INFINITY; m.n_cells];
    for f in 0..m.n_faces() {
        for &p in &m.faces[f] {
            let v = m.points[p][axis];
            for c in [Some(m.owner[f]), m.neighbour.get(f).copied()]
                .into_iter()
                .flatten()
            {
                lo[c] = lo[c].min(v);
                hi[c] = hi[c].max(v);
            }
        }
    }
    (lo, hi)
}

impl Column {
    /// The gauge at `x` on the current mesh; with `above`, only cells whose centre is
    /// above that height count (the water on top of the ice).
    pub fn new(s: &Solver, x: f64, above: Option<f64>) -> Column {
        Self::with_ranges(s, &cell_ranges(s, 0), x, above)
    }

    /// [`Column::new`] with the cell x-ranges computed once for many gauges.
    pub fn with_ranges(
        s: &Solver,
        ranges: &(Vec<f64>, Vec<f64>),
        x: f64,
        above: Option<f64>,
    ) -> Column {
        let (lo, hi) = ranges;
        let m = &s.mesh;
        let range_at = |x: f64| {
            (0..m.n_cells)
                .find(|&c| lo[c] <= x && x < hi[c])
                .map(|c| (lo[c], hi[c]))
        };
        let Some((l0, h0)) = range_at(x) else {
            return Column(Vec::new());
        };
        let centre = 0.5 * (l0 + h0);
        let eps = 1e-6 * (h0 - l0);
        let other = if x >= centre {
            range_at(h0 + eps)
        } else {
            range_at(l0 - eps)
        };
        let mut cols = vec![((l0, h0), 1.0)];
        if let Some((l1, h1)) = other {
            let c1 = 0.5 * (l1 + h1);
            let w1 = (x - centre) / (c1 - centre);
            cols = vec![((l0, h0), 1.0 - w1), ((l1, h1), w1)];
        }
        let mut cells = Vec::new();
        for ((l, h), w) in cols {
            let mid = 0.5 * (l + h);
            cells.extend(
                (0..m.n_cells)
                    .filter(|&c| lo[c] <= mid && mid < hi[c])
                    .filter(|&c| above.is_none_or(|y| m.cell_centres[c][1] > y))
                    .map(|c| (c, w / (hi[c] - lo[c]))),
            );
        }
        Column(cells)
    }

    /// Height of water over the gauge (m) with the current volumes.
    pub fn water(&self, s: &Solver) -> f64 {
        self.0
            .iter()
            .map(|&(c, f)| s.state.alpha[c] * s.mesh.volumes[c] * f)
            .sum()
    }
}

/// A point probe: the cell that holds (x, y) on the mesh it was built on (on a moving mesh
/// it stays with that cell, so probes belong away from the moving patches).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointProbe {
    /// The cell sampled.
    pub cell: usize,
}

impl PointProbe {
    /// The probe at (x, y), `None` if no cell holds the point.
    pub fn new(s: &Solver, x: f64, y: f64) -> Option<PointProbe> {
        Self::with_ranges(&cell_ranges(s, 0), &cell_ranges(s, 1), x, y)
    }

    /// [`PointProbe::new`] with the cell x- and y-ranges computed once for many probes.
    pub fn with_ranges(
        xr: &(Vec<f64>, Vec<f64>),
        yr: &(Vec<f64>, Vec<f64>),
        x: f64,
        y: f64,
    ) -> Option<PointProbe> {
        (0..xr.0.len())
            .find(|&c| xr.0[c] <= x && x < xr.1[c] && yr.0[c] <= y && y < yr.1[c])
            .map(|cell| PointProbe { cell })
    }

    /// (u_x, u_y, p, α) with `p` the total pressure of every cell ([`Solver::pressure`]).
    pub fn sample(&self, s: &Solver, p: &[f64]) -> [f64; 4] {
        let u = s.state.u[self.cell];
        [u[0], u[1], p[self.cell], s.state.alpha[self.cell]]
    }
}

/// Free-surface elevation above the still-water level at `x` (m): see [`Column`].
pub fn gauge_elevation(s: &Solver, x: f64, depth: f64) -> f64 {
    Column::new(s, x, None).water(s) - depth
}

/// Point probes located on a mesh, and their CSV header.
pub struct Points(Vec<PointProbe>);

impl Points {
    /// Locates every point (validated to lie in the tank, so a cell holds it).
    pub fn new(s: &Solver, points: &[Point]) -> Points {
        let (xr, yr) = (cell_ranges(s, 0), cell_ranges(s, 1));
        Points(
            points
                .iter()
                .filter_map(|p| PointProbe::with_ranges(&xr, &yr, p.x, p.y))
                .collect(),
        )
    }

    /// `time,<name>_ux,<name>_uy,<name>_p,<name>_alpha,...`
    pub fn header(points: &[Point]) -> String {
        let mut h = String::from("time");
        for p in points {
            h.push_str(&format!(",{0}_ux,{0}_uy,{0}_p,{0}_alpha", p.name));
        }
        h
    }

    /// One CSV row at the solver's time.
    pub fn row(&self, s: &Solver) -> String {
        let p = s.pressure();
        let mut r = format!("{:.9e}", s.state.time);
        for pr in &self.0 {
            let [u, v, p, a] = pr.sample(s, &p);
            r.push_str(&format!(",{u:.9e},{v:.9e},{p:.9e},{a:.9e}"));
        }
        r
    }
}

/// Gauge time series.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeRecord {
    /// Gauge names, one per gauge.
    pub names: Vec<String>,
    /// Gauge positions along the tank (m).
    pub x: Vec<f64>,
    /// Sample times (s).
    pub time: Vec<f64>,
    /// `eta[k][g]` at time k, gauge g (m above the still-water level).
    pub eta: Vec<Vec<f64>>,
}

impl GaugeRecord {
    pub(crate) fn write_header(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(w, "time,{}", self.names.join(","))
    }

    pub(crate) fn write_row(&self, w: &mut impl Write, k: usize) -> std::io::Result<()> {
        let row: Vec<String> = self.eta[k].iter().map(|e| format!("{e:.9e}")).collect();
        writeln!(w, "{:.9e},{}", self.time[k], row.join(","))
    }

    /// Samples (t, η) of gauge `g` with t0 ≤ t < t1.
    pub fn window(&self, g: usize, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        self.time
            .iter()
            .zip(&self.eta)
            .filter(|(t, _)| **t >= t0 && **t < t1)
            .map(|(t, e)| (*t, e[g]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TankConfig;

    /// A linear free surface η = a x + b is read exactly between column centres.
    #[test]
    fn interpolates_between_column_centres() {
        let cfg = TankConfig {
            length: 2.0,
            height: 1.0,
            depth: 0.5,
            dx: 0.1,
            dy_surface: 0.01,
            band_half_height: 0.1,
            cells_below: 8,
            cells_above: 8,
            grading: 4.0,
            dt: 0.01,
            max_courant: None,
            max_interface_courant: None,
            still_water_line: true,
            end_time: 0.1,
            time_scheme: crate::solver::TimeScheme::Euler,
            alpha_subcycles: 1,
            pressure_correctors: crate::config::DEFAULT_TANK_CORRECTORS,
            pressure_tolerance: 1e-13,
            flux_correction_tolerance: None,
            max_failed_steps: crate::solver::DEFAULT_MAX_FAILED_STEPS,
            ice: None,
        };
        let mut s = crate::tank::solver(&cfg);
        // α = 1 below η(xc) in each column: the column height is η at its centre
        let eta = |x: f64| 0.5 + 0.02 * x;
        s.state.alpha = crate::tank::alpha_below(&s, eta);
        for x in [0.33, 0.37, 0.45, 1.0, 1.62] {
            let g = Column::new(&s, x, None).water(&s);
            assert!((g - eta(x)).abs() < 1e-9, "x {x}: {g} against {}", eta(x));
        }
        // a point probe reads the cell that holds the point: hydrostatic p below the surface
        s.update_properties();
        s.set_hydrostatic_p_rgh();
        let pr = PointProbe::new(&s, 1.03, 0.2).unwrap();
        let c = s.mesh.cell_centres[pr.cell];
        assert!((c[0] - 1.05).abs() < 1e-12, "{c:?}");
        let [u, v, p, a] = pr.sample(&s, &s.pressure());
        assert_eq!([u, v, a], [0.0, 0.0, 1.0]);
        let hydro = s.settings.phases.rho_water * 9.81 * (eta(c[0]) - c[1]);
        assert!((p / hydro - 1.0).abs() < 0.02, "p {p} against {hydro}");
        assert!(PointProbe::new(&s, 2.5, 0.2).is_none());
    }
}
