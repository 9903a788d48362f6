//! The walking people of a simulated run, `person.csv` (docs/simulator.md, "A walking person").
//!
//! [`write_people`] takes [`PersonRow`]s (floor frame, as truth.csv: x forward, y left; (x, y) the
//! person's body centre on the floor) and writes the columns [`PERSON_COLUMNS`]: one row per person
//! per frame in which the person is in the room. They are clutter, not robots, so truth.csv and the
//! metrics never see them; this file says where they were.

use std::path::Path;

use serde::Serialize;

use super::WriteError;

/// The columns of `person.csv` (the fields of [`PersonRow`], in order).
pub const PERSON_COLUMNS: [&str; 6] =
    ["frame", "stamp_s", "person_id", "x_m", "y_m", "heading_rad"];

/// Where a person is in one frame, in the floor frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PersonRow {
    pub frame: usize,
    pub stamp_s: f64,
    /// Index in the scenario's `people`.
    pub person_id: u32,
    pub x_m: f64,
    pub y_m: f64,
    /// Walking direction.
    pub heading_rad: f64,
}

/// Writes `person.csv` (a header row, then the rows).
pub fn write_people(path: &Path, rows: &[PersonRow]) -> Result<(), WriteError> {
    super::table::write_rows(path, &PERSON_COLUMNS, rows)
}
