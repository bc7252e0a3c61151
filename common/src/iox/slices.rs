//! Lossless streams of variable-length f32 slices with a header (batches replay → learner,
//! priorities learner → replay): safe overflow off, backpressure with a bounded wait, woken
//! through an event service, like [`super::StreamService`] for fixed records.
use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use super::{IoxError, Ipc, StreamSettings};

/// A lossless slice stream.
pub struct SliceService<H: Debug + ZeroCopySend + Default + Copy + 'static> {
    name: String,
    settings: StreamSettings,
    max_len: usize,
    factory: publish_subscribe::PortFactory<Ipc, [f32], H>,
    wake: event::PortFactory<Ipc>,
}

/// Opens or creates the slice stream `name` for payloads of up to `max_len` values; senders
/// wake the receiver through the event service `wake`.
pub fn slice_service<H: Debug + ZeroCopySend + Default + Copy + 'static>(
    node: &Node<Ipc>,
    name: &str,
    wake: &str,
    max_len: usize,
    settings: StreamSettings,
) -> Result<SliceService<H>, IoxError> {
    let err = |detail: String| IoxError::Service {
        service: name.to_owned(),
        detail,
    };
    let factory = node
        .service_builder(&ServiceName::new(name).map_err(|e| err(format!("{e:?}")))?)
        .publish_subscribe::<[f32]>()
        .user_header::<H>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(settings.subscriber_buffer)
        .subscriber_max_borrowed_samples(1)
        .history_size(0)
        .max_publishers(settings.max_publishers)
        .max_subscribers(1)
        .max_nodes(settings.max_publishers + 8)
        .open_or_create()
        .map_err(|e| err(e.to_string()))?;
    Ok(SliceService {
        name: name.to_owned(),
        settings,
        max_len,
        factory,
        wake: super::event(node, wake)?,
    })
}

/// The sending end.
pub struct SliceSender<H: Debug + ZeroCopySend + Default + Copy + 'static> {
    service: String,
    timeout: Duration,
    publisher: Publisher<Ipc, [f32], H>,
    notifier: Notifier<Ipc>,
}

/// The receiving end.
pub struct SliceReceiver<H: Debug + ZeroCopySend + Default + Copy + 'static> {
    service: String,
    subscriber: Subscriber<Ipc, [f32], H>,
}

impl<H: Debug + ZeroCopySend + Default + Copy + 'static> SliceService<H> {
    /// A sender.
    pub fn sender(&self) -> Result<SliceSender<H>, IoxError> {
        let port = |port, e: String| IoxError::Port {
            port,
            service: self.name.clone(),
            detail: e,
        };
        let timeout = self.settings.backpressure_timeout;
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(self.max_len)
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                if info.elapsed_time < timeout {
                    std::thread::yield_now();
                    BackpressureAction::Retry
                } else {
                    BackpressureAction::DiscardDataAndFail
                }
            })
            .create()
            .map_err(|e| port("publisher", e.to_string()))?;
        let notifier = self
            .wake
            .notifier_builder()
            .create()
            .map_err(|e| port("notifier", e.to_string()))?;
        Ok(SliceSender {
            service: self.name.clone(),
            timeout,
            publisher,
            notifier,
        })
    }

    /// The receiver (one per stream).
    pub fn receiver(&self) -> Result<SliceReceiver<H>, IoxError> {
        let subscriber =
            self.factory
                .subscriber_builder()
                .create()
                .map_err(|e| IoxError::Port {
                    port: "subscriber",
                    service: self.name.clone(),
                    detail: e.to_string(),
                })?;
        Ok(SliceReceiver {
            service: self.name.clone(),
            subscriber,
        })
    }
}

impl<H: Debug + ZeroCopySend + Default + Copy + 'static> SliceSender<H> {
    /// Sends `header` and `data` (written once into shared memory), waiting for room up to the
    /// backpressure timeout; an undelivered message is an error, never a silent loss.
    pub fn send(&self, header: H, data: &[f32]) -> Result<(), IoxError> {
        let err = |detail: String| IoxError::Send {
            service: self.service.clone(),
            detail,
        };
        let start = Instant::now();
        loop {
            let mut sample = self
                .publisher
                .loan_slice_uninit(data.len())
                .map_err(|e| err(e.to_string()))?;
            *sample.user_header_mut() = header;
            let delivered = sample
                .write_from_slice(data)
                .send()
                .map_err(|e| err(e.to_string()))?;
            self.notifier.notify().map_err(|e| err(e.to_string()))?;
            if delivered > 0 {
                return Ok(());
            }
            if start.elapsed() >= self.timeout {
                return Err(IoxError::NoReceiver {
                    service: self.service.clone(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

impl<H: Debug + ZeroCopySend + Default + Copy + 'static> SliceReceiver<H> {
    /// Hands every waiting message to `f`, in order; returns how many.
    pub fn drain(&self, mut f: impl FnMut(&H, &[f32])) -> Result<u64, IoxError> {
        let mut n = 0;
        while let Some(s) = self.subscriber.receive().map_err(|e| IoxError::Receive {
            service: self.service.clone(),
            detail: e.to_string(),
        })? {
            f(s.user_header(), s.payload());
            n += 1;
        }
        Ok(n)
    }
}
