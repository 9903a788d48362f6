//! Which storage reader opens a bag: rosbag2 directories (`metadata.yaml`, storage files `.mcap` or
//! `.db3`, split bags read in order), single `.mcap` / `.db3` files and ROS 1 `.bag` files, recognised
//! by extension, else by their first bytes. zstd-compressed rosbag2 bags (file and message mode, from
//! `metadata.yaml`) and single `NAME.mcap.zstd` / `NAME.db3.zstd` files are read through
//! [`super::compressed`]. [`crate::io::open`] calls [`open_bag`] first.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::bag::{ChainStore, MessageStore};
use super::compressed::{self, FileCompressed, MessageCompressed};
use super::{mcap_read, ros1bag, sqlite3};
use crate::io::ReadError;

/// A recording file kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum FileKind {
    Mcap,
    Sqlite,
    Ros1,
}

fn kind_by_extension(path: &Path) -> Option<FileKind> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "mcap" => Some(FileKind::Mcap),
        "db3" => Some(FileKind::Sqlite),
        "bag" => Some(FileKind::Ros1),
        _ => None,
    }
}

fn kind_by_magic(path: &Path) -> Result<Option<FileKind>, ReadError> {
    let mut head = [0u8; 16];
    let mut file = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut n = 0;
    while n < head.len() {
        match file.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(ReadError::io(path, e)),
        }
    }
    let head = &head[..n];
    Ok(if head.starts_with(b"\x89MCAP0\r\n") {
        Some(FileKind::Mcap)
    } else if head.starts_with(b"SQLite format 3\0") {
        Some(FileKind::Sqlite)
    } else if head.starts_with(b"#ROSBAG V") {
        Some(FileKind::Ros1)
    } else {
        None
    })
}

fn open_store(path: &Path, kind: FileKind) -> Result<Box<dyn MessageStore>, ReadError> {
    Ok(match kind {
        FileKind::Mcap => Box::new(mcap_read::McapStore::open(path)?),
        FileKind::Sqlite => Box::new(sqlite3::SqliteStore::open(path)?),
        FileKind::Ros1 => Box::new(ros1bag::Ros1Store::open(path)?),
    })
}

/// The storage files a rosbag2 `metadata.yaml` lists (`relative_file_paths`), in order, and the
/// bag's compression.
fn metadata_files(yaml: &Path) -> Result<(Vec<String>, Option<compressed::Mode>), ReadError> {
    let text = std::fs::read_to_string(yaml).map_err(|e| ReadError::io(yaml, e))?;
    if !text.contains("rosbag2_bagfile_information") {
        return Err(ReadError::malformed(
            yaml,
            "line 1",
            "not a rosbag2 metadata file (no rosbag2_bagfile_information)",
        ));
    }
    let mut files = Vec::new();
    let mut in_list = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("relative_file_paths:") {
            in_list = true;
            continue;
        }
        if in_list {
            if let Some(item) = t.strip_prefix("- ") {
                files.push(
                    item.trim()
                        .trim_matches(|c| c == '"' || c == '\'')
                        .to_string(),
                );
                continue;
            }
            in_list = false;
        }
    }
    let mode = compressed::mode_of(yaml, &text)?;
    Ok((files, mode))
}

/// The storage kind of a file-mode compressed file, `NAME.mcap.zstd` or `NAME.db3.zstd`.
fn kind_of_zstd(path: &Path) -> Option<FileKind> {
    let ext = path.extension()?.to_str()?;
    if !ext.eq_ignore_ascii_case("zstd") {
        return None;
    }
    kind_by_extension(Path::new(path.file_stem()?))
        .filter(|k| matches!(k, FileKind::Mcap | FileKind::Sqlite))
}

fn open_mcap(path: &Path) -> Result<Box<dyn MessageStore>, ReadError> {
    Ok(Box::new(mcap_read::McapStore::open(path)?))
}

fn open_sqlite(path: &Path) -> Result<Box<dyn MessageStore>, ReadError> {
    Ok(Box::new(sqlite3::SqliteStore::open(path)?))
}

/// A storage file of a bag compressed in `mode`.
fn open_compressed(
    path: &Path,
    kind: FileKind,
    mode: Option<compressed::Mode>,
) -> Result<Box<dyn MessageStore>, ReadError> {
    let opener: compressed::Opener = match kind {
        FileKind::Sqlite => open_sqlite,
        _ => open_mcap,
    };
    Ok(match mode {
        None => open_store(path, kind)?,
        Some(compressed::Mode::Message) => {
            Box::new(MessageCompressed::new(open_store(path, kind)?))
        }
        Some(compressed::Mode::File) => Box::new(FileCompressed::open(path, opener)?),
    })
}

/// The storage files of a rosbag2 directory: from `metadata.yaml`, else every `.mcap` / `.db3` in it.
type BagFiles = (Vec<(PathBuf, FileKind)>, Option<compressed::Mode>);

fn bag_dir_files(dir: &Path) -> Result<BagFiles, ReadError> {
    let yaml = dir.join("metadata.yaml");
    let mut out = Vec::new();
    let mut mode = None;
    if yaml.is_file() {
        let (names, m) = metadata_files(&yaml)?;
        mode = m;
        for name in names {
            let p = dir.join(&name);
            let by_name = if mode == Some(compressed::Mode::File) {
                kind_of_zstd(&p)
            } else {
                kind_by_extension(&p)
            };
            let kind = by_name
                .or(kind_by_magic(&p).ok().flatten())
                .filter(|k| matches!(k, FileKind::Mcap | FileKind::Sqlite))
                .ok_or_else(|| {
                    ReadError::malformed(
                        &yaml,
                        "relative_file_paths",
                        format!("{name}: not an .mcap or .db3 storage file"),
                    )
                })?;
            out.push((p, kind));
        }
    }
    if out.is_empty() {
        let mut found: Vec<(PathBuf, FileKind)> = std::fs::read_dir(dir)
            .map_err(|e| ReadError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter_map(|p| {
                kind_by_extension(&p)
                    .filter(|k| matches!(k, FileKind::Mcap | FileKind::Sqlite))
                    .map(|k| (p, k))
            })
            .collect();
        found.sort();
        out = found;
        // Storage files found without the metadata's list are not compressed as a whole.
        if mode == Some(compressed::Mode::File) {
            mode = None;
        }
    }
    Ok((out, mode))
}

/// Opens the bag storage at `path` (a rosbag2 directory, `.mcap`, `.db3` or `.bag` file) to list its
/// topics and stream raw messages; `Ok(None)` when `path` is not a bag.
pub fn open_bag(path: &Path) -> Result<Option<Box<dyn MessageStore>>, ReadError> {
    if path.is_dir() {
        let (files, mode) = bag_dir_files(path)?;
        if files.is_empty() {
            return Ok(None);
        }
        let mut stores = Vec::with_capacity(files.len());
        for (p, kind) in &files {
            stores.push(open_compressed(p, *kind, mode)?);
        }
        return Ok(Some(if stores.len() == 1 {
            stores.pop().expect("one store")
        } else {
            Box::new(ChainStore::new(stores))
        }));
    }
    if let Some(kind) = kind_of_zstd(path) {
        return open_compressed(path, kind, Some(compressed::Mode::File)).map(Some);
    }
    let kind = match kind_by_extension(path) {
        Some(k) => Some(k),
        None if path.is_file() => kind_by_magic(path)?,
        None => None,
    };
    match kind {
        None => Ok(None),
        Some(k) => open_store(path, k).map(Some),
    }
}
