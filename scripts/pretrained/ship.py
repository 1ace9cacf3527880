"""Copies a checkpoint into crates/jalmtp-model/pretrained/<protocol>/ as the library embeds it:
config.json and model.safetensors, a manifest.json of the two (SHA-256 and size), and
card.json (what docs/MODEL_CARD.md and `jalmtp models` show), with the scores given.
usage: ship.py CHECKPOINT_DIR OUT_DIR SCORES_JSON PRE_STEPS [REBUILD_NOTE]
PRE_STEPS: the simulator pre-training steps of the recipe (rebuild.sh STEPS)
SCORES_JSON: {"av2-real-dev": {"minFDE1": ..., "minFDE6": ..., "MR6": ..., "brier-minFDE6": ..., "ece": ...}, ...}"""
import hashlib, json, os, shutil, sys

ck, out, scores = sys.argv[1], sys.argv[2], json.load(open(sys.argv[3]))
pre_steps = int(sys.argv[4])
os.makedirs(out, exist_ok=True)
files = {}
for name in ("config.json", "model.safetensors"):
    shutil.copyfile(os.path.join(ck, name), os.path.join(out, name))
    data = open(os.path.join(out, name), "rb").read()
    files[name] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
with open(os.path.join(out, "manifest.json"), "w") as f:
    json.dump({"format_version": 1, "files": files}, f, indent=2)
cfg = json.load(open(os.path.join(out, "config.json")))
m = cfg["model"]
card = {
    "sha256": files["model.safetensors"]["sha256"],
    "protocol": f"av1: {m['obs_len']} observed + {m['fut_len']} future steps at 10 Hz, K = 6",
    "network": f"JAL-MTP, d = {m['hidden']}, {m['max_lanes']} lanes x {m['modes']} modes, "
               f"selection {json.dumps(m['selection'])}, score temperature {m['score_temperature']:.3f}",
    "trained_on": "3,000 simulated scenes (default preset, seed 1; 300 more, seed 2, to choose on), "
                  "then av2-real-train's windows 000-080 (148 real scenes, one Pittsburgh log), "
                  "the checkpoint chosen on its windows 090-100 (28)",
    "recipe": f"pre-train {pre_steps:,} steps (batch 32, seed 2, 2 parts), fine-tune 150 steps (lr 3e-4, "
              "batch 16) with --interpolate 0.3 (README, 'Training on real data')",
    "rebuild": "scripts/pretrained/rebuild.sh (compares this sha256)",
    "terms": "fine-tuned on Argoverse 2 data: CC BY-NC-SA 4.0, non-commercial use only",
    "scores": scores,
}
if len(sys.argv) > 5:
    card["note"] = sys.argv[5]
with open(os.path.join(out, "card.json"), "w") as f:
    json.dump(card, f, indent=2)
print(json.dumps(card, indent=2))
