//! Progress bars with rate and ETA, hidden with `--quiet`/`--json`. When stderr is not a
//! terminal (a log file, CI), a bar becomes a plain line every [`LOG_EVERY_S`] seconds instead
//! of nothing, so that a long job run under `nohup` still shows where it is.

use std::collections::HashMap;
use std::io::{self, IsTerminal};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};

/// Seconds between two progress lines when stderr is not a terminal.
pub const LOG_EVERY_S: u64 = 30;

/// A bar of `len` items (`len` may be set later); hidden when `quiet`.
pub fn bar(quiet: bool, len: u64, message: &str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), draw_target(quiet, io::stderr().is_terminal()));
    let template = format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{per_sec}}, ETA {{eta}})");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message.to_string());
    bar
}

/// Like [`bar`], drawn in `multi` (one line per bar, for jobs that run side by side) when
/// stderr is a terminal; as a log file every bar writes its own throttled lines anyway.
pub fn bar_in(multi: Option<&MultiProgress>, quiet: bool, len: u64, message: &str, unit: &str) -> ProgressBar {
    let b = bar(quiet, len, message, unit);
    match multi {
        Some(m) if !quiet && io::stderr().is_terminal() => m.add(b),
        _ => b,
    }
}

fn draw_target(quiet: bool, terminal: bool) -> ProgressDrawTarget {
    match (quiet, terminal) {
        (true, _) => ProgressDrawTarget::hidden(),
        (false, true) => ProgressDrawTarget::stderr(),
        (false, false) => ProgressDrawTarget::term_like_with_hz(
            Box::new(LogLines::new(Duration::from_secs(LOG_EVERY_S), Box::new(io::stderr()))),
            1,
        ),
    }
}

/// Prints a line above `bar`; `quiet` drops it. When stderr is not a terminal the bar is a
/// throttled [`LogLines`], which would drop a `println` that came within its interval, so the
/// line goes straight to stderr there.
pub fn note(bar: &ProgressBar, quiet: bool, line: impl AsRef<str>) {
    if quiet {
        return;
    }
    if io::stderr().is_terminal() {
        bar.println(line);
    } else {
        eprintln!("{}", line.as_ref());
    }
}

/// The command line's [`foresee_pipeline::Observer`]: one bar per task (side by side in a
/// [`MultiProgress`] on a terminal), lines on stdout above the bars, warnings on stderr.
pub struct Bars {
    quiet: bool,
    multi: MultiProgress,
    bars: Mutex<HashMap<String, ProgressBar>>,
}

impl std::fmt::Debug for Bars {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bars").field("quiet", &self.quiet).finish_non_exhaustive()
    }
}

impl Bars {
    /// Bars hidden when `quiet` (the lines are printed either way).
    pub fn new(quiet: bool) -> Bars {
        Bars { quiet, multi: MultiProgress::new(), bars: Mutex::new(HashMap::new()) }
    }

    fn above(&self, print: impl FnOnce()) {
        if !self.quiet && io::stderr().is_terminal() {
            self.multi.suspend(print);
        } else {
            print();
        }
    }
}

impl foresee_pipeline::Observer for Bars {
    fn line(&self, text: &str) {
        self.above(|| println!("{text}"));
    }

    fn warn(&self, text: &str) {
        self.above(|| eprintln!("warning: {text}"));
    }

    fn progress(&self, key: &str, p: foresee_pipeline::Progress<'_>) {
        let Ok(mut bars) = self.bars.lock() else { return };
        let bar = bars
            .entry(key.to_string())
            .or_insert_with(|| bar_in(Some(&self.multi), self.quiet, p.total, p.label, p.unit));
        if bar.length() != Some(p.total) {
            bar.set_length(p.total);
        }
        bar.set_position(p.done);
        if let Some(m) = p.message {
            bar.set_message(m.to_string());
        }
    }

    fn finish(&self, key: &str) {
        if let Some(bar) = self.bars.lock().ok().and_then(|mut b| b.remove(key)) {
            bar.finish_and_clear();
        }
    }
}

/// A [`TermLike`] that turns indicatif's redraws into plain lines, at most one per `every`
/// (the first at once): cursor moves are ignored, the padding is trimmed.
struct LogLines {
    every: Duration,
    state: Mutex<LogState>,
}

struct LogState {
    pending: String,
    last: Option<Instant>,
    sink: Box<dyn io::Write + Send>,
}

impl std::fmt::Debug for LogLines {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogLines").field("every", &self.every).finish_non_exhaustive()
    }
}

impl LogLines {
    fn new(every: Duration, sink: Box<dyn io::Write + Send>) -> Self {
        Self { every, state: Mutex::new(LogState { pending: String::new(), last: None, sink }) }
    }

    fn with_state<T>(&self, f: impl FnOnce(&mut LogState) -> io::Result<T>) -> io::Result<T> {
        let mut s = self.state.lock().map_err(|_| io::Error::other("progress log poisoned"))?;
        f(&mut s)
    }
}

impl TermLike for LogLines {
    fn width(&self) -> u16 {
        120
    }
    fn move_cursor_up(&self, _: usize) -> io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> io::Result<()> {
        self.with_state(|st| {
            st.pending.push_str(s);
            st.pending.push('\n');
            Ok(())
        })
    }
    fn write_str(&self, s: &str) -> io::Result<()> {
        self.with_state(|st| {
            st.pending.push_str(s);
            Ok(())
        })
    }
    fn clear_line(&self) -> io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> io::Result<()> {
        let every = self.every;
        self.with_state(|st| {
            let text = std::mem::take(&mut st.pending);
            let due = st.last.is_none_or(|t| t.elapsed() >= every);
            let lines: Vec<&str> =
                text.split(['\n', '\r']).map(str::trim_end).filter(|l| !l.trim().is_empty()).collect();
            if due && !lines.is_empty() {
                for l in lines {
                    writeln!(st.sink, "{l}")?;
                }
                st.sink.flush()?;
                st.last = Some(Instant::now());
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A sink the test can read back.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl io::Write for Shared {
        fn write(&mut self, b: &[u8]) -> io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn log_lines_are_plain_and_throttled() {
        let sink = Shared::default();
        let term = LogLines::new(Duration::from_secs(3600), Box::new(sink.clone()));
        term.write_str("\rtrain [==>   ] 3/10 steps      ").unwrap();
        term.flush().unwrap();
        term.write_str("\rtrain [===>  ] 4/10 steps      ").unwrap();
        term.flush().unwrap(); // within the interval: dropped
        let out = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert_eq!(out, "train [==>   ] 3/10 steps\n");
        let fast = LogLines::new(Duration::ZERO, Box::new(sink.clone()));
        fast.write_str("a  ").unwrap();
        fast.flush().unwrap();
        fast.write_str("b").unwrap();
        fast.flush().unwrap();
        let out = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert!(out.ends_with("steps\na\nb\n"), "{out:?}");
    }

    #[test]
    fn quiet_hides_and_a_pipe_logs() {
        assert!(draw_target(true, true).is_hidden());
        assert!(draw_target(true, false).is_hidden());
        assert!(!draw_target(false, false).is_hidden());
    }
}
