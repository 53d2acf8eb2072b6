//! [`render`]: the report page, one self-contained HTML file (style, script and data inlined).

use crate::results::{Results, Table};
use serde_json::{json, Value};

const CSS: &str = include_str!("../assets/report.css");
const JS: &str = include_str!("../assets/report.js");

/// Collects every error the page raises (uncaught exceptions, rejected promises, `console.error`) into
/// `#status` before the main script runs, so a failure there is reported too.
const ERROR_HOOK: &str = r#"window.__acinonyxErrors=[];(function(){var E=window.__acinonyxErrors;function put(m){E.push(String(m));var s=document.getElementById("status");if(s&&!/"P"/.test(s.textContent))s.textContent=JSON.stringify({ok:false,errors:E});}
window.addEventListener("error",function(e){put((e.message||"error")+(e.lineno?" (line "+e.lineno+")":""));});
window.addEventListener("unhandledrejection",function(e){put("unhandled rejection: "+e.reason);});
var ce=console.error;console.error=function(){put(Array.prototype.join.call(arguments," "));ce.apply(console,arguments);};})();"#;

const BODY: &str = r#"<h1 id="title">acinonyx report</h1>
<div id="view"><canvas id="c3d" width="960" height="540"></canvas>
<div id="bar"><button id="play">▶ play</button><input id="scrub" type="range" min="0" value="0" step="1"><span id="frame"></span>
<select id="viewsel" title="view"></select>
<label><input type="checkbox" id="cb_trails">trails</label>
<label><input type="checkbox" id="cb_ellipsoids">uncertainty (2σ)</label>
<label><input type="checkbox" id="cb_cameras">cameras</label>
<span class="note">drag: orbit · wheel: zoom · space: play · ←/→: frame</span></div></div>
<main>
<section><h2>Run</h2><div id="summary"></div></section>
<section><h2>Reprojection error per camera × marker <select id="heatmode"><option value="all">median, all frames</option><option value="frame">this frame</option></select></h2><div id="heat"></div></section>
<section><h2>Cost per term (final)</h2><div id="terms"></div></section>
<section id="torques"><h2>Joint torques (torques.csv)</h2></section>
<section id="grf"><h2>Ground reaction forces (grf.csv)</h2></section>
</main>
<div id="status"></div>"#;

/// Round to `d` decimals (the page needs no more: 0.1 mm, 0.1 px).
fn round(v: f64, d: i32) -> f64 {
    let s = 10f64.powi(d);
    (v * s).round() / s
}

/// Round to three significant digits.
fn sig3(v: f64) -> f64 {
    format!("{v:.2e}").parse().unwrap_or(v)
}

fn table_json(t: &Option<std::result::Result<Table, String>>) -> Value {
    match t {
        None => Value::Null,
        Some(Err(e)) => json!({ "error": e }),
        Some(Ok(t)) => json!({
            "columns": t.columns,
            "frames": t.frames,
            "values": t.values.iter().map(|r| r.iter().map(|v| v.map(sig3)).collect::<Vec<_>>()).collect::<Vec<_>>(),
        }),
    }
}

/// The data the page's script reads (`<script id="data">`).
pub fn page_data(r: &Results) -> Value {
    let nm = r.markers.len();
    let mut pos = Vec::with_capacity(r.frames.len() * nm * 3);
    for row in &r.positions {
        for p in row {
            match p {
                Some(p) => pos.extend(p.iter().map(|&v| json!(round(v, 4)))),
                None => pos.extend([Value::Null, Value::Null, Value::Null]),
            }
        }
    }
    let cov = (!r.uncertainty.is_empty() && r.uncertainty.iter().flatten().any(Option::is_some))
        .then(|| {
            let mut c = Vec::with_capacity(r.frames.len() * nm * 6);
            for row in &r.uncertainty {
                for v in row {
                    match v {
                        Some(v) => c.extend(v.iter().map(|&x| json!(sig3(x)))),
                        None => c.extend(std::iter::repeat_n(Value::Null, 6)),
                    }
                }
            }
            c
        });
    let err = r.observations.as_ref().map(|obs| {
        let nc = r.cameras.len();
        let mut d = vec![Value::Null; r.frames.len() * nc * nm];
        for o in obs {
            if let Ok(fi) = r.frames.binary_search(&o.frame) {
                d[(fi * nc + o.camera) * nm + o.marker] = json!(round(o.error_px, 1));
            }
        }
        json!({ "cameras": r.cameras, "data": d })
    });
    let (cameras, links, ground_z) = match &r.scene {
        Some(s) => (
            s.cameras.iter().map(camera_json).collect::<Vec<_>>(),
            // The scene's links name markers by the scene's order; map them to positions.csv's order.
            s.links
                .iter()
                .filter_map(|[a, b]| {
                    let i = r.markers.iter().position(|m| *m == s.markers[*a])?;
                    let j = r.markers.iter().position(|m| *m == s.markers[*b])?;
                    Some([i, j])
                })
                .collect::<Vec<_>>(),
            s.ground_z,
        ),
        None => (vec![], vec![], 0.0),
    };
    json!({
        "name": r.name,
        "fps": r.fps,
        "frames": r.frames,
        "markers": r.markers,
        "links": links,
        "pos": pos,
        "cov": cov,
        "ground_z": ground_z,
        "cameras": cameras,
        "err": err,
        "terms": r.summary.get("final_cost_per_term").cloned().unwrap_or(Value::Null),
        "torques": table_json(&r.torques),
        "grf": table_json(&r.grf),
        "summary": r.summary,
    })
}

fn camera_json(c: &acinonyx_camera::Camera) -> Value {
    use acinonyx_camera::Pose;
    let ext = |e: &acinonyx_camera::Extrinsics| {
        (
            e.r.iter().flatten().copied().collect::<Vec<f64>>(),
            e.t.to_vec(),
        )
    };
    let (frames, poses): (Value, Vec<_>) = match &c.pose {
        Pose::Fixed(e) => (Value::Null, vec![ext(e)]),
        Pose::PerFrame { frames, extrinsics } => {
            (json!(frames), extrinsics.iter().map(ext).collect())
        }
    };
    let i = &c.intrinsics;
    json!({
        "name": c.name, "w": c.resolution[0], "h": c.resolution[1],
        "fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy,
        "frames": frames,
        "R": poses.iter().map(|p| &p.0).collect::<Vec<_>>(),
        "t": poses.iter().map(|p| &p.1).collect::<Vec<_>>(),
    })
}

/// JSON inside `<script>`: `</` would end the element early, so it is written `<\/` (the same string).
fn script_safe(json: &str) -> String {
    json.replace("</", "<\\/")
}

/// Escape text for HTML.
pub(crate) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The report page of `results`: one HTML file with every style, script and datum inlined. It loads
/// nothing from anywhere (no network, no other file).
pub fn render(results: &Results) -> String {
    let data = script_safe(&page_data(results).to_string());
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">\n\
         <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data:\">\n\
         <title>acinonyx — {title}</title>\n<style>{CSS}</style>\n<script>{ERROR_HOOK}</script></head><body>\n{BODY}\n\
         <script id=\"data\" type=\"application/json\">{data}</script>\n<script>{JS}</script>\n</body></html>\n",
        title = escape(&results.name),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_in_the_page_cannot_end_its_script_element() {
        let s = script_safe(&json!({"trial": "a</script><script>alert(1)"}).to_string());
        assert!(!s.contains("</"));
        let back: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back["trial"], "a</script><script>alert(1)");
    }

    #[test]
    fn rounding_keeps_what_the_page_needs() {
        assert_eq!(round(1.234_56, 4), 1.2346);
        assert_eq!(sig3(1.234_56e-5), 1.23e-5);
        assert!(json!(sig3(1.234_56e-5)).to_string().len() <= 9);
    }
}
