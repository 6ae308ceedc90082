//! `solid-solver`: standalone runs, verification, benchmark, and the solid participant of a
//! coupled run (paper section 2.4).
use clap::{Parser, Subcommand};
use ipc_schema::participant::{self, Participant, Window};
use ipc_schema::{InterfaceGeometry, Role};
use solid_solver::output::{Output, OutputState};
use solid_solver::{Solid, State};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The error of a history write before `initialize` or a resume.
const NOT_OPEN: &str = "the history files are not open (no initialize or resume)";

/// St. Venant-Kirchhoff total-Lagrangian solid solver for the floating ice sheet.
#[derive(Parser)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a case folder standalone under its prescribed loads ([solid] of CASE_DIR/case.toml).
    Run {
        /// Folder holding case.toml.
        case_dir: PathBuf,
        /// Output folder (default results/solid/<case folder name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the verification cases and write a JSON list of entries.
    Verify {
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
        /// Coarser meshes and a shorter CSM3 (a minute instead of several).
        #[arg(long)]
        quick: bool,
        /// Folder of the case files (holds verify/csm1, verify/csm3).
        #[arg(long)]
        cases: Option<PathBuf>,
    },
    /// Take part in a coupled run as the solid (started by `fsi run`, which sets the run id).
    #[command(alias = "participate")]
    Couple {
        /// Case folder holding case.toml (its [solid] section).
        case_dir: PathBuf,
        /// Run folder: points.csv, energy.csv, solid_*.vtu, solid.pvd.
        #[arg(long)]
        out: PathBuf,
    },
    /// Time one implicit step of the 100 x 4 ice mesh and write a JSON object.
    Bench {
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
        /// Steps run before timing (to reach a deformed, moving state).
        #[arg(long, default_value_t = 200)]
        warmup: usize,
        /// Timed steps.
        #[arg(long, default_value_t = 200)]
        steps: usize,
    },
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

fn run(cli: Cli) -> Result<(), BoxError> {
    // Two cores shared by everyone: the sparse factorizations run sequentially.
    faer::set_global_parallelism(faer::Par::Seq);
    match cli.command {
        Cmd::Run { case_dir, out } => {
            let out = out.unwrap_or_else(|| {
                let name = case_dir
                    .file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_else(|| "case".into());
                PathBuf::from("results/solid").join(name)
            });
            let s = solid_solver::run::run_case(&case_dir, &out)?;
            tracing::info!(
                "finished: {} steps, {} Newton iterations, t = {:.6e}; wrote {}",
                s.steps,
                s.newton_iterations,
                s.time,
                s.out.display()
            );
        }
        Cmd::Verify { out, quick, cases } => {
            let sizes = if quick {
                solid_solver::verify::Sizes::quick()
            } else {
                solid_solver::verify::Sizes::full()
            };
            let cases = cases.unwrap_or_else(solid_solver::verify::default_cases_dir);
            let report = solid_solver::verify::run_all(&out, &cases, sizes)?;
            print!("{}", ipc_schema::report::listing(report.entries()));
            // a failing entry: the table of failures, then a non-zero exit
            let verdict = report.finish();
            eprint!("{verdict}");
            verdict.into_result()?;
        }
        Cmd::Couple { case_dir, out } => {
            let cfg = solid_solver::run::read_case(&case_dir)?;
            let link = ipc_schema::Link::from_env()?;
            let mut p = SolidParticipant::new(cfg, &out)?;
            participant::run(&mut p, &link)?;
        }
        Cmd::Bench { out, warmup, steps } => {
            use solid_solver::config::Tangent;
            // Full Newton (the default), then the modified-Newton option.
            let full = solid_solver::bench::run(warmup, steps, Tangent::EveryIteration)?;
            let modified = solid_solver::bench::run(warmup, steps, Tangent::FirstIteration)?;
            for (what, r) in [("every_iteration", &full), ("first_iteration", &modified)] {
                println!(
                    "solid bench (tangent = {what}): {} DOFs, step_ms median {:.3} (min {:.3}, \
                     max {:.3}), CPU per step median {:.3} ms (min {:.3}), Newton iterations \
                     {:.2} per step (max {})",
                    r.dofs,
                    r.step_ms_median,
                    r.step_ms_min,
                    r.step_ms_max,
                    r.step_cpu_ms_median,
                    r.step_cpu_ms_min,
                    r.newton_iterations,
                    r.newton_iterations_max
                );
            }
            let mut json = serde_json::to_value(&full)?;
            if let Some(obj) = json.as_object_mut() {
                obj.insert(
                    "tangent".into(),
                    "every_iteration (full Newton, the default)".into(),
                );
                obj.insert(
                    "tangent_first_iteration".into(),
                    serde_json::to_value(&modified)?,
                );
            }
            ipc_schema::report::write_json(&out, &json)?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("solid-solver: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The solid as a coupled-run participant: input = nodal forces at the interface nodes
/// (2 per node), output = `[d | v]` at the interface nodes (2 + 2 per node).
///
/// The first time window starts in equilibrium with its interface forces: its start-of-step
/// acceleration is recomputed from them (a sheet floating at rest does not start by falling).
struct SolidParticipant {
    solid: Solid,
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

impl SolidParticipant {
    fn new(cfg: solid_solver::SolidConfig, out: &Path) -> Result<Self, BoxError> {
        let vtk_interval = cfg.vtk_interval;
        let mut solid = Solid::new(cfg)?;
        // Newton residuals and updates of every solve in solid.log.
        solid.verbose = true;
        let geometry = solid.interface().clone();
        geometry.validate()?;
        Ok(SolidParticipant {
            checkpoint: solid.save_state(),
            solid,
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
        let d = self.solid.interface_displacement();
        let v = self.solid.interface_velocity();
        let n = d.len();
        out[..n].copy_from_slice(&d);
        out[n..2 * n].copy_from_slice(&v);
    }
}

impl Participant for SolidParticipant {
    fn role(&self) -> Role {
        Role::Solid
    }
    fn name(&self) -> String {
        "solid-solver".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.geometry.clone()
    }
    fn initialize(&mut self, window: &Window, output: &mut [f64]) -> Result<(), BoxError> {
        tracing::info!(
            nodes = self.solid.mesh().n_nodes(),
            dofs = self.solid.n_dofs(),
            interface_points = self.geometry.points.len(),
            dt = window.dt,
            "solid participant ready"
        );
        let s = self.solid.save_state();
        let files = self.output.insert(Output::create(&self.out, &self.solid)?);
        files.history(&mut self.solid, &s)?;
        files.vtk(&self.solid, &s)?;
        self.write_interface(output);
        Ok(())
    }
    fn save_state(&mut self, _window: &Window) -> Result<Vec<u8>, BoxError> {
        let saved = SavedState {
            state: self.solid.save_state(),
            next_vtk: self.next_vtk,
            output: self.files()?.save_state()?,
        };
        ipc_schema::checkpoint::encode(&saved)
    }
    fn load_state(&mut self, window: &Window, state: &[u8]) -> Result<(), BoxError> {
        let saved: SavedState =
            ipc_schema::checkpoint::decode(state, |s: &SavedState| s.state.time, window)?;
        self.solid.restore_state(&saved.state)?;
        self.checkpoint = saved.state;
        self.next_vtk = saved.next_vtk;
        self.output = Some(Output::resume(&self.out, saved.output)?);
        tracing::info!(
            time = window.time,
            step = window.step,
            "solid participant resumed"
        );
        Ok(())
    }
    fn write_checkpoint(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.checkpoint = self.solid.save_state();
        Ok(())
    }
    fn restore_checkpoint(&mut self, _window: &Window) -> Result<(), BoxError> {
        self.solid.restore_state(&self.checkpoint)?;
        Ok(())
    }
    fn solve(
        &mut self,
        window: &Window,
        input: &[f64],
        output: &mut [f64],
    ) -> Result<(), BoxError> {
        let t = self.solid.state().time;
        if !window.starts_at(t) {
            tracing::warn!(
                "solid time {t} differs from the window start {}",
                window.time
            );
        }
        self.solid.set_interface_nodal_forces(input)?;
        if window.step == 0 {
            self.solid.reset_acceleration()?;
        }
        let rep = self.solid.solve_step(window.dt)?;
        tracing::debug!(
            step = window.step,
            iteration = window.iteration,
            newton = rep.iterations,
            failed_solves = rep.failed_solves,
            "solid solve"
        );
        self.write_interface(output);
        Ok(())
    }
    fn advance(&mut self, _window: &Window) -> Result<(), BoxError> {
        if !self.solid.advance() {
            return Err("advance without a solved time window".into());
        }
        let s = self.solid.save_state();
        let files = self.output.as_mut().ok_or(NOT_OPEN)?;
        files.history(&mut self.solid, &s)?;
        if self.vtk_interval > 0.0 && s.time >= self.next_vtk * (1.0 - 1e-9) {
            files.vtk(&self.solid, &s)?;
            while self.next_vtk <= s.time * (1.0 + 1e-9) {
                self.next_vtk += self.vtk_interval;
            }
        }
        Ok(())
    }
    fn finalize(&mut self) -> Result<(), BoxError> {
        let s = self.solid.save_state();
        if let Some(files) = &mut self.output {
            files.vtk(&self.solid, &s)?;
        }
        Ok(())
    }
}
