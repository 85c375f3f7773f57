//! How a pipeline reports what it does: lines of text and the progress of named tasks, to
//! an [`Observer`] the caller provides (the command line draws progress bars; tests collect).

use std::sync::Mutex;

/// The progress of one task.
#[derive(Clone, Copy, Debug)]
pub struct Progress<'a> {
    /// The task's text (`"  training (cpu preset)"`).
    pub label: &'a str,
    /// What is counted (`"frames"`, `"steps"`).
    pub unit: &'a str,
    /// Done so far.
    pub done: u64,
    /// In all (0: not known yet).
    pub total: u64,
    /// A note that changes while the task runs (the last loss), if any.
    pub message: Option<&'a str>,
}

/// Receives a pipeline's reports. Called from the pipeline's threads, so it is `Sync`.
pub trait Observer: Sync {
    /// A line for the user: a stage's header, a table, a result.
    fn line(&self, text: &str);
    /// A warning (a frame without per-point times, a failed ICP).
    fn warn(&self, text: &str) {
        self.line(&format!("warning: {text}"));
    }
    /// The progress of the task `key` (one task per key, until [`Observer::finish`]).
    fn progress(&self, key: &str, p: Progress<'_>);
    /// The task `key` is over.
    fn finish(&self, key: &str);
}

/// Prints nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Observer for Silent {
    fn line(&self, _: &str) {}
    fn progress(&self, _: &str, _: Progress<'_>) {}
    fn finish(&self, _: &str) {}
}

/// Keeps every line and warning, and each task's last progress (for tests and logs).
#[derive(Debug, Default)]
pub struct Recorder {
    /// The lines, warnings prefixed with `warning: `.
    pub lines: Mutex<Vec<String>>,
    /// (key, label, done, total) of every task, in the order of their first report.
    pub tasks: Mutex<Vec<(String, String, u64, u64)>>,
}

impl Recorder {
    /// The lines so far.
    pub fn lines(&self) -> Vec<String> {
        self.lines.lock().map(|l| l.clone()).unwrap_or_default()
    }
}

impl Observer for Recorder {
    fn line(&self, text: &str) {
        if let Ok(mut l) = self.lines.lock() {
            l.push(text.to_string());
        }
    }

    fn progress(&self, key: &str, p: Progress<'_>) {
        if let Ok(mut t) = self.tasks.lock() {
            match t.iter_mut().find(|(k, ..)| k == key) {
                Some(task) => (task.2, task.3) = (p.done, p.total),
                None => t.push((key.to_string(), p.label.to_string(), p.done, p.total)),
            }
        }
    }

    fn finish(&self, _: &str) {}
}

/// A task of an observer that counts up and ends when dropped.
pub(crate) struct Task<'o> {
    obs: &'o dyn Observer,
    key: String,
    label: String,
    unit: &'static str,
    done: u64,
    total: u64,
}

impl<'o> Task<'o> {
    pub(crate) fn new(obs: &'o dyn Observer, label: impl Into<String>, total: u64, unit: &'static str) -> Task<'o> {
        let label = label.into();
        let t = Task { obs, key: label.clone(), label, unit, done: 0, total };
        t.report(None);
        t
    }

    fn report(&self, message: Option<&str>) {
        let p = Progress { label: &self.label, unit: self.unit, done: self.done, total: self.total, message };
        self.obs.progress(&self.key, p);
    }

    pub(crate) fn inc(&mut self) {
        self.done += 1;
        self.report(None);
    }

    pub(crate) fn set(&mut self, done: u64, total: u64) {
        (self.done, self.total) = (done, total);
        self.report(None);
    }

    pub(crate) fn message(&self, m: &str) {
        self.report(Some(m));
    }
}

impl Drop for Task<'_> {
    fn drop(&mut self) {
        self.obs.finish(&self.key);
    }
}
