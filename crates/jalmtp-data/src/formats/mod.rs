//! File formats: each submodule reads (and, where the simulator or tests need it, writes) one
//! official format into the types of [`crate::scenario`] and [`crate::map`].

pub mod av1_csv;
pub mod av1_xml;
pub mod av2_map;
pub mod av2_scenario;
