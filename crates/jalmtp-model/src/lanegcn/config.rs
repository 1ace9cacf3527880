//! LaneGCN's sizes (Liang et al., ECCV 2020; uber-research/LaneGCN's `lanegcn.py` config) as a
//! serde config, with the paper's sizes as the default and smaller presets for CPU runs and
//! tests. Saved as the `model` part of a LaneGCN run's `config.json`.

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};
use crate::network::config::MAX_STEPS;

/// The `model.network` tag of a LaneGCN run config. A run config without one is JAL-MTP's
/// (every run folder written before LaneGCN existed); see [`crate::run_folder::Network`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneGcnTag {
    /// `"lanegcn"`.
    #[default]
    Lanegcn,
}

/// Sizes, radii and loss settings of the LaneGCN network (defaults: the paper's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaneGcnConfig {
    /// Always `"lanegcn"`: tells a run config's reader which network the file describes.
    pub network: LaneGcnTag,
    /// Observed steps `T_p` (the inputs' too: [`LaneGcnConfig::actor_map_sizes`]).
    pub obs_len: usize,
    /// Predicted steps `T_f` (the inputs' too).
    pub fut_len: usize,
    /// Trajectories per actor `K`.
    pub modes: usize,
    /// Channels of the actor features (`n_actor`, 128).
    pub actor_channels: usize,
    /// Channels of the lane-node features (`n_map`, 128).
    pub map_channels: usize,
    /// Channels of ActorNet's three pyramid levels (32, 64, 128); two residual blocks each,
    /// every level after the first at half the temporal resolution.
    pub pyramid: Vec<usize>,
    /// Dilations of the predecessor / successor relations (6: 1 to 32 hops; the inputs' too).
    pub num_scales: usize,
    /// Lane-graph convolutions in MapNet and again in the lane-to-lane fusion (4).
    pub map_layers: usize,
    /// Attention blocks in each of actor-to-lane, lane-to-actor and actor-to-actor (2).
    pub fusion_layers: usize,
    /// Actor-to-lane attention radius, metres (7).
    pub actor2map_dist: f32,
    /// Lane-to-actor attention radius, metres (6).
    pub map2actor_dist: f32,
    /// Actor-to-actor attention radius, metres (100).
    pub actor2actor_dist: f32,
    /// Weight of the classification (max-margin) loss (1).
    pub cls_coef: f32,
    /// Weight of the regression (smooth L1) loss (1).
    pub reg_coef: f32,
    /// Margin of the classification loss, `mgn` (0.2).
    pub margin: f32,
    /// The classification loss counts only actors whose best endpoint is within this
    /// distance of the truth, metres (`cls_th`: 2).
    pub cls_threshold: f32,
    /// ... and only the modes whose endpoint is this much farther than the best's (`cls_ignore`:
    /// 0.2 m).
    pub cls_ignore: f32,
    /// Temperature of the softmax that turns the K scores into probabilities (fitted on the
    /// validation set at the end of `jalmtp train`; 1 before).
    pub score_temperature: f32,
}

impl Default for LaneGcnConfig {
    fn default() -> Self {
        LaneGcnConfig {
            network: LaneGcnTag::Lanegcn,
            obs_len: 20,
            fut_len: 30,
            modes: 6,
            actor_channels: 128,
            map_channels: 128,
            pyramid: vec![32, 64, 128],
            num_scales: 6,
            map_layers: 4,
            fusion_layers: 2,
            actor2map_dist: 7.0,
            map2actor_dist: 6.0,
            actor2actor_dist: 100.0,
            cls_coef: 1.0,
            reg_coef: 1.0,
            margin: 0.2,
            cls_threshold: 2.0,
            cls_ignore: 0.2,
            score_temperature: 1.0,
        }
    }
}

/// Largest channel count a config may ask for.
pub const MAX_CHANNELS: usize = 1024;
/// Largest number of layers of one kind, pyramid levels, scales or modes.
pub const MAX_LAYERS: usize = 64;

impl LaneGcnConfig {
    /// The CPU preset: a quarter of the paper's channels (32; pyramid 8, 16, 32), every block,
    /// scale and radius as the paper's. About 1/16 of the paper's work per lane node; what the
    /// experiments on this project's 2-core machines train. Not the paper's model.
    pub fn cpu() -> Self {
        LaneGcnConfig {
            actor_channels: 32,
            map_channels: 32,
            pyramid: vec![8, 16, 32],
            ..Default::default()
        }
    }

    /// The sizes of the PyTorch reference's parity fixtures and of the model tests: 8
    /// channels, pyramid 4, 4, 8, two scales, 6 + 7 steps, 3 modes, two lane convolutions and
    /// one attention block of each kind. Every block is there, small.
    pub fn tiny() -> Self {
        LaneGcnConfig {
            obs_len: 6,
            fut_len: 7,
            modes: 3,
            actor_channels: 8,
            map_channels: 8,
            pyramid: vec![4, 4, 8],
            num_scales: 2,
            map_layers: 2,
            fusion_layers: 1,
            actor2actor_dist: 30.0,
            ..Default::default()
        }
    }

    /// The input sizes this network reads (its lengths and dilations), the one source the
    /// actor and lane-node inputs derive them from.
    pub fn actor_map_sizes(&self) -> jalmtp_data::features::ActorMapSizes {
        jalmtp_data::features::ActorMapSizes {
            obs_len: self.obs_len,
            fut_len: self.fut_len,
            num_scales: self.num_scales,
        }
    }

    /// Checks that every size is usable and bounded and every radius and weight finite.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(ModelError::Config(m));
        let bounded = [
            ("obs_len", self.obs_len, 2, MAX_STEPS),
            ("fut_len", self.fut_len, 1, MAX_STEPS),
            ("modes", self.modes, 1, MAX_LAYERS),
            // Group norm over one channel is 0: at least 4.
            ("actor_channels", self.actor_channels, 4, MAX_CHANNELS),
            ("map_channels", self.map_channels, 4, MAX_CHANNELS),
            ("num_scales", self.num_scales, 1, 16),
            ("map_layers", self.map_layers, 1, MAX_LAYERS),
            ("fusion_layers", self.fusion_layers, 1, MAX_LAYERS),
            ("pyramid levels", self.pyramid.len(), 1, 8),
        ];
        for (name, v, lo, hi) in bounded {
            if !(lo..=hi).contains(&v) {
                return bad(format!("{name} must be in {lo}..={hi}, got {v}"));
            }
        }
        if let Some(c) = self
            .pyramid
            .iter()
            .find(|c| !(4..=MAX_CHANNELS).contains(*c))
        {
            return bad(format!(
                "pyramid channels must be in 4..={MAX_CHANNELS}, got {c}"
            ));
        }
        let positive = [
            ("actor2map_dist", self.actor2map_dist),
            ("map2actor_dist", self.map2actor_dist),
            ("actor2actor_dist", self.actor2actor_dist),
            ("score_temperature", self.score_temperature),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        let non_negative = [
            ("cls_coef", self.cls_coef),
            ("reg_coef", self.reg_coef),
            ("margin", self.margin),
            ("cls_threshold", self.cls_threshold),
            ("cls_ignore", self.cls_ignore),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        Ok(())
    }

    /// The fields that shape the weights in which `other` differs from `self` (`name: self vs
    /// other`): weights of one load into a network of the other exactly when this is empty.
    pub fn weight_shape_differences(&self, other: &LaneGcnConfig) -> Vec<String> {
        let pairs = [
            ("fut_len", self.fut_len, other.fut_len),
            ("modes", self.modes, other.modes),
            ("actor_channels", self.actor_channels, other.actor_channels),
            ("map_channels", self.map_channels, other.map_channels),
            ("num_scales", self.num_scales, other.num_scales),
            ("map_layers", self.map_layers, other.map_layers),
            ("fusion_layers", self.fusion_layers, other.fusion_layers),
        ];
        let mut out: Vec<String> = pairs
            .iter()
            .filter(|(_, a, b)| a != b)
            .map(|(n, a, b)| format!("{n}: {a} vs {b}"))
            .collect();
        if self.pyramid != other.pyramid {
            out.push(format!(
                "pyramid: {:?} vs {:?}",
                self.pyramid, other.pyramid
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_the_default_is_the_papers() {
        for c in [
            LaneGcnConfig::default(),
            LaneGcnConfig::cpu(),
            LaneGcnConfig::tiny(),
        ] {
            c.validate().unwrap();
        }
        let d = LaneGcnConfig::default();
        assert_eq!((d.actor_channels, d.map_channels, d.modes), (128, 128, 6));
        assert_eq!((d.num_scales, d.map_layers, d.fusion_layers), (6, 4, 2));
        assert_eq!(d.pyramid, vec![32, 64, 128]);
        assert_eq!(
            (d.actor2map_dist, d.map2actor_dist, d.actor2actor_dist),
            (7.0, 6.0, 100.0)
        );
    }

    #[test]
    fn bad_values_are_named_and_unknown_keys_refused() {
        let mut c = LaneGcnConfig::tiny();
        c.map_channels = 2;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("map_channels")
        );
        let mut c = LaneGcnConfig::tiny();
        c.pyramid = vec![];
        assert!(c.validate().unwrap_err().to_string().contains("pyramid"));
        let mut c = LaneGcnConfig::tiny();
        c.margin = f32::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("margin"));
        let e = serde_json::from_str::<LaneGcnConfig>(r#"{"chanels": 3}"#).unwrap_err();
        assert!(e.to_string().contains("chanels"), "{e}");
        let c: LaneGcnConfig = serde_json::from_str(r#"{"network": "lanegcn"}"#).unwrap();
        assert_eq!(c, LaneGcnConfig::default());
        let mut other = LaneGcnConfig::tiny();
        other.pyramid = vec![4, 8];
        assert_eq!(
            LaneGcnConfig::tiny().weight_shape_differences(&other),
            vec!["pyramid: [4, 4, 8] vs [4, 8]".to_string()]
        );
    }
}
