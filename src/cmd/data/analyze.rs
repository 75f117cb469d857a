//! `hrc analyze`: the paper's metrics from recordings, with the study's metrics code; and, over a
//! manifest of trials, the study's files and figures, as `hrc study` writes them.

use anyhow::Context as _;
use hrc_core::metrics::Metric;
use hrc_core::policy::PolicyKind;
use hrc_experiment::study::{Seeds, StudyResult, TrialRow};
use hrc_msgs::CellId;
use hrc_record::Recording;
use hrc_record::analyze::{Options, Score, ScoredFrom, score};
use hrc_scene::Scene;
use serde::Serialize;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Recordings to score, one trial each.
    files: Vec<PathBuf>,
    /// One JSON object per file (metrics named as in summary.json), instead of the table.
    #[arg(long)]
    json: bool,
    /// A CSV of trials (participant,algorithm,order,file; files relative to it): write the
    /// study's summary.json, trials.csv, stats.json and figures into --out.
    #[arg(long, value_name = "MANIFEST", conflicts_with = "files")]
    study: Option<PathBuf>,
    /// A session's study database (`hrc session`): H1 and H2 on its trials, H3 on its surveys,
    /// and who and what was left out; with --out, also its ratings as CSV.
    #[arg(long, value_name = "DB", conflicts_with_all = ["files", "study"])]
    session: Option<PathBuf>,
    /// With --session: a trial whose tracking lost more than this leaves the fluency measures, s.
    #[arg(long, default_value_t = hrc_session::analysis::TrackingRule::default().max_dropout_s)]
    max_dropout: f64,
    /// With --session: a trial tracked slower than this leaves the fluency measures, Hz.
    #[arg(long, default_value_t = hrc_session::analysis::TrackingRule::default().min_rate_hz)]
    min_rate: f64,
    /// Where --study writes (out/analysis if absent), and --session its ratings and report.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Score with this scene instead of the one each recording attaches (the built-in
    /// gift-wrapping scene when a recording has none and this is absent).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Score from the tracked hands even when a simulated recording has its ground truth.
    #[arg(long)]
    tracked: bool,
    /// A tracked hand slower than this is still (idle), m/s.
    #[arg(long, default_value_t = hrc_record::analyze::IDLE_SPEED)]
    idle_speed: f64,
}

/// One scored recording, as `--json` prints it.
#[derive(Serialize)]
struct Scored {
    file: String,
    algorithm: Option<String>,
    participant: Option<usize>,
    seed: Option<u64>,
    population: Option<String>,
    /// The recording stops short of its end (a recorder that died): why reading stopped.
    truncated: Option<String>,
    /// Where the scene came from.
    scene: String,
    /// How well the hands were tracked: rate, dropouts, hands lost.
    tracking: hrc_record::quality::Tracking,
    #[serde(flatten)]
    score: Score,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.idle_speed > 0.0 && args.idle_speed.is_finite(),
        "--idle-speed must be positive"
    );
    let options = Options {
        ground_truth: !args.tracked,
        idle_speed: args.idle_speed,
    };
    if let Some(db) = &args.session {
        return session(db, &args);
    }
    let fallback = crate::cmd::load_scene(args.scene.as_deref())?;
    let forced = args.scene.is_some();
    if let Some(manifest) = &args.study {
        let out = args.out.clone().unwrap_or_else(|| "out/analysis".into());
        return study(manifest, &out, &fallback, forced, options);
    }
    anyhow::ensure!(
        !args.files.is_empty(),
        "name the recordings to score, or --study MANIFEST.csv"
    );
    let scored = args
        .files
        .iter()
        .map(|f| scored(f, &fallback, forced, options))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // Written, not printed: `hrc analyze … | head` closing the pipe is an error main handles.
    let mut out = std::io::stdout().lock();
    if args.json {
        for s in &scored {
            writeln!(out, "{}", serde_json::to_string(s)?)?;
        }
    } else {
        write!(out, "{}", table(&scored))?;
    }
    Ok(())
}

fn scored(path: &Path, fallback: &Scene, forced: bool, options: Options) -> anyhow::Result<Scored> {
    let rec = Recording::open(path).with_context(|| format!("reading {}", path.display()))?;
    let cell: CellId = rec
        .meta("cell")
        .ok_or_else(|| anyhow::anyhow!("{}: no hrc metadata naming its cell", path.display()))?
        .parse()
        .with_context(|| format!("{}: the cell in its metadata", path.display()))?;
    let (scene, origin) = match rec.scene() {
        Some((name, text)) if !forced => (
            Scene::from_toml(text, name)
                .with_context(|| format!("{}: its attached scene", path.display()))?,
            format!("attached ({name})"),
        ),
        _ if forced => (fallback.clone(), "--scene".to_owned()),
        _ => (
            fallback.clone(),
            "none attached: the built-in gift-wrapping scene".to_owned(),
        ),
    };
    Ok(Scored {
        file: path.display().to_string(),
        algorithm: rec.meta("algorithm").map(str::to_owned),
        participant: rec.meta("participant").and_then(|p| p.parse().ok()),
        seed: rec.meta("seed").and_then(|p| p.parse().ok()),
        population: rec.meta("population").map(str::to_owned),
        truncated: rec.truncated.clone(),
        scene: origin,
        tracking: hrc_record::quality::tracking(&rec, &cell),
        score: score(&rec, &cell, &scene, options),
    })
}

/// The metrics as `hrc run` prints them, one column per recording, then what each cannot say.
fn table(scored: &[Scored]) -> String {
    let mut out = format!("{:<20}", "metric");
    let name = |s: &Scored| {
        s.algorithm.clone().unwrap_or_else(|| {
            Path::new(&s.file)
                .file_stem()
                .map_or(String::new(), |n| n.to_string_lossy().into())
        })
    };
    for s in scored {
        out += &format!(" {:>17}", name(s));
    }
    out.push('\n');
    for metric in Metric::ALL {
        out += &format!("{metric:<20}");
        for s in scored {
            match *s.score.metrics.get(metric) {
                Some(v) => out += &format!(" {v:>17.3}"),
                None => out += &format!(" {:>17}", "—"),
            }
        }
        out.push('\n');
    }
    for s in scored {
        out += &format!(
            "\n{}: {}, scored from {}, scene {}",
            s.file,
            if s.score.completed {
                "completed"
            } else {
                "NOT completed"
            },
            match s.score.scored_from {
                ScoredFrom::GroundTruth => "the simulation's ground truth",
                ScoredFrom::Tracked => "the tracked hands",
            },
            s.scene
        );
        out += &format!(
            "\n  tracking: {} hand samples at {:.1} Hz, {} lost for {:.2} s in all, longest gap {:.2} s",
            s.tracking.samples,
            s.tracking.rate_hz,
            s.tracking.hands_lost,
            s.tracking.dropout_s,
            s.tracking.longest_gap_s
        );
        if let Some(why) = &s.truncated {
            out += &format!(
                "\n  the file ends early, {why}: its recorder stopped without finishing it; what it holds is scored"
            );
        }
        for n in &s.score.notes {
            out += &format!("\n  {n}");
        }
        for m in &s.score.missing {
            out += &format!(
                "\n  cannot compute {}: {}",
                Metric::list(&m.metrics),
                m.reason
            );
        }
        if let Some(v) = &s.score.precedence_violations {
            out += &format!("\n  task precedence violations: {}", v.len());
            for v in v {
                out += &format!(
                    "\n    {:.2} s  {} begun before {}",
                    v.t,
                    v.task,
                    v.waiting_on.join(", ")
                );
            }
        }
        for (key, n) in &s.score.invalid {
            out += &format!("\n  skipped {n} samples on {key} that are not valid messages");
        }
        out.push('\n');
    }
    out
}

/// `hrc analyze --session`: the study database's analysis; with `--out` (given), its files too.
fn session(db: &Path, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        db.exists(),
        "{}: no study database there (hrc session creates one)",
        db.display()
    );
    let rule = hrc_session::analysis::TrackingRule {
        max_dropout_s: args.max_dropout,
        min_rate_hz: args.min_rate,
    };
    let db = hrc_session::db::Db::open_read_only(db)?;
    let q = db.questionnaire()?;
    let ratings = db.ratings()?;
    let report = hrc_session::analysis::analyze(&db.participants()?, &ratings, &q, rule);
    let mut stdout = std::io::stdout().lock();
    if args.json {
        writeln!(stdout, "{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        write!(stdout, "{}", hrc_session::analysis::text(&report))?;
    }
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        let csv = out.join("ratings.csv");
        let json = out.join("session.json");
        write_whole(
            &csv,
            hrc_session::analysis::ratings_csv(&ratings, &q).as_bytes(),
        )?;
        write_whole(&json, serde_json::to_string_pretty(&report)?.as_bytes())?;
        if !args.json {
            writeln!(stdout, "Wrote {} and {}.", csv.display(), json.display())?;
        }
    }
    Ok(())
}

/// Write `path` whole or not at all: a temporary file beside it, synced, then renamed.
fn write_whole(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("partial");
    let mut f =
        std::fs::File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

/// `hrc analyze --study`: the manifest's trials scored, then the study's files.
fn study(
    manifest: &Path,
    out: &Path,
    fallback: &Scene,
    forced: bool,
    options: Options,
) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(manifest)
        .with_context(|| format!("cannot read {}", manifest.display()))?;
    let dir = manifest.parent().unwrap_or(Path::new("."));
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header = lines.next().map(|(_, h)| h.trim()).unwrap_or_default();
    anyhow::ensure!(
        header == "participant,algorithm,order,file",
        "{}:1: the header must be participant,algorithm,order,file (it is {header:?})",
        manifest.display()
    );
    let mut rows = vec![];
    let mut seeds = std::collections::BTreeSet::new();
    let mut precedence = false;
    for (n, line) in lines {
        let at = || format!("{}:{}", manifest.display(), n + 1);
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let [participant, algorithm, order, file] = f[..] else {
            anyhow::bail!("{}: 4 fields, not {}", at(), f.len());
        };
        let participant: usize = participant
            .parse()
            .with_context(|| format!("{}: participant", at()))?;
        let algorithm: PolicyKind = algorithm
            .parse()
            .map_err(|e| anyhow::anyhow!("{}: algorithm: {e}", at()))?;
        let order: usize = order.parse().with_context(|| format!("{}: order", at()))?;
        let path = dir.join(file);
        let s = scored(&path, fallback, forced, options).with_context(at)?;
        let metrics = s.score.complete().map_err(|m| {
            anyhow::anyhow!(
                "{}: {} cannot give {}: {}",
                at(),
                path.display(),
                Metric::list(&m.metrics),
                m.reason
            )
        })?;
        seeds.insert(s.seed);
        rows.push(TrialRow {
            participant,
            algorithm,
            order,
            completed: s.score.completed,
            metrics,
            sim_time: s.score.duration_s,
            population: s.population.unwrap_or_else(|| "recorded".into()),
            protective_stop_s: s.score.protective_stop_s.unwrap_or(0.0),
            precedence_violations: s.score.precedence_violations.as_ref().map_or(0, Vec::len),
        });
        precedence |= s.score.precedence_violations.is_some();
    }
    let participants: std::collections::BTreeSet<usize> =
        rows.iter().map(|r| r.participant).collect();
    for p in &participants {
        for k in PolicyKind::ALL {
            let n = rows
                .iter()
                .filter(|r| r.participant == *p && r.algorithm == k)
                .count();
            anyhow::ensure!(
                n == 1,
                "{}: participant {p} has {n} {k} trials; the within-subjects analysis needs one per algorithm",
                manifest.display()
            );
        }
    }
    rows.sort_by_key(|r| (r.participant, r.order));
    let result = Seeds::one(StudyResult {
        participants: participants.len(),
        precedence,
        // The study's seed when every recording names the same one.
        seed: match seeds.len() {
            1 => seeds.first().copied().flatten().unwrap_or(0),
            _ => 0,
        },
        rows,
    });
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let written = crate::cmd::sim::study::write_outputs(&result, out)?;
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    let mut stdout = std::io::stdout().lock();
    write!(stdout, "{}", result.table())?;
    writeln!(stdout, "Wrote {}.", names.join(", "))?;
    Ok(())
}
