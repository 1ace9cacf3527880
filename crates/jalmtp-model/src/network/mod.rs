//! The JAL-MTP network (`docs/SPEC.md`): its config, its inputs as tensors, the network read
//! top down, what it is trained towards and its loss, built from `modules/` (lane encoder,
//! social encoder, S2L, social attention, RLA encoder-decoder, selectors) made of `layers/`
//! (GRU cell, MLP, convolutions, attention, the fused CPU kernels).
//!
//! - [`config`]: [`JalMtpConfig`], the sizes, ablation switches and the [`LossConfig`].
//! - [`inputs`]: [`Inputs`], a `jalmtp_data::features::FeatureBatch` as checked tensors.
//! - [`model`]: [`JalMtp`], the forward passes ([`Output`], the scored `N x K` candidates;
//!   the final `K` are chosen by `crate::inference::select`, which the network does not import).
//! - [`targets`]: the lane closest to the ground truth ([`lane_distance`]), read by the loss and
//!   the training forward pass alike.
//! - [`loss`](mod@loss): eqs. 9-12 of the paper plus the waypoint loss.

pub mod config;
pub mod inputs;
pub mod layers;
pub mod loss;
pub mod model;
pub mod modules;
pub mod targets;

pub use config::{JalMtpConfig, LaneAttention, LossConfig, Social};
pub use inputs::Inputs;
pub use loss::{LossOutput, LossTerms, loss};
pub use model::{JalMtp, Output};
pub use targets::lane_distance;
