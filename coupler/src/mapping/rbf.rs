//! Radial-basis-function mapping: compactly supported Wendland C2 functions with a linear
//! polynomial.

use super::MappingError;
use nalgebra::{DMatrix, Matrix2, Vector2};

/// Wendland's C2 function φ(r) = (1 − r/ρ)⁴ (4 r/ρ + 1) for r < ρ, 0 beyond; positive definite
/// in up to three dimensions.
fn wendland_c2(r: f64, support_radius: f64) -> f64 {
    let q = r / support_radius;
    if q >= 1.0 {
        0.0
    } else {
        (1.0 - q).powi(4) * (4.0 * q + 1.0)
    }
}

/// The linear polynomial space of the source points in local coordinates: [1, ξ, η] about
/// the centroid, scaled by the extent; [1, ξ] along the principal axis when the points are
/// collinear (a linear term across a line would make the system singular); [1] for a single
/// point.
struct Polynomial {
    centre: [f64; 2],
    axes: Vec<[f64; 2]>,
}

impl Polynomial {
    fn new(points: &[[f64; 2]]) -> Self {
        let n = points.len() as f64;
        let c = points
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        let mut cov = Matrix2::zeros();
        for p in points {
            let d = Vector2::new(p[0] - c[0], p[1] - c[1]);
            cov += d * d.transpose() / n;
        }
        let eig = cov.symmetric_eigen();
        let (big, small) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
            (0, 1)
        } else {
            (1, 0)
        };
        let lmax = eig.eigenvalues[big];
        let mut axes = Vec::new();
        // a relative spread below 1e-10 (in length, 1e-20 in variance) is a straight line
        if lmax > 0.0 {
            let scale = lmax.sqrt();
            let e = eig.eigenvectors.column(big);
            axes.push([e[0] / scale, e[1] / scale]);
            let lmin = eig.eigenvalues[small];
            if lmin > 1e-20 * lmax {
                let e = eig.eigenvectors.column(small);
                let s = lmin.sqrt();
                axes.push([e[0] / s, e[1] / s]);
            }
        }
        Polynomial { centre: c, axes }
    }

    fn len(&self) -> usize {
        1 + self.axes.len()
    }

    fn eval(&self, p: &[f64; 2], k: usize) -> f64 {
        match k.checked_sub(1) {
            None => 1.0,
            Some(a) => {
                let e = self.axes[a];
                (p[0] - self.centre[0]) * e[0] + (p[1] - self.centre[1]) * e[1]
            }
        }
    }
}

/// Rows of H for the interpolant s(x) = Σⱼ γⱼ φ(|x − xⱼ|) + Σₖ βₖ pₖ(x) with
///
/// ```text
/// [ Φ   P ] [γ]   [u_s]
/// [ Pᵀ  0 ] [β] = [ 0 ],   Φᵢⱼ = φ(|xᵢ − xⱼ|),  Pᵢₖ = pₖ(xᵢ),
/// ```
///
/// so that s(t) = aₜᵀ M⁻¹ [u_s; 0] with aₜ = [φ(|t − xⱼ|)ⱼ; pₖ(t)]. M is symmetric, so row t
/// of H is the first n entries of M⁻¹ aₜ: one LU of M and one solve with all targets as
/// right-hand sides. The polynomial makes linear fields exact and the rows sum to one.
/// H is dense in general (M⁻¹ is), O(n³ + n² targets) to build.
pub(super) fn rows(
    points: &[[f64; 2]],
    targets: &[[f64; 2]],
    support_radius: f64,
) -> Result<Vec<Vec<(usize, f64)>>, MappingError> {
    let n = points.len();
    if n == 0 {
        return Err(MappingError::Empty("point"));
    }
    let poly = Polynomial::new(points);
    let np = poly.len();
    let dist = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let m = DMatrix::from_fn(n + np, n + np, |i, j| match (i < n, j < n) {
        (true, true) => wendland_c2(dist(&points[i], &points[j]), support_radius),
        (true, false) => poly.eval(&points[i], j - n),
        (false, true) => poly.eval(&points[j], i - n),
        (false, false) => 0.0,
    });
    let mut rhs = DMatrix::from_fn(n + np, targets.len(), |i, t| {
        if i < n {
            wendland_c2(dist(&targets[t], &points[i]), support_radius)
        } else {
            poly.eval(&targets[t], i - n)
        }
    });
    let lu = m.lu();
    if !lu.solve_mut(&mut rhs) || rhs.iter().any(|v| !v.is_finite()) {
        return Err(MappingError::Singular);
    }
    Ok((0..targets.len())
        .map(|t| (0..n).map(|j| (j, rhs[(j, t)])).collect())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wendland_values() {
        assert_eq!(wendland_c2(0.0, 2.0), 1.0);
        assert_eq!(wendland_c2(2.0, 2.0), 0.0);
        assert!((wendland_c2(1.0, 2.0) - 0.0625 * 3.0).abs() < 1e-15);
    }

    #[test]
    fn collinear_sources_use_a_one_dimensional_polynomial() {
        let pts: Vec<[f64; 2]> = (0..6).map(|i| [0.1 * i as f64, 0.05 * i as f64]).collect();
        assert_eq!(Polynomial::new(&pts).len(), 2);
        let targets = [[0.13, 0.065], [0.41, 0.205]];
        let r = rows(&pts, &targets, 0.25).unwrap();
        // linear along the line: u = 3 s, s = x
        for (row, t) in r.iter().zip(&targets) {
            let u: f64 = row.iter().map(|&(j, w)| w * 3.0 * pts[j][0]).sum();
            assert!((u - 3.0 * t[0]).abs() < 1e-13, "{u}");
        }
        assert_eq!(Polynomial::new(&pts[..1]).len(), 1);
    }

    #[test]
    fn interpolates_at_the_source_points() {
        let pts = [[0.0, 0.0], [1.0, 0.2], [2.0, -0.1], [3.0, 0.4]];
        let r = rows(&pts, &pts, 1.5).unwrap();
        for (i, row) in r.iter().enumerate() {
            for &(j, w) in row {
                let expect = if i == j { 1.0 } else { 0.0 };
                assert!((w - expect).abs() < 1e-12, "{i} {j} {w}");
            }
        }
        assert_eq!(
            rows(&[[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]], &pts, 1.5),
            Err(MappingError::Singular)
        );
    }
}
