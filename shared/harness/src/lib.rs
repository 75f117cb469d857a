//! # hrc-harness: the cell's programs as processes
//!
//! What `hrc bench latency`, `hrc soak` and the end-to-end tests share when they start the router
//! and the services as separate processes: where the binaries are, a child killed when it is
//! dropped, a router of their own on a free loopback port (open, or with the shipped access
//! control and fresh credentials), waiting for a condition with a bound, percentiles. With the
//! `testing` feature (tests only, never the shipping binary): building the service binaries with
//! cargo, and a Python venv for checks with libraries we did not write.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub use hrc_node::free_port;

/// The service binaries, as cargo builds them beside `hrc`.
pub const SERVICES: [&str; 4] = [
    "hrc-perception",
    "hrc-intent",
    "hrc-planner",
    "hrc-arm-driver",
];

/// How long a process started by the harness may take to be ready (its liveliness token, a router
/// that answers). A service is ready in well under a second on an idle machine; the first start of
/// a debug build on a loaded 2-core CI machine took several seconds. Past this, a run is broken.
pub const READY_WITHIN: Duration = Duration::from_secs(30);

/// The directory of `exe` (the `hrc` binary), which must hold every binary of `names` too.
pub fn beside(exe: &Path, names: &[&str]) -> anyhow::Result<PathBuf> {
    let dir = exe
        .parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| anyhow::anyhow!("no directory for {}", exe.display()))?;
    for name in names {
        anyhow::ensure!(
            dir.join(name).exists(),
            "{name} is not beside {} in {}: build every binary first (cargo build --release --workspace)",
            exe.file_name()
                .map_or("hrc".into(), |n| n.to_string_lossy()),
            dir.display()
        );
    }
    Ok(dir)
}

#[cfg(feature = "testing")]
/// For tests: the directory of `exe`, with the binaries of `packages` built there by cargo (the
/// same profile as the test) if any of `names` is missing.
pub fn built_beside(exe: &Path, packages: &[&str], names: &[&str]) -> anyhow::Result<PathBuf> {
    if beside(exe, names).is_err() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.arg("build");
        for p in packages {
            cmd.args(["-p", p]);
        }
        let status = cmd.status()?;
        anyhow::ensure!(status.success(), "building {packages:?} failed");
    }
    beside(exe, names)
}

/// Poll `ready` every 50 ms until it says so, or fail after `limit`.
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

/// The `q` quantile (0 to 1) of sorted values, by the nearest rank; NaN for none.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
}

/// A child process, killed when dropped, whatever happens to the code that started it.
pub struct Proc(Child);

impl Proc {
    /// `program args`, its logs on stderr at warning level, no stdin or stdout.
    pub fn spawn(program: &Path, args: &[&str]) -> anyhow::Result<Self> {
        let mut cmd = Command::new(program);
        cmd.args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        Self::start(&mut cmd)
    }

    /// Any command, as the caller set it up.
    pub fn start(cmd: &mut Command) -> anyhow::Result<Self> {
        cmd.spawn()
            .map(Proc)
            .map_err(|e| anyhow::anyhow!("starting {:?}: {e}", cmd.get_program()))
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

    /// CPU time it has used so far, user and system, s (`/proc/PID/stat`, at the usual 100 ticks a
    /// second); `None` once it has exited.
    pub fn cpu_seconds(&self) -> Option<f64> {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.pid())).ok()?;
        // After the command name, which is in parentheses and may hold spaces.
        let rest = &stat[stat.rfind(')')? + 2..];
        let f: Vec<&str> = rest.split(' ').collect();
        let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
        Some(ticks as f64 / 100.0)
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        matches!(self.0.try_wait(), Ok(None))
    }

    /// Ask it to stop as Ctrl-C does (SIGINT), then wait at most `within` for it to exit.
    pub fn interrupt(&mut self, within: Duration) -> anyhow::Result<std::process::ExitStatus> {
        let status = Command::new("kill")
            .args(["-INT", &self.pid().to_string()])
            .status()?;
        anyhow::ensure!(status.success(), "kill -INT {} failed", self.pid());
        self.wait(within)
    }

    /// Wait at most `within` for it to exit.
    pub fn wait(&mut self, within: Duration) -> anyhow::Result<std::process::ExitStatus> {
        let deadline = Instant::now() + within;
        loop {
            if let Some(status) = self.0.try_wait()? {
                return Ok(status);
            }
            anyhow::ensure!(
                Instant::now() < deadline,
                "process {} still runs after {within:?}",
                self.pid()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Wait until a line of its standard error (started with a pipe there) contains `what`, then
    /// keep draining it on a thread, so that it never blocks on a full pipe.
    pub fn wait_for_stderr(&mut self, what: &str) -> anyhow::Result<()> {
        use std::io::BufRead as _;
        let err = self
            .0
            .stderr
            .take()
            .ok_or_else(|| anyhow::anyhow!("process {}: stderr is not piped", self.pid()))?;
        let mut lines = std::io::BufReader::new(err).lines();
        loop {
            match lines.next() {
                Some(Ok(l)) if l.contains(what) => break,
                Some(Ok(_)) => {}
                _ => anyhow::bail!("process {} ended before saying {what:?}", self.pid()),
            }
        }
        std::thread::spawn(move || lines.for_each(drop));
        Ok(())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A router of its own for a run of services as processes, on a free loopback port: open, or with
/// the shipped access control (`deploy/zenoh/router.json5`) and fresh credentials, every process
/// then its own authenticated client.
pub struct RunBus {
    pub endpoint: String,
    pub cell: hrc_msgs::CellId,
    /// The credentials and the router's configuration, removed with the bus; `None` when open.
    secrets: Option<PathBuf>,
    /// A folder of the bus's own for what its services keep (the arm driver's latch), removed
    /// with it.
    state: PathBuf,
    router: Proc,
}

/// A fresh folder for a bus's services to keep things in.
fn state_dir(cell: &hrc_msgs::CellId, endpoint: &str) -> anyhow::Result<PathBuf> {
    let port = endpoint.rsplit(':').next().unwrap_or("0");
    let dir = std::env::temp_dir().join(format!("hrc-bus-{}-{cell}-{port}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

/// The shipped router configuration, written beside fresh credentials for a secure run.
const ROUTER_CONFIG: &str = include_str!("../../../deploy/zenoh/router.json5");

impl RunBus {
    /// An open router, `hrc router` of the binary `hrc`.
    pub fn open(hrc: &Path, cell: hrc_msgs::CellId) -> anyhow::Result<Self> {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
        let router = Proc::spawn(hrc, &["router", "--listen", &endpoint])?;
        Ok(Self {
            state: state_dir(&cell, &endpoint)?,
            endpoint,
            cell,
            secrets: None,
            router,
        })
    }

    /// A router with the shipped access control and fresh credentials.
    pub fn secure(hrc: &Path, cell: hrc_msgs::CellId) -> anyhow::Result<Self> {
        let dir = std::env::temp_dir().join(format!("hrc-run-{}-{cell}", std::process::id()));
        hrc_node::credentials::write(&dir)?;
        let config = dir.join("router.json5");
        let started = std::fs::write(&config, ROUTER_CONFIG)
            .map_err(anyhow::Error::from)
            .and_then(|()| -> anyhow::Result<(String, Proc)> {
                let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
                let dictionary = dir.join(hrc_node::credentials::DICTIONARY);
                let router = Proc::spawn(
                    hrc,
                    &[
                        "router",
                        "--config",
                        &config.display().to_string(),
                        "--listen",
                        &endpoint,
                        "--credentials",
                        &dictionary.display().to_string(),
                    ],
                )?;
                Ok((endpoint, router))
            });
        match started {
            Ok((endpoint, router)) => Ok(Self {
                state: state_dir(&cell, &endpoint)?,
                endpoint,
                cell,
                secrets: Some(dir),
                router,
            }),
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                Err(e)
            }
        }
    }

    /// The router's process.
    pub fn router(&mut self) -> &mut Proc {
        &mut self.router
    }

    /// The user and password file a client of this bus authenticates with as `user`; `None` when
    /// the bus is open.
    pub fn credentials(&self, user: &str) -> Option<(String, PathBuf)> {
        self.secrets.as_ref().map(|dir| {
            (
                user.to_owned(),
                hrc_node::credentials::password_file(dir, user),
            )
        })
    }

    /// The bus flags of a service process that runs as `user` (no credentials when open).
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
        if let Some((user, file)) = self.credentials(user) {
            a.extend(["--user".to_owned(), user, "--password-file".to_owned()]);
            a.push(file.display().to_string());
        }
        a
    }

    /// Start the service binary `program` on this bus as `user`, with `extra` arguments. An arm
    /// driver of a bus keeps its latch in the bus's own folder and starts released (its arm is the
    /// simulated one); a test of how a driver starts sets `HRC_START_RESUMED` itself.
    pub fn spawn(&self, program: &Path, user: &str, extra: &[&str]) -> anyhow::Result<Proc> {
        let mut a = self.service_args(user);
        a.extend(extra.iter().map(|s| s.to_string()));
        let mut cmd = Command::new(program);
        cmd.args(&a)
            .env("RUST_LOG", "warn")
            .env("HRC_LATCH_FILE", self.latch_file())
            .env("HRC_START_RESUMED", "true")
            .env("HRC_FIRST_START", "true")
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        Proc::start(&mut cmd)
    }

    /// Where an arm driver of this bus keeps its e-stop latch.
    pub fn latch_file(&self) -> PathBuf {
        self.state.join("latch.json")
    }
}

impl RunBus {
    /// `hrc record` of this bus's cell into `out`, as the observer when the bus is secure, once it
    /// has subscribed (`hrc` is the binary). Stop it with [`Proc::interrupt`] to finish the file.
    pub fn recorder(&self, hrc: &Path, out: &Path, extra: &[&str]) -> anyhow::Result<Proc> {
        let out = out.display().to_string();
        let mut args = vec!["--out", out.as_str()];
        args.extend(extra);
        self.observing(hrc, "record", &args, "hrc record:")
    }

    /// `hrc view` of this bus's cell serving at `listen`, as the observer when the bus is secure,
    /// once it serves (`hrc` is the binary).
    pub fn viewer(&self, hrc: &Path, listen: &str, extra: &[&str]) -> anyhow::Result<Proc> {
        let mut args = vec!["--listen", listen];
        args.extend(extra);
        self.observing(hrc, "view", &args, "hrc view:")
    }

    /// `hrc COMMAND` on this bus's cell with `args`, as the observer when the bus is secure, once
    /// it says `ready` on stderr.
    fn observing(
        &self,
        hrc: &Path,
        command: &str,
        args: &[&str],
        ready: &str,
    ) -> anyhow::Result<Proc> {
        let mut cmd = Command::new(hrc);
        cmd.args([
            command,
            "--connect",
            &self.endpoint,
            "--cell",
            self.cell.as_str(),
        ])
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
        if let Some((user, file)) = self.credentials("observer") {
            cmd.args(["--user", &user]).arg("--password-file").arg(file);
        }
        let mut p = Proc::start(&mut cmd)?;
        p.wait_for_stderr(ready)?;
        Ok(p)
    }
}

impl Drop for RunBus {
    fn drop(&mut self) {
        if let Some(dir) = &self.secrets {
            let _ = std::fs::remove_dir_all(dir);
        }
        let _ = std::fs::remove_dir_all(&self.state);
    }
}

#[cfg(feature = "testing")]
/// For tests that check our output with libraries we did not write: a Python virtual environment
/// in `dir` with `packages` (pinned PyPI requirements) installed, made once; its interpreter.
///
/// Tests run in parallel threads and test binaries in parallel processes, and more than one may
/// want the same venv first: an exclusive lock on `dir.lock` makes one of them build it while the
/// others wait, then find it ready.
pub fn python_venv(dir: &Path, packages: &[&str]) -> anyhow::Result<PathBuf> {
    let py = dir.join("bin/python");
    let ready = dir.join(".ready");
    let want = packages.join("\n");
    if let Some(parent) = dir.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let lock_path = dir.with_extension("lock");
    let lock = std::fs::File::create(&lock_path)
        .map_err(|e| anyhow::anyhow!("{}: {e}", lock_path.display()))?;
    lock.lock()
        .map_err(|e| anyhow::anyhow!("locking {}: {e}", lock_path.display()))?;
    if std::fs::read_to_string(&ready).is_ok_and(|have| have == want) {
        return Ok(py);
    }
    let status = Command::new("python3")
        .args(["-m", "venv"])
        .arg(dir)
        .status()
        .map_err(|e| anyhow::anyhow!("python3 (with venv) is needed for this test: {e}"))?;
    anyhow::ensure!(status.success(), "python3 -m venv {} failed", dir.display());
    if packages.is_empty() {
        std::fs::write(&ready, want)?;
        return Ok(py);
    }
    let status = Command::new(&py)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(packages)
        .status()?;
    anyhow::ensure!(status.success(), "pip install {packages:?} failed");
    std::fs::write(&ready, want)?;
    Ok(py)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 0.5), 51.0);
        assert_eq!(percentile(&v, 0.99), 99.0);
        assert_eq!(percentile(&v, 1.0), 100.0);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[cfg(feature = "testing")]
    #[test]
    fn tests_that_want_one_venv_at_once_share_it() {
        let Ok(true) = Command::new("python3")
            .args(["-c", "import venv"])
            .status()
            .map(|s| s.success())
        else {
            eprintln!("skipped: no python3 with venv");
            return;
        };
        let root = std::env::temp_dir().join(format!("hrc-venv-race-{}", std::process::id()));
        let dir = root.join("venv");
        let made: Vec<anyhow::Result<PathBuf>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4).map(|_| s.spawn(|| python_venv(&dir, &[]))).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let _ = std::fs::remove_dir_all(&root);
        for r in made {
            assert_eq!(r.unwrap(), dir.join("bin/python"));
        }
    }

    #[test]
    fn a_dropped_proc_is_killed_and_a_missing_binary_is_named() {
        let mut p = Proc::spawn(Path::new("/bin/sleep"), &["30"]).unwrap();
        assert!(p.running());
        let pid = p.pid();
        assert!(p.rss_kib().is_some());
        drop(p);
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists() || {
                // A zombie reaped by wait is gone; a recycled pid would not be our sleep.
                let cmdline =
                    std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default();
                !cmdline.starts_with("/bin/sleep")
            }
        );
        let err = beside(Path::new("/bin/sleep"), &["no-such-binary"]).unwrap_err();
        assert!(err.to_string().contains("no-such-binary"), "{err}");
    }
}
