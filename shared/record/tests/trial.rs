//! A simulated trial recorded through the tap, read back and scored: from its ground truth exactly
//! as the simulation scored it, and from its tracked samples close to that.

use hrc_core::policy::PolicyKind;
use hrc_experiment::trial::{TrialOutcome, cell, run_trial, run_trial_tapped};
use hrc_msgs::Keys;
use hrc_record::analyze::{Options, ScoredFrom, score};
use hrc_record::tap::RecordTap;
use hrc_record::{Meta, RecordWriter, Recording, Sample};
use hrc_scene::Scene;
use std::io::Cursor;

fn recorded(scene: &Scene, algorithm: PolicyKind, i: usize) -> (TrialOutcome, Vec<u8>) {
    let setup = hrc_world::cast::trial_setup(scene, 1, i, algorithm);
    let writer = RecordWriter::new(Cursor::new(vec![]), &Meta::new(cell(), "test", 0)).unwrap();
    let mut tap = RecordTap::new(writer);
    let out = run_trial_tapped(scene, &setup, &Keys::new(&cell()), &mut tap).unwrap();
    (out, tap.finish().unwrap().into_inner())
}

#[test]
fn a_recorded_trial_scores_as_the_simulation_did_and_tracked_close_to_it() {
    let scene = Scene::default();
    for (i, algorithm) in [(0, PolicyKind::Hindsight), (1, PolicyKind::Control)] {
        let (out, bytes) = recorded(&scene, algorithm, i);
        // Recording does not change the trial.
        let plain = run_trial(
            &scene,
            &hrc_world::cast::trial_setup(&scene, 1, i, algorithm),
        )
        .unwrap();
        assert_eq!(plain.metrics, out.metrics);

        let rec = Recording::from_bytes(&bytes).unwrap();
        assert_eq!(rec.truncated, None);
        let truth = score(&rec, &cell(), &scene, Options::default());
        assert_eq!(truth.scored_from, ScoredFrom::GroundTruth);
        assert_eq!(truth.complete().unwrap(), out.metrics, "{algorithm}");
        assert_eq!(truth.completed, out.completed);
        assert_eq!(truth.duration_s, out.sim_time);
        // Robot state at 100 Hz against the driver's 500 Hz count.
        let ps = truth.protective_stop_s.unwrap();
        assert!(
            (ps - out.protective_stop_s).abs() < 0.05 + 0.05 * out.protective_stop_s,
            "{ps} vs {}",
            out.protective_stop_s
        );

        let tracked = score(
            &rec,
            &cell(),
            &scene,
            Options {
                ground_truth: false,
                ..Options::default()
            },
        );
        assert_eq!(tracked.scored_from, ScoredFrom::Tracked);
        let m = tracked.complete().unwrap();
        let t = out.metrics;
        eprintln!("{algorithm}: truth {t:?}\n  tracked {m:?}");
        // The times come from the task events, a tick apart at most.
        for (a, b) in [
            (m.robot_time_s, t.robot_time_s),
            (m.human_time_s, t.human_time_s),
        ] {
            assert!((a - b).abs() <= 0.011, "{a} vs {b}");
        }
        assert_eq!(m.boxes_completed, t.boxes_completed);
        // The tool and the hands are the same positions, a tick apart.
        assert!((m.min_distance_m - t.min_distance_m).abs() < 0.02, "{m:?}");
        assert!(
            (m.idle_time_s - t.idle_time_s).abs() < 1.0 + 0.5 * t.idle_time_s,
            "{m:?}"
        );
    }
}

#[test]
fn a_recording_cut_short_reads_up_to_its_last_complete_record() {
    let scene = Scene::default();
    let (_, bytes) = recorded(&scene, PolicyKind::Hindsight, 0);
    let whole = Recording::from_bytes(&bytes).unwrap();
    assert!(whole.messages.len() > 10_000, "{}", whole.messages.len());
    for cut in [bytes.len() / 3, bytes.len() * 2 / 3, bytes.len() * 9 / 10] {
        let part = Recording::from_bytes(&bytes[..cut]).unwrap();
        assert!(part.truncated.is_some(), "cut at {cut}");
        assert!(!part.messages.is_empty() && part.messages.len() < whole.messages.len());
        assert_eq!(part.messages[..], whole.messages[..part.messages.len()]);
        assert_eq!(part.meta("source"), Some("test"));
    }
    assert!(Recording::from_bytes(b"not an mcap file").is_err());
}

#[test]
fn a_malformed_sample_is_kept_raw_counted_and_skipped_by_the_score() {
    let keys = Keys::new(&cell());
    let mut w = RecordWriter::new(Cursor::new(vec![]), &Meta::new(cell(), "test", 0)).unwrap();
    let key = keys.hand(&"h1".parse().unwrap());
    w.write(&Sample {
        key: &key,
        encoding: "application/x-hrc-hand;v6",
        payload: b"\x02\x01garbage",
        log_time: 5,
    })
    .unwrap();
    w.liveliness("hrc/cell1/alive/intent/a1", true, 6).unwrap();
    let (counts, out) = w.finish(&Default::default()).unwrap();
    assert_eq!(counts.not_mirrored.get(&key), Some(&1));
    let rec = Recording::from_bytes(&out.into_inner()).unwrap();
    assert_eq!(rec.messages.len(), 1);
    assert_eq!(rec.messages[0].data, b"\x02\x01garbage");
    assert_eq!(rec.liveliness.len(), 1);
    assert!(rec.liveliness[0].alive);
    assert_eq!(
        rec.metadata["hrc.recorder"]["not_mirrored_per_key"],
        format!("{{\"{key}\":1}}")
    );
    let s = score(&rec, &cell(), &Scene::default(), Options::default());
    assert_eq!(s.invalid.get(&key), Some(&1));
    let why: Vec<&str> = s.missing.iter().map(|m| m.reason.as_str()).collect();
    assert!(why.iter().any(|r| r.contains("no robot state")), "{why:?}");
    assert!(s.complete().is_err());
}

#[test]
fn a_file_of_two_trials_is_refused_not_scored_as_one() {
    let scene = Scene::default();
    let writer = RecordWriter::new(Cursor::new(vec![]), &Meta::new(cell(), "test", 0)).unwrap();
    let mut tap = RecordTap::new(writer);
    for i in 0..2 {
        let setup = hrc_world::cast::trial_setup(&scene, 1, i, PolicyKind::Hindsight);
        run_trial_tapped(&scene, &setup, &Keys::new(&cell()), &mut tap).unwrap();
    }
    let rec = Recording::from_bytes(&tap.finish().unwrap().into_inner()).unwrap();
    let s = score(&rec, &cell(), &scene, Options::default());
    let why = s.complete().unwrap_err();
    assert!(why.reason.contains("holds 2 trials"), "{}", why.reason);
    assert!(s.metrics.into_array().iter().all(Option::is_none));
}
