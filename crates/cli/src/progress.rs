//! Progress bars with rate and ETA, hidden with `--quiet`/`--json` or when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `len` items (`len` may be set later); hidden when `quiet`.
pub fn bar(quiet: bool, len: u64, message: &str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let template = format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{per_sec}}, ETA {{eta}})");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message.to_string());
    bar
}

/// Prints a line above `bar`. A bar that stderr cannot show (not a terminal: a log file, CI)
/// drops `println`, so the line goes to stderr as plain text there; `quiet` drops it.
pub fn note(bar: &ProgressBar, quiet: bool, line: impl AsRef<str>) {
    use std::io::IsTerminal;
    if quiet {
        return;
    }
    if bar.is_hidden() || !std::io::stderr().is_terminal() {
        eprintln!("{}", line.as_ref());
    } else {
        bar.println(line);
    }
}
