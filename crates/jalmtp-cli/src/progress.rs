//! The one progress-bar style of the subcommands that read or predict a dataset.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` steps labelled `what`, with the elapsed time and the estimate left.
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    // The template is a constant known to parse; fall back to the default style otherwise.
    if let Ok(style) = ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed}<{eta}]")
    {
        pb.set_style(style);
    }
    pb.set_message(what.to_string());
    pb
}
