//! The limits of physical sense every reader holds its numbers to, so that a value such as 1e155 or 1e308
//! (finite, but squared or multiplied into infinity by the solver) is an error at read time naming the file and
//! line or field. README's Inputs section lists them.

/// Largest image side, px (`camera_resolution`, `image_size`).
pub const MAX_IMAGE_SIDE: u32 = 100_000;

/// Pixel coordinates may lie at most this many image sizes outside the image (|x| ≤ 10·width, |y| ≤
/// 10·height): DeepLabCut and triangulated reprojections stay near the image; further out is a broken value.
pub const IMAGE_FACTOR: f64 = 10.0;

/// Bound on |x|, |y| when the image size is not known (a file read on its own): 10 × the largest image side.
pub const MAX_PIXEL: f64 = IMAGE_FACTOR * MAX_IMAGE_SIDE as f64;

/// Focal lengths in pixels: at least this fraction of the image's larger side (a 179° fisheye has ≈ 0.3)…
pub const MIN_FOCAL_FACTOR: f64 = 0.01;
/// …and at most this many times the image's larger side (a 0.6° field of view).
pub const MAX_FOCAL_FACTOR: f64 = 100.0;

/// Largest camera translation component, m (a camera within 10 km of the world origin).
pub const MAX_TRANSLATION_M: f64 = 1e4;

/// Largest magnitude of a distortion coefficient.
pub const MAX_DISTORTION: f64 = 1e4;

/// Largest frame rate, Hz.
pub const MAX_FPS: f64 = 1e6;

/// Largest |ground_plane_height|, m.
pub const MAX_HEIGHT_M: f64 = 1e4;

/// Most frames without any row in any camera between two frames that have one, inside the frames a
/// reconstruction spans (the motion model needs consecutive frames, so a gap is filled with frames that carry
/// no measurement; a gap longer than this is more likely a stray frame number than an occlusion).
pub const MAX_FRAME_GAP: i64 = 100;

/// Bounds on 2-D points: |x| ≤ `x`, |y| ≤ `y`, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelBounds {
    /// Bound on |x|, px.
    pub x: f64,
    /// Bound on |y|, px.
    pub y: f64,
    /// Whether the bounds come from the image size (else from [`MAX_PIXEL`]).
    pub from_image: bool,
}

/// A number as it reads best in a message: `1e155`, not 156 digits.
pub fn fmt_num(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl PixelBounds {
    /// [`IMAGE_FACTOR`] × the image size, or [`MAX_PIXEL`] when it is not known.
    pub fn for_image(size: Option<[u32; 2]>) -> Self {
        match size {
            Some([w, h]) => PixelBounds {
                x: IMAGE_FACTOR * w as f64,
                y: IMAGE_FACTOR * h as f64,
                from_image: true,
            },
            None => PixelBounds {
                x: MAX_PIXEL,
                y: MAX_PIXEL,
                from_image: false,
            },
        }
    }

    /// `None` if (x, y) is inside the bounds, else what is wrong.
    pub fn check(&self, x: f64, y: f64) -> Option<String> {
        let out = |v: f64, b: f64| v.abs() > b;
        if out(x, self.x) || out(y, self.y) {
            let why = if self.from_image {
                "the image size"
            } else {
                "the largest image side"
            };
            Some(format!(
                "point ({}, {}) px lies far outside the image (expected |x| ≤ {}, |y| ≤ {}: {IMAGE_FACTOR} × {why})",
                fmt_num(x),
                fmt_num(y),
                self.x,
                self.y
            ))
        } else {
            None
        }
    }
}
