//! The pretrained weights compiled into the library: real-road forecasts with no training.
//!
//! One checkpoint per protocol (only Argoverse 1's, 2 s observed and 3 s forecast, so far),
//! stored in `crates/jalmtp-model/pretrained/<protocol>/` as `jalmtp train` writes a checkpoint
//! (`config.json`, `model.safetensors`, a `manifest.json` with their SHA-256) plus
//! `card.json`, what they were trained on and how they score. `scripts/pretrained/rebuild.sh`
//! rebuilds the weights from nothing and compares the hash; docs/MODEL_CARD.md is the long
//! form. Weights fine-tuned on Argoverse data carry its CC BY-NC-SA 4.0 terms.

use std::path::Path;

use crate::DeviceSpec;
use crate::inference::ModelPredictor;
use crate::run_folder::{FileHash, Manifest, TrainError};

/// A checkpoint compiled into the binary.
#[derive(Debug)]
pub struct Pretrained {
    /// The name `--model` takes (`pretrained:av1`).
    pub name: &'static str,
    config: &'static [u8],
    weights: &'static [u8],
    manifest: &'static str,
    card: &'static str,
}

/// The Argoverse 1 protocol's weights (`pretrained`, `pretrained:av1`).
pub static AV1: Pretrained = Pretrained {
    name: "pretrained:av1",
    config: include_bytes!("../pretrained/av1/config.json"),
    weights: include_bytes!("../pretrained/av1/model.safetensors"),
    manifest: include_str!("../pretrained/av1/manifest.json"),
    card: include_str!("../pretrained/av1/card.json"),
};

/// Whether `spec` names pretrained weights (`pretrained` or `pretrained:...`), as `--model`
/// reads it before looking for a folder of that name.
pub fn is_pretrained(spec: &str) -> bool {
    spec == "pretrained" || spec.starts_with("pretrained:")
}

/// The weights `spec` names: `pretrained` or `pretrained:av1`. `pretrained:av2` and any
/// other name are errors saying what there is.
pub fn find(spec: &str) -> Result<&'static Pretrained, TrainError> {
    match spec {
        "pretrained" | "pretrained:av1" => Ok(&AV1),
        "pretrained:av2" => Err(TrainError::InvalidOption {
            option: "model",
            message: "no Argoverse 2 protocol weights are shipped yet (only pretrained:av1); \
                      train them with the README's AV2 recipe"
                .into(),
        }),
        other => Err(TrainError::InvalidOption {
            option: "model",
            message: format!("{other}: no such pretrained weights (there is pretrained:av1)"),
        }),
    }
}

impl Pretrained {
    /// SHA-256 of the weights (hex), as the manifest and `rebuild.sh` give it.
    pub fn sha256(&self) -> String {
        FileHash::of(self.weights).sha256
    }

    /// The weights' size in bytes.
    pub fn weights_len(&self) -> usize {
        self.weights.len()
    }

    /// `card.json`: the data, recipe, hash and scores, as JSON text.
    pub fn card(&self) -> &'static str {
        self.card
    }

    /// Checks the compiled-in config and weights against the compiled-in manifest.
    pub fn verify(&self) -> Result<(), TrainError> {
        let bad =
            |message: String| TrainError::checkpoint(self.origin().join("manifest.json"), message);
        let manifest: Manifest =
            serde_json::from_str(self.manifest).map_err(|e| bad(format!("unreadable: {e}")))?;
        for (name, bytes) in [
            ("config.json", self.config),
            ("model.safetensors", self.weights),
        ] {
            match manifest.files.get(name) {
                Some(want) if *want == FileHash::of(bytes) => {}
                Some(_) => return Err(bad(format!("{name} does not match its SHA-256"))),
                None => return Err(bad(format!("{name} is not listed"))),
            }
        }
        Ok(())
    }

    /// The network with these weights on `device`, after [`Pretrained::verify`].
    pub fn load_on(&self, device: DeviceSpec) -> Result<ModelPredictor, TrainError> {
        self.verify()?;
        ModelPredictor::from_bytes(self.config, self.weights, self.origin(), &device.device()?)
    }

    /// What stands for the weights' folder in messages.
    fn origin(&self) -> &'static Path {
        Path::new(self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_and_the_weights_match_their_manifest() {
        assert!(is_pretrained("pretrained") && is_pretrained("pretrained:av2"));
        assert!(!is_pretrained("pretrained-run") && !is_pretrained("./pretrained"));
        assert_eq!(find("pretrained").unwrap().name, "pretrained:av1");
        assert_eq!(find("pretrained:av1").unwrap().name, "pretrained:av1");
        let e = find("pretrained:av2").unwrap_err().to_string();
        assert!(
            e.contains("Argoverse 2") && e.contains("pretrained:av1"),
            "{e}"
        );
        let e = find("pretrained:xl").unwrap_err().to_string();
        assert!(e.contains("pretrained:xl"), "{e}");
        AV1.verify().unwrap();
        let card: serde_json::Value = serde_json::from_str(AV1.card()).unwrap();
        assert_eq!(
            card["sha256"],
            AV1.sha256(),
            "the card names the weights it describes"
        );
        let p = AV1.load_on(DeviceSpec::Cpu).unwrap();
        assert_eq!(p.fut_len(), 30);
        // The shipped config predates LaneGCN (no `model.network`): it is JAL-MTP's.
        assert_eq!(p.network(), crate::run_folder::Network::JalMtp);
        let config = std::str::from_utf8(AV1.config).unwrap();
        assert!(!config.contains("\"network\""), "{config}");
    }

    #[test]
    fn edited_weights_are_refused() {
        let mut weights = AV1.weights.to_vec();
        let i = weights.len() - 1;
        weights[i] ^= 1;
        let edited = Pretrained {
            weights: Box::leak(weights.into_boxed_slice()),
            ..copy(&AV1)
        };
        let e = edited.verify().unwrap_err().to_string();
        assert!(
            e.contains("model.safetensors") && e.contains("SHA-256"),
            "{e}"
        );
    }

    fn copy(p: &Pretrained) -> Pretrained {
        Pretrained {
            name: p.name,
            config: p.config,
            weights: p.weights,
            manifest: p.manifest,
            card: p.card,
        }
    }
}
