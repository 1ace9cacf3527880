//! Subcommands of the `jalmtp` binary: each file parses its arguments and calls the library.

pub mod bench;
pub mod demo;
pub mod device;
pub mod eval;
pub mod experiment;
pub mod inspect;
pub mod plot;
pub mod predict;
pub mod proposals;
pub mod safety;
pub mod simulate;
pub mod stats;
pub mod train;
