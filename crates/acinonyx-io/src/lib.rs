//! Readers for the inputs of the acinonyx FTE engine: 2D detections (DeepLabCut CSV/HDF5 and a long CSV),
//! AcinoSet scene calibrations, trial metadata and whole trial folders.
//!
//! The crate returns plain data (`f64` arrays, names, frame numbers); of the other acinonyx crates it uses only
//! `acinonyx-text` and `acinonyx-camera`'s Rodrigues conversion (calibration.toml stores rotations as
//! rotation vectors); conversion into camera models and skeletons happens downstream. Every reader validates its input and reports
//! problems as an [`IoError`] naming the file and the line, column, JSON field or HDF5 object concerned. No
//! reader panics on malformed input, and no NaN leaves the crate: missing detections are `None`.
//!
//! # Accepted formats
//!
//! **DeepLabCut CSV** ([`read_dlc_csv`]): header rows `scorer,…` / `bodyparts,…` / `coords,…` (multi-animal
//! files add `individuals,…` after `scorer`), then one row per video frame: `<frame>,x,y,likelihood,…`.
//! Columns are mapped by body-part name, in any order; each body part needs `x` and `y`, `likelihood` is
//! optional. Empty or `NaN` cells mean "not detected"; x and y must be both present or both missing. The
//! frame column must be an integer. Multi-animal files are accepted when they hold one animal individual
//! (plus the `single` unique body parts); several individuals are an error.
//!
//! **DeepLabCut HDF5** ([`read_dlc_h5`]): pandas/PyTables `to_hdf(key="df_with_missing", format="table")`:
//! group `/df_with_missing` (or the file's only group) with `pandas_type = frame_table`, dataset `table` of
//! compound rows `(index: i64, values_block_0: f64[n])`; the column labels
//! `(scorer, [individual,] bodypart, coord)` come from the group attribute `non_index_axes`, a protocol-0
//! pickle (any protocol). The pandas "fixed" format (`pandas_type = frame`: `axis1` index, `block0_values`,
//! MultiIndex `block0_items_level<i>` / `block0_items_label<i>`) is read too. NaN means "not detected";
//! a file shorter than its superblock's end-of-file address is reported as truncated.
//!
//! **SLEAP analysis HDF5** ([`read_sleap_h5`]): `tracks` (SLEAP's layout track × xy × node × frame, or the
//! axes a dataset's JSON `dims` attribute names), `node_names` (matched to markers by name as DeepLabCut's body
//! parts are), `point_scores` (the likelihoods, clamped to [0, 1]; NaN = unknown), `track_occupancy` (a frame is
//! present where the track occupies it). Row i of the frame axis is video frame i. One track is read: the first
//! unless another is asked for ([`TrialOptions::track`]).
//!
//! **Long points CSV** ([`read_points_csv`]): header `frame,marker,x,y[,likelihood]` (any column order; other
//! columns ignored), one row per (frame, marker). Empty or `NaN` x, y = no point; without a likelihood
//! column every likelihood is `None` (unknown confidence). Frames or markers absent from the file are `None`.
//!
//! [`read_detections`] dispatches on extension and content. All readers return [`Detections2d`] with frames
//! sorted ascending and unique (a repeated frame is an error); [`Detections2d::select_markers`] picks a
//! skeleton's markers by name.
//!
//! **AcinoSet scene JSON** ([`read_scene`]): `camera_resolution [w, h]` and `cameras[i] = {k 3×3, d 4×1
//! (fisheye k1..k4; flat or 5 coefficients also accepted), r 3×3 world→camera rotation, t 3×1 (m)}`;
//! `timestamp` / `created_timestamp` are ignored. Shapes, finiteness, positive focal lengths and
//! orthonormality of `r` (det +1, within [`ROTATION_TOL`]) are checked. [`find_scene`] implements AcinoSet's
//! lookup of `extrinsic_calib/<n>_cam_scene*.json` in the trial folder and its parents.
//!
//! **Anipose / Pose2Sim calibration.toml** ([`read_calibration`]): one table per camera with `name`, `size`,
//! `matrix`, `distortions`, `rotation` (Rodrigues), `translation` (in the board's unit, [`CalibrationUnits`]:
//! mm by default, Anipose's convention; Pose2Sim writes m) and optionally `fisheye` (without it a camera is
//! pinhole, as aniposelib reads it); [`write_calibration`] writes one. [`find_calibration`]:
//! `calibration.toml` or `calibration/calibration.toml` in the trial folder or a parent.
//!
//! **Trial folder** ([`load_trial`]): optional `metadata.json` ([`TrialMetadata`]), 2D files in `dlc/` (one per
//! camera; `.h5` preferred over a `.csv` of the same stem unless [`TrialOptions::prefer`] says otherwise),
//! `sleap/<camera>.analysis.h5`, Anipose's `pose-2d/<camera>.h5|.csv` or `points2d/<camera>.csv`, and the
//! scene. metadata.json's `cameras` list (or a calibration.toml's camera names), when given, names the scene's
//! cameras in order and the files are matched to it by name; without it `cam<k>` is scene camera `k − 1`.
//!
//! **Force-plate trials** ([`read_kinetic_meta`], [`read_kinetic_points`], [`read_recovered_calibration`]): the
//! K-FTE publication's `meta.json` (animal, fps, camera order, sync offsets), `meas2d_recovered.csv` (header
//! naming `camera, video_frame, fe0, marker, u_meas, v_meas, u_gt_reproj, v_gt_reproj` in any order) and
//! `calibration_recovered.json` (pinhole K, k1 k2 p1 p2, R, t per camera); the facade turns them into a trial
//! folder (`acinonyx import kinetic`).
//!
//! **Rotating cameras** ([`read_encoder_csv`], [`read_mounts`]): `encoder/<camera>.csv` (`frame,angle_rad`, the
//! published encoder angle of each video frame) for each camera on a motor, and `encoder/mount.json` (each
//! camera's R_CM, c_CM); docs/rig-format.md. [`load_trial`] reads them into [`Trial::encoders`] and
//! [`Trial::mounts`].
//!
//! **Text and limits.** Every text file may be UTF-8 with or without a byte-order mark, with any line endings
//! (LF, CRLF, lone CR, mixed): errors give the physical line. Frame numbers are stored sparsely (only the rows
//! present) and must not be negative; [`Trial::reconstruction_frames`] bounds the consecutive frames a
//! reconstruction spans by the frames present ([`MAX_FRAME_GAP`]). Numbers outside physical sense are errors at
//! read time ([`PixelBounds`], [`MAX_TRANSLATION_M`], …); an HDF5 file's declared sizes are held to
//! [`decoded_limit`] of its real size before anything is allocated. The `parse_*` functions read from bytes.
mod calibration;
mod csv_formats;
mod detections;
mod encoder;
mod error;
mod h5;
mod kinetic;
mod limits;
mod scene;
mod sleap;
mod trial;

pub use calibration::{
    find_calibration, is_calibration_toml, parse_calibration, read_calibration, write_calibration,
    CalibrationUnits, MAX_CALIBRATION_VALUE,
};
pub use sleap::{parse_sleap_h5, read_sleap_h5};

pub use csv_formats::{parse_dlc_csv, parse_points_csv, read_dlc_csv, read_points_csv};
pub use detections::{Detections2d, MarkerTrack, Point2};
pub use encoder::{
    parse_encoder_csv, parse_mounts, read_encoder_csv, read_mounts, EncoderAngles, MountSpec,
    MAX_ENCODER_ANGLE_RAD, MAX_LEVER_ARM_M,
};
pub use error::{IoError, Result};
pub use h5::{decoded_limit, parse_dlc_h5, read_dlc_h5, MAX_DECODED_FACTOR};
pub use kinetic::{
    parse_kinetic_points, read_kinetic_meta, read_kinetic_points, read_recovered_calibration,
    KineticMeta, KineticPoint, RecoveredCamera,
};
pub use limits::*;
pub use scene::{
    find_scene, parse_scene, read_scene, scene_from_json, Scene, SceneCamera, ROTATION_TOL,
};
pub use trial::{
    cut_trial, frame_range, load_trial, parse_metadata, read_metadata, DlcPreference, Trial,
    TrialMetadata, TrialOptions,
};

use std::path::Path;

/// HDF5 file signature.
const HDF5_MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// Reads a 2D detections file of any supported format: `.h5`/`.hdf5` → [`read_sleap_h5`] (first track) when the
/// file holds `tracks` and `node_names`, else [`read_dlc_h5`]; `.csv` → [`read_dlc_csv`]
/// if the first cell is `scorer`, else [`read_points_csv`]; other extensions are sniffed by content.
pub fn read_detections(path: impl AsRef<Path>) -> Result<Detections2d> {
    read_detections_in(path, None)
}

/// [`read_detections`] with the points held to [`PixelBounds::for_image`] of `image_size`.
pub fn read_detections_in(
    path: impl AsRef<Path>,
    image_size: Option<[u32; 2]>,
) -> Result<Detections2d> {
    let path = path.as_ref();
    let bytes = csv_formats::read_bytes(path)?;
    parse_detections(path, bytes, image_size)
}

/// [`read_detections_in`] of a file's bytes (`path` names it in errors and gives the extension).
pub fn parse_detections(
    path: &Path,
    bytes: Vec<u8>,
    image_size: Option<[u32; 2]>,
) -> Result<Detections2d> {
    parse_detections_track(path, bytes, image_size, 0)
}

/// [`parse_detections`] reading track `track` of a SLEAP file (other formats hold one animal and ignore it).
pub fn parse_detections_track(
    path: &Path,
    bytes: Vec<u8>,
    image_size: Option<[u32; 2]>,
    track: usize,
) -> Result<Detections2d> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if matches!(ext.as_str(), "h5" | "hdf5" | "hdf") || bytes.starts_with(HDF5_MAGIC) {
        let n_bytes = bytes.len() as u64;
        let file = h5::open_limited(path, bytes)?;
        return if sleap::is_sleap(&file) {
            sleap::parse_sleap_file(path, &file, n_bytes, image_size, track)
        } else {
            h5::parse_dlc_file(path, &file, n_bytes, image_size)
        };
    }
    let head = &bytes[..bytes.len().min(64)];
    let text = String::from_utf8_lossy(head);
    let first = text
        .trim_start_matches('\u{feff}')
        .split([',', '\n', '\r'])
        .next()
        .unwrap_or("")
        .trim()
        .trim_matches('"')
        .to_ascii_lowercase();
    if first == "scorer" {
        parse_dlc_csv(path, &bytes, image_size)
    } else if ext == "csv" || first == "frame" {
        parse_points_csv(path, &bytes, image_size)
    } else {
        Err(IoError::trial(
            path,
            "unknown detections format: expected a DeepLabCut .h5/.csv or a `frame,marker,x,y` CSV",
        ))
    }
}
