//! The exchanges of the window loop: the commands without payload sent to both
//! participants and read back in order ([`Pending`], pipelined behind the next solve), and
//! one participant's solve request and reply ([`send_solve`], [`take_reply`]), the same for
//! the fluid and the solid leg of an iteration.

use super::{CouplerError, Participants};
use crate::mapping::MappingError;
use ipc_schema::participant::ParticipantLink;
use ipc_schema::{Command, StepHeader, Window};
use std::time::Instant;

/// A solve request on its way: its sequence number, when it was published (ns) and the
/// time its mapping took (s).
pub(super) struct Sent {
    pub(super) seq: u32,
    pub(super) sent_ns: u64,
    pub(super) map_time: f64,
}

/// Sends `solve-iteration` of `window` (with `restore`: the participant restores its
/// checkpoint first) to `link`, its sample filled in place by `fill` (the mapping, timed).
pub(super) fn send_solve(
    link: &mut ParticipantLink,
    window: &Window,
    restore: u32,
    fill: impl FnOnce(&mut [f64]) -> Result<(), MappingError>,
) -> Result<Sent, CouplerError> {
    let mut map_time = 0.0;
    let mut map_result = Ok(());
    let seq = link.send_with_flags(
        Command::SolveIteration,
        window,
        ipc_schema::Status::Ok,
        restore,
        |buf| {
            let tm = Instant::now();
            map_result = fill(buf);
            map_time = tm.elapsed().as_secs_f64();
        },
    )?;
    map_result?;
    Ok(Sent {
        seq,
        sent_ns: link.last_sent_ns(),
        map_time,
    })
}

/// Waits for `link`'s reply `seq` (watching `other`, which must stay alive meanwhile),
/// copies its payload into `out` and checks it finite: a non-finite value is the error that
/// names the participant, `quantity(index)`, the window and the iteration. Returns the
/// reply's header and when the coupler took it (ns).
pub(super) fn take_reply(
    link: &mut ParticipantLink,
    other: &mut ParticipantLink,
    seq: u32,
    out: &mut [f64],
    quantity: impl Fn(usize) -> &'static str,
    window: &Window,
) -> Result<(StepHeader, u64), CouplerError> {
    let reply = link.wait_reply_watching(seq, link.timeout, Some(other))?;
    out.copy_from_slice(reply.payload());
    let taken = (*reply.header(), reply.received_ns());
    drop(reply);
    if let Some(index) = out.iter().position(|v| !v.is_finite()) {
        return Err(CouplerError::NotFinite {
            participant: link.describe(),
            quantity: quantity(index),
            index,
            step: window.step,
            time: window.time,
            iteration: window.iteration,
        });
    }
    Ok(taken)
}

/// Commands without payload (the first checkpoint, advance) sent to both participants
/// whose replies are still to be read, oldest first. They are pipelined: a window's advance
/// (with the next window's checkpoint) waits in the participant's queue ahead of the next
/// solve, so that it costs no round trip of its own. Replies are always read in order.
#[derive(Debug, Default)]
pub(super) struct Pending {
    pub(super) fluid: Vec<u32>,
    pub(super) solid: Vec<u32>,
    /// When the last of them was published to the fluid (ns).
    pub(super) fluid_sent_ns: u64,
}

impl Pending {
    pub(super) fn send(
        &mut self,
        parts: &mut Participants,
        command: Command,
        window: &Window,
        flags: u32,
    ) -> Result<(), CouplerError> {
        let ok = ipc_schema::Status::Ok;
        self.fluid.push(
            parts
                .fluid
                .send_with_flags(command, window, ok, flags, |_| {})?,
        );
        self.fluid_sent_ns = parts.fluid.last_sent_ns();
        self.solid.push(
            parts
                .solid
                .send_with_flags(command, window, ok, flags, |_| {})?,
        );
        Ok(())
    }

    /// Reads the fluid's pending replies; the sum of its busy times, s, and the header of
    /// the last.
    pub(super) fn collect_fluid(
        &mut self,
        parts: &mut Participants,
    ) -> Result<(f64, Option<StepHeader>), CouplerError> {
        collect(&mut parts.fluid, &mut self.fluid, &mut parts.solid)
    }

    /// Reads the solid's pending replies; the sum of its busy times, s.
    pub(super) fn collect_solid(&mut self, parts: &mut Participants) -> Result<f64, CouplerError> {
        Ok(collect(&mut parts.solid, &mut self.solid, &mut parts.fluid)?.0)
    }
}

pub(super) fn collect(
    link: &mut ParticipantLink,
    pending: &mut Vec<u32>,
    also: &mut ParticipantLink,
) -> Result<(f64, Option<StepHeader>), CouplerError> {
    let mut busy = 0.0;
    let mut last = None;
    for seq in pending.drain(..) {
        let timeout = link.timeout;
        let h = *link
            .wait_reply_watching(seq, timeout, Some(&mut *also))?
            .header();
        busy += h.busy_s;
        last = Some(h);
    }
    Ok((busy, last))
}
