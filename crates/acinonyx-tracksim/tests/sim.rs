//! End-to-end tests of the simulator, CLI entry points and log tooling (short simulated durations).

use acinonyx_track::ControllerMode;
use acinonyx_tracksim::logs::{self, SyncOptions};
use acinonyx_tracksim::metrics::summarise;
use acinonyx_tracksim::sim::simulate;
use acinonyx_tracksim::*;
use clap::{CommandFactory, Parser};

#[derive(Parser)]
struct SimCli {
    #[command(flatten)]
    args: TrackSimArgs,
}

#[derive(Parser)]
struct SweepCli {
    #[command(flatten)]
    args: TrackSweepArgs,
}

fn model() -> ModelArgs {
    SimCli::parse_from(["x", "--out", "unused"]).args.model
}

/// Every default that `--help` shows, typed back as shown (split at spaces, as a shell would), parses
/// to the default itself.
fn help_defaults_parse_back<P: Parser + CommandFactory>(debug: impl Fn(&P) -> String) {
    let mut cmd = P::command();
    let help = cmd.render_long_help().to_string();
    let base = debug(&P::try_parse_from(["x", "--out", "o"]).unwrap());
    // Blocks of the help, one per option: from a line starting with `--name` (or `-x, --name`) to the next.
    let mut blocks: Vec<(String, String)> = Vec::new();
    for line in help.lines() {
        let t = line.trim_start();
        let t = t.split_once(", ").map_or(t, |(short, rest)| {
            if short.starts_with('-') && !short.starts_with("--") {
                rest
            } else {
                t
            }
        });
        if let Some(rest) = t.strip_prefix("--") {
            let name = rest.split([' ', '=']).next().unwrap().to_string();
            blocks.push((name, String::new()));
        } else if let Some(b) = blocks.last_mut() {
            b.1 += line;
            b.1.push('\n');
        }
    }
    let mut checked = 0;
    for (name, text) in &blocks {
        let Some(shown) = text
            .split_once("[default: ")
            .map(|(_, r)| r.split_once(']').unwrap().0)
        else {
            continue;
        };
        let mut argv = vec![
            "x".to_string(),
            "--out".into(),
            "o".into(),
            format!("--{name}"),
        ];
        argv.extend(shown.split_whitespace().map(String::from));
        let parsed = P::try_parse_from(&argv).unwrap_or_else(|e| {
            panic!("--{name} {shown} (the default --help shows) does not parse: {e}")
        });
        assert_eq!(
            debug(&parsed),
            base,
            "--{name} {shown} (the default --help shows) parses to something else"
        );
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} defaults found in:\n{help}");
}

#[test]
fn help_defaults_of_track_sim_and_track_sweep_can_be_typed_back() {
    help_defaults_parse_back::<SimCli>(|c| format!("{:?}", c.args));
    help_defaults_parse_back::<SweepCli>(|c| format!("{:?}", c.args));
    let d = SweepCli::parse_from(["x", "--out", "o"]).args;
    assert_eq!(d.latencies_ms, [0.0, 50.0, 100.0, 150.0]);
    assert_eq!(d.miss_rates, [0.0, 0.3, 0.5]);
}

#[test]
fn run_writes_summary_trace_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let cli = SimCli::parse_from([
        "x",
        "--scenario",
        "cheetah-25ms-10m",
        "--controller",
        "best",
        "--latency-ms",
        "50",
        "--miss-rate",
        "0.3",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--write-logs",
    ]);
    run(&cli.args).unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "frames_in_view_rotating",
        "frames_in_view_static",
        "central20_fraction",
        "central20_fraction_in_travel",
        "frames_in_view_in_travel",
        "rms_centring_px",
        "saturation_fraction",
        "plant_gain",
    ] {
        assert!(s[key].is_number(), "{key} missing: {s}");
    }
    assert_eq!(s["plant_gain"], 19.5);
    assert_eq!(s["controller"], "best");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(trace.lines().count() > 100 && !trace.contains("NaN"));
    for png in ["histogram.png", "traces.png"] {
        let b = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&b[1..4], b"PNG");
    }
    assert!(out.join("logs/1_encoder_vals-sim.txt").exists());
}

#[test]
fn bad_options_are_errors() {
    let m = model();
    assert!(build_config(
        "cheetah-25ms-10m",
        ControllerMode::Paper,
        100.0,
        1.5,
        1,
        &m,
        false
    )
    .is_err());
    assert!(build_config("no-such", ControllerMode::Paper, 100.0, 0.1, 1, &m, false).is_err());
    let bad = ModelArgs {
        plant_gain: -1.0,
        ..m
    };
    assert!(build_config(
        "human-5ms-6m",
        ControllerMode::Paper,
        0.0,
        0.0,
        1,
        &bad,
        false
    )
    .is_err());
}

#[test]
fn rotating_beats_static_and_best_beats_paper() {
    let m = model();
    let mut totals = [[0.0; 2]; 2];
    for seed in 1..=4 {
        for (k, mode) in [ControllerMode::Paper, ControllerMode::Best]
            .into_iter()
            .enumerate()
        {
            let cfg = build_config("cheetah-25ms-10m", mode, 100.0, 0.3, seed, &m, false).unwrap();
            let s = summarise(&cfg, &simulate(&cfg));
            assert!(
                s.frames_in_view_rotating > s.frames_in_view_static,
                "{mode:?} seed {seed}"
            );
            assert!(s.frames_in_view_rotating <= s.frames_in_view_ideal);
            totals[k][0] += s.view_ratio.unwrap();
            totals[k][1] += s.central20_fraction;
        }
    }
    assert!(
        totals[1][0] > totals[0][0],
        "ratio best {:?} vs paper {:?}",
        totals[1],
        totals[0]
    );
    assert!(
        totals[1][1] > totals[0][1],
        "central best {:?} vs paper {:?}",
        totals[1],
        totals[0]
    );
}

#[test]
fn firmware_as_built_is_worse_than_paper_in_a_hold() {
    // Subject walking slowly: the truncated gains (no velocity feedback) oscillate; float gains settle.
    let m = model();
    let mut sat = [0.0; 2];
    for (k, mode) in [ControllerMode::Paper, ControllerMode::FirmwareAsBuilt]
        .into_iter()
        .enumerate()
    {
        let cfg = build_config("human-5ms-6m", mode, 50.0, 0.0, 1, &m, false).unwrap();
        let s = summarise(&cfg, &simulate(&cfg));
        sat[k] = s.rms_centring_px;
    }
    assert!(
        sat[1] > sat[0],
        "rms paper {} vs as-built {}",
        sat[0],
        sat[1]
    );
}

#[test]
fn static_camera_frames_match_geometry() {
    // Static C920 at 10 m, 25 m/s: in view for 2·10·tan(34°)/25 = 0.54 s → 32–33 frames at 60 fps.
    let cfg = build_config(
        "cheetah-25ms-10m",
        ControllerMode::Paper,
        100.0,
        0.0,
        1,
        &model(),
        false,
    )
    .unwrap();
    let s = summarise(&cfg, &simulate(&cfg));
    let expect = 2.0 * 10.0 * (640.0f64 / acinonyx_track::F_WEBCAM_PX) / 25.0 * 60.0;
    assert!(
        (s.frames_in_view_static as f64 - expect).abs() <= 1.5,
        "{} vs {expect}",
        s.frames_in_view_static
    );
}

#[test]
fn logs_roundtrip_gives_per_frame_encoder_angle() {
    let cfg = build_config(
        "human-5ms-6m",
        ControllerMode::Best,
        50.0,
        0.0,
        2,
        &model(),
        true,
    )
    .unwrap();
    let out = simulate(&cfg);
    let l = out.logs.as_ref().unwrap();
    let enc = logs::parse_encoder(&l.encoder.join("\n"), "enc").unwrap();
    let frames = logs::parse_timestamps(&l.timestamps.join("\n"), "ts").unwrap();
    let kf = logs::parse_kf(&l.kf.join("\n"), "kf").unwrap();
    let yolo = logs::parse_yolo(&l.yolo.join("\n"), "yolo").unwrap();
    assert_eq!(kf.len(), out.trace.len());
    assert!(!yolo.is_empty());
    let r = logs::sync_frames(&frames, &[5], &enc, SyncOptions::default()).unwrap();
    assert_eq!(r.skipped, 1);
    let mut worst = 0.0f64;
    for fa in &r.frames {
        let truth = out.frames[(fa.count - 1) as usize].theta;
        // Published ticks are −1 × firmware count: the firmware-sign angle is the negation.
        worst = worst.max((fa.theta_firmware - truth).abs());
    }
    // Encoder quantisation (61.6 µrad) plus interpolation over 5 ms of smooth motion.
    assert!(worst < 5e-4, "worst sync error {worst} rad");
    let nearest = logs::sync_frames(
        &frames,
        &[],
        &enc,
        SyncOptions {
            interpolate: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(nearest.frames.len(), frames.len());
}

#[test]
fn sweep_small_grid() {
    let dir = tempfile::tempdir().unwrap();
    let cli = SweepCli::parse_from([
        "x",
        "--out",
        dir.path().to_str().unwrap(),
        "--seeds",
        "1",
        "--scenarios",
        "human-5ms-6m",
        "--latencies-ms",
        "0,100",
        "--miss-rates",
        "0.3",
    ]);
    run_sweep(&cli.args).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 2);
    assert!(std::fs::read_to_string(dir.path().join("sweep.md"))
        .unwrap()
        .contains("| human-5ms-6m | best |"));
}

#[test]
fn oracle_bounds_best() {
    // The zero-latency oracle from subject entry must centre at least as well as `best` at 0 ms latency
    // without misses, and knowing the subject from t = 0 can only help further.
    let m = model();
    let run = |oracle: Option<sim::Oracle>| {
        let mut cfg = build_config(
            "cheetah-25ms-10m",
            ControllerMode::Best,
            0.0,
            0.0,
            1,
            &m,
            false,
        )
        .unwrap();
        cfg.oracle = oracle;
        summarise(&cfg, &simulate(&cfg))
    };
    let (best, entry, start) = (
        run(None),
        run(Some(sim::Oracle::Entry)),
        run(Some(sim::Oracle::Start)),
    );
    assert_eq!(entry.controller, "oracle-entry");
    assert!(
        entry.central20_fraction >= best.central20_fraction,
        "{entry:?} {best:?}"
    );
    assert!(start.central20_fraction >= entry.central20_fraction);
    assert!(entry.frames_in_view_rotating >= best.frames_in_view_rotating);
}

#[test]
fn central20_in_travel_counts_only_frames_within_the_travel() {
    // Four in-view frames: two within the ±60° travel (one centred, one not), two beyond it (both
    // centred, as a camera at the end stop with the subject still in its image could not be, but the
    // metric must not count them either way), and one frame out of view.
    let m = model();
    let cfg = build_config(
        "cheetah-25ms-10m",
        ControllerMode::Best,
        0.0,
        0.0,
        1,
        &m,
        false,
    )
    .unwrap();
    let row = |phi: f64, x: Option<f64>| sim::FrameRow {
        t: 0.0,
        theta: 0.0,
        phi,
        x_rotating: x,
        x_static: None,
    };
    let out = sim::SimOutput {
        trace: vec![],
        frames: vec![
            row(0.1, Some(640.0)),
            row(-0.9, Some(100.0)),
            row(1.2, Some(650.0)),
            row(-1.3, Some(630.0)),
            row(0.0, None),
        ],
        messages: 0,
        endstop_time: None,
        logs: None,
    };
    let s = summarise(&cfg, &out);
    assert_eq!(s.frames_in_view_rotating, 4);
    assert_eq!(s.frames_in_view_in_travel, 2);
    assert_eq!(s.central20_fraction_in_travel, 0.5);
    assert_eq!(s.central20_fraction, 0.75);
}
