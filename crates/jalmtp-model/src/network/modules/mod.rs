//! The encoders and the decoder of JAL-MTP, one block per file.

pub mod lane_encoder;
pub mod motion_encoder;
pub mod rla;
pub mod s2l;
pub mod selectors;
pub mod social_encoder;
pub mod social_gat;

pub use lane_encoder::LaneEncoder;
pub use motion_encoder::MotionEncoder;
pub use rla::{DecoderOutput, EncoderState, RlaDecoder};
pub use s2l::S2l;
pub use selectors::{LaneSelector, TrajectorySelector};
pub use social_encoder::SocialEncoder;
pub use social_gat::SocialGat;
