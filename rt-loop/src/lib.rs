//! rt-loop: the 1 kHz hard real-time process that owns the motors (thesis §8–§9).
//!
//! Algorithms are plain structs over plain data ([`kinematics`], [`limits`], [`model`],
//! [`trajectory`], [`control`], [`state`], [`manual`], composed in [`controller`]); I/O sits at the edges
//! ([`io`], [`motor`]); [`cycle`] is the one short file with the loop.

pub mod control;
pub mod controller;
pub mod cycle;
pub mod io;
pub mod kinematics;
pub mod limits;
pub mod manual;
pub mod model;
pub mod motor;
pub mod relay;
pub mod relay_backup;
pub mod relay_merge;
pub mod relay_poll;
mod relay_ports;
pub mod relay_report;
pub mod relay_trace;
pub mod rt_setup;
pub mod signals;
pub mod spsc;
pub mod state;
pub mod timing;
pub mod trajectory;

pub use controller::{Controller, Output};
pub use cycle::{Options, RtLoop};
