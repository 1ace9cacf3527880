//! jalmtp: multimodal motion forecasting of road agents with JAL-MTP.
//!
//! This facade re-exports the workspace's crates so users depend on one name:
//! [`data`] (formats, scenario model, lane graph, proposals, features), [`sim`] (the traffic
//! simulator), [`eval`] (metrics, prediction files, baselines), [`model`] (the network) and
//! [`plot`] (scene, horizon and training-curve figures).
#![warn(missing_docs)]

pub use jalmtp_data as data;
pub use jalmtp_eval as eval;
pub use jalmtp_model as model;
pub use jalmtp_plot as plot;
pub use jalmtp_sim as sim;
