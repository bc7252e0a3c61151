//! [`EnvConfig`]: every number of the environment, with its unit, default and source. It is the
//! `[env]` section of the one run config, defined in `pour_common::config`.
pub use pour_common::config::EnvConfig;
