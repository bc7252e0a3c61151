//! Integration tests of pour that cross crates or processes live in `tests/tests/`; this crate
//! has no library code of its own. The per-dependency wiring tests sit beside the crate that owns
//! each dependency (`common/tests`, `learner/tests`, `actor/tests`, `replay/tests`).
#![warn(missing_docs)]
