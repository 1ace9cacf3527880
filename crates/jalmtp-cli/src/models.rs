//! `jalmtp models`: the pretrained weights compiled into this binary, what they were trained
//! on, their hash and their scores (docs/MODEL_CARD.md is the long form).

use anyhow::Context;
use jalmtp::pretrained::{AV1, Pretrained};

/// Arguments of `jalmtp models`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print each model's card as one JSON object per line (with `verified`) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jalmtp models`.
pub fn run(args: Args) -> anyhow::Result<()> {
    for p in [&AV1] {
        let verified = p.verify().is_ok();
        let mut card: serde_json::Value =
            serde_json::from_str(p.card()).with_context(|| format!("{}: card.json", p.name))?;
        if args.json {
            card["name"] = p.name.into();
            card["verified"] = verified.into();
            println!("{card}");
            continue;
        }
        print_card(p, &card, verified);
    }
    Ok(())
}

fn print_card(p: &Pretrained, card: &serde_json::Value, verified: bool) {
    let text = |k: &str| card[k].as_str().unwrap_or("-").to_string();
    println!("{} (`jalmtp predict --model {}`)", p.name, p.name);
    println!("  sha256      {}", p.sha256());
    println!(
        "  weights     {} bytes, {}",
        p.weights_len(),
        if verified {
            "match their manifest"
        } else {
            "DO NOT match their manifest"
        }
    );
    for key in [
        "protocol",
        "network",
        "trained_on",
        "recipe",
        "rebuild",
        "terms",
    ] {
        println!("  {key:<11} {}", text(key));
    }
    if let Some(scores) = card["scores"].as_object() {
        for (set, m) in scores {
            let f = |k: &str| m[k].as_f64().map_or("-".into(), |v| format!("{v:.3}"));
            println!(
                "  score       {set}: minFDE1 {}, minFDE6 {}, MR6 {}, brier-minFDE6 {}, top-1 ECE {}",
                f("minFDE1"),
                f("minFDE6"),
                f("MR6"),
                f("brier-minFDE6"),
                f("ece")
            );
        }
    }
}
