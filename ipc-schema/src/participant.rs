//! The participant API: a solver implements [`Participant`] and calls [`run`]; the coupler
//! talks to it through a [`ParticipantLink`].
//!
//! The command sequence one participant sees (serial implicit coupling, one time window):
//!
//! ```text
//! initialize                                   once, reply = initial output
//!   (initialize[resume]                        instead, in a resumed run: load_state)
//! write-checkpoint                             start of the first window
//! solve-iteration(input) -> output             iteration 0
//! solve-iteration[restore](input) -> output    iterations 1, 2, ... until converged
//! advance[checkpoint]                          window converged: commit, then save the
//! ...                                          next window's start (not after the last)
//! save-state                                   now and then at a window's start, and at
//!                                              the end: a restart checkpoint on disk
//! stop                                         end of run (or abort)
//! ```
//!
//! The bracketed [`flags`] fold a restore into the solve and a
//! checkpoint into the advance, so that neither costs a message; the driver calls
//! [`Participant::restore_checkpoint`] and [`Participant::write_checkpoint`] for them
//! (separate `restore` and `write-checkpoint` commands are answered too). Each command gets
//! exactly one reply with the same step, iteration, command and sequence number.
//! A participant whose call fails replies with [`Status::Failed`], logs the reason and
//! returns the error, so its executable exits non-zero.
//!
//! # Plugging in a solver
//!
//! `fsi run` starts each participant as `<exe> couple <case-folder> --out <run-folder>`
//! (the arguments are configurable per case, `coupling.fluid_args` / `coupling.solid_args`)
//! with the run id in the environment variable `FSI_RUN_ID`. The executable reads its own
//! case sections, builds its [`Participant`] and calls [`run`] with `Link::from_env()?`; on
//! `Err` it exits non-zero. The coupler needs no change for another solid: the case names
//! the executable (`coupling.solid = "beam-solver"`).
//!
//! Liveness: the driver waits for commands with short waits and checks between them that
//! the coupler is alive; while a callback runs, a watchdog thread ends the process (exit
//! status 1) if the coupler dies, since a long solve could not return in time otherwise.
//!
//! A minimal participant (a spring "solid"):
//!
//! ```no_run
//! use ipc_schema::participant::{self, Participant, Window};
//! use ipc_schema::{BoxError, InterfaceGeometry, Role};
//! struct Spring { geometry: InterfaceGeometry, k: f64, d: Vec<f64> }
//! impl Participant for Spring {
//!     fn role(&self) -> Role { Role::Solid }
//!     fn name(&self) -> String { "spring".into() }
//!     fn interface(&self) -> InterfaceGeometry { self.geometry.clone() }
//!     fn solve(&mut self, _w: &Window, force: &[f64], out: &mut [f64]) -> Result<(), BoxError> {
//!         let n = force.len();
//!         for i in 0..n { out[i] = force[i] / self.k; }  // displacement; velocity left 0
//!         Ok(())
//!     }
//! }
//! let link = ipc_schema::Link::from_env()?;
//! participant::run(&mut Spring { geometry: InterfaceGeometry::default(), k: 1.0, d: vec![] }, &link)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::checkpoint;
use crate::geometry::InterfaceGeometry;
use crate::messages::{
    Command, Hello, Role, SCHEMA_VERSION, Status, StepHeader, Welcome, decode_versioned,
    encode_versioned, flags, monotonic_ns, peek_version,
};
use crate::transport::{
    BytesReceiver, BytesSender, COUPLER_NODE, DataReceiver, DataSender, LIVENESS_POLL, Link, Open,
    PeerState, PeerWatch, Received, Svc, TransportError, check_alive,
};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// Error type of the participant callbacks.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The time window and iteration a command refers to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Time-window index, 0 for the first.
    pub step: u64,
    /// Coupling iteration within the window, 0 for the first.
    pub iteration: u32,
    /// Simulated time at the start of the window, s.
    pub time: f64,
    /// Window size, s.
    pub dt: f64,
}

impl Window {
    /// Whether a participant whose own clock reads `t` stands at this window's start: a
    /// window missed or repeated differs by a whole dt, the sums of many windows' sizes by
    /// round-off only (2e-12 s after 800 windows of 0.5 ms from t = 10 s, where a check at
    /// 1e-9 dt warned in every iteration), so the check allows 1e-6 dt.
    pub fn starts_at(&self, t: f64) -> bool {
        (t - self.time).abs() <= 1e-6 * self.dt.max(1e-300)
    }

    fn of(h: &StepHeader) -> Window {
        Window {
            step: h.step,
            iteration: h.iteration,
            time: h.time,
            dt: h.dt,
        }
    }
}

/// A solver that takes part in a coupled run (the preCICE-like adapter API).
///
/// Input and output layouts per [`Role`] are in [`Role::input_len`] and
/// [`Role::output_len`]: fluid reads displacement and velocity `[d | v]` at its points and
/// writes one force per segment; solid reads nodal forces and writes `[d | v]` at its points.
pub trait Participant {
    /// Which side of the interface this solver is.
    fn role(&self) -> Role;
    /// Name for messages (the executable's name, e.g. "solid-solver").
    fn name(&self) -> String;
    /// The interface geometry, sent once in the handshake.
    fn interface(&self) -> InterfaceGeometry;
    /// Prepares the run at `window.time` with step `window.dt`. `output` (zeroed) may receive
    /// the initial output (solid: initial `[d | v]`, usually zero).
    fn initialize(&mut self, window: &Window, output: &mut [f64]) -> Result<(), BoxError> {
        let _ = (window, output);
        Ok(())
    }
    /// Saves the start-of-window state.
    fn write_checkpoint(&mut self, window: &Window) -> Result<(), BoxError> {
        let _ = window;
        Ok(())
    }
    /// Returns to the state saved by the last [`Participant::write_checkpoint`].
    fn restore_checkpoint(&mut self, window: &Window) -> Result<(), BoxError> {
        let _ = window;
        Ok(())
    }
    /// Solves the window from its start-of-window state: reads `input`, writes `output`
    /// (zeroed, of [`Role::output_len`] values). Must not commit the step.
    fn solve(&mut self, window: &Window, input: &[f64], output: &mut [f64])
    -> Result<(), BoxError>;
    /// The largest size of the next time window this participant can take after its last
    /// solve, s, or `None` for no limit (the default). It goes back in the reply to every
    /// solve ([`StepHeader::max_dt`]); the coupler's adaptive time windows take the smaller
    /// of both participants' values from the last iteration of a window.
    fn max_window_size(&self) -> Option<f64> {
        None
    }
    /// The complete committed state at the start of `window` (after the previous window's
    /// advance) for a restart checkpoint on disk: everything [`Participant::load_state`]
    /// needs to go on as if the run had not stopped, the lengths of the history files
    /// included. The driver writes it, atomically and marked with the participant's name
    /// and build, into the window's checkpoint folder ([`crate::checkpoint`]). The default
    /// refuses, so a run that asks for checkpoints (`coupling.checkpoint_interval`) fails at
    /// the first with this participant's name.
    fn save_state(&mut self, window: &Window) -> Result<Vec<u8>, BoxError> {
        let _ = window;
        Err(format!("{} cannot write restart checkpoints", self.name()).into())
    }
    /// Instead of [`Participant::initialize`] in a resumed run: takes up `state` (written by
    /// [`Participant::save_state`] at the start of `window`) and reopens the history files
    /// cut back to that time. The in-memory checkpoint follows with `write-checkpoint`.
    fn load_state(&mut self, window: &Window, state: &[u8]) -> Result<(), BoxError> {
        let _ = (window, state);
        Err(format!("{} cannot resume from a restart checkpoint", self.name()).into())
    }
    /// Commits the last solve; time becomes `window.time + window.dt`.
    fn advance(&mut self, window: &Window) -> Result<(), BoxError> {
        let _ = window;
        Ok(())
    }
    /// End of the run (also called on an aborted run, before the driver returns).
    fn finalize(&mut self) -> Result<(), BoxError> {
        Ok(())
    }
}

/// Options of [`run_with`]; [`run`] uses the defaults.
#[derive(Debug, Clone)]
pub struct DriverOptions {
    /// Schema version announced in the handshake. Only tests change it (to check that a
    /// mismatch is refused).
    pub schema_version: u32,
    /// How long to wait for the coupler to answer the handshake.
    pub startup_timeout: Duration,
    /// End the process (exit status 1) when the coupler dies while a callback runs: a long
    /// solve cannot be interrupted otherwise, and its result has nowhere to go.
    pub exit_if_coupler_dies_in_callback: bool,
}

impl Default for DriverOptions {
    fn default() -> Self {
        DriverOptions {
            schema_version: SCHEMA_VERSION,
            startup_timeout: Duration::from_secs(60),
            exit_if_coupler_dies_in_callback: true,
        }
    }
}

/// Connects `participant` to the coupler of `link`'s run, answers its commands until
/// `stop`, then returns. Errors (dead coupler, refused handshake, failed callback) are
/// returned after a log line; the executable should exit non-zero on `Err`.
pub fn run<P: Participant + ?Sized>(
    participant: &mut P,
    link: &Link,
) -> Result<(), TransportError> {
    run_with(participant, link, &DriverOptions::default())
}

/// [`run`] with explicit options.
pub fn run_with<P: Participant + ?Sized>(
    participant: &mut P,
    link: &Link,
    options: &DriverOptions,
) -> Result<(), TransportError> {
    let result = drive(participant, link, options);
    if let Err(e) = &result {
        tracing::error!("{} ({}): {e}", participant.name(), participant.role());
    }
    result
}

fn drive<P: Participant + ?Sized>(
    p: &mut P,
    link: &Link,
    options: &DriverOptions,
) -> Result<(), TransportError> {
    let role = p.role();
    let geometry = p.interface();
    geometry
        .validate()
        .map_err(|e| TransportError::Participant(format!("invalid interface geometry: {e}")))?;
    let (n_in, n_out) = (role.input_len(&geometry), role.output_len(&geometry));
    let node = link.create_node(role.as_str())?;
    let config = node.config().clone();
    let r = role.as_str();

    // Receivers first: they must exist before the coupler sends anything.
    let welcome_rx = BytesReceiver::open(&node, &link.service_name(r, "welcome"), Open::OrCreate)?;
    let commands = DataReceiver::open(
        &node,
        &link.service_name(r, "command"),
        Open::OrCreate,
        link.spin,
    )?;
    let replies = DataSender::open(&node, &link.service_name(r, "reply"), n_out, Open::OrCreate)?;
    let hello = Hello {
        role,
        name: p.name(),
        pid: std::process::id(),
        geometry,
    };
    let hello_bytes =
        encode_versioned(options.schema_version, &hello).map_err(TransportError::Protocol)?;
    let hello_tx = BytesSender::open(
        &node,
        &link.service_name(r, "hello"),
        hello_bytes.len(),
        Open::OrCreate,
    )?;
    let mut coupler = PeerWatch::new(COUPLER_NODE);
    tracing::info!(
        "{} ({r}): {} interface points, {} segments; waiting for the coupler of run {}",
        hello.name,
        hello.geometry.points.len(),
        hello.geometry.segments.len(),
        link.run_id()
    );

    // Handshake: repeat the hello until the welcome comes (the coupler may start later).
    let start = Instant::now();
    let welcome_bytes = loop {
        hello_tx.send(&hello_bytes)?;
        if let Some(b) = welcome_rx.try_receive()? {
            break b;
        }
        if coupler.check(&config)? == PeerState::Gone {
            return Err(TransportError::PeerDied {
                peer: COUPLER_NODE.into(),
                during: "during the handshake".into(),
            });
        }
        if start.elapsed() > options.startup_timeout {
            return Err(TransportError::Timeout {
                what: "the coupler's answer to the handshake".into(),
                secs: options.startup_timeout.as_secs_f64(),
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let theirs = peek_version(&welcome_bytes)
        .ok_or_else(|| TransportError::Protocol("empty welcome message".into()))?;
    // A refusal is reported with the coupler's reason (which names both versions); a
    // welcome of another version that cannot even be read is a mismatch all the same.
    let welcome = decode_versioned::<Welcome>(&welcome_bytes);
    if let Ok(Welcome {
        accepted: false,
        message,
        ..
    }) = welcome
    {
        return Err(TransportError::Refused(message));
    }
    if theirs != options.schema_version {
        return Err(TransportError::VersionMismatch {
            who: COUPLER_NODE.into(),
            theirs,
            me: hello.name.clone(),
            ours: options.schema_version,
        });
    }
    let welcome = welcome.map_err(TransportError::Protocol)?;
    let checkpoints =
        (!welcome.checkpoints.is_empty()).then(|| std::path::PathBuf::from(&welcome.checkpoints));
    tracing::info!("{} ({r}): accepted by the coupler", hello.name);

    // `h`: the command's header with the participant's time stamps (received, started).
    let reply = |h: &StepHeader,
                 status: Status,
                 busy: Duration,
                 len: usize,
                 fill: &mut dyn FnMut(&mut [f64])| {
        let header = StepHeader {
            status: status as u32,
            busy_s: busy.as_secs_f64(),
            ..*h
        };
        let mut sample = replies.loan(header, len)?;
        fill(sample.payload_mut());
        replies.send(sample).map(|_| ())
    };
    let watchdog = Watchdog::start(
        &config,
        &format!("{} ({r})", hello.name),
        options.exit_if_coupler_dies_in_callback,
    );
    loop {
        let sample: Received =
            commands.receive(&mut coupler, &config, link.timeout, "the next command")?;
        let received_ns = monotonic_ns();
        let mut h = *sample.user_header();
        h.received_ns = received_ns;
        let w = Window::of(&h);
        let Some(cmd) = h.command() else {
            return Err(TransportError::Protocol(format!(
                "unknown command {} from the coupler",
                h.command
            )));
        };
        if h.flags & !flags::ALL != 0 {
            reply(&h, Status::Failed, Duration::ZERO, 0, &mut |_| {})?;
            return Err(TransportError::Protocol(format!(
                "unknown flags {:#x} on {} from the coupler",
                h.flags,
                cmd.as_str()
            )));
        }
        let (restore, checkpoint, resume) = (
            cmd == Command::SolveIteration && h.flags & flags::RESTORE != 0,
            cmd == Command::Advance && h.flags & flags::CHECKPOINT != 0,
            cmd == Command::Initialize && h.flags & flags::RESUME != 0,
        );
        let any_build = h.flags & flags::ANY_BUILD != 0;
        // the folder of this window's restart checkpoint
        let step_dir = || -> Result<std::path::PathBuf, BoxError> {
            let root = checkpoints.as_ref().ok_or_else(|| {
                format!(
                    "{} without a checkpoint folder (the coupler's welcome named none)",
                    cmd.as_str()
                )
            })?;
            Ok(checkpoint::step_dir(root, w.step))
        };
        h.flags = 0;
        tracing::debug!(step = h.step, iteration = h.iteration, "{}", cmd.as_str());
        let started = Instant::now();
        h.started_ns = monotonic_ns();
        let result: Result<(), BoxError> = match cmd {
            Command::Initialize | Command::SolveIteration => {
                if cmd == Command::SolveIteration && sample.payload().len() != n_in {
                    let msg = format!(
                        "solve-iteration input has {} values, expected {n_in}",
                        sample.payload().len()
                    );
                    reply(&h, Status::Failed, Duration::ZERO, 0, &mut |_| {})?;
                    return Err(TransportError::Protocol(msg));
                }
                // The output is written straight into the loaned shared-memory sample.
                let mut out = replies.loan(h, n_out)?;
                watchdog.busy(true);
                let res = if resume {
                    step_dir().and_then(|dir| {
                        let file = checkpoint::state_file(&dir, role);
                        let state =
                            checkpoint::decode_state(&file, &hello.name, w.step, any_build)?;
                        p.load_state(&w, &state).map_err(|e| {
                            format!("cannot resume from {}: {e}", file.display()).into()
                        })
                    })
                } else if cmd == Command::Initialize {
                    p.initialize(&w, out.payload_mut())
                } else {
                    let restored = if restore {
                        p.restore_checkpoint(&w)
                            .map_err(|e| format!("restore before the solve: {e}").into())
                    } else {
                        Ok(())
                    };
                    restored.and_then(|()| p.solve(&w, sample.payload(), out.payload_mut()))
                };
                watchdog.busy(false);
                drop(sample);
                match res {
                    Ok(()) => {
                        out.user_header_mut().status = Status::Ok as u32;
                        out.user_header_mut().busy_s = started.elapsed().as_secs_f64();
                        out.user_header_mut().max_dt = p
                            .max_window_size()
                            .filter(|v| v.is_finite() && *v > 0.0)
                            .unwrap_or(0.0);
                        replies.send(out)?;
                        continue;
                    }
                    Err(e) => {
                        drop(out);
                        Err(e)
                    }
                }
            }
            Command::WriteCheckpoint => watchdog.during(|| p.write_checkpoint(&w)),
            Command::SaveState => watchdog.during(|| {
                let file = checkpoint::state_file(&step_dir()?, role);
                let state = p.save_state(&w)?;
                checkpoint::write_atomic(
                    &file,
                    &checkpoint::encode_state(&hello.name, w.step, &state),
                )?;
                Ok(())
            }),
            Command::Restore => watchdog.during(|| p.restore_checkpoint(&w)),
            Command::Advance => watchdog.during(|| {
                p.advance(&w)?;
                if checkpoint {
                    let next = Window {
                        step: w.step + 1,
                        iteration: 0,
                        time: w.time + w.dt,
                        dt: w.dt,
                    };
                    p.write_checkpoint(&next)
                        .map_err(|e| format!("checkpoint after the advance: {e}"))?;
                }
                Ok(())
            }),
            Command::Stop => {
                drop(sample);
                let fin = watchdog.during(|| p.finalize());
                let status = if fin.is_ok() {
                    Status::Ok
                } else {
                    Status::Failed
                };
                reply(&h, status, started.elapsed(), 0, &mut |_| {})?;
                // Our ports must outlive the coupler's read of that reply.
                linger(&mut coupler, &config, Duration::from_secs(1));
                if let Err(e) = fin {
                    return Err(TransportError::Participant(format!("finalize failed: {e}")));
                }
                if h.status() == Some(Status::Abort) {
                    return Err(TransportError::Aborted);
                }
                tracing::info!("{} ({r}): stopped by the coupler", hello.name);
                return Ok(());
            }
        };
        match result {
            Ok(()) => reply(&h, Status::Ok, started.elapsed(), 0, &mut |_| {})?,
            Err(e) => {
                reply(&h, Status::Failed, started.elapsed(), 0, &mut |_| {})?;
                // Answer the coupler's stop (abort) so it reads our failure, not our death.
                if let Ok(s) =
                    commands.receive(&mut coupler, &config, Duration::from_secs(2), "the stop")
                {
                    let h = *s.user_header();
                    drop(s);
                    let _ = reply(&h, Status::Ok, Duration::ZERO, 0, &mut |_| {});
                    linger(&mut coupler, &config, Duration::from_secs(1));
                }
                return Err(TransportError::Participant(format!(
                    "{} failed in step {}, iteration {}: {e}",
                    cmd.as_str(),
                    h.step,
                    h.iteration
                )));
            }
        }
    }
}

/// Watches the coupler from a thread while a participant callback runs. It looks at the
/// coupler's node only when one callback has run for a whole [`LIVENESS_POLL`] (a look
/// costs a directory listing; the callbacks of a coupled run mostly take milliseconds, and
/// between them the driver's own waits watch the coupler).
struct Watchdog {
    /// Callbacks begun and ended: odd while one runs.
    busy: std::sync::Arc<std::sync::atomic::AtomicU64>,
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Watchdog {
    fn start(config: &Config, who: &str, armed: bool) -> Watchdog {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        let busy = Arc::new(AtomicU64::new(0));
        let done = Arc::new(AtomicBool::new(!armed));
        if armed {
            let (b, d, config, who) = (busy.clone(), done.clone(), config.clone(), who.to_string());
            std::thread::spawn(move || {
                let mut coupler = PeerWatch::new(COUPLER_NODE);
                // The node is followed by its id from the first look on.
                let _ = coupler.check(&config);
                let mut seen = 0;
                while !d.load(Ordering::SeqCst) {
                    std::thread::sleep(LIVENESS_POLL);
                    let now = b.load(Ordering::SeqCst);
                    let long_callback = now % 2 == 1 && now == seen;
                    seen = now;
                    if long_callback
                        && matches!(coupler.check(&config), Ok(PeerState::Gone))
                        && b.load(Ordering::SeqCst) == now
                    {
                        tracing::error!("{who}: coupler died during a callback; exiting");
                        eprintln!("error: {who}: coupler died during a callback");
                        std::process::exit(1);
                    }
                }
            });
        }
        Watchdog { busy, done }
    }

    fn busy(&self, on: bool) {
        let odd = self.busy.load(std::sync::atomic::Ordering::SeqCst) % 2 == 1;
        if on != odd {
            self.busy.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        }
    }

    fn during<T>(&self, f: impl FnOnce() -> T) -> T {
        self.busy(true);
        let r = f();
        self.busy(false);
        r
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.done.store(true, std::sync::atomic::Ordering::SeqCst);
    }
}

/// Waits (at most `limit`) until the coupler's node is gone, so that samples we sent last
/// are not removed with our ports before it has read them.
fn linger(coupler: &mut PeerWatch, config: &Config, limit: Duration) {
    let t = Instant::now();
    while t.elapsed() < limit && coupler.check(config).is_ok_and(|s| s == PeerState::Alive) {
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A reply of a participant, read in place from shared memory.
pub struct Reply(Received, u64);

impl Reply {
    /// The reply's `[f64]` payload, in place: the participant's output after a
    /// solve-iteration or initialize ([`Role::output_len`] values), else empty.
    pub fn payload(&self) -> &[f64] {
        self.0.payload()
    }
    /// The reply's header: the request's fields echoed, with `status`, the timings and
    /// `max_dt` set by the participant.
    pub fn header(&self) -> &StepHeader {
        self.0.user_header()
    }
    /// [`monotonic_ns`] when the coupler took the reply from its queue.
    pub fn received_ns(&self) -> u64 {
        self.1
    }
}

/// The coupler's connection to one participant.
pub struct ParticipantLink {
    role: Role,
    hello: Hello,
    commands: DataSender,
    replies: DataReceiver,
    /// Kept for the link's lifetime: a sample vanishes with its publisher, so the welcome
    /// must not be dropped before the participant has read it.
    _welcome: BytesSender,
    watch: PeerWatch,
    config: Config,
    sequence: u32,
    /// [`monotonic_ns`] when the last command was published.
    last_sent_ns: u64,
    /// [`ParticipantLink::describe`] and "the reply of" it, for the waits' errors.
    described: String,
    what_reply: String,
    input_len: usize,
    output_len: usize,
    /// Upper bound of one wait for a reply (a solve included).
    pub timeout: Duration,
}

impl ParticipantLink {
    /// Waits (at most `startup_timeout`) for the participant of `role` to say hello, checks
    /// its schema version and geometry, and welcomes or refuses it. A refused participant
    /// gets the reason and this returns the same error.
    pub fn accept(
        node: &Node<Svc>,
        link: &Link,
        role: Role,
        startup_timeout: Duration,
    ) -> Result<ParticipantLink, TransportError> {
        let r = role.as_str();
        let config = node.config().clone();
        let mut watch = PeerWatch::new(r);
        let start = Instant::now();
        let timed_out = || TransportError::Timeout {
            what: format!("the {r} participant to connect"),
            secs: startup_timeout.as_secs_f64(),
        };
        // The participant creates its channels, the hello last; we only open them.
        let hello_rx = loop {
            match BytesReceiver::open(node, &link.service_name(r, "hello"), Open::Existing) {
                Ok(rx) => break rx,
                Err(e) if start.elapsed() > startup_timeout => {
                    tracing::debug!("{e}");
                    return Err(timed_out());
                }
                Err(_) => {
                    check_alive(&mut watch, &config, "its handshake")?;
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
        };
        let bytes = loop {
            if let Some(b) = hello_rx.try_receive()? {
                break b;
            }
            check_alive(&mut watch, &config, "its handshake")?;
            if start.elapsed() > startup_timeout {
                return Err(timed_out());
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let replies = DataReceiver::open(
            node,
            &link.service_name(r, "reply"),
            Open::Existing,
            link.spin,
        )?;
        let welcome_tx =
            BytesSender::open(node, &link.service_name(r, "welcome"), 4096, Open::Existing)?;
        let refuse = |e: TransportError| -> TransportError {
            let welcome = Welcome {
                accepted: false,
                message: e.to_string(),
                checkpoints: String::new(),
            };
            if let Ok(b) = encode_versioned(SCHEMA_VERSION, &welcome) {
                let _ = welcome_tx.send(&b);
            }
            // Give the refused participant time to read the reason before our ports go.
            let mut watch = PeerWatch::new(r);
            let t = Instant::now();
            while t.elapsed() < Duration::from_secs(2)
                && watch.check(&config).is_ok_and(|s| s != PeerState::Gone)
            {
                std::thread::sleep(Duration::from_millis(20));
            }
            e
        };
        let theirs =
            peek_version(&bytes).ok_or_else(|| TransportError::Protocol("empty hello".into()))?;
        if theirs != SCHEMA_VERSION {
            return Err(refuse(TransportError::VersionMismatch {
                who: format!("the {r} participant"),
                theirs,
                me: "the coupler".into(),
                ours: SCHEMA_VERSION,
            }));
        }
        let hello: Hello = decode_versioned(&bytes).map_err(TransportError::Protocol)?;
        if hello.role != role {
            return Err(refuse(TransportError::Protocol(format!(
                "{} connected as {r} but says it is the {} participant",
                hello.name, hello.role
            ))));
        }
        if let Err(e) = hello.geometry.validate() {
            return Err(refuse(TransportError::Protocol(format!(
                "invalid interface geometry of {}: {e}",
                hello.name
            ))));
        }
        let input_len = role.input_len(&hello.geometry);
        let output_len = role.output_len(&hello.geometry);
        let commands = DataSender::open(
            node,
            &link.service_name(r, "command"),
            input_len,
            Open::Existing,
        )?;
        let welcome = Welcome {
            accepted: true,
            message: String::new(),
            checkpoints: link
                .checkpoints
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
        };
        let delivered = welcome_tx
            .send(&encode_versioned(SCHEMA_VERSION, &welcome).map_err(TransportError::Protocol)?)?;
        if delivered == 0 {
            tracing::warn!("{r}: the welcome reached no subscriber");
        }
        tracing::info!(
            "{r}: {} (pid {}) connected, {} points, {} segments",
            hello.name,
            hello.pid,
            hello.geometry.points.len(),
            hello.geometry.segments.len()
        );
        watch.set_label(format!("{r} ({}, pid {})", hello.name, hello.pid));
        let mut link = ParticipantLink {
            role,
            hello,
            commands,
            replies,
            _welcome: welcome_tx,
            watch,
            config,
            sequence: 0,
            last_sent_ns: 0,
            described: String::new(),
            what_reply: String::new(),
            input_len,
            output_len,
            timeout: link.timeout,
        };
        link.described = link.describe();
        link.what_reply = format!("the reply of {}", link.described);
        Ok(link)
    }

    /// The role the participant connected as.
    pub fn role(&self) -> Role {
        self.role
    }
    /// The participant's [`Hello`] from the handshake.
    pub fn hello(&self) -> &Hello {
        &self.hello
    }
    /// The participant's interface geometry (from its [`Hello`]).
    pub fn geometry(&self) -> &InterfaceGeometry {
        &self.hello.geometry
    }
    /// Values of a solve-iteration input.
    pub fn input_len(&self) -> usize {
        self.input_len
    }
    /// Values of a solve-iteration (or initialize) reply.
    pub fn output_len(&self) -> usize {
        self.output_len
    }
    /// "fluid (fluid-solver, pid 123)".
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, pid {})",
            self.role, self.hello.name, self.hello.pid
        )
    }

    /// Sends `command` for `window` (with `status`), its payload written in place by `fill`
    /// (`input_len` values for solve-iteration, none otherwise).
    pub fn send(
        &mut self,
        command: Command,
        window: &Window,
        status: Status,
        fill: impl FnOnce(&mut [f64]),
    ) -> Result<u32, TransportError> {
        self.send_with_flags(command, window, status, 0, fill)
    }

    /// [`ParticipantLink::send`] with [`flags`] bits (restore before a solve, checkpoint
    /// after an advance).
    pub fn send_with_flags(
        &mut self,
        command: Command,
        window: &Window,
        status: Status,
        flags: u32,
        fill: impl FnOnce(&mut [f64]),
    ) -> Result<u32, TransportError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = StepHeader {
            step: window.step,
            iteration: window.iteration,
            command: command as u32,
            time: window.time,
            dt: window.dt,
            status: status as u32,
            sequence: self.sequence,
            flags,
            ..StepHeader::default()
        };
        let len = if command == Command::SolveIteration {
            self.input_len
        } else {
            0
        };
        let mut sample = self.commands.loan(header, len)?;
        fill(sample.payload_mut());
        self.last_sent_ns = self.commands.send(sample)?;
        Ok(self.sequence)
    }

    /// [`monotonic_ns`] when the last command was published.
    pub fn last_sent_ns(&self) -> u64 {
        self.last_sent_ns
    }

    /// Waits for the reply to request `sequence`; a failure status, a dead participant or
    /// the timeout become errors that name the participant.
    pub fn wait_reply(
        &mut self,
        sequence: u32,
        timeout: Duration,
    ) -> Result<Reply, TransportError> {
        self.wait_reply_watching(sequence, timeout, None)
    }

    /// [`ParticipantLink::wait_reply`] that also ends when `also` (the other participant)
    /// dies, so a long solve of one does not hide the death of the other.
    pub fn wait_reply_watching(
        &mut self,
        sequence: u32,
        timeout: Duration,
        also: Option<&mut ParticipantLink>,
    ) -> Result<Reply, TransportError> {
        let (role, output_len) = (self.role, self.output_len);
        let mut both;
        let mut one;
        let peers: &mut [&mut PeerWatch] = match also {
            Some(o) => {
                both = [&mut self.watch, &mut o.watch];
                &mut both
            }
            None => {
                one = [&mut self.watch];
                &mut one
            }
        };
        loop {
            let sample = self
                .replies
                .receive_watching(peers, &self.config, timeout, &self.what_reply)
                .map_err(|e| match e {
                    TransportError::PeerDied { peer, .. } => TransportError::PeerDied {
                        peer,
                        during: "while the coupler waited for a reply".into(),
                    },
                    e => e,
                })?;
            let received_ns = monotonic_ns();
            let h = *sample.user_header();
            if h.sequence != sequence {
                tracing::warn!("{role}: discarding stale reply {}", h.sequence);
                continue;
            }
            if h.status() != Some(Status::Ok) {
                return Err(TransportError::PeerFailed {
                    who: self.described.clone(),
                    step: h.step,
                    iteration: h.iteration,
                    command: h.command().map(Command::as_str).unwrap_or("?").into(),
                });
            }
            let expected = match h.command() {
                Some(Command::SolveIteration | Command::Initialize) => output_len,
                _ => 0,
            };
            if sample.payload().len() != expected {
                return Err(TransportError::Protocol(format!(
                    "{} replied with {} values, expected {expected}",
                    self.described,
                    sample.payload().len()
                )));
            }
            return Ok(Reply(sample, received_ns));
        }
    }

    /// [`ParticipantLink::send`] then [`ParticipantLink::wait_reply`] with the link's timeout.
    pub fn request(
        &mut self,
        command: Command,
        window: &Window,
        fill: impl FnOnce(&mut [f64]),
    ) -> Result<Reply, TransportError> {
        let seq = self.send(command, window, Status::Ok, fill)?;
        self.wait_reply(seq, self.timeout)
    }

    /// [`ParticipantLink::request`] that also watches the other participant.
    pub fn request_watching(
        &mut self,
        command: Command,
        window: &Window,
        fill: impl FnOnce(&mut [f64]),
        also: &mut ParticipantLink,
    ) -> Result<Reply, TransportError> {
        let seq = self.send(command, window, Status::Ok, fill)?;
        self.wait_reply_watching(seq, self.timeout, Some(also))
    }

    /// Tells the participant to stop (`abort`: because the run failed) and waits at most
    /// `wait` for its acknowledgement.
    pub fn stop(
        &mut self,
        window: &Window,
        abort: bool,
        wait: Duration,
    ) -> Result<(), TransportError> {
        let status = if abort { Status::Abort } else { Status::Ok };
        let seq = self.send(Command::Stop, window, status, |_| {})?;
        match self.wait_reply(seq, wait) {
            // It may exit as soon as it has answered, taking the answer with it.
            Ok(_) | Err(TransportError::PeerDied { .. }) => Ok(()),
            Err(e) => Err(e),
        }
    }

    /// Whether the participant's node is still alive (for a last check before giving up).
    pub fn is_alive(&mut self) -> bool {
        !matches!(self.watch.check(&self.config), Ok(PeerState::Gone))
    }
}

/// The time a liveness check takes to notice a killed peer, at most.
pub const DEATH_NOTICE: Duration = LIVENESS_POLL;
