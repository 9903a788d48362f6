//! SVG figures of a run: tracking in the floor frame like the paper's `fig:four_images`
//! ([`plot_tracking`]), a frame's points from above and from the sensor like `fig:two_detection`
//! ([`plot_detection`]), and errors over time ([`plot_errors`]).
//!
//! Drawn with plotters' SVG backend and no font library: without plotters' `ttf` feature the text is
//! laid out with plotters' built-in size estimate and written as SVG `<text font-family="sans-serif">`
//! elements, which the viewer renders with its own fonts (tested: labels appear as `<text>`). Inputs are
//! plain slices, so callers can plot from memory or from the files [`crate::runfiles`] reads.

mod detection;
mod errors;
mod tracking;

use std::ops::Range;
use std::path::{Path, PathBuf};

pub use detection::{DetectionFigure, plot_detection, split_to_floor};
pub use errors::plot_errors;
pub use tracking::{FramePoints, TrackingFigure, plot_tracking, representative_frames};

/// A figure that could not be drawn or written, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("drawing {path}: {message}")]
    Draw { path: PathBuf, message: String },
}

/// The font family of every label.
const FONT: &str = "sans-serif";

/// Converts a plotters error, naming the file.
fn draw_error<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Axis-aligned data bounds, grown point by point.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Bounds {
    fn new() -> Self {
        Self {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
        }
    }

    fn add(&mut self, p: [f64; 2]) {
        if p[0].is_finite() && p[1].is_finite() {
            for (k, v) in p.into_iter().enumerate() {
                self.lo[k] = self.lo[k].min(v);
                self.hi[k] = self.hi[k].max(v);
            }
        }
    }

    /// Ranges with `pad` added around, at least `min_span` wide, and (when `equal`) with the same
    /// metres per pixel on both axes for a plotting area of `pixels`.
    fn ranges(
        &self,
        pad: f64,
        min_span: f64,
        equal: Option<(u32, u32)>,
    ) -> (Range<f64>, Range<f64>) {
        let mut lo = self.lo;
        let mut hi = self.hi;
        for k in 0..2 {
            if !(lo[k].is_finite() && hi[k].is_finite()) {
                (lo[k], hi[k]) = (-0.5 * min_span, 0.5 * min_span);
            }
            lo[k] -= pad;
            hi[k] += pad;
            let span = hi[k] - lo[k];
            if span < min_span {
                let c = 0.5 * (lo[k] + hi[k]);
                (lo[k], hi[k]) = (c - 0.5 * min_span, c + 0.5 * min_span);
            }
        }
        if let Some((w_px, h_px)) = equal {
            let (w_px, h_px) = (f64::from(w_px.max(1)), f64::from(h_px.max(1)));
            let scale = ((hi[0] - lo[0]) / w_px).max((hi[1] - lo[1]) / h_px);
            for (k, px) in [(0, w_px), (1, h_px)] {
                let c = 0.5 * (lo[k] + hi[k]);
                (lo[k], hi[k]) = (c - 0.5 * scale * px, c + 0.5 * scale * px);
            }
        }
        (lo[0]..hi[0], lo[1]..hi[1])
    }
}

/// Every `ceil(n / max)`-th item, so at most `max` are drawn, deterministically.
fn subsample<T>(items: &[T], max: usize) -> impl Iterator<Item = &T> {
    let stride = if max == 0 {
        usize::MAX
    } else {
        items.len().div_ceil(max).max(1)
    };
    items.iter().step_by(stride).take(max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_ranges_keep_the_aspect() {
        let mut b = Bounds::new();
        b.add([0.0, 0.0]);
        b.add([2.0, 1.0]);
        let (x, y) = b.ranges(0.0, 0.1, Some((400, 400)));
        assert!((x.end - x.start - 2.0).abs() < 1e-12);
        assert!((y.end - y.start - 2.0).abs() < 1e-12 && (y.start + 0.5).abs() < 1e-12);
        let (x, _) = Bounds::new().ranges(0.0, 1.0, None);
        assert!((x.end - x.start - 1.0).abs() < 1e-12);
    }

    #[test]
    fn subsample_caps_the_count() {
        let v: Vec<usize> = (0..10).collect();
        assert_eq!(subsample(&v, 3).count(), 3);
        assert_eq!(subsample(&v, 20).count(), 10);
        assert_eq!(subsample(&v, 0).count(), 0);
        assert_eq!(subsample(&[] as &[usize], 5).count(), 0);
    }
}
