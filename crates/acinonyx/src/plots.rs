//! The SVG charts of an output folder: the reprojection heat map (median error per camera × marker, with
//! its colour scale) and the top and side views of every marker's path (axes fitted to the bulk of the
//! points, so a few far-off triangulations do not squash the rest).

use acinonyx_plot::FONT;
use anyhow::{bail, Result};
use plotters::prelude::*;

/// Heat map of the median reprojection error per camera × marker, plus each camera's median.
pub fn reprojection_svg(
    cameras: &[String],
    markers: &[String],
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
        let h = 160 + 22 * (markers.len() as u32).max(6);
        let w = 330 + 70 * cameras.len() as u32;
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        root.draw(&Text::new(
            "median reprojection error (px) per camera and marker",
            (10, 10),
            (FONT, 16),
        ))
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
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
                    Some(v) => (heat(v / VMAX), format!("{v:.1}")),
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
        // The colour scale: 0 px to VMAX px and beyond, beside the grid.
        let bx = 160 + 70 * cameras.len() as i32;
        root.draw(&Text::new("px", (bx, 40), (FONT, 13)))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let steps = 30;
        let bar_h = (22 * markers.len() as i32).max(120);
        for k in 0..steps {
            let y0 = 60 + bar_h * k / steps;
            let y1 = 60 + bar_h * (k + 1) / steps;
            let t = 1.0 - (k as f64 + 0.5) / steps as f64;
            root.draw(&Rectangle::new([(bx, y0), (bx + 18, y1)], heat(t).filled()))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        }
        for (frac, text) in [
            (0.0, format!("≥ {VMAX:.0}")),
            (0.5, format!("{:.0}", VMAX / 2.0)),
            (1.0, "0".to_string()),
        ] {
            let y = 60 + (bar_h as f64 * frac) as i32;
            root.draw(&Text::new(text, (bx + 24, y - 6), (FONT, 12)))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        }
        root.draw(&Text::new(
            "grey: no observation",
            (10, 70 + 22 * markers.len() as i32),
            (FONT, 12),
        ))
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(s)
}

/// Errors at or above this many pixels get the scale's last colour.
const VMAX: f64 = 30.0;

/// The heat map's colour for `t` = error / [`VMAX`] (green → red, clamped).
fn heat(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    RGBColor((255.0 * t) as u8, (200.0 * (1.0 - t)) as u8, 60)
}

/// Axis range of coordinate `k` that holds the bulk of the points: the 2nd to 98th percentile widened
/// by half its width on each side (at least 0.5 m), clipped to the full extent. Points outside (far-off
/// outliers of a triangulation) are drawn clipped at the border.
fn robust_range(pts: &[[f64; 3]], k: usize) -> std::ops::Range<f64> {
    let mut v: Vec<f64> = pts.iter().map(|p| p[k]).collect();
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    let (lo, hi) = (at(0.02), at(0.98));
    let w = (hi - lo).max(0.5);
    let (lo, hi) = ((lo - 0.5 * w).max(v[0]), (hi + 0.5 * w).min(v[v.len() - 1]));
    let pad = 0.05 * (hi - lo).max(0.1);
    (lo - pad)..(hi + pad)
}

/// Top (x–y) and side (x–z) views of every marker's trajectory.
pub fn trajectory_svg(markers: &[String], pos: &[Vec<Option<[f64; 3]>>]) -> Result<String> {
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
    let range = |k: usize| robust_range(&pts, k);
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
            let (ra, rb) = (range(a), range(b));
            for (l, name) in markers.iter().enumerate() {
                let color = Palette99::pick(l).to_rgba();
                // The path in pieces: a missing frame or a point outside the axes breaks the line.
                let mut pieces: Vec<Vec<(f64, f64)>> = vec![vec![]];
                for row in pos {
                    match row[l].map(|p| (p[a], p[b])) {
                        Some((x, y)) if ra.contains(&x) && rb.contains(&y) => {
                            pieces.last_mut().expect("one piece").push((x, y))
                        }
                        _ if pieces.last().is_some_and(|v| !v.is_empty()) => pieces.push(vec![]),
                        _ => {}
                    }
                }
                let mut labelled = false;
                for piece in pieces.into_iter().filter(|v| !v.is_empty()) {
                    let s = chart
                        .draw_series(LineSeries::new(piece, color.stroke_width(1)))
                        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
                    if a == 0 && b == 1 && !labelled {
                        labelled = true;
                        s.label(name.to_string()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 15, y)], color)
                        });
                    }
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

/// Ground reaction forces: one panel per foot with Fx, Fy, Fz (N) over the frames, stance shaded.
pub fn grf_svg(k: &crate::physics::Kinetics) -> Result<String> {
    let nf = k.feet.len();
    if k.frames.is_empty() || nf == 0 {
        bail!("no frames with forces to plot");
    }
    let (f0, f1) = (
        k.frames[0] as f64 - 0.5,
        *k.frames.last().expect("non-empty") as f64 + 0.5,
    );
    let fmax = k
        .grf
        .iter()
        .flatten()
        .flatten()
        .fold(1.0f64, |m, v| m.max(v.abs()))
        * 1.05;
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 220 * nf as u32)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        for (ft, area) in root.split_evenly((nf, 1)).into_iter().enumerate() {
            let mut chart = ChartBuilder::on(&area)
                .caption(
                    format!(
                        "{}: ground reaction force (N, world; stance shaded)",
                        k.feet[ft]
                    ),
                    (FONT, 14),
                )
                .margin(8)
                .x_label_area_size(25)
                .y_label_area_size(50)
                .build_cartesian_2d(f0..f1, -fmax..fmax)
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            chart
                .configure_mesh()
                .draw()
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            let shade = RGBColor(200, 220, 255).mix(0.6).filled();
            chart
                .draw_series(k.frames.iter().zip(&k.stance).filter(|(_, st)| st[ft]).map(
                    |(f, _)| {
                        Rectangle::new([(*f as f64 - 0.5, -fmax), (*f as f64 + 0.5, fmax)], shade)
                    },
                ))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            for (c, (name, color)) in [("Fx", RED), ("Fy", GREEN), ("Fz", BLUE)]
                .into_iter()
                .enumerate()
            {
                chart
                    .draw_series(LineSeries::new(
                        k.frames
                            .iter()
                            .zip(&k.grf)
                            .map(|(f, g)| (*f as f64, g[ft][c])),
                        color.stroke_width(2),
                    ))
                    .map_err(|e| anyhow::anyhow!("plot: {e}"))?
                    .label(name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font((FONT, 10))
                .draw()
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        }
        root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(s)
}

/// Joint torques (N·m) over the frames, one line per motor axis.
pub fn torques_svg(k: &crate::physics::Kinetics) -> Result<String> {
    if k.frames.is_empty() || k.torque_names.is_empty() {
        bail!("no torques to plot");
    }
    let (f0, f1) = (
        k.frames[0] as f64 - 0.5,
        *k.frames.last().expect("non-empty") as f64 + 0.5,
    );
    let tmax = k
        .torques
        .iter()
        .flatten()
        .fold(1.0f64, |m, v| m.max(v.abs()))
        * 1.05;
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 600)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("joint torques (N·m)", (FONT, 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .right_y_label_area_size(10)
            .build_cartesian_2d(f0..f1, -tmax..tmax)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        chart
            .configure_mesh()
            .draw()
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        for (j, name) in k.torque_names.iter().enumerate() {
            let color = Palette99::pick(j).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    k.frames
                        .iter()
                        .zip(&k.torques)
                        .map(|(f, t)| (*f as f64, t[j])),
                    color.stroke_width(1),
                ))
                .map_err(|e| anyhow::anyhow!("plot: {e}"))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 9))
            .draw()
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_hold_the_bulk_not_the_outliers() {
        let mut pts: Vec<[f64; 3]> = (0..200).map(|i| [i as f64 * 0.05, 1.0, 0.5]).collect();
        pts.push([5000.0, -3000.0, 900.0]);
        let r = robust_range(&pts, 0);
        assert!(r.start < 0.0 && r.end > 9.95 && r.end < 20.0, "{r:?}");
        let r = robust_range(&pts, 2);
        assert!(r.end < 2.0, "{r:?}");
    }
}
