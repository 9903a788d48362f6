//! The tracking figure, after the paper's `fig:four_images`: in the floor frame (x forward, y left, equal
//! scale, metres), the estimated centre's path (light blue line), the estimated shape (dashed blue) and
//! centre (blue dot) at four representative frames with that frame's contour measurements (black
//! circles); beyond the paper, the true path (grey) and the true footprint at those frames (green).

use std::collections::BTreeMap;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{Bounds, FONT, PlotError, draw_error};
use crate::eval::shape::{self, ContourInterpolation};
use crate::robot::RobotModel;
use crate::runfiles::{TrackRow, TruthRow};

const LIGHT_BLUE: RGBColor = RGBColor(110, 180, 240);
const GREY: RGBColor = RGBColor(130, 130, 130);
const GREEN: RGBColor = RGBColor(0, 150, 60);

/// One frame's measurements (the tracker's contour points), floor frame.
#[derive(Debug, Clone, Copy)]
pub struct FramePoints<'a> {
    pub frame: usize,
    pub points_m: &'a [[f64; 2]],
}

/// What [`plot_tracking`] draws.
#[derive(Debug, Clone, Copy)]
pub struct TrackingFigure<'a> {
    /// The caption, e.g. "Cube 1, turn".
    pub title: &'a str,
    /// May be empty (no truth drawn).
    pub truth: &'a [TruthRow],
    pub tracks: &'a [TrackRow],
    /// Measurements by frame; only the shown frames' are drawn.
    pub measurements: &'a [FramePoints<'a>],
    /// The true footprint's source.
    pub robot: &'a RobotModel,
    /// Frames to show; empty: [`representative_frames`]`(tracks, 4)`.
    pub show_frames: &'a [usize],
    /// Contour interpolation between the radii.
    pub contour: ContourInterpolation,
}

/// `count` frames spread evenly over the frames with a track and a position, at the middles of equal
/// parts of that list (sorted by frame).
pub fn representative_frames(tracks: &[TrackRow], count: usize) -> Vec<usize> {
    let mut tracked: Vec<usize> = tracks
        .iter()
        .filter(|t| t.status.has_track() && t.x_m.is_some() && t.y_m.is_some())
        .map(|t| t.frame)
        .collect();
    tracked.sort_unstable();
    if tracked.is_empty() || count == 0 {
        return Vec::new();
    }
    let mut out: Vec<usize> = (0..count)
        .map(|k| {
            let i = ((k as f64 + 0.5) / count as f64 * tracked.len() as f64) as usize;
            tracked[i.min(tracked.len() - 1)]
        })
        .collect();
    out.dedup();
    out
}

/// Writes the tracking figure as SVG (900 × 800 px) to `path`.
pub fn plot_tracking(path: &Path, fig: &TrackingFigure) -> Result<(), PlotError> {
    let err = draw_error(path);
    let layers = Layers::collect(fig);
    let root = SVGBackend::new(path, (900, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let area = root.titled(fig.title, (FONT, 24)).map_err(&err)?;
    let mut chart = floor_chart(&area, &layers.bounds()).map_err(&err)?;
    layers.draw(&mut chart).map_err(&err)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(&err)?;
    root.present().map_err(&err)?;
    Ok(())
}

/// The chart the tracking figure draws on.
type FloorChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What the figure draws, in floor-frame metres, each shape closed for drawing.
struct Layers {
    /// One path per robot (by robot id).
    true_paths: Vec<Vec<(f64, f64)>>,
    true_shapes: Vec<Vec<(f64, f64)>>,
    /// One path per track (by track id).
    est_paths: Vec<Vec<(f64, f64)>>,
    shapes: Vec<Vec<(f64, f64)>>,
    points: Vec<(f64, f64)>,
    centres: Vec<(f64, f64)>,
}

/// A row's estimated centre, only while it has a track.
fn track_centre(t: &TrackRow) -> Option<[f64; 2]> {
    Some([t.x_m?, t.y_m?]).filter(|_| t.status.has_track())
}

impl Layers {
    /// The paths over the whole run and, at the shown frames, the shapes, centres and measurements.
    fn collect(fig: &TrackingFigure) -> Self {
        let shown: Vec<usize> = if fig.show_frames.is_empty() {
            representative_frames(fig.tracks, 4)
        } else {
            fig.show_frames.to_vec()
        };
        let mut true_paths: BTreeMap<u32, Vec<(f64, f64)>> = BTreeMap::new();
        for t in fig.truth {
            true_paths
                .entry(t.robot_id)
                .or_default()
                .push((t.x_m, t.y_m));
        }
        // With several tracks in a frame, one path per track; else one path, whichever track.
        let mut frames = std::collections::HashSet::new();
        let several = !fig.tracks.iter().all(|t| frames.insert(t.frame));
        let mut est_paths: BTreeMap<Option<u64>, Vec<(f64, f64)>> = BTreeMap::new();
        for t in fig.tracks {
            if let Some(p) = track_centre(t) {
                let key = if several { t.track_id } else { None };
                est_paths.entry(key).or_default().push((p[0], p[1]));
            }
        }
        let mut layers = Self {
            true_paths: true_paths.into_values().collect(),
            true_shapes: Vec::new(),
            est_paths: est_paths.into_values().collect(),
            shapes: Vec::new(),
            points: Vec::new(),
            centres: Vec::new(),
        };
        let footprint = fig.robot.footprint(64);
        for &frame in &shown {
            layers.add_frame(fig, frame, &footprint);
        }
        layers
    }

    /// Adds one shown frame's estimated centres and shapes, true footprints and measurements.
    fn add_frame(&mut self, fig: &TrackingFigure, frame: usize, footprint: &[[f64; 2]]) {
        for t in fig.tracks.iter().filter(|t| t.frame == frame) {
            let Some(c) = track_centre(t) else { continue };
            self.centres.push((c[0], c[1]));
            if let Some(psi) = t.psi_rad
                && let Some(poly) = shape::contour_polygon(c, psi, &t.radii_m, fig.contour, 180)
            {
                self.shapes.push(closed(&poly));
            }
        }
        for t in fig.truth.iter().filter(|t| t.frame == frame) {
            let posed = shape::posed_polygon(footprint, [t.x_m, t.y_m], t.heading_rad);
            self.true_shapes.push(closed(&posed));
        }
        for m in fig.measurements.iter().filter(|m| m.frame == frame) {
            self.points.extend(m.points_m.iter().map(|p| (p[0], p[1])));
        }
    }

    /// The bounds of everything drawn but the centre dots (which lie inside the paths).
    fn bounds(&self) -> Bounds {
        let mut bounds = Bounds::new();
        for &(x, y) in (self.est_paths.iter().flatten())
            .chain(self.true_paths.iter().flatten())
            .chain(&self.points)
            .chain(self.shapes.iter().flatten())
            .chain(self.true_shapes.iter().flatten())
        {
            bounds.add([x, y]);
        }
        bounds
    }

    /// Draws the layers back to front, each with its legend entry (one entry for all shapes of a kind).
    fn draw(self, chart: &mut FloorChart) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
        for (i, p) in self.true_paths.into_iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(p, GREY.stroke_width(2)))?;
            if i == 0 {
                series
                    .label("true path")
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GREY.stroke_width(2)));
            }
        }
        for (i, s) in self.true_shapes.into_iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(s, GREEN.stroke_width(1)))?;
            if i == 0 {
                series.label("true footprint").legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], GREEN.stroke_width(1))
                });
            }
        }
        for (i, p) in self.est_paths.into_iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(p, LIGHT_BLUE.stroke_width(2)))?;
            if i == 0 {
                series.label("estimated centre path").legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], LIGHT_BLUE.stroke_width(2))
                });
            }
        }
        for (i, s) in self.shapes.into_iter().enumerate() {
            let series = chart.draw_series(DashedLineSeries::new(s, 6, 4, BLUE.stroke_width(2)))?;
            if i == 0 {
                series
                    .label("estimated shape")
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 8, y)], BLUE.stroke_width(2)));
            }
        }
        if !self.points.is_empty() {
            let circles = (self.points.iter()).map(|&p| Circle::new(p, 3, BLACK.stroke_width(1)));
            chart
                .draw_series(circles)?
                .label("measurements")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.stroke_width(1)));
        }
        if !self.centres.is_empty() {
            chart
                .draw_series(
                    self.centres
                        .iter()
                        .map(|&p| Circle::new(p, 5, BLUE.filled())),
                )?
                .label("estimated centre")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, BLUE.filled()));
        }
        Ok(())
    }
}

/// The axes and mesh, with equal metres per pixel on x and y so shapes are not distorted.
fn floor_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    bounds: &Bounds,
) -> Result<FloorChart<'a, 'b>, DrawingAreaErrorKind<std::io::Error>> {
    let (margin, x_label, y_label) = (20u32, 50u32, 65u32);
    let (aw, ah) = area.dim_in_pixel();
    let plot_px = (
        aw.saturating_sub(2 * margin + y_label),
        ah.saturating_sub(2 * margin + x_label),
    );
    let (xr, yr) = bounds.ranges(0.15, 0.5, Some(plot_px));
    let mut chart = ChartBuilder::on(area)
        .margin(margin)
        .x_label_area_size(x_label)
        .y_label_area_size(y_label)
        .build_cartesian_2d(xr, yr)?;
    chart
        .configure_mesh()
        .x_desc("x (m), floor frame")
        .y_desc("y (m)")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .light_line_style(WHITE)
        .draw()?;
    Ok(chart)
}

fn closed(poly: &[[f64; 2]]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = poly.iter().map(|p| (p[0], p[1])).collect();
    if let Some(&first) = out.first() {
        out.push(first);
    }
    out
}
