//! Reading a run's CSV files by column name: columns are found by their header names, so their order
//! does not matter and extra columns are ignored; a missing column, an unparsable field or a
//! malformed CSV line is a [`FileError`] naming the file, the line (1-based, the header is line 1) and
//! the column. An empty field is an unknown value (`None`).

use std::io::Read;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{FileError, WriteError};

/// Writes a CSV file at `path`: the header row `columns`, then one row per element of `rows`
/// (serialised by field, in the order `columns` names them).
pub(super) fn write_rows<T: Serialize>(
    path: &Path,
    columns: &[&str],
    rows: &[T],
) -> Result<(), WriteError> {
    let error = |e: csv::Error| WriteError {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_path(path)
        .map_err(error)?;
    w.write_record(columns).map_err(error)?;
    for r in rows {
        w.serialize(r).map_err(error)?;
    }
    w.flush().map_err(|source| WriteError {
        path: path.to_path_buf(),
        source,
    })
}

pub(super) fn open(path: &Path) -> Result<std::fs::File, FileError> {
    std::fs::File::open(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A CSV file with its header, for reading columns by name.
pub(super) struct Table<R: Read> {
    reader: csv::Reader<R>,
    path: PathBuf,
    header: csv::StringRecord,
    record: csv::StringRecord,
}

impl<R: Read> Table<R> {
    pub(super) fn new(reader: R, path: &Path) -> Result<Self, FileError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(reader);
        let header = reader
            .headers()
            .map_err(|source| FileError::csv(path, source))?
            .clone();
        Ok(Self {
            reader,
            path: path.to_path_buf(),
            header,
            record: csv::StringRecord::new(),
        })
    }

    pub(super) fn column(&self, name: &'static str) -> Result<Column, FileError> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|index| Column { index, name })
            .ok_or_else(|| FileError::MissingColumn {
                path: self.path.clone(),
                column: name.to_string(),
            })
    }

    /// The column `name` when the header has it (a column added to the format later, which older
    /// files lack).
    pub(super) fn optional_column(&self, name: &'static str) -> Option<Column> {
        self.column(name).ok()
    }

    /// `r0_m` … `r{N-1}_m`, in index order; an error when the indices have a gap.
    pub(super) fn radius_columns(&self) -> Result<Vec<Column>, FileError> {
        let mut found: Vec<(usize, usize)> = self
            .header
            .iter()
            .enumerate()
            .filter_map(|(col, h)| {
                let i = h
                    .strip_prefix('r')?
                    .strip_suffix("_m")?
                    .parse::<usize>()
                    .ok()?;
                Some((i, col))
            })
            .collect();
        found.sort_unstable();
        let mut out = Vec::with_capacity(found.len());
        for (expected, &(i, col)) in found.iter().enumerate() {
            if i != expected {
                return Err(FileError::MissingColumn {
                    path: self.path.clone(),
                    column: format!("r{expected}_m"),
                });
            }
            out.push(Column {
                index: col,
                name: "r{i}_m",
            });
        }
        Ok(out)
    }

    pub(super) fn next_record(&mut self) -> Result<Option<Record<'_>>, FileError> {
        match self.reader.read_record(&mut self.record) {
            Ok(false) => Ok(None),
            Ok(true) => Ok(Some(Record {
                record: &self.record,
                header: &self.header,
                path: &self.path,
                line: self.record.position().map_or(0, |p| p.line()),
            })),
            Err(source) => Err(FileError::csv(&self.path, source)),
        }
    }
}

pub(super) fn transpose<const N: usize>(
    columns: [Result<Column, FileError>; N],
) -> Result<[Column; N], FileError> {
    let mut out = [Column { index: 0, name: "" }; N];
    for (slot, c) in out.iter_mut().zip(columns) {
        *slot = c?;
    }
    Ok(out)
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Column {
    index: usize,
    name: &'static str,
}

pub(super) struct Record<'a> {
    record: &'a csv::StringRecord,
    header: &'a csv::StringRecord,
    path: &'a Path,
    line: u64,
}

impl Record<'_> {
    pub(super) fn text(&self, c: Column) -> &str {
        self.record.get(c.index).unwrap_or("")
    }

    fn column_name(&self, c: Column) -> String {
        self.header.get(c.index).unwrap_or(c.name).to_string()
    }

    pub(super) fn invalid(&self, c: Column, value: &str, message: &str) -> FileError {
        FileError::Field {
            path: self.path.to_path_buf(),
            line: self.line,
            column: self.column_name(c),
            value: value.to_string(),
            message: message.to_string(),
        }
    }

    pub(super) fn optional<T: std::str::FromStr + Finite>(
        &self,
        c: Column,
    ) -> Result<Option<T>, FileError> {
        let text = self.text(c);
        if text.is_empty() {
            return Ok(None);
        }
        match text.parse::<T>() {
            Ok(v) if v.finite() => Ok(Some(v)),
            Ok(_) => Err(self.invalid(c, text, "not a finite number")),
            Err(_) => Err(self.invalid(c, text, T::EXPECTED)),
        }
    }

    pub(super) fn required<T: std::str::FromStr + Finite>(
        &self,
        c: Column,
    ) -> Result<T, FileError> {
        self.optional(c)?
            .ok_or_else(|| self.invalid(c, "", "the field is empty"))
    }
}

/// Numbers a field can hold.
pub(super) trait Finite {
    const EXPECTED: &'static str;
    fn finite(&self) -> bool;
}

impl Finite for f64 {
    const EXPECTED: &'static str = "not a number";
    fn finite(&self) -> bool {
        self.is_finite()
    }
}

impl Finite for usize {
    const EXPECTED: &'static str = "not a non-negative integer";
    fn finite(&self) -> bool {
        true
    }
}

impl Finite for u64 {
    const EXPECTED: &'static str = "not a non-negative integer";
    fn finite(&self) -> bool {
        true
    }
}

impl Finite for u32 {
    const EXPECTED: &'static str = "not a non-negative integer below 2^32";
    fn finite(&self) -> bool {
        true
    }
}
