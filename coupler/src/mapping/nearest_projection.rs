//! Nearest-projection mapping: linear interpolation on the nearest piece of the source
//! boundary.

use super::{MappingError, Polyline};

/// Rows of H: target t is projected onto each piece [a, b] of the source,
/// s = clamp((t − a)·(b − a) / |b − a|², 0, 1), and the nearest projection q = a + s (b − a)
/// wins (the first one on a tie); the row is (1 − s) at a and s at b.
///
/// The weights are barycentric, so H reproduces any linear field at q; q = t when t lies on
/// the source boundary. Off the boundary (a curved boundary discretised twice) |t − q| is
/// O(h²) for segment length h, so a smooth field is mapped with an O(h²) error.
///
/// Cost O(targets × pieces), paid once.
pub(super) fn rows(
    source: &Polyline,
    targets: &[[f64; 2]],
) -> Result<Vec<Vec<(usize, f64)>>, MappingError> {
    let points = source.points();
    if source.pieces().is_empty() {
        return Err(MappingError::Empty("segment"));
    }
    Ok(targets
        .iter()
        .map(|t| {
            let mut best = (f64::INFINITY, 0, 0, 0.0);
            for &[a, b] in source.pieces() {
                let (s, d2) = project(points[a], points[b], *t);
                if d2 < best.0 {
                    best = (d2, a, b, s);
                }
            }
            let (_, a, b, s) = best;
            if a == b {
                vec![(a, 1.0)]
            } else {
                vec![(a, 1.0 - s), (b, s)]
            }
        })
        .collect())
}

/// Distance from `t` to its nearest projection onto the pieces of `source` (as in
/// [`rows`]; infinite for a source without pieces).
pub(super) fn distance(source: &Polyline, t: [f64; 2]) -> f64 {
    let points = source.points();
    let mut best = f64::INFINITY;
    for &[a, b] in source.pieces() {
        best = best.min(project(points[a], points[b], t).1);
    }
    best.sqrt()
}

/// The nearest point of the segment pa–pb to `t`: its parameter s in [0, 1] (0 for a
/// segment of zero length) and the squared distance.
fn project(pa: [f64; 2], pb: [f64; 2], t: [f64; 2]) -> (f64, f64) {
    let e = [pb[0] - pa[0], pb[1] - pa[1]];
    let len2 = e[0] * e[0] + e[1] * e[1];
    let s = if len2 > 0.0 {
        (((t[0] - pa[0]) * e[0] + (t[1] - pa[1]) * e[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [pa[0] + s * e[0], pa[1] + s * e[1]];
    (s, (t[0] - q[0]).powi(2) + (t[1] - q[1]).powi(2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projects_onto_the_nearest_piece_and_clamps_at_ends() {
        // an L-shaped boundary: (0,0) -> (1,0) -> (1,1)
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let line = Polyline::new(&pts, &[[0u32, 1], [1, 2]]).unwrap();
        let r = rows(&line, &[[0.25, -0.1], [1.2, 0.6], [2.0, -1.0], [-1.0, 0.0]]).unwrap();
        assert_eq!(r[0], vec![(0, 0.75), (1, 0.25)]);
        let (w1, w2) = (r[1][0].1, r[1][1].1);
        assert_eq!((r[1][0].0, r[1][1].0), (1, 2));
        assert!((w1 - 0.4).abs() < 1e-15 && (w2 - 0.6).abs() < 1e-15);
        // beyond the corner: clamped to the shared node (weights 1 and 0)
        assert_eq!(r[2], vec![(0, 0.0), (1, 1.0)]);
        assert_eq!(r[3], vec![(0, 1.0), (1, 0.0)]);
    }
}
