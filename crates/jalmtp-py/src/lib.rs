//! Python bindings of jalmtp: the extension module `jalmtp._jalmtp` (feature `python`, built by
//! maturin from `pyproject.toml`) and its Python-free glue ([`core`]).
//!
//! The bindings own no algorithm: reading, features, simulation, metrics, forecasts and plots
//! are the library crates' functions; this crate converts arguments and results (numpy arrays
//! in and out, moved rather than copied where the layout allows), releases the GIL while Rust
//! works and turns errors into Python exceptions carrying the Rust message.
#![warn(missing_docs)]

pub mod core;

#[cfg(feature = "python")]
mod py;

/// mimalloc, as in the `jalmtp` binary: parsing and features allocate many small, short-lived
/// buffers (BENCHMARKS.md). Only in the extension module; the glue's users choose their own.
#[cfg(feature = "python")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
