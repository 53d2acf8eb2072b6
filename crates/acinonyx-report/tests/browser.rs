//! The report page in a real browser (headless Chromium): rendered at a given frame and view, its
//! screenshot is not blank, the skeleton's markers lie where the projection of their known 3-D
//! positions puts them (computed here, independently of the page), and the page logged no error.
//!
//! Needs Chromium (`/usr/bin/chromium`, or `$ACINONYX_CHROMIUM`): run by `.ci/browser-test.sh`, which
//! says when it is missing and skips this test. Run directly (`-- --ignored`) without Chromium, the test
//! fails, unless `ACINONYX_NO_BROWSER=1` says to skip it (it then prints so).

use acinonyx_camera::{Camera, Distortion, Extrinsics, Intrinsics, Pose};
use acinonyx_report::{render, Observation, Results, Scene};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const MARKER_RGB: [u8; 3] = [0xff, 0x33, 0x55];
const BG_RGB: [u8; 3] = [0x1b, 0x1e, 0x25];
const FRAMES: std::ops::Range<i64> = 100..120;
const NM: usize = 5;

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ACINONYX_CHROMIUM") {
        return Some(p.into());
    }
    [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ]
    .iter()
    .map(PathBuf::from)
    .find(|p| p.is_file())
}

/// A chain of five markers at 0.5 m height, moving 5 cm per frame along x and swaying in y.
fn position(frame: i64, m: usize) -> [f64; 3] {
    let k = (frame - FRAMES.start) as f64;
    [
        0.05 * k + 0.25 * m as f64,
        0.1 * (0.3 * k + m as f64).sin(),
        0.4 + 0.05 * m as f64,
    ]
}

/// A pinhole camera at `centre` looking along +y (image x = world x, image y = −world z).
fn camera(name: &str, centre: [f64; 3]) -> Camera {
    let r = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
    let t = std::array::from_fn(|i| -(0..3).map(|k| r[i][k] * centre[k]).sum::<f64>());
    Camera {
        name: name.into(),
        resolution: [800, 600],
        intrinsics: Intrinsics {
            fx: 700.0,
            fy: 700.0,
            cx: 400.0,
            cy: 300.0,
        },
        distortion: Distortion::None,
        pose: Pose::Fixed(Extrinsics::new(r, t)),
    }
}

fn results() -> Results {
    let frames: Vec<i64> = FRAMES.collect();
    let markers: Vec<String> = (0..NM).map(|m| format!("m{m}")).collect();
    let positions = frames
        .iter()
        .map(|&f| (0..NM).map(|m| Some(position(f, m))).collect())
        .collect();
    let cameras = vec![
        camera("cam1", [0.7, -4.0, 0.5]),
        camera("cam2", [3.0, -6.0, 1.5]),
    ];
    let observations = frames
        .iter()
        .flat_map(|&f| {
            (0..NM).map(move |m| Observation {
                frame: f,
                camera: 0,
                marker: m,
                likelihood: Some(0.9),
                error_px: 0.5 * m as f64,
            })
        })
        .collect();
    Results {
        name: "browser-test".into(),
        fps: Some(100.0),
        uncertainty: vec![vec![Some([1e-4, 0.0, 0.0, 1e-4, 0.0, 1e-4]); NM]; frames.len()],
        frames,
        markers: markers.clone(),
        positions,
        cameras: vec!["cam1".into(), "cam2".into()],
        observations: Some(observations),
        scene: Some(Scene {
            cameras,
            markers,
            links: (1..NM).map(|m| [m - 1, m]).collect(),
            ground_z: 0.0,
        }),
        summary: json!({"method": "fte", "trial": "/x/browser-test", "fps": 100.0, "iterations": 7,
            "final_cost_per_term": {"measurement": 2.0, "motion": 1.0}, "reprojection_px": {"median": 1.0}}),
        torques: Some(Ok(acinonyx_report::Table {
            columns: vec!["hip".into()],
            frames: FRAMES.collect(),
            values: FRAMES.map(|f| vec![Some(f as f64 * 0.1)]).collect(),
        })),
        grf: None,
    }
}

/// Run Chromium headless on `url` with `extra` arguments; returns (stdout, stderr).
fn run_chromium(bin: &Path, url: &str, extra: &[String]) -> (String, String) {
    let profile = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(bin);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
        "--window-size=900,800",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()))
    .args(extra)
    .arg(url)
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("chromium starts");
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("chromium did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = child.wait_with_output().unwrap();
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The JSON in the dumped DOM's `<div id="status">`.
fn status(dom: &str) -> Value {
    let start =
        dom.find("<div id=\"status\">").expect("#status in the DOM") + "<div id=\"status\">".len();
    let end = start + dom[start..].find("</div>").unwrap();
    let text = dom[start..end]
        .replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("#status is not JSON ({e}): {text}"))
}

struct Image {
    w: usize,
    h: usize,
    rgba: Vec<u8>,
}

impl Image {
    fn read(p: &Path) -> Image {
        let dec = png::Decoder::new(std::fs::File::open(p).unwrap());
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        let ch = match info.color_type {
            png::ColorType::Rgba => 4,
            png::ColorType::Rgb => 3,
            c => panic!("unexpected PNG colour type {c:?}"),
        };
        let rgba = buf[..info.width as usize * info.height as usize * ch]
            .chunks(ch)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        Image {
            w: info.width as usize,
            h: info.height as usize,
            rgba,
        }
    }
    fn px(&self, x: i64, y: i64) -> Option<[u8; 3]> {
        (x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h).then(|| {
            let i = 4 * (y as usize * self.w + x as usize);
            [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2]]
        })
    }
    /// Whether a pixel within `r` of (x, y) has colour `c` (±12 per channel).
    fn has_near(&self, x: f64, y: f64, r: i64, c: [u8; 3]) -> bool {
        let (x, y) = (x.round() as i64, y.round() as i64);
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                self.px(x + dx, y + dy)
                    .is_some_and(|p| (0..3).all(|k| (p[k] as i32 - c[k] as i32).abs() <= 12))
            })
        })
    }
}

fn project(p: &[[f64; 4]; 3], x: [f64; 3]) -> [f64; 2] {
    let h: Vec<f64> = (0..3)
        .map(|i| p[i][0] * x[0] + p[i][1] * x[1] + p[i][2] * x[2] + p[i][3])
        .collect();
    [h[0] / h[2], h[1] / h[2]]
}

/// The orbit view's projection as the page documents it: eye at target + dist·(cos el cos az, cos el
/// sin az, sin el), looking at the target, z up; focal length (H/2)/tan(fov/2), principal point at the
/// canvas centre.
fn orbit_matrix(
    az: f64,
    el: f64,
    dist: f64,
    target: [f64; 3],
    fov: f64,
    w: f64,
    h: f64,
) -> [[f64; 4]; 3] {
    let (a, e) = (az.to_radians(), el.to_radians());
    let eye = [
        target[0] + dist * e.cos() * a.cos(),
        target[1] + dist * e.cos() * a.sin(),
        target[2] + dist * e.sin(),
    ];
    let n = |v: [f64; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / l)
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let z = n([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
    let x = n(cross(z, [0.0, 0.0, 1.0]));
    let y = cross(z, x);
    let r = [x, y, z];
    let f = (h / 2.0) / (fov.to_radians() / 2.0).tan();
    let k = [[f, 0.0, w / 2.0], [0.0, f, h / 2.0], [0.0, 0.0, 1.0]];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            (0..3)
                .map(|m| {
                    k[i][m]
                        * if j < 3 {
                            r[m][j]
                        } else {
                            -(0..3).map(|q| r[m][q] * eye[q]).sum::<f64>()
                        }
                })
                .sum()
        })
    })
}

/// Render `hash`, check the status and the screenshot; `expected(frame)` is the projection (canvas px)
/// the test computes itself. Returns the page's P.
fn check_view(
    bin: &Path,
    page: &Path,
    hash: &str,
    frame: i64,
    expected: &dyn Fn([f64; 3]) -> [f64; 2],
) {
    let url = format!("file://{}#{hash}", page.display());
    let (dom, stderr) = run_chromium(bin, &url, &["--dump-dom".into()]);
    let st = status(&dom);
    assert_eq!(st["ok"], true, "{hash}: the page reported errors: {st}");
    assert_eq!(st["errors"], json!([]), "{hash}");
    assert_eq!(st["frame"], frame, "{hash}");
    for l in stderr.lines() {
        assert!(
            !(l.contains("Uncaught") || (l.contains("CONSOLE") && l.contains("rror"))),
            "{hash}: console error: {l}"
        );
    }
    let (left, top) = (
        st["canvas"]["left"].as_f64().unwrap(),
        st["canvas"]["top"].as_f64().unwrap(),
    );

    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let (_, stderr) = run_chromium(bin, &url, &[format!("--screenshot={}", shot.display())]);
    assert!(
        shot.is_file(),
        "{hash}: no screenshot; chromium said:\n{stderr}"
    );
    let img = Image::read(&shot);
    // Not blank: many pixels differ from the canvas background and from white, in several colours.
    let mut colours = std::collections::HashSet::new();
    let mut drawn = 0;
    for y in 0..img.h as i64 {
        for x in 0..img.w as i64 {
            let p = img.px(x, y).unwrap();
            colours.insert(p);
            if p != BG_RGB && p != [255, 255, 255] {
                drawn += 1;
            }
        }
    }
    assert!(
        colours.len() > 50 && drawn > img.w * img.h / 4,
        "{hash}: screenshot looks blank ({} colours, {drawn} drawn pixels)",
        colours.len()
    );
    // The markers of `frame` lie where their projection is; those of another frame (≥ 0.25 m away) are not drawn.
    for m in 0..NM {
        let e = expected(position(frame, m));
        assert!(
            img.has_near(left + e[0], top + e[1], 2, MARKER_RGB),
            "{hash}: marker m{m} not at its projection ({:.1}, {:.1})",
            left + e[0],
            top + e[1]
        );
        let other = expected(position(
            if frame < 110 { frame + 10 } else { frame - 10 },
            m,
        ));
        let away = ((other[0] - e[0]).powi(2) + (other[1] - e[1]).powi(2)).sqrt();
        assert!(away > 20.0, "test set-up: frames too close in the image");
        assert!(
            !img.has_near(left + other[0], top + other[1], 1, MARKER_RGB)
                || (0..NM).any(|k| {
                    let q = expected(position(frame, k));
                    ((q[0] - other[0]).powi(2) + (q[1] - other[1]).powi(2)).sqrt() < 8.0
                }),
            "{hash}: a marker is drawn where another frame's m{m} would be"
        );
    }
}

#[test]
#[ignore = "needs headless Chromium; run by .ci/browser-test.sh"]
fn the_report_shows_the_skeleton_where_the_known_positions_project() {
    let Some(bin) = chromium() else {
        if std::env::var_os("ACINONYX_NO_BROWSER").is_some() {
            println!("SKIPPED: no Chromium found (ACINONYX_NO_BROWSER is set)");
            return;
        }
        panic!("no Chromium found (/usr/bin/chromium or $ACINONYX_CHROMIUM): install it (apt-get install -y chromium), or set ACINONYX_NO_BROWSER=1 to skip");
    };
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("report.html");
    let html = render(&results());
    assert!(
        !html.contains("http://") && !html.contains("https://") && !html.contains(" src="),
        "the page must load nothing"
    );
    std::fs::write(&page, &html).unwrap();

    // Through cam1's pinhole: the canvas is the camera's image (800 × 600 at scale 1).
    let cam = camera("cam1", [0.7, -4.0, 0.5]);
    let Pose::Fixed(ext) = cam.pose else {
        unreachable!()
    };
    let through_cam1 = |x: [f64; 3]| cam.project(&ext, x).unwrap();
    check_view(
        &bin,
        &page,
        "frame=105&view=cam:cam1&trails=0&ellipsoids=0&cameras=0&w=800&h=600",
        105,
        &through_cam1,
    );
    check_view(
        &bin,
        &page,
        "frame=115&view=cam:cam1&w=800&h=600",
        115,
        &through_cam1,
    );

    // The orbit view, from the parameters in the URL.
    let p = orbit_matrix(-70.0, 25.0, 4.0, [0.7, 0.0, 0.4], 45.0, 640.0, 400.0);
    check_view(
        &bin,
        &page,
        "frame=110&view=orbit&az=-70&el=25&dist=4&target=0.7,0,0.4&fov=45&w=640&h=400&trails=0",
        110,
        &|x| project(&p, x),
    );

    // A frame the reconstruction does not have is an error the page reports.
    let (dom, _) = run_chromium(
        &bin,
        &format!("file://{}#frame=99999", page.display()),
        &["--dump-dom".into()],
    );
    let st = status(&dom);
    assert_eq!(st["ok"], false, "{st}");
    assert!(
        st["errors"][0].as_str().unwrap().contains("frame 99999"),
        "{st}"
    );
}
