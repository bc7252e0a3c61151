//! The weights service, learner → actors: publish-subscribe of a flat f32 slice with a
//! [`WeightsHeader`], latest-value semantics ([`qos::WEIGHTS`]: safe overflow on, history 1),
//! so an actor always gets the newest weights and a late or restarted actor gets them at once. Losing an older
//! version to a newer one is the point here, not a loss: every actor needs only the latest.
use iceoryx2::prelude::*;

use super::error::{OpenError, PortError, ReceiveError, SendError};
use super::service::{Receiver, Sender, Service};
use super::{Ipc, qos};
use crate::wire::Fnv1a;
use crate::{Algo, ObsMode, Weights};

/// The header of a weights message.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::WeightsHeader.v1")]
#[repr(C)]
pub struct WeightsHeader {
    /// Policy version (increases with each publication).
    pub version: u64,
    /// FNV-1a of the payload's bits: a torn or corrupted message is refused.
    pub checksum: u64,
    /// Values in the payload.
    pub len: u32,
    /// Index of the algorithm in [`Algo::ALL`].
    pub algo: u32,
    /// Index of the observation mode in [`ObsMode::ALL`].
    pub obs: u32,
    /// Explicit padding.
    pub _pad: u32,
}

/// Checksum of a weights payload: FNV-1a over 32-bit words (a quarter of the byte-wise cost,
/// which matters at one publication per update).
pub fn checksum(data: &[f32]) -> u64 {
    let mut h = Fnv1a::new().finish();
    for v in data {
        h ^= u64::from(v.to_bits());
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The weights service of a run, sized for policies of up to `max_len` parameters.
pub struct WeightsService(Service<[f32], WeightsHeader>);

/// Opens or creates the weights service for policies of up to `max_len` parameters.
pub fn weights_service(node: &Node<Ipc>, max_len: usize) -> Result<WeightsService, OpenError> {
    Ok(WeightsService(Service::open(
        node,
        "pour/weights",
        &qos::WEIGHTS,
        max_len,
    )?))
}

/// The learner's end.
pub struct WeightsPublisher(Sender<[f32], WeightsHeader>);

/// An actor's end.
pub struct WeightsSubscriber {
    receiver: Receiver<[f32], WeightsHeader>,
    /// Messages refused (bad checksum, unknown kind).
    pub refused: u64,
    /// Receive errors met through the [`crate::WeightSource`] interface (which cannot return
    /// them), counted so none goes unnoticed.
    pub receive_errors: u64,
}

impl WeightsService {
    /// The learner's publisher.
    pub fn publisher(&self) -> Result<WeightsPublisher, PortError> {
        Ok(WeightsPublisher(self.0.sender()?))
    }

    /// An actor's subscriber.
    pub fn subscriber(&self) -> Result<WeightsSubscriber, PortError> {
        Ok(WeightsSubscriber {
            receiver: self.0.receiver()?,
            refused: 0,
            receive_errors: 0,
        })
    }
}

impl WeightsPublisher {
    /// Publishes `w` (copied once into shared memory).
    pub fn publish(&self, w: &Weights) -> Result<(), SendError> {
        let index = |n: &str, all: &[&str]| all.iter().position(|x| *x == n).unwrap_or(0) as u32;
        let algos: Vec<&str> = Algo::ALL.iter().map(|a| a.name()).collect();
        let modes: Vec<&str> = ObsMode::ALL.iter().map(|m| m.name()).collect();
        let header = WeightsHeader {
            version: w.version,
            checksum: checksum(&w.data),
            len: w.data.len() as u32,
            algo: index(w.algo.name(), &algos),
            obs: index(w.obs.name(), &modes),
            _pad: 0,
        };
        self.0.send_with(header, &w.data)
    }

    /// Connects subscribers that appeared since the last publication and hands them the latest
    /// weights (history 1). Call it now and then while idle.
    pub fn update_connections(&self) -> Result<(), SendError> {
        self.0.update_connections()
    }
}

impl WeightsSubscriber {
    /// The newest weights not yet taken, if any; a message that fails its checks is counted in
    /// `refused` and skipped.
    pub fn latest(&mut self) -> Result<Option<Weights>, ReceiveError> {
        let mut newest = None;
        let refused = &mut self.refused;
        self.receiver.drain_with(|h, data| {
            let kind = (
                Algo::ALL.get(h.algo as usize),
                ObsMode::ALL.get(h.obs as usize),
            );
            match kind {
                (Some(algo), Some(obs))
                    if h.len as usize == data.len() && checksum(data) == h.checksum =>
                {
                    newest = Some(Weights {
                        version: h.version,
                        algo: *algo,
                        obs: *obs,
                        data: data.to_vec(),
                    });
                }
                _ => *refused += 1,
            }
        })?;
        Ok(newest)
    }
}

impl crate::WeightSource for WeightsSubscriber {
    fn latest(&mut self) -> Option<Weights> {
        match WeightsSubscriber::latest(self) {
            Ok(w) => w,
            Err(_) => {
                self.receive_errors += 1;
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iox::prefix::in_fresh_run;

    fn w(version: u64) -> Weights {
        Weights {
            version,
            algo: Algo::Ddqn,
            obs: ObsMode::Structural,
            data: (0..1000).map(|i| i as f32 * 0.5 + version as f32).collect(),
        }
    }

    #[test]
    fn a_late_subscriber_gets_the_latest_and_only_the_newest_is_kept() {
        in_fresh_run("weights-test", |_, node| {
            let service = weights_service(node, 1000).unwrap();
            let publisher = service.publisher().unwrap();
            publisher.publish(&w(1)).unwrap();
            // An actor that starts after the publication gets version 1 from the history.
            let mut late = service.subscriber().unwrap();
            publisher.update_connections().unwrap();
            let got = late
                .latest()
                .unwrap()
                .expect("history delivers the latest weights");
            assert_eq!(got, w(1));
            assert!(late.latest().unwrap().is_none(), "each message once");
            for v in 2..=4 {
                publisher.publish(&w(v)).unwrap();
            }
            assert_eq!(late.latest().unwrap().map(|x| x.version), Some(4));
            assert_eq!((late.refused, late.receive_errors), (0, 0));
            let too_long = Weights {
                data: vec![0.0; 1001],
                ..w(5)
            };
            assert!(
                publisher.publish(&too_long).is_err(),
                "bigger than the service's size"
            );
        });
    }
}
