//! `acinonyx demo`: a synthetic trial with known truth, written as an ordinary trial folder and then
//! reconstructed by the same code path as real data, so the demo exercises readers, solver and writers.

use crate::{reconstruct, Method, ReconstructArgs, RunArgs, Units};
use acinonyx_eval::{metrics, Trajectory};
use acinonyx_model::acinoset;
use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde_json::json;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Output folder (the synthetic trial goes to OUT/trial, results to OUT/fte and OUT/tri).
    #[arg(long, default_value = "acinonyx-demo")]
    pub out: PathBuf,
    /// Number of frames (120 fps).
    #[arg(long, default_value_t = 120)]
    pub frames: usize,
    /// Number of cameras on the ring.
    #[arg(long, default_value_t = 6)]
    pub cameras: usize,
    /// Pixel noise σ of the synthetic detector.
    #[arg(long, default_value_t = 3.0)]
    pub noise_px: f64,
    /// Fraction of detections dropped (missing).
    #[arg(long, default_value_t = 0.1)]
    pub dropout: f64,
    /// Fraction of confident outliers (random pixel, likelihood ≥ 0.85).
    #[arg(long, default_value_t = 0.03)]
    pub outliers: f64,
    /// Random seed.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

/// A galloping pose of the AcinoSet skeleton at time t (s): head moving along +x at 9 m/s, every joint
/// oscillating at the 2.5 Hz stride frequency with its own amplitude and phase, within the joint limits.
pub fn gallop(t: f64) -> Vec<f64> {
    let w = 2.0 * PI * 2.5 * t;
    let s = |amp: f64, phase: f64| amp * (w + phase).sin();
    vec![
        -4.0 + 9.0 * t,         // x_0
        0.3 * (0.4 * w).sin(),  // y_0 (gentle weave)
        0.55 + s(0.04, 0.0),    // z_0 (bounding)
        s(0.05, 0.3),           // phi_0
        s(0.10, 1.0),           // theta_0
        0.05 * (0.4 * w).cos(), // psi_0
        s(0.05, 0.5),           // phi_1
        s(0.15, 0.2),           // theta_1
        s(0.10, 1.2),           // psi_1
        s(0.25, 0.0),           // theta_2 (spine flexion)
        s(0.05, 2.0),           // phi_3
        s(0.30, 0.4),           // theta_3
        s(0.10, 0.9),           // psi_3
        -0.3 + s(0.4, 1.5),     // theta_4 (tail)
        s(0.3, 0.7),            // psi_4
        s(0.5, 2.1),            // theta_5
        s(0.4, 1.1),            // psi_5
        s(0.9, 0.0),            // theta_6 l_shoulder
        -0.9 + s(0.6, 1.0),     // theta_7 l_front_knee
        s(0.9, 0.5),            // theta_8 r_shoulder
        -0.9 + s(0.6, 1.5),     // theta_9 r_front_knee
        s(0.9, PI),             // theta_10 l_hip
        0.9 + s(0.6, PI + 1.0), // theta_11 l_back_knee
        s(0.9, PI + 0.5),       // theta_12 r_hip
        0.9 + s(0.6, PI + 1.5), // theta_13 r_back_knee
    ]
}

struct SynthCamera {
    k: [[f64; 3]; 3],
    d: [f64; 4],
    r: [[f64; 3]; 3],
    t: [f64; 3],
}

fn look_at(c: [f64; 3], target: [f64; 3]) -> ([[f64; 3]; 3], [f64; 3]) {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let norm = |a: [f64; 3]| {
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let f = norm(sub(target, c));
    let right = norm(cross(f, [0.0, 0.0, 1.0]));
    let down = cross(f, right);
    let r = [right, down, f];
    let t = [0, 1, 2].map(|i| -(r[i][0] * c[0] + r[i][1] * c[1] + r[i][2] * c[2]));
    (r, t)
}

pub fn run(a: &DemoArgs) -> Result<()> {
    anyhow::ensure!(
        a.cameras >= 1 && a.frames >= 8,
        "the demo needs at least one camera and eight frames"
    );
    let sk = acinoset();
    let fps = 120.0;
    let (w, h) = (1920u32, 1080u32);
    let cams: Vec<SynthCamera> = (0..a.cameras)
        .map(|i| {
            let ang = 2.0 * PI * i as f64 / a.cameras as f64 + 0.3;
            let c = [9.0 * ang.cos(), 9.0 * ang.sin(), 1.2];
            let (r, t) = look_at(c, [0.0, 0.0, 0.4]);
            SynthCamera {
                k: [[900.0, 0.0, 960.0], [0.0, 900.0, 540.0], [0.0, 0.0, 1.0]],
                d: [0.03, 0.01, -0.005, 0.001],
                r,
                t,
            }
        })
        .collect();
    let models: Vec<acinonyx_camera::Camera> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            acinonyx_camera::Camera::from_kdrt(
                format!("cam{}", i + 1),
                [w, h],
                c.k,
                &c.d,
                c.r,
                c.t,
                acinonyx_camera::ModelHint::Fisheye,
            )
        })
        .collect::<Result<_, _>>()?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(a.seed);
    let noise = Normal::new(0.0, a.noise_px).context("noise σ")?;
    let first_frame = 1000i64;
    let truth: Vec<Vec<[f64; 3]>> = (0..a.frames)
        .map(|n| sk.markers(&gallop(n as f64 / fps)))
        .collect();
    let names = sk.marker_names();
    let trial = a.out.join("trial");
    let mut files: Vec<(String, String)> = vec![];
    let (mut n_out, mut n_drop, mut n_pts) = (0, 0, 0);
    for (c, cam) in models.iter().enumerate() {
        let ext = cam.extrinsics_at(0).copied().unwrap();
        let mut s = String::from("frame,marker,x,y,likelihood\n");
        for (n, pos) in truth.iter().enumerate() {
            for (l, p) in pos.iter().enumerate() {
                let f = first_frame + n as i64;
                let Some(uv) = cam.project(&ext, *p) else {
                    continue;
                };
                if uv[0] < 0.0 || uv[1] < 0.0 || uv[0] >= w as f64 || uv[1] >= h as f64 {
                    continue;
                }
                n_pts += 1;
                if rng.random::<f64>() < a.dropout {
                    n_drop += 1;
                    writeln!(s, "{f},{},,,", names[l]).unwrap();
                    continue;
                }
                let (x, y, lk) = if rng.random::<f64>() < a.outliers {
                    n_out += 1;
                    (
                        rng.random::<f64>() * w as f64,
                        rng.random::<f64>() * h as f64,
                        0.85 + 0.15 * rng.random::<f64>(),
                    )
                } else {
                    (
                        uv[0] + noise.sample(&mut rng),
                        uv[1] + noise.sample(&mut rng),
                        0.6 + 0.4 * rng.random::<f64>(),
                    )
                };
                writeln!(s, "{f},{},{x:.3},{y:.3},{lk:.3}", names[l]).unwrap();
            }
        }
        files.push((format!("points2d/cam{}.csv", c + 1), s));
    }
    let scene = json!({
        "camera_resolution": [w, h],
        "cameras": cams.iter().map(|c| json!({"k": c.k, "d": c.d.map(|v| [v]), "r": c.r, "t": c.t.map(|v| [v])})).collect::<Vec<_>>(),
    });
    files.push((
        format!("extrinsic_calib/{}_cam_scene_sba.json", a.cameras),
        serde_json::to_string_pretty(&scene)?,
    ));
    let meta = json!({"trial": "synthetic gallop", "fps": fps, "start_frame": first_frame, "n_frames": a.frames, "skeleton": "acinoset",
        "cameras": (1..=a.cameras).map(|i| format!("cam{i}")).collect::<Vec<_>>(), "image_size": [w, h]});
    files.push(("metadata.json".into(), serde_json::to_string_pretty(&meta)?));
    let frames: Vec<i64> = (0..a.frames as i64).map(|n| first_frame + n).collect();
    let truth_opt: Vec<Vec<Option<[f64; 3]>>> = truth
        .iter()
        .map(|r| r.iter().map(|p| Some(*p)).collect())
        .collect();
    let marker_names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    files.push((
        "truth_positions.csv".into(),
        acinonyx::output::positions_csv(&frames, &marker_names, &truth_opt),
    ));
    for (name, text) in &files {
        let p = trial.join(name);
        std::fs::create_dir_all(p.parent().unwrap())
            .with_context(|| format!("{}: cannot create", p.display()))?;
        std::fs::write(&p, text).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    println!(
        "synthetic gallop: {} frames × {} cameras, {n_pts} visible marker-views, {n_drop} dropped, {n_out} confident outliers, σ = {} px",
        a.frames, a.cameras, a.noise_px
    );
    let reference = Trajectory::new(
        frames.clone(),
        names.iter().map(|s| s.to_string()).collect(),
        truth.clone(),
    );
    let mut rows = vec![];
    for method in [Method::Tri, Method::Fte] {
        let tag = if method == Method::Fte { "fte" } else { "tri" };
        let args = ReconstructArgs {
            trial: trial.clone(),
            out: a.out.join(tag),
            run: RunArgs {
                start: None,
                end: None,
                cameras: None,
                skeleton: None,
                animal: None,
                method,
                fps: None,
                likelihood: 0.5,
                max_iterations: None,
                outlier_px: None,
                side_slip: acinonyx_fte::DEFAULT_SIDE_SLIP_SIGMA,
                init_states: None,
                prior: None,
                no_pose_prior: false,
                no_motion_prior: false,
                track: None,
                calibration_units: Units::Mm,
                mono_depth: crate::MonoDepth::Trunk,
                mono_headings: crate::Switch::Auto,
                ground_sigma: acinonyx::GroundSigma::default(),
                contacts: None,
                ground_height: None,
                physics_iterations: None,
                stance_band: None,
                grf_xy_max: None,
                refine_encoder: false,
                encoder_sd_mrad: acinonyx_fte::encoder::DEFAULT_ENCODER_SD_RAD * 1e3,
                encoder_accel_sd: acinonyx_fte::encoder::DEFAULT_ENCODER_ACCEL_SD,
                no_plots: false,
                export: vec![],
                export_units: None,
            },
        };
        let rec = reconstruct(&args)?;
        let est = acinonyx_eval::read_positions_csv(&a.out.join(tag).join("positions.csv"))?;
        let m = metrics(&reference, &est)?;
        // Median 3-D error over the (frame, marker) pairs the method placed (same frames and marker
        // order as the truth: both come from this skeleton and trial).
        let mut d: Vec<f64> = est
            .positions
            .iter()
            .zip(&truth)
            .flat_map(|(e, t)| e.iter().zip(t))
            .map(|(e, t)| {
                1000.0
                    * ((e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2) + (e[2] - t[2]).powi(2)).sqrt()
            })
            .filter(|v| v.is_finite())
            .collect();
        d.sort_by(f64::total_cmp);
        let median = (!d.is_empty()).then(|| d[d.len() / 2]);
        rows.push((
            tag,
            m,
            median,
            rec.summary["total_seconds"].as_f64().unwrap_or(f64::NAN),
        ));
    }
    println!(
        "\n| method | MPE (mm) | MPJPE (mm) | median error (mm) | seconds |\n|---|---|---|---|---|"
    );
    for (tag, m, median, s) in &rows {
        let f = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{v:.1}"));
        println!(
            "| {tag} | {} | {} | {} | {s:.3} |",
            f(m.mpe_mm),
            f(m.mpjpe_mm),
            f(*median)
        );
    }
    println!(
        "\ntri is AcinoSet's baseline: the mean of pairwise triangulations, without outlier rejection, so the \
         confident outliers' far-off pairs dominate its mean errors; the median shows its typical error."
    );
    for (tag, _, _, _) in &rows {
        let dir = a.out.join(tag);
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .with_context(|| format!("{}: cannot list", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
            .collect();
        names.sort();
        println!("{}: {}", dir.display(), names.join(", "));
    }
    println!("the synthetic trial and its truth: {}", trial.display());
    Ok(())
}
