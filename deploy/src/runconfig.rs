//! The run config is defined once, in `pour_common::config`, and read whole by every process;
//! the supervisor resolves it with the command line and writes it to `<run-dir>/config.toml`.
pub use pour_common::config::*;
