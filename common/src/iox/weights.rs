//! The weights service, learner → actors: publish-subscribe of a flat f32 slice with a
//! [`WeightsHeader`], latest-value semantics (safe overflow on, history 1), so an actor always
//! gets the newest weights and a late or restarted actor gets them at once. Losing an older
//! version to a newer one is the point here, not a loss: every actor needs only the latest.
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use super::{IoxError, Ipc};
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

/// Most actors a run may have (subscriber slots of the weights service).
pub const MAX_ACTORS: usize = 64;

/// The weights service of a run, sized for `max_len` values.
pub struct WeightsService {
    name: String,
    max_len: usize,
    factory: publish_subscribe::PortFactory<Ipc, [f32], WeightsHeader>,
}

/// Opens or creates the weights service for policies of up to `max_len` parameters.
pub fn weights_service(node: &Node<Ipc>, max_len: usize) -> Result<WeightsService, IoxError> {
    let name = "pour/weights".to_owned();
    let err = |detail: String| IoxError::Service {
        service: name.clone(),
        detail,
    };
    let factory = node
        .service_builder(&ServiceName::new(&name).map_err(|e| err(format!("{e:?}")))?)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsHeader>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .max_publishers(1)
        .max_subscribers(MAX_ACTORS)
        .max_nodes(MAX_ACTORS + 8)
        .open_or_create()
        .map_err(|e| err(e.to_string()))?;
    Ok(WeightsService {
        name,
        max_len,
        factory,
    })
}

/// The learner's end.
pub struct WeightsPublisher {
    service: String,
    publisher: Publisher<Ipc, [f32], WeightsHeader>,
}

/// An actor's end.
pub struct WeightsSubscriber {
    service: String,
    subscriber: Subscriber<Ipc, [f32], WeightsHeader>,
    /// Messages refused (bad checksum, unknown kind).
    pub refused: u64,
    /// Receive errors met through the [`crate::WeightSource`] interface (which cannot return
    /// them), counted so none goes unnoticed.
    pub receive_errors: u64,
}

impl WeightsService {
    /// The learner's publisher.
    pub fn publisher(&self) -> Result<WeightsPublisher, IoxError> {
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(self.max_len)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| IoxError::Port {
                port: "publisher",
                service: self.name.clone(),
                detail: e.to_string(),
            })?;
        Ok(WeightsPublisher {
            service: self.name.clone(),
            publisher,
        })
    }

    /// An actor's subscriber.
    pub fn subscriber(&self) -> Result<WeightsSubscriber, IoxError> {
        let subscriber =
            self.factory
                .subscriber_builder()
                .create()
                .map_err(|e| IoxError::Port {
                    port: "subscriber",
                    service: self.name.clone(),
                    detail: e.to_string(),
                })?;
        Ok(WeightsSubscriber {
            service: self.name.clone(),
            subscriber,
            refused: 0,
            receive_errors: 0,
        })
    }
}

impl WeightsPublisher {
    /// Publishes `w` (copied once into shared memory).
    pub fn publish(&self, w: &Weights) -> Result<(), IoxError> {
        let err = |detail: String| IoxError::Send {
            service: self.service.clone(),
            detail,
        };
        let index = |n: &str, all: &[&str]| all.iter().position(|x| *x == n).unwrap_or(0) as u32;
        let algos: Vec<&str> = Algo::ALL.iter().map(|a| a.name()).collect();
        let modes: Vec<&str> = ObsMode::ALL.iter().map(|m| m.name()).collect();
        let mut sample = self
            .publisher
            .loan_slice_uninit(w.data.len())
            .map_err(|e| err(e.to_string()))?;
        *sample.user_header_mut() = WeightsHeader {
            version: w.version,
            checksum: checksum(&w.data),
            len: w.data.len() as u32,
            algo: index(w.algo.name(), &algos),
            obs: index(w.obs.name(), &modes),
            _pad: 0,
        };
        sample
            .write_from_slice(&w.data)
            .send()
            .map_err(|e| err(e.to_string()))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last publication and hands them the latest
    /// weights (history 1). Call it now and then while idle.
    pub fn update_connections(&self) -> Result<(), IoxError> {
        self.publisher
            .update_connections()
            .map_err(|e| IoxError::Send {
                service: self.service.clone(),
                detail: format!("{e:?}"),
            })
    }
}

impl WeightsSubscriber {
    /// The newest weights not yet taken, if any; a message that fails its checks is counted in
    /// `refused` and skipped.
    pub fn latest(&mut self) -> Result<Option<Weights>, IoxError> {
        let mut newest = None;
        loop {
            let sample = self.subscriber.receive().map_err(|e| IoxError::Receive {
                service: self.service.clone(),
                detail: e.to_string(),
            })?;
            let Some(sample) = sample else {
                return Ok(newest);
            };
            let h = *sample.user_header();
            let data = sample.payload();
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
                _ => self.refused += 1,
            }
        }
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
    use crate::iox::{RunPrefix, node};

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
        let prefix = RunPrefix::unique("weights-test");
        {
            let node = node(&prefix, "learner").unwrap();
            let service = weights_service(&node, 1000).unwrap();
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
        }
        prefix.remove_leftovers().unwrap();
    }
}
