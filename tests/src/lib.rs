//! Integration tests of pour that cross crates in one process live in `tests/tests/`; this crate
//! has no library code of its own. The tests that cross processes start the binaries and live
//! with the `supervisor` in `deploy/tests/`. The per-dependency wiring tests sit beside the
//! crate that owns each dependency (`common/tests`, `learner/tests`, `actor/tests`,
//! `replay/tests`).
#![warn(missing_docs)]
