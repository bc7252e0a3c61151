//! Putting one stream's records back in sequence order before the replay sees them.
//!
//! After a joined host's bridge restarts, an actor's send that was blocked on the dead bridge
//! reaches the new one before the actor's resends of what the old one lost: the record comes
//! ahead of a hole. Handed on as it is, the replay would count the hole as missing records and
//! then the resends as duplicates. [`Reorder`] holds it until the hole fills, and gives up on a
//! hole (the replay then counts it) only when too much waits or the oldest waited too long.
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// One stream's reordering.
#[derive(Debug)]
pub struct Reorder<T> {
    /// The next sequence number to hand on.
    next: u64,
    /// Records ahead of `next`, by sequence number, with when they came.
    held: BTreeMap<u64, (T, Instant)>,
    max_held: usize,
    hold_limit: Duration,
}

/// What taking a record did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Taken {
    /// It came ahead of a hole and waits.
    pub held: bool,
    /// Sequence numbers given up on (handed on as missing).
    pub holes: u64,
}

impl<T> Reorder<T> {
    /// A stream starting at 0 that holds at most `max_held` records, none longer than
    /// `hold_limit`.
    pub fn new(max_held: usize, hold_limit: Duration) -> Reorder<T> {
        Reorder {
            next: 0,
            held: BTreeMap::new(),
            max_held,
            hold_limit,
        }
    }

    /// Records waiting.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Takes record `seq` (`item`); appends to `out`, in order, what may go on now. A record
    /// behind `next` goes on at once: it is a resend the replay already has (and counts).
    pub fn take(&mut self, seq: u64, item: T, now: Instant, out: &mut Vec<T>) -> Taken {
        if seq > self.next {
            self.held.insert(seq, (item, now));
            let holes = if self.held.len() > self.max_held {
                self.skip_hole(out)
            } else {
                0
            };
            return Taken { held: true, holes };
        }
        out.push(item);
        if seq == self.next {
            self.next += 1;
        }
        self.release(out);
        Taken::default()
    }

    /// Gives up on the hole before the oldest held record if that has waited longer than the
    /// hold limit; returns the sequence numbers given up on.
    pub fn release_overdue(&mut self, now: Instant, out: &mut Vec<T>) -> u64 {
        let overdue = self
            .held
            .first_key_value()
            .is_some_and(|(_, (_, t))| now.duration_since(*t) > self.hold_limit);
        if overdue { self.skip_hole(out) } else { 0 }
    }

    /// How long the record right after the hole has waited (none waits: `None`): the hole's
    /// age, the clock [`Self::release_overdue`] goes by too.
    pub fn waiting_for(&self, now: Instant) -> Option<Duration> {
        self.held
            .first_key_value()
            .map(|(_, (_, t))| now.duration_since(*t))
    }

    /// The next sequence number it waits for.
    pub fn next(&self) -> u64 {
        self.next
    }

    fn release(&mut self, out: &mut Vec<T>) {
        while let Some(entry) = self.held.first_entry() {
            if *entry.key() > self.next {
                break;
            }
            let (seq, (item, _)) = entry.remove_entry();
            out.push(item);
            self.next = self.next.max(seq + 1);
        }
    }

    fn skip_hole(&mut self, out: &mut Vec<T>) -> u64 {
        let Some((&first, _)) = self.held.first_key_value() else {
            return 0;
        };
        let holes = first - self.next;
        self.next = first;
        self.release(out);
        holes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(r: &mut Reorder<u64>, seqs: &[u64], now: Instant) -> (Vec<u64>, u64) {
        let mut out = Vec::new();
        let mut holes = 0;
        for &s in seqs {
            holes += r.take(s, s, now, &mut out).holes;
        }
        (out, holes)
    }

    #[test]
    fn in_order_records_pass_and_a_record_ahead_waits_for_the_resends() {
        let now = Instant::now();
        let mut r = Reorder::new(100, Duration::from_secs(20));
        assert_eq!(feed(&mut r, &[0, 1, 2], now), (vec![0, 1, 2], 0));
        // The bridge died after 2; 5 was blocked in the actor and comes first; the actor then
        // resends from what was durable (1) on.
        let (out, holes) = feed(&mut r, &[5], now);
        assert_eq!((out, holes, r.held()), (vec![], 0, 1));
        // How long the hole has kept 5 waiting (the hub asks for resends after a while).
        let later = now + Duration::from_secs(3);
        assert_eq!(r.waiting_for(later), Some(Duration::from_secs(3)));
        let (out, holes) = feed(&mut r, &[1, 2, 3, 4, 5, 6], now);
        // 1 and 2 are resends the replay already has (it counts them as duplicates); 5 once
        // from the hold and once resent.
        assert_eq!(out, vec![1, 2, 3, 4, 5, 5, 6]);
        assert_eq!((holes, r.held(), r.next()), (0, 0, 7));
        assert_eq!(r.waiting_for(later), None);
    }

    #[test]
    fn a_hole_is_given_up_on_when_too_much_waits_or_too_long() {
        let now = Instant::now();
        let mut r = Reorder::new(2, Duration::from_secs(20));
        let (out, holes) = feed(&mut r, &[0, 3, 4, 5], now);
        // Three held is one too many: 1 and 2 are given up on, 3..=5 go on.
        assert_eq!((out, holes, r.held()), (vec![0, 3, 4, 5], 2, 0));

        let mut r = Reorder::new(100, Duration::from_secs(20));
        let (out, _) = feed(&mut r, &[0, 2, 3], now);
        assert_eq!(out, vec![0]);
        let mut out = Vec::new();
        assert_eq!(r.release_overdue(now + Duration::from_secs(5), &mut out), 0);
        assert!(out.is_empty(), "not overdue yet");
        assert_eq!(
            r.release_overdue(now + Duration::from_secs(21), &mut out),
            1
        );
        assert_eq!((out, r.next()), (vec![2, 3], 4));
    }
}
