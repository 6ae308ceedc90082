//! Interior mesh motion from a prescribed displacement of the interface points: inverse
//! distance weighting blended to zero with distance,
//!
//! `d(x) = f(r/R) Σ_i w_i d_i / Σ_i w_i`,  `w_i = |x − x_i|⁻³`,  `f(s) = 1 − 3s² + 2s³`
//! (s ≤ 1, zero beyond),
//!
//! where `r` is the reference distance to the nearest interface point and `R` the motion
//! radius. The weights are computed once in the reference configuration; points farther than
//! `R` from the interface (all fixed boundaries) do not move.

/// Precomputed interpolation from interface-point displacements to mesh points.
#[derive(Debug, Clone)]
pub struct MeshMotion {
    /// Reference positions of all mesh points.
    pub reference: Vec<[f64; 2]>,
    /// Mesh point index of each interface point.
    pub interface: Vec<usize>,
    /// Moving mesh points (not on the interface) and their blended weights (f · w_i / Σw).
    moving: Vec<(usize, Vec<f64>)>,
}

impl MeshMotion {
    /// `fixed[p]` marks points that must not move (other boundaries).
    pub fn new(
        reference: Vec<[f64; 2]>,
        interface: Vec<usize>,
        fixed: &[bool],
        radius: f64,
    ) -> MeshMotion {
        let mut is_iface = vec![false; reference.len()];
        for &p in &interface {
            is_iface[p] = true;
        }
        let xs: Vec<[f64; 2]> = interface.iter().map(|&p| reference[p]).collect();
        let mut moving = Vec::new();
        for (p, x) in reference.iter().enumerate() {
            if is_iface[p] || fixed.get(p).copied().unwrap_or(false) {
                continue;
            }
            let mut rmin = f64::INFINITY;
            for xi in &xs {
                rmin = rmin.min((x[0] - xi[0]).hypot(x[1] - xi[1]));
            }
            if rmin >= radius {
                continue;
            }
            let s = rmin / radius;
            let blend = 1.0 - 3.0 * s * s + 2.0 * s * s * s;
            let w: Vec<f64> = xs
                .iter()
                .map(|xi| (x[0] - xi[0]).hypot(x[1] - xi[1]).powi(-3))
                .collect();
            let sum: f64 = w.iter().sum();
            moving.push((p, w.iter().map(|v| blend * v / sum).collect()));
        }
        MeshMotion {
            reference,
            interface,
            moving,
        }
    }

    /// Mesh points for interface displacements `d` (one per interface point).
    pub fn points(&self, d: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut pts = self.reference.clone();
        for (k, &p) in self.interface.iter().enumerate() {
            pts[p][0] += d[k][0];
            pts[p][1] += d[k][1];
        }
        for (p, w) in &self.moving {
            let mut s = [0.0; 2];
            for (wi, di) in w.iter().zip(d) {
                s[0] += wi * di[0];
                s[1] += wi * di[1];
            }
            pts[*p][0] += s[0];
            pts[*p][1] += s[1];
        }
        pts
    }

    /// Number of interior points that move.
    pub fn n_moving(&self) -> usize {
        self.moving.len()
    }
}
