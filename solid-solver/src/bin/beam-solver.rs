//! `beam-solver`: the geometrically exact beam ([`solid_solver::beam`]) as the solid of a
//! coupled run (`coupling.solid = "beam-solver"`, section `[beam]`), and its verification.
//!
//! * `beam-solver couple CASE_DIR --out RUN_DIR` (alias `participate`): started by `fsi run`
//!   with `FSI_RUN_ID` set; writes `points.csv`, `energy.csv`, `solid_*.vtu`, `solid.pvd`.
//! * `beam-solver verify --out FILE [--quick]`: frequencies and cantilevers against closed
//!   forms and the continuum solid (`./fsi verify beam`); exits non-zero if an entry fails.
use clap::{Parser, Subcommand};
use ipc_schema::participant::{self, Participant, Window};
use ipc_schema::{BoxError, InterfaceGeometry, Role};
use solid_solver::beam::output::{Output, OutputState};
use solid_solver::beam::{Beam, BeamConfig, State};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The error of a history write before `initialize` or a resume.
const NOT_OPEN: &str = "the history files are not open (no initialize or resume)";

/// Geometrically exact (Reissner) beam solid for the floating ice sheet.
#[derive(Parser)]
#[command(name = "beam-solver", version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Take part in a coupled run as the solid (started by `fsi run`, which sets the run id).
    #[command(alias = "participate")]
    Couple {
        /// Case folder holding case.toml (its [beam] section).
        case_dir: PathBuf,
        /// Run folder: points.csv, energy.csv, solid_*.vtu, solid.pvd.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the verification cases and write a JSON list of entries.
    Verify {
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
        /// A coarser continuum solid for the large-rotation comparison.
        #[arg(long)]
        quick: bool,
    },
}

fn run(cli: Cli) -> Result<(), BoxError> {
    faer::set_global_parallelism(faer::Par::Seq);
    match cli.command {
        Cmd::Couple { case_dir, out } => {
            let cfg = solid_solver::beam::config::read_case(&case_dir)?;
            let link = ipc_schema::Link::from_env()?;
            let mut p = BeamParticipant::new(cfg, &out)?;
            participant::run(&mut p, &link)?;
        }
        Cmd::Verify { out, quick } => {
            use solid_solver::beam::verify::{Sizes, run_all};
            let sizes = if quick { Sizes::quick() } else { Sizes::full() };
            let report = run_all(&out, sizes)?;
            print!("{}", ipc_schema::report::listing(report.entries()));
            // a failing entry: the table of failures, then a non-zero exit
            let verdict = report.finish();
            eprint!("{verdict}");
            verdict.into_result()?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("beam-solver: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The beam as a coupled-run participant: input = nodal forces at the outline points (2 per
/// point), output = `[d | v]` at the outline points (2 + 2 per point), as `solid-solver`.
/// The first window starts in equilibrium with its interface forces.
struct BeamParticipant {
    beam: Beam,
    geometry: InterfaceGeometry,
    checkpoint: State,
    /// The run folder, and its writers once `initialize` created them (or a resume
    /// reopened them).
    out: PathBuf,
    output: Option<Output>,
    vtk_interval: f64,
    next_vtk: f64,
}

/// What a restart checkpoint holds of the participant.
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedState {
    state: State,
    next_vtk: f64,
    output: OutputState,
}

impl BeamParticipant {
    fn new(cfg: BeamConfig, out: &Path) -> Result<Self, BoxError> {
        let vtk_interval = cfg.vtk_interval;
        let mut beam = Beam::new(cfg)?;
        beam.verbose = true;
        let geometry = beam.interface().clone();
        geometry.validate()?;
        Ok(BeamParticipant {
            checkpoint: beam.save_state(),
            beam,
            geometry,
            out: out.to_path_buf(),
            output: None,
            vtk_interval,
            next_vtk: vtk_interval,
        })
    }

    fn files(&mut self) -> Result<&mut Output, BoxError> {
        Ok(self.output.as_mut().ok_or(NOT_OPEN)?)
    }

    fn write_interface(&self, out: &mut [f64]) {
        let d = self.beam.interface_displacement();
        let v = self.beam.interface_velocity();
        let n = d.len();
        out[..n].copy_from_slice(&d);
        out[n..2 * n].copy_from_slice(&v);
    }
}

impl Participant for BeamParticipant {
    fn role(&self) -> Role {
        Role::Solid
    }
    fn name(&self) -> String {
        "beam-solver".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.geometry.clone()
    }
    fn initialize(&mut self, window: &Window, output: &mut [f64]) -> Result<(), BoxError> {
        tracing::info!(
            elements = self.beam.config().elements,
            dofs = self.beam.n_dofs(),
            interface_points = self.geometry.points.len(),
            dt = window.dt,
            "beam participant ready"
        );
        let s = self.beam.save_state();
        let files = self.output.insert(Output::create(&self.out, &self.beam)?);
        files.history(&mut self.beam, &s)?;
        files.vtk(&self.beam, &s)?;
        self.write_interface(output);
        Ok(())
    }
    fn save_state(&mut self, _window: &Window) -> Result<Vec<u8>, BoxError> {
        let saved = SavedState {
            state: self.beam.save_state(),
            next_vtk: self.next_vtk,
            output: self.files()?.save_state()?,
        };
        ipc_schema::checkpoint::encode(&saved)
    }
    fn load_state(&mut self, window: &Window, state: &[u8]) -> Result<(), BoxError> {
        let saved: SavedState =
            ipc_schema::checkpoint::decode(state, |s: &SavedState| s.state.time, window)?;
        self.beam.restore_state(&saved.state)?;
        self.checkpoint = saved.state;
        self.next_vtk = saved.next_vtk;
        self.output = Some(Output::resume(&self.out, saved.output)?);
        tracing::info!(
            time = window.time,
            step = window.step,
            "beam participant resumed"
        );
        Ok(())
    }
    fn write_checkpoint(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.checkpoint = self.beam.save_state();
        Ok(())
    }
    fn restore_checkpoint(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.beam.restore_state(&self.checkpoint)?;
        Ok(())
    }
    fn solve(
        &mut self,
        window: &Window,
        input: &[f64],
        output: &mut [f64],
    ) -> Result<(), BoxError> {
        let t = self.beam.state().time;
        if !window.starts_at(t) {
            tracing::warn!(
                "beam time {t} differs from the window start {}",
                window.time
            );
        }
        self.beam.set_interface_nodal_forces(input)?;
        if window.step == 0 {
            self.beam.reset_acceleration()?;
        }
        let rep = self.beam.solve_step(window.dt)?;
        tracing::debug!(
            step = window.step,
            iteration = window.iteration,
            newton = rep.iterations,
            failed_solves = rep.failed_solves,
            "beam solve"
        );
        self.write_interface(output);
        Ok(())
    }
    fn advance(&mut self, _window: &Window) -> Result<(), BoxError> {
        if !self.beam.advance() {
            return Err("advance without a solved time window".into());
        }
        let s = self.beam.save_state();
        let files = self.output.as_mut().ok_or(NOT_OPEN)?;
        files.history(&mut self.beam, &s)?;
        if self.vtk_interval > 0.0 && s.time >= self.next_vtk * (1.0 - 1e-9) {
            files.vtk(&self.beam, &s)?;
            while self.next_vtk <= s.time * (1.0 + 1e-9) {
                self.next_vtk += self.vtk_interval;
            }
        }
        Ok(())
    }
    fn finalize(&mut self) -> Result<(), BoxError> {
        let s = self.beam.save_state();
        if let Some(files) = &mut self.output {
            files.vtk(&self.beam, &s)?;
        }
        Ok(())
    }
}
