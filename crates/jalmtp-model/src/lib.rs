//! The JAL-MTP network in burn.
#![warn(missing_docs)]

pub mod training;
