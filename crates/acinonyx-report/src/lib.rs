//! # acinonyx-report
//!
//! A reconstruction's results as one self-contained HTML page, `report.html`: the animated skeleton in
//! 3-D (orbit, zoom, play, scrub; ground grid; the cameras where they stand, moving ones per frame),
//! per-marker trails, uncertainty ellipsoids, the reprojection error per camera × marker, the cost per
//! term, torques and ground reaction forces when present, and the run's summary. Every script and style
//! is inlined and the data is embedded as JSON: the page works offline, from a file, with no network.
//!
//! * [`Results`] is what the page shows, built in memory by the library facade after a run, or read back
//!   from an output folder ([`Results::read_folder`]) to redo the page (`acinonyx report OUT_DIR`).
//! * [`render`] turns it into the page; [`write_index`] writes the table linking many trials' pages.
//! * [`Scene`] (`scene.json` in an output folder) keeps what the page needs of the trial: the cameras as
//!   used and the skeleton's stick figure.
//!
//! The page's URL hash fixes what it shows, so a screenshot is deterministic:
//! `report.html#frame=120&view=cam:cam1&trails=0` (frame = video frame number; view = `orbit` with
//! `az`, `el` in degrees and `dist` in metres, or `cam:<name>` to look through a camera's pinhole). After
//! drawing, the element `#status` holds JSON: `ok`, `errors`, the frame, the canvas size and the 3 × 4
//! matrix `P` that maps world points (m) to canvas pixels.

pub mod cli;
pub mod html;
pub mod index;
pub mod results;
pub mod scene;

pub use cli::{run_report, write_report, ReportArgs};
pub use html::render;
pub use index::{write_index, IndexRow};
pub use results::{observations_csv, parse_table, read_table, Observation, Results, Table};
pub use scene::{skeleton_links, Scene};
