//! The fluid participant of the Turek–Hron FSI cases (`fluid-solver couple CASE --out RUN`
//! on a case with `[fluid.channel]`): the benchmark channel of
//! [`crate::channel`] whose `flag` patch is the coupling interface.
//!
//! Each coupling iteration receives the displacement and velocity of the flag's points,
//! moves the mesh (the same inverse-distance motion as the ice cases, blended to zero at
//! `fluid.participant.motion_radius` from the flag; the cylinder, the walls, the inlet and
//! the outlet stay fixed), sets the ramped parabolic inflow of the window's end time, solves
//! one step of size `window.dt` from the saved start of the window and returns the force of
//! the fluid (pressure + viscous, N per m depth) on each flag face.
//!
//! ```toml
//! [fluid.channel]          # level, mean_velocity, density, viscosity, ramp_time and the
//! level = 2                # numerics: see config/channel.rs (dt and end_time are the
//! mean_velocity = 2.0      # coupler's: [coupling] dt and end_time)
//! ramp_time = 2.0
//! [fluid.participant]      # optional
//! motion_radius = 0.15     # m: the mesh moves within this distance of the flag; > 0 and
//!                          # below the flag's distance to the walls (0.19 m) (default 0.15)
//! vtk_interval = 0.05      # s between VTK outputs (fluid_<k>.vtu + fluid.pvd); 0: none
//! interface_velocity = "mesh" # the flag's no-slip velocity: "solid" (default) or "mesh",
//!                          # as coupling/participant.rs documents
//! ```
//!
//! Outputs in the run folder, every committed step, flushed row by row: `forces.csv`
//! (`time,drag,lift,flag_drag,flag_lift`: the benchmark's forces on cylinder + flag, and the
//! flag's part, N per m, as the standalone channel run writes its first three columns) and
//! `fluid_steps.csv` (`time,courant,pressure_iterations,flux_correction_iterations,
//! failed_solves,max_non_orthogonality_deg,min_volume`: the moved mesh's worst
//! non-orthogonality in degrees and smallest cell area in m², checked every step).

use crate::config::channel::ChannelConfig;
use crate::coupling::core::Core;
use crate::coupling::interface::FluidInterface;
use crate::coupling::participant::ParticipantConfig;
use crate::mesh::cylinder_flag::CylinderFlag;
use ipc_schema::case::{CaseError, require};
use ipc_schema::participant::{Participant, Window};
use ipc_schema::{BoxError, InterfaceGeometry, Role};
use serde::Deserialize;
use std::io::Write;
use std::path::Path;

/// The interface patch of the channel: the flag's top, bottom and tip.
pub const FLAG_PATCH: &str = "flag";
/// Default radius of the mesh motion around the flag (m).
pub const DEFAULT_MOTION_RADIUS: f64 = 0.15;

/// `[fluid]` of a coupled channel case.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CoupledChannelToml {
    channel: ChannelConfig,
    #[serde(default)]
    participant: ParticipantConfig,
}

/// Everything the channel participant reads from a case file.
#[derive(Debug, Clone)]
pub struct ChannelCase {
    /// `[fluid.channel]`.
    pub channel: ChannelConfig,
    /// `[fluid.participant]`.
    pub participant: ParticipantConfig,
    /// Interior mesh-motion radius (m), resolved from the default.
    pub motion_radius: f64,
}

/// Whether the case text has `[fluid.channel]` (a Turek–Hron case) rather than a tank.
/// A case that does not read is not a channel case (the tank's reader reports its errors).
pub fn is_channel_case(text: &str) -> bool {
    #[derive(Deserialize)]
    struct Fluid {
        channel: Option<serde::de::IgnoredAny>,
    }
    matches!(
        ipc_schema::case::section::<Fluid>(text, "fluid", Path::new("case.toml")),
        Ok(Some(Fluid { channel: Some(_) }))
    )
}

/// Reads and validates the fluid's sections of a coupled channel case.
pub fn read_case(path: &Path, text: &str) -> Result<ChannelCase, CaseError> {
    let f: CoupledChannelToml = ipc_schema::case::required_section(text, "fluid", path)?;
    let in_file = |e: CaseError| e.in_file(path);
    // the tank's sections mean nothing in the channel: refused rather than ignored
    for name in ["waves", "probes"] {
        if ipc_schema::case::section::<serde::de::IgnoredAny>(text, name, path)?.is_some() {
            return Err(CaseError::invalid(
                name,
                "(given)",
                "is the wave tank's section; a [fluid.channel] case has no waves or probes \
                 (the channel's forces go to forces.csv, the flag's points are [[solid.probe]])",
            )
            .in_file(path));
        }
    }
    f.channel.validate().map_err(in_file)?;
    let geometry = CylinderFlag::benchmark(f.channel.level);
    // the flag's distance to the walls: the motion must fade out before them
    let gap = (geometry.centre[1] - 0.5 * geometry.flag_thickness)
        .min(geometry.height - geometry.centre[1] - 0.5 * geometry.flag_thickness);
    let radius = f.participant.motion_radius.unwrap_or(DEFAULT_MOTION_RADIUS);
    require(
        radius.is_finite() && radius > 0.0 && radius < gap,
        "fluid.participant.motion_radius",
        radius,
        &format!("must be > 0 and below the flag's distance to the channel walls ({gap} m)"),
    )
    .map_err(in_file)?;
    require(
        f.participant.vtk_interval.is_finite() && f.participant.vtk_interval >= 0.0,
        "fluid.participant.vtk_interval",
        f.participant.vtk_interval,
        "must be >= 0 (s; 0 = no VTK output)",
    )
    .map_err(in_file)?;
    Ok(ChannelCase {
        channel: f.channel,
        participant: f.participant,
        motion_radius: radius,
    })
}

/// The history files of the channel participant.
const HISTORIES: [&str; 2] = ["forces.csv", "fluid_steps.csv"];
const FORCES: usize = 0;
const STEPS: usize = 1;

/// The fluid participant of a Turek–Hron FSI run.
pub struct ChannelParticipant {
    core: Core,
    cfg: ChannelConfig,
    channel: CylinderFlag,
}

impl ChannelParticipant {
    /// Builds the channel's solver and its flag interface.
    pub fn new(case: &ChannelCase, out: &Path) -> Result<Self, BoxError> {
        let (solver, channel) = crate::channel::solver(&case.channel)?;
        let mut fp = FluidInterface::new(solver, &[FLAG_PATCH], case.motion_radius);
        fp.set_wall_velocity(case.participant.interface_velocity);
        Ok(ChannelParticipant {
            core: Core::new(fp, out, &HISTORIES, case.participant.vtk_interval)?,
            cfg: case.channel.clone(),
            channel,
        })
    }

    fn headers() -> [&'static str; 2] {
        [
            "time,drag,lift,flag_drag,flag_lift",
            "time,courant,pressure_iterations,flux_correction_iterations,failed_solves,\
             max_non_orthogonality_deg,min_volume",
        ]
    }

    fn write_histories(&mut self) -> std::io::Result<()> {
        self.core.check_files()?;
        let s = &self.core.fp.solver;
        let t = s.state.time;
        let files = &mut self.core.files;
        let [drag, lift] = crate::channel::drag_lift(s);
        let flag = s.patch_force(FLAG_PATCH);
        writeln!(
            files[FORCES],
            "{t:.9e},{drag:.9e},{lift:.9e},{:.9e},{:.9e}",
            flag.pressure[0] + flag.viscous[0],
            flag.pressure[1] + flag.viscous[1]
        )?;
        files[FORCES].flush()?;
        if let Some(r) = self.core.fp.last_report() {
            let q = s.mesh.quality();
            writeln!(
                files[STEPS],
                "{t:.9e},{:.4e},{},{},{},{:.4},{:.6e}",
                r.courant,
                r.pressure_iterations,
                r.flux_correction_iterations,
                r.failed_solves,
                q.max_non_orthogonality_deg,
                q.min_volume
            )?;
            files[STEPS].flush()?;
        }
        self.core.write_vtk_if_due()?;
        Ok(())
    }
}

impl Participant for ChannelParticipant {
    fn role(&self) -> Role {
        Role::Fluid
    }
    fn name(&self) -> String {
        "fluid-solver (Turek-Hron channel)".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.core.geometry.clone()
    }
    fn initialize(&mut self, window: &Window, _output: &mut [f64]) -> Result<(), BoxError> {
        let c = &self.core;
        let q = c.fp.solver.mesh.quality();
        tracing::info!(
            level = self.cfg.level,
            cells = q.cells,
            max_non_orthogonality_deg = q.max_non_orthogonality_deg,
            interface_points = c.geometry.points.len(),
            interface_faces = c.geometry.segments.len(),
            dt = window.dt,
            out = %c.out.display(),
            "channel participant ready"
        );
        self.core.create_files(Self::headers())?;
        self.write_histories()?;
        Ok(())
    }
    fn save_state(&mut self, _window: &Window) -> Result<Vec<u8>, BoxError> {
        self.core.save_state()
    }
    fn load_state(&mut self, window: &Window, state: &[u8]) -> Result<(), BoxError> {
        self.core.load_state(window, state)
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
        let fp = &mut self.core.fp;
        let u_in = crate::channel::inflow(
            &fp.solver.mesh,
            &self.channel,
            &self.cfg,
            window.time + window.dt,
        );
        fp.solver.set_wall_velocity("inlet", &u_in);
        let r = fp.solve_step(window.dt)?;
        if r.courant.is_nan() || r.courant > 10.0 {
            return Err(format!(
                "the Courant number of the solved flux is {:.3e} with a window of {} s: the \
                 run diverged (or the window is far too large)",
                r.courant, window.dt
            )
            .into());
        }
        output.copy_from_slice(&fp.interface_forces());
        self.core.solved();
        Ok(())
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
    use crate::config::channel::Benchmark;

    const CASE: &str = "[fluid.channel]\nlevel = 1\nmean_velocity = 0.2\n";

    #[test]
    fn channel_case_reads_and_its_errors_name_the_field() {
        assert!(is_channel_case(CASE));
        assert!(!is_channel_case("[fluid.tank]\nlength = 1.0\n"));
        let p = Path::new("case.toml");
        let ok = read_case(p, CASE).unwrap();
        assert_eq!(ok.motion_radius, DEFAULT_MOTION_RADIUS);
        let e = read_case(
            p,
            &format!("{CASE}[fluid.participant]\nmotion_radius = 0.3\n"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("fluid.participant.motion_radius = 0.3"), "{e}");
        let e = read_case(p, &CASE.replace("level = 1", "level = 0"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("fluid.channel.level = 0"), "{e}");
        let e = read_case(p, &format!("{CASE}[waves]\nheight = 0.1\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("waves") && e.contains("wave tank"), "{e}");
        // the benchmark is a choice of five, refused as the file is read
        let r = read_case(p, &format!("{CASE}reference = \"FSI3\"\n")).unwrap();
        assert_eq!(r.channel.reference, Some(Benchmark::Fsi3));
        let e = read_case(p, &format!("{CASE}reference = \"FSI2\"\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("FSI2") && e.contains("`CFD1`") && e.contains("`FSI3`"),
            "{e}"
        );
    }

    /// The flag's interface: its top, bottom and tip, every face's normal out of the fluid
    /// (into the flag); a flag held still receives the force that `forces.csv` reports.
    #[test]
    fn the_flag_is_the_interface_and_a_still_flag_feels_the_flow() {
        let case = read_case(Path::new("case.toml"), CASE).unwrap();
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let mut p = ChannelParticipant::new(&case, &dir).unwrap();
        let g = p.interface();
        let length: f64 = g
            .segments
            .iter()
            .map(|s| {
                let (a, b) = (g.points[s[0] as usize], g.points[s[1] as usize]);
                (b[0] - a[0]).hypot(b[1] - a[1])
            })
            .sum();
        let c = p.channel;
        let expect = 2.0 * (c.flag_end - c.flag_start()) + c.flag_thickness;
        assert!((length - expect).abs() < 1e-12, "{length} vs {expect}");
        for (s, n) in g.segments.iter().zip(&g.normals) {
            let a = g.points[s[0] as usize];
            let b = g.points[s[1] as usize];
            let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            // from the face, the flag's centre line lies along the normal
            let to_axis = if (mid[1] - c.centre[1]).abs() < 0.5 * c.flag_thickness - 1e-9 {
                [c.flag_end - 0.01 - mid[0], 0.0]
            } else {
                [0.0, c.centre[1] - mid[1]]
            };
            assert!(n[0] * to_axis[0] + n[1] * to_axis[1] > 0.0, "{mid:?} {n:?}");
        }
        let w = Window {
            step: 0,
            time: 0.0,
            dt: 0.01,
            iteration: 0,
        };
        let mut out = vec![0.0; 2 * g.segments.len()];
        p.initialize(&w, &mut out).unwrap();
        let input = vec![0.0; 4 * g.points.len()];
        for _ in 0..3 {
            p.solve(&w, &input, &mut out).unwrap();
        }
        // what the solid receives is the flag's force of forces.csv (the impulsive start's
        // pressure gradient pushes the flag's tip upstream: hundreds of N per m)
        let f: [f64; 2] = [0, 1].map(|d| out.chunks(2).map(|c| c[d]).sum());
        assert!(f[0].abs() > 1.0, "{f:?}");
        p.advance(&w).unwrap();
        let forces = std::fs::read_to_string(dir.join("forces.csv")).unwrap();
        assert_eq!(forces.lines().count(), 3, "{forces}");
        let row: Vec<f64> = forces
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        for d in 0..2 {
            assert!(
                (row[3 + d] - f[d]).abs() < 1e-9 * f[0].abs(),
                "{row:?} {f:?}"
            );
        }
    }
}
