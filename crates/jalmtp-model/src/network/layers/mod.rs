//! Reusable blocks: GRU cells, MLPs, 1D convolutions, masked attention.

pub mod attention;
pub mod conv;
pub mod fused;
pub mod fused_train;
pub mod gru;
pub mod mlp;

pub use attention::masked_attention;
pub use conv::{Conv1dSame, MultiScaleConv};
pub use gru::{GruCell, StackedGru};
pub use mlp::Mlp;
