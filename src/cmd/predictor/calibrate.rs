//! `hrc calibrate`: fit the predictor to labelled reaches, compare its models on reaches held out,
//! and write the scene with what the evidence favours. `hrc tracks`: labelled tracks of a
//! noisy-rational reacher with a known β, to check calibration on.

use crate::cmd::load_scene;
use anyhow::{Context as _, bail};
use hrc_core::calibrate::{self, CrossValidation, LabelledSample, Params, Reach, ReachError, Spec};
use hrc_core::predict::{HandSample, PredictorConfig, PredictorModel};
use hrc_core::rng::Rng;
use hrc_msgs::CellId;
use hrc_record::Recording;
use hrc_scene::Scene;
use hrc_world::rational::Walker;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The cell: its goals, and the predictor settings to start from.
    #[arg(long)]
    scene: PathBuf,
    /// A directory of labelled tracks: CSV or JSON Lines with a `goal` column, and recordings
    /// (`.mcap`, labelled by their task events; a study's `manifest.csv` is skipped).
    #[arg(long)]
    tracks: PathBuf,
    /// Folds of the cross-validation over reaches.
    #[arg(long, default_value_t = 5)]
    folds: usize,
    /// Seeds the assignment of reaches to folds.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the scene with the fitted values of the model chosen here (the held-out accuracy, with
    /// no loss late in the reach against the paper's model).
    #[arg(long, value_name = "FILE.toml")]
    out: Option<PathBuf>,
    /// The table, and the model favoured, as JSON.
    #[arg(long)]
    json: bool,
}

/// The heading model's velocity filters tried: the one the held-out likelihood favours is kept.
const HEADING_TAUS: [f64; 4] = [0.02, 0.05, 0.1, 0.2];

/// One labelled track, ready for the predictor.
struct Track {
    origin: String,
    samples: Vec<LabelledSample>,
    /// Goals achieved during the track (a recording's ties), with their times.
    closes: Vec<(f64, usize)>,
}

/// One row of the table: a model, a setting, its held-out figures.
struct Row {
    model: PredictorModel,
    /// The effort prior fitted with it.
    effort: bool,
    /// The heading filter, for the heading model.
    tau: Option<f64>,
    /// Fitted per fold (false: the scene's values, as they are).
    fitted: bool,
    cv: CrossValidation,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scene = load_scene(Some(&args.scene))?;
    anyhow::ensure!(args.folds >= 2, "--folds must be at least 2");
    let tracks = read_tracks(&args.tracks, &scene)?;
    let goals = scene.goal_positions();
    let reaches_with = |tau: f64| -> anyhow::Result<Vec<Reach>> {
        let config = PredictorConfig {
            heading_tau: tau,
            ..scene.predictor.clone()
        };
        let mut all = vec![];
        for t in &tracks {
            let rs = calibrate::reaches(&config, &goals, &t.samples, &t.closes).map_err(
                |e| match e {
                    ReachError::NoLabels => anyhow::anyhow!("{}: {e}", t.origin),
                    _ => anyhow::anyhow!("{}:{e}", t.origin),
                },
            )?;
            all.extend(rs);
        }
        Ok(all)
    };
    // One pass over the tracks per filter: the scene's own filter is one of them, or one more.
    let own_tau = scene.predictor.heading_tau;
    let extra = (!HEADING_TAUS.contains(&own_tau)).then_some(own_tau);
    let by_tau: Vec<(f64, Vec<Reach>)> = HEADING_TAUS
        .into_iter()
        .chain(extra)
        .map(|tau| Ok((tau, reaches_with(tau)?)))
        .collect::<anyhow::Result<_>>()?;
    let own = &by_tau
        .iter()
        .find(|(t, _)| *t == own_tau)
        .expect("the scene's own filter")
        .1;
    anyhow::ensure!(
        own.len() >= args.folds,
        "{}: {} reaches, fewer than the {} folds",
        args.tracks.display(),
        own.len(),
        args.folds
    );
    let start = Params::of(&scene.predictor);
    let cv = |spec, reaches: &[Reach], fit| {
        calibrate::cross_validate(spec, start, reaches, args.folds, args.seed, fit)
    };
    let own_model = scene.predictor.model;
    let mut rows = vec![Row {
        model: own_model,
        effort: scene.predictor.effort_prior > 0.0,
        tau: (own_model == PredictorModel::Heading).then_some(scene.predictor.heading_tau),
        fitted: false,
        cv: cv(Spec::new(own_model, false), own, false),
    }];
    for effort in [false, true] {
        rows.push(Row {
            model: PredictorModel::Paper,
            effort,
            tau: None,
            fitted: true,
            cv: cv(Spec::new(PredictorModel::Paper, effort), own, true),
        });
    }
    for effort in [false, true] {
        for (tau, reaches) in &by_tau[..HEADING_TAUS.len()] {
            rows.push(Row {
                model: PredictorModel::Heading,
                effort,
                tau: Some(*tau),
                fitted: true,
                cv: cv(Spec::new(PredictorModel::Heading, effort), reaches, true),
            });
        }
    }
    let samples: usize = own.iter().map(|r| r.samples.len()).sum();
    let heading = format!(
        "{} tracks, {} reaches, {} samples up to arrival; {}-fold cross-validation over reaches (seed {})",
        tracks.len(),
        own.len(),
        samples,
        args.folds,
        args.seed
    );
    if !args.json {
        outln!("{heading}")?;
        out!("{}", table(&rows))?;
    }

    let choice = choose(&rows);
    let best = choice.row;
    let reaches = match best.tau {
        Some(tau) => &by_tau.iter().find(|(t, _)| *t == tau).expect("tried").1,
        None => own,
    };
    let fit = calibrate::fit(Spec::new(best.model, best.effort), start, reaches);
    let mut predictor = PredictorConfig {
        model: best.model,
        beta: round(fit.params.beta),
        effort_prior: round(fit.params.effort),
        ..scene.predictor.clone()
    };
    if let Some(tau) = best.tau {
        predictor.heading_gain = round(fit.params.gain);
        predictor.heading_tau = tau;
    }
    let chosen = format!(
        "chosen: {}, {}; fitted on every reach: beta = {}{}{}{}",
        setting(best),
        choice.why,
        predictor.beta,
        match best.tau {
            Some(_) => format!(", heading_gain = {}", predictor.heading_gain),
            None => String::new(),
        },
        if best.effort {
            format!(", effort_prior = {}", predictor.effort_prior)
        } else {
            String::new()
        },
        if fit.at_bound {
            " (at its bound: the data never contradicts it)"
        } else {
            ""
        }
    );
    if args.json {
        let json = serde_json::json!({
            "summary": heading,
            "rows": rows.iter().map(row_json).collect::<Vec<_>>(),
            "chosen": {
                "model": best.model.name(),
                "effort_prior": best.effort.then_some(predictor.effort_prior),
                "heading_tau": best.tau,
                "beta": predictor.beta,
                "heading_gain": best.tau.map(|_| predictor.heading_gain),
                "at_bound": fit.at_bound,
                "why": choice.why,
                "rejected": choice.rejected,
            },
        });
        outln!("{json:#}")?;
    } else {
        outln!("{chosen}")?;
    }
    if let Some(out) = &args.out {
        let calibrated = Scene {
            predictor,
            ..scene.clone()
        };
        let text = format!(
            "# {} calibrated by `hrc calibrate` on {} ({} reaches): the {} predictor.\n{}",
            args.scene.display(),
            args.tracks.display(),
            own.len(),
            best.model.name(),
            calibrated.to_toml()
        );
        std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
        if !args.json {
            outln!("wrote {}", out.display())?;
        }
    }
    Ok(())
}

/// The model chosen, and why.
struct Choice<'a> {
    row: &'a Row,
    why: String,
    /// The fitted models left out for losing late accuracy against the paper's, and by how much.
    rejected: Vec<String>,
}

/// Of the fitted models, those that lose no held-out accuracy against the paper's model fitted
/// at 50 % and 75 % of the reach (late in a reach the paper's model is right more often than not,
/// and a robot acts on what it is sure of then); of those, the best mean accuracy at 25, 50 and
/// 75 %, then the best held-out likelihood. The paper's model is always one of them.
fn choose(rows: &[Row]) -> Choice<'_> {
    let paper = rows
        .iter()
        .find(|r| r.fitted && r.model == PredictorModel::Paper && !r.effort)
        .expect("the paper's model fitted");
    let late = |r: &Row| [1, 2].map(|i| r.cv.held_out.accuracy[i] - paper.cv.held_out.accuracy[i]);
    let mut rejected = vec![];
    let mut kept = vec![];
    for r in rows.iter().filter(|r| r.fitted) {
        let [at50, at75] = late(r);
        if at50 < 0.0 || at75 < 0.0 {
            rejected.push(format!(
                "{} ({:+.1} points at 50 %, {:+.1} at 75 %)",
                setting(r),
                100.0 * at50,
                100.0 * at75
            ));
        } else {
            kept.push(r);
        }
    }
    let mean = |r: &Row| r.cv.held_out.accuracy.iter().sum::<f64>() / 3.0;
    let best = kept
        .into_iter()
        .max_by(|a, b| {
            mean(a)
                .total_cmp(&mean(b))
                .then(a.cv.held_out.log_lik.total_cmp(&b.cv.held_out.log_lik))
        })
        .unwrap_or(paper);
    let a = best.cv.held_out.accuracy;
    let mut why = format!(
        "the best mean held-out accuracy ({:.1} / {:.1} / {:.1} % at 25 / 50 / 75 %, log-likelihood {:.4}) of the models that lose nothing at 50 and 75 % against the paper's",
        100.0 * a[0],
        100.0 * a[1],
        100.0 * a[2],
        best.cv.held_out.log_lik
    );
    if !rejected.is_empty() {
        why += &format!("; left out for losing late: {}", rejected.join(", "));
    }
    Choice {
        row: best,
        why,
        rejected,
    }
}

/// Four significant digits: what the data can say, and a file a person can read.
fn round(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(3 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

fn setting(r: &Row) -> String {
    let name = match r.effort {
        true => format!("{} + prior", r.model.name()),
        false => r.model.name().to_owned(),
    };
    match (r.fitted, r.tau) {
        (false, _) => format!("{name} (the scene's values)"),
        (true, Some(tau)) => format!("{name}, tau {tau} s"),
        (true, None) => name,
    }
}

/// The fitted values, averaged over the folds.
fn mean_params(r: &Row) -> Params {
    let n = r.cv.fits.len().max(1) as f64;
    Params {
        beta: r.cv.fits.iter().map(|f| f.params.beta).sum::<f64>() / n,
        gain: r.cv.fits.iter().map(|f| f.params.gain).sum::<f64>() / n,
        effort: r.cv.fits.iter().map(|f| f.params.effort).sum::<f64>() / n,
    }
}

fn row_json(r: &Row) -> serde_json::Value {
    let p = mean_params(r);
    let h = &r.cv.held_out;
    serde_json::json!({
        "model": r.model.name(),
        "heading_tau": r.tau,
        "fitted": r.fitted,
        "beta": p.beta,
        "heading_gain": (r.model == PredictorModel::Heading).then_some(p.gain),
        "effort_prior": r.effort.then_some(p.effort),
        "log_lik": h.log_lik,
        "accuracy_25": h.accuracy[0],
        "accuracy_50": h.accuracy[1],
        "accuracy_75": h.accuracy[2],
        "brier": h.brier,
        "reaches": h.reaches,
        "samples": h.samples,
    })
}

fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<34} {:>9} {:>7} {:>8} {:>9} {:>8} {:>8} {:>8} {:>7}",
        "model (held out)",
        "beta_1/m",
        "gain",
        "prior/m",
        "loglik",
        "acc@25%",
        "acc@50%",
        "acc@75%",
        "brier"
    );
    for r in rows {
        let Params { beta, gain, effort } = mean_params(r);
        let h = &r.cv.held_out;
        let _ = writeln!(
            s,
            "{:<34} {:>9.2} {:>7} {:>8} {:>9.4} {:>7.1}% {:>7.1}% {:>7.1}% {:>7.4}",
            setting(r),
            beta,
            match r.model {
                PredictorModel::Heading => format!("{gain:.2}"),
                PredictorModel::Paper => "-".into(),
            },
            if r.effort || effort > 0.0 {
                format!("{effort:.2}")
            } else {
                "-".into()
            },
            h.log_lik,
            100.0 * h.accuracy[0],
            100.0 * h.accuracy[1],
            100.0 * h.accuracy[2],
            h.brier
        );
    }
    s
}

/// Every labelled track under `dir`, in name order.
fn read_tracks(dir: &Path, scene: &Scene) -> anyhow::Result<Vec<Track>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the tracks directory {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| ["csv", "jsonl", "ndjson", "mcap"].contains(&e))
        })
        // `hrc study --record DIR` writes its manifest beside the recordings.
        .filter(|p| p.file_name().is_none_or(|n| n != "manifest.csv"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!("{}: no tracks (.csv, .jsonl or .mcap files)", dir.display());
    }
    let goal = |origin: &str, at: usize, name: &str| -> anyhow::Result<usize> {
        scene.goal_index(name).ok_or_else(|| {
            let names: Vec<&str> = scene.goals.iter().map(|g| g.name.as_str()).collect();
            anyhow::anyhow!(
                "{origin}:{at}: the label {name:?} is not a goal of the scene ({})",
                names.join(", ")
            )
        })
    };
    let mut tracks = vec![];
    for path in paths {
        let origin = path.display().to_string();
        if path.extension().is_some_and(|e| e == "mcap") {
            tracks.extend(recording_tracks(&path, &origin, &goal)?);
            continue;
        }
        let rows = hrc_world::track::load_labelled(&path)?;
        let samples = rows
            .into_iter()
            .map(|(s, label)| {
                Ok(LabelledSample {
                    at: s.line,
                    sample: s.sample,
                    label: label.map(|n| goal(&origin, s.line, &n)).transpose()?,
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        tracks.push(Track {
            origin,
            samples,
            closes: vec![],
        });
    }
    Ok(tracks)
}

/// A recording's people, one track each (`file.mcap#h1`, sample numbers from 1), closing goals as
/// they are tied.
fn recording_tracks(
    path: &Path,
    origin: &str,
    goal: &dyn Fn(&str, usize, &str) -> anyhow::Result<usize>,
) -> anyhow::Result<Vec<Track>> {
    let rec = Recording::open(path).with_context(|| format!("reading {origin}"))?;
    let cell: CellId = rec
        .meta("cell")
        .ok_or_else(|| anyhow::anyhow!("{origin}: no hrc metadata naming its cell"))?
        .parse()
        .with_context(|| format!("{origin}: the cell in its metadata"))?;
    let labels = hrc_record::labels::labelled_tracks(&rec, &cell);
    if labels.tracks.is_empty() {
        bail!("{origin}: no hand samples of {cell}");
    }
    let closes = labels
        .ties
        .iter()
        .map(|(t, g)| Ok((*t, goal(origin, 0, g.as_str())?)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    labels
        .tracks
        .into_iter()
        .map(|track| {
            let origin = format!("{origin}#{}", track.human);
            let samples = track
                .samples
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    Ok(LabelledSample {
                        at: i + 1,
                        sample: HandSample {
                            t: s.t,
                            position: s.position,
                        },
                        label: s
                            .goal
                            .as_ref()
                            .map(|g| goal(&origin, i + 1, g.as_str()))
                            .transpose()?,
                    })
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok(Track {
                origin,
                samples,
                closes: closes.clone(),
            })
        })
        .collect()
}

#[derive(clap::Args, Debug)]
pub struct TracksArgs {
    /// The cell whose goals are reached for, from its first person's rest; the built-in
    /// gift-wrapping cell if absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// The walker's rationality, 1/m.
    #[arg(long)]
    beta: f64,
    /// Where the CSV files go (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// How many files.
    #[arg(long, default_value_t = 300)]
    files: usize,
    /// Reaches per file (after the first, each starts from a rest, as the predictor's segments do).
    #[arg(long, default_value_t = 1)]
    reaches: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// `hrc tracks`: labelled CSV tracks of a noisy-rational reacher ([`hrc_world::rational`]).
pub fn run_tracks(args: TracksArgs) -> anyhow::Result<()> {
    let scene = load_scene(args.scene.as_deref())?;
    anyhow::ensure!(
        args.beta.is_finite() && args.beta > 0.0,
        "--beta must be a positive number, got {}",
        args.beta
    );
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let goals = scene.goal_positions();
    let start = hrc_core::Vec3::from(scene.human.rest[0]);
    let walker = Walker::with_beta(args.beta);
    let mut samples = 0;
    for f in 0..args.files {
        let mut rng = Rng::derive(args.seed, "rational-tracks", f as u64);
        let track = walker.track(&goals, start, args.reaches, &mut rng);
        let mut csv = format!(
            "# a noisy-rational reacher, beta = {} /m, steps of {} m, {} a sample at {} Hz (hrc tracks, seed {}, file {})\nt,x,y,z,goal\n",
            args.beta, walker.step, walker.steps_per_sample, walker.rate, args.seed, f
        );
        for (t, p, g) in &track {
            let _ = writeln!(
                csv,
                "{t:.4},{:.5},{:.5},{:.5},{}",
                p.x, p.y, p.z, scene.goals[*g].name
            );
        }
        samples += track.len();
        crate::cmd::write_file(&args.out, &format!("rational-{f:03}.csv"), &csv)?;
    }
    outln!(
        "wrote {} tracks of {} reaches ({samples} samples) to {}",
        args.files,
        args.reaches,
        args.out.display()
    )?;
    Ok(())
}
