//! Network configuration: every size of `docs/SPEC.md#sizes-and-defaults` as a default, plus the
//! ablation switches of the paper's Tables II and III. Saved as JSON beside every checkpoint.

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};

/// How the decoder looks at its lane (paper Table II).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LaneAttention {
    /// No lane information in the decoder: a plain GRU encoder-decoder ("GRU ED").
    None,
    /// One max-pooled vector per lane added to the hidden state (MTPLA).
    Pooled,
    /// One GRU-encoded vector per lane added to the hidden state (LaPred).
    RecurrentVector,
    /// Attention over all `H` nodes, with the relation features `R`.
    Overall,
    /// Attention over the window A..B without `R` (WIMP).
    WindowNoR,
    /// Attention over the window A..B with `R = MLP(D, dtheta)` (RLA, the paper's method).
    #[default]
    Rla,
}

/// How social agents enter the model (paper Table III).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Social {
    /// No social agents.
    None,
    /// Single-head attention of the target over the agents, added to the encoder state
    /// (agents and lanes learnt separately).
    Gat,
    /// Social-to-lane message passing, eq. 3 (jointly, the default).
    #[default]
    S2l,
}

/// The training loss of docs/SPEC.md#loss: `L_reg + lambda_lane L_lane + lambda_traj L_traj +
/// lambda_wp L_wp`, the trajectory labels' temperature, and whether the trajectory selector's
/// loss reaches the trajectories. Part of [`JalMtpConfig`] (a checkpoint records how it was
/// trained), read by the loss and by `forward_train`; inference ignores it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LossConfig {
    /// Loss weight of the lane classification, lambda1.
    pub lambda_lane: f32,
    /// Loss weight of the trajectory classification, lambda2.
    pub lambda_traj: f32,
    /// Loss weight of the waypoint L1 loss.
    pub lambda_wp: f32,
    /// Temperature of the trajectory labels `softmax(-D2 / tau)`, metres (1: the paper's
    /// labels, docs/SPEC.md#loss).
    pub traj_label_temperature: f32,
    /// Detach the trajectories fed to the trajectory selector, so that its loss does not move
    /// them (as the PyTorch reference implementation the project's specification came with
    /// does; docs/SPEC.md#departures-from-the-paper).
    pub traj_selector_detach: bool,
}

impl Default for LossConfig {
    fn default() -> Self {
        LossConfig {
            lambda_lane: 1.0,
            lambda_traj: 1.0,
            lambda_wp: 1.0,
            traj_label_temperature: 1.0,
            traj_selector_detach: true,
        }
    }
}

impl LossConfig {
    /// Checks the label temperature (finite, > 0).
    pub fn validate(&self) -> Result<()> {
        if !(self.traj_label_temperature.is_finite() && self.traj_label_temperature > 0.0) {
            return Err(ModelError::Config(format!(
                "traj_label_temperature must be finite and > 0 (got {})",
                self.traj_label_temperature
            )));
        }
        Ok(())
    }
}

/// Sizes and switches of the JAL-MTP network (defaults: `docs/SPEC.md#sizes-and-defaults`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct JalMtpConfig {
    /// Hidden size `d`.
    pub hidden: usize,
    /// Observed steps `T_p`.
    pub obs_len: usize,
    /// Predicted steps `T_f`.
    pub fut_len: usize,
    /// Social agents `M`.
    pub max_agents: usize,
    /// Lane proposals `N`.
    pub max_lanes: usize,
    /// Nodes per lane `H`.
    pub lane_nodes: usize,
    /// Modes per lane and modes kept at the output, `K`.
    pub modes: usize,
    /// Attention window A..B holds at least 1 and at most this many nodes.
    pub window_max: usize,
    /// The waypoint `b_t` is this many steps ahead of `a_{t-1}`.
    pub waypoint_lookahead: usize,
    /// S2L relation radius, metres (used by the feature extraction; kept here so a checkpoint
    /// records it).
    pub relation_radius: f32,
    /// Lane attention variant.
    pub lane_attention: LaneAttention,
    /// Social variant.
    pub social: Social,
    /// Lane and trajectory selectors on; off ranks the candidates uniformly.
    pub selectors: bool,
    /// Add the mode embedding to the decoder's input at every step, not only to its initial
    /// state (the original specification: only the state). Without it the GRU forgets the
    /// mode within a few steps and the K modes of a lane collapse onto one trajectory
    /// (docs/SPEC.md#departures-from-the-paper).
    pub mode_input: bool,
    /// The loss: its weights, the labels' temperature and what the selector's loss may move
    /// (saved flat, beside the sizes: `model.lambda_lane`, ...).
    #[serde(flatten)]
    pub loss: LossConfig,
}

impl Default for JalMtpConfig {
    fn default() -> Self {
        JalMtpConfig {
            hidden: 64,
            obs_len: 20,
            fut_len: 30,
            max_agents: 16,
            max_lanes: 6,
            lane_nodes: 50,
            modes: 6,
            window_max: 16,
            waypoint_lookahead: 5,
            relation_radius: 7.5,
            lane_attention: LaneAttention::Rla,
            social: Social::S2l,
            selectors: true,
            mode_input: true,
            loss: LossConfig::default(),
        }
    }
}

/// Keys added to the config after checkpoints were first written, with the value that
/// rebuilds the network a config saved without them was trained as.
const SAVED_BEFORE: [(&str, bool); 2] = [("mode_input", false), ("traj_selector_detach", false)];

/// Keys the model config no longer has, with where their setting lives now. The optimiser's
/// learning rate and clipping were once copied here too; `jalmtp train` only ever read
/// `TrainConfig`'s, so a saved value is dropped and a hand-written one refused.
pub const MOVED_KEYS: [(&str, &str); 2] = [
    ("learning_rate", "training.lr"),
    ("grad_clip", "training.grad_clip_norm"),
];

/// Fills the keys a model config saved by an earlier version lacks with the values of the
/// network it describes (see `SAVED_BEFORE`), so that an old checkpoint loads as the network it
/// was trained as, not as today's default, and drops the [`MOVED_KEYS`]. Only for configs
/// written by jalmtp (checkpoints, run folders): a hand-written `--config` takes today's
/// defaults for what it leaves out.
pub fn fill_saved_defaults(model: &mut serde_json::Value) {
    if let Some(obj) = model.as_object_mut() {
        for (key, value) in SAVED_BEFORE {
            obj.entry(key).or_insert(serde_json::Value::Bool(value));
        }
        for (key, _) in MOVED_KEYS {
            obj.remove(key);
        }
    }
}

/// Refuses a hand-written model config that sets a key of [`MOVED_KEYS`] (it would be read
/// and ignored), naming where the setting lives now.
pub fn refuse_moved_keys(model: &serde_json::Value) -> Result<()> {
    for (key, now) in MOVED_KEYS {
        if model.get(key).is_some() {
            return Err(ModelError::Config(format!(
                "model.{key} is no longer a model setting: set {now} instead"
            )));
        }
    }
    Ok(())
}

impl JalMtpConfig {
    /// A smaller preset for demos and quick experiments on a laptop CPU: hidden size
    /// `d = 32` (about a quarter of the default's parameters and work per step), everything
    /// else (input shapes `T_p`, `T_f`, `M`, `N`, `H`, `K = 6`, ablation switches, loss)
    /// as in [`JalMtpConfig::default`], so it reads the same feature batches.
    /// Not the paper's model: use the default for reported numbers.
    pub fn demo() -> Self {
        JalMtpConfig {
            hidden: 32,
            ..Default::default()
        }
    }

    /// The sizes of the PyTorch twin's parity fixtures (`hidden = 8`, 6 + 7 steps, 3 agents, 3
    /// lanes of 12 nodes, 2 modes): small enough for exact checks and gradient fixtures, every
    /// other field the default. Tests and `examples/parity_weights.rs` share it so a fixture
    /// and its test cannot drift apart.
    pub fn tiny() -> Self {
        JalMtpConfig {
            hidden: 8,
            obs_len: 6,
            fut_len: 7,
            max_agents: 3,
            max_lanes: 3,
            lane_nodes: 12,
            modes: 2,
            window_max: 4,
            waypoint_lookahead: 3,
            ..Default::default()
        }
    }

    /// The network of `--quick` runs (`jalmtp demo --quick`, `jalmtp experiment --quick`):
    /// `hidden = 8`, 4 agents, 2 lanes of 20 nodes, the default 20 + 30 steps so it reads the
    /// simulator's scenarios. It exercises the pipeline, not the accuracy.
    pub fn quick() -> Self {
        JalMtpConfig {
            hidden: 8,
            max_agents: 4,
            max_lanes: 2,
            lane_nodes: 20,
            window_max: 6,
            ..Default::default()
        }
    }

    /// This network at `protocol`'s lengths (`T_p`, `T_f`): the one place a run's lengths are
    /// set from the protocol.
    pub fn with_protocol(self, protocol: jalmtp_data::Protocol) -> Self {
        JalMtpConfig {
            obs_len: protocol.obs_len(),
            fut_len: protocol.fut_len(),
            ..self
        }
    }

    /// The protocol of this network's lengths, if any.
    pub fn protocol(&self) -> Option<jalmtp_data::Protocol> {
        jalmtp_data::Protocol::of_lengths(self.obs_len, self.fut_len)
    }

    /// The feature sizes this network reads: its lengths, agents, lanes, nodes per lane and
    /// relation radius, the one source the features derive from.
    pub fn feature_sizes(&self) -> jalmtp_data::features::FeatureSizes {
        jalmtp_data::features::FeatureSizes {
            obs_len: self.obs_len,
            fut_len: self.fut_len,
            max_agents: self.max_agents,
            max_lanes: self.max_lanes,
            lane_nodes: self.lane_nodes,
            relation_radius: f64::from(self.relation_radius),
        }
    }

    /// The input tensors' sizes `(T_p, T_f, M, N, H)`: observed and future steps, agents,
    /// lanes and nodes per lane, in the order the feature batch lays its axes out.
    pub fn input_dims(&self) -> (usize, usize, usize, usize, usize) {
        (
            self.obs_len,
            self.fut_len,
            self.max_agents,
            self.max_lanes,
            self.lane_nodes,
        )
    }

    /// Checks that every size is usable (non-zero, window within the lane, at least 2 observed
    /// steps for the teacher-forced encoder).
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("hidden", self.hidden),
            ("fut_len", self.fut_len),
            ("max_agents", self.max_agents),
            ("max_lanes", self.max_lanes),
            ("lane_nodes", self.lane_nodes),
            ("modes", self.modes),
            ("window_max", self.window_max),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err(ModelError::Config(format!("{name} must be > 0")));
            }
        }
        // Bounds before any tensor is allocated: a corrupt or mistyped config (hidden =
        // 10^9) would otherwise abort on allocation instead of failing here.
        let bounded = [
            ("hidden", self.hidden, MAX_HIDDEN),
            ("obs_len", self.obs_len, MAX_STEPS),
            ("fut_len", self.fut_len, MAX_STEPS),
            ("max_agents", self.max_agents, MAX_COUNT),
            ("max_lanes", self.max_lanes, MAX_COUNT),
            ("lane_nodes", self.lane_nodes, MAX_STEPS),
            ("modes", self.modes, MAX_COUNT),
            ("window_max", self.window_max, MAX_STEPS),
        ];
        for (name, v, max) in bounded {
            if v > max {
                return Err(ModelError::Config(format!(
                    "{name} = {v} exceeds the limit of {max}"
                )));
            }
        }
        if self.obs_len < 2 {
            return Err(ModelError::Config(format!(
                "obs_len must be >= 2 (got {})",
                self.obs_len
            )));
        }
        if !(self.relation_radius.is_finite() && self.relation_radius > 0.0) {
            return Err(ModelError::Config(format!(
                "relation_radius must be finite and > 0 (got {})",
                self.relation_radius
            )));
        }
        self.loss.validate()
    }

    /// The fields that shape the weights (sizes, variants, switches that add or remove
    /// modules) in which `other` differs from `self`, as `name: self vs other`: weights of one
    /// load into a network of the other exactly when this is empty.
    pub fn weight_shape_differences(&self, other: &JalMtpConfig) -> Vec<String> {
        let mut out = Vec::new();
        let mut cmp = |name: &str, a: String, b: String| {
            if a != b {
                out.push(format!("{name}: {a} vs {b}"));
            }
        };
        cmp("hidden", self.hidden.to_string(), other.hidden.to_string());
        cmp(
            "fut_len",
            self.fut_len.to_string(),
            other.fut_len.to_string(),
        );
        cmp("modes", self.modes.to_string(), other.modes.to_string());
        cmp(
            "lane_attention",
            format!("{:?}", self.lane_attention),
            format!("{:?}", other.lane_attention),
        );
        cmp(
            "social",
            format!("{:?}", self.social),
            format!("{:?}", other.social),
        );
        cmp(
            "selectors",
            self.selectors.to_string(),
            other.selectors.to_string(),
        );
        out
    }

    /// Nodes in the attention window: `window_max`, or all `H` for [`LaneAttention::Overall`].
    pub fn window_len(&self) -> usize {
        match self.lane_attention {
            LaneAttention::Overall => self.lane_nodes,
            _ => self.window_max.min(self.lane_nodes),
        }
    }
}

/// Largest hidden size a config may ask for (the default is 64; 1024 is ~10^8 weights).
pub const MAX_HIDDEN: usize = 1024;
/// Largest number of time steps or lane nodes.
pub const MAX_STEPS: usize = 1000;
/// Largest number of agents, lanes or modes.
pub const MAX_COUNT: usize = 256;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_config_without_the_new_keys_keeps_its_network() {
        let mut old = serde_json::json!({"hidden": 8});
        fill_saved_defaults(&mut old);
        let c: JalMtpConfig = serde_json::from_value(old).unwrap();
        assert!(!c.mode_input && !c.loss.traj_selector_detach);
        let mut new = serde_json::to_value(JalMtpConfig::default()).unwrap();
        fill_saved_defaults(&mut new);
        let c: JalMtpConfig = serde_json::from_value(new).unwrap();
        assert!(
            c.mode_input && c.loss.traj_selector_detach,
            "present keys are kept"
        );
        let fresh: JalMtpConfig = serde_json::from_str("{}").unwrap();
        assert!(
            fresh.mode_input,
            "a hand-written config takes today's defaults"
        );
    }

    #[test]
    fn defaults_match_model_md() {
        let c = JalMtpConfig::default();
        assert_eq!(
            (c.hidden, c.obs_len, c.fut_len, c.max_agents, c.max_lanes),
            (64, 20, 30, 16, 6)
        );
        assert_eq!((c.lane_nodes, c.modes, c.window_max), (50, 6, 16));
        assert_eq!(c.waypoint_lookahead, 5);
        assert_eq!(c.lane_attention, LaneAttention::Rla);
        assert_eq!(c.social, Social::S2l);
        assert!(c.selectors);
        c.validate().unwrap();
    }

    #[test]
    fn demo_preset_only_shrinks_hidden() {
        let c = JalMtpConfig::demo();
        c.validate().unwrap();
        assert_eq!(c.hidden, 32);
        let d = JalMtpConfig::default();
        assert_eq!(
            JalMtpConfig {
                hidden: d.hidden,
                ..c
            },
            d
        );
    }

    #[test]
    fn json_round_trip_and_partial() {
        let c = JalMtpConfig {
            lane_attention: LaneAttention::WindowNoR,
            social: Social::Gat,
            ..Default::default()
        };
        let s = serde_json::to_string(&c).unwrap();
        assert!(s.contains("\"window_no_r\""));
        let back: JalMtpConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
        let partial: JalMtpConfig = serde_json::from_str(r#"{"hidden": 8}"#).unwrap();
        assert_eq!(partial.hidden, 8);
        assert_eq!(partial.fut_len, 30);
    }

    #[test]
    fn invalid_sizes_rejected() {
        let c = JalMtpConfig {
            hidden: 0,
            ..Default::default()
        };
        assert!(matches!(c.validate(), Err(ModelError::Config(_))));
        let c = JalMtpConfig {
            hidden: 1_000_000_000,
            ..JalMtpConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("hidden") && e.contains("1024"), "{e}");
        let c = JalMtpConfig {
            obs_len: 1,
            ..Default::default()
        };
        assert!(c.validate().is_err());
        let c = JalMtpConfig {
            loss: LossConfig {
                traj_label_temperature: f32::NAN,
                ..LossConfig::default()
            },
            ..Default::default()
        };
        assert!(c.validate().is_err());
    }
}
