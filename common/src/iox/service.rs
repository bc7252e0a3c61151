//! The one wrapper every service of pour is built with: a publish-subscribe service of a fixed
//! record or an `f32` slice with a header, its settings from [`super::qos`], and the event
//! service its senders wake the receivers through; and a bare event service ([`Event`]) for
//! acknowledgements.
use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::builder::publish_subscribe::{Builder, PublishSubscribeOpenOrCreateError};
use iceoryx2::service::port_factory::publisher::PortFactoryPublisher;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use super::Ipc;
use super::error::{OpenError, PortError, ReceiveError, SendError, WaitError};
use super::qos::{self, Delivery, Qos, Wake};

/// What a service carries: a fixed `#[repr(C)]` record (sent by value), or a slice of `f32`
/// whose longest length is fixed when the service is opened. Implemented for both; the
/// methods are the few places iceoryx2's API differs between the two.
pub trait Payload: Debug + ZeroCopySend + IceoryxSend + 'static {
    /// Opens or creates the service (`builder` carries the settings).
    fn open<H: Header>(
        builder: Builder<Self, H, Ipc>,
    ) -> Result<publish_subscribe::PortFactory<Ipc, Self, H>, PublishSubscribeOpenOrCreateError>;

    /// Sizes a publisher for payloads of up to `max_len` values (slices; a record has its
    /// size).
    fn size_publisher<'a, H: Header>(
        builder: PortFactoryPublisher<'a, Ipc, Self, H>,
        max_len: usize,
    ) -> PortFactoryPublisher<'a, Ipc, Self, H>;

    /// Writes `header` and `payload` into one loaned sample and sends it; returns how many
    /// receivers got it.
    fn send<H: Header>(
        publisher: &Publisher<Ipc, Self, H>,
        service: &str,
        header: H,
        payload: &Self,
    ) -> Result<usize, SendError>;

    /// The oldest waiting sample, if any.
    fn receive<H: Header>(
        subscriber: &Subscriber<Ipc, Self, H>,
    ) -> Result<Option<Sample<Ipc, Self, H>>, iceoryx2::port::ReceiveError>;

    /// The payload of a received sample.
    fn payload<H: Header>(sample: &Sample<Ipc, Self, H>) -> &Self;
}

/// What a header of a service may be (`()` for records without one).
pub trait Header: Debug + ZeroCopySend + Copy + Default + 'static {}
impl<H: Debug + ZeroCopySend + Copy + Default + 'static> Header for H {}

impl<T: Debug + ZeroCopySend + Copy + 'static> Payload for T {
    fn open<H: Header>(
        builder: Builder<T, H, Ipc>,
    ) -> Result<publish_subscribe::PortFactory<Ipc, T, H>, PublishSubscribeOpenOrCreateError> {
        builder.open_or_create()
    }

    fn size_publisher<'a, H: Header>(
        builder: PortFactoryPublisher<'a, Ipc, T, H>,
        _max_len: usize,
    ) -> PortFactoryPublisher<'a, Ipc, T, H> {
        builder
    }

    fn send<H: Header>(
        publisher: &Publisher<Ipc, T, H>,
        service: &str,
        header: H,
        payload: &T,
    ) -> Result<usize, SendError> {
        let mut sample = publisher.loan_uninit().map_err(|source| SendError::Loan {
            service: service.to_owned(),
            source,
        })?;
        *sample.user_header_mut() = header;
        sample
            .write_payload(*payload)
            .send()
            .map_err(|source| SendError::Deliver {
                service: service.to_owned(),
                source,
            })
    }

    fn receive<H: Header>(
        subscriber: &Subscriber<Ipc, T, H>,
    ) -> Result<Option<Sample<Ipc, T, H>>, iceoryx2::port::ReceiveError> {
        subscriber.receive()
    }

    fn payload<H: Header>(sample: &Sample<Ipc, T, H>) -> &T {
        sample.payload()
    }
}

impl Payload for [f32] {
    fn open<H: Header>(
        builder: Builder<[f32], H, Ipc>,
    ) -> Result<publish_subscribe::PortFactory<Ipc, [f32], H>, PublishSubscribeOpenOrCreateError>
    {
        builder.open_or_create()
    }

    fn size_publisher<'a, H: Header>(
        builder: PortFactoryPublisher<'a, Ipc, [f32], H>,
        max_len: usize,
    ) -> PortFactoryPublisher<'a, Ipc, [f32], H> {
        builder.initial_max_slice_len(max_len).max_loaned_samples(1)
    }

    fn send<H: Header>(
        publisher: &Publisher<Ipc, [f32], H>,
        service: &str,
        header: H,
        payload: &[f32],
    ) -> Result<usize, SendError> {
        let mut sample = publisher
            .loan_slice_uninit(payload.len())
            .map_err(|source| SendError::Loan {
                service: service.to_owned(),
                source,
            })?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(payload)
            .send()
            .map_err(|source| SendError::Deliver {
                service: service.to_owned(),
                source,
            })
    }

    fn receive<H: Header>(
        subscriber: &Subscriber<Ipc, [f32], H>,
    ) -> Result<Option<Sample<Ipc, [f32], H>>, iceoryx2::port::ReceiveError> {
        subscriber.receive()
    }

    fn payload<H: Header>(sample: &Sample<Ipc, [f32], H>) -> &[f32] {
        sample.payload()
    }
}

/// Which sender a record came from: iceoryx2's id of its publisher, unique on the host, so a
/// restarted process's stream is told apart from what its predecessor left queued.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SenderId(pub u128);

fn service_name(name: &str) -> Result<ServiceName, OpenError> {
    ServiceName::new(name).map_err(|source| OpenError::Name {
        service: name.to_owned(),
        source,
    })
}

/// An event service (wake-ups, acknowledgements), with the settings of [`qos::EVENTS`].
pub struct Event {
    name: String,
    factory: event::PortFactory<Ipc>,
}

impl Event {
    /// Opens or creates the event service `name`.
    pub fn open(node: &Node<Ipc>, name: &str) -> Result<Event, OpenError> {
        let q = qos::EVENTS;
        let factory = node
            .service_builder(&service_name(name)?)
            .event()
            .max_notifiers(q.max_notifiers)
            .max_listeners(q.max_listeners)
            .max_nodes(q.max_nodes)
            .open_or_create()
            .map_err(|source| OpenError::Event {
                service: name.to_owned(),
                source,
            })?;
        Ok(Event {
            name: name.to_owned(),
            factory,
        })
    }

    /// A port that notifies the listeners.
    pub fn notifier(&self) -> Result<Signal, PortError> {
        self.port(
            self.factory.notifier_builder().create(),
            |service, source| PortError::Notifier { service, source },
        )
    }

    /// A port that sleeps until notified.
    pub fn listener(&self) -> Result<Waiter, PortError> {
        self.port(
            self.factory.listener_builder().create(),
            |service, source| PortError::Listener { service, source },
        )
    }

    /// A created port of this service, or the error `err` makes of the failure.
    fn port<T, E>(
        &self,
        made: Result<T, E>,
        err: impl FnOnce(String, E) -> PortError,
    ) -> Result<EventPort<T>, PortError> {
        let service = self.name.clone();
        match made {
            Ok(port) => Ok(EventPort { service, port }),
            Err(e) => Err(err(service, e)),
        }
    }
}

/// A port of an [`Event`]: a [`Signal`] or a [`Waiter`].
pub struct EventPort<T> {
    service: String,
    port: T,
}

/// The notifying end of an [`Event`].
pub type Signal = EventPort<Notifier<Ipc>>;

/// The sleeping end of an [`Event`].
pub type Waiter = EventPort<Listener<Ipc>>;

impl Signal {
    /// Wakes every listener.
    pub fn notify(&self) -> Result<(), SendError> {
        self.port
            .notify()
            .map(|_| ())
            .map_err(|source| SendError::Notify {
                service: self.service.clone(),
                source,
            })
    }
}

impl Waiter {
    /// Sleeps until notified or `timeout` passes; a signal cuts it short (the caller then
    /// checks for a termination request). Returns whether it was notified.
    pub fn wait(&self, timeout: Duration) -> Result<bool, WaitError> {
        match self.port.timed_wait(|_| {}, timeout) {
            Ok(n) => Ok(n > 0),
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(source) => Err(WaitError::Listen {
                service: self.service.clone(),
                source,
            }),
        }
    }

    /// Sleeps until notified, failing with [`WaitError::Timeout`] after `deadline`.
    pub fn wait_for(&self, deadline: Duration) -> Result<(), WaitError> {
        let start = Instant::now();
        while start.elapsed() < deadline {
            let slice = deadline
                .saturating_sub(start.elapsed())
                .min(Duration::from_millis(200));
            if self.wait(slice)? {
                return Ok(());
            }
        }
        Err(WaitError::Timeout {
            service: self.service.clone(),
            received: 0,
            expected: 1,
            waited: start.elapsed(),
        })
    }
}

/// A publish-subscribe service of `P` with header `H`, opened with one [`Qos`] of
/// [`super::qos`].
pub struct Service<P: Payload + ?Sized, H: Header = ()> {
    name: String,
    qos: Qos,
    max_len: usize,
    factory: publish_subscribe::PortFactory<Ipc, P, H>,
    wake: Option<Event>,
}

impl<P: Payload + ?Sized, H: Header> Service<P, H> {
    /// Opens or creates the service `name` with the settings `qos` and, if they name one, its
    /// wake-up event. `max_len` sizes a slice service's payload (a record service ignores it).
    pub fn open(
        node: &Node<Ipc>,
        name: &str,
        qos: &Qos,
        max_len: usize,
    ) -> Result<Self, OpenError> {
        let mut builder = node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<P>()
            .user_header::<H>()
            .enable_safe_overflow(qos.delivery == Delivery::Latest)
            .subscriber_max_buffer_size(qos.subscriber_buffer)
            .history_size(qos.history)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes);
        if let Some(n) = qos.max_borrowed {
            builder = builder.subscriber_max_borrowed_samples(n);
        }
        let factory = P::open(builder).map_err(|source| OpenError::PublishSubscribe {
            service: name.to_owned(),
            source,
        })?;
        let wake = match qos.wake {
            Wake::None => None,
            Wake::Shared(event) => Some(Event::open(node, event)?),
            Wake::Own => Some(Event::open(node, &format!("{name}/wake"))?),
        };
        Ok(Service {
            name: name.to_owned(),
            qos: *qos,
            max_len,
            factory,
            wake,
        })
    }

    /// The service's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A sender. On a lossless service it waits for a full receiver up to the backpressure
    /// timeout, never overwriting or silently discarding a record.
    pub fn sender(&self) -> Result<Sender<P, H>, PortError> {
        let mut builder = P::size_publisher(self.factory.publisher_builder(), self.max_len);
        if let Delivery::Lossless {
            backpressure_timeout,
        } = self.qos.delivery
        {
            builder = builder
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                    if info.elapsed_time < backpressure_timeout {
                        // Give the receiver the core instead of spinning on it.
                        std::thread::yield_now();
                        BackpressureAction::Retry
                    } else {
                        BackpressureAction::DiscardDataAndFail
                    }
                });
        }
        let publisher = builder.create().map_err(|source| PortError::Publisher {
            service: self.name.clone(),
            source,
        })?;
        Ok(Sender {
            service: self.name.clone(),
            delivery: self.qos.delivery,
            publisher,
            wake: self.wake.as_ref().map(Event::notifier).transpose()?,
        })
    }

    /// A receiver, and the listener its senders wake if the service has a wake-up event.
    pub fn receiver(&self) -> Result<Receiver<P, H>, PortError> {
        let subscriber = self
            .factory
            .subscriber_builder()
            .create()
            .map_err(|source| PortError::Subscriber {
                service: self.name.clone(),
                source,
            })?;
        Ok(Receiver {
            service: self.name.clone(),
            subscriber,
            wake: self.wake.as_ref().map(Event::listener).transpose()?,
        })
    }
}

/// The sending end of a [`Service`].
pub struct Sender<P: Payload + ?Sized, H: Header = ()> {
    service: String,
    delivery: Delivery,
    publisher: Publisher<Ipc, P, H>,
    wake: Option<Signal>,
}

impl<P: Payload + ?Sized, H: Header> Sender<P, H> {
    /// This sender's id, as its receivers see it ([`Receiver::drain_from`]).
    pub fn id(&self) -> SenderId {
        SenderId(self.publisher.id().value())
    }

    /// Sends `header` and `payload` (written once, straight into shared memory) and wakes the
    /// receivers.
    ///
    /// On a lossless service a full receiver makes it wait (up to the backpressure timeout,
    /// then [`SendError::Deliver`]), and a record delivered to nobody is retried: a subscriber
    /// attaches to a new publisher only on its next receive, and until then iceoryx2 calls
    /// "delivered to nobody" a success. After the backpressure timeout that is
    /// [`SendError::NoReceiver`]. On a latest-value service a record nobody takes is gone.
    pub fn send_with(&self, header: H, payload: &P) -> Result<(), SendError> {
        let start = Instant::now();
        loop {
            let delivered = P::send(&self.publisher, &self.service, header, payload)?;
            if let Some(w) = &self.wake {
                w.notify()?;
            }
            let Delivery::Lossless {
                backpressure_timeout,
            } = self.delivery
            else {
                return Ok(());
            };
            if delivered > 0 {
                return Ok(());
            }
            if start.elapsed() >= backpressure_timeout {
                return Err(SendError::NoReceiver {
                    service: self.service.clone(),
                    waited: start.elapsed(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Connects receivers that appeared since the last send (and hands them the history).
    pub fn update_connections(&self) -> Result<(), SendError> {
        self.publisher
            .update_connections()
            .map_err(|source| SendError::Connect {
                service: self.service.clone(),
                source,
            })
    }
}

impl<P: Payload + Copy> Sender<P, ()> {
    /// Sends one record (see [`Sender::send_with`]).
    pub fn send(&self, record: P) -> Result<(), SendError> {
        self.send_with((), &record)
    }
}

/// The receiving end of a [`Service`].
pub struct Receiver<P: Payload + ?Sized, H: Header = ()> {
    service: String,
    subscriber: Subscriber<Ipc, P, H>,
    wake: Option<Waiter>,
}

impl<P: Payload + ?Sized, H: Header> Receiver<P, H> {
    fn next(&self) -> Result<Option<Sample<Ipc, P, H>>, ReceiveError> {
        P::receive(&self.subscriber).map_err(|source| ReceiveError::Receive {
            service: self.service.clone(),
            source,
        })
    }

    /// Hands every waiting message, in order, with its sender, to `f`; returns how many.
    pub fn drain_from(&self, mut f: impl FnMut(SenderId, &H, &P)) -> Result<u64, ReceiveError> {
        let mut n = 0;
        while let Some(s) = self.next()? {
            f(
                SenderId(s.origin().value()),
                s.user_header(),
                P::payload(&s),
            );
            n += 1;
        }
        Ok(n)
    }

    /// Hands every waiting message, in order, to `f`; returns how many.
    pub fn drain_with(&self, mut f: impl FnMut(&H, &P)) -> Result<u64, ReceiveError> {
        self.drain_from(|_, h, p| f(h, p))
    }

    /// Whether messages are waiting.
    pub fn has_records(&self) -> Result<bool, ReceiveError> {
        self.subscriber
            .has_samples()
            .map_err(|source| ReceiveError::Connect {
                service: self.service.clone(),
                source,
            })
    }

    /// Sleeps until a sender wakes this receiver or `timeout` passes (no busy polling); a
    /// service without a wake-up event just sleeps. A signal cuts the sleep short (the caller
    /// then checks for a termination request).
    pub fn wait(&self, timeout: Duration) -> Result<(), WaitError> {
        match &self.wake {
            Some(w) => w.wait(timeout).map(|_| ()),
            None => {
                std::thread::sleep(timeout);
                Ok(())
            }
        }
    }
}

impl<P: Payload + Copy> Receiver<P, ()> {
    /// Takes the oldest waiting record, if any, with its sender (a copy; the shared-memory
    /// slot is released).
    pub fn take_from(&self) -> Result<Option<(SenderId, P)>, ReceiveError> {
        Ok(self
            .next()?
            .map(|s| (SenderId(s.origin().value()), *s.payload())))
    }

    /// Takes the oldest waiting record, if any.
    pub fn try_take(&self) -> Result<Option<P>, ReceiveError> {
        Ok(self.take_from()?.map(|(_, r)| r))
    }

    /// Hands every waiting record, in order, to `f`; returns how many.
    pub fn drain(&self, mut f: impl FnMut(&P)) -> Result<u64, ReceiveError> {
        self.drain_from(|_, _, r| f(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iox::prefix::in_fresh_run;
    use crate::iox::run::PriorityHeader;

    #[test]
    fn a_slice_service_carries_header_and_payload_and_refuses_an_oversized_one() {
        in_fresh_run("slices", |_, node| {
            let service =
                Service::<[f32], PriorityHeader>::open(node, "t/slices", &qos::PRIORITIES, 8)
                    .unwrap();
            let rx = service.receiver().unwrap();
            let tx = service.sender().unwrap();
            for n in 1..=3u32 {
                let data: Vec<f32> = (0..2 * n).map(|i| i as f32 + n as f32).collect();
                let h = PriorityHeader { count: n, _pad: 0 };
                tx.send_with(h, &data).unwrap();
            }
            let mut got = Vec::new();
            let n = rx
                .drain_with(|h, data| got.push((h.count, data.to_vec())))
                .unwrap();
            assert_eq!(n, 3);
            for (count, data) in got.iter() {
                let want: Vec<f32> = (0..2 * count).map(|i| (i + count) as f32).collect();
                assert_eq!(data, &want);
            }
            assert!(!rx.has_records().unwrap());
            let too_long = vec![0.0; 9];
            assert!(matches!(
                tx.send_with(PriorityHeader::default(), &too_long),
                Err(SendError::Loan { .. })
            ));
        });
    }

    #[test]
    fn a_receiver_tells_its_senders_apart() {
        in_fresh_run("senders", |_, node| {
            let service = Service::<u64>::open(node, "t/senders", &qos::EPISODES, 0).unwrap();
            let rx = service.receiver().unwrap();
            let (a, b) = (service.sender().unwrap(), service.sender().unwrap());
            assert_ne!(a.id(), b.id());
            a.send(1).unwrap();
            b.send(2).unwrap();
            a.send(3).unwrap();
            let mut from = Vec::new();
            while let Some((id, r)) = rx.take_from().unwrap() {
                from.push((id == a.id(), id == b.id(), r));
            }
            from.sort_by_key(|x| x.2);
            assert_eq!(
                from,
                vec![(true, false, 1), (false, true, 2), (true, false, 3)]
            );
        });
    }

    #[test]
    fn a_latest_value_service_keeps_the_newest_and_never_blocks() {
        in_fresh_run("latest", |_, node| {
            let service = Service::<u64>::open(node, "t/latest", &qos::ACKS, 0).unwrap();
            let rx = service.receiver().unwrap();
            let tx = service.sender().unwrap();
            let sent = 3 * qos::ACKS.subscriber_buffer as u64;
            for i in 0..sent {
                tx.send(i).unwrap();
            }
            let mut got = Vec::new();
            rx.drain(|r| got.push(*r)).unwrap();
            assert_eq!(
                got.len(),
                qos::ACKS.subscriber_buffer,
                "the oldest gave way"
            );
            assert_eq!(got.last(), Some(&(sent - 1)), "the newest is kept");
        });
    }

    #[test]
    fn a_lossless_record_nobody_takes_is_an_error_not_a_silent_loss() {
        in_fresh_run("nobody", |_, node| {
            // The batch requests' settings with a short timeout, so the test does not wait 5 s.
            let quick = Qos {
                delivery: Delivery::Lossless {
                    backpressure_timeout: Duration::from_millis(50),
                },
                ..qos::BATCH_REQUESTS
            };
            let service = Service::<u64>::open(node, "t/nobody", &quick, 0).unwrap();
            let tx = service.sender().unwrap();
            assert!(matches!(tx.send(7), Err(SendError::NoReceiver { .. })));
        });
    }
}
