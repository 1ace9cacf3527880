//! Built-in traffic simulator: procedural road networks, IDM traffic, AV2 scenario output.
#![warn(missing_docs)]
