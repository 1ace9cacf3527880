//! Writes freshly initialised weights + config for the parity fixtures
//! (`tests/fixtures/<name>/weights.{safetensors,json}`); `scripts/torch_twin/make_golden.py`
//! then writes the inputs and the PyTorch golden outputs beside them.
//!
//! `cargo run -p jalmtp-model --example parity_weights`

use std::path::PathBuf;

use jalmtp_model::burn::prelude::*;
use jalmtp_model::{JalMtp, JalMtpConfig, LaneAttention, Social, parity};

fn tiny(lane_attention: LaneAttention, social: Social) -> JalMtpConfig {
    JalMtpConfig {
        lane_attention,
        social,
        ..JalMtpConfig::tiny()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let sets = [
        ("rla_s2l", tiny(LaneAttention::Rla, Social::S2l)),
        ("overall_gat", tiny(LaneAttention::Overall, Social::Gat)),
        ("wimp_none", tiny(LaneAttention::WindowNoR, Social::None)),
        ("pooled", tiny(LaneAttention::Pooled, Social::S2l)),
        ("lapred_nosel", {
            let mut c = tiny(LaneAttention::RecurrentVector, Social::S2l);
            c.selectors = false;
            c
        }),
        ("gru_ed", tiny(LaneAttention::None, Social::None)),
        ("default_size", JalMtpConfig::default()),
    ];
    let device = Device::flex();
    for (i, (name, cfg)) in sets.into_iter().enumerate() {
        device.seed(100 + i as u64);
        let model = JalMtp::new(&cfg, &device)?;
        let dir = root.join(name);
        std::fs::create_dir_all(&dir)?;
        parity::save(&model, &dir.join("weights.safetensors"))?;
        println!("{name}: {} params", jalmtp_model::num_params(&model));
    }
    Ok(())
}
