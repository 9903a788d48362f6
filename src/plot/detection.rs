//! The detection figure, after the paper's `fig:two_detection` (and its raw clouds `fig:lidarpcd`,
//! `fig:camerapcd`): one frame's points in the floor frame, background grey and the detected robot
//! points blue, in two panels — from above (x forward, y left) and as seen from the sensor (lateral,
//! right = −y, against height z) — both at equal scale, in metres. To keep the SVG small (< 2 MB), points
//! that fall in the same 2-pixel cell of a panel are drawn once (no visible change), then a fixed stride
//! caps them at `max_background_points` / `max_robot_points` per panel.

use std::collections::HashSet;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Bounds, FONT, PlotError, draw_error, subsample};
use crate::geometry::FloorFrame;

const BACKGROUND: RGBColor = RGBColor(150, 150, 150);

/// What [`plot_detection`] draws.
#[derive(Debug, Clone, Copy)]
pub struct DetectionFigure<'a> {
    /// The caption, e.g. "D435i, frame 120".
    pub title: &'a str,
    /// Points not detected as the robot, floor frame.
    pub background_m: &'a [[f32; 3]],
    /// The detected robot points, floor frame.
    pub robot_m: &'a [[f32; 3]],
    /// Most background points drawn per panel (default 7000: with the robot's, the file stays under 2 MB).
    pub max_background_points: usize,
    /// Most robot points drawn per panel (default 2000).
    pub max_robot_points: usize,
}

impl<'a> DetectionFigure<'a> {
    /// A figure with the default point caps.
    pub fn new(title: &'a str, background_m: &'a [[f32; 3]], robot_m: &'a [[f32; 3]]) -> Self {
        Self {
            title,
            background_m,
            robot_m,
            max_background_points: 7000,
            max_robot_points: 2000,
        }
    }
}

/// Splits one frame's sensor-frame cloud into background and robot points, both moved to the floor
/// frame, for [`DetectionFigure`]: a point is the robot's when it equals, bit for bit, a point of
/// `robot_sensor` (the detection's cluster, which holds copies of the cloud's points). Returns
/// `(background_floor, robot_floor)`, in input order.
pub fn split_to_floor(
    cloud_sensor: &[[f32; 3]],
    robot_sensor: &[[f32; 3]],
    floor: &FloorFrame,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let key = |p: &[f32; 3]| p.map(f32::to_bits);
    let robot: HashSet<[u32; 3]> = robot_sensor.iter().map(key).collect();
    let to_floor = |p: &[f32; 3]| floor.point_to_floor_f32(p);
    let (mut background, mut robot_floor) = (Vec::new(), Vec::new());
    for p in cloud_sensor {
        if robot.contains(&key(p)) {
            robot_floor.push(to_floor(p));
        } else {
            background.push(to_floor(p));
        }
    }
    (background, robot_floor)
}

/// Writes the detection figure as SVG (1400 × 650 px) to `path`.
pub fn plot_detection(path: &Path, fig: &DetectionFigure) -> Result<(), PlotError> {
    let err = draw_error(path);
    let root = SVGBackend::new(path, (1400, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let area = root.titled(fig.title, (FONT, 24)).map_err(&err)?;
    let panels = area.split_evenly((1, 2));
    let top = |p: &[f32; 3]| (f64::from(p[0]), f64::from(p[1]));
    let front = |p: &[f32; 3]| (-f64::from(p[1]), f64::from(p[2]));
    panel(
        &panels[0],
        fig,
        "from above",
        ("x (m), forward", "y (m), left"),
        top,
    )
    .map_err(&err)?;
    panel(
        &panels[1],
        fig,
        "from the sensor",
        (
            "−y (m), right of the sensor",
            "z (m), height above the floor",
        ),
        front,
    )
    .map_err(&err)?;
    root.present().map_err(&err)?;
    Ok(())
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &DetectionFigure,
    caption: &str,
    (x_desc, y_desc): (&str, &str),
    project: impl Fn(&[f32; 3]) -> (f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let background: Vec<(f64, f64)> = fig
        .background_m
        .iter()
        .map(&project)
        .filter(finite)
        .collect();
    let robot: Vec<(f64, f64)> = fig.robot_m.iter().map(&project).filter(finite).collect();
    let mut bounds = Bounds::new();
    for &(x, y) in background.iter().chain(&robot) {
        bounds.add([x, y]);
    }
    let (margin, x_label, y_label, caption_px) = (15u32, 50u32, 60u32, 30u32);
    let (aw, ah) = area.dim_in_pixel();
    let plot_px = (
        aw.saturating_sub(2 * margin + y_label),
        ah.saturating_sub(2 * margin + x_label + caption_px),
    );
    let (xr, yr) = bounds.ranges(0.1, 0.5, Some(plot_px));
    // Points in one 2-pixel cell look the same drawn once: drop repeats, then cap the count.
    let m_per_cell = 2.0 * (xr.end - xr.start) / f64::from(plot_px.0.max(1));
    let thin = |points: &[(f64, f64)], max: usize| -> Vec<(f64, f64)> {
        let mut seen = HashSet::new();
        let distinct: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| {
                seen.insert((
                    ((p.0 - xr.start) / m_per_cell).floor() as i64,
                    ((p.1 - yr.start) / m_per_cell).floor() as i64,
                ))
            })
            .copied()
            .collect();
        subsample(&distinct, max).copied().collect()
    };
    let background = thin(&background, fig.max_background_points);
    let robot = thin(&robot, fig.max_robot_points);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 20))
        .margin(margin)
        .x_label_area_size(x_label)
        .y_label_area_size(y_label)
        .build_cartesian_2d(xr.clone(), yr.clone())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .light_line_style(WHITE)
        .draw()?;
    chart
        .draw_series(
            background
                .iter()
                .map(|&p| Circle::new(p, 1, BACKGROUND.filled())),
        )?
        .label(format!("background ({} points)", fig.background_m.len()))
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BACKGROUND.filled()));
    chart
        .draw_series(robot.iter().map(|&p| Circle::new(p, 2, BLUE.filled())))?
        .label(format!("detected robot ({} points)", fig.robot_m.len()))
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Plane;
    use nalgebra::Vector3;

    #[test]
    fn split_moves_points_to_the_floor_and_separates_the_robot() {
        // A Cube-like sensor 2 m above the floor: z up, forward +y.
        let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 2.0]).unwrap();
        let floor = FloorFrame::new(&plane, &Vector3::new(0.0, 1.0, 0.0)).unwrap();
        let cloud = [[0.0, 3.0, -2.0], [1.0, 2.0, -1.8], [0.5, 1.0, -2.0]];
        let (bg, robot) = split_to_floor(&cloud, &cloud[1..2], &floor);
        assert_eq!(bg.len(), 2);
        assert_eq!(robot.len(), 1);
        // Floor frame: x forward (= sensor y), y left (= −sensor x), z up from the floor.
        let r = robot[0];
        assert!(
            (r[0] - 2.0).abs() < 1e-5 && (r[1] + 1.0).abs() < 1e-5 && (r[2] - 0.2).abs() < 1e-5
        );
        assert!(bg.iter().all(|p| p[2].abs() < 1e-5));
        let (bg, robot) = split_to_floor(&[], &cloud, &floor);
        assert!(bg.is_empty() && robot.is_empty());
    }
}
