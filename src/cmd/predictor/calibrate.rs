//! `hrc calibrate`: fit the predictor to labelled reaches, compare its models on reaches held out,
//! and write the scene with what the evidence favours. `hrc tracks`: labelled tracks of a
//! noisy-rational reacher with a known β, to check calibration on.

use crate::cmd::load_scene;
use anyhow::Context as _;
use hrc_core::calibrate::{self, Candidate, Params, Reach, ReachError, Spec};
use hrc_core::predict::{PredictorConfig, PredictorModel};
use hrc_core::rng::Rng;
use hrc_scene::Scene;
use hrc_world::rational::Walker;
use std::fmt::Write as _;
use std::path::PathBuf;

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

pub fn run(args: Args) -> anyhow::Result<()> {
    let scene = load_scene(Some(&args.scene))?;
    anyhow::ensure!(args.folds >= 2, "--folds must be at least 2");
    let tracks = hrc_record::tracks::read_dir(&args.tracks, &scene)?;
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
    let mut rows = vec![Candidate {
        model: own_model,
        effort: scene.predictor.effort_prior > 0.0,
        tau: (own_model == PredictorModel::Heading).then_some(scene.predictor.heading_tau),
        fitted: false,
        cv: cv(Spec::new(own_model, false), own, false),
    }];
    for effort in [false, true] {
        rows.push(Candidate {
            model: PredictorModel::Paper,
            effort,
            tau: None,
            fitted: true,
            cv: cv(Spec::new(PredictorModel::Paper, effort), own, true),
        });
    }
    for effort in [false, true] {
        for (tau, reaches) in &by_tau[..HEADING_TAUS.len()] {
            rows.push(Candidate {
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

    // The paper's model is among the rows, fitted (pushed above), so there is a choice.
    let choice = calibrate::choose(&rows).context("no fitted paper's model to choose against")?;
    let best = choice.chosen;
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
        best.label(),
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

/// Four significant digits: what the data can say, and a file a person can read.
fn round(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(3 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

fn row_json(r: &Candidate) -> serde_json::Value {
    let p = r.mean_params();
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

fn table(rows: &[Candidate]) -> String {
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
        let Params { beta, gain, effort } = r.mean_params();
        let h = &r.cv.held_out;
        let _ = writeln!(
            s,
            "{:<34} {:>9.2} {:>7} {:>8} {:>9.4} {:>7.1}% {:>7.1}% {:>7.1}% {:>7.4}",
            r.label(),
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
