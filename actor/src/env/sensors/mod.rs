//! The simulated sensors: Cam1, the wrist depth camera ([`cam1`]), and Cam2, the side
//! cross-section camera ([`cam2`]). κ needs no sensor: it is the pile's surface-to-volume ratio
//! ([`crate::env::settings::Shape::kappa`]).
pub mod cam1;
pub mod cam2;
