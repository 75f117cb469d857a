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

/// The bus of a run of services as processes: a router of its own on a free loopback port, open,
/// or with the shipped access control (`deploy/zenoh/router.json5`) and fresh credentials, every
/// process then its own authenticated client.
pub struct RunBus {
    pub endpoint: String,
    pub cell: hrc_msgs::CellId,
    /// The credentials and the router's configuration, removed with the bus; `None` when open.
    secrets: Option<PathBuf>,
    router: Proc,
}

/// The shipped router configuration, written beside fresh credentials for a secure run.
const ROUTER_CONFIG: &str = include_str!("../../deploy/zenoh/router.json5");

impl RunBus {
    pub fn open(cell: hrc_msgs::CellId) -> anyhow::Result<Self> {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
        let router = Proc::spawn(
            &std::env::current_exe()?,
            &["router", "--listen", &endpoint],
        )?;
        Ok(Self {
            endpoint,
            cell,
            secrets: None,
            router,
        })
    }

    pub fn secure(cell: hrc_msgs::CellId) -> anyhow::Result<Self> {
        let dir = std::env::temp_dir().join(format!("hrc-run-{}-{cell}", std::process::id()));
        hrc_node::credentials::write(&dir)?;
        let config = dir.join("router.json5");
        std::fs::write(&config, ROUTER_CONFIG)?;
        let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
        let dictionary = dir.join(hrc_node::credentials::DICTIONARY);
        let router = Proc::spawn(
            &std::env::current_exe()?,
            &[
                "router",
                "--config",
                &config.display().to_string(),
                "--listen",
                &endpoint,
                "--credentials",
                &dictionary.display().to_string(),
            ],
        );
        let router = match router {
            Ok(r) => r,
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                return Err(e);
            }
        };
        Ok(Self {
            endpoint,
            cell,
            secrets: Some(dir),
            router,
        })
    }

    /// The router's process.
    pub fn router(&mut self) -> &mut Proc {
        &mut self.router
    }

    /// The bus flags of a service process that runs as `user` (ignored when open).
    pub fn service_args(&self, user: &str) -> Vec<String> {
        let mut a: Vec<String> = [
            "--mode",
            "client",
            "--connect",
            &self.endpoint,
            "--cell",
            self.cell.as_str(),
            "--cfg",
            "connect/timeout_ms:-1",
        ]
        .map(str::to_owned)
        .into();
        if let Some(dir) = &self.secrets {
            a.extend([
                "--user".to_owned(),
                user.to_owned(),
                "--password-file".to_owned(),
            ]);
            a.push(
                hrc_node::credentials::password_file(dir, user)
                    .display()
                    .to_string(),
            );
        }
        a
    }

    /// Start the service binary `program` on this bus as `user`, with `extra` arguments.
    pub fn spawn(&self, program: &Path, user: &str, extra: &[&str]) -> anyhow::Result<Proc> {
        let mut a = self.service_args(user);
        a.extend(extra.iter().map(|s| s.to_string()));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        Proc::spawn(program, &a)
    }

    /// A session of this process on the bus, as the observer when secure; waits for the router.
    pub async fn observer(&self) -> anyhow::Result<zenoh::Session> {
        let mut me = super::ClientArgs::at(self.cell.clone(), &self.endpoint);
        if let Some(dir) = &self.secrets {
            me.credentials.user = Some("observer".into());
            me.credentials.password_file =
                Some(hrc_node::credentials::password_file(dir, "observer"));
        }
        super::bus_client(&me, None).await
    }
}

impl Drop for RunBus {
    fn drop(&mut self) {
        if let Some(dir) = &self.secrets {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}
