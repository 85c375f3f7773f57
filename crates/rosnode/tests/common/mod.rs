//! What the ROS tests share: a roscore on a free port, stopped when dropped, and the log.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A child process stopped with SIGINT (roscore then stops rosmaster and rosout) when dropped.
pub struct Stop(pub Child);

impl Drop for Stop {
    fn drop(&mut self) {
        let _ = Command::new("kill").args(["-INT", &self.0.id().to_string()]).status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Does `cmd args` run and succeed.
pub fn have(cmd: &str, args: &[&str]) -> bool {
    Command::new(cmd).args(args).stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// Is Debian's roscore on the PATH.
pub fn have_roscore() -> bool {
    have("which", &["roscore"])
}

/// The environment a ROS process of the test runs with.
pub fn ros_env(c: &mut Command, uri: &str, home: &Path) {
    c.env("ROS_MASTER_URI", uri).env("ROS_IP", "127.0.0.1").env("ROS_HOME", home);
}

/// A roscore on a free port of 127.0.0.1 (its logs under `home`), and its URI.
pub fn roscore(home: &Path) -> (Stop, String) {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let uri = format!("http://127.0.0.1:{port}");
    let mut core = Command::new("roscore");
    core.args(["-p", &port.to_string()]).stdout(Stdio::null()).stderr(Stdio::null());
    ros_env(&mut core, &uri, home);
    (Stop(core.spawn().unwrap()), uri)
}

/// foresee's log (up to `level`) and roslibrust's warnings on stderr.
pub fn log_to_stderr(level: log::LevelFilter) {
    struct StderrLog(log::LevelFilter);
    impl log::Log for StderrLog {
        fn enabled(&self, m: &log::Metadata<'_>) -> bool {
            let t = m.target();
            (t.starts_with("foresee") && m.level() <= self.0)
                || (t.starts_with("roslibrust") && m.level() <= log::Level::Warn)
        }
        fn log(&self, r: &log::Record<'_>) {
            if self.enabled(r.metadata()) {
                eprintln!("[{} {}] {}", r.level(), r.target(), r.args());
            }
        }
        fn flush(&self) {}
    }
    if log::set_boxed_logger(Box::new(StderrLog(level))).is_ok() {
        log::set_max_level(level);
    }
}

/// Waits up to `timeout` for `path` to exist.
pub fn wait_for(path: &Path, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if path.exists() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}
