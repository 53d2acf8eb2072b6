//! Batch runs over a project: every trial folder under it reconstructed with the same options, each into
//! its own output folder, resumable, in parallel, and split into shards for a cluster's job array.
//!
//! * **Trials** ([`discover_trials`]): every folder under the project that holds `dlc/`, `sleap/`, `pose-2d/`
//!   or `points2d/` (AcinoSet and Anipose layouts), in sorted order of their paths relative to the project;
//!   hidden folders and the output root are not searched, and a trial's own subfolders are not searched.
//! * **Shards** ([`Shard`]): shard `I/N` (1 ≤ I ≤ N) takes the trials at positions I − 1, I − 1 + N, … of that
//!   list, so the N shards of one project are disjoint and together the whole list, whatever machine runs them.
//! * **Resuming**: a trial is skipped when its last batch run succeeded with the same options, its output
//!   folder holds `summary.json` and `positions.csv`, and no input file (any file in the trial folder, the
//!   scene or calibration, a skeleton, prior or warm-start file) is newer than its `summary.json`.
//! * **Failures**: a trial that fails writes nothing into its output folder (the outputs are written
//!   all-or-nothing, [`crate::output::write_folder`]); its error goes into the summary and the other trials go on.
//! * **Summary**: `OUTROOT/batch.csv` (trial, frames, cameras, method, iterations, reprojection median,
//!   seconds, status, error) and `OUTROOT/index.html` (a table linking each trial's `report.html`), both over
//!   the whole trial list: trials of other shards appear with the status their own run recorded (per-trial
//!   records in `OUTROOT/.acinonyx-batch/`), or `pending`. Each run rewrites both files whole.
//!
//! Every trial goes through [`crate::load_trial`], [`crate::reconstruct`] and
//! [`crate::Reconstruction::write`], as a single `reconstruct` does, so its files are the same bits.

use crate::options::ReconstructOptions;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Instant, SystemTime};

/// The folder under the output root that holds one record per trial.
pub const RECORDS_DIR: &str = ".acinonyx-batch";

/// The 2-D detections folders that make a folder a trial.
pub const DETECTION_FOLDERS: &[&str] = &["dlc", "sleap", "pose-2d", "points2d"];

/// Shard `index` of `count` (1-based, as Slurm's `--array=1-N` numbers its tasks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1 ≤ index ≤ count.
    pub index: usize,
    /// Number of shards (≥ 1).
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = anyhow::Error;

    /// `I/N` with 1 ≤ I ≤ N.
    fn from_str(s: &str) -> Result<Shard> {
        let bad = || {
            anyhow::anyhow!(
                "--shard: expected I/N with 1 ≤ I ≤ N (e.g. 2/8 for the second of eight shards), got `{s}`"
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The whole list as one shard.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Whether the trial at `position` (0-based) of the sorted list belongs to this shard.
    pub fn contains(self, position: usize) -> bool {
        position % self.count == self.index - 1
    }

    /// The items of `list` in this shard, in list order.
    pub fn select<T: Clone>(self, list: &[T]) -> Vec<T> {
        list.iter()
            .enumerate()
            .filter(|(k, _)| self.contains(*k))
            .map(|(_, t)| t.clone())
            .collect()
    }
}

/// A trial of a project: its folder and its name (its path relative to the project, `/`-separated), which is
/// also its output folder under the output root.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BatchTrial {
    /// Path relative to the project (the project's own name when the project is itself a trial).
    pub name: String,
    /// The trial folder.
    pub dir: PathBuf,
}

/// Whether a folder is a trial: it holds one of the [`DETECTION_FOLDERS`].
pub fn is_trial(dir: &Path) -> bool {
    DETECTION_FOLDERS.iter().any(|d| dir.join(d).is_dir())
}

/// Every trial folder under `project` (see the module documentation), sorted by name. `exclude` (the output
/// root) is not searched. Error when the project is not a folder or holds no trial.
pub fn discover_trials(project: &Path, exclude: Option<&Path>) -> Result<Vec<BatchTrial>> {
    if !project.is_dir() {
        bail!(
            "{}: not a folder (expected a project of trial folders)",
            project.display()
        );
    }
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let exclude = exclude.map(canon);
    if is_trial(project) {
        let name = canon(project)
            .file_name()
            .map_or("trial".into(), |n| n.to_string_lossy().into_owned());
        return Ok(vec![BatchTrial {
            name,
            dir: project.to_path_buf(),
        }]);
    }
    let mut out = Vec::new();
    let mut stack = vec![(project.to_path_buf(), Vec::<String>::new())];
    while let Some((dir, rel)) = stack.pop() {
        if rel.len() > 32 {
            bail!("{}: folders nested more than 32 deep", dir.display());
        }
        let rd =
            std::fs::read_dir(&dir).with_context(|| format!("{}: cannot list", dir.display()))?;
        for e in rd {
            let e = e.with_context(|| format!("{}: cannot list", dir.display()))?;
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') || !p.is_dir() {
                continue;
            }
            if exclude.as_ref().is_some_and(|x| canon(&p) == *x) {
                continue;
            }
            let mut r = rel.clone();
            r.push(name);
            if is_trial(&p) {
                out.push(BatchTrial {
                    name: r.join("/"),
                    dir: p,
                });
            } else {
                stack.push((p, r));
            }
        }
    }
    if out.is_empty() {
        bail!(
            "{}: no trial folders (a trial holds one of {}/)",
            project.display(),
            DETECTION_FOLDERS.join("/, ")
        );
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// What became of one trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Reconstructed and written in this run.
    Ok,
    /// Up to date: its outputs were complete and newer than its inputs.
    Skipped,
    /// Failed: nothing written; the error says why.
    Failed,
    /// In another shard, which has not recorded it yet.
    Pending,
}

impl Status {
    /// As written in batch.csv.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Skipped => "skipped",
            Status::Failed => "failed",
            Status::Pending => "pending",
        }
    }
}

/// One row of batch.csv.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Trial name (its output folder under the output root).
    pub trial: String,
    /// Frames reconstructed.
    pub frames: Option<usize>,
    /// Cameras used.
    pub cameras: Option<usize>,
    /// `fte` or `tri`.
    pub method: Option<String>,
    /// Solver iterations of the main solve (FTE).
    pub iterations: Option<u64>,
    /// Median reprojection error (px).
    pub reprojection_median_px: Option<f64>,
    /// Seconds the trial took (load, solve and write), when it was last run.
    pub seconds: Option<f64>,
    /// What became of it.
    pub status: Status,
    /// The error, with its context chain (file, line or field), for a failed trial.
    pub error: Option<String>,
}

impl TrialRow {
    fn empty(trial: &str, status: Status) -> TrialRow {
        TrialRow {
            trial: trial.to_string(),
            frames: None,
            cameras: None,
            method: None,
            iterations: None,
            reprojection_median_px: None,
            seconds: None,
            status,
            error: None,
        }
    }
}

/// The per-trial record a batch run keeps (`OUTROOT/.acinonyx-batch/<trial>.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Record {
    row: TrialRow,
    /// The reconstruction options, as a fingerprint.
    options: String,
    /// Input files outside the trial folder (scene or calibration in a parent, skeleton, prior, warm start).
    inputs: Vec<PathBuf>,
}

/// Options of [`run_batch`] beyond the reconstruction's own.
#[derive(Clone, Debug)]
pub struct BatchOptions {
    /// The output root: trial `name` is written to `out/name`.
    pub out: PathBuf,
    /// Trials reconstructed at the same time (≥ 1).
    pub jobs: usize,
    /// The part of the trial list this run takes.
    pub shard: Shard,
    /// Write the SVG plots.
    pub plots: bool,
}

/// What a batch run tells its caller as it goes.
#[derive(Clone, Debug)]
pub enum BatchEvent {
    /// The run starts: `trials` trials in this shard (of `total` in the project).
    Start {
        /// Trials in this shard.
        trials: usize,
        /// Trials in the project.
        total: usize,
    },
    /// A trial has started.
    Started(String),
    /// A trial is done (reconstructed, skipped or failed).
    Done(TrialRow),
}

/// The result of [`run_batch`].
#[derive(Clone, Debug)]
pub struct BatchSummary {
    /// The rows of this shard's trials, in list order.
    pub rows: Vec<TrialRow>,
    /// batch.csv's path.
    pub csv: PathBuf,
    /// index.html's path.
    pub index: PathBuf,
}

impl BatchSummary {
    /// Trials of this shard with the given status.
    pub fn count(&self, status: Status) -> usize {
        self.rows.iter().filter(|r| r.status == status).count()
    }
}

/// The file name of a trial's record: its name with `/` as `__`.
fn record_path(out: &Path, name: &str) -> PathBuf {
    out.join(RECORDS_DIR)
        .join(format!("{}.json", name.replace('/', "__")))
}

fn read_record(out: &Path, name: &str) -> Option<Record> {
    let bytes = std::fs::read(record_path(out, name)).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// Write `data` to `path` through a temporary sibling and a rename, so a reader never sees half a file.
fn write_atomic(path: &Path, data: &[u8]) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
    std::fs::write(&tmp, data).with_context(|| format!("{}: cannot write", path.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
}

/// The options' fingerprint: a trial reconstructed with other options is not up to date.
fn fingerprint(opts: &ReconstructOptions, plots: bool) -> String {
    format!("{opts:?} plots={plots}")
}

fn mtime(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// The newest modification time of any file under `dir` (recursively) and of `extra`; `None` when one of
/// `extra` is gone.
fn newest_input(dir: &Path, extra: &[PathBuf]) -> Option<SystemTime> {
    let mut newest = SystemTime::UNIX_EPOCH;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let rd = std::fs::read_dir(&d).ok()?;
        for e in rd.flatten() {
            let p = e.path();
            let Ok(ft) = e.file_type() else { continue };
            if ft.is_dir() {
                stack.push(p);
            } else if let Some(t) = mtime(&p) {
                newest = newest.max(t);
            }
        }
        if let Some(t) = mtime(&d) {
            // A file removed or added changes its folder's time.
            newest = newest.max(t);
        }
    }
    for p in extra {
        newest = newest.max(mtime(p)?);
    }
    Some(newest)
}

/// Whether trial `t`'s outputs under `out_dir` are complete and newer than its inputs, with the same options.
fn up_to_date(t: &BatchTrial, out_dir: &Path, record: &Record, options: &str) -> bool {
    if record.row.status != Status::Ok && record.row.status != Status::Skipped {
        return false;
    }
    if record.options != options || !out_dir.join("positions.csv").is_file() {
        return false;
    }
    let (Some(done), Some(newest)) = (
        mtime(&out_dir.join("summary.json")),
        newest_input(&t.dir, &record.inputs),
    ) else {
        return false;
    };
    newest <= done
}

/// The input files of a loaded trial outside its folder.
fn outside_inputs(loaded: &crate::LoadedTrial, opts: &ReconstructOptions) -> Vec<PathBuf> {
    let dir = std::fs::canonicalize(&loaded.trial.dir).unwrap_or(loaded.trial.dir.clone());
    let mut v: Vec<PathBuf> = vec![loaded.trial.scene.path.clone()];
    v.extend(loaded.trial.detections.iter().map(|d| d.source.clone()));
    if let Some(s) = &opts.skeleton {
        if Path::new(s).is_file() {
            v.push(PathBuf::from(s));
        }
    }
    v.extend(opts.prior.iter().cloned());
    v.extend(opts.init_states.iter().cloned());
    let mut out: Vec<PathBuf> = v
        .into_iter()
        .map(|p| std::fs::canonicalize(&p).unwrap_or(p))
        .filter(|p| !p.starts_with(&dir))
        .collect();
    out.sort();
    out.dedup();
    out
}

/// Reconstruct one trial into `out_dir` (all-or-nothing); its row and the inputs outside its folder.
fn run_one(
    t: &BatchTrial,
    out_dir: &Path,
    opts: &ReconstructOptions,
    plots: bool,
) -> Result<(TrialRow, Vec<PathBuf>)> {
    let t0 = Instant::now();
    let loaded = crate::load_trial(&t.dir, opts)?;
    let rec = crate::reconstruct(&loaded, opts, &mut |_| {})?;
    rec.write(out_dir, plots)?;
    let s = &rec.summary;
    let row = TrialRow {
        trial: t.name.clone(),
        frames: Some(rec.frames.len()),
        cameras: Some(rec.cameras.len()),
        method: s["method"].as_str().map(str::to_string),
        iterations: s["iterations"].as_u64(),
        reprojection_median_px: s["reprojection_px"]["median"].as_f64(),
        seconds: Some(t0.elapsed().as_secs_f64()),
        status: Status::Ok,
        error: None,
    };
    Ok((row, outside_inputs(&loaded, opts)))
}

/// Run a batch: every trial of `project` in `batch.shard`, `batch.jobs` at a time, into `batch.out`; then
/// batch.csv and index.html over the whole project. `events` is called from the worker threads. A failing
/// trial is a row with status `failed`, never an error of the run; the run's own errors are a project without
/// trials and an output root that cannot be written.
pub fn run_batch(
    project: &Path,
    opts: &ReconstructOptions,
    batch: &BatchOptions,
    events: &(dyn Fn(BatchEvent) + Sync),
) -> Result<BatchSummary> {
    opts.validate()?;
    if batch.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    std::fs::create_dir_all(&batch.out)
        .with_context(|| format!("{}: cannot create", batch.out.display()))?;
    let all = discover_trials(project, Some(&batch.out))?;
    let mine = batch.shard.select(&all);
    events(BatchEvent::Start {
        trials: mine.len(),
        total: all.len(),
    });
    let options = fingerprint(opts, batch.plots);
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<TrialRow>>> = Mutex::new(vec![None; mine.len()]);
    let record_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let worker = || loop {
        let k = next.fetch_add(1, Ordering::Relaxed);
        let Some(t) = mine.get(k) else { break };
        events(BatchEvent::Started(t.name.clone()));
        let out_dir = batch.out.join(&t.name);
        let t0 = Instant::now();
        let previous = read_record(&batch.out, &t.name);
        let (row, record) = match previous.filter(|r| up_to_date(t, &out_dir, r, &options)) {
            Some(r) => {
                let row = TrialRow {
                    status: Status::Skipped,
                    ..r.row.clone()
                };
                (row, None)
            }
            None => {
                // A panic inside one trial is that trial's failure, not the run's.
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    run_one(t, &out_dir, opts, batch.plots)
                }))
                .unwrap_or_else(|p| {
                    let msg = p
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default();
                    Err(anyhow::anyhow!("internal error (panic): {msg}"))
                });
                match result {
                    Ok((row, inputs)) => {
                        let rec = Record {
                            row: row.clone(),
                            options: options.clone(),
                            inputs,
                        };
                        (row, Some(rec))
                    }
                    Err(e) => {
                        let row = TrialRow {
                            seconds: Some(t0.elapsed().as_secs_f64()),
                            error: Some(format!("{e:#}")),
                            ..TrialRow::empty(&t.name, Status::Failed)
                        };
                        let rec = Record {
                            row: row.clone(),
                            options: options.clone(),
                            inputs: vec![],
                        };
                        (row, Some(rec))
                    }
                }
            }
        };
        if let Some(rec) = record {
            let written = serde_json::to_vec_pretty(&rec)
                .map_err(anyhow::Error::from)
                .and_then(|b| write_atomic(&record_path(&batch.out, &t.name), &b));
            if let Err(e) = written {
                record_error.lock().unwrap().get_or_insert(e);
            }
        }
        events(BatchEvent::Done(row.clone()));
        rows.lock().unwrap()[k] = Some(row);
    };
    std::thread::scope(|s| {
        for _ in 0..batch.jobs.min(mine.len()).max(1) {
            s.spawn(worker);
        }
    });
    if let Some(e) = record_error.into_inner().unwrap() {
        return Err(e);
    }
    let rows: Vec<TrialRow> = rows.into_inner().unwrap().into_iter().flatten().collect();
    // The whole project's table: this run's rows, the records of the other shards, or pending.
    let table: Vec<TrialRow> = all
        .iter()
        .map(|t| {
            rows.iter()
                .find(|r| r.trial == t.name)
                .cloned()
                .or_else(|| read_record(&batch.out, &t.name).map(|r| r.row))
                .unwrap_or_else(|| TrialRow::empty(&t.name, Status::Pending))
        })
        .collect();
    let csv = batch.out.join("batch.csv");
    write_atomic(&csv, batch_csv(&table)?.as_bytes())?;
    let index = batch.out.join("index.html");
    write_atomic(&index, index_html(&table, &batch.out).as_bytes())?;
    Ok(BatchSummary { rows, csv, index })
}

/// batch.csv: one row per trial; empty fields where a value does not apply.
pub fn batch_csv(rows: &[TrialRow]) -> Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "trial",
        "frames",
        "cameras",
        "method",
        "iterations",
        "reprojection_median_px",
        "seconds",
        "status",
        "error",
    ])?;
    let opt = |v: Option<String>| v.unwrap_or_default();
    for r in rows {
        w.write_record([
            r.trial.clone(),
            opt(r.frames.map(|v| v.to_string())),
            opt(r.cameras.map(|v| v.to_string())),
            opt(r.method.clone()),
            opt(r.iterations.map(|v| v.to_string())),
            opt(r
                .reprojection_median_px
                .filter(|v| v.is_finite())
                .map(|v| format!("{v:.3}"))),
            opt(r
                .seconds
                .filter(|v| v.is_finite())
                .map(|v| format!("{v:.3}"))),
            r.status.name().to_string(),
            opt(r.error.clone()),
        ])?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// index.html: a self-contained page (no scripts, no network) with one table row per trial, the trial's name
/// linking its `report.html` when the folder has one, else its `summary.json`.
pub fn index_html(rows: &[TrialRow], out: &Path) -> String {
    let mut s = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>acinonyx batch</title>\n<style>\
         body{font-family:system-ui,sans-serif;margin:2em}table{border-collapse:collapse}\
         td,th{border:1px solid #ccc;padding:.3em .6em;text-align:left;vertical-align:top}\
         th{background:#f4f4f4}.failed{background:#fde8e8}.pending{color:#888}td.num{text-align:right}\
         pre{margin:0;white-space:pre-wrap;max-width:60em}</style></head><body>\n<h1>acinonyx batch</h1>\n",
    );
    let n = |st| rows.iter().filter(|r| r.status == st).count();
    let _ = writeln!(
        s,
        "<p>{} trials: {} reconstructed, {} up to date, {} failed, {} pending.</p>",
        rows.len(),
        n(Status::Ok),
        n(Status::Skipped),
        n(Status::Failed),
        n(Status::Pending)
    );
    s.push_str(
        "<table>\n<tr><th>trial</th><th>frames</th><th>cameras</th><th>method</th><th>iterations</th>\
         <th>reprojection median (px)</th><th>seconds</th><th>status</th><th>error</th></tr>\n",
    );
    let num = |v: Option<String>| format!("<td class=\"num\">{}</td>", v.unwrap_or_default());
    for r in rows {
        let name = html_escape(&r.trial);
        let link = ["report.html", "summary.json"]
            .into_iter()
            .find(|f| out.join(&r.trial).join(f).is_file());
        let cell = match (link, r.status) {
            (Some(f), Status::Ok | Status::Skipped) => {
                format!("<a href=\"{}/{f}\">{name}</a>", html_escape(&r.trial))
            }
            _ => name,
        };
        let _ = writeln!(
            s,
            "<tr class=\"{}\"><td>{cell}</td>{}{}<td>{}</td>{}{}{}<td>{}</td><td><pre>{}</pre></td></tr>",
            r.status.name(),
            num(r.frames.map(|v| v.to_string())),
            num(r.cameras.map(|v| v.to_string())),
            html_escape(r.method.as_deref().unwrap_or("")),
            num(r.iterations.map(|v| v.to_string())),
            num(r
                .reprojection_median_px
                .filter(|v| v.is_finite())
                .map(|v| format!("{v:.2}"))),
            num(r.seconds.filter(|v| v.is_finite()).map(|v| format!("{v:.1}"))),
            r.status.name(),
            html_escape(r.error.as_deref().unwrap_or(""))
        );
    }
    s.push_str("</table>\n</body></html>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_disjoint_and_cover_the_list() {
        let list: Vec<usize> = (0..23).collect();
        for count in 1..=7 {
            let mut seen = vec![0; list.len()];
            for index in 1..=count {
                let shard: Shard = format!("{index}/{count}").parse().unwrap();
                for k in shard.select(&list) {
                    seen[k] += 1;
                }
            }
            assert!(seen.iter().all(|&n| n == 1), "{count} shards: {seen:?}");
        }
        for bad in ["0/2", "3/2", "1/0", "2", "a/b", "1/2/3", ""] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains("--shard"), "{bad}: {e}");
        }
    }

    fn mkdirs(root: &Path, dirs: &[&str]) {
        for d in dirs {
            std::fs::create_dir_all(root.join(d)).unwrap();
        }
    }

    #[test]
    fn trials_are_found_in_both_layouts_and_sharded_without_overlap() {
        let root = tempfile::tempdir().unwrap();
        let p = root.path();
        mkdirs(
            p,
            &[
                "2019/lily/run/dlc",
                "2019/lily/flick/points2d",
                "anipose/session1/pose-2d",
                "anipose/session2/sleap",
                "notes/empty",
                ".hidden/t/dlc",
                "out/old/dlc",
            ],
        );
        let all = discover_trials(p, Some(&p.join("out"))).unwrap();
        let names: Vec<&str> = all.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "2019/lily/flick",
                "2019/lily/run",
                "anipose/session1",
                "anipose/session2"
            ]
        );
        let mut union: Vec<String> = (1..=3)
            .flat_map(|i| Shard { index: i, count: 3 }.select(&all))
            .map(|t| t.name)
            .collect();
        union.sort();
        assert_eq!(union, names);
        // The project itself a trial: one trial, named after the folder.
        let one = discover_trials(&p.join("2019/lily/run"), None).unwrap();
        assert_eq!(one[0].name, "run");
        let e = discover_trials(&p.join("notes"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no trial folders"), "{e}");
    }

    #[test]
    fn csv_and_index_hold_every_row() {
        let rows = vec![
            TrialRow {
                frames: Some(10),
                cameras: Some(2),
                method: Some("fte".into()),
                iterations: Some(12),
                reprojection_median_px: Some(1.25),
                seconds: Some(0.5),
                ..TrialRow::empty("a/b", Status::Ok)
            },
            TrialRow {
                error: Some("x.csv: line 3: bad, \"quoted\"".into()),
                ..TrialRow::empty("c<d>", Status::Failed)
            },
        ];
        let text = batch_csv(&rows).unwrap();
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let recs: Vec<csv::StringRecord> = r.records().map(|r| r.unwrap()).collect();
        assert_eq!(recs.len(), 2);
        assert_eq!(&recs[0][5], "1.250");
        assert_eq!(&recs[1][8], "x.csv: line 3: bad, \"quoted\"");
        let html = index_html(&rows, Path::new("/nonexistent"));
        assert!(
            html.contains("c&lt;d&gt;") && html.contains("line 3"),
            "{html}"
        );
    }
}
