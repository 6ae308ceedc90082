//! Shared-memory transport over iceoryx2: one domain per run, the service layout, bounded
//! waits with dead-peer checks, and cleanup of a run's leftovers.
//!
//! Every service of a run is called `fsi/<run-id>/<role>/<channel>` and lives in its own
//! iceoryx2 domain (prefix `fsi_<run-id>_`, root path `$TMP/fsi-iox2/<run-id>/`), so two runs
//! on one machine never see each other, and the leftovers of a killed run (named by its
//! run id) cannot block a run with another id. Channels per role:
//!
//! | channel | direction | type |
//! | --- | --- | --- |
//! | `hello` | participant → coupler | `[u8]`, version-prefixed [`Hello`](crate::messages::Hello) |
//! | `welcome` | coupler → participant | `[u8]`, version-prefixed [`Welcome`](crate::messages::Welcome) |
//! | `command` | coupler → participant | `[f64]` + [`StepHeader`], plus an event service of the same name |
//! | `reply` | participant → coupler | `[f64]` + [`StepHeader`], plus an event service of the same name |
//!
//! iceoryx2 pushes nothing when a peer dies, so every wait here is a loop of short waits
//! ([`LIVENESS_POLL`]) that asks, in between, whether the peer's node is still alive
//! ([`PeerWatch`]), and that gives up at a deadline.

use crate::messages::{StepHeader, monotonic_ns};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::time::{Duration, Instant};

/// The iceoryx2 service flavour of every port (single-threaded; ports are `!Send`).
pub type Svc = ipc::Service;

/// Environment variable through which the supervisor hands the run id to every process.
pub const ENV_RUN_ID: &str = "FSI_RUN_ID";
/// Environment variable overriding [`Link::timeout`] (seconds).
pub const ENV_TIMEOUT: &str = "FSI_TIMEOUT";
/// Node name of the coupler in every domain.
pub const COUPLER_NODE: &str = "coupler";
/// How often a waiting process checks that its peer is still alive. A killed peer is noticed
/// within about this time.
pub const LIVENESS_POLL: Duration = Duration::from_millis(100);
/// Default upper bound of any single wait (a solve of the other participant included), s.
pub const DEFAULT_TIMEOUT_S: f64 = 3600.0;
/// Environment variable overriding [`Link::spin`] (microseconds, 0: never spin).
pub const ENV_SPIN_US: &str = "FSI_SPIN_US";
/// Default [`Link::spin`]: every wait of the coarse cases (fluid solves of 10–40 ms, a
/// window's first one with the advance before it) and of case 19 medium (≈ 90 ms) is
/// waited for polling. With 25 ms, the 15–30 % of case 1's solves beyond it cost two
/// wake-ups of sleeping processes each (coarse case 1, 300 windows, same load: median
/// transport per iteration 286–334 µs for 25–35 ms solves against 105–108 µs with 60 ms).
/// Polling yields the CPU at every turn: with a 2-thread fluid on 2 cores (case 19 medium)
/// the fluid's solve time did not change (87 ms polling, 91 ms sleeping).
pub const DEFAULT_SPIN: Duration = Duration::from_millis(100);

/// Errors of the transport; their text is what a user reads when a run stops.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// A run id that is empty, longer than 40 characters or has other characters than
    /// `[A-Za-z0-9_-]`; holds the id given.
    #[error("invalid run id '{0}': use 1 to 40 characters from A-Z a-z 0-9 - _")]
    RunId(String),
    /// [`ENV_RUN_ID`] is not set, so the process does not know which run to join.
    #[error(
        "{ENV_RUN_ID} is not set: participants are started by `fsi run` or a test, which set it"
    )]
    NoRunId,
    /// An iceoryx2 call failed; holds what was being done and iceoryx2's error.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// A peer's node was seen alive and is now dead or gone.
    #[error("{peer} died ({during})")]
    PeerDied {
        /// The peer as named in messages (its [`PeerWatch::label`]).
        peer: String,
        /// When it was noticed (`while waiting for ...`, `during the handshake`).
        during: String,
    },
    /// A wait for a peer ran past its deadline.
    #[error("timed out after {secs:.1} s waiting for {what}")]
    Timeout {
        /// What was waited for (`the coupler's answer to the handshake`).
        what: String,
        /// The deadline that ran out (s).
        secs: f64,
    },
    /// The peer's start-up message carries another [`SCHEMA_VERSION`](crate::SCHEMA_VERSION)
    /// than this process's.
    #[error(
        "schema version mismatch: {who} speaks ipc-schema version {theirs}, {me} speaks version {ours}; refused"
    )]
    VersionMismatch {
        /// The peer, as named in the message (`the coupler`, `the fluid participant`).
        who: String,
        /// The peer's schema version.
        theirs: u32,
        /// This process, as named in the message.
        me: String,
        /// This process's schema version.
        ours: u32,
    },
    /// The coupler's welcome refused the participant; holds the coupler's reason.
    #[error("refused by the coupler: {0}")]
    Refused(String),
    /// A message that breaks the protocol (undecodable, unknown command or flags, wrong
    /// role, payload of the wrong length, invalid geometry ...); holds what was wrong.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// A participant replied with a status other than [`Status::Ok`](crate::Status::Ok).
    #[error("{who} failed in step {step}, iteration {iteration} ({command}); see its log")]
    PeerFailed {
        /// The participant, as [`ParticipantLink::describe`](crate::ParticipantLink::describe)
        /// names it.
        who: String,
        /// Time-window index of the failed request.
        step: u64,
        /// Coupling iteration of the failed request within its window.
        iteration: u32,
        /// The command that failed ([`Command::as_str`](crate::Command::as_str), `?` if
        /// unknown).
        command: String,
    },
    /// The coupler sent Stop with [`Status::Abort`](crate::Status::Abort): the run failed in
    /// another process.
    #[error("stopped by the coupler because the run failed elsewhere")]
    Aborted,
    /// A failure of the participant itself (its solver, its geometry, its start); the text
    /// is the whole message.
    #[error("{0}")]
    Participant(String),
    /// An `FSI_*` environment variable holds a value that is not allowed.
    #[error("invalid environment variable {var}={value:?}: {allowed}")]
    Env {
        /// The variable's name ([`ENV_TIMEOUT`], [`ENV_SPIN_US`], [`ENV_ECHO`]).
        var: &'static str,
        /// Its value (lossily converted when not UTF-8).
        value: String,
        /// What the variable accepts.
        allowed: &'static str,
    },
}

/// Environment variable of `fsi run`: `all` echoes every participant log line.
pub const ENV_ECHO: &str = "FSI_ECHO";

/// What each `FSI_*` variable read by the run's processes allows.
const ALLOWED_TIMEOUT: &str = "must be a finite number of seconds > 0 (e.g. 30 or 0.5)";
const ALLOWED_SPIN: &str = "must be a whole number of microseconds >= 0 (0: never spin)";
const ALLOWED_ECHO: &str = "must be \"all\" (echo every participant log line) or unset";

fn parse_timeout(s: &str) -> Option<Duration> {
    let t = s.trim().parse::<f64>().ok()?;
    (t.is_finite() && t > 0.0 && t < 1e9).then(|| Duration::from_secs_f64(t))
}

fn parse_spin(s: &str) -> Option<Duration> {
    s.trim().parse::<u64>().ok().map(Duration::from_micros)
}

/// The value of `var` parsed by `parse`: `Ok(None)` when unset, an error naming the variable,
/// its value and `allowed` when set to something `parse` refuses (or not UTF-8).
fn env_value<T>(
    var: &'static str,
    parse: impl Fn(&str) -> Option<T>,
    allowed: &'static str,
) -> Result<Option<T>, TransportError> {
    match std::env::var(var) {
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(v)) => Err(TransportError::Env {
            var,
            value: v.to_string_lossy().into_owned(),
            allowed,
        }),
        Ok(v) => parse(&v).map(Some).ok_or(TransportError::Env {
            var,
            value: v,
            allowed,
        }),
    }
}

/// Checks every `FSI_*` variable the run's processes read ([`ENV_TIMEOUT`], [`ENV_SPIN_US`],
/// [`ENV_ECHO`]); `fsi run` calls it before it starts anything, and [`Link::from_env`]
/// refuses the same values.
pub fn check_env() -> Result<(), TransportError> {
    env_value(ENV_TIMEOUT, parse_timeout, ALLOWED_TIMEOUT)?;
    env_value(ENV_SPIN_US, parse_spin, ALLOWED_SPIN)?;
    env_value(ENV_ECHO, |v| (v == "all").then_some(()), ALLOWED_ECHO)?;
    Ok(())
}

/// Wraps any iceoryx2 error (all implement `Display`) with what was being done.
pub(crate) fn ipc<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> TransportError + '_ {
    move |e| TransportError::Ipc(format!("{what}: {e:?}"))
}

/// The identity of one coupled run, shared by its three processes.
#[derive(Debug, Clone)]
pub struct Link {
    run_id: String,
    /// Upper bound of any single wait for a peer (default [`DEFAULT_TIMEOUT_S`]).
    pub timeout: Duration,
    /// How long a receiver polls (yielding the CPU between polls) before it sleeps on the
    /// sender's notification (default [`DEFAULT_SPIN`]). Waking a sleeping process costs
    /// about 45 µs on this project's 2-core VM against 5 µs for a polling one; a coupling
    /// iteration has four such hand-overs.
    pub spin: Duration,
    /// The coupler's side: the run's folder of restart checkpoints, told to the
    /// participants in the welcome (`None`: the run writes none).
    pub checkpoints: Option<std::path::PathBuf>,
}

impl Link {
    /// A link for `run_id` (1–40 characters of `[A-Za-z0-9_-]`).
    pub fn new(run_id: &str) -> Result<Link, TransportError> {
        let ok = !run_id.is_empty()
            && run_id.len() <= 40
            && run_id
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if !ok {
            return Err(TransportError::RunId(run_id.to_string()));
        }
        Ok(Link {
            run_id: run_id.to_string(),
            timeout: Duration::from_secs_f64(DEFAULT_TIMEOUT_S),
            spin: DEFAULT_SPIN,
            checkpoints: None,
        })
    }

    /// The link of the run this process was started for ([`ENV_RUN_ID`], [`ENV_TIMEOUT`],
    /// [`ENV_SPIN_US`]).
    pub fn from_env() -> Result<Link, TransportError> {
        let id = std::env::var(ENV_RUN_ID).map_err(|_| TransportError::NoRunId)?;
        let mut link = Link::new(&id)?;
        if let Some(t) = env_value(ENV_TIMEOUT, parse_timeout, ALLOWED_TIMEOUT)? {
            link.timeout = t;
        }
        if let Some(spin) = env_value(ENV_SPIN_US, parse_spin, ALLOWED_SPIN)? {
            link.spin = spin;
        }
        Ok(link)
    }

    /// A fresh run id: UTC date and time, process id and a counter, e.g.
    /// `20261213-091512-4711-0`.
    pub fn new_run_id() -> String {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let (days, rem) = (secs / 86_400, secs % 86_400);
        let (y, m, d) = civil_from_days(days as i64);
        format!(
            "{y:04}{m:02}{d:02}-{:02}{:02}{:02}-{}-{}",
            rem / 3600,
            (rem % 3600) / 60,
            rem % 60,
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        )
    }

    /// The run id this link was made for.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// `fsi/<run-id>/<role>/<channel>`.
    pub fn service_name(&self, role: &str, channel: &str) -> String {
        format!("fsi/{}/{role}/{channel}", self.run_id)
    }

    /// The iceoryx2 prefix of this run's domain (begins every shared-memory file name).
    pub fn prefix(&self) -> String {
        format!("fsi_{}_", self.run_id)
    }

    /// Folder of the node and service bookkeeping files of this run.
    pub fn root_path(&self) -> std::path::PathBuf {
        std::env::temp_dir().join("fsi-iox2").join(&self.run_id)
    }

    /// The iceoryx2 configuration of this run's domain. Built from `Config::default()`, never
    /// from a config file found in the working directory.
    pub fn config(&self) -> Result<Config, TransportError> {
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.prefix().as_bytes()).map_err(ipc("domain prefix"))?;
        let root = format!("{}/", self.root_path().display());
        config
            .global
            .set_root_path(&Path::new(root.as_bytes()).map_err(ipc("domain root path"))?);
        Ok(config)
    }

    /// Creates this process's node, named `name`, with iceoryx2's signal handling off (the
    /// supervisor and our own code decide what a signal means).
    pub fn create_node(&self, name: &str) -> Result<Node<Svc>, TransportError> {
        let config = self.config()?;
        NodeBuilder::new()
            .name(&NodeName::new(name).map_err(ipc("node name"))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(ipc("node creation"))
    }

    /// Removes everything this run left in shared memory and under its root path: the
    /// resources of dead nodes (through iceoryx2's own cleanup), the root folder and the
    /// `/dev/shm` files with this run's prefix. Call it only when no process of the run is
    /// alive any more.
    pub fn remove_resources(&self) {
        if let Ok(node) = self.create_node("cleanup") {
            let _ = node.try_cleanup_dead_nodes();
        }
        let _ = std::fs::remove_dir_all(self.root_path());
        let prefix = self.prefix();
        for e in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

impl Link {
    /// Whether no process of this run is alive any more (every node dead or gone).
    pub fn is_stale(&self) -> Result<bool, TransportError> {
        let mut alive = false;
        Node::<Svc>::list(&self.config()?, |state| {
            if matches!(state, NodeState::Alive(_)) {
                alive = true;
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })
        .map_err(ipc("node list"))?;
        Ok(!alive)
    }
}

/// The pid of the process that made `run_id` with [`Link::new_run_id`]
/// (`<date>-<time>-<pid>-<n>`), if it has that form.
pub fn run_id_pid(run_id: &str) -> Option<u32> {
    let parts: Vec<&str> = run_id.split('-').collect();
    match parts[..] {
        [date, time, pid, n]
            if date.len() == 8
                && time.len() == 6
                && [date, time, n]
                    .iter()
                    .all(|p| p.bytes().all(|b| b.is_ascii_digit())) =>
        {
            pid.parse().ok()
        }
        _ => None,
    }
}

/// Whether process `pid` exists and is not a zombie.
pub fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => s
            .rsplit(')')
            .next()
            .is_some_and(|r| !r.trim_start().starts_with(['Z', 'X'])),
        Err(_) => false,
    }
}

/// Removes the resources of earlier runs on this machine that no process uses any more
/// (killed runs whose supervisor could not clean up). Returns their run ids.
///
/// A run is stale when none of its iceoryx2 nodes is alive and, for a run id made by
/// [`Link::new_run_id`], the process that made it (the supervisor, `fsi run`) is dead too:
/// such leftovers go at once, whatever their age (the supervisor lives from before the
/// first node of its run to after its cleanup, so a starting run is never taken for a dead
/// one). Other run ids (given by tests or by hand) have no owner to ask, and are removed
/// only when their folder is older than `min_age` (a run being started has no live node for
/// a moment).
pub fn remove_stale_runs(min_age: Duration) -> Vec<String> {
    let mut removed = Vec::new();
    let base = std::env::temp_dir().join("fsi-iox2");
    for e in std::fs::read_dir(&base).into_iter().flatten().flatten() {
        let old_enough = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age >= min_age);
        let Ok(link) = Link::new(&e.file_name().to_string_lossy()) else {
            continue;
        };
        let owner_dead = run_id_pid(link.run_id()).map(|pid| !process_alive(pid));
        if owner_dead == Some(false) {
            continue;
        }
        let stale = link.is_stale();
        tracing::debug!(
            "run {}: old enough {old_enough}, owner dead {owner_dead:?}, stale {stale:?}",
            link.run_id()
        );
        if (old_enough || owner_dead == Some(true)) && stale.unwrap_or(false) {
            link.remove_resources();
            removed.push(link.run_id().to_string());
        }
    }
    removed
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// What a [`PeerWatch`] knows about its peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    /// No live node of that name has been seen yet (still starting).
    NotSeen,
    /// The followed node is alive.
    Alive,
    /// It was alive and now is dead or gone.
    Gone,
}

/// Follows one peer node (by name, then by its unique id) in the run's domain. Dead nodes of
/// the same name from an earlier, killed run with the same id are ignored: only the node
/// first seen alive is followed.
#[derive(Debug)]
pub struct PeerWatch {
    name: String,
    label: String,
    id: Option<u128>,
}

impl PeerWatch {
    /// A watch of the node called `name`, not seen yet, labelled by its name.
    pub fn new(name: &str) -> Self {
        PeerWatch {
            name: name.to_string(),
            label: name.to_string(),
            id: None,
        }
    }

    /// The node name followed.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// How the peer is called in messages (default: its node name).
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Sets how the peer is called in messages (`fluid (fluid-solver, pid 123)`).
    pub fn set_label(&mut self, label: String) {
        self.label = label;
    }

    /// Looks at the domain's node list now.
    pub fn check(&mut self, config: &Config) -> Result<PeerState, TransportError> {
        let mut alive_ids = Vec::new();
        let mut followed_alive = false;
        let name = self.name.as_str();
        let followed = self.id;
        Node::<Svc>::list(config, |state| {
            if let NodeState::Alive(view) = &state {
                let id = view.id().value();
                if followed == Some(id) {
                    followed_alive = true;
                    return CallbackProgression::Stop;
                }
                if view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str() == name)
                {
                    alive_ids.push(id);
                }
            }
            CallbackProgression::Continue
        })
        .map_err(ipc("node list"))?;
        match self.id {
            Some(_) if followed_alive => Ok(PeerState::Alive),
            Some(_) => Ok(PeerState::Gone),
            None => match alive_ids.first() {
                Some(&id) => {
                    self.id = Some(id);
                    Ok(PeerState::Alive)
                }
                None => Ok(PeerState::NotSeen),
            },
        }
    }
}

/// Who creates a service. Each service of a run has exactly one creator, the participant
/// (it creates all four of its channels before its first hello); the coupler only opens
/// them. Two processes racing in `open_or_create` on one service were seen to end up with a
/// subscriber that never received what was delivered, so that race is avoided by design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Open {
    /// Participant side: open an existing service (leftovers of a killed run with the same
    /// id are cleaned up by iceoryx2 on open) or create it.
    OrCreate,
    /// Coupler side: the service must exist.
    Existing,
}

type DataService = publish_subscribe::PortFactory<Svc, [f64], StepHeader>;
type BytesService = publish_subscribe::PortFactory<Svc, [u8], ()>;
type EventService = event::PortFactory<Svc>;

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(ipc("service name"))
}

/// One command or reply channel: `[f64]` samples with a [`StepHeader`], one publisher, one
/// subscriber, no history (the receiver always exists before the first send), and an event
/// service of the same name so the receiver can sleep until a sample arrives.
fn open_data(
    node: &Node<Svc>,
    name: &str,
    mode: Open,
) -> Result<(DataService, EventService), TransportError> {
    let sn = service_name(name)?;
    let data = node
        .service_builder(&sn)
        .publish_subscribe::<[f64]>()
        .user_header::<StepHeader>()
        .max_publishers(1)
        .max_subscribers(1)
        .history_size(0)
        // the coupler pipelines up to three commands (advance, checkpoint, solve)
        .subscriber_max_buffer_size(4)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(false);
    let data = match mode {
        Open::OrCreate => data.open_or_create().map_err(ipc(name))?,
        Open::Existing => data.open().map_err(ipc(name))?,
    };
    let events = node
        .service_builder(&sn)
        .event()
        .max_notifiers(1)
        .max_listeners(1);
    let events = match mode {
        Open::OrCreate => events.open_or_create().map_err(ipc(name))?,
        Open::Existing => events.open().map_err(ipc(name))?,
    };
    Ok((data, events))
}

/// One start-up channel of `[u8]` (hello, welcome).
fn open_bytes(node: &Node<Svc>, name: &str, mode: Open) -> Result<BytesService, TransportError> {
    let b = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .max_subscribers(1)
        .history_size(0)
        .subscriber_max_buffer_size(2)
        .subscriber_max_borrowed_samples(1);
    match mode {
        Open::OrCreate => b.open_or_create().map_err(ipc(name)),
        Open::Existing => b.open().map_err(ipc(name)),
    }
}

/// Sending end of a command or reply channel.
pub struct DataSender {
    publisher: Publisher<Svc, [f64], StepHeader>,
    notifier: Notifier<Svc>,
    max_len: usize,
}

/// A loaned, zero-initialised sample being filled in place.
pub type Loan = SampleMut<Svc, [f64], StepHeader>;
/// A received sample, read in place.
pub type Received = Sample<Svc, [f64], StepHeader>;

impl DataSender {
    /// `max_len`: the largest payload ever sent (fixed at start: the interface does not change).
    pub fn open(
        node: &Node<Svc>,
        name: &str,
        max_len: usize,
        mode: Open,
    ) -> Result<Self, TransportError> {
        let (data, events) = open_data(node, name, mode)?;
        let max_len = max_len.max(1);
        let publisher = data
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(ipc(name))?;
        let notifier = events.notifier_builder().create().map_err(ipc(name))?;
        Ok(DataSender {
            publisher,
            notifier,
            max_len,
        })
    }

    /// Loans a zeroed sample of `len` values in shared memory, with `header`.
    pub fn loan(&self, header: StepHeader, len: usize) -> Result<Loan, TransportError> {
        if len > self.max_len {
            return Err(TransportError::Protocol(format!(
                "payload of {len} values exceeds the channel's {}",
                self.max_len
            )));
        }
        let mut sample = self.publisher.loan_slice(len).map_err(ipc("loan"))?;
        *sample.user_header_mut() = header;
        Ok(sample)
    }

    /// Publishes a filled sample, stamped with the time ([`StepHeader::sent_ns`]), and
    /// wakes the receiver. Returns the stamp.
    pub fn send(&self, mut sample: Loan) -> Result<u64, TransportError> {
        let now = monotonic_ns();
        sample.user_header_mut().sent_ns = now;
        sample.send().map_err(ipc("send"))?;
        self.notifier.notify().map_err(ipc("notify"))?;
        Ok(now)
    }
}

/// Receiving end of a command or reply channel.
pub struct DataReceiver {
    subscriber: Subscriber<Svc, [f64], StepHeader>,
    listener: Listener<Svc>,
    spin: Duration,
}

impl DataReceiver {
    /// `spin`: see [`Link::spin`].
    pub fn open(
        node: &Node<Svc>,
        name: &str,
        mode: Open,
        spin: Duration,
    ) -> Result<Self, TransportError> {
        let (data, events) = open_data(node, name, mode)?;
        let subscriber = data.subscriber_builder().create().map_err(ipc(name))?;
        let listener = events.listener_builder().create().map_err(ipc(name))?;
        Ok(DataReceiver {
            subscriber,
            listener,
            spin,
        })
    }

    /// Takes a sample if one is there.
    pub fn try_receive(&self) -> Result<Option<Received>, TransportError> {
        self.subscriber.receive().map_err(ipc("receive"))
    }

    /// Waits for the next sample for at most `timeout`, checking every [`LIVENESS_POLL`]
    /// that `peer` is still alive. `what` names the awaited message in errors.
    pub fn receive(
        &self,
        peer: &mut PeerWatch,
        config: &Config,
        timeout: Duration,
        what: &str,
    ) -> Result<Received, TransportError> {
        self.receive_watching(&mut [peer], config, timeout, what)
    }

    /// [`DataReceiver::receive`] that checks several peers (the sender and others whose
    /// death should end the wait too).
    pub fn receive_watching(
        &self,
        peers: &mut [&mut PeerWatch],
        config: &Config,
        timeout: Duration,
        what: &str,
    ) -> Result<Received, TransportError> {
        let start = Instant::now();
        let mut last_check = start;
        loop {
            // A sample taken while polling leaves its notification unread: iceoryx2 then
            // skips the system call of every further notify until the listener is read,
            // which happens only before a sleep (below). A receiver that always catches
            // its samples polling costs neither side a system call.
            if let Some(sample) = self.try_receive()? {
                return Ok(sample);
            }
            let now = Instant::now();
            if now.duration_since(last_check) >= LIVENESS_POLL {
                last_check = now;
                for peer in peers.iter_mut() {
                    check_alive(peer, config, what)?;
                }
            }
            if now.duration_since(start) >= timeout {
                return Err(TransportError::Timeout {
                    what: what.to_string(),
                    secs: timeout.as_secs_f64(),
                });
            }
            if now.duration_since(start) < self.spin {
                std::thread::yield_now();
                continue;
            }
            // Read the notifications of samples already taken, so that they do not end the
            // sleep at once; one that came with a sample not yet taken is taken now.
            self.listener
                .try_wait(|_| {})
                .map_err(ipc("listener drain"))?;
            if let Some(sample) = self.try_receive()? {
                return Ok(sample);
            }
            // Sleeps until the sender's notify, or the next liveness check. A signal (SIGTERM
            // or SIGINT: the coupler's stop) ends the sleep early; it is a wake-up like any
            // other, and the stop is the caller's to notice once the wait is over.
            let slice = LIVENESS_POLL.min(timeout.saturating_sub(now.duration_since(start)));
            match self
                .listener
                .timed_wait(|_| {}, slice.max(Duration::from_millis(1)))
            {
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ipc("listener wait")(e)),
            }
        }
    }
}

/// `Err(PeerDied)` if the peer was seen and is gone now.
pub(crate) fn check_alive(
    peer: &mut PeerWatch,
    config: &Config,
    what: &str,
) -> Result<(), TransportError> {
    if peer.check(config)? == PeerState::Gone {
        return Err(TransportError::PeerDied {
            peer: peer.label().to_string(),
            during: format!("while waiting for {what}"),
        });
    }
    Ok(())
}

/// Sending end of a start-up channel.
pub struct BytesSender {
    publisher: Publisher<Svc, [u8], ()>,
    max_len: usize,
}

impl BytesSender {
    /// The publisher of service `name` (created or opened as `mode` says) for messages of at
    /// most `max_len` bytes.
    pub fn open(
        node: &Node<Svc>,
        name: &str,
        max_len: usize,
        mode: Open,
    ) -> Result<Self, TransportError> {
        let max_len = max_len.max(1);
        let publisher = open_bytes(node, name, mode)?
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(ipc(name))?;
        Ok(BytesSender { publisher, max_len })
    }

    /// Publishes `bytes`; the number of subscribers it was delivered to.
    pub fn send(&self, bytes: &[u8]) -> Result<usize, TransportError> {
        if bytes.len() > self.max_len {
            return Err(TransportError::Protocol(format!(
                "start-up message of {} bytes exceeds the channel's {}",
                bytes.len(),
                self.max_len
            )));
        }
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(ipc("loan"))?;
        sample.write_from_slice(bytes).send().map_err(ipc("send"))
    }
}

/// Receiving end of a start-up channel (polled: start-up only).
pub struct BytesReceiver {
    subscriber: Subscriber<Svc, [u8], ()>,
}

impl BytesReceiver {
    /// The subscriber of service `name` (created or opened as `mode` says).
    pub fn open(node: &Node<Svc>, name: &str, mode: Open) -> Result<Self, TransportError> {
        let subscriber = open_bytes(node, name, mode)?
            .subscriber_builder()
            .create()
            .map_err(ipc(name))?;
        Ok(BytesReceiver { subscriber })
    }

    /// The newest message waiting, if any (older ones are dropped).
    pub fn try_receive(&self) -> Result<Option<Vec<u8>>, TransportError> {
        let mut last = None;
        while let Some(s) = self.subscriber.receive().map_err(ipc("receive"))? {
            last = Some(s.payload().to_vec());
        }
        Ok(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Class "FSI_* variables": a set but invalid value is an error naming the variable, the
    /// value and what is allowed (tested on the parser; the environment of a test process
    /// is shared by its threads).
    #[test]
    fn invalid_fsi_variables_are_refused() {
        assert_eq!(parse_timeout("2.5"), Some(Duration::from_millis(2500)));
        for bad in ["abc", "0", "-1", "inf", "nan", ""] {
            assert_eq!(parse_timeout(bad), None, "{bad}");
        }
        assert_eq!(parse_spin("0"), Some(Duration::ZERO));
        assert_eq!(parse_spin("-5"), None);
        let e = env_value("FSI_TEST_UNSET_VARIABLE_X", parse_timeout, ALLOWED_TIMEOUT).unwrap();
        assert!(e.is_none());
        let e = TransportError::Env {
            var: ENV_TIMEOUT,
            value: "10s".into(),
            allowed: ALLOWED_TIMEOUT,
        };
        assert_eq!(
            e.to_string(),
            "invalid environment variable FSI_TIMEOUT=\"10s\": must be a finite number of \
             seconds > 0 (e.g. 30 or 0.5)"
        );
    }

    /// Class "leftovers of a killed run": a run whose supervisor (the pid in its run id)
    /// is dead and has no live node is removed at once, not after a minute.
    #[test]
    fn leftovers_of_a_dead_supervisor_go_at_once() {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        assert!(!process_alive(dead));
        assert!(process_alive(std::process::id()));
        let id = format!("20000101-000000-{dead}-7");
        assert_eq!(run_id_pid(&id), Some(dead));
        assert_eq!(run_id_pid("abc-12_x"), None);
        let link = Link::new(&id).unwrap();
        std::fs::create_dir_all(link.root_path()).unwrap();
        let shm = format!("/dev/shm/{}leftover", link.prefix());
        std::fs::write(&shm, b"x").unwrap();
        // a run of a live owner stays
        let mine = Link::new(&format!("20000101-000000-{}-8", std::process::id())).unwrap();
        std::fs::create_dir_all(mine.root_path()).unwrap();
        let removed = remove_stale_runs(Duration::from_secs(3600));
        assert!(removed.contains(&id), "{removed:?}");
        assert!(!link.root_path().exists());
        assert!(!std::path::Path::new(&shm).exists());
        assert!(mine.root_path().exists());
        mine.remove_resources();
    }

    #[test]
    fn run_ids_are_checked_and_fresh_ones_valid() {
        assert!(Link::new("abc-12_x").is_ok());
        for bad in ["", "a/b", "a b", &"x".repeat(41)] {
            let e = Link::new(bad).unwrap_err().to_string();
            assert!(e.contains("invalid run id"), "{e}");
        }
        let id = Link::new_run_id();
        let link = Link::new(&id).unwrap();
        assert_eq!(
            link.service_name("fluid", "command"),
            format!("fsi/{id}/fluid/command")
        );
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
    }
}
