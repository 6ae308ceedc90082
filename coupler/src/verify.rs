//! Verification of the coupling numerics on problems with known answers
//! (`./fsi verify coupling`), and the problem set-ups the unit tests share. Each entry
//! carries its tolerance and verdict; `coupler verify` fails (non-zero exit, a table of the
//! failures) when any entry fails.
//!
//! * `mapping.force_conservation`: worst relative error of the total force, Σ F_s = Σ f_t,
//!   over both mapping methods on a straight and a curved (circular-arc) boundary discretised
//!   twice without matching points. Exact in theory (rows of H sum to one): reference 0,
//!   absolute tolerance 1e-12 (round-off; as `mapping::tests::force_and_moment_are_conserved`).
//! * `mapping.moment_conservation`: the same for the total moment, where H reproduces the
//!   positions of the face centres (straight boundary, and the arc with RBF): exact,
//!   reference 0, absolute 1e-12 (the same test).
//! * `mapping.order`: observed order of nearest projection for a smooth field on refined
//!   non-matching discretisations of a circular arc: reference 2 (theory), absolute
//!   tolerance 0.1 (the bound of the unit test below: an observed order is an estimate).
//! * `iqn.linear_iterations`: IQN-ILS updates until the iterate is the fixed point of a
//!   10-dimensional linear map with an added-mass-like spectrum: reference n + 1 = 11
//!   (theory: the quasi-Newton secant equations span the space after n updates; the coupling
//!   loop needs one further evaluation to see the zero residual), exact (absolute 0).
//! * `aitken.linear_iterations`, and the coupled case 19 of `coupler verify` (iterations per
//!   window, amplitudes at A–E): reported only, no reference.

use crate::acceleration::{Acceleration, Aitken, IqnIls};
use crate::convergence::RelativeResidual;
use crate::mapping::{
    Mapping, MappingConfig, MappingError, Polyline, face_centres, force_and_moment,
};
use ipc_schema::report::{Entry, Tolerance};
use nalgebra::{DMatrix, DVector};

/// The coupling-numerics entries of `results/verify/coupling.json`.
pub fn numerics_entries() -> Vec<Entry> {
    let mut entries = Vec::new();
    let methods = [
        MappingConfig::NearestProjection,
        MappingConfig::Rbf {
            support_radius: 0.5,
        },
    ];
    let (mut force, mut moment) = (0.0f64, 0.0f64);
    for method in &methods {
        let (s, ss) = straight_boundary(40, 0.0);
        let (t, ts) = straight_boundary(67, 0.3);
        let straight = conservation_errors(method, &s, &ss, &t, &ts);
        let (s, ss) = arc_boundary(40, 0.0);
        let (t, ts) = arc_boundary(67, 0.3);
        let arc = conservation_errors(method, &s, &ss, &t, &ts);
        match (straight, arc) {
            (Ok(a), Ok(b)) => {
                force = force.max(a.force).max(b.force);
                // moment exact where H reproduces positions at the face centres
                moment = moment.max(a.moment);
                if matches!(method, MappingConfig::Rbf { .. }) {
                    moment = moment.max(b.moment);
                }
            }
            (Err(e), _) | (_, Err(e)) => {
                tracing::error!("mapping conservation check failed: {e}");
                force = f64::NAN;
            }
        }
    }
    let round_off = Tolerance::Absolute(1e-12);
    entries.push(Entry::checked(
        "mapping",
        "force_conservation",
        force,
        0.0,
        "1",
        round_off,
    ));
    entries.push(Entry::checked(
        "mapping",
        "moment_conservation",
        moment,
        0.0,
        "1",
        round_off,
    ));
    let (orders, errors) = mapping_order(&MappingConfig::NearestProjection, &[32, 64, 128, 256]);
    tracing::info!(?orders, ?errors, "nearest-projection convergence on an arc");
    entries.push(Entry::checked(
        "mapping",
        "order",
        orders.last().copied().unwrap_or(f64::NAN),
        2.0,
        "1",
        Tolerance::Absolute(0.1),
    ));

    let n = 10;
    let p = LinearProblem::added_mass_like(n, 2019);
    let mut iqn = IqnIls::new(0.1, 0, 1e-12);
    let run = solve_fixed_point(&p, &mut iqn, &vec![0.0; n], 1e-10, 200);
    let value = if run.converged {
        run.updates as f64
    } else {
        f64::NAN
    };
    entries.push(Entry::checked(
        "iqn",
        "linear_iterations",
        value,
        (n + 1) as f64,
        "1",
        Tolerance::Absolute(0.0),
    ));
    let mut aitken = Aitken::new(0.1, 1e-4, 1.0);
    let run = solve_fixed_point(&p, &mut aitken, &vec![0.0; n], 1e-10, 5000);
    let value = if run.converged {
        run.updates as f64
    } else {
        f64::NAN
    };
    entries.push(Entry::reported("aitken", "linear_iterations", value, "1"));
    entries
}

/// Deterministic pseudo-random numbers in [−1, 1) (SplitMix64), for reproducible problems.
pub(crate) struct SplitMix(u64);

impl SplitMix {
    pub(crate) fn new(seed: u64) -> Self {
        SplitMix(seed)
    }
    pub(crate) fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A linear fixed-point problem x̃ = A x + b with known solution x* = (I − A)⁻¹ b.
#[derive(Debug, Clone)]
pub struct LinearProblem {
    a: DMatrix<f64>,
    b: DVector<f64>,
    solution: DVector<f64>,
}

impl LinearProblem {
    /// n-dimensional map whose eigenvalues are spread evenly over [−18, 0.5] (as for a
    /// strongly added-mass-dominated interface: plain Dirichlet–Neumann iteration diverges),
    /// A = S Λ S⁻¹ with a non-orthogonal S; b and S pseudo-random from `seed`.
    pub fn added_mass_like(n: usize, seed: u64) -> Self {
        let lambda: Vec<f64> = (0..n)
            .map(|i| {
                if n == 1 {
                    -18.0
                } else {
                    -18.0 + 18.5 * i as f64 / (n - 1) as f64
                }
            })
            .collect();
        Self::with_spectrum(&lambda, seed, seed)
    }

    /// x̃ = A x + b with A = S diag(`lambda`) S⁻¹, S = Q (I + U) from `basis_seed` (Q
    /// orthogonal, U strictly upper triangular with entries up to 0.3), b from `rhs_seed`.
    pub fn with_spectrum(lambda: &[f64], basis_seed: u64, rhs_seed: u64) -> Self {
        let n = lambda.len();
        let mut rng = SplitMix::new(basis_seed);
        let g = DMatrix::from_fn(n, n, |_, _| rng.next());
        let q = g.qr().q();
        let u = DMatrix::from_fn(n, n, |i, j| {
            if j > i {
                0.3 * rng.next()
            } else if i == j {
                1.0
            } else {
                0.0
            }
        });
        let s = q * u;
        let s_inv = s
            .clone()
            .try_inverse()
            .unwrap_or_else(|| DMatrix::identity(n, n));
        let a = &s * DMatrix::from_diagonal(&DVector::from_column_slice(lambda)) * s_inv;
        let mut rng = SplitMix::new(rhs_seed.wrapping_add(0x5EED));
        let b = DVector::from_fn(n, |_, _| rng.next());
        Self::from_parts(a, b)
    }

    fn from_parts(a: DMatrix<f64>, b: DVector<f64>) -> Self {
        let n = b.len();
        let solution = (DMatrix::identity(n, n) - &a)
            .lu()
            .solve(&b)
            .unwrap_or_else(|| DVector::zeros(n));
        LinearProblem { a, b, solution }
    }

    /// The same A with b shifted by `shift` in every entry (another time window).
    pub fn shifted(&self, shift: f64) -> Self {
        Self::from_parts(self.a.clone(), self.b.add_scalar(shift))
    }

    /// Dimension n of the problem (entries of x).
    pub fn dim(&self) -> usize {
        self.b.len()
    }

    /// x̃ = A x + b.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        (&self.a * DVector::from_column_slice(x) + &self.b)
            .as_slice()
            .to_vec()
    }

    /// ‖x − x*‖ / ‖x*‖.
    pub fn error(&self, x: &[f64]) -> f64 {
        (DVector::from_column_slice(x) - &self.solution).norm() / self.solution.norm()
    }
}

/// Outcome of [`solve_fixed_point`].
#[derive(Debug, Clone)]
pub struct FixedPointRun {
    /// Whether the test passed within `max_updates` updates.
    pub converged: bool,
    /// Acceleration updates performed; the final iterate is the result of this many.
    pub updates: usize,
    /// Evaluations of the map (= updates + 1).
    pub evaluations: usize,
    /// The iterate whose residual passed the test (when not converged: the last one
    /// evaluated).
    pub x: Vec<f64>,
    /// Largest number of quasi-Newton columns used in one update.
    pub max_columns: usize,
}

/// Coupling iterations of one time window on a linear map: evaluate, test
/// ‖x̃ − x‖ ≤ tolerance ‖x̃‖, accelerate; at most `max_updates` updates.
pub fn solve_fixed_point(
    p: &LinearProblem,
    acc: &mut dyn Acceleration,
    start: &[f64],
    tolerance: f64,
    max_updates: usize,
) -> FixedPointRun {
    let measure = RelativeResidual {
        tolerance,
        absolute_floor: 0.0,
    };
    let mut x = start.to_vec();
    let mut run = FixedPointRun {
        converged: false,
        updates: 0,
        evaluations: 0,
        x: Vec::new(),
        max_columns: 0,
    };
    loop {
        let x_tilde = p.apply(&x);
        run.evaluations += 1;
        if measure.check(&x, &x_tilde).converged {
            run.converged = true;
            break;
        }
        if run.updates == max_updates {
            break;
        }
        x = acc.update(&x, &x_tilde);
        run.updates += 1;
        run.max_columns = run.max_columns.max(acc.info().columns.unwrap_or(0));
    }
    run.x = x;
    run
}

/// Arc-length-like parameters of n + 1 points on [0, 1], ends included, moved inside by
/// `shift` × a sine so that two discretisations do not share interior points.
fn parameters(segments: usize, shift: f64) -> Vec<f64> {
    (0..=segments)
        .map(|i| {
            let s = i as f64 / segments as f64;
            s + shift / segments as f64 * (2.0 * std::f64::consts::PI * s).sin() * 0.9
        })
        .collect()
}

fn chain(points: usize) -> Vec<[u32; 2]> {
    (1..points as u32).map(|i| [i - 1, i]).collect()
}

/// A straight boundary from (0, 0) to (1, 0.3) with `segments` segments.
pub fn straight_boundary(segments: usize, shift: f64) -> (Vec<[f64; 2]>, Vec<[u32; 2]>) {
    let pts: Vec<[f64; 2]> = parameters(segments, shift)
        .into_iter()
        .map(|s| [s, 0.3 * s])
        .collect();
    let seg = chain(pts.len());
    (pts, seg)
}

/// A circular arc (radius 1, centre (0.3, −0.2), angles 0.2 to 2.0 rad) with `segments`
/// segments; the points lie on the exact arc.
pub fn arc_boundary(segments: usize, shift: f64) -> (Vec<[f64; 2]>, Vec<[u32; 2]>) {
    let pts: Vec<[f64; 2]> = parameters(segments, shift)
        .into_iter()
        .map(|s| {
            let th = 0.2 + 1.8 * s;
            [0.3 + th.cos(), -0.2 + th.sin()]
        })
        .collect();
    let seg = chain(pts.len());
    (pts, seg)
}

/// The boundary of the rectangle [5, 6] × [0.295, 0.305] m (an ice sheet 1 m × 0.01 m at the
/// still-water level 0.3 m) with `nx` segments along and `ny` through the thickness on each
/// side, counter-clockwise from the lower left corner. `quadratic`: segments (end, end, mid)
/// with mid nodes, like the solid's quadratic edges; otherwise linear faces.
pub fn rectangle_boundary(
    nx: usize,
    ny: usize,
    quadratic: bool,
    offset: [f64; 2],
) -> (Vec<[f64; 2]>, Vec<Vec<u32>>) {
    let (x0, x1, y0, y1) = (
        5.0 + offset[0],
        6.0 + offset[0],
        0.295 + offset[1],
        0.305 + offset[1],
    );
    let corners = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
    let counts = [nx, ny, nx, ny];
    let mut points: Vec<[f64; 2]> = Vec::new();
    let mut ends = Vec::new();
    for side in 0..4 {
        let (a, b) = (corners[side], corners[(side + 1) % 4]);
        for i in 0..counts[side] {
            let s = i as f64 / counts[side] as f64;
            ends.push(points.len() as u32);
            points.push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
        }
    }
    let n = ends.len();
    let mut segments = Vec::with_capacity(n);
    for k in 0..n {
        let (i, j) = (ends[k], ends[(k + 1) % n]);
        if quadratic {
            let (p, q) = (points[i as usize], points[j as usize]);
            let mid = points.len() as u32;
            points.push([0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]);
            segments.push(vec![i, j, mid]);
        } else {
            segments.push(vec![i, j]);
        }
    }
    (points, segments)
}

/// Values of `f` at `points`, 2 per point.
pub fn sample(points: &[[f64; 2]], f: impl Fn(&[f64; 2]) -> [f64; 2]) -> Vec<f64> {
    points.iter().flat_map(f).collect()
}

/// A smooth vector field for convergence studies.
pub fn sine_field(p: &[f64; 2]) -> [f64; 2] {
    [
        (3.0 * p[0]).sin() * (2.0 * p[1]).cos(),
        (0.5 * p[0]).exp() - p[1] * p[1],
    ]
}

/// Relative errors of total force and moment after a conservative mapping.
#[derive(Debug, Clone, Copy)]
pub struct Conservation {
    /// |Σ F_s − Σ f_t| / |Σ f_t|.
    pub force: f64,
    /// |M_s − M_t| / |M_t|, moments about the origin.
    pub moment: f64,
}

/// Face forces f = (1 + x, y − 2) × face length on the target faces (centres of the target
/// segments), mapped conservatively to the source nodes with the consistent H from the
/// source boundary to the face centres.
pub fn conservation_errors(
    method: &MappingConfig,
    source: &[[f64; 2]],
    source_segments: &[[u32; 2]],
    target: &[[f64; 2]],
    target_segments: &[[u32; 2]],
) -> Result<Conservation, MappingError> {
    let line = Polyline::new(source, source_segments)?;
    let centres = face_centres(target, target_segments)?;
    let forces: Vec<f64> = target_segments
        .iter()
        .zip(&centres)
        .flat_map(|(s, c)| {
            let (a, b) = (target[s[0] as usize], target[s[1] as usize]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            [(1.0 + c[0]) * len, (c[1] - 2.0) * len]
        })
        .collect();
    let h = Mapping::build(method, &line, &centres)?;
    let nodal = h.map_conservative(&forces)?;
    let (ft, mt) = force_and_moment(&centres, &forces);
    let (fs, ms) = force_and_moment(source, &nodal);
    Ok(Conservation {
        force: (fs[0] - ft[0]).hypot(fs[1] - ft[1]) / ft[0].hypot(ft[1]),
        moment: (ms - mt).abs() / mt.abs(),
    })
}

/// Observed orders and RMS errors of the consistent mapping of [`sine_field`] from arcs of
/// `segments[k]` segments to arcs of 1.5 × as many shifted points (not on the source chords).
/// order_k = log(e_k / e_{k+1}) / log(h_k / h_{k+1}).
pub fn mapping_order(method: &MappingConfig, segments: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let errors: Vec<f64> = segments
        .iter()
        .map(|&n| {
            let (src, seg) = arc_boundary(n, 0.0);
            let (tgt, _) = arc_boundary(n * 3 / 2 + 1, 0.4);
            let error = Polyline::new(&src, &seg)
                .and_then(|line| Mapping::build(method, &line, &tgt))
                .and_then(|h| h.map_consistent(&sample(&src, sine_field)));
            match error {
                Ok(u) => {
                    let exact = sample(&tgt, sine_field);
                    let sum: f64 = u.iter().zip(&exact).map(|(a, b)| (a - b).powi(2)).sum();
                    (sum / u.len() as f64).sqrt()
                }
                Err(_) => f64::NAN,
            }
        })
        .collect();
    let orders = segments
        .windows(2)
        .zip(errors.windows(2))
        .map(|(n, e)| (e[0] / e[1]).ln() / (n[1] as f64 / n[0] as f64).ln())
        .collect();
    (orders, errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_have_the_issue_names_and_pass() {
        let entries = numerics_entries();
        for e in &entries {
            eprintln!(
                "{}.{} = {:?} (reference {:?})",
                e.case, e.quantity, e.value, e.reference
            );
        }
        let (orders, errors) =
            mapping_order(&MappingConfig::NearestProjection, &[32, 64, 128, 256]);
        eprintln!("nearest projection: orders {orders:?}, RMS errors {errors:?}");
        let rbf = MappingConfig::Rbf {
            support_radius: 0.5,
        };
        let (orders, errors) = mapping_order(&rbf, &[32, 64, 128, 256]);
        eprintln!("rbf (support 0.5): orders {orders:?}, RMS errors {errors:?}");
        let get = |case: &str, q: &str| {
            entries
                .iter()
                .find(|e| e.case == case && e.quantity == q)
                .unwrap_or_else(|| panic!("missing {case}.{q}"))
                .clone()
        };
        let f = get("mapping", "force_conservation");
        assert!(f.value.is_some_and(|v| v < 1e-12), "{f:?}");
        let o = get("mapping", "order");
        assert!(o.value.is_some_and(|v| (v - 2.0).abs() < 0.1), "{o:?}");
        assert_eq!(o.reference, Some(2.0));
        let i = get("iqn", "linear_iterations");
        assert_eq!(i.value, Some(11.0));
        assert_eq!(i.reference, Some(11.0));
        // every checked entry passes; Aitken's count is reported only
        for e in &entries {
            assert!(!e.failed(), "{e:?}");
        }
        assert_eq!(get("aitken", "linear_iterations").pass, None);
    }

    #[test]
    fn linear_problem_has_its_solution() {
        let p = LinearProblem::added_mass_like(5, 9);
        let x = p.solution.as_slice().to_vec();
        let xt = p.apply(&x);
        let r: f64 = x
            .iter()
            .zip(&xt)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(r < 1e-12, "{r}");
    }
}
