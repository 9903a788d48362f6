//! A rosbag2 SQLite (`.db3`) writer, a [`Recorder`] like [`super::mcap_write::McapRecorder`].
//!
//! Takes clouds, odometry and contours frame by frame; gives a `.db3` file in rosbag2's schema
//! (`topics`, `messages` with `timestamp_idx`, `message_definitions`, `schema`), messages in CDR
//! ([`super::msgs`]' encoders). All rows are written in one transaction committed by
//! [`Db3Recorder::finish`]; a recorder dropped without `finish` leaves an empty bag.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rusqlite::Connection;

use super::cdr::Encoder;
use super::recorder::Recorder;

/// A `.db3` writing error, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum Db3WriteError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: writing rosbag2 SQLite: {source}")]
    Sqlite {
        path: PathBuf,
        source: rusqlite::Error,
    },
}

const SCHEMA: &str = "
CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
INSERT INTO schema VALUES (4, 'jazzy');
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
  serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
  encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
  timestamp INTEGER NOT NULL, data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
BEGIN;
";

/// Writes a rosbag2 `.db3` message by message.
pub struct Db3Recorder {
    path: PathBuf,
    conn: Connection,
    topics: HashMap<String, i64>,
    definitions: Vec<String>,
    encoder: Encoder,
}

impl Db3Recorder {
    /// Creates `path` (replacing a file already there).
    pub fn create(path: &Path) -> Result<Self, Db3WriteError> {
        let err = |source| Db3WriteError::Sqlite {
            path: path.to_path_buf(),
            source,
        };
        if path.is_file() {
            std::fs::remove_file(path).map_err(|source| Db3WriteError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        }
        let conn = Connection::open(path).map_err(err)?;
        conn.execute_batch(SCHEMA).map_err(err)?;
        Ok(Self {
            path: path.to_path_buf(),
            conn,
            topics: HashMap::new(),
            definitions: Vec::new(),
            encoder: Encoder::new(),
        })
    }

    fn err(&self, source: rusqlite::Error) -> Db3WriteError {
        Db3WriteError::Sqlite {
            path: self.path.clone(),
            source,
        }
    }
}

impl Recorder for Db3Recorder {
    type Error = Db3WriteError;
    type TopicId = i64;

    fn topic(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &dyn Fn() -> String,
    ) -> Result<i64, Db3WriteError> {
        if let Some(&id) = self.topics.get(topic) {
            return Ok(id);
        }
        if !self.definitions.iter().any(|d| d == type_name) {
            self.conn
                .execute(
                    "INSERT INTO message_definitions (topic_type, encoding, \
                     encoded_message_definition, type_description_hash) VALUES (?1, 'ros2msg', ?2, '')",
                    (type_name, definition()),
                )
                .map_err(|e| self.err(e))?;
            self.definitions.push(type_name.to_string());
        }
        self.conn
            .execute(
                "INSERT INTO topics (name, type, serialization_format, offered_qos_profiles, \
                 type_description_hash) VALUES (?1, ?2, 'cdr', '', '')",
                (topic, type_name),
            )
            .map_err(|e| self.err(e))?;
        let id = self.conn.last_insert_rowid();
        self.topics.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_bytes(
        &mut self,
        topic_id: i64,
        time_ns: u64,
        data: &[u8],
    ) -> Result<(), Db3WriteError> {
        let t = i64::try_from(time_ns).unwrap_or(i64::MAX);
        let mut stmt = self
            .conn
            .prepare_cached("INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)")
            .map_err(|e| Db3WriteError::Sqlite {
                path: self.path.clone(),
                source: e,
            })?;
        stmt.execute((topic_id, t, data))
            .map_err(|e| Db3WriteError::Sqlite {
                path: self.path.clone(),
                source: e,
            })?;
        Ok(())
    }

    fn encoder(&mut self) -> &mut Encoder {
        &mut self.encoder
    }

    /// Commits the rows and closes the file.
    fn finish(self) -> Result<(), Db3WriteError> {
        self.conn
            .execute_batch("COMMIT;")
            .map_err(|e| self.err(e))?;
        let path = self.path.clone();
        self.conn
            .close()
            .map_err(|(_, source)| Db3WriteError::Sqlite { path, source })
    }
}
