//! Human-readable output of [`Metrics`]: one run as a block of lines ([`format_metrics`]), many runs as
//! the demo's comparison table ([`markdown_table`]), with the paper's detection rates beside ours
//! (section 3.3: 98 % in Cube 1 clouds, 91 % in D435i clouds).

use std::fmt::Write;

use super::Metrics;
use crate::config::Sensor;

/// The detection rate the paper reports for a sensor.
pub fn paper_detection_rate(sensor: Sensor) -> f64 {
    match sensor {
        Sensor::Cube1 => 0.98,
        Sensor::D435i => 0.91,
    }
}

/// One run of the comparison table.
#[derive(Debug, Clone, Copy)]
pub struct RunReport<'a> {
    pub sensor: Sensor,
    pub trajectory: &'a str,
    pub metrics: &'a Metrics,
}

/// The comparison table as Markdown, columns padded so it also reads as plain text: sensor, trajectory,
/// frames, detection rate (the paper's in parentheses; the detected fraction when there is no truth
/// match), position RMSE, mean IoU, mean NEES, ms per frame. Unknown values print as `–`.
pub fn markdown_table(runs: &[RunReport]) -> String {
    let header = [
        "sensor",
        "trajectory",
        "frames",
        "detection rate (paper)",
        "position RMSE",
        "mean IoU",
        "mean NEES",
        "ms/frame",
    ];
    let rows: Vec<[String; 8]> = runs
        .iter()
        .map(|r| {
            let m = r.metrics;
            let rate = m.detection_rate.or(m.detected_fraction);
            [
                r.sensor.to_string(),
                r.trajectory.to_string(),
                m.frames.to_string(),
                format!(
                    "{} ({:.0} %)",
                    opt(rate, |v| format!("{:.1} %", 100.0 * v)),
                    100.0 * paper_detection_rate(r.sensor)
                ),
                opt(m.position_rmse_m, |v| format!("{:.1} cm", 100.0 * v)),
                opt(m.mean_iou, |v| format!("{v:.3}")),
                opt(m.mean_nees, |v| format!("{v:.2}")),
                opt(m.ms_per_frame, |v| format!("{v:.2}")),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let line = |out: &mut String, cells: &[String]| {
        out.push('|');
        for (cell, w) in cells.iter().zip(widths) {
            let pad = w - cell.chars().count();
            let _ = write!(out, " {cell}{} |", " ".repeat(pad));
        }
        out.push('\n');
    };
    line(&mut out, &header.map(str::to_string));
    line(&mut out, &widths.map(|w| "-".repeat(w)));
    for row in &rows {
        line(&mut out, row);
    }
    out
}

/// One run's metrics, a line each, with units.
pub fn format_metrics(m: &Metrics) -> String {
    let mut out = String::new();
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    let _ = writeln!(out, "frames:               {}", m.frames);
    let _ = writeln!(
        out,
        "detection rate:       {} ({} of {} frames with the robot visible)",
        opt(m.detection_rate, pct),
        opt(m.detected_visible_frames, |v| v.to_string()),
        m.visible_frames
    );
    let _ = writeln!(
        out,
        "false detections:     {}",
        opt(m.false_detections, |v| v.to_string())
    );
    let _ = writeln!(
        out,
        "detected fraction:    {} ({} detected frames)",
        opt(m.detected_fraction, pct),
        opt(m.detected_frames, |v| v.to_string())
    );
    let _ = writeln!(out, "tracked frames:       {}", m.track_frames);
    if let Some(mot) = &m.mot {
        format_mot(&mut out, mot);
    }
    let _ = writeln!(
        out,
        "position RMSE:        {}",
        opt(m.position_rmse_m, |v| format!("{:.2} cm", 100.0 * v))
    );
    let _ = writeln!(
        out,
        "velocity RMSE:        {}",
        opt(m.velocity_rmse_mps, |v| format!("{:.2} cm/s", 100.0 * v))
    );
    let _ = writeln!(
        out,
        "heading RMSE moving:  {} ({} frames)",
        opt(m.heading_rmse_rad, |v| format!("{:.1}°", v.to_degrees())),
        m.heading_frames
    );
    let _ = writeln!(
        out,
        "mean IoU:             {}",
        opt(m.mean_iou, |v| format!("{v:.3}"))
    );
    let _ = writeln!(
        out,
        "radial extent RMSE:   {}",
        opt(m.radial_rmse_m, |v| format!("{:.2} cm", 100.0 * v))
    );
    let _ = writeln!(
        out,
        "mean position NEES:   {} ({} frames; 2 is consistent)",
        opt(m.mean_nees, |v| format!("{v:.2}")),
        m.nees_frames
    );
    let _ = writeln!(
        out,
        "latency per frame:    {}",
        opt(m.ms_per_frame, |v| format!("{v:.3} ms (median)"))
    );
    for (stage, s) in &m.latency_ms {
        let _ = writeln!(
            out,
            "  {stage:<18}  median {:.3} ms, p95 {:.3} ms",
            s.median, s.p95
        );
    }
    if m.frames_without_track_row > 0 {
        let _ = writeln!(
            out,
            "note: {} truth frames have no tracks row (counted as no track)",
            m.frames_without_track_row
        );
    }
    if let Some(n) = m.frames_without_detection_row.filter(|n| *n > 0) {
        let _ = writeln!(
            out,
            "note: {n} truth frames have no detections row (counted as not detected)"
        );
    }
    out
}

/// The multi-object lines of [`format_metrics`].
fn format_mot(out: &mut String, mot: &super::MotMetrics) {
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    let _ = writeln!(
        out,
        "robots, track ids:    {} robots, {} track ids",
        mot.truth_objects, mot.track_ids
    );
    let _ = writeln!(
        out,
        "MOTA:                 {} (misses {}, false positives {}, ID switches {}, of {} robot frames)",
        opt(mot.mota, pct),
        mot.misses,
        mot.false_positives,
        mot.id_switches,
        mot.truth_count
    );
    let _ = writeln!(
        out,
        "MOTP:                 {} ({} matches)",
        opt(mot.motp_m, |v| format!("{:.2} cm", 100.0 * v)),
        mot.matches
    );
    let _ = writeln!(
        out,
        "IDF1:                 {} (IDP {}, IDR {})",
        opt(mot.idf1, pct),
        opt(mot.idp, pct),
        opt(mot.idr, pct)
    );
    let _ = writeln!(out, "ID switches:          {}", mot.id_switches);
    let _ = writeln!(out, "fragmentations:       {}", mot.fragmentations);
}

fn opt<T>(v: Option<T>, f: impl FnOnce(T) -> String) -> String {
    v.map_or_else(|| "–".to_string(), f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_a_row_per_run_and_the_paper_figure() {
        let m = Metrics {
            frames: 100,
            detection_rate: Some(0.995),
            position_rmse_m: Some(0.0234),
            mean_iou: Some(0.81234),
            ..Metrics::default()
        };
        let t = markdown_table(&[
            RunReport {
                sensor: Sensor::Cube1,
                trajectory: "straight",
                metrics: &m,
            },
            RunReport {
                sensor: Sensor::D435i,
                trajectory: "turn",
                metrics: &Metrics::default(),
            },
        ]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 4, "{t}");
        assert!(
            lines[2].contains("cube1") && lines[2].contains("99.5 % (98 %)"),
            "{t}"
        );
        assert!(
            lines[2].contains("2.3 cm") && lines[2].contains("0.812"),
            "{t}"
        );
        assert!(lines[3].contains("– (91 %)"), "{t}");
        // Columns line up.
        let bars = |l: &str| l.match_indices('|').map(|(i, _)| i).collect::<Vec<_>>();
        assert_eq!(bars(lines[0]).len(), 9);
        assert_eq!(
            lines[0].chars().filter(|c| *c == '|').count(),
            lines[3].chars().filter(|c| *c == '|').count()
        );
        assert!(format_metrics(&m).contains("position RMSE:        2.34 cm"));
    }
}
