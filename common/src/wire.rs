//! Records that cross process boundaries through iceoryx2 shared memory.
//!
//! Every type here is `#[repr(C)]`, holds no pointers, derives `ZeroCopySend` and carries a stable
//! `type_name`, so two processes built from the same sources agree on its layout and iceoryx2
//! refuses to connect ports whose payload types differ.
use iceoryx2::prelude::ZeroCopySend;

/// A self-checking record used to prove a transport end to end (the wiring test and
/// `supervisor selfcheck`): it carries its sequence number, its sender and a payload derived from
/// both, so the receiver can tell a lost, reordered or corrupted record from a good one.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::ProbeRecord.v1")]
#[repr(C)]
pub struct ProbeRecord {
    /// Position of this record in the sender's stream, from 0.
    pub seq: u64,
    /// Process id of the sender.
    pub sender_pid: u32,
    /// Explicit padding so the layout has no implicit holes.
    pub _pad: u32,
    /// Payload: `values[i] = seq as f32 * 0.5 + i as f32`.
    pub values: [f32; 8],
    /// FNV-1a hash of `seq`, `sender_pid` and the payload bits.
    pub checksum: u64,
}

impl ProbeRecord {
    /// The record a sender with `sender_pid` publishes at position `seq`.
    pub fn new(seq: u64, sender_pid: u32) -> Self {
        let mut values = [0.0f32; 8];
        for (i, v) in values.iter_mut().enumerate() {
            *v = seq as f32 * 0.5 + i as f32;
        }
        let mut r = Self {
            seq,
            sender_pid,
            _pad: 0,
            values,
            checksum: 0,
        };
        r.checksum = r.compute_checksum();
        r
    }

    /// The checksum the record's fields imply.
    pub fn compute_checksum(&self) -> u64 {
        let mut h = Fnv1a::new();
        h.write(&self.seq.to_le_bytes());
        h.write(&self.sender_pid.to_le_bytes());
        for v in &self.values {
            h.write(&v.to_bits().to_le_bytes());
        }
        h.finish()
    }

    /// Whether the record is the one [`ProbeRecord::new`] makes for its `seq` and sender.
    pub fn is_intact(&self) -> bool {
        *self == Self::new(self.seq, self.sender_pid)
    }
}

/// FNV-1a, 64 bit: a small, dependency-free checksum for wire records (not cryptographic).
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Fnv1a {
    /// A hasher in its initial state.
    pub fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash of everything fed so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_published_test_vector() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (reference vectors of the FNV authors).
        let mut h = Fnv1a::new();
        h.write(b"a");
        assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn a_corrupted_probe_is_detected() {
        let good = ProbeRecord::new(7, 42);
        assert!(good.is_intact());
        let mut bad = good;
        bad.values[3] += 1.0;
        assert!(!bad.is_intact());
        let mut bad = good;
        bad.checksum ^= 1;
        assert!(!bad.is_intact());
    }
}
