//! Output files of `reconstruct` and `demo`: positions.csv, states.csv, summary.json and SVG plots.
//! Everything is rendered in memory first and written only when complete, so an error leaves no
//! partial output; non-finite numbers are written as empty fields and never as NaN.

use acinonyx_plot::FONT;
use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// `frame,marker,x,y,z` in metres.
pub fn positions_csv(frames: &[i64], markers: &[&str], pos: &[Vec<Option<[f64; 3]>>]) -> String {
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

/// `frame` + one column per generalised coordinate.
pub fn states_csv(frames: &[i64], names: &[&str], q: &[Vec<f64>]) -> Result<String> {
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

/// Write a set of files into `dir` (created if needed) only after all were rendered.
pub fn write_all(dir: &Path, files: &[(&str, Vec<u8>)]) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create output folder", dir.display()))?;
    let tmp = dir.join(".acinonyx-partial");
    std::fs::create_dir_all(&tmp).with_context(|| format!("{}: cannot write", tmp.display()))?;
    for (name, data) in files {
        std::fs::write(tmp.join(name), data)
            .with_context(|| format!("{}: cannot write", dir.join(name).display()))?;
    }
    for (name, _) in files {
        std::fs::rename(tmp.join(name), dir.join(name))
            .with_context(|| format!("{}: cannot write", dir.join(name).display()))?;
    }
    std::fs::remove_dir(&tmp).ok();
    Ok(())
}

/// Heat map of the median reprojection error per camera × marker, plus each camera's median.
pub fn reprojection_svg(
    cameras: &[String],
    markers: &[&str],
    errors: &[(usize, usize, f64)],
) -> Result<String> {
    let mut cell = vec![vec![vec![]; markers.len()]; cameras.len()];
    for &(c, l, e) in errors {
        cell[c][l].push(e);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        if v.is_empty() {
            None
        } else {
            Some(v[v.len() / 2])
        }
    };
    let meds: Vec<Vec<Option<f64>>> = cell
        .iter_mut()
        .map(|r| r.iter_mut().map(med).collect())
        .collect();
    let mut s = String::new();
    {
        let h = 140 + 22 * markers.len() as u32;
        let w = 260 + 70 * cameras.len() as u32;
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        root.draw(&Text::new(
            "median reprojection error (px) per camera and marker",
            (10, 10),
            (FONT, 16),
        ))
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let vmax = 30.0;
        for (c, cam) in cameras.iter().enumerate() {
            let x = 150 + 70 * c as i32;
            root.draw(&Text::new(cam.clone(), (x + 10, 40), (FONT, 13)))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            for (l, m) in markers.iter().enumerate() {
                let y = 60 + 22 * l as i32;
                if c == 0 {
                    root.draw(&Text::new(m.to_string(), (10, y + 4), (FONT, 12)))
                        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
                }
                let (color, label) = match meds[c][l] {
                    Some(v) => {
                        let t = (v / vmax).clamp(0.0, 1.0);
                        (
                            RGBColor((255.0 * t) as u8, (200.0 * (1.0 - t)) as u8, 60),
                            format!("{v:.1}"),
                        )
                    }
                    None => (RGBColor(220, 220, 220), "–".into()),
                };
                root.draw(&Rectangle::new([(x, y), (x + 66, y + 20)], color.filled()))
                    .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
                root.draw(&Text::new(
                    label,
                    (x + 18, y + 4),
                    (FONT, 12).into_font().color(&WHITE),
                ))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            }
        }
        root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(s)
}

/// Top (x–y) and side (x–z) views of every marker's trajectory.
pub fn trajectory_svg(markers: &[&str], pos: &[Vec<Option<[f64; 3]>>]) -> Result<String> {
    let pts: Vec<[f64; 3]> = pos
        .iter()
        .flatten()
        .flatten()
        .copied()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    if pts.is_empty() {
        bail!("no finite marker positions to plot");
    }
    let range = |k: usize| {
        let lo = pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.05 * (hi - lo).max(0.1);
        (lo - pad)..(hi + pad)
    };
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 800)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let (top, side) = root.split_vertically(480);
        for (area, (a, b), title) in [
            (top, (0usize, 1usize), "top view (x–y, m)"),
            (side, (0, 2), "side view (x–z, m)"),
        ] {
            let mut chart = ChartBuilder::on(&area)
                .caption(title, (FONT, 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(45)
                .build_cartesian_2d(range(a), range(b))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            chart
                .configure_mesh()
                .draw()
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            for (l, name) in markers.iter().enumerate() {
                let color = Palette99::pick(l).to_rgba();
                let series: Vec<(f64, f64)> = pos
                    .iter()
                    .filter_map(|row| row[l])
                    .map(|p| (p[a], p[b]))
                    .collect();
                let s = chart
                    .draw_series(LineSeries::new(series, color.stroke_width(1)))
                    .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
                if a == 0 && b == 1 {
                    s.label(name.to_string())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
                }
            }
            if b == 1 {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font((FONT, 10))
                    .draw()
                    .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            }
        }
        root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(s)
}
