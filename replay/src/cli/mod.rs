//! The `replay` subcommands, one file each.
pub mod bench;
pub mod inspect;
pub mod recover;
pub mod run;
pub mod selfcheck;
