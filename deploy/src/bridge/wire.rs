//! What the bridge sends over zenoh: a message is a run of frames (`tag: u8`, `len: u32` LE,
//! `len` bytes); the fixed records travel as their `#[repr(C)]` bytes ([`Pod`]), weights as a
//! small header and their values. Every read checks lengths and tags and refuses what does not
//! fit ([`WireError`]); nothing here panics on what the network brings.
use pour_common::iox::StatsRecord;
use pour_common::iox::run::Ack;
use pour_common::wire::{EpisodeRecord, MAX_ACTION, MAX_OBS, TransitionRecord};
use pour_common::{Algo, ObsMode, Weights};

/// A bridge message that does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The message ends inside a frame.
    #[error("a bridge message ends inside a frame ({needed} bytes needed, {left} left)")]
    Truncated {
        /// Bytes the frame needs.
        needed: usize,
        /// Bytes left.
        left: usize,
    },
    /// A frame's tag names nothing.
    #[error("unknown bridge frame tag {0}")]
    Tag(u8),
    /// A frame's length does not match its kind.
    #[error("a bridge frame of kind {tag} has {len} bytes, not {want}")]
    Length {
        /// The frame's tag.
        tag: u8,
        /// Its length.
        len: usize,
        /// The length its kind has.
        want: usize,
    },
    /// A weights message names an unknown algorithm or observation mode, or its length is not
    /// whole values.
    #[error("a weights message is malformed: {0}")]
    Weights(&'static str),
}

/// A plain record that travels as its bytes.
///
/// # Safety
/// Implement only for `#[repr(C)]` types made of integers and floats with explicit padding
/// fields: no implicit padding (its bytes are all initialised) and every bit pattern a valid
/// value (bytes from the network can be read as one). `pod_types_have_no_implicit_padding`
/// checks the sizes.
pub unsafe trait Pod: Copy + 'static {}

// SAFETY: each is #[repr(C)] of u32/u64/u128/f32/f64 fields with explicit padding; the test
// below checks that their sizes are the sums of their fields. (A `TransitionRecord` is written
// field by field, [`write_transition`], to send only the used part of its observations.)
unsafe impl Pod for EpisodeRecord {}
unsafe impl Pod for StatsRecord {}
unsafe impl Pod for Ack {}

/// The bytes of `v`.
pub fn bytes_of<T: Pod>(v: &T) -> &[u8] {
    // SAFETY: `T: Pod` has no uninitialised bytes; the slice covers exactly `v`.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

/// A `T` read from exactly its bytes; `None` for another length.
pub fn read_pod<T: Pod>(b: &[u8]) -> Option<T> {
    (b.len() == size_of::<T>())
        // SAFETY: the length is right and every bit pattern is a valid `T` (`Pod`).
        .then(|| unsafe { std::ptr::read_unaligned(b.as_ptr().cast::<T>()) })
}

/// One frame of a bridge message.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    /// Joined → main: the joined bridge started (its incarnation, ns since the epoch): the hub
    /// sends it the latest weights again.
    Hello(u64),
    /// Joined → main: the joined bridge is alive (about once a second).
    Alive,
    /// Joined → main: a transition of the stream `stream` (the actor's transitions sender on
    /// its host).
    Transition(u128, Box<TransitionRecord>),
    /// Joined → main: an episode summary.
    Episode(EpisodeRecord),
    /// Joined → main: an actor's stats record.
    Stats(StatsRecord),
    /// Joined → main: its supervisor's [`super::ActorTotals`] by actor id (JSON).
    Totals(Vec<u8>),
    /// Joined → main: the joined host has stopped in order (its actors are done).
    Stopped,
    /// Main → joined: an ack of the replay, its stream translated to the joined host's.
    Ack(Ack),
    /// Main → joined: the hub's incarnation (a changed one: the hub restarted).
    Heartbeat(u64),
    /// Main → joined: stop in order.
    Stop,
    /// Main → joined: records of the host's did not come (a message lost on the way, e.g. when
    /// zenoh replaced a broken link): its bridge shows its actors a new incarnation, and they
    /// send again everything the replay has not made durable.
    Resend,
    /// Main → joined: the hub has the host's [`Frame::Stopped`] (and the totals before it): its
    /// bridge may close. Over QUIC, closing drops what is still unsent, so a bridge that closed
    /// right after its last put could lose its final totals; it sends them again until this
    /// comes.
    Bye,
}

const HELLO: u8 = 1;
const ALIVE: u8 = 2;
const TRANSITION: u8 = 3;
const EPISODE: u8 = 4;
const STATS: u8 = 5;
const STOPPED: u8 = 6;
const TOTALS: u8 = 7;
const ACK: u8 = 10;
const HEARTBEAT: u8 = 11;
const STOP: u8 = 12;
const RESEND: u8 = 13;
const BYE: u8 = 14;

fn put(out: &mut Vec<u8>, tag: u8, parts: &[&[u8]]) {
    let len: usize = parts.iter().map(|p| p.len()).sum();
    out.push(tag);
    out.extend_from_slice(&(len as u32).to_le_bytes());
    for p in parts {
        out.extend_from_slice(p);
    }
}

impl Frame {
    /// Appends the frame to `out`.
    pub fn write(&self, out: &mut Vec<u8>) {
        match self {
            Frame::Hello(i) => put(out, HELLO, &[&i.to_le_bytes()]),
            Frame::Alive => put(out, ALIVE, &[]),
            Frame::Transition(s, r) => {
                let mut body = Vec::with_capacity(TRANSITION_HEAD + 8 * r.obs_dim as usize);
                body.extend_from_slice(&s.to_le_bytes());
                write_transition(r, &mut body);
                put(out, TRANSITION, &[&body]);
            }
            Frame::Episode(e) => put(out, EPISODE, &[bytes_of(e)]),
            Frame::Stats(r) => put(out, STATS, &[bytes_of(r)]),
            Frame::Totals(json) => put(out, TOTALS, &[json]),
            Frame::Stopped => put(out, STOPPED, &[]),
            Frame::Ack(a) => put(out, ACK, &[bytes_of(a)]),
            Frame::Heartbeat(i) => put(out, HEARTBEAT, &[&i.to_le_bytes()]),
            Frame::Stop => put(out, STOP, &[]),
            Frame::Resend => put(out, RESEND, &[]),
            Frame::Bye => put(out, BYE, &[]),
        }
    }

    /// Every frame of `msg`, in order; the first malformed one ends the read with its error.
    pub fn read_all(mut msg: &[u8]) -> Result<Vec<Frame>, WireError> {
        let mut frames = Vec::new();
        while !msg.is_empty() {
            if msg.len() < 5 {
                return Err(WireError::Truncated {
                    needed: 5,
                    left: msg.len(),
                });
            }
            let tag = msg[0];
            let len = u32::from_le_bytes([msg[1], msg[2], msg[3], msg[4]]) as usize;
            let rest = &msg[5..];
            if rest.len() < len {
                return Err(WireError::Truncated {
                    needed: len,
                    left: rest.len(),
                });
            }
            let (body, tail) = rest.split_at(len);
            frames.push(Frame::read(tag, body)?);
            msg = tail;
        }
        Ok(frames)
    }

    fn read(tag: u8, body: &[u8]) -> Result<Frame, WireError> {
        fn pod<T: Pod>(tag: u8, b: &[u8]) -> Result<T, WireError> {
            read_pod(b).ok_or(WireError::Length {
                tag,
                len: b.len(),
                want: size_of::<T>(),
            })
        }
        fn word(tag: u8, b: &[u8]) -> Result<u64, WireError> {
            pod::<u64>(tag, b)
        }
        fn empty(tag: u8, b: &[u8], f: Frame) -> Result<Frame, WireError> {
            if b.is_empty() {
                Ok(f)
            } else {
                Err(WireError::Length {
                    tag,
                    len: b.len(),
                    want: 0,
                })
            }
        }
        Ok(match tag {
            HELLO => Frame::Hello(word(tag, body)?),
            ALIVE => empty(tag, body, Frame::Alive)?,
            TRANSITION => {
                let (stream, record) = read_transition(body).ok_or(WireError::Length {
                    tag,
                    len: body.len(),
                    want: TRANSITION_HEAD,
                })?;
                Frame::Transition(stream, record)
            }
            EPISODE => Frame::Episode(pod(tag, body)?),
            STATS => Frame::Stats(pod(tag, body)?),
            STOPPED => empty(tag, body, Frame::Stopped)?,
            TOTALS => Frame::Totals(body.to_vec()),
            ACK => Frame::Ack(pod(tag, body)?),
            HEARTBEAT => Frame::Heartbeat(word(tag, body)?),
            STOP => empty(tag, body, Frame::Stop)?,
            RESEND => empty(tag, body, Frame::Resend)?,
            BYE => empty(tag, body, Frame::Bye)?,
            other => return Err(WireError::Tag(other)),
        })
    }
}

/// Bytes of a transition frame before its observations: the stream, the record's fixed fields
/// and its action.
const TRANSITION_HEAD: usize = 16 + 44 + 4 * MAX_ACTION;

/// Writes `r`'s fields, its action and the used part of its observations (`obs_dim` values
/// each), little-endian.
fn write_transition(r: &TransitionRecord, out: &mut Vec<u8>) {
    out.extend_from_slice(&r.actor.to_le_bytes());
    out.extend_from_slice(&r.step.to_le_bytes());
    out.extend_from_slice(&r.episode.to_le_bytes());
    out.extend_from_slice(&r.policy_version.to_le_bytes());
    out.extend_from_slice(&r.seq.to_le_bytes());
    out.extend_from_slice(&r.obs_dim.to_le_bytes());
    out.extend_from_slice(&r.action_dim.to_le_bytes());
    out.extend_from_slice(&r.flags.to_le_bytes());
    out.extend_from_slice(&r.reward.to_le_bytes());
    let d = (r.obs_dim as usize).min(MAX_OBS);
    for v in r.action.iter().chain(&r.obs[..d]).chain(&r.next_obs[..d]) {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Reads a transition frame's body; `None` when its length does not match its `obs_dim` (or
/// that is beyond [`MAX_OBS`]).
fn read_transition(b: &[u8]) -> Option<(u128, Box<TransitionRecord>)> {
    let head = b.get(..TRANSITION_HEAD)?;
    let mut at = 0;
    let mut take = |n: usize| {
        let s = &head[at..at + n];
        at += n;
        s
    };
    let stream = u128::from_le_bytes(take(16).try_into().ok()?);
    let mut r = Box::new(TransitionRecord::zeroed());
    r.actor = u32::from_le_bytes(take(4).try_into().ok()?);
    r.step = u32::from_le_bytes(take(4).try_into().ok()?);
    r.episode = u64::from_le_bytes(take(8).try_into().ok()?);
    r.policy_version = u64::from_le_bytes(take(8).try_into().ok()?);
    r.seq = u64::from_le_bytes(take(8).try_into().ok()?);
    r.obs_dim = u16::from_le_bytes(take(2).try_into().ok()?);
    r.action_dim = u16::from_le_bytes(take(2).try_into().ok()?);
    r.flags = u32::from_le_bytes(take(4).try_into().ok()?);
    r.reward = f32::from_le_bytes(take(4).try_into().ok()?);
    let d = r.obs_dim as usize;
    if d > MAX_OBS || b.len() != TRANSITION_HEAD + 8 * d {
        return None;
    }
    let mut values = b[TRANSITION_HEAD - 4 * MAX_ACTION..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    for v in r.action.iter_mut() {
        *v = values.next()?;
    }
    for v in r.obs[..d].iter_mut().chain(r.next_obs[..d].iter_mut()) {
        *v = values.next()?;
    }
    Some((stream, r))
}

// SAFETY: a u64 is plain bytes.
unsafe impl Pod for u64 {}

/// A weights message: the version, when the hub sent it (ns since the epoch, for the latency
/// figure), the algorithm and observation mode (indices into [`Algo::ALL`], [`ObsMode::ALL`]),
/// then the values.
pub fn write_weights(w: &Weights, sent_ns: u64, out: &mut Vec<u8>) {
    out.clear();
    let algo = Algo::ALL.iter().position(|a| *a == w.algo).unwrap_or(0) as u32;
    let obs = ObsMode::ALL.iter().position(|m| *m == w.obs).unwrap_or(0) as u32;
    out.extend_from_slice(&w.version.to_le_bytes());
    out.extend_from_slice(&sent_ns.to_le_bytes());
    out.extend_from_slice(&algo.to_le_bytes());
    out.extend_from_slice(&obs.to_le_bytes());
    for v in &w.data {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Reads a weights message: the weights and when the hub sent them.
pub fn read_weights(msg: &[u8]) -> Result<(Weights, u64), WireError> {
    if msg.len() < 24 || !(msg.len() - 24).is_multiple_of(4) {
        return Err(WireError::Weights("not a header and whole f32 values"));
    }
    let u64_at = |i: usize| u64::from_le_bytes(msg[i..i + 8].try_into().expect("8 bytes"));
    let u32_at = |i: usize| u32::from_le_bytes(msg[i..i + 4].try_into().expect("4 bytes"));
    let algo = *Algo::ALL
        .get(u32_at(16) as usize)
        .ok_or(WireError::Weights("unknown algorithm"))?;
    let obs = *ObsMode::ALL
        .get(u32_at(20) as usize)
        .ok_or(WireError::Weights("unknown observation mode"))?;
    let data = msg[24..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    Ok((
        Weights {
            version: u64_at(0),
            algo,
            obs,
            data,
        },
        u64_at(8),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pour_common::iox::{ProcessState, Role};

    #[test]
    fn pod_types_have_no_implicit_padding() {
        // Each size is the sum of the type's fields: no byte is padding the compiler added.
        assert_eq!(TransitionRecord::zeroed().action.len(), MAX_ACTION);
        assert_eq!(size_of::<EpisodeRecord>(), 4 * 2 + 8 * 3 + 4 * 8 + 4 * 4);
        assert_eq!(size_of::<Ack>(), 16 + 4 * 4 + 8 * 4);
        let stats_fields = 4 * 4 + 8 * 26;
        assert_eq!(size_of::<StatsRecord>(), stats_fields);
    }

    #[test]
    fn frames_round_trip_and_malformed_messages_are_refused() {
        let mut t = TransitionRecord::zeroed();
        t.seq = 7;
        t.actor = 3;
        t.obs_dim = 5;
        t.action_dim = 2;
        t.obs[1] = 2.5;
        t.next_obs[4] = -1.0;
        t.action[1] = 0.25;
        t.reward = -3.0;
        t.flags = 1;
        let frames = vec![
            Frame::Hello(42),
            Frame::Alive,
            Frame::Transition(u128::MAX - 1, Box::new(t)),
            Frame::Episode(EpisodeRecord {
                actor: 3,
                outliers: 2,
                ..Default::default()
            }),
            Frame::Stats(StatsRecord::new(Role::Actor, 3, ProcessState::Running)),
            Frame::Totals(b"{}".to_vec()),
            Frame::Stopped,
            Frame::Ack(Ack {
                stream: 9,
                taken: 5,
                ..Default::default()
            }),
            Frame::Heartbeat(11),
            Frame::Stop,
            Frame::Resend,
            Frame::Bye,
        ];
        let mut msg = Vec::new();
        for f in &frames {
            f.write(&mut msg);
        }
        assert_eq!(Frame::read_all(&msg).unwrap(), frames);
        // Cut anywhere inside: refused, never a panic.
        for cut in [1, 4, 5, 20, msg.len() - 1] {
            assert!(Frame::read_all(&msg[..cut]).is_err(), "cut at {cut}");
        }
        let mut bad = msg.clone();
        bad[0] = 99;
        assert_eq!(Frame::read_all(&bad), Err(WireError::Tag(99)));
        // A length word that lies.
        let mut lie = Vec::new();
        put(&mut lie, ACK, &[&[0u8; 3]]);
        assert!(matches!(
            Frame::read_all(&lie),
            Err(WireError::Length { tag: ACK, .. })
        ));
        // A transition whose obs_dim claims more values than it carries, or more than fit.
        for dim in [6u16, u16::MAX] {
            let mut msg = Vec::new();
            Frame::Transition(1, Box::new(t)).write(&mut msg);
            msg[5 + 16 + 32..5 + 16 + 34].copy_from_slice(&dim.to_le_bytes());
            assert!(matches!(
                Frame::read_all(&msg),
                Err(WireError::Length {
                    tag: TRANSITION,
                    ..
                })
            ));
        }
        let huge = [TRANSITION, 0xff, 0xff, 0xff, 0xff, 0];
        assert!(matches!(
            Frame::read_all(&huge),
            Err(WireError::Truncated { .. })
        ));
    }

    #[test]
    fn weights_round_trip_and_a_bad_kind_is_refused() {
        let w = Weights {
            version: 12,
            algo: Algo::Ddpg,
            obs: ObsMode::Structural,
            data: vec![1.0, -2.5, f32::MIN_POSITIVE],
        };
        let mut msg = Vec::new();
        write_weights(&w, 99, &mut msg);
        assert_eq!(read_weights(&msg).unwrap(), (w, 99));
        assert!(read_weights(&msg[..msg.len() - 1]).is_err());
        let mut bad = msg.clone();
        bad[16] = 200;
        assert!(read_weights(&bad).is_err());
        assert!(read_weights(&[0u8; 3]).is_err());
    }
}
