//! `fluid-solver couple CASE --out RUN`: the fluid side of a coupled run.
//!
//! The participant is the wave tank of `[fluid.tank]` (with its ice sheet as a body-fitted
//! hole), waves from `[waves]` (optional: still water without it) and gauges and point
//! probes from `[probes]`. Each coupling iteration receives the displacement and velocity of the
//! interface points (`[d | v]`, reference configuration + displacement), moves the mesh
//! (inverse-distance interior motion, swept-volume mesh fluxes), solves one step of size
//! `window.dt` from the saved start-of-step state, relaxes the wave zones and returns the
//! force of the fluid (pressure + viscous, N per m width) on each interface face.
//!
//! ```toml
//! [fluid.tank]               # the tank and the ice: see config/mod.rs
//! # ...
//! [fluid.participant]        # optional
//! motion_radius = 0.25       # m: the mesh moves within this distance of the ice (default:
//!                            # 0.9 x the gap under the ice, at most 0.5 m); must be smaller
//!                            # than the distance from the ice to the tank bottom, the tank
//!                            # ends, the wave zones and the gauges and points
//! vtk_interval = 0.1         # s between VTK outputs (fluid_<k>.vtu + fluid.pvd); 0: none
//!                            # (default 0)
//! interface_velocity = "solid" # the no-slip velocity of the interface faces: "solid" (the
//!                            # solid's velocity at the window's end; default) or "mesh"
//!                            # (the mesh motion's over the window, as the swept-volume
//!                            # fluxes carry; coupling::interface::InterfaceVelocity)
//! ```
//!
//! The time step of the fluid is the coupler's window size (`fluid.tank.dt` and
//! `fluid.tank.end_time` are not used in a coupled run). With `fluid.tank.max_courant`, the
//! reply to every solve carries the largest next window that keeps the Courant number of
//! the solved flux at that value (paper eq. 6), which the coupler's adaptive windows
//! (`coupling.time_window = { type = "adaptive", ... }`) follow.
//!
//! Outputs in the run folder, every committed step, flushed row by row: `gauges.csv`
//! (`time,<gauge>...`, free-surface elevation in m), `fluid_points.csv` (`time,<point>_ux,
//! <point>_uy,<point>_p,<point>_alpha...`: U in m/s, total pressure in Pa and α of the
//! cell holding each point), `overwash.csv` (`time,overwash`,
//! depth of water on the ice top at its middle, m), `fluid_forces.csv` (force on the ice,
//! pressure and viscous parts, N/m: the total, then per patch), `fluid_steps.csv` (Courant
//! number, α bounds, pressure iterations of the committed solve, water volume, iterations
//! of its flux correction after the mesh motion, linear solves that stopped short of their
//! tolerance (`fluid.tank.max_failed_steps` successive steps with one stop the run)) and,
//! with
//! `vtk_interval`, `fluid_<k>.vtu` + `fluid.pvd` and beside each `.vtu` a
//! `fluid_interface_<k>.csv` (centre, area vector and traction of every interface face).

use crate::config::TankConfig;
use crate::config::probes::ProbesConfig;
use crate::coupling::core::Core;
use crate::coupling::interface::FluidInterface;
use crate::io::probes::Column;
use crate::tank::{self, ICE_PATCHES};
use crate::waves::{Relaxation, WavesConfig};
use ipc_schema::case::{CaseError, require};
use ipc_schema::participant::{Participant, Window};
use ipc_schema::{BoxError, InterfaceGeometry, Role};
use serde::Deserialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// `[fluid.participant]`.
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ParticipantConfig {
    /// Radius of the interior mesh motion around the ice (m).
    pub motion_radius: Option<f64>,
    /// Seconds between VTK outputs; 0 or absent: none.
    #[serde(default)]
    pub vtk_interval: f64,
    /// The no-slip velocity of the interface faces.
    #[serde(default)]
    pub interface_velocity: crate::coupling::interface::InterfaceVelocity,
}

/// `[fluid]` of a coupled case: the tank and the participant options.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CoupledFluid {
    tank: TankConfig,
    #[serde(default)]
    participant: ParticipantConfig,
}

/// Everything the fluid participant reads from a case file.
#[derive(Debug, Clone)]
pub struct CoupledCase {
    /// `[fluid.tank]`: the tank, its mesh, the ice sheet and the numerics.
    pub tank: TankConfig,
    /// `[waves]`: the generated waves and relaxation zones; `None`: no waves.
    pub waves: Option<WavesConfig>,
    /// `[probes]`: wave gauges and point probes.
    pub probes: ProbesConfig,
    /// `[fluid.participant]`.
    pub participant: ParticipantConfig,
    /// Interior mesh-motion radius (m), resolved from the default.
    pub motion_radius: f64,
}

/// Reads and validates the fluid's sections of a coupled case (`CASE/case.toml` or a file).
pub fn read_case(path: &Path) -> Result<CoupledCase, CaseError> {
    let path = if path.is_dir() {
        path.join("case.toml")
    } else {
        path.to_path_buf()
    };
    let text = ipc_schema::case::read(&path)?;
    let f: CoupledFluid = ipc_schema::case::required_section(&text, "fluid", &path)?;
    let in_file = |e: CaseError| e.in_file(&path);
    f.tank.validate().map_err(in_file)?;
    let Some(ice) = &f.tank.ice else {
        return Err(CaseError::invalid(
            "fluid.tank.ice",
            "(absent)",
            "a coupled run needs the ice sheet",
        )
        .in_file(&path));
    };
    if f.tank.time_scheme == crate::solver::TimeScheme::Backward {
        // the mesh moves every window: BDF2 would fall back to Euler on all of them
        return Err(CaseError::invalid(
            "fluid.tank.time_scheme",
            "\"backward\"",
            "the coupled tank's mesh moves, where the two-phase step has no BDF2 (it would run \
             Euler); take \"euler\", \"euler-cn\" or \"trapezoidal\"",
        )
        .in_file(&path));
    }
    let waves: Option<WavesConfig> = ipc_schema::case::section(&text, "waves", &path)?;
    if let Some(w) = &waves {
        w.validate(
            f.tank.length,
            f.tank.depth,
            Some((ice.x0, ice.x0 + ice.length)),
        )
        .map_err(in_file)?;
    }
    let probes: ProbesConfig =
        ipc_schema::case::section(&text, "probes", &path)?.unwrap_or_default();
    probes
        .validate(f.tank.length, f.tank.height)
        .map_err(in_file)?;
    let bottom = f.tank.depth - ice.draft();
    let gap = bottom.min(ice.x0).min(f.tank.length - ice.x0 - ice.length);
    let radius = match f.participant.motion_radius {
        Some(r) => {
            require(
                r.is_finite() && r > 0.0 && r < gap,
                "fluid.participant.motion_radius",
                r,
                &format!(
                    "must be > 0 and below the distance from the ice to the tank bottom and ends ({gap} m)"
                ),
            )
            .map_err(in_file)?;
            r
        }
        None => (0.9 * bottom).min(0.5),
    };
    // gauge columns and probe cells are located once, on the fixed part of the mesh
    let xs = (probes.gauges.iter().map(|g| ("gauges", g.x)))
        .chain(probes.points.iter().map(|p| ("points", p.x)));
    let mut count = std::collections::HashMap::new();
    for (kind, x) in xs {
        let k = count.entry(kind).or_insert(0usize);
        let gap = (ice.x0 - x).max(x - ice.x0 - ice.length);
        require(
            gap > radius,
            &format!("probes.{kind}[{k}].x"),
            x,
            &format!(
                "must lie farther than the mesh-motion radius {radius} m from the ice \
                 (x0 = {}, length = {}); lower fluid.participant.motion_radius or move the probe",
                ice.x0, ice.length
            ),
        )
        .map_err(in_file)?;
        *k += 1;
    }
    require(
        f.participant.vtk_interval.is_finite() && f.participant.vtk_interval >= 0.0,
        "fluid.participant.vtk_interval",
        f.participant.vtk_interval,
        "must be >= 0 (s; 0 = no VTK output)",
    )
    .map_err(in_file)?;
    Ok(CoupledCase {
        tank: f.tank,
        waves,
        probes,
        participant: f.participant,
        motion_radius: radius,
    })
}

/// The fluid participant of a coupled run: a [`FluidInterface`] with its wave zones,
/// probes and history files, driven by the coupler through [`Participant`].
pub struct FluidParticipant {
    core: Core,
    relax: Option<Relaxation>,
    depth: f64,
    /// Interface patches present in the mesh.
    ice_patches: Vec<String>,
    gauges: Vec<(String, Column)>,
    points: crate::io::probes::Points,
    overwash: Column,
    /// Header lines of the history files, in [`HISTORIES`] order.
    headers: [String; 5],
    /// `fluid.tank.max_courant`: the Courant number of the next window's stable size.
    max_courant: Option<f64>,
    /// `fluid.tank.max_interface_courant`: the same in the free-surface cells.
    max_interface_courant: Option<f64>,
}

/// A solve whose Courant number exceeds this many times max(1, `fluid.tank.max_courant`)
/// has blown up, and fails.
const COURANT_BLOW_UP: f64 = 10.0;

/// The history files of the fluid participant.
const HISTORIES: [&str; 5] = [
    "gauges.csv",
    "fluid_points.csv",
    "overwash.csv",
    "fluid_forces.csv",
    "fluid_steps.csv",
];
const GAUGES: usize = 0;
const POINTS: usize = 1;
const OVERWASH: usize = 2;
const FORCES: usize = 3;
const STEPS: usize = 4;

impl FluidParticipant {
    /// Builds the tank solver, wave zones, probes and interface of `case`, writing into
    /// `out` (created if missing). Fails if `out` cannot be created, the case has no ice
    /// sheet, or the interface geometry is invalid.
    pub fn new(case: &CoupledCase, out: &Path) -> Result<Self, BoxError> {
        std::fs::create_dir_all(out)?;
        let solver = tank::solver(&case.tank);
        let relax = case
            .waves
            .as_ref()
            .map(|w| Relaxation::new(&solver, w, case.tank.depth));
        let gauges: Vec<(String, Column)> = case
            .probes
            .gauges
            .iter()
            .map(|g| (g.name.clone(), Column::new(&solver, g.x, None)))
            .collect();
        let ice = case
            .tank
            .ice
            .as_ref()
            .ok_or("a coupled run needs the ice sheet")?;
        let top = case.tank.depth - ice.draft() + ice.thickness;
        let overwash = Column::new(&solver, ice.x0 + 0.5 * ice.length, Some(top));
        let points = crate::io::probes::Points::new(&solver, &case.probes.points);
        let mut fp = FluidInterface::new(solver, &ICE_PATCHES, case.motion_radius);
        fp.set_wall_velocity(case.participant.interface_velocity);
        let core = Core::new(fp, out, &HISTORIES, case.participant.vtk_interval)?;
        let names: Vec<String> = gauges.iter().map(|g| g.0.clone()).collect();
        let ice_patches: Vec<String> = core.geometry.patches.clone();
        let mut forces_header = String::from("time,fx_pressure,fy_pressure,fx_viscous,fy_viscous");
        for p in &ice_patches {
            for c in ["fx_pressure", "fy_pressure", "fx_viscous", "fy_viscous"] {
                forces_header.push_str(&format!(",{p}_{c}"));
            }
        }
        let headers = [
            format!("time,{}", names.join(",")),
            crate::io::probes::Points::header(&case.probes.points),
            "time,overwash".to_string(),
            forces_header,
            "time,courant,alpha_min,alpha_max,pressure_iterations,water_volume,flux_correction_iterations,failed_solves".to_string(),
        ];
        Ok(FluidParticipant {
            core,
            relax,
            depth: case.tank.depth,
            ice_patches,
            gauges,
            points,
            overwash,
            headers,
            max_courant: case.tank.max_courant,
            max_interface_courant: case.tank.max_interface_courant,
        })
    }

    fn write_histories(&mut self) -> std::io::Result<()> {
        self.core.check_files()?;
        let s = &self.core.fp.solver;
        let t = s.state.time;
        let files = &mut self.core.files;
        let mut row = format!("{t:.9e}");
        for (_, c) in &self.gauges {
            row.push_str(&format!(",{:.9e}", c.water(s) - self.depth));
        }
        writeln!(files[GAUGES], "{row}")?;
        files[GAUGES].flush()?;
        writeln!(files[POINTS], "{}", self.points.row(s))?;
        files[POINTS].flush()?;
        writeln!(files[OVERWASH], "{t:.9e},{:.9e}", self.overwash.water(s))?;
        files[OVERWASH].flush()?;
        let mut f = crate::solver::PatchForce::default();
        let mut row = format!("{t:.9e}");
        let mut per_patch = String::new();
        for p in &self.ice_patches {
            let pf = s.patch_force(p);
            for d in 0..2 {
                f.pressure[d] += pf.pressure[d];
                f.viscous[d] += pf.viscous[d];
            }
            per_patch.push_str(&format!(
                ",{:.9e},{:.9e},{:.9e},{:.9e}",
                pf.pressure[0], pf.pressure[1], pf.viscous[0], pf.viscous[1]
            ));
        }
        row.push_str(&format!(
            ",{:.9e},{:.9e},{:.9e},{:.9e}{per_patch}",
            f.pressure[0], f.pressure[1], f.viscous[0], f.viscous[1]
        ));
        writeln!(files[FORCES], "{row}")?;
        files[FORCES].flush()?;
        if let Some(r) = self.core.fp.last_report() {
            writeln!(
                files[STEPS],
                "{t:.9e},{:.4e},{:.9e},{:.9e},{},{:.12e},{},{}",
                r.courant,
                r.alpha_min,
                r.alpha_max,
                r.pressure_iterations,
                s.water_volume(),
                r.flux_correction_iterations,
                r.failed_solves
            )?;
            files[STEPS].flush()?;
        }
        if let Some(k) = self.core.write_vtk_if_due()? {
            self.write_interface_tractions(k)?;
        }
        Ok(())
    }

    /// `fluid_interface_<k>.csv`: centre, area vector and traction (pressure + viscous, and
    /// the pressure part) of every interface face in the current configuration, beside
    /// `fluid_<k>.vtu`.
    fn write_interface_tractions(&self, k: usize) -> std::io::Result<()> {
        let mut w = BufWriter::new(File::create(
            self.core.out.join(format!("fluid_interface_{k:05}.csv")),
        )?);
        writeln!(
            w,
            "# time {:.9e} s\npatch,x,y,area_x,area_y,traction_x,traction_y,pressure_traction_x,pressure_traction_y",
            self.core.fp.solver.state.time
        )?;
        let geometry = &self.core.geometry;
        for (f, seg_patch) in self
            .core
            .fp
            .interface_tractions()
            .iter()
            .zip(&geometry.segment_patch)
        {
            let name = geometry
                .patches
                .get(*seg_patch as usize)
                .map_or("?", String::as_str);
            writeln!(
                w,
                "{name},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}",
                f.centre[0],
                f.centre[1],
                f.area[0],
                f.area[1],
                f.traction[0],
                f.traction[1],
                f.pressure_traction[0],
                f.pressure_traction[1]
            )?;
        }
        w.flush()
    }

    fn write_forces(&self, output: &mut [f64]) {
        output.copy_from_slice(&self.core.fp.interface_forces());
    }
}

impl Participant for FluidParticipant {
    fn role(&self) -> Role {
        Role::Fluid
    }
    fn name(&self) -> String {
        "fluid-solver".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.core.geometry.clone()
    }
    fn initialize(&mut self, window: &Window, _output: &mut [f64]) -> Result<(), BoxError> {
        let c = &self.core;
        tracing::info!(
            cells = c.fp.solver.mesh.n_cells,
            interface_points = c.geometry.points.len(),
            interface_faces = c.geometry.segments.len(),
            dt = window.dt,
            out = %c.out.display(),
            "fluid participant ready"
        );
        self.core
            .create_files(self.headers.iter().map(String::as_str))?;
        self.write_histories()?;
        Ok(())
    }
    fn save_state(&mut self, _window: &Window) -> Result<Vec<u8>, BoxError> {
        self.core.save_state()
    }
    fn load_state(&mut self, window: &Window, state: &[u8]) -> Result<(), BoxError> {
        self.core.load_state(window, state)?;
        tracing::info!(
            time = window.time,
            step = window.step,
            "fluid participant resumed"
        );
        Ok(())
    }
    fn write_checkpoint(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.core.write_checkpoint();
        Ok(())
    }
    fn restore_checkpoint(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.core.restore_checkpoint();
        Ok(())
    }
    fn solve(
        &mut self,
        window: &Window,
        input: &[f64],
        output: &mut [f64],
    ) -> Result<(), BoxError> {
        self.core.set_motion(input)?;
        let r = self.core.fp.solve_step(window.dt)?;
        // a Courant number far beyond any stable step: the run has blown up
        let blow_up = COURANT_BLOW_UP * self.max_courant.unwrap_or(1.0).max(1.0);
        if r.courant.is_nan() || r.courant > blow_up {
            return Err(format!(
                "the Courant number of the solved flux is {:.3e}, above the blow-up limit {blow_up} \
                 (10 x max(1, fluid.tank.max_courant)) with a window of {} s: the run diverged",
                r.courant, window.dt
            )
            .into());
        }
        if let Some(relax) = &mut self.relax {
            relax.apply(&mut self.core.fp.solver, window.time + window.dt, window.dt);
        }
        tracing::debug!(
            step = window.step,
            iteration = window.iteration,
            courant = r.courant,
            pressure_iterations = r.pressure_iterations,
            "fluid solve"
        );
        self.write_forces(output);
        self.core.solved();
        Ok(())
    }
    fn max_window_size(&self) -> Option<f64> {
        // the Courant number of the solved flux per second of step (a pass over the faces,
        // only with a limit to report)
        let co = self.max_courant?;
        let dt = self
            .core
            .fp
            .solver
            .stable_dt(co, self.max_interface_courant);
        if tracing::enabled!(tracing::Level::DEBUG) {
            let s = &self.core.fp.solver;
            let (c, co) = s.courant_peak();
            let [x, y] = s.mesh.cell_centres[c];
            tracing::debug!(
                courant_per_s = co,
                x,
                y,
                alpha = s.state.alpha[c],
                volume = s.mesh.volumes[c],
                "Courant peak"
            );
        }
        dt.is_finite().then_some(dt)
    }
    fn advance(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.core.advance()?;
        self.write_histories()?;
        Ok(())
    }
    fn finalize(&mut self) -> Result<(), BoxError> {
        self.core.finalize()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `text` in a scratch case file, removed when the returned path is dropped.
    fn write(text: &str) -> tempfile::TempPath {
        let f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
        std::fs::write(f.path(), text).unwrap();
        f.into_temp_path()
    }

    const CASE: &str = "[fluid.tank]\nlength = 4.0\nheight = 0.5\ndepth = 0.3\ndx = 0.05\n\
        dy_surface = 0.004\nband_half_height = 0.02\n\
        [fluid.tank.ice]\nx0 = 1.5\nlength = 1.0\nthickness = 0.01\ndensity = 910.0\n";

    #[test]
    fn coupled_case_errors_name_the_field() {
        let ok = read_case(&write(CASE)).unwrap();
        assert!((ok.motion_radius - 0.9 * (0.3 - 0.0091)).abs() < 1e-12);
        let e = read_case(&write(&format!(
            "{CASE}[probes]\ngauges = [{{ name = \"front\", x = 1.4 }}]\n"
        )))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("probes.gauges[0].x = 1.4: must lie farther"),
            "{e}"
        );
        let points = |p: &str| {
            read_case(&write(&format!("{CASE}[probes]\npoints = [{p}]\n")))
                .unwrap_err()
                .to_string()
        };
        let e = points("{ name = \"a\", x = 0.5, y = 0.1 }, { name = \"b\", x = 0.5, y = -1.0 }");
        assert!(
            e.contains("probes.points[1].y = -1: must lie inside"),
            "{e}"
        );
        let e = points("{ name = \"a\", x = 1.4, y = 0.1 }");
        assert!(
            e.contains("probes.points[0].x = 1.4: must lie farther"),
            "{e}"
        );
        let e = read_case(&write(&format!(
            "{CASE}[fluid.participant]\nmotion_radius = 2.0\n"
        )))
        .unwrap_err()
        .to_string();
        assert!(e.contains("fluid.participant.motion_radius = 2"), "{e}");
        let e = read_case(&write(
            &CASE.replace("[fluid.tank.ice]", "[fluid.tank.icee]"),
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("icee"), "{e}");
        let e = read_case(&write(&CASE.replace(
            "band_half_height = 0.02\n",
            "band_half_height = 0.02\ntime_scheme = \"backward\"\n",
        )))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("fluid.tank.time_scheme = \"backward\": the coupled tank's mesh moves"),
            "{e}"
        );
    }
}
