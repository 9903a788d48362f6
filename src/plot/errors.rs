//! Errors over time for one run, from [`crate::eval::frame_errors`]: the position error in cm (top) and
//! the contour IoU (bottom) against the frame stamp in seconds. Frames without a value (no track) break
//! the line.

use std::path::Path;

use plotters::prelude::*;

use super::{FONT, PlotError, draw_error};
use crate::eval::FrameError;

/// Writes the error-over-time figure as SVG (1000 × 700 px) to `path`.
pub fn plot_errors(path: &Path, title: &str, series: &[FrameError]) -> Result<(), PlotError> {
    let err = draw_error(path);
    let root = SVGBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let area = root.titled(title, (FONT, 24)).map_err(&err)?;
    let panels = area.split_evenly((2, 1));
    let (t0, t1) = series
        .iter()
        .map(|e| e.stamp_s)
        .filter(|t| t.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    let (t0, t1) = if t0.is_finite() && t1 > t0 {
        (t0, t1)
    } else if t0.is_finite() {
        (t0, t0 + 1.0)
    } else {
        (0.0, 1.0)
    };

    let pos_cm: Vec<Option<(f64, f64)>> = series
        .iter()
        .map(|e| e.position_error_m.map(|v| (e.stamp_s, 100.0 * v)))
        .collect();
    let max_cm = pos_cm
        .iter()
        .flatten()
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let iou: Vec<Option<(f64, f64)>> = series
        .iter()
        .map(|e| e.iou.map(|v| (e.stamp_s, v)))
        .collect();

    let specs = [
        (
            &pos_cm,
            0.0..(max_cm * 1.1).max(1.0),
            "position error (cm)",
            RGBColor(200, 40, 40),
        ),
        (&iou, 0.0..1.05, "IoU with the true footprint", BLUE),
    ];
    for (panel, (values, y_range, y_desc, color)) in panels.iter().zip(specs) {
        let mut chart = ChartBuilder::on(panel)
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(t0..t1, y_range)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(y_desc)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(&err)?;
        for run in runs(values) {
            if run.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(run[0], 2, color.filled())))
                    .map_err(&err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(run, color.stroke_width(2)))
                    .map_err(&err)?;
            }
        }
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// The maximal runs of consecutive finite values.
fn runs(values: &[Option<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for v in values {
        match v {
            Some(p) if p.0.is_finite() && p.1.is_finite() => current.push(*p),
            _ => {
                if !current.is_empty() {
                    out.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_split_at_gaps() {
        let v = [
            None,
            Some((0.0, 1.0)),
            Some((1.0, 2.0)),
            None,
            Some((2.0, f64::NAN)),
            Some((3.0, 1.0)),
        ];
        let r = runs(&v);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].len(), 2);
        assert_eq!(r[1], vec![(3.0, 1.0)]);
        assert!(runs(&[]).is_empty());
    }
}
