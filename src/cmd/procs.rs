//! What the commands that start the services as processes share (`hrc bench latency`, `hrc soak`):
//! where the binaries are, children killed when dropped, a free port, waiting, percentiles.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub const SERVICES: [&str; 4] = [
    "hrc-perception",
    "hrc-intent",
    "hrc-planner",
    "hrc-arm-driver",
];

/// The directory of the `hrc` binary, which must hold the four service binaries too.
pub fn service_dir() -> anyhow::Result<PathBuf> {
    let dir = std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| anyhow::anyhow!("no directory for the hrc binary"))?;
    for name in SERVICES {
        anyhow::ensure!(
            dir.join(name).exists(),
            "{name} is not beside hrc in {}: build every binary first (cargo build --release --workspace)",
            dir.display()
        );
    }
    Ok(dir)
}

pub async fn wait_until<F, Fut>(limit: Duration, mut ready: F) -> anyhow::Result<()>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = anyhow::Result<bool>>,
{
    let started = Instant::now();
    while !ready().await? {
        anyhow::ensure!(
            started.elapsed() < limit,
            "not ready after {} s",
            limit.as_secs()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok(())
}

/// A port the kernel just gave out, free again for the router to take.
pub fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// The `q` quantile (0 to 1) of sorted, non-empty values, by the nearest rank.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// A child process, killed when dropped. Its logs go to stderr at warning level.
pub struct Proc(Child);

impl Proc {
    pub fn spawn(program: &Path, args: &[&str]) -> anyhow::Result<Self> {
        let child = Command::new(program)
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| anyhow::anyhow!("starting {}: {e}", program.display()))?;
        Ok(Proc(child))
    }

    pub fn pid(&self) -> u32 {
        self.0.id()
    }

    /// Resident memory now, KiB (`VmRSS` of /proc/PID/status); `None` once it has exited.
    pub fn rss_kib(&self) -> Option<u64> {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.pid())).ok()?;
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        matches!(self.0.try_wait(), Ok(None))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
