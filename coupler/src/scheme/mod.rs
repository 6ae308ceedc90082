//! The coupled time loop: serial implicit Dirichlet–Neumann iterations (paper section 2.5).
//!
//! One coupling iteration k of time window n:
//!
//! ```text
//! x = [d | v] at the solid interface nodes            (predictor for k = 0)
//! fluid:  (d_f, v_f) = H x          -> face forces f    (consistent mapping)
//! solid:  F = Hᵀ f                  -> x̃ = [d | v]      (conservative mapping)
//! r = x̃ − x, ε = ‖r_d‖ / max(‖x̃_d‖, floor); converged if ε ≤ tolerance
//! otherwise x ← acceleration(x, x̃), restore both participants, repeat
//! ```
//!
//! The coupler owns all coupling state (acceleration history, predictor history). Both
//! participants get `write-checkpoint` before the first window, a restore with every
//! further iteration's solve (`flags::RESTORE`) and `advance` at a window's end, with the
//! next window's checkpoint folded in (`flags::CHECKPOINT`). Every window and every
//! iteration is written to the convergence history (`coupling_steps.csv`,
//! `coupling_iterations.csv`) with the wall time split into fluid, solid, numerics
//! (mapping, convergence measure, acceleration) and transport, a window's also with other
//! (the coupler's own time between requests) and the total ([`WallTimes`]).
//!
//! Restart checkpoints ([`crate::restart`]) are taken at a window's start, now and then,
//! at the end and before a stop asked for by a signal; a resumed loop starts from one
//! (`initialize` with `flags::RESUME`), its histories cut back to it. A participant's
//! non-finite output or residuals growing for [`DIVERGING_ITERATIONS`] iterations stop the
//! run, naming the window, iteration, participant and quantity.
//!
//! The files: the window loop and its errors here; `exchange.rs` the pipelined commands,
//! `history.rs` the history files, `timing.rs` the wall-time split and the summary.

mod exchange;
mod history;
mod timing;

pub use timing::{Summary, WallTimes};

use exchange::{Pending, send_solve, take_reply};
use history::{History, IterationRow, WindowRow};
use timing::{Legs, Side, us};

use crate::acceleration::Acceleration;
use crate::config::CouplingConfig;
use crate::convergence::displacement_part;
use crate::mapping::{InterfaceMaps, MappingError};
use crate::predictor::Predictor;
use crate::restart::{Checkpoints, CouplerState};
use ipc_schema::checkpoint::HistoryLengths;
use ipc_schema::participant::ParticipantLink;
use ipc_schema::{Command, TransportError, Window, flags, monotonic_ns};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why a coupled run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum CouplerError {
    /// A request or reply failed: a participant died, timed out, failed its callback or
    /// broke the protocol.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The two interfaces do not map onto each other (bad geometry, or they do not meet).
    #[error("interface mapping: {0}")]
    Mapping(#[from] MappingError),
    /// A history file or the summary could not be written.
    #[error("cannot write the convergence history {}: {source}", path.display())]
    Io {
        /// The file, or the run folder holding the history files.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A window did not converge in `coupling.max_iterations` iterations and
    /// `coupling.non_converged_fatal` is set.
    #[error(
        "time window {step} (t = {time:.6} s) did not converge in {iterations} iterations (relative residual {residual:.3e} > tolerance {tolerance:.1e}) and coupling.non_converged_fatal = true"
    )]
    NotConverged {
        /// The window (0-based).
        step: u64,
        /// Its start time, s.
        time: f64,
        /// Coupling iterations it took.
        iterations: u32,
        /// Relative displacement residual of the last iteration.
        residual: f64,
        /// `coupling.tolerance`.
        tolerance: f64,
    },
    /// The relative residual of an iteration is not finite.
    #[error(
        "the interface residual is not finite in time window {step}, iteration {iteration}: the coupling diverged"
    )]
    Diverged {
        /// The window (0-based).
        step: u64,
        /// The coupling iteration (0-based).
        iteration: u32,
    },
    /// A participant's reply holds a NaN or an infinite value.
    #[error(
        "{participant} returned a non-finite {quantity} (value {index}) in time window {step} (t = {time:.6} s), iteration {iteration}: the run diverged; its last checkpoint and every history are kept"
    )]
    NotFinite {
        /// The participant, as [`ParticipantLink::describe`] names it.
        participant: String,
        /// What the value is (`interface face force`, `interface displacement`, ...).
        quantity: &'static str,
        /// Index of the first non-finite value in the reply's payload.
        index: usize,
        /// The window (0-based).
        step: u64,
        /// Its start time, s.
        time: f64,
        /// The coupling iteration (0-based).
        iteration: u32,
    },
    /// The displacement residual norm grew in [`DIVERGING_ITERATIONS`] successive iterations
    /// to more than [`DIVERGED_GROWTH`] times the window's first.
    #[error(
        "the coupling iterations diverge in time window {step} (t = {time:.6} s): the interface displacement residual grew in each of the last {DIVERGING_ITERATIONS} iterations, to {residual:.3e} m in iteration {iteration}, more than {DIVERGED_GROWTH:.0e} times the first iteration's; its last checkpoint and every history are kept"
    )]
    Diverging {
        /// The window (0-based).
        step: u64,
        /// Its start time, s.
        time: f64,
        /// The coupling iteration (0-based) at which it stopped.
        iteration: u32,
        /// The displacement residual norm ‖x̃_d − x_d‖₂ then, m.
        residual: f64,
    },
    /// A window-level failure outside the iterations: no admissible next window size (a
    /// participant's limit below `min_dt`), or a checkpoint that does not fit this run.
    #[error("after time window {step}: {message}")]
    Window {
        /// The window (0-based): the one just finished, or the checkpoint's.
        step: u64,
        /// What is wrong.
        message: String,
    },
    /// A restart checkpoint could not be written or read.
    #[error("restart checkpoint: {0}")]
    Checkpoint(#[from] ipc_schema::checkpoint::CheckpointError),
    /// SIGINT or SIGTERM asked the run to stop; it stopped at a window's start, after a
    /// checkpoint if it writes them.
    #[error(
        "stopped by signal {signal} at the start of time window {step} (t = {time:.6} s){}",
        match checkpoint { Some(p) => format!("; checkpoint in {}", p.display()), None => String::new() }
    )]
    Interrupted {
        /// The signal number.
        signal: i32,
        /// The window that was not started (0-based).
        step: u64,
        /// Its start time, s.
        time: f64,
        /// The checkpoint folder written before the stop (`None`: the run writes none, or
        /// the signal came before this process had run a window).
        checkpoint: Option<PathBuf>,
    },
}

/// The coupling iterations of a window are taken as diverging when the residual norm grew
/// in this many successive iterations ...
pub const DIVERGING_ITERATIONS: usize = 5;
/// ... to more than this many times the window's first residual norm.
pub const DIVERGED_GROWTH: f64 = 1e3;

/// Both participants, for error handling: on any failure the survivors are told to stop.
pub struct Participants {
    /// The fluid participant's link (after the handshake).
    pub fluid: ParticipantLink,
    /// The solid participant's link (after the handshake).
    pub solid: ParticipantLink,
}

impl Participants {
    /// Tells both to stop (`abort` after a failure), ignoring the ones that are gone.
    pub fn stop_all(&mut self, window: &Window, abort: bool) {
        let wait = if abort {
            Duration::from_secs(2)
        } else {
            Duration::from_secs(30)
        };
        for p in [&mut self.fluid, &mut self.solid] {
            if p.is_alive()
                && let Err(e) = p.stop(window, abort, wait)
            {
                tracing::warn!("{}: stop not acknowledged: {e}", p.describe());
            }
        }
    }
}

/// Runs the coupled time loop to `config.end_time`, writing the history into `out`, with
/// restart checkpoints if `checkpoints` is given (and from its `resume` checkpoint if it
/// has one). On error the participants still alive are told to stop (abort) before it
/// returns; after a stop by a signal ([`CouplerError::Interrupted`]) they stop normally.
pub fn run(
    config: &CouplingConfig,
    parts: &mut Participants,
    out: &Path,
    checkpoints: Option<&mut Checkpoints>,
) -> Result<Summary, CouplerError> {
    let mut window = Window {
        step: 0,
        iteration: 0,
        time: 0.0,
        dt: config.dt,
    };
    let result = run_inner(config, parts, out, &mut window, checkpoints);
    match &result {
        Ok(_) | Err(CouplerError::Interrupted { .. }) => parts.stop_all(&window, false),
        Err(_) => parts.stop_all(&window, true),
    }
    result
}

/// Saves the restart checkpoint at the start of `window` (step, time, dt): both
/// participants' states (after the advance queued in `pending`), then the coupler's, then
/// the manifest. Returns the checkpoint's folder.
fn save_checkpoint(
    c: &Checkpoints,
    parts: &mut Participants,
    pending: &mut Pending,
    window: &Window,
    state: CouplerState,
    total: &mut WallTimes,
) -> Result<PathBuf, CouplerError> {
    let t0 = Instant::now();
    pending.send(parts, Command::SaveState, window, 0)?;
    let (busy, _) = pending.collect_fluid(parts)?;
    total.book(Side::Fluid, t0, 0.0, busy);
    pending.collect_solid(parts)?;
    let dir = c.dir(window.step);
    state.write(&dir)?;
    c.publish(window.step, window.time)?;
    tracing::info!(
        "checkpoint at the start of window {} (t = {:.6} s): {}",
        window.step,
        window.time,
        dir.display()
    );
    Ok(dir)
}

fn run_inner(
    config: &CouplingConfig,
    parts: &mut Participants,
    out: &Path,
    window: &mut Window,
    mut checkpoints: Option<&mut Checkpoints>,
) -> Result<Summary, CouplerError> {
    let (fg, sg) = (
        parts.fluid.geometry().clone(),
        parts.solid.geometry().clone(),
    );
    crate::mapping::check_interfaces_meet(&sg, &fg)?;
    let t = Instant::now();
    let maps = InterfaceMaps::build(
        &config.mapping,
        &sg.points,
        &sg.segments,
        &fg.points,
        &fg.segments,
    )?;
    tracing::info!(
        "mapping {:?}: {} solid nodes, {} fluid points, {} fluid faces ({:.1} ms)",
        config.mapping,
        sg.points.len(),
        fg.points.len(),
        fg.segments.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let resumed = match checkpoints.as_deref() {
        Some(c) => match &c.resume {
            Some(m) => Some(CouplerState::read(&m.folder(&c.root))?),
            None => None,
        },
        None => None,
    };
    let mut history = History::create(out, config, resumed.as_ref().map(|s| &s.files))?;
    let mut acc: Box<dyn Acceleration> = config.acceleration.build();
    let mut predictor = Predictor::new(config.predictor);
    let residual = config.residual();
    let ns = 2 * sg.points.len();
    let nf = 2 * fg.points.len();

    // fixed windows: config.windows() of config.dt, window n at n dt; adaptive: until
    // end_time, each window's size from the last one's (config.next_dt)
    let mut fixed_windows = config.min_dt().is_none().then(|| config.windows());
    // fixed windows: window n starts at base_time + (n - base_step) dt (after a resume with
    // other numerics, from the checkpoint's window)
    let (mut base_step, mut base_time) = (0u64, 0.0f64);
    let mut next_dt = config.dt;
    let mut next_time = 0.0;
    let (mut iterations_total, mut max_it, mut non_converged) = (0u64, 0u32, 0u64);
    let mut step = 0u64;
    let mut x: Vec<f64>;
    match resumed {
        None => {
            // Initialize: the solid's reply is the initial interface state x(0).
            x = parts
                .solid
                .request_watching(Command::Initialize, window, |_| {}, &mut parts.fluid)?
                .payload()
                .to_vec();
            parts
                .fluid
                .request_watching(Command::Initialize, window, |_| {}, &mut parts.solid)?;
            predictor.push_converged(0.0, &x);
        }
        Some(s) => {
            if s.x.len() != 4 * sg.points.len() {
                return Err(CouplerError::Window {
                    step: s.step,
                    message: format!(
                        "the checkpoint holds {} interface values, this run {}",
                        s.x.len(),
                        4 * sg.points.len()
                    ),
                });
            }
            let changed = checkpoints.as_deref().is_some_and(|c| c.numerics_changed());
            let same_acceleration = s.acceleration == acc.name()
                && s.acceleration_config == format!("{:?}", config.acceleration);
            if same_acceleration {
                acc.load_state(&s.acceleration_state)
                    .map_err(|e| CouplerError::Window {
                        step: s.step,
                        message: format!("acceleration state of the checkpoint: {e}"),
                    })?;
            } else {
                tracing::warn!(
                    "the acceleration differs from the checkpoint's ({}): it starts afresh",
                    s.acceleration
                );
            }
            (step, next_time, next_dt) = (s.step, s.time, s.dt);
            // (a checkpoint may hold a window cut to the end of its run)
            if next_dt < config.min_dt().unwrap_or(0.0) {
                next_dt = config.dt;
            }
            (iterations_total, max_it, non_converged) = (
                s.iterations,
                s.max_iterations_in_a_window,
                s.non_converged_windows,
            );
            x = s.x;
            predictor = s.predictor;
            if changed {
                tracing::warn!(
                    "the coupling numerics differ from the checkpoint's run: windows of \
                     coupling.dt and the predictor start afresh at t = {} s, and the run does \
                     not repeat the one it resumes",
                    s.time
                );
                next_dt = config.dt;
                if next_dt != s.dt {
                    acc.window_size_changed(next_dt / s.dt);
                }
                (base_step, base_time) = (s.step, s.time);
                fixed_windows = fixed_windows.map(|_| {
                    let n = ((config.end_time - s.time) / config.dt - 1e-3).ceil();
                    s.step
                        + if n.is_finite() && n > 0.0 {
                            n as u64
                        } else {
                            0
                        }
                });
                predictor = Predictor::new(config.predictor);
                predictor.push_converged(s.time, &x);
            }
            *window = Window {
                step,
                iteration: 0,
                time: next_time,
                dt: next_dt,
            };
            let mut both = Pending::default();
            let any = checkpoints.as_deref().is_some_and(|c| c.any_build);
            let bits = flags::RESUME | if any { flags::ANY_BUILD } else { 0 };
            both.send(parts, Command::Initialize, window, bits)?;
            both.collect_fluid(parts)?;
            both.collect_solid(parts)?;
            tracing::info!(
                "resumed at the start of window {step} (t = {next_time:.6} s, dt = {next_dt} s)"
            );
        }
    }
    let first_step = step;
    history.windows = fixed_windows;
    let mut total = WallTimes::default();
    let loop_start = Instant::now();
    history.loop_start = loop_start;
    history.start = (step, next_time);
    let mut face_forces = vec![0.0; parts.fluid.output_len()];
    let mut x_tilde = vec![0.0; 4 * sg.points.len()];
    let mut pending = Pending::default();
    let mut more = match fixed_windows {
        Some(n) => step < n,
        None => config.end_time - next_time > 1e-9 * next_dt,
    };
    let mut end_time = next_time;
    // the state to save at the start of the window `step`
    let snapshot = |step: u64,
                    time: f64,
                    dt: f64,
                    x: &[f64],
                    predictor: &Predictor,
                    acc: &dyn Acceleration,
                    totals: (u64, u32, u64),
                    files: HistoryLengths| CouplerState {
        step,
        time,
        dt,
        x: x.to_vec(),
        predictor: predictor.clone(),
        acceleration: acc.name().to_string(),
        acceleration_config: format!("{:?}", config.acceleration),
        acceleration_state: acc.save_state(),
        iterations: totals.0,
        max_iterations_in_a_window: totals.1,
        non_converged_windows: totals.2,
        files,
    };
    while more {
        let (time, dt) = match fixed_windows {
            Some(_) if base_step == 0 => (step as f64 * config.dt, config.dt),
            Some(_) => (base_time + (step - base_step) as f64 * config.dt, config.dt),
            None => (next_time, next_dt),
        };
        *window = Window {
            step,
            iteration: 0,
            time,
            dt,
        };
        // A restart checkpoint at the window's start: now and then, and before a stop.
        let signal = crate::restart::stop_requested();
        if let Some(c) = checkpoints.as_deref_mut()
            && step > first_step
            && (signal.is_some() || c.due(time, dt))
        {
            let files = history.lengths()?;
            let state = snapshot(
                step,
                time,
                dt,
                &x,
                &predictor,
                acc.as_ref(),
                (iterations_total, max_it, non_converged),
                files,
            );
            let dir = save_checkpoint(c, parts, &mut pending, window, state, &mut total)?;
            c.schedule_after(time);
            if let Some(signal) = signal {
                return Err(CouplerError::Interrupted {
                    signal,
                    step,
                    time,
                    checkpoint: Some(dir),
                });
            }
        }
        if let Some(signal) = signal {
            history.write_kept()?;
            return Err(CouplerError::Interrupted {
                signal,
                step,
                time,
                checkpoint: None,
            });
        }
        let window_start = Instant::now();
        let mut step_wall = WallTimes::default();
        // Later windows' checkpoints come with the previous advance.
        if step == first_step {
            pending.send(parts, Command::WriteCheckpoint, window, 0)?;
        }
        if let Some(p) = predictor.predict(time + dt) {
            x = p;
        }
        let mut converged;
        let mut last_relative;
        let (mut grown, mut first_norm, mut last_norm) = (0usize, 0.0f64, 0.0f64);
        // the participants' stable sizes of the next window, from the last iteration's replies
        let (mut fluid_max_dt, mut solid_max_dt): (f64, f64);
        let mut k = 0u32;
        loop {
            window.iteration = k;
            let mut it = WallTimes::default();
            let mut legs = Legs::default();
            let t0 = Instant::now();
            let start_ns = monotonic_ns();
            // After the first iteration both restore their checkpoint first.
            let restore = if k > 0 { flags::RESTORE } else { 0 };
            // 1–2: x -> fluid points, written straight into the fluid's shared-memory sample,
            // queued behind the previous advance and checkpoint (first iteration).
            let sent = send_solve(&mut parts.fluid, window, restore, |buf| {
                let (d, v) = x.split_at(ns);
                let (bd, bv) = buf.split_at_mut(nf);
                maps.motion()
                    .map_consistent_into(d, bd)
                    .and_then(|_| maps.motion().map_consistent_into(v, bv))
            })?;
            // While the fluid solves: the history of the iterations before.
            history.write_kept()?;
            let prev_sent_ns = pending.fluid_sent_ns;
            let (busy_before, prev) = pending.collect_fluid(parts)?;
            let (h, taken) = take_reply(
                &mut parts.fluid,
                &mut parts.solid,
                sent.seq,
                &mut face_forces,
                |_| "interface face force",
                window,
            )?;
            fluid_max_dt = h.max_dt;
            it.book(Side::Fluid, t0, sent.map_time, busy_before + h.busy_s);
            legs.record(
                Side::Fluid,
                (start_ns, sent.sent_ns),
                sent.map_time,
                (&h, taken),
                prev.as_ref(),
            );
            if let Some(p) = &prev {
                legs.f_prev_wake = us(p.received_ns, prev_sent_ns);
                legs.f_prev = us(p.sent_ns, p.received_ns) - p.busy_s * 1e6;
            }

            // 3–4: face forces -> nodal forces (Hᵀ), straight into the solid's sample. The
            // solid's advance and checkpoint ran during the fluid's solve: their time is not
            // on the critical path and not booked.
            let t0 = Instant::now();
            let start_ns = monotonic_ns();
            pending.collect_solid(parts)?;
            let sent = send_solve(&mut parts.solid, window, restore, |buf| {
                maps.forces().map_conservative_into(&face_forces, buf)
            })?;
            let (h, taken) = take_reply(
                &mut parts.solid,
                &mut parts.fluid,
                sent.seq,
                &mut x_tilde,
                |index| {
                    if index < ns {
                        "interface displacement"
                    } else {
                        "interface velocity"
                    }
                },
                window,
            )?;
            solid_max_dt = h.max_dt;
            it.book(Side::Solid, t0, sent.map_time, h.busy_s);
            legs.record(
                Side::Solid,
                (start_ns, sent.sent_ns),
                sent.map_time,
                (&h, taken),
                None,
            );

            // 5: residual on the displacement part, then acceleration.
            let t0 = Instant::now();
            let check = residual.check(displacement_part(&x), displacement_part(&x_tilde));
            if !check.relative.is_finite() {
                return Err(CouplerError::Diverged { step, iteration: k });
            }
            // growing residuals (the norm: the relative residual stays near 1 when x̃ grows
            // with the residual)
            let norm = check.residual_norm;
            grown = if k > 0 && norm > last_norm {
                grown + 1
            } else {
                0
            };
            if k == 0 {
                first_norm = norm;
            }
            last_norm = norm;
            if grown >= DIVERGING_ITERATIONS && norm > DIVERGED_GROWTH * first_norm {
                return Err(CouplerError::Diverging {
                    step,
                    time,
                    iteration: k,
                    residual: norm,
                });
            }
            last_relative = check.relative;
            converged = check.converged;
            let last = converged || k + 1 >= config.max_iterations;
            let mut info = None;
            if !last {
                x = acc.update(&x, &x_tilde);
                info = Some(acc.info());
            }
            it.numerics += t0.elapsed().as_secs_f64();
            history.rows.push(IterationRow {
                step,
                k,
                time,
                check,
                info,
                wall: it,
                legs,
            });
            step_wall.add(&it);
            k += 1;
            if last {
                break;
            }
        }
        acc.end_time_window();
        let iterations = k;
        if !converged {
            non_converged += 1;
            tracing::warn!(
                "time window {step} (t = {time:.6} s) not converged after {iterations} iterations (relative residual {last_relative:.3e})"
            );
            if config.non_converged_fatal {
                return Err(CouplerError::NotConverged {
                    step,
                    time,
                    iterations,
                    residual: last_relative,
                    tolerance: config.tolerance,
                });
            }
        }
        // The window's result is the solid's answer to the last forces.
        x.copy_from_slice(&x_tilde);
        more = match fixed_windows {
            Some(n) => step + 1 < n,
            None => {
                next_time = time + dt;
                let limit = |v: f64| (v > 0.0).then_some(v);
                next_dt = config
                    .next_dt(
                        dt,
                        next_time,
                        [
                            (parts.fluid.describe().as_str(), limit(fluid_max_dt)),
                            (parts.solid.describe().as_str(), limit(solid_max_dt)),
                        ],
                    )
                    .map_err(|message| CouplerError::Window { step, message })?;
                if next_dt != dt {
                    acc.window_size_changed(next_dt / dt);
                }
                config.end_time - next_time > 1e-9 * dt
            }
        };
        let checkpoint = if more { flags::CHECKPOINT } else { 0 };
        pending.send(parts, Command::Advance, window, checkpoint)?;
        predictor.push_converged(time + dt, &x);

        iterations_total += u64::from(iterations);
        max_it = max_it.max(iterations);
        // Up to here; its history lines and progress line are written while the fluid
        // solves the next window.
        step_wall.other = (window_start.elapsed().as_secs_f64() - step_wall.total()).max(0.0);
        total.add(&step_wall);
        history.window = Some(WindowRow {
            step,
            time,
            dt,
            iterations,
            converged,
            relative: last_relative,
            wall: step_wall,
        });
        end_time = time + dt;
        step += 1;
    }
    let windows = step;
    // The last window's advance, and its history.
    let t0 = Instant::now();
    history.write_kept()?;
    window.time = end_time;
    if let Some(c) = checkpoints.as_deref()
        && step > first_step
    {
        // the end state, from which a longer run of the case can go on: with the size of
        // the last window (the controller's next one is cut to what is left of the run,
        // none, and a longer run goes on from the last full one)
        let files = history.lengths()?;
        let last_dt = match fixed_windows {
            Some(_) => config.dt,
            None => window.dt,
        };
        let state = snapshot(
            step,
            end_time,
            last_dt,
            &x,
            &predictor,
            acc.as_ref(),
            (iterations_total, max_it, non_converged),
            files,
        );
        *window = Window {
            step,
            iteration: 0,
            time: end_time,
            dt: last_dt,
        };
        save_checkpoint(c, parts, &mut pending, window, state, &mut total)?;
    }
    let (busy, _) = pending.collect_fluid(parts)?;
    total.book(Side::Fluid, t0, 0.0, busy);
    pending.collect_solid(parts)?;
    let wall = loop_start.elapsed().as_secs_f64();
    // Everything not booked so far: the history and progress lines after each window.
    total.other += (wall - total.total()).max(0.0);
    let summary = Summary {
        windows,
        iterations: iterations_total,
        mean_iterations: iterations_total as f64 / windows.max(1) as f64,
        mean_window_dt: end_time / windows.max(1) as f64,
        max_iterations_in_a_window: max_it,
        non_converged_windows: non_converged,
        end_time: window.time,
        acceleration: acc.name().to_string(),
        wall: total,
        coupler_share: if wall > 0.0 {
            1.0 - (total.fluid + total.solid) / wall
        } else {
            0.0
        },
    };
    let path = out.join("coupling_summary.json");
    ipc_schema::report::write_json(&path, &summary)
        .map_err(|source| CouplerError::Io { path, source })?;
    Ok(summary)
}
