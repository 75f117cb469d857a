//! `hrc study`: the paper's study on the simulated cell, with its table, files and figures.

use crate::cmd::write_file;
use anyhow::Context as _;
use hrc_experiment::study::{Seeds, StudyConfig, StudyResult, run_study, run_study_with};
use hrc_experiment::trial::run_trial_tapped;
use hrc_scene::Scene;
use std::io::{IsTerminal as _, Write as _};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pick: crate::cmd::StudyPick,
    #[command(flatten)]
    seeds: crate::cmd::SeedsArg,
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// Where summary.json, stats.json, trials.csv and the figures go.
    #[arg(long, default_value = "out/study")]
    out: PathBuf,
    /// Worker threads; results do not depend on it. Default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// Speed and separation monitoring off in the arm driver, for every algorithm (an ablation).
    #[arg(long)]
    no_ssm: bool,
    /// Also write every trial as a recording into this directory (one MCAP file per trial, as
    /// `hrc record` writes them, and `manifest.csv` for `hrc analyze --study`); one seed only.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
}

/// `summary.json`, `stats.json`, `trials.csv` and the figures of a study over its seeds, into
/// `out`: for `hrc study`, and for `hrc analyze --study` over recordings.
pub fn write_outputs(result: &Seeds, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let summary = serde_json::to_string_pretty(&result.summary())? + "\n";
    let stats = serde_json::to_string_pretty(&result.analysis())? + "\n";
    let mut written = vec![
        write_file(out, "summary.json", &summary)?,
        write_file(out, "stats.json", &stats)?,
        write_file(out, "trials.csv", &result.trials_csv())?,
    ];
    for (name, svg) in result.figures() {
        written.push(write_file(out, name, &svg)?);
    }
    Ok(written)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let seeds = args.seeds.list(args.pick.seed)?;
    anyhow::ensure!(
        args.record.is_none() || seeds.len() == 1,
        "--record writes one study's trials: give --seeds 1 with it"
    );
    let mut scene = args.scene.load()?;
    if args.no_ssm {
        scene.robot.driver.ssm.enabled = false;
    }
    let config = args.pick.config(args.threads)?;
    let threads = config.threads;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    eprintln!(
        "hrc study: {} participants × 3 algorithms × {} seeds from {}, {} threads, speed and separation monitoring {}",
        config.participants,
        seeds.len(),
        config.seed,
        threads,
        if scene.robot.driver.ssm.enabled {
            "on"
        } else {
            "off"
        }
    );
    let tty = std::io::stderr().is_terminal();
    let started = Instant::now();
    let progress = |done: usize, total: usize| {
        let mut err = std::io::stderr().lock();
        if tty {
            let _ = write!(err, "\r  participants done: {done}/{total}");
            if done == total {
                let _ = writeln!(err);
            }
        } else if done == total || done.is_multiple_of((total / 4).max(1)) {
            let _ = writeln!(err, "  participants done: {done}/{total}");
        }
    };
    let result = match &args.record {
        None if seeds.len() > 1 => {
            Seeds::run(&scene, &config, &seeds, |seed| eprintln!("  seed {seed}"))?
        }
        None => Seeds::one(run_study(&scene, &config, progress)?),
        Some(dir) => Seeds::one(recorded_study(&scene, &config, progress, dir)?),
    };
    let wall = started.elapsed().as_secs_f64();
    let simulated: f64 = result
        .results
        .iter()
        .flat_map(|r| &r.rows)
        .map(|r| r.sim_time)
        .sum();

    out!("{}", result.table())?;
    outln!(
        "Simulated {simulated:.0} s in {wall:.2} s of wall time on {threads} threads ({:.0} simulated s per wall s).",
        simulated / wall
    )?;

    let mut written = write_outputs(&result, &args.out)?;
    if let Some(dir) = &args.record {
        written.push(dir.join("manifest.csv"));
    }
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    outln!("Wrote {}.", names.join(", "))?;
    Ok(())
}

/// The study with every trial recorded into `dir`, and the manifest of the recordings.
fn recorded_study(
    scene: &Scene,
    config: &StudyConfig,
    progress: impl Fn(usize, usize) + Sync,
    dir: &Path,
) -> anyhow::Result<StudyResult> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let cell = hrc_experiment::trial::cell();
    let keys = hrc_msgs::Keys::new(&cell);
    let start = hrc_recorder::now_ns();
    let scene_file = hrc_record::SceneFile {
        name: "scene.toml".into(),
        text: scene.to_toml(),
    };
    let result = run_study_with(scene, config, progress, |info, setup| {
        let name = file_name(info.participant, info.order, setup.algorithm);
        let path = dir.join(&name);
        let mut meta = hrc_record::Meta::new(cell.clone(), "hrc study", start);
        meta.algorithm = Some(setup.algorithm.name().to_owned());
        meta.participant = Some(info.participant);
        meta.seed = Some(config.seed);
        meta.scene = Some(scene_file.clone());
        meta.extra = [
            ("order", info.order.to_string()),
            ("population", info.population.clone()),
            ("trial_seed", setup.seed.to_string()),
        ]
        .map(|(k, v)| (k.to_owned(), v))
        .into();
        let file = std::fs::File::create(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let cannot = || format!("cannot write the recording {}", path.display());
        let writer = hrc_record::RecordWriter::new(std::io::BufWriter::new(file), &meta)
            .with_context(cannot)?
            .with_derive(hrc_foxglove::RecordScene::boxed(hrc_view::ViewConfig::new(
                cell.clone(),
                scene,
            )));
        let mut tap = hrc_record::tap::RecordTap::new(writer);
        let outcome = run_trial_tapped(scene, setup, &keys, &mut tap)?;
        let mut out = tap.finish().with_context(cannot)?;
        out.flush().with_context(cannot)?;
        Ok::<_, anyhow::Error>(outcome)
    })?;
    let mut manifest = String::from("participant,algorithm,order,file\n");
    for r in &result.rows {
        let name = file_name(r.participant, r.order, r.algorithm);
        manifest += &format!("{},{},{},{name}\n", r.participant, r.algorithm, r.order);
    }
    write_file(dir, "manifest.csv", &manifest)?;
    Ok(result)
}

fn file_name(participant: usize, order: usize, algorithm: hrc_core::policy::PolicyKind) -> String {
    format!("p{participant:02}-{order}-{}.mcap", algorithm.name())
}
