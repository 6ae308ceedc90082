//! Transport tests in one process: the participant driver runs in a thread (its own node and
//! ports), the coupler side in the test thread, in a domain of its own per test.

use ipc_schema::participant::{self, DriverOptions, Participant, Window};
use ipc_schema::{
    BoxError, Command, InterfaceGeometry, Link, ParticipantLink, Role, TransportError, flags,
};
use std::time::Duration;

/// A fresh run per test; its resources are removed on drop.
struct Run(Link);
impl Run {
    fn new(tag: &str) -> Self {
        Run(Link::new(&format!("t{}-{tag}", std::process::id())).unwrap())
    }
}
impl Drop for Run {
    fn drop(&mut self) {
        self.0.remove_resources();
    }
}

fn line(n: usize) -> InterfaceGeometry {
    InterfaceGeometry {
        points: (0..n).map(|i| [i as f64 / n as f64, 0.0]).collect(),
        segments: (0..n - 1).map(|i| vec![i as u32, i as u32 + 1]).collect(),
        normals: vec![[0.0, -1.0]; n - 1],
        segment_patch: vec![0; n - 1],
        patches: vec!["bottom".into()],
    }
}

/// A "solid" that answers every force vector f with [2 f | -f] and counts its commands.
struct Echo {
    geometry: InterfaceGeometry,
    log: Vec<&'static str>,
}
impl Participant for Echo {
    fn role(&self) -> Role {
        Role::Solid
    }
    fn name(&self) -> String {
        "echo".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.geometry.clone()
    }
    fn write_checkpoint(&mut self, _: &Window) -> Result<(), BoxError> {
        self.log.push("checkpoint");
        Ok(())
    }
    fn restore_checkpoint(&mut self, _: &Window) -> Result<(), BoxError> {
        self.log.push("restore");
        Ok(())
    }
    fn solve(&mut self, _: &Window, input: &[f64], output: &mut [f64]) -> Result<(), BoxError> {
        let n = input.len();
        for (i, f) in input.iter().enumerate() {
            output[i] = 2.0 * f;
            output[n + i] = -f;
        }
        Ok(())
    }
    fn advance(&mut self, _: &Window) -> Result<(), BoxError> {
        self.log.push("advance");
        Ok(())
    }
}

fn spawn_echo(
    link: &Link,
    n: usize,
    options: DriverOptions,
) -> std::thread::JoinHandle<(Result<(), TransportError>, Vec<&'static str>)> {
    let link = link.clone();
    std::thread::spawn(move || {
        let mut echo = Echo {
            geometry: line(n),
            log: Vec::new(),
        };
        let r = participant::run_with(&mut echo, &link, &options);
        (r, echo.log)
    })
}

#[test]
fn round_trip_of_a_10000_value_payload() {
    let run = Run::new("rt");
    // 5000 solid points: 10 000 force values in, 20 000 values [d | v] back.
    let handle = spawn_echo(&run.0, 5000, DriverOptions::default());
    let node = run.0.create_node("coupler").unwrap();
    let mut solid =
        ParticipantLink::accept(&node, &run.0, Role::Solid, Duration::from_secs(10)).unwrap();
    assert_eq!(solid.input_len(), 10_000);
    assert_eq!(solid.hello().name, "echo");
    let mut w = Window {
        step: 0,
        iteration: 0,
        time: 0.0,
        dt: 0.01,
    };
    solid.request(Command::Initialize, &w, |_| {}).unwrap();
    solid.request(Command::WriteCheckpoint, &w, |_| {}).unwrap();
    for it in 0..3u32 {
        w.iteration = it;
        if it > 0 {
            solid.request(Command::Restore, &w, |_| {}).unwrap();
        }
        let reply = solid
            .request(Command::SolveIteration, &w, |x| {
                for (i, v) in x.iter_mut().enumerate() {
                    *v = i as f64 * 0.5 + f64::from(it);
                }
            })
            .unwrap();
        let out = reply.payload();
        assert_eq!(out.len(), 20_000);
        assert_eq!(reply.header().iteration, it);
        for i in 0..10_000 {
            let f = i as f64 * 0.5 + f64::from(it);
            assert_eq!(out[i], 2.0 * f);
            assert_eq!(out[10_000 + i], -f);
        }
    }
    solid.request(Command::Advance, &w, |_| {}).unwrap();
    solid.stop(&w, false, Duration::from_secs(5)).unwrap();
    let (result, log) = handle.join().unwrap();
    result.unwrap();
    assert_eq!(
        log,
        ["checkpoint", "restore", "restore", "advance"],
        "command sequence seen by the participant"
    );
}

/// Restore folded into the solve, checkpoint into the advance: the participant runs them
/// in the same request, in order; undefined flag bits are refused, not ignored.
#[test]
fn flags_fold_restore_and_checkpoint_into_one_request() {
    let run = Run::new("fl");
    let handle = spawn_echo(&run.0, 4, DriverOptions::default());
    let node = run.0.create_node("coupler").unwrap();
    let mut solid =
        ParticipantLink::accept(&node, &run.0, Role::Solid, Duration::from_secs(10)).unwrap();
    let mut w = Window {
        step: 0,
        iteration: 0,
        time: 0.0,
        dt: 0.01,
    };
    let ok = ipc_schema::Status::Ok;
    let wait = |link: &mut ParticipantLink, seq| {
        let r = link.wait_reply(seq, Duration::from_secs(10)).unwrap();
        let h = *r.header();
        assert!(h.received_ns > 0 && h.started_ns >= h.received_ns);
        assert!(h.sent_ns >= h.started_ns && r.received_ns() >= h.sent_ns);
    };
    let seq = solid.send(Command::Initialize, &w, ok, |_| {}).unwrap();
    wait(&mut solid, seq);
    for it in 0..2u32 {
        w.iteration = it;
        let restore = if it > 0 { flags::RESTORE } else { 0 };
        let seq = solid
            .send_with_flags(Command::SolveIteration, &w, ok, restore, |x| x.fill(1.0))
            .unwrap();
        wait(&mut solid, seq);
    }
    let seq = solid
        .send_with_flags(Command::Advance, &w, ok, flags::CHECKPOINT, |_| {})
        .unwrap();
    wait(&mut solid, seq);
    let seq = solid
        .send_with_flags(Command::Advance, &w, ok, 0x80, |_| {})
        .unwrap();
    let e = solid
        .wait_reply(seq, Duration::from_secs(10))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("failed in step 0"), "{e}");
    let (result, log) = handle.join().unwrap();
    let e = result.unwrap_err().to_string();
    assert!(e.contains("unknown flags 0x80 on advance"), "{e}");
    assert_eq!(log, ["restore", "advance", "checkpoint"]);
}

#[test]
fn version_mismatch_is_refused_naming_both_versions() {
    let run = Run::new("vm");
    let theirs = ipc_schema::SCHEMA_VERSION + 1;
    let handle = spawn_echo(
        &run.0,
        10,
        DriverOptions {
            schema_version: theirs,
            ..DriverOptions::default()
        },
    );
    let node = run.0.create_node("coupler").unwrap();
    let err = ParticipantLink::accept(&node, &run.0, Role::Solid, Duration::from_secs(10))
        .err()
        .expect("a participant of another schema version must be refused");
    let msg = err.to_string();
    let ours = ipc_schema::SCHEMA_VERSION;
    assert!(
        msg.contains(&format!("ipc-schema version {theirs}"))
            && msg.contains(&format!("version {ours}")),
        "{msg}"
    );
    let (result, _) = handle.join().unwrap();
    let msg = result.unwrap_err().to_string();
    assert!(msg.contains("refused by the coupler"), "{msg}");
    assert!(
        msg.contains(&format!("version {theirs}")) && msg.contains(&format!("version {ours}")),
        "{msg}"
    );
}

#[test]
fn coupler_reports_a_participant_that_never_comes() {
    let run = Run::new("to");
    let node = run.0.create_node("coupler").unwrap();
    let err = ParticipantLink::accept(&node, &run.0, Role::Fluid, Duration::from_millis(300))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("timed out") && err.contains("fluid"), "{err}");
}
