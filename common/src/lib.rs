//! The shared vocabulary of pour.
//!
//! Everything more than one process must agree on lives here: the wire records exchanged over
//! shared memory ([`wire`]) and the one function per iceoryx2 service that creates or opens it
//! ([`iox`]), so that every process builds a service with the same settings.
pub mod iox;
pub mod wire;
