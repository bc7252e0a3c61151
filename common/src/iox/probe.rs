//! The probe stream of the wiring checks (`supervisor selfcheck`, the cross-process test): a
//! lossless stream of self-checking [`ProbeRecord`]s with [`qos::PROBE`], and an
//! acknowledgement event the receiver answers on once it has everything, so the sender knows
//! it may exit.
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::error::{OpenError, PortError, SendError, WaitError};
use super::service::{Event, Receiver, Sender, Service, Signal, Waiter};
use super::{Ipc, qos};
use crate::wire::ProbeRecord;

/// A probe stream and its acknowledgement event.
pub struct ProbeService {
    records: Service<ProbeRecord>,
    ack: Event,
}

/// Opens or creates the probe stream `stream` of the node's run.
pub fn probe_service(node: &Node<Ipc>, stream: &str) -> Result<ProbeService, OpenError> {
    let name = format!("pour/probe/{stream}");
    Ok(ProbeService {
        records: Service::open(node, &name, &qos::PROBE, 0)?,
        ack: Event::open(node, &format!("{name}/ack"))?,
    })
}

impl ProbeService {
    /// The sending end.
    pub fn sender(&self) -> Result<ProbeSender, PortError> {
        Ok(ProbeSender {
            records: self.records.sender()?,
            ack: self.ack.listener()?,
        })
    }

    /// The receiving end.
    pub fn receiver(&self) -> Result<ProbeReceiver, PortError> {
        Ok(ProbeReceiver {
            name: self.records.name().to_owned(),
            records: self.records.receiver()?,
            ack: self.ack.notifier()?,
        })
    }
}

/// The sending end of a probe stream.
pub struct ProbeSender {
    records: Sender<ProbeRecord>,
    ack: Waiter,
}

impl ProbeSender {
    /// Sends records `0..count` stamped with this process's id; stops at the first failure.
    pub fn send_sequence(&self, count: u64) -> Result<u64, SendError> {
        let pid = std::process::id();
        for seq in 0..count {
            self.records.send(ProbeRecord::new(seq, pid))?;
        }
        Ok(count)
    }

    /// Waits until the receiver acknowledges the stream ([`ProbeReceiver::acknowledge`]).
    pub fn wait_for_ack(&self, deadline: Duration) -> Result<(), WaitError> {
        self.ack.wait_for(deadline)
    }
}

/// What a receiver saw of a probe stream.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ProbeReport {
    /// Records received.
    pub received: u64,
    /// Records whose checksum and payload matched their sequence number.
    pub intact: u64,
    /// Records that arrived with the sequence number expected next from their sender.
    pub in_order: u64,
    /// Distinct sender process ids seen.
    pub senders: Vec<u32>,
}

impl ProbeReport {
    fn add(&mut self, r: &ProbeRecord, next_seq: &mut Vec<(u32, u64)>) {
        self.received += 1;
        if r.is_intact() {
            self.intact += 1;
        }
        match next_seq.iter_mut().find(|(pid, _)| *pid == r.sender_pid) {
            Some((_, next)) => {
                if r.seq == *next {
                    self.in_order += 1;
                }
                *next = r.seq + 1;
            }
            None => {
                if r.seq == 0 {
                    self.in_order += 1;
                }
                next_seq.push((r.sender_pid, r.seq + 1));
                self.senders.push(r.sender_pid);
            }
        }
    }
}

/// The receiving end of a probe stream.
pub struct ProbeReceiver {
    name: String,
    records: Receiver<ProbeRecord>,
    ack: Signal,
}

impl ProbeReceiver {
    /// Receives until `expected` records have arrived, sleeping on the wake-up event between
    /// bursts (no busy polling); fails with [`WaitError::Timeout`] after `deadline`.
    pub fn receive(&self, expected: u64, deadline: Duration) -> Result<ProbeReport, WaitError> {
        let start = Instant::now();
        let mut report = ProbeReport::default();
        let mut next_seq: Vec<(u32, u64)> = Vec::new();
        loop {
            self.records.drain(|r| report.add(r, &mut next_seq))?;
            if report.received >= expected {
                return Ok(report);
            }
            let waited = start.elapsed();
            if waited >= deadline {
                return Err(WaitError::Timeout {
                    service: self.name.clone(),
                    received: report.received,
                    expected,
                    waited,
                });
            }
            // A notification sent between the drain above and this wait is kept by the
            // listener, so the wait returns at once and nothing is missed.
            self.records
                .wait((deadline - waited).min(Duration::from_millis(200)))?;
        }
    }

    /// Tells the senders that everything expected arrived, so they may exit.
    pub fn acknowledge(&self) -> Result<(), SendError> {
        self.ack.notify()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iox::prefix::in_fresh_run;

    #[test]
    fn in_process_round_trip_keeps_every_record_in_order() {
        // 1000 records through a 64-record buffer force the sender through backpressure.
        in_fresh_run("unit", |prefix, node| {
            let service = probe_service(node, "unit").unwrap();
            let receiver = service.receiver().unwrap();
            let p2 = prefix.clone();
            let sender = std::thread::spawn(move || {
                let node = crate::iox::node(&p2, "sender").unwrap();
                let service = probe_service(&node, "unit").unwrap();
                let sender = service.sender().unwrap();
                let sent = sender.send_sequence(1000).unwrap();
                sender.wait_for_ack(Duration::from_secs(30)).unwrap();
                sent
            });
            let report = receiver.receive(1000, Duration::from_secs(30)).unwrap();
            receiver.acknowledge().unwrap();
            assert_eq!(sender.join().unwrap(), 1000);
            assert_eq!(report.received, 1000);
            assert_eq!(report.intact, 1000);
            assert_eq!(report.in_order, 1000);
            assert_eq!(report.senders, vec![std::process::id()]);
        });
    }
}
