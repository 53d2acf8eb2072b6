//! C3D, written here (the C3D reader of the `c3dio` crate reads it back in the tests: its writer
//! cannot mark a point invalid, which a marker without an estimate needs).
//!
//! Layout (C3D user guide): block 1 the header, blocks 2… the parameter section, then the data. Intel
//! (little-endian) byte order, 32-bit float point data (negative scale factor), no analog channels.
//! Groups POINT (USED, SCALE, RATE, DATA_START, FRAMES, LABELS, DESCRIPTIONS, UNITS) and ANALOG
//! (USED = 0, RATE). Every point of every frame is X, Y, Z and a fourth word whose high byte is the
//! mask of the cameras (the first seven) whose observation the reconstruction used and whose low byte
//! is the residual (0: computed, no residual); a marker without an estimate is (0, 0, 0) with the
//! fourth word −1 (invalid). Axes as in the output folder (z up). C3D frames count from 1: C3D frame
//! n is video frame n − 1.

use crate::Units;
use acinonyx_report::Results;
use anyhow::{bail, Result};

const BLOCK: usize = 512;
/// Processor type of the parameter section: Intel (84 = 83 + 1).
const INTEL: u8 = 84;

/// One parameter's data.
enum Data {
    I16(i16),
    F32(f32),
    /// Text padded to one length: dimensions [len] for one string, [len, n] for n strings.
    Chars(Vec<String>, bool),
}

struct Writer {
    bytes: Vec<u8>,
    /// Start of the previous record's "offset to next" field, to fill in when the next one starts.
    last_offset: Option<usize>,
}

impl Writer {
    fn begin_record(&mut self, name: &str, id: i8) {
        if let Some(at) = self.last_offset {
            let off = (self.bytes.len() - at) as i16;
            self.bytes[at..at + 2].copy_from_slice(&off.to_le_bytes());
        }
        self.bytes.push(name.len() as u8);
        self.bytes.push(id as u8);
        self.bytes.extend(name.as_bytes());
        self.last_offset = Some(self.bytes.len());
        self.bytes.extend([0, 0]);
    }

    fn group(&mut self, name: &str, id: i8, description: &str) {
        self.begin_record(name, -id);
        self.bytes.push(description.len() as u8);
        self.bytes.extend(description.as_bytes());
    }

    fn param(&mut self, group: i8, name: &str, data: Data, description: &str) {
        self.begin_record(name, group);
        match data {
            Data::I16(v) => {
                self.bytes.extend([2, 0]);
                self.bytes.extend(v.to_le_bytes());
            }
            Data::F32(v) => {
                self.bytes.extend([4, 0]);
                self.bytes.extend(v.to_le_bytes());
            }
            Data::Chars(items, list) => {
                let len = items.iter().map(String::len).max().unwrap_or(0).max(1);
                self.bytes.push((-1i8) as u8);
                if list {
                    self.bytes.extend([2, len as u8, items.len() as u8]);
                } else {
                    self.bytes.extend([1, len as u8]);
                }
                for s in &items {
                    self.bytes.extend(s.as_bytes());
                    self.bytes.extend(std::iter::repeat_n(b' ', len - s.len()));
                }
            }
        }
        self.bytes.push(description.len() as u8);
        self.bytes.extend(description.as_bytes());
    }
}

fn check_text(what: &str, s: &str) -> Result<()> {
    if !s.is_ascii() || s.len() > 255 || s.bytes().any(|b| b.is_ascii_control()) {
        bail!(
            "{what} `{}`: C3D text must be printable ASCII of at most 255 characters",
            s.escape_debug()
        );
    }
    Ok(())
}

/// The C3D bytes of `r`.
pub fn c3d(r: &Results, units: Units) -> Result<Vec<u8>> {
    let Some(fps) = r.fps.filter(|f| f.is_finite() && *f > 0.0) else {
        bail!(
            "{}: summary.json has no frame rate (`fps`); C3D needs one",
            r.name
        );
    };
    let (nf, nm) = (r.frames.len(), r.markers.len());
    if nm > 255 {
        bail!("{nm} markers: this C3D writer holds at most 255 (one LABELS dimension)");
    }
    if nf > i16::MAX as usize {
        bail!("{nf} frames: C3D's POINT:FRAMES holds at most {}", i16::MAX);
    }
    let (first, last) = (r.frames[0] + 1, r.frames[nf - 1] + 1);
    if first < 1 || last > u16::MAX as i64 || last - first + 1 != nf as i64 {
        bail!(
            "frames {}..={}: C3D needs consecutive video frames from 0 to {} (its frame numbers are 16-bit, counted from 1)",
            r.frames[0],
            r.frames[nf - 1],
            u16::MAX - 1
        );
    }
    for m in &r.markers {
        check_text("marker", m)?;
    }

    // Parameter section: the 4-byte section header, then groups and parameters. DATA_START is
    // known once the section's length is: it does not depend on the value written.
    let params = |data_start: i16| -> Vec<u8> {
        let mut w = Writer {
            bytes: vec![1, 0x50, 0, INTEL],
            last_offset: None,
        };
        w.group("POINT", 1, "3-D point parameters");
        w.group("ANALOG", 2, "Analog data parameters");
        w.param(1, "USED", Data::I16(nm as i16), "Number of 3-D points");
        w.param(1, "SCALE", Data::F32(-1.0), "Negative: float data");
        w.param(1, "RATE", Data::F32(fps as f32), "Frame rate (Hz)");
        w.param(
            1,
            "DATA_START",
            Data::I16(data_start),
            "First block of the data",
        );
        w.param(1, "FRAMES", Data::I16(nf as i16), "Number of frames");
        w.param(
            1,
            "LABELS",
            Data::Chars(r.markers.clone(), true),
            "Marker names",
        );
        w.param(
            1,
            "DESCRIPTIONS",
            Data::Chars(r.markers.clone(), true),
            "Marker names",
        );
        w.param(
            1,
            "UNITS",
            Data::Chars(vec![units.symbol().into()], false),
            "Length unit",
        );
        w.param(2, "USED", Data::I16(0), "Number of analog channels");
        w.param(2, "RATE", Data::F32(fps as f32), "Analog rate (Hz)");
        // The last record's offset stays 0: the end of the section.
        let n_blocks = w.bytes.len().div_ceil(BLOCK);
        w.bytes[2] = n_blocks as u8;
        w.bytes.resize(n_blocks * BLOCK, 0);
        w.bytes
    };
    let n_param_blocks = params(0).len() / BLOCK;
    let data_start = 2 + n_param_blocks;
    if data_start > i16::MAX as usize || n_param_blocks > 255 {
        bail!("C3D parameter section too large");
    }
    let params = params(data_start as i16);

    let mut header = vec![0u8; BLOCK];
    let mut put16 =
        |word: usize, v: u16| header[2 * (word - 1)..2 * word].copy_from_slice(&v.to_le_bytes());
    put16(1, 2 | (0x50 << 8));
    put16(2, nm as u16);
    put16(3, 0);
    put16(4, first as u16);
    put16(5, last as u16);
    put16(6, 0);
    put16(9, data_start as u16);
    put16(10, 0);
    header[12..16].copy_from_slice(&(-1.0f32).to_le_bytes());
    header[20..24].copy_from_slice(&(fps as f32).to_le_bytes());

    // Cameras (of the first seven) that supplied a used observation, per frame and marker.
    let mut cams = vec![0u8; nf * nm];
    for o in r.observations.iter().flatten() {
        if let (Ok(fi), true) = (r.frames.binary_search(&o.frame), o.camera < 7) {
            cams[fi * nm + o.marker] |= 1 << o.camera;
        }
    }
    let s = units.scale();
    let mut data = Vec::with_capacity(nf * nm * 16 + BLOCK);
    for (fi, row) in r.positions.iter().enumerate() {
        for (m, p) in row.iter().enumerate() {
            let (xyz, word) = match p {
                Some(p) => (
                    p.map(|v| (v * s) as f32),
                    f32::from(cams[fi * nm + m]) * 256.0,
                ),
                None => ([0.0; 3], -1.0),
            };
            for v in xyz.iter().chain([&word]) {
                data.extend(v.to_le_bytes());
            }
        }
    }
    data.resize(data.len().div_ceil(BLOCK) * BLOCK, 0);
    let mut out = header;
    out.extend(params);
    out.extend(data);
    Ok(out)
}
