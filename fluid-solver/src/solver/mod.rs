//! Incompressible two-phase (VOF) Navier–Stokes on a collocated mesh, paper eq. 7–12:
//!
//! `∂(ρU)/∂t + ∇·(ρφU) = −∇p_rgh − (g·x)∇ρ + ∇·(μ(∇U + ∇Uᵀ))`, `∇·U = 0`,
//! `∂α/∂t + ∇·(φα) + ∇·(φ_r α(1−α)) = 0`, `ρ = αρ_w + (1−α)ρ_a`, `μ = αμ_w + (1−α)μ_a`,
//! with `p = p_rgh + ρ g·(x − x_ref)`.
//!
//! Pressure–velocity coupling is PISO (inside an optional PIMPLE outer loop) with
//! momentum-interpolated face fluxes (Rhie–Chow, with the time-derivative correction):
//! `φ = (H/A)_f·S + ddtCorr + φ_g − (V/A)_f ∇_f p_rgh |S|`, `φ_g = −(g·x_f) ∇_f ρ (V/A)_f |S|`.
//! The cell velocity is corrected by the *reconstruction* of the same face forces, so the
//! buoyancy and pressure gradient balance face by face and still water stays still.
//!
//! The volume fraction is advanced explicitly with a bounded, conservative flux-corrected
//! scheme (upwind low-order flux, van Leer plus interface compression high-order flux,
//! Zalesak/MULES limiter against the local extrema), in sub-cycles.
//!
//! A linear solve of a step that stops at its iteration limit short of its tolerance (a
//! pressure corrector, the flux correction after a mesh motion, a momentum predictor
//! component; α is explicit) is a failed solve: the step counts them and names the worst in
//! its [`StepReport`], warns, and fails with [`SolveError::FailedSolves`] once they came in
//! more successive steps than [`Settings::max_failed_steps`].
//!
//! The step ([`Solver::step`], in `step`, as the sequence of its phases) and its parts, in
//! child modules of `impl Solver`: `settings`, `state`, `mesh_motion` (mesh fluxes,
//! correctPhi), `alpha` (VOF), `momentum` (time terms, matrix, predictor), `pressure` (PISO)
//! and `forces`.

mod alpha;
mod forces;
mod mesh_motion;
mod momentum;
mod pressure;
mod settings;
mod state;
mod step;

pub use forces::PatchForce;
pub use settings::{Convection, DEFAULT_MAX_FAILED_STEPS, PatchKind, Phases, Settings, TimeScheme};
pub use state::{FailedSolve, SolveError, State, StepReport};

use crate::fvm;
use crate::linalg::{Amg, MeshPattern};
use crate::mesh::{Mesh, dot, sub};
use crate::parallel;
use state::FailedSteps;

/// The flow solver on one mesh.
pub struct Solver {
    /// The mesh, in its current (moved) position.
    pub mesh: Mesh,
    /// Numerical and physical settings.
    pub settings: Settings,
    /// Boundary condition of each patch (`kinds[k]` for `mesh.patches[k]`).
    pub kinds: Vec<PatchKind>,
    /// Kind index (into `kinds`) of each boundary face.
    bkind: Vec<usize>,
    /// Given velocity of each boundary face of a wall or an inlet.
    wall_u: Vec<[f64; 2]>,
    /// Boundary faces of inlets ([`PatchKind::Inlet`]): their flux is `U·S` + the mesh flux.
    inlet: Vec<bool>,
    pattern: MeshPattern,
    /// Storage of the momentum matrix, reused from step to step.
    mom_pattern: Option<MeshPattern>,
    amg: Option<Amg>,
    /// Id of the [`FaceLaplacian`] that `pattern` and `amg` hold (0: none yet).
    amg_of: u64,
    /// Aggregates of a saved hierarchy that `amg` is to be built on
    /// ([`Solver::use_amg_aggregates`]).
    amg_aggregates: Option<Vec<Vec<u32>>>,
    recon_inv: Vec<[f64; 3]>,
    /// The solution (fields, history, mesh points).
    pub state: State,
    /// Mesh flux of each face over the last step (swept volume / dt).
    mesh_phi: Vec<f64>,
    /// Closed domain (no atmosphere): pressure level fixed in cell 0.
    closed: bool,
    /// Cell density `ρ = α ρ_water + (1 − α) ρ_air` (kg/m³).
    pub rho: Vec<f64>,
    /// Cell dynamic viscosity, blended with α as ρ is (Pa s).
    pub mu: Vec<f64>,
    mean_face: f64,
    /// Cell volumes at the start of the step (before the mesh moved).
    v_old: Vec<f64>,
    /// The mesh was moved for the coming step.
    moved: bool,
    /// The mesh fluxes are zero and `v_old` holds the volumes (a step ran on the unmoved
    /// mesh since the last move or restore): nothing to reset.
    at_rest: bool,
    /// Relative tolerance of the current pressure solve.
    p_rel: f64,
    /// Initial guess of the next pressure solve instead of p_rgh, once ([`Solver::step`]).
    p_guess: Option<Vec<f64>>,
    /// Initial guess of the next step's flux correction, once
    /// ([`Solver::flux_correction_guess`]).
    psi_guess: Option<Vec<f64>>,
    /// Initial guesses of the pressure solves of the next step, one per solve in their
    /// order, once ([`Solver::pressure_guesses`]).
    p_iterate_guesses: Vec<Vec<f64>>,
    /// The guess of the current pressure solve, from `p_iterate_guesses`.
    p_better: Option<Vec<f64>>,
    /// p_rgh after each pressure solve of the last step, in their order, when
    /// `keep_p_solutions` ([`Solver::take_pressure_solutions`]).
    p_solutions: Vec<Vec<f64>>,
    keep_p_solutions: bool,
    /// Successive steps with failed linear solves ([`Settings::max_failed_steps`]).
    failed_steps: FailedSteps,
}

fn bad(step: usize, time: f64, cause: String) -> SolveError {
    SolveError::Diverged { step, time, cause }
}

impl Solver {
    /// `kinds[k]` is the condition of `mesh.patches[k]`.
    pub fn new(mesh: Mesh, kinds: Vec<PatchKind>, settings: Settings) -> Solver {
        let ni = mesh.n_internal();
        let nb = mesh.n_faces() - ni;
        let mut bkind = vec![0; nb];
        let mut wall_u = vec![[0.0; 2]; nb];
        let mut inlet = vec![false; nb];
        for (k, p) in mesh.patches.iter().enumerate() {
            for f in p.faces() {
                bkind[f - ni] = k;
                match kinds.get(k) {
                    Some(PatchKind::Wall { velocity }) => wall_u[f - ni] = *velocity,
                    Some(PatchKind::Inlet { velocity }) => {
                        wall_u[f - ni] = *velocity;
                        inlet[f - ni] = true;
                    }
                    _ => {}
                }
            }
        }
        let closed = !kinds.contains(&PatchKind::Atmosphere);
        let pattern = MeshPattern::new(&mesh);
        let recon_inv = fvm::reconstruct_inverse(&mesh);
        let nc = mesh.n_cells;
        let state = State {
            time: 0.0,
            step: 0,
            u: vec![[0.0; 2]; nc],
            p_rgh: vec![0.0; nc],
            alpha: vec![1.0; nc],
            phi: vec![0.0; mesh.n_faces()],
            points: mesh.points.clone(),
            u_prev: Vec::new(),
            alpha_prev: Vec::new(),
            phi_prev: Vec::new(),
            dt_prev: 0.0,
            p_rgh_prev: Vec::new(),
            psi: Vec::new(),
            mesh_phi_prev: Vec::new(),
        };
        let mut s = Solver {
            mesh_phi: vec![0.0; mesh.n_faces()],
            mesh,
            settings,
            kinds,
            bkind,
            wall_u,
            inlet,
            pattern,
            mom_pattern: None,
            amg: None,
            amg_of: 0,
            amg_aggregates: None,
            recon_inv,
            state,
            closed,
            rho: vec![0.0; nc],
            mu: vec![0.0; nc],
            mean_face: 0.0,
            v_old: Vec::new(),
            moved: false,
            at_rest: false,
            p_rel: 0.0,
            p_guess: None,
            psi_guess: None,
            p_iterate_guesses: Vec::new(),
            p_better: None,
            p_solutions: Vec::new(),
            keep_p_solutions: false,
            failed_steps: FailedSteps::default(),
        };
        s.v_old = s.mesh.volumes.clone();
        s.mean_face = s.mesh.face_mag.iter().sum::<f64>() / s.mesh.n_faces().max(1) as f64;
        s.update_properties();
        s
    }

    /// The velocity is given on boundary face `f` (a wall or an inlet; zero-gradient
    /// pressure there).
    fn is_wall(&self, f: usize) -> bool {
        matches!(
            self.kinds[self.bkind[f - self.mesh.n_internal()]],
            PatchKind::Wall { .. } | PatchKind::Inlet { .. }
        )
    }

    /// Boundary face `f` is on an inlet.
    fn is_inlet(&self, f: usize) -> bool {
        self.inlet[f - self.mesh.n_internal()]
    }

    /// The volume flux through wall or inlet face `f`: the mesh's own motion on a wall, and
    /// on an inlet `U·S` as well.
    fn given_flux(&self, f: usize) -> f64 {
        let ni = self.mesh.n_internal();
        if self.inlet[f - ni] {
            self.mesh_phi[f] + dot(self.wall_u[f - ni], self.mesh.face_areas[f])
        } else {
            self.mesh_phi[f]
        }
    }

    /// Sets the given velocity of every face of patch `name` (a wall or an inlet).
    pub fn set_wall_velocity(&mut self, name: &str, velocity: &[[f64; 2]]) {
        if let Some(p) = self.mesh.patch(name) {
            let ni = self.mesh.n_internal();
            for (k, f) in p.faces().enumerate() {
                if let Some(v) = velocity.get(k) {
                    self.wall_u[f - ni] = *v;
                }
            }
        }
    }

    /// ρ and μ from α.
    pub fn update_properties(&mut self) {
        let ph = self.settings.phases;
        let (alpha, two_phase) = (&self.state.alpha, self.settings.two_phase);
        let a = |c: usize| {
            if two_phase {
                alpha[c].clamp(0.0, 1.0)
            } else {
                1.0
            }
        };
        [self.rho, self.mu] = parallel::par_columns(
            self.mesh.n_cells,
            #[inline(always)]
            |c| {
                let a = a(c);
                [
                    a * ph.rho_water + (1.0 - a) * ph.rho_air,
                    a * ph.mu_water + (1.0 - a) * ph.mu_air,
                ]
            },
        );
    }

    /// `g·(x − x_ref)` at a point.
    pub fn gh(&self, x: [f64; 2]) -> f64 {
        dot(self.settings.gravity, sub(x, self.settings.x_ref))
    }

    /// Boundary value of U on boundary face `f`.
    fn u_boundary(&self, u: &[[f64; 2]], f: usize) -> [f64; 2] {
        let ni = self.mesh.n_internal();
        if self.is_wall(f) {
            self.wall_u[f - ni]
        } else {
            u[self.mesh.owner[f]]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::blockmesh;

    /// A closed box's pressure level is fixed at the guess's x[0]: the extrapolated guess
    /// keeps x[0] = pⁿ[0] and extrapolates the differences only; an open tank's is the
    /// plain linear extrapolation.
    #[test]
    fn extrapolated_guess_keeps_a_closed_box_level() {
        for closed in [true, false] {
            let m = blockmesh::box_mesh(1.0, 1.0, 4, 3, true);
            let mut kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; m.patches.len()];
            if !closed {
                kinds[0] = PatchKind::Atmosphere;
            }
            let mut s = Solver::new(m, kinds, Settings::default());
            assert_eq!(s.closed, closed);
            let nc = s.mesh.n_cells;
            s.state.p_rgh = (0..nc).map(|c| 1.0 + c as f64 * c as f64).collect();
            s.state.p_rgh_prev = (0..nc).map(|c| 0.5 + c as f64).collect();
            s.state.dt_prev = 2e-3;
            let (p, prev) = (s.state.p_rgh.clone(), s.state.p_rgh_prev.clone());
            let g = s.extrapolated_p_rgh(1e-3).expect("a guess with history");
            let shift = if closed { 0.5 * (p[0] - prev[0]) } else { 0.0 };
            for c in 0..nc {
                let want = p[c] + 0.5 * (p[c] - prev[c]) - shift;
                assert!((g[c] - want).abs() < 1e-12, "cell {c}: {} vs {want}", g[c]);
            }
            if closed {
                assert_eq!(g[0], p[0]);
            }
            assert_eq!(s.state.p_rgh_prev, p, "history advanced to pⁿ");
        }
    }

    /// Runs `f` with the tracing events of this thread at warn and above written to a
    /// string.
    fn capture_warnings<T>(f: impl FnOnce() -> T) -> (T, String) {
        #[derive(Clone, Default)]
        struct Buf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl std::io::Write for Buf {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0.lock().unwrap().extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let buf = Buf::default();
        let w = buf.clone();
        let sub = tracing_subscriber::fmt()
            .with_max_level(tracing::Level::WARN)
            .with_ansi(false)
            .with_writer(move || w.clone())
            .finish();
        let r = tracing::subscriber::with_default(sub, f);
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        (r, text)
    }

    /// A closed box of water (64 × 64 cells: the pressure's AMG has two levels) whose
    /// velocity is not divergence-free: its first pressure solves have work to do.
    fn stirred_box(settings: Settings) -> Solver {
        let m = blockmesh::box_mesh(1.0, 1.0, 64, 64, false);
        let kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; m.patches.len()];
        let mut s = Solver::new(m, kinds, settings);
        s.set_hydrostatic_p_rgh();
        let xs = s.mesh.cell_centres.clone();
        for (u, x) in s.state.u.iter_mut().zip(&xs) {
            *u = [0.1 * (3.0 * x[0]).sin(), 0.05 * (2.0 * x[1]).cos()];
        }
        s
    }

    /// The same steps with enough iterations reach every tolerance: nothing is counted.
    #[test]
    fn converged_solves_are_not_counted() {
        let mut s = stirred_box(Settings::default());
        for _ in 0..2 {
            let r = s.step(1e-3).unwrap();
            assert_eq!(r.failed_solves, 0, "{r:?}");
            assert!(r.worst_failed.is_none() && r.failed_steps_in_row == 0);
            assert!(r.pressure.converged && r.pressure.final_residual <= r.pressure.tolerance);
        }
    }

    /// Pressure solves limited to one iteration stop short of their tolerance: each step
    /// counts them, names the worst and warns with step, time, solver, iterations and
    /// residual; a re-solve of a step from its start (a coupling iteration) counts once;
    /// the step after `max_failed_steps` such steps in a row fails with an error naming the
    /// limit.
    #[test]
    fn failed_pressure_solves_are_counted_warned_and_stop_the_run_past_the_limit() {
        let settings = Settings {
            p_max_iterations: 1,
            max_failed_steps: 2,
            ..Settings::default()
        };
        let mut s = stirred_box(settings);
        let dt = 1e-3;
        let (r, log) = capture_warnings(|| s.step(dt).unwrap());
        assert!(r.failed_solves >= 1, "{r:?}");
        assert_eq!(r.failed_steps_in_row, 1);
        let worst = r.worst_failed.expect("a worst failed solve");
        assert_eq!(
            (worst.solver, worst.iterations),
            ("pressure", 1),
            "{worst:?}"
        );
        assert!(worst.residual > worst.tolerance && worst.tolerance > 0.0);
        assert!(!r.pressure.converged);
        for want in [
            "WARN",
            "step=1",
            "time=0.001",
            "solver=\"pressure\"",
            "iterations=1",
            "residual=",
            "tolerance=",
            "successive_steps=1",
        ] {
            assert!(log.contains(want), "{want} in {log}");
        }
        // step 2, solved twice from the same start: the second counts as the same step
        let start = s.save_state();
        let r = s.step(dt).unwrap();
        assert_eq!(r.failed_steps_in_row, 2, "{r:?}");
        s.restore_state(&start);
        let again = s.step(dt).unwrap();
        assert_eq!(again.failed_steps_in_row, 2, "{again:?}");
        assert_eq!(again.failed_solves, r.failed_solves);
        let time = s.state.time;
        let e = s.step(dt).unwrap_err();
        let SolveError::FailedSolves {
            step,
            steps,
            limit,
            worst,
            ..
        } = &e
        else {
            panic!("{e}");
        };
        assert_eq!((*step, *steps, *limit, worst.solver), (3, 3, 2, "pressure"));
        let text = e.to_string();
        assert!(
            text.contains("step 3, time ")
                && text.contains("in 3 successive steps, more than the 2 allowed")
                && text.contains("fluid.tank.max_failed_steps")
                && text.contains("pressure solve stopped after 1 iterations"),
            "{text}"
        );
        // the failed step is not committed
        assert_eq!((s.state.step, s.state.time), (2, time));
    }

    /// A plane Couette flow U = (y, 0) between a fixed bottom and a top moving at 1 m/s, fed
    /// through its own profile at an inlet and leaving through an open outlet, is a steady
    /// solution of the discrete equations: every gradient is exact for a linear field, so
    /// the transpose viscous term Σ_f μ (∇U)ᵀ_f·S_f vanishes in every cell. Without the
    /// term on the inlet and outlet faces the columns next to them felt μ ∂u/∂y |S|, and the
    /// flow here drifted by 5.9e-2 m/s in three steps.
    #[test]
    fn couette_flow_through_an_inlet_and_an_outlet_stays_steady() {
        let xs = blockmesh::graded_lines(0.0, &[blockmesh::Segment::uniform(1.0, 8)]);
        let ys = blockmesh::graded_lines(0.0, &[blockmesh::Segment::uniform(1.0, 8)]);
        let m = blockmesh::tensor_mesh(&xs, &ys, &[], ["inlet", "outlet", "bottom", "top"]);
        let kinds: Vec<PatchKind> = m
            .patches
            .iter()
            .map(|p| match p.name.as_str() {
                "inlet" => PatchKind::Inlet { velocity: [0.0; 2] },
                "outlet" => PatchKind::Atmosphere,
                "top" => PatchKind::Wall {
                    velocity: [1.0, 0.0],
                },
                _ => PatchKind::Wall { velocity: [0.0; 2] },
            })
            .collect();
        let settings = Settings {
            two_phase: false,
            phases: Phases {
                rho_water: 1.0,
                mu_water: 0.1,
                rho_air: 1.0,
                mu_air: 0.1,
            },
            gravity: [0.0, 0.0],
            ..Settings::default()
        };
        let mut s = Solver::new(m, kinds, settings);
        let inlet: Vec<[f64; 2]> = s
            .mesh
            .patch("inlet")
            .expect("an inlet")
            .faces()
            .map(|f| [s.mesh.face_centres[f][1], 0.0])
            .collect();
        s.set_wall_velocity("inlet", &inlet);
        let nc = s.mesh.n_cells;
        s.state.u = (0..nc).map(|c| [s.mesh.cell_centres[c][1], 0.0]).collect();
        s.state.phi = (0..s.mesh.n_faces())
            .map(|f| s.mesh.face_centres[f][1] * s.mesh.face_areas[f][0])
            .collect();
        for _ in 0..3 {
            s.step(0.05).expect("a step");
        }
        let mut worst: f64 = 0.0;
        for c in 0..nc {
            let want = [s.mesh.cell_centres[c][1], 0.0];
            for d in 0..2 {
                worst = worst.max((s.state.u[c][d] - want[d]).abs());
            }
        }
        assert!(worst < 1e-7, "Couette flow drifted by {worst:e} m/s");
    }
}
