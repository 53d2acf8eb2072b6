//! `rig calibrate`: the camera-on-motor transform from a static checkerboard seen while the motor turns
//! (tracker-reference.md §9's chain; docs/rig-format.md).
//!
//! Calibration folder:
//! * `scene.json` — the cameras' intrinsics and their extrinsics **at encoder zero** (the scene format of
//!   trials: `camera_resolution`, `cameras` with `k`, `d`, `r`, `t`); cameras are named by `metadata.json`'s
//!   `cameras` list when the folder has one, else `cam1`, `cam2`, …;
//! * `board.csv` — `corner,x,y,z`: the board's corners in world coordinates (m);
//! * `corners.csv` — `frame,camera,corner,x,y`: detected corners (px) per video frame and camera;
//! * `encoder/<camera>.csv` — `frame,angle_rad`, the published encoder angle of each frame.
//!
//! Per camera with encoder angles and corners, the unknowns are the mount (R_CM, c_CM) and one encoder
//! error δ_i per frame (bounded to ±1°, with a prior of σ = 1°); residuals are the reprojection errors of
//! every corner through X_c = R_CMᵀ·Ry(θ_i + δ_i)ᵀ·R_CM·(R₀X_w + t₀ − c_CM) + c_CM, whitened by the corner
//! noise (0.5 px) under a Cauchy loss, solved by `acinonyx-solver` (bounded Levenberg–Marquardt) with
//! standard deviations from the normal matrix at the solution.
//!
//! **What the data determine.** R_CM = Ry(β)·Rx(α)·Rz(γ) enters only as R_CMᵀ·Ry(θ)ᵀ·R_CM, in which Ry(β)
//! commutes with the motor's rotation and cancels: β is not observable and is fixed at 0 (the motor axis's
//! direction in the camera, R_CMᵀ·e_y, is what α and γ give). Likewise moving c_CM along the axis changes
//! nothing: c_CM is solved as the point of the axis nearest the optical centre, c_CM = R_CMᵀ·(u_x, 0, u_z).
//! Bounds: α, γ within ±π/10, u_x, u_z within ±0.1 m.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use acinonyx_camera::{r_cm_from_angles, turn_camera_point, Camera, ModelHint, MotorMount};
use acinonyx_io::EncoderAngles;
use acinonyx_solver::{CauchyLoss, CostFunction, CovarianceOptions, Problem, SolverOptions};
use anyhow::{bail, Context, Result};
use num_dual::{DualNum, DualSVec64};
use serde::Serialize;

/// Bound of α, γ (rad): ±π/10.
pub const ANGLE_BOUND: f64 = std::f64::consts::PI / 10.0;
/// Bound of the lever-arm components (m).
pub const LEVER_BOUND_M: f64 = 0.1;
/// Bound of a frame's encoder error (rad): ±1°.
pub const ENCODER_ERROR_BOUND: f64 = std::f64::consts::PI / 180.0;

/// Settings of a calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibSettings {
    /// Corner detection noise σ (px): the residuals' whitening (§9: weight 1/0.5²).
    pub corner_sd_px: f64,
    /// Prior σ of a frame's encoder error (rad; §9: 1°).
    pub encoder_sd_rad: f64,
    /// Cauchy loss scale in units of σ: corners farther off count less.
    pub loss_scale: f64,
}

impl Default for CalibSettings {
    fn default() -> Self {
        Self {
            corner_sd_px: 0.5,
            encoder_sd_rad: ENCODER_ERROR_BOUND,
            loss_scale: 3.0,
        }
    }
}

/// One detected corner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    /// Video frame.
    pub frame: i64,
    /// Index of the board corner.
    pub corner: usize,
    /// Pixel.
    pub uv: [f64; 2],
}

/// One camera's calibration data.
#[derive(Clone, Debug)]
pub struct CameraData {
    /// Camera name.
    pub name: String,
    /// Intrinsics, distortion and extrinsics at encoder zero (fixed pose).
    pub camera: Camera,
    /// Published encoder angles per frame.
    pub encoder: EncoderAngles,
    /// Detected corners.
    pub corners: Vec<Corner>,
}

/// A calibration folder's content.
#[derive(Clone, Debug)]
pub struct CalibData {
    /// Folder.
    pub dir: PathBuf,
    /// Board corners (world, m) by corner id.
    pub board: BTreeMap<usize, [f64; 3]>,
    /// Cameras with encoder angles and corners.
    pub cameras: Vec<CameraData>,
}

/// Standard deviations of a mount (from the normal matrix).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MountSd {
    /// σ of α (deg).
    pub alpha_deg: f64,
    /// σ of γ (deg).
    pub gamma_deg: f64,
    /// σ of each c_CM component (mm).
    pub c_cm_mm: [f64; 3],
}

/// One frame's encoder error.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EncoderError {
    /// Video frame.
    pub frame: i64,
    /// δ (deg): the true angle is the encoder's plus δ.
    pub delta_deg: f64,
    /// σ of δ (deg).
    pub sd_deg: f64,
}

/// The calibration of one camera.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MountResult {
    /// Camera name.
    pub camera: String,
    /// R_CM, row-major.
    pub r_cm: [[f64; 3]; 3],
    /// c_CM (m), the point of the motor axis nearest the optical centre, in camera coordinates at zero.
    pub c_cm_m: [f64; 3],
    /// (β, α, γ) of R_CM = Ry(β)·Rx(α)·Rz(γ), deg; β is not observable and fixed at 0.
    pub angles_deg: [f64; 3],
    /// Standard deviations.
    pub sd: MountSd,
    /// Per-frame encoder errors.
    pub encoder_errors: Vec<EncoderError>,
    /// Corners used.
    pub corners: usize,
    /// Frames used.
    pub frames: usize,
    /// Span of the encoder angles over the frames (deg).
    pub angle_span_deg: f64,
    /// RMS reprojection error at the solution (px).
    pub rms_px: f64,
    /// Solver iterations.
    pub iterations: usize,
}

impl MountResult {
    /// The mount as the chain uses it.
    pub fn mount(&self) -> MotorMount {
        MotorMount {
            r_cm: self.r_cm,
            c_cm: self.c_cm_m,
        }
    }
}

fn records(path: &Path) -> Result<Vec<(u64, Vec<String>)>> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    acinonyx_text::CsvRecords::new(&bytes)
        .map(|r| {
            r.map(|r| (r.line, r.fields))
                .map_err(|e| anyhow::anyhow!("{}: line {}: {}", path.display(), e.line, e.message))
        })
        .collect()
}

/// Column indices of `names` in a header; error naming the file otherwise.
fn columns(path: &Path, header: &(u64, Vec<String>), names: &[&str]) -> Result<Vec<usize>> {
    names
        .iter()
        .map(|n| {
            header
                .1
                .iter()
                .position(|h| h.trim().eq_ignore_ascii_case(n))
                .with_context(|| {
                    format!(
                        "{}: line {}: header `{}` lacks column `{n}` (expected {})",
                        path.display(),
                        header.0,
                        header.1.join(","),
                        names.join(",")
                    )
                })
        })
        .collect()
}

fn cell<T: std::str::FromStr>(
    path: &Path,
    line: u64,
    fields: &[String],
    c: usize,
    what: &str,
) -> Result<T> {
    let s = fields.get(c).map(|s| s.trim()).with_context(|| {
        format!(
            "{}: line {line}: {} fields, column {} (`{what}`) missing (truncated line?)",
            path.display(),
            fields.len(),
            c + 1
        )
    })?;
    s.parse().ok().with_context(|| {
        format!(
            "{}: line {line}: column {} (`{what}`): cannot read `{s}`",
            path.display(),
            c + 1
        )
    })
}

fn finite(path: &Path, line: u64, v: f64, what: &str) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        bail!("{}: line {line}: `{what}` is not finite", path.display())
    }
}

/// Reads a calibration folder (module documentation).
pub fn read_calibration(dir: &Path) -> Result<CalibData> {
    let scene = acinonyx_io::read_scene(dir.join("scene.json"))?;
    let meta = dir.join("metadata.json");
    let names: Vec<String> = match meta
        .is_file()
        .then(|| acinonyx_io::read_metadata(&meta))
        .transpose()?
        .and_then(|m| m.cameras)
    {
        Some(list) => {
            if list.len() != scene.cameras.len() {
                bail!(
                    "{}: `cameras` lists {} cameras, {} has {}",
                    meta.display(),
                    list.len(),
                    scene.path.display(),
                    scene.cameras.len()
                );
            }
            list
        }
        None => (1..=scene.cameras.len())
            .map(|k| format!("cam{k}"))
            .collect(),
    };
    let bp = dir.join("board.csv");
    let recs = records(&bp)?;
    let Some((header, rows)) = recs.split_first() else {
        bail!(
            "{}: empty file: expected a header `corner,x,y,z`",
            bp.display()
        );
    };
    let cols = columns(&bp, header, &["corner", "x", "y", "z"])?;
    let mut board = BTreeMap::new();
    for (line, f) in rows {
        let id: usize = cell(&bp, *line, f, cols[0], "corner")?;
        let p: [f64; 3] = [
            finite(&bp, *line, cell(&bp, *line, f, cols[1], "x")?, "x")?,
            finite(&bp, *line, cell(&bp, *line, f, cols[2], "y")?, "y")?,
            finite(&bp, *line, cell(&bp, *line, f, cols[3], "z")?, "z")?,
        ];
        if board.insert(id, p).is_some() {
            bail!("{}: line {line}: corner {id} listed twice", bp.display());
        }
    }
    if board.len() < 4 {
        bail!(
            "{}: {} corners; at least 4 are needed",
            bp.display(),
            board.len()
        );
    }
    let cp = dir.join("corners.csv");
    let recs = records(&cp)?;
    let Some((header, rows)) = recs.split_first() else {
        bail!(
            "{}: empty file: expected a header `frame,camera,corner,x,y`",
            cp.display()
        );
    };
    let cols = columns(&cp, header, &["frame", "camera", "corner", "x", "y"])?;
    let mut by_cam: HashMap<String, Vec<Corner>> = HashMap::new();
    for (line, f) in rows {
        let frame: i64 = cell(&cp, *line, f, cols[0], "frame")?;
        let cam: String = cell(&cp, *line, f, cols[1], "camera")?;
        if !names.contains(&cam) {
            bail!(
                "{}: line {line}: camera `{cam}` is none of the scene's cameras [{}]",
                cp.display(),
                names.join(", ")
            );
        }
        let corner: usize = cell(&cp, *line, f, cols[2], "corner")?;
        if !board.contains_key(&corner) {
            bail!(
                "{}: line {line}: corner {corner} is not in board.csv",
                cp.display()
            );
        }
        let uv = [
            finite(&cp, *line, cell(&cp, *line, f, cols[3], "x")?, "x")?,
            finite(&cp, *line, cell(&cp, *line, f, cols[4], "y")?, "y")?,
        ];
        by_cam
            .entry(cam)
            .or_default()
            .push(Corner { frame, corner, uv });
    }
    let mut cameras = vec![];
    for (i, name) in names.iter().enumerate() {
        let ep = dir.join("encoder").join(format!("{name}.csv"));
        let Some(corners) = by_cam.remove(name) else {
            continue;
        };
        if !ep.is_file() {
            bail!(
                "{}: corners of camera {name}, but no encoder angles {}",
                cp.display(),
                ep.display()
            );
        }
        let encoder = acinonyx_io::read_encoder_csv(&ep)?;
        if let Some(c) = corners.iter().find(|c| encoder.at(c.frame).is_none()) {
            bail!(
                "{}: no encoder angle for frame {}, where camera {name} has corners",
                ep.display(),
                c.frame
            );
        }
        let s = &scene.cameras[i];
        let camera = Camera::from_kdrt(
            name.clone(),
            scene.resolution,
            s.k,
            &s.d,
            s.r,
            s.t,
            ModelHint::Auto,
        )
        .with_context(|| format!("{}: camera {name}", scene.path.display()))?;
        cameras.push(CameraData {
            name: name.clone(),
            camera,
            encoder,
            corners,
        });
    }
    if cameras.is_empty() {
        bail!("{}: no corners", cp.display());
    }
    Ok(CalibData {
        dir: dir.to_path_buf(),
        board,
        cameras,
    })
}

/// R_CM and c_CM of the solved parameters [α, γ, u_x, u_z] (generic scalars).
fn mount_of<T: DualNum<Primitive = f64> + Copy>(p: [T; 4]) -> ([[T; 3]; 3], [T; 3]) {
    let r = r_cm_from_angles(T::from(0.0), p[0], p[1]);
    let u = [p[2], T::from(0.0), p[3]];
    let c = std::array::from_fn(|i| r[0][i] * u[0] + r[1][i] * u[1] + r[2][i] * u[2]);
    (r, c)
}

/// Reprojection of one corner: parameter blocks [δ (1), mount (4)].
struct CornerCost {
    camera: Arc<Camera>,
    xc0: [f64; 3],
    theta: f64,
    uv: [f64; 2],
    inv_sd: f64,
}

type D5 = DualSVec64<5>;

impl CornerCost {
    fn project<T: DualNum<Primitive = f64> + Copy>(&self, delta: T, p: [T; 4]) -> Option<[T; 2]> {
        let (r, c) = mount_of(p);
        let xc = turn_camera_point(&r, c, T::from(self.theta) + delta, self.xc0.map(T::from));
        self.camera.project_cam_generic(xc)
    }
}

impl CostFunction for CornerCost {
    fn num_residuals(&self) -> usize {
        2
    }
    fn evaluate(
        &self,
        params: &[&[f64]],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<f64>]>,
    ) -> bool {
        let (d, m) = (params[0][0], params[1]);
        match jacobians {
            None => {
                let Some(uv) = self.project(d, [m[0], m[1], m[2], m[3]]) else {
                    return false;
                };
                for k in 0..2 {
                    residuals[k] = (uv[k] - self.uv[k]) * self.inv_sd;
                }
            }
            Some(jac) => {
                let dd = D5::from_re(d).derivative(4);
                let md: [D5; 4] = std::array::from_fn(|i| D5::from_re(m[i]).derivative(i));
                let Some(uv) = self.project(dd, md) else {
                    return false;
                };
                for k in 0..2 {
                    residuals[k] = (uv[k].re - self.uv[k]) * self.inv_sd;
                    let e = |j: usize| uv[k].eps.0.as_ref().map_or(0.0, |e| e[j]) * self.inv_sd;
                    jac[0][k] = e(4);
                    for j in 0..4 {
                        jac[1][k * 4 + j] = e(j);
                    }
                }
            }
        }
        residuals.iter().all(|r| r.is_finite())
    }
}

/// Prior on one frame's encoder error: δ/σ.
struct EncoderPrior {
    inv_sd: f64,
}

impl CostFunction for EncoderPrior {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        params: &[&[f64]],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<f64>]>,
    ) -> bool {
        residuals[0] = params[0][0] * self.inv_sd;
        if let Some(j) = jacobians {
            j[0][0] = self.inv_sd;
        }
        true
    }
    fn is_linear(&self) -> bool {
        true
    }
}

/// Calibrate one camera.
pub fn calibrate_camera(
    data: &CameraData,
    board: &BTreeMap<usize, [f64; 3]>,
    s: CalibSettings,
) -> Result<MountResult> {
    let name = &data.name;
    let acinonyx_camera::Pose::Fixed(zero) = data.camera.pose else {
        bail!("camera {name}: expected its extrinsics at encoder zero");
    };
    let mut frames: Vec<i64> = data.corners.iter().map(|c| c.frame).collect();
    frames.sort_unstable();
    frames.dedup();
    let thetas: Vec<f64> = frames
        .iter()
        .map(|&f| data.encoder.at(f).expect("checked by the reader"))
        .collect();
    let span = thetas.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - thetas.iter().copied().fold(f64::INFINITY, f64::min);
    if frames.len() < 3 || span < 2f64.to_radians() {
        bail!(
            "camera {name}: corners in {} frames spanning {:.2}° of encoder angle: the mount needs at least \
             3 frames over at least 2° of the motor's turn",
            frames.len(),
            span.to_degrees()
        );
    }
    let mut p = Problem::new();
    let deltas: Vec<usize> = frames
        .iter()
        .map(|_| p.add_parameter_block(&[0.0]))
        .collect();
    let mount = p.add_parameter_block(&[0.0; 4]);
    for &b in &deltas {
        p.set_bounds(b, &[-ENCODER_ERROR_BOUND], &[ENCODER_ERROR_BOUND]);
        p.add_residual_block(
            "encoder",
            Box::new(EncoderPrior {
                inv_sd: 1.0 / s.encoder_sd_rad,
            }),
            None,
            &[b],
        );
    }
    p.set_bounds(
        mount,
        &[-ANGLE_BOUND, -ANGLE_BOUND, -LEVER_BOUND_M, -LEVER_BOUND_M],
        &[ANGLE_BOUND, ANGLE_BOUND, LEVER_BOUND_M, LEVER_BOUND_M],
    );
    let cam = Arc::new(data.camera.clone());
    let loss = Arc::new(CauchyLoss {
        scale: s.loss_scale,
    });
    for c in &data.corners {
        let k = frames.binary_search(&c.frame).expect("listed");
        p.add_residual_block(
            "corners",
            Box::new(CornerCost {
                camera: cam.clone(),
                xc0: zero.to_camera(board[&c.corner]),
                theta: thetas[k],
                uv: c.uv,
                inv_sd: 1.0 / s.corner_sd_px,
            }),
            Some(loss.clone()),
            &[deltas[k], mount],
        );
    }
    let summary = p.solve(&SolverOptions {
        max_iterations: 200,
        ..Default::default()
    });
    let x = p.block(mount).to_vec();
    let xp = [x[0], x[1], x[2], x[3]];
    let (r_cm, c_cm) = mount_of(xp);
    let mut blocks = deltas.clone();
    blocks.push(mount);
    let cov = p
        .covariance_blocks(&blocks, &CovarianceOptions::default())
        .map_err(|e| anyhow::anyhow!("camera {name}: {e}"))?;
    let cm = &cov[deltas.len()];
    let sd = |i: usize| cm[i * 4 + i].max(0.0).sqrt();
    // c_CM's covariance through its Jacobian with respect to [α, γ, u_x, u_z].
    let xd: [D5; 4] = std::array::from_fn(|i| D5::from_re(xp[i]).derivative(i));
    let (_, cd) = mount_of(xd);
    let c_sd: [f64; 3] = std::array::from_fn(|k| {
        let j: [f64; 4] = std::array::from_fn(|a| cd[k].eps.0.as_ref().map_or(0.0, |e| e[a]));
        let mut v = 0.0;
        for a in 0..4 {
            for b in 0..4 {
                v += j[a] * cm[a * 4 + b] * j[b];
            }
        }
        v.max(0.0).sqrt() * 1e3
    });
    let mut sq = 0.0;
    let m = MotorMount { r_cm, c_cm };
    for c in &data.corners {
        let k = frames.binary_search(&c.frame).expect("listed");
        let th = thetas[k] + p.block(deltas[k])[0];
        let e = m.extrinsics(&zero, th);
        if let Some(uv) = data.camera.project(&e, board[&c.corner]) {
            sq += (uv[0] - c.uv[0]).powi(2) + (uv[1] - c.uv[1]).powi(2);
        }
    }
    let out = MountResult {
        camera: name.clone(),
        r_cm,
        c_cm_m: c_cm,
        angles_deg: [0.0, x[0].to_degrees(), x[1].to_degrees()],
        sd: MountSd {
            alpha_deg: sd(0).to_degrees(),
            gamma_deg: sd(1).to_degrees(),
            c_cm_mm: c_sd,
        },
        encoder_errors: frames
            .iter()
            .enumerate()
            .map(|(k, &f)| EncoderError {
                frame: f,
                delta_deg: p.block(deltas[k])[0].to_degrees(),
                sd_deg: cov[k][0].max(0.0).sqrt().to_degrees(),
            })
            .collect(),
        corners: data.corners.len(),
        frames: frames.len(),
        angle_span_deg: span.to_degrees(),
        rms_px: (sq / data.corners.len() as f64).sqrt(),
        iterations: summary.iterations,
    };
    let finite = out
        .r_cm
        .iter()
        .flatten()
        .chain(&out.c_cm_m)
        .all(|v| v.is_finite())
        && out.rms_px.is_finite();
    if !finite {
        bail!("camera {name}: the solve did not converge to finite values");
    }
    Ok(out)
}

/// Calibrate every camera of a calibration folder.
pub fn calibrate(data: &CalibData, s: CalibSettings) -> Result<Vec<MountResult>> {
    data.cameras
        .iter()
        .map(|c| calibrate_camera(c, &data.board, s))
        .collect()
}

/// `mount.json` text (docs/rig-format.md): `{camera: {r_cm, c_cm_m, sd, …}}`.
pub fn mount_json(results: &[MountResult]) -> Result<String> {
    let map: BTreeMap<&str, &MountResult> =
        results.iter().map(|r| (r.camera.as_str(), r)).collect();
    Ok(serde_json::to_string_pretty(&map)? + "\n")
}

/// Read, calibrate and write `out` (all or nothing); returns the results.
pub fn run_calibrate(dir: &Path, out: &Path, s: CalibSettings) -> Result<Vec<MountResult>> {
    let data = read_calibration(dir)?;
    let res = calibrate(&data, s)?;
    let text = mount_json(&res)?;
    let parent = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = out
        .file_name()
        .with_context(|| format!("{}: not a file name", out.display()))?
        .to_string_lossy()
        .into_owned();
    acinonyx::output::write_folder(parent, &[(name, text.into_bytes())])?;
    Ok(res)
}
