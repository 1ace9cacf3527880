//! The whole JAL-MTP network, top down: encoders, S2L, RLA encoder-decoder and selectors, up to
//! the `N x K` scored candidates of [`Output`] (the final `K` of them are chosen in
//! `crate::inference::selection`).

use burn::prelude::*;

use super::config::{JalMtpConfig, LaneAttention, Social};
use super::inputs::Inputs;
use super::layers::attention::MASKED_LOGIT;
use super::modules::{
    LaneEncoder, LaneSelector, MotionEncoder, RlaDecoder, S2l, SocialEncoder, SocialGat,
    TrajectorySelector,
};
use super::targets::lane_distance;
use crate::error::Result;

/// Raw network outputs.
#[derive(Debug, Clone)]
pub struct Output {
    /// Candidate trajectories `[B, N, K, T_f, 2]`, agent frame.
    pub trajectories: Tensor<5>,
    /// Decoder waypoints `b_t` `[B, N, K, T_f, 2]`.
    pub waypoints: Tensor<5>,
    /// Encoder waypoints `[B, N, T_p - 1, 2]` (lane-independent, one copy per lane).
    pub encoder_waypoints: Tensor<4>,
    /// Lane logits `[B, N]`, invalid lanes at -1e9 (zeros for valid lanes with selectors off).
    pub lane_logits: Tensor<2>,
    /// Trajectory logits `[B, N, K]` (zeros with selectors off).
    pub traj_logits: Tensor<3>,
    /// `Some(lane [B])` when only that lane of each scenario was decoded
    /// ([`JalMtp::forward_train`]): `trajectories`, `waypoints` and `traj_logits` then have a
    /// lane axis of size 1 holding that lane; `None` when every lane was decoded.
    pub decoded_lane: Option<Tensor<1, Int>>,
}

/// The JAL-MTP network.
#[derive(Module, Debug)]
pub struct JalMtp {
    /// Lane encoder.
    pub lane_encoder: LaneEncoder,
    /// Social encoder (absent with `Social::None`).
    pub social_encoder: Option<SocialEncoder>,
    /// S2L (with `Social::S2l`).
    pub s2l: Option<S2l>,
    /// Social attention (with `Social::Gat`).
    pub gat: Option<SocialGat>,
    /// Target motion encoder.
    pub motion_encoder: MotionEncoder,
    /// RLA encoder-decoder.
    pub rla: RlaDecoder,
    /// Lane selector (with selectors on).
    pub lane_selector: Option<LaneSelector>,
    /// Trajectory selector (with selectors on).
    pub traj_selector: Option<TrajectorySelector>,
    #[module(skip)]
    config: JalMtpConfig,
}

impl JalMtp {
    /// New network with freshly initialised weights on `device` (use `device.autodiff()` to
    /// train).
    pub fn new(cfg: &JalMtpConfig, device: &Device) -> Result<Self> {
        cfg.validate()?;
        let d = cfg.hidden;
        let social = cfg.social != Social::None;
        Ok(JalMtp {
            lane_encoder: LaneEncoder::new(d, device),
            social_encoder: social.then(|| SocialEncoder::new(d, device)),
            s2l: (cfg.social == Social::S2l).then(|| S2l::new(d, device)),
            gat: (cfg.social == Social::Gat).then(|| SocialGat::new(d, device)),
            motion_encoder: MotionEncoder::new(d, device),
            rla: RlaDecoder::new(cfg, device),
            lane_selector: cfg.selectors.then(|| LaneSelector::new(d, device)),
            traj_selector: cfg
                .selectors
                .then(|| TrajectorySelector::new(d, cfg.fut_len, device)),
            config: cfg.clone(),
        })
    }

    /// The configuration the network was built with.
    pub fn config(&self) -> &JalMtpConfig {
        &self.config
    }

    /// Instance-level lane features `[B, N, H, d]` (lane encoder, then S2L when enabled).
    pub fn lane_features(&self, x: &Inputs) -> Tensor<4> {
        let lanes = self.lane_encoder.forward(x.lanes.clone());
        match (&self.s2l, &self.social_encoder) {
            (Some(s2l), Some(se)) => {
                let agents = se.forward(x.agents.clone(), x.agents_mask.clone());
                s2l.forward(
                    lanes,
                    agents,
                    x.relation_mask.clone(),
                    x.relation_offset.clone(),
                )
            }
            _ => lanes,
        }
    }

    /// Full forward pass.
    ///
    /// Inference (parameters not tracked by autodiff) on several scenarios runs one part of the
    /// batch per rayon thread, each on its own scoped thread (scenarios are independent; outside
    /// the rayon pool only, where the caller does not parallelise already); a single scenario
    /// splits its decoder rows instead (`RlaDecoder::decode`).
    pub fn forward(&self, x: &Inputs) -> Output {
        let b = x.history.dims()[0];
        let parts = if self.rla.mode_embedding.val().is_tracked() {
            1
        } else {
            crate::parallel::parts(&x.history.device(), b, 1)
        };
        if parts == 1 {
            return self.forward_part(x, None, None);
        }
        let outs = crate::parallel::in_parts(b, parts, |r| {
            self.forward_part(&x.scenarios(r.start, r.len()), Some(1), None)
        });
        let cat5 = |f: fn(&Output) -> Tensor<5>| Tensor::cat(outs.iter().map(f).collect(), 0);
        Output {
            trajectories: cat5(|o| o.trajectories.clone()),
            waypoints: cat5(|o| o.waypoints.clone()),
            encoder_waypoints: Tensor::cat(
                outs.iter().map(|o| o.encoder_waypoints.clone()).collect(),
                0,
            ),
            lane_logits: Tensor::cat(outs.iter().map(|o| o.lane_logits.clone()).collect(), 0),
            traj_logits: Tensor::cat(outs.iter().map(|o| o.traj_logits.clone()).collect(), 0),
            decoded_lane: None,
        }
    }

    /// The training forward pass: like [`Self::forward`], but the decoder runs only on the
    /// lane closest to the ground truth (`argmin D1`, [`lane_distance`]), the
    /// only lane whose trajectories, waypoints and trajectory logits the loss reads
    /// (docs/SPEC.md#loss: `L_reg` is decoded only on that lane). The lane selector still scores
    /// every lane. The loss and its gradients equal those of the all-lane pass; the decoder, ~81%
    /// of a forward's work, does `K` rows per scenario instead of `N x K`.
    pub fn forward_train(&self, x: &Inputs) -> Output {
        let best = lane_distance(x).argmin(1);
        let b = best.dims()[0];
        self.forward_part(x, None, Some(best.reshape([b])))
    }

    /// The forward pass on one part of a batch; `blocks` fixes the decoder's row blocks
    /// (`None`: its own choice); `lane [B]` decodes only that lane of each scenario.
    fn forward_part(
        &self,
        x: &Inputs,
        blocks: Option<usize>,
        lane: Option<Tensor<1, Int>>,
    ) -> Output {
        let cfg = &self.config;
        let [b, n] = x.lanes_mask.dims();
        let k = cfg.modes;
        let lane_feats = self.rla.uses_lane_features().then(|| self.lane_features(x));
        let tables = self.rla.lane_tables(x.lanes.clone(), lane_feats);
        let motion = self.motion_encoder.forward(x.history.clone());
        let mut state = self.rla.encode(&tables, x.history.clone(), motion.clone());
        if let (Some(gat), Some(se)) = (&self.gat, &self.social_encoder) {
            let agents = se.forward(x.agents.clone(), x.agents_mask.clone());
            let tp = motion.dims()[1];
            let d = cfg.hidden;
            let target = motion.narrow(1, tp - 1, 1).reshape([b, d]);
            let valid = x
                .agents_mask
                .clone()
                .max_dim(2)
                .reshape([b, cfg.max_agents]);
            let ctx = gat.forward(target, agents, valid);
            let ctx = ctx
                .unsqueeze_dim::<3>(1)
                .expand([b, n, d])
                .reshape([b * n, d]);
            let top = state.h.len() - 1;
            state.h[top] = state.h[top].clone() + ctx;
        }
        let d = cfg.hidden;
        let top = state.h.len() - 1;
        let h_enc = state.h[top].clone().reshape([b, n, d]);
        let encoder_waypoints = state.waypoints.clone();
        let (tables, state) = match &lane {
            Some(l) => self.rla.select_lane(&tables, state, l.clone()),
            None => (tables, state),
        };
        let n_dec = if lane.is_some() { 1 } else { n };
        let dec = match blocks {
            Some(n) => self
                .rla
                .decode_in_blocks(&tables, state, x.history.clone(), cfg.fut_len, n),
            None => self
                .rla
                .decode(&tables, state, x.history.clone(), cfg.fut_len),
        };
        let invalid = x.lanes_mask.clone().lower_elem(0.5);
        let lane_logits = match &self.lane_selector {
            Some(s) => s.forward(h_enc),
            None => Tensor::zeros([b, n], &x.lanes.device()),
        }
        .mask_fill(invalid, MASKED_LOGIT);
        let traj_logits = match &self.traj_selector {
            Some(s) if cfg.loss.traj_selector_detach => {
                s.forward(dec.final_hidden, dec.trajectories.clone().detach())
            }
            Some(s) => s.forward(dec.final_hidden, dec.trajectories.clone()),
            None => Tensor::zeros([b, n_dec, k], &x.lanes.device()),
        };
        Output {
            trajectories: dec.trajectories,
            waypoints: dec.waypoints,
            encoder_waypoints,
            lane_logits,
            traj_logits,
            decoded_lane: lane,
        }
    }

    /// Lane attention variant in use.
    pub fn lane_attention(&self) -> LaneAttention {
        self.config.lane_attention
    }
}
