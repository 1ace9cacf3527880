//! jalmtp: multimodal motion forecasting of road agents with JAL-MTP.
//!
//! This facade re-exports the workspace's crates so users depend on one name:
//! [`data`] (formats, scenario model, lane graph, proposals, features), [`sim`] (the traffic
//! simulator), [`eval`] (metrics, prediction files, baselines) and [`model`] (the network).
#![warn(missing_docs)]

pub use jalmtp_data as data;
pub use jalmtp_eval as eval;
pub use jalmtp_model as model;
pub use jalmtp_sim as sim;
