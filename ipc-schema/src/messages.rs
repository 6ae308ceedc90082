//! Versioned messages between the coupler and a participant.
//!
//! * Start-up (rare, variable size): [`Hello`] (participant → coupler) and [`Welcome`]
//!   (coupler → participant), sent as `[u8]`: the first 4 bytes are the sender's
//!   [`SCHEMA_VERSION`] (little endian), the rest is the bincode-2 encoding of the struct. The
//!   version is readable even when a different version changed the struct, so a mismatch is
//!   always reported with both numbers instead of a decoding error.
//! * Per command: a fixed-layout [`StepHeader`] (user header of the shared-memory sample)
//!   plus a zero-copy `[f64]` payload whose meaning depends on the command and the role
//!   (see [`Role::input_len`] / [`Role::output_len`]).

use crate::geometry::InterfaceGeometry;
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Version of everything in this module and of the service layout in [`crate::transport`].
/// Bump it when a message, a payload layout or a service QoS changes.
pub const SCHEMA_VERSION: u32 = 6;

/// The two solver roles of a coupled run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Receives interface displacement and velocity, returns face forces.
    Fluid,
    /// Receives nodal forces, returns interface displacement and velocity.
    Solid,
}

impl Role {
    /// Lower-case name used in service names, node names and messages ("fluid", "solid").
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Fluid => "fluid",
            Role::Solid => "solid",
        }
    }

    /// Length of the `[f64]` payload of a solve-iteration command for this role.
    /// Fluid: `[d_x0, d_y0, d_x1, ... | v_x0, v_y0, ...]` at its points (4 per point).
    /// Solid: nodal forces `[f_x0, f_y0, ...]` at its points (2 per point).
    pub fn input_len(self, g: &InterfaceGeometry) -> usize {
        match self {
            Role::Fluid => 4 * g.points.len(),
            Role::Solid => 2 * g.points.len(),
        }
    }

    /// Length of the `[f64]` payload of the reply to solve-iteration and initialize.
    /// Fluid: one force `[F_x, F_y]` per segment (N per m width). Solid: displacement then
    /// velocity at its points, `[d | v]` (4 per point).
    pub fn output_len(self, g: &InterfaceGeometry) -> usize {
        match self {
            Role::Fluid => 2 * g.segments.len(),
            Role::Solid => 4 * g.points.len(),
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What the coupler asks of a participant. Every command is answered by one reply with the
/// same header fields and `status` set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Command {
    /// Set up at `time` with step `dt`; reply carries the participant's initial output
    /// (solid: initial displacement and velocity; fluid: forces of the initial state).
    Initialize = 1,
    /// Solve the time window `[time, time + dt]` from its start-of-window state with the
    /// payload as input; reply carries the output.
    SolveIteration = 2,
    /// The window converged: commit the last solve, time becomes `time + dt`.
    Advance = 3,
    /// Save the start-of-window state (sent before the first iteration of the first
    /// window; later windows' checkpoints ride on the advance, [`flags::CHECKPOINT`]).
    WriteCheckpoint = 4,
    /// Go back to the saved start-of-window state. The coupler asks for it with
    /// [`flags::RESTORE`] on the solve instead; the command stays for other drivers.
    Restore = 5,
    /// Finish: `status` is [`Status::Ok`] for a normal end, [`Status::Abort`] when the run
    /// failed elsewhere.
    Stop = 6,
    /// Write the complete committed state at the start of window `step` (a restart
    /// checkpoint on disk, [`crate::checkpoint`]) into the checkpoint folder of that window
    /// under the welcome's [`Welcome::checkpoints`].
    SaveState = 7,
}

impl Command {
    /// The command of a [`StepHeader::command`] word; `None` for a value no command has.
    pub fn from_u32(v: u32) -> Option<Command> {
        Some(match v {
            1 => Command::Initialize,
            2 => Command::SolveIteration,
            3 => Command::Advance,
            4 => Command::WriteCheckpoint,
            5 => Command::Restore,
            6 => Command::Stop,
            7 => Command::SaveState,
            _ => return None,
        })
    }

    /// Lower-case name for logs and messages ("initialize", "solve-iteration", ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Command::Initialize => "initialize",
            Command::SolveIteration => "solve-iteration",
            Command::Advance => "advance",
            Command::WriteCheckpoint => "write-checkpoint",
            Command::Restore => "restore",
            Command::Stop => "stop",
            Command::SaveState => "save-state",
        }
    }
}

/// Status word of a header: requests from the coupler use `Ok` (or `Abort` with Stop),
/// replies say whether the participant succeeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Status {
    /// A normal request, or a reply whose command succeeded (with Stop: a normal end).
    Ok = 0,
    /// The participant could not carry out the command (its log says why); it exits.
    Failed = 1,
    /// Stop because the run failed elsewhere.
    Abort = 2,
}

impl Status {
    /// The status of a [`StepHeader::status`] word; `None` for a value no status has.
    pub fn from_u32(v: u32) -> Option<Status> {
        Some(match v {
            0 => Status::Ok,
            1 => Status::Failed,
            2 => Status::Abort,
            _ => return None,
        })
    }
}

/// Fixed-layout header of every command and reply sample (shared memory, `#[repr(C)]`).
/// The type name carries the schema version, so two layouts can never be confused.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("fsi::StepHeader.v6")]
#[repr(C)]
pub struct StepHeader {
    /// Time-window index, 0 for the first window.
    pub step: u64,
    /// Coupling iteration within the window, 0 for the first.
    pub iteration: u32,
    /// [`Command`] as `u32`.
    pub command: u32,
    /// Simulated time at the start of the window, s.
    pub time: f64,
    /// Window size (time step), s.
    pub dt: f64,
    /// [`Status`] as `u32`.
    pub status: u32,
    /// Sequence number of the request this sample answers (replies echo it).
    pub sequence: u32,
    /// In a reply: the wall time the participant spent in its callback (solve, checkpoint,
    /// restore, advance), s; 0 in commands. The coupler counts the rest of a request's
    /// round trip as transport.
    pub busy_s: f64,
    /// [`monotonic_ns`] when the sender published this sample (stamped by the transport).
    pub sent_ns: u64,
    /// In a reply: [`monotonic_ns`] when the participant took the command from its queue;
    /// 0 in commands.
    pub received_ns: u64,
    /// In a reply: [`monotonic_ns`] when the participant's callback began (it ended
    /// `busy_s` later); 0 in commands. With `sent_ns` and `received_ns` the coupler splits a
    /// round trip into its legs (`coupling_iterations.csv`).
    pub started_ns: u64,
    /// In a command: [`flags`] bits, further work the participant does in the same
    /// request (restore before a solve, checkpoint after an advance); 0 in replies.
    pub flags: u32,
    /// Zero (keeps the layout free of padding).
    pub reserved: u32,
    /// In the reply to a solve: the largest size of the next time window that the
    /// participant can take after this solve, s (the fluid's from its Courant number); 0: no
    /// limit, and in commands. The coupler's adaptive windows (`coupling.time_window`) take
    /// the smaller of both participants' values.
    pub max_dt: f64,
}

/// Bits of [`StepHeader::flags`]: work folded into one request, so that it costs no
/// message of its own.
pub mod flags {
    /// On [`SolveIteration`](super::Command::SolveIteration): restore the start-of-window
    /// checkpoint first (every iteration after a window's first).
    pub const RESTORE: u32 = 1;
    /// On [`Advance`](super::Command::Advance): write the next window's checkpoint right
    /// after committing (every window but the last); its window is step + 1 at time + dt.
    pub const CHECKPOINT: u32 = 2;
    /// On [`Initialize`](super::Command::Initialize): resume from the restart checkpoint at
    /// the start of window `step` instead of setting up afresh.
    pub const RESUME: u32 = 4;
    /// With [`RESUME`]: take a checkpoint written by another build of the participant (a
    /// warning instead of a refusal; `fsi run --resume RUN --any-build`).
    pub const ANY_BUILD: u32 = 8;
    /// Every bit defined.
    pub const ALL: u32 = RESTORE | CHECKPOINT | RESUME | ANY_BUILD;
}

/// The system-wide monotonic clock (`CLOCK_MONOTONIC`), ns: the same clock in every process
/// of a run, so that time stamps of the coupler and the participants can be subtracted.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we own.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

impl StepHeader {
    /// The header's [`Command`]; `None` when the word is not a known command.
    pub fn command(&self) -> Option<Command> {
        Command::from_u32(self.command)
    }
    /// The header's [`Status`]; `None` when the word is not a known status.
    pub fn status(&self) -> Option<Status> {
        Status::from_u32(self.status)
    }
}

/// First message of a participant: who it is and where its interface is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Which side of the coupling the participant solves.
    pub role: Role,
    /// Executable or solver name for messages ("solid-solver", "beam-solver", ...).
    pub name: String,
    /// Process id, for messages.
    pub pid: u32,
    /// The participant's side of the interface: points, segments and their patches.
    pub geometry: InterfaceGeometry,
}

/// The coupler's answer to a [`Hello`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    /// Whether the coupler takes the participant into the run; if not, `message` says why.
    pub accepted: bool,
    /// Why the participant was refused (empty when accepted).
    pub message: String,
    /// The run's folder of restart checkpoints ([`crate::checkpoint`]; empty: the run
    /// writes none).
    pub checkpoints: String,
}

/// Version-prefixed bincode encoding of a start-up message.
pub fn encode_versioned<T: Serialize>(version: u32, value: &T) -> Result<Vec<u8>, String> {
    let mut bytes = version.to_le_bytes().to_vec();
    let body = bincode::serde::encode_to_vec(value, bincode::config::standard())
        .map_err(|e| format!("cannot encode start-up message: {e}"))?;
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// The sender's schema version of a version-prefixed message, if it has one.
pub fn peek_version(bytes: &[u8]) -> Option<u32> {
    let head: [u8; 4] = bytes.get(..4)?.try_into().ok()?;
    Some(u32::from_le_bytes(head))
}

/// Decodes the body of a version-prefixed message (the caller checked the version).
pub fn decode_versioned<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let body = bytes
        .get(4..)
        .ok_or("start-up message shorter than its version")?;
    // bounded: a corrupted length prefix cannot ask for more than the message could hold
    let config = bincode::config::standard().with_limit::<{ 1 << 20 }>();
    bincode::serde::decode_from_slice::<T, _>(body, config)
        .map(|(v, _)| v)
        .map_err(|e| format!("cannot decode start-up message: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_round_trips_with_its_version_in_front() {
        let hello = Hello {
            role: Role::Solid,
            name: "solid-solver".into(),
            pid: 7,
            geometry: InterfaceGeometry {
                points: vec![[0.0, 0.0], [1.0, 0.0]],
                segments: vec![vec![0, 1]],
                normals: vec![[0.0, 1.0]],
                segment_patch: vec![0],
                patches: vec!["top".into()],
            },
        };
        let bytes = encode_versioned(SCHEMA_VERSION, &hello).unwrap();
        assert_eq!(peek_version(&bytes), Some(SCHEMA_VERSION));
        assert_eq!(decode_versioned::<Hello>(&bytes).unwrap(), hello);
        assert_eq!(peek_version(&[1, 0]), None);
        assert_eq!(Role::Solid.output_len(&hello.geometry), 8);
        assert_eq!(Role::Fluid.output_len(&hello.geometry), 2);
    }

    #[test]
    fn commands_round_trip_through_u32() {
        for c in [
            Command::Initialize,
            Command::SolveIteration,
            Command::Advance,
            Command::WriteCheckpoint,
            Command::Restore,
            Command::Stop,
        ] {
            assert_eq!(Command::from_u32(c as u32), Some(c));
        }
        assert_eq!(Command::from_u32(0), None);
        assert_eq!(std::mem::size_of::<StepHeader>(), 88);
        let (a, b) = (monotonic_ns(), monotonic_ns());
        assert!(a > 0 && b >= a);
    }
}
