//! [`FluidInterface`]: the fluid solver with its coupling interface, without any transport
//! (the library API that [`super::participant::FluidParticipant`] drives and tests use):
//! the ice patches' points receive displacement and velocity, the interface faces return
//! forces.
//!
//! A coupling iteration is `set_interface_motion(d, v)` then `solve_step(dt)`, which always
//! starts from the saved start-of-step state; `advance()` commits the step.

use crate::mesh::motion::MeshMotion;
use crate::solver::{SolveError, Solver, State, StepReport};
use ipc_schema::InterfaceGeometry;
use serde::Serialize;

/// The velocity of the interface faces as moving walls (their no-slip condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InterfaceVelocity {
    /// The solid's velocity at the end of the window, the mean of the face's two points (the
    /// ice cases' choice). Newmark's end-of-step velocity alternates from step to step about
    /// the motion's mean (v_{n+1} = 2 (u_{n+1} − u_n) / Δt − v_n), and the fluid feels it.
    #[default]
    Solid,
    /// The mean velocity of the mesh motion over the window, (x_end − x_start) / Δt at the
    /// face's two points: the velocity the swept-volume mesh fluxes carry, and for Newmark's
    /// average acceleration exactly (v_n + v_{n+1}) / 2, without the step-to-step alternation.
    Mesh,
}

/// One interface face in the current configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FaceTraction {
    /// Face midpoint in the current configuration (m).
    pub centre: [f64; 2],
    /// Area vector (m² per m width), out of the fluid.
    pub area: [f64; 2],
    /// Force per area on the ice, pressure + viscous (Pa).
    pub traction: [f64; 2],
    /// Pressure part of the traction (Pa).
    pub pressure_traction: [f64; 2],
}

/// Wrong input to the API.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ApiError {
    /// An interface array of the wrong length.
    #[error("{what}: expected {expected} values (2 per interface point), got {got}")]
    Length {
        /// Which array: `"displacement"` or `"velocity"`.
        what: &'static str,
        /// Twice the number of interface points.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A NaN or infinite value in an interface array.
    #[error("{what}: non-finite value at index {index}")]
    NotFinite {
        /// Which array: `"displacement"` or `"velocity"`.
        what: &'static str,
        /// Index of the first non-finite value.
        index: usize,
    },
    /// The flow step failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// The fluid solver with a moving, body-fitted interface (no transport).
pub struct FluidInterface {
    /// The flow solver on the tank mesh.
    pub solver: Solver,
    motion: MeshMotion,
    patches: Vec<String>,
    /// Mesh face index of each interface face.
    faces: Vec<usize>,
    /// Interface point of each face end.
    segments: Vec<[u32; 2]>,
    start: State,
    /// Cell volumes on `start.points` (what restoring the start would recompute).
    start_volumes: Vec<f64>,
    disp: Vec<[f64; 2]>,
    vel: Vec<[f64; 2]>,
    last: Option<StepReport>,
    /// A step has been solved from `start` and not committed: the next solve of the same
    /// step starts its flux correction from that solve's ψ.
    iterated: bool,
    /// What velocity the interface faces move with.
    wall_velocity: InterfaceVelocity,
}

impl FluidInterface {
    /// `patches`: the interface patch names present in the mesh (others are skipped);
    /// `radius`: the mesh-motion radius (m), smaller than the distance from the interface to
    /// any other boundary.
    pub fn new(solver: Solver, patches: &[&str], radius: f64) -> FluidInterface {
        let m = &solver.mesh;
        let names: Vec<String> = patches
            .iter()
            .filter(|p| m.patch(p).is_some())
            .map(|p| p.to_string())
            .collect();
        let mut point_id = vec![u32::MAX; m.points.len()];
        let mut iface = Vec::new();
        let mut faces = Vec::new();
        let mut segments = Vec::new();
        for n in &names {
            if let Some(p) = m.patch(n) {
                for f in p.faces() {
                    let mut seg = [0u32; 2];
                    for (k, &pt) in m.faces[f].iter().enumerate() {
                        if point_id[pt] == u32::MAX {
                            point_id[pt] = iface.len() as u32;
                            iface.push(pt);
                        }
                        seg[k] = point_id[pt];
                    }
                    faces.push(f);
                    segments.push(seg);
                }
            }
        }
        // points on the other boundaries stay fixed
        let mut fixed = vec![false; m.points.len()];
        for p in &m.patches {
            if !names.contains(&p.name) {
                for f in p.faces() {
                    for &pt in &m.faces[f] {
                        fixed[pt] = true;
                    }
                }
            }
        }
        let motion = MeshMotion::new(m.points.clone(), iface.clone(), &fixed, radius);
        let n = iface.len();
        let start = solver.save_state();
        let start_volumes = solver.mesh.volumes.clone();
        // the coupling iterations of a window start their pressure solves from the last's
        let mut solver = solver;
        solver.keep_pressure_solutions(true);
        FluidInterface {
            solver,
            motion,
            patches: names,
            faces,
            segments,
            start_volumes,
            start,
            disp: vec![[0.0; 2]; n],
            vel: vec![[0.0; 2]; n],
            last: None,
            iterated: false,
            wall_velocity: InterfaceVelocity::Solid,
        }
    }

    /// Sets the velocity the interface faces move with (default [`InterfaceVelocity::Solid`]).
    pub fn set_wall_velocity(&mut self, v: InterfaceVelocity) {
        self.wall_velocity = v;
    }

    /// Interface geometry of the handshake in the reference configuration: the interface
    /// points, the faces as linear segments (two point indices each), their unit normals
    /// out of the fluid (into the solid) and patches.
    pub fn interface(&self) -> InterfaceGeometry {
        let m = &self.solver.mesh;
        let points = self
            .motion
            .interface
            .iter()
            .map(|&p| self.motion.reference[p])
            .collect();
        let mut normals = Vec::new();
        let mut segment_patch = Vec::new();
        for &f in &self.faces {
            let [a, b] = m.faces[f];
            let (pa, pb) = (self.motion.reference[a], self.motion.reference[b]);
            let s = [pb[1] - pa[1], -(pb[0] - pa[0])];
            let l = s[0].hypot(s[1]);
            normals.push([s[0] / l, s[1] / l]);
            let k = m
                .patch_of_face(f)
                .and_then(|k| self.patches.iter().position(|n| *n == m.patches[k].name))
                .unwrap_or(0);
            segment_patch.push(k as u32);
        }
        InterfaceGeometry {
            points,
            segments: self.segments.iter().map(|s| s.to_vec()).collect(),
            normals,
            segment_patch,
            patches: self.patches.clone(),
        }
    }

    /// Number of interface points.
    pub fn n_points(&self) -> usize {
        self.motion.interface.len()
    }

    /// Displacement (from the reference) and velocity of the interface points, 2 per point.
    pub fn set_interface_motion(&mut self, d: &[f64], v: &[f64]) -> Result<(), ApiError> {
        let n = 2 * self.n_points();
        for (what, x) in [("displacement", d), ("velocity", v)] {
            if x.len() != n {
                return Err(ApiError::Length {
                    what,
                    expected: n,
                    got: x.len(),
                });
            }
            if let Some(index) = x.iter().position(|a| !a.is_finite()) {
                return Err(ApiError::NotFinite { what, index });
            }
        }
        self.disp = d.chunks(2).map(|c| [c[0], c[1]]).collect();
        self.vel = v.chunks(2).map(|c| [c[0], c[1]]).collect();
        Ok(())
    }

    /// Solves one step from the start-of-step state with the current interface motion
    /// (not committed). A solve after another of the same step (a coupling iteration)
    /// starts its flux correction from the other's ψ and each pressure solve from the
    /// other's solution ([`crate::solver::Solver::pressure_guesses`]).
    pub fn solve_step(&mut self, dt: f64) -> Result<StepReport, ApiError> {
        let psi = self
            .iterated
            .then(|| std::mem::take(&mut self.solver.state.psi));
        let pressures = self.iterated.then(|| self.solver.take_pressure_solutions());
        let pts = self.motion.points(&self.disp);
        // the interface points' velocity over the window, as the mesh moves them
        let mesh_vel: Vec<[f64; 2]> = match self.wall_velocity {
            InterfaceVelocity::Solid => Vec::new(),
            InterfaceVelocity::Mesh => self
                .motion
                .interface
                .iter()
                .map(|&p| {
                    let (a, b) = (self.start.points[p], pts[p]);
                    [(b[0] - a[0]) / dt, (b[1] - a[1]) / dt]
                })
                .collect(),
        };
        self.solver
            .restore_and_move(&self.start, &self.start_volumes, pts, dt);
        if let Some(psi) = psi {
            self.solver.flux_correction_guess(psi);
        }
        if let Some(p) = pressures {
            self.solver.pressure_guesses(p);
        }
        self.iterated = true;
        // the interface faces move as walls with the mean velocity of their two points
        let point_vel = match self.wall_velocity {
            InterfaceVelocity::Solid => &self.vel,
            InterfaceVelocity::Mesh => &mesh_vel,
        };
        for name in self.patches.clone() {
            let Some(p) = self.solver.mesh.patch(&name).cloned() else {
                continue;
            };
            let vels: Vec<[f64; 2]> = p
                .faces()
                .map(|f| {
                    let k = self.faces.iter().position(|&g| g == f).unwrap_or(0);
                    let [a, b] = self.segments[k];
                    let (va, vb) = (point_vel[a as usize], point_vel[b as usize]);
                    [0.5 * (va[0] + vb[0]), 0.5 * (va[1] + vb[1])]
                })
                .collect();
            self.solver.set_wall_velocity(&name, &vels);
        }
        let r = self.solver.step(dt)?;
        self.last = Some(r);
        Ok(r)
    }

    /// Force of the fluid on each interface face (pressure + viscous, N per m width, global
    /// axes, current configuration), 2 per face.
    pub fn interface_forces(&self) -> Vec<f64> {
        self.interface_tractions()
            .iter()
            .zip(&self.faces)
            .flat_map(|(t, &f)| {
                let a = self.solver.mesh.face_mag[f];
                [t.traction[0] * a, t.traction[1] * a]
            })
            .collect()
    }

    /// Centre, area vector and traction of each interface face.
    pub fn interface_tractions(&self) -> Vec<FaceTraction> {
        let m = &self.solver.mesh;
        let mut out = Vec::with_capacity(self.faces.len());
        for name in &self.patches {
            let forces = self.solver.face_forces(name);
            if let Some(p) = m.patch(name) {
                for (f, pf) in p.faces().zip(forces) {
                    let a = m.face_mag[f];
                    out.push(FaceTraction {
                        centre: m.face_centres[f],
                        area: m.face_areas[f],
                        traction: [
                            (pf.pressure[0] + pf.viscous[0]) / a,
                            (pf.pressure[1] + pf.viscous[1]) / a,
                        ],
                        pressure_traction: [pf.pressure[0] / a, pf.pressure[1] / a],
                    });
                }
            }
        }
        out
    }

    /// Commits the solved step.
    pub fn advance(&mut self) {
        self.start = self.solver.save_state();
        self.start_volumes.clone_from(&self.solver.mesh.volumes);
        self.iterated = false;
    }

    /// Complete state (fields, old fields, mesh points) at the start of the step.
    pub fn save_state(&self) -> State {
        self.start.clone()
    }

    /// Whether `s` is the start of the step being solved (same step and time): restoring it
    /// is then left to the next [`FluidInterface::solve_step`], which starts from there
    /// anyway.
    pub fn starts_from(&self, s: &State) -> bool {
        s.step == self.start.step && s.time.to_bits() == self.start.time.to_bits()
    }

    /// Makes `s` the start of the step and restores the solver to it (see
    /// [`Solver::restore_state`]).
    pub fn restore_state(&mut self, s: &State) {
        self.start = s.clone();
        self.solver.restore_state(s);
        self.start_volumes.clone_from(&self.solver.mesh.volumes);
        self.iterated = false;
    }

    /// Report of the last successful [`FluidInterface::solve_step`] (`None` before any).
    pub fn last_report(&self) -> Option<StepReport> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::tank_config;
    use crate::tank::{self, ICE_PATCHES};
    use crate::waves::Relaxation;
    use crate::waves::WavesConfig;

    /// A coupling iteration's re-solve starts its pressure solves from the last solve's
    /// answers where they are closer ([`crate::solver::Solver::pressure_guesses`]): the
    /// same answer to the solvers' tolerance, in fewer pressure iterations.
    #[test]
    fn a_re_solve_from_the_last_pressures_gives_the_same_answer_in_fewer_iterations() {
        let cfg = tank_config(0.05);
        let s = tank::solver(&cfg);
        let mut relax = Relaxation::new(&s, &WavesConfig::case1(), cfg.depth);
        let mut fp = FluidInterface::new(s, &ICE_PATCHES, 0.25);
        let (n, dt, w) = (fp.n_points(), 0.0025, 2.0 * std::f64::consts::PI / 0.8);
        // a heave of the sheet from rest, 2 mm
        let motion = |t: f64| {
            let (h, v) = (0.002 * (1.0 - (w * t).cos()), 0.002 * w * (w * t).sin());
            ([0.0, h].repeat(n), [0.0, v].repeat(n))
        };
        let mut solve = |fp: &mut FluidInterface, t: f64| {
            let (d, v) = motion(t + dt);
            fp.set_interface_motion(&d, &v).unwrap();
            let r = fp.solve_step(dt).unwrap();
            relax.apply(&mut fp.solver, t + dt, dt);
            (r, fp.interface_forces())
        };
        for k in 0..20 {
            solve(&mut fp, k as f64 * dt);
            fp.advance();
        }
        let t = 20.0 * dt;
        let (first, f1) = solve(&mut fp, t);
        let (again, f2) = solve(&mut fp, t);
        let size = f1.iter().map(|x| x * x).sum::<f64>().sqrt();
        let diff = f1
            .iter()
            .zip(&f2)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(
            diff < 1e-7 * size,
            "forces differ by {:.3e} of {size:.3e}",
            diff
        );
        assert!(
            again.pressure_iterations < first.pressure_iterations,
            "{} pressure iterations again, {} the first time",
            again.pressure_iterations,
            first.pressure_iterations
        );
    }

    /// With [`InterfaceVelocity::Mesh`] the faces move with the mesh's velocity over the step
    /// whatever velocity the solid sends: the same forces as the solid sending exactly
    /// (d_end − d_start) / Δt.
    #[test]
    fn mesh_interface_velocity_is_the_motion_over_the_step() {
        let cfg = tank_config(0.05);
        let dt = 0.0025;
        let run = |wall: InterfaceVelocity, sent: &dyn Fn(f64) -> f64| {
            let mut fp = FluidInterface::new(tank::solver(&cfg), &ICE_PATCHES, 0.25);
            fp.set_wall_velocity(wall);
            let n = fp.n_points();
            let mut forces = Vec::new();
            for k in 1..=3 {
                let h = 1e-4 * (k * k) as f64;
                fp.set_interface_motion(&[0.0, h].repeat(n), &[0.0, sent(h)].repeat(n))
                    .unwrap();
                fp.solve_step(dt).unwrap();
                forces = fp.interface_forces();
                fp.advance();
            }
            forces
        };
        // the heave h_k = 1e-4 k^2: over step k the sheet moves 1e-4 (2k - 1)
        let mesh = run(InterfaceVelocity::Mesh, &|_| 1e3);
        let solid = run(InterfaceVelocity::Solid, &|h| {
            let k = (h / 1e-4).sqrt().round();
            1e-4 * (2.0 * k - 1.0) / dt
        });
        let size = mesh.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let diff = mesh
            .iter()
            .zip(&solid)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(size > 0.0 && diff < 1e-9 * size, "{diff:.3e} of {size:.3e}");
    }
}
