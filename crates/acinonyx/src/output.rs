//! Output folders: every file rendered in memory first, written into a temporary sibling folder, then
//! moved into place; on any failure nothing remains. Non-finite numbers are written as empty fields,
//! never as NaN.
//!
//! A reused output folder holds exactly the files of the last run: the files acinonyx writes have fixed
//! names ([`OUTPUT_FILES`]); any of them that the new run does not write is removed, and every other
//! file in the folder (a user's notes, exports under other names) is left alone.

use crate::run::Reconstruction;
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Every file name an acinonyx run may write into an output folder. Files with these names belong to
/// acinonyx: a run removes those it did not write itself, so results of different runs never mix.
pub const OUTPUT_FILES: &[&str] = &[
    "positions.csv",
    "states.csv",
    "summary.json",
    "reprojection.svg",
    "trajectory.svg",
    "uncertainty.csv",
    "com.csv",
    "torques.csv",
    "grf.csv",
    "contacts.json",
    "torques.svg",
    "grf.svg",
    "report.html",
    "scene.json",
    "reprojection.csv",
    "positions.trc",
    "positions.c3d",
    "positions.npy",
    "pose-3d.csv",
    "encoder_refined.csv",
    "skeleton.toml",
];

/// The file name an export gets in an output folder (`reconstruct --export`).
pub fn export_file_name(format: acinonyx_export::Format) -> &'static str {
    use acinonyx_export::Format;
    match format {
        Format::Trc => "positions.trc",
        Format::C3d => "positions.c3d",
        Format::Npy => "positions.npy",
        Format::AniposeCsv => "pose-3d.csv",
    }
}

/// `frame,marker,x,y,z` in metres.
pub fn positions_csv(frames: &[i64], markers: &[String], pos: &[Vec<Option<[f64; 3]>>]) -> String {
    let mut s = String::from("frame,marker,x,y,z\n");
    for (f, row) in frames.iter().zip(pos) {
        for (m, p) in markers.iter().zip(row) {
            match p {
                Some(p) if p.iter().all(|v| v.is_finite()) => {
                    writeln!(s, "{f},{m},{},{},{}", p[0], p[1], p[2]).unwrap()
                }
                _ => writeln!(s, "{f},{m},,,").unwrap(),
            }
        }
    }
    s
}

/// `frame,marker,cxx,cxy,cxz,cyy,cyz,czz`: each marker position's covariance (m²); empty fields where
/// there is none.
pub fn uncertainty_csv(
    frames: &[i64],
    markers: &[String],
    cov: &[Vec<Option<[f64; 6]>>],
) -> String {
    let mut s = String::from("frame,marker,cxx,cxy,cxz,cyy,cyz,czz\n");
    for (f, row) in frames.iter().zip(cov) {
        for (m, c) in markers.iter().zip(row) {
            match c {
                Some(c) if c.iter().all(|v| v.is_finite()) => writeln!(
                    s,
                    "{f},{m},{},{},{},{},{},{}",
                    c[0], c[1], c[2], c[3], c[4], c[5]
                )
                .unwrap(),
                _ => writeln!(s, "{f},{m},,,,,,").unwrap(),
            }
        }
    }
    s
}

/// `frame` + one column per generalised coordinate.
pub fn states_csv(frames: &[i64], names: &[String], q: &[Vec<f64>]) -> Result<String> {
    let mut s = format!("frame,{}\n", names.join(","));
    for (f, row) in frames.iter().zip(q) {
        if row.iter().any(|v| !v.is_finite()) {
            bail!("frame {f}: the solution has a non-finite coordinate; nothing written");
        }
        let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        writeln!(s, "{f},{}", cells.join(",")).unwrap();
    }
    Ok(s)
}

/// Every value finite, or an error naming the file and frame (outputs never hold NaN).
fn finite_row(file: &str, frame: i64, v: impl IntoIterator<Item = f64>) -> Result<()> {
    if v.into_iter().any(|x| !x.is_finite()) {
        bail!("{file}: frame {frame}: a non-finite value; nothing written");
    }
    Ok(())
}

/// `frame,x,y,z,vx,vy,vz` (m, m/s): the centre of mass with forward-difference velocities
/// `v_k = fps·(c_{k+1} − c_k)` (the convention of the monocular paper's CVE); the last frame, which has
/// no successor, repeats the previous velocity.
pub fn com_csv(frames: &[i64], com: &acinonyx_dynamics::ComTrajectory) -> Result<String> {
    let mut s = String::from("frame,x,y,z,vx,vy,vz\n");
    let mut last = None;
    for (k, f) in frames.iter().enumerate() {
        let p = com.position[k];
        let v = com.velocity[k].or(last).unwrap_or([0.0; 3]);
        last = Some(v);
        finite_row("com.csv", *f, p.iter().chain(&v).copied())?;
        writeln!(
            s,
            "{f},{},{},{},{},{},{}",
            p[0], p[1], p[2], v[0], v[1], v[2]
        )
        .unwrap();
    }
    Ok(s)
}

/// `frame` + one column per motor axis (N·m).
pub fn torques_csv(k: &crate::physics::Kinetics) -> Result<String> {
    let mut s = format!("frame,{}\n", k.torque_names.join(","));
    for (f, t) in k.frames.iter().zip(&k.torques) {
        finite_row("torques.csv", *f, t.iter().copied())?;
        let cells: Vec<String> = t.iter().map(|v| format!("{v}")).collect();
        writeln!(s, "{f},{}", cells.join(",")).unwrap();
    }
    Ok(s)
}

/// `frame,foot,fx,fy,fz,in_contact` (N, world frame; in_contact 1 or 0).
pub fn grf_csv(k: &crate::physics::Kinetics) -> Result<String> {
    let mut s = String::from("frame,foot,fx,fy,fz,in_contact\n");
    for ((f, g), st) in k.frames.iter().zip(&k.grf).zip(&k.stance) {
        for ((name, v), on) in k.feet.iter().zip(g).zip(st) {
            finite_row("grf.csv", *f, v.iter().copied())?;
            writeln!(s, "{f},{name},{},{},{},{}", v[0], v[1], v[2], u8::from(*on)).unwrap();
        }
    }
    Ok(s)
}

impl Reconstruction {
    /// Every output file of this run, rendered: positions.csv, states.csv (FTE, physics), com.csv (with
    /// a skeleton that has inertias), torques.csv, grf.csv and contacts.json (physics), uncertainty.csv,
    /// reprojection.csv, scene.json, summary.json, report.html, skeleton.toml (a skeleton that is not a
    /// built-in) and, with `plots` (and a font),
    /// reprojection.svg, trajectory.svg and (physics) grf.svg, torques.svg.
    pub fn files(&self, plots: bool) -> Result<Vec<(String, Vec<u8>)>> {
        self.files_with_exports(plots, &[], None)
    }

    /// [`Reconstruction::files`] and the exports in `exports` ([`export_file_name`]), in `units` (or each
    /// format's default).
    pub fn files_with_exports(
        &self,
        plots: bool,
        exports: &[acinonyx_export::Format],
        units: Option<acinonyx_export::Units>,
    ) -> Result<Vec<(String, Vec<u8>)>> {
        let mut files = vec![(
            "positions.csv".to_string(),
            positions_csv(&self.frames, &self.markers, &self.positions).into_bytes(),
        )];
        if let Some(q) = &self.states {
            files.push((
                "states.csv".into(),
                states_csv(&self.frames, &self.coordinates, q)?.into_bytes(),
            ));
        }
        files.push((
            "uncertainty.csv".into(),
            uncertainty_csv(&self.frames, &self.markers, &self.uncertainty).into_bytes(),
        ));
        if let Some(e) = &self.encoder_refined {
            files.push(("encoder_refined.csv".into(), e.clone().into_bytes()));
        }
        if let Some(t) = &self.skeleton_toml {
            files.push(("skeleton.toml".into(), t.clone().into_bytes()));
        }
        if let Some(c) = &self.com {
            files.push(("com.csv".into(), com_csv(&self.frames, c)?.into_bytes()));
        }
        if let Some(k) = &self.kinetics {
            files.push(("torques.csv".into(), torques_csv(k)?.into_bytes()));
            files.push(("grf.csv".into(), grf_csv(k)?.into_bytes()));
            files.push(("contacts.json".into(), k.contacts_json.clone().into_bytes()));
        }
        if plots && acinonyx_plot::font_available() {
            if let Some(k) = &self.kinetics {
                files.push(("grf.svg".into(), crate::plots::grf_svg(k)?.into_bytes()));
                files.push((
                    "torques.svg".into(),
                    crate::plots::torques_svg(k)?.into_bytes(),
                ));
            }
            files.push((
                "reprojection.svg".into(),
                crate::plots::reprojection_svg(&self.cameras, &self.markers, &self.reprojection)?
                    .into_bytes(),
            ));
            files.push((
                "trajectory.svg".into(),
                crate::plots::trajectory_svg(&self.markers, &self.positions)?.into_bytes(),
            ));
        }
        files.push((
            "reprojection.csv".into(),
            acinonyx_report::observations_csv(&self.observations, &self.cameras, &self.markers)
                .into_bytes(),
        ));
        files.push(("scene.json".into(), self.scene.to_json().into_bytes()));
        files.push((
            "summary.json".into(),
            serde_json::to_vec_pretty(&self.summary)?,
        ));
        let results = self.results(&files);
        for &f in exports {
            let bytes = acinonyx_export::export(&results, f, units.unwrap_or(f.default_units()))?;
            files.push((export_file_name(f).into(), bytes));
        }
        let page = acinonyx_report::render(&results);
        files.push(("report.html".into(), page.into_bytes()));
        Ok(files)
    }

    /// Render every output file and write them into `dir` all-or-nothing ([`write_folder`]).
    pub fn write(&self, dir: &Path, plots: bool) -> Result<()> {
        write_folder(dir, &self.files(plots)?)
    }

    /// [`Reconstruction::write`] with exports ([`Reconstruction::files_with_exports`]).
    pub fn write_with_exports(
        &self,
        dir: &Path,
        plots: bool,
        exports: &[acinonyx_export::Format],
        units: Option<acinonyx_export::Units>,
    ) -> Result<()> {
        write_folder(dir, &self.files_with_exports(plots, exports, units)?)
    }
}

/// The temporary sibling a folder's new contents are written into before they move into place.
fn staging_dir(dir: &Path) -> Result<PathBuf> {
    let name = dir
        .file_name()
        .with_context(|| format!("{}: not a folder name", dir.display()))?
        .to_string_lossy();
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok(parent.join(format!(".{name}.acinonyx-partial-{}", std::process::id())))
}

/// Write `files` (names relative to `dir`) into `dir`: all of them into a temporary sibling folder first
/// (so a full disk or any other failure leaves nothing behind, and `dir` as it was), then moved into
/// place; files acinonyx wrote in an earlier run ([`OUTPUT_FILES`]) that this run does not write are
/// removed. Other files in `dir` are not touched.
pub fn write_folder(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("{}: exists and is not a folder", dir.display());
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create", parent.display()))?;
    }
    let tmp = staging_dir(dir)?;
    let _ = std::fs::remove_dir_all(&tmp);
    let staged = (|| -> Result<()> {
        std::fs::create_dir(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?;
        for (name, data) in files {
            let p = tmp.join(name);
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d)
                    .with_context(|| format!("{}: cannot create", dir.join(name).display()))?;
            }
            std::fs::write(&p, data)
                .with_context(|| format!("{}: cannot write", dir.join(name).display()))?;
        }
        Ok(())
    })();
    if let Err(e) = staged {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let moved = (|| -> Result<()> {
        if !dir.exists() {
            // A new folder appears whole.
            return std::fs::rename(&tmp, dir)
                .with_context(|| format!("{}: cannot create", dir.display()));
        }
        for (name, _) in files {
            let target = dir.join(name);
            if let Some(d) = target.parent() {
                std::fs::create_dir_all(d)
                    .with_context(|| format!("{}: cannot create", d.display()))?;
            }
            std::fs::rename(tmp.join(name), &target)
                .with_context(|| format!("{}: cannot write", target.display()))?;
        }
        for stale in OUTPUT_FILES {
            let p = dir.join(stale);
            if p.is_file() && !files.iter().any(|(n, _)| n == stale) {
                std::fs::remove_file(&p).with_context(|| {
                    format!("{}: cannot remove the earlier run's file", p.display())
                })?;
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&tmp);
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(names: &[&str]) -> Vec<(String, Vec<u8>)> {
        names
            .iter()
            .map(|n| (n.to_string(), n.as_bytes().to_vec()))
            .collect()
    }

    #[test]
    fn a_reused_folder_holds_exactly_the_last_runs_files_and_the_users_own() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        write_folder(
            &out,
            &files(&[
                "positions.csv",
                "states.csv",
                "summary.json",
                "trajectory.svg",
            ]),
        )
        .unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        write_folder(&out, &files(&["positions.csv", "summary.json"])).unwrap();
        let mut names: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["notes.txt", "positions.csv", "summary.json"]);
        // Nothing is left beside the folder.
        let siblings: Vec<_> = std::fs::read_dir(root.path()).unwrap().collect();
        assert_eq!(siblings.len(), 1);
    }

    #[test]
    fn a_failed_write_leaves_nothing() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        // A file name that cannot be created (a folder of that name blocks it) fails the staging.
        let bad = vec![
            ("positions.csv".to_string(), b"x".to_vec()),
            ("a/b".to_string(), b"x".to_vec()),
            ("a".to_string(), b"x".to_vec()),
        ];
        assert!(write_folder(&out, &bad).is_err());
        assert!(!out.exists());
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 0);
        assert!(write_folder(&root.path().join("f"), &files(&["x"])).is_ok());
        std::fs::write(root.path().join("plain"), "x").unwrap();
        assert!(write_folder(&root.path().join("plain"), &files(&["x"])).is_err());
    }
}
