//! End-to-end tests of the `jalmtp` binary, one module per subcommand, in one test binary so
//! the build links (and stores) one large executable instead of nine.

mod common;

mod bench;
mod crash;
mod demo;
#[cfg(feature = "wgpu")]
mod device;
mod eval;
mod experiment;
mod fuzz;
mod harden;
mod inspect;
mod library;
mod plot;
mod plot_scenes;
mod predict;
mod pretrained;
mod proposals;
mod simulate;
mod stats;
mod train;
