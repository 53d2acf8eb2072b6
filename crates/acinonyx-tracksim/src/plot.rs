//! PNG plots: horizontal-position histogram (rotating vs static) and angle/estimate/current traces.
//!
//! Text needs a TrueType font ([`acinonyx_plot::font_available`]); without one the plots are drawn
//! without text (axes, bars and lines only).

use crate::metrics::{Summary, BINS};
use crate::sim::TraceRow;
use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use std::path::Path;

use acinonyx_plot::{font_available, FONT};

/// A trace line: legend name, colour, value accessor.
type Line = (&'static str, RGBColor, fn(&TraceRow) -> f64);

fn err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("drawing {}: {e:?}", path.display())
}

/// Histogram of the subject's horizontal image position in 10 bins, rotating vs static.
pub fn histogram_png(path: &Path, s: &Summary) -> Result<()> {
    let text = font_available();
    let e = err(path);
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let ymax = s
        .histogram_rotating
        .iter()
        .chain(s.histogram_static.iter())
        .copied()
        .max()
        .unwrap_or(1)
        .max(1) as f64
        * 1.1;
    let mut b = ChartBuilder::on(&root);
    b.margin(15);
    if text {
        b.caption(
            format!(
                "{} / {}: subject x position (rotating {} vs static {} frames)",
                s.scenario, s.controller, s.frames_in_view_rotating, s.frames_in_view_static
            ),
            (FONT, 18),
        )
        .x_label_area_size(40)
        .y_label_area_size(50);
    }
    let mut chart = b
        .build_cartesian_2d(0f64..1280f64, 0f64..ymax)
        .map_err(&e)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("c_x (px)")
            .y_desc("frames")
            .label_style((FONT, 14));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(&e)?;
    let bw = 1280.0 / BINS as f64;
    for (hist, color, off) in [
        (&s.histogram_rotating, BLUE, 0.05),
        (&s.histogram_static, RED, 0.5),
    ] {
        let series = chart
            .draw_series(hist.iter().enumerate().map(|(i, &n)| {
                let x0 = i as f64 * bw + off * bw;
                Rectangle::new(
                    [(x0, 0.0), (x0 + 0.45 * bw, n as f64)],
                    color.mix(0.7).filled(),
                )
            }))
            .map_err(&e)?;
        if text {
            let label = if off < 0.1 { "rotating" } else { "static" };
            series.label(label).legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled())
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}

/// Angles (true θ, true φ, φ̂, reference; degrees) and current (A) against time.
pub fn traces_png(path: &Path, s: &Summary, trace: &[TraceRow]) -> Result<()> {
    let text = font_available();
    let e = err(path);
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (top, bottom) = root.split_vertically(450);
    let t1 = trace.last().map_or(1.0, |r| r.t).max(1e-3);
    let deg = |v: f64| v.to_degrees();
    let amax = trace
        .iter()
        .flat_map(|r| [r.theta, r.phi, r.phi_hat, r.reference])
        .map(|v| deg(v).abs())
        .fold(10.0, f64::max)
        .min(120.0)
        * 1.05;
    let mut b = ChartBuilder::on(&top);
    b.margin(12);
    if text {
        b.caption(
            format!(
                "{} / {} (b = {} rad/s²/A, latency {} ms, miss {})",
                s.scenario, s.controller, s.plant_gain, s.latency_ms, s.miss_rate
            ),
            (FONT, 18),
        )
        .x_label_area_size(30)
        .y_label_area_size(50);
    }
    let mut chart = b.build_cartesian_2d(0f64..t1, -amax..amax).map_err(&e)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.y_desc("angle (deg)").label_style((FONT, 13));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(&e)?;
    let lines: [Line; 4] = [
        ("θ camera", BLUE, |r| r.theta),
        ("φ subject", BLACK, |r| r.phi),
        ("φ̂ estimate", RED, |r| r.phi_hat),
        ("reference", GREEN, |r| r.reference),
    ];
    for (name, color, get) in lines {
        let series = chart
            .draw_series(LineSeries::new(
                trace.iter().map(|r| (r.t, deg(get(r)).clamp(-amax, amax))),
                color.stroke_width(2),
            ))
            .map_err(&e)?;
        if text {
            series
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
        }
    }
    if text {
        chart
            .configure_series_labels()
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(&e)?;
    }
    let mut b = ChartBuilder::on(&bottom);
    b.margin(12);
    if text {
        b.x_label_area_size(35).y_label_area_size(50);
    }
    let mut chart = b
        .build_cartesian_2d(0f64..t1, -1.6f64..1.6f64)
        .map_err(&e)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("t (s)")
            .y_desc("current (A)")
            .label_style((FONT, 13));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(&e)?;
    chart
        .draw_series(LineSeries::new(
            trace.iter().map(|r| (r.t, r.current)),
            MAGENTA.stroke_width(2),
        ))
        .map_err(&e)?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
