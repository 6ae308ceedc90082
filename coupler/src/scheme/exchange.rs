//! The commands without payload sent to both participants and read back in order
//! ([`Pending`]): pipelined behind the next solve.

use super::{CouplerError, Participants};
use ipc_schema::participant::ParticipantLink;
use ipc_schema::{Command, StepHeader, Window};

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
