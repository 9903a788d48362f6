//! rosbag2 SQLite storage (`.db3`, the default before ROS 2 Iron) as a [`MessageStore`].
//!
//! Takes a `.db3` file with rosbag2's schema — `topics(id, name, type, serialization_format)` and
//! `messages(id, topic_id, timestamp, data)`; gives its topics with message counts and streams the
//! wanted topics' messages in (timestamp, id) order, as rosbag2 plays them, one row per query through
//! a keyset cursor on `timestamp_idx` (or in id order when the bag has no such index): memory holds
//! one message whatever the bag's length. The file is opened read-only and immutable, so bags on
//! read-only media read too.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags, OptionalExtension};

use super::bag::{MessageStore, RawMessage, TopicInfo};
use super::cdr::Encoding;
use crate::io::ReadError;

/// A rosbag2 `.db3` file.
pub struct SqliteStore {
    path: PathBuf,
    conn: Connection,
    topics: Vec<TopicInfo>,
    /// Database topic id of each topic.
    db_ids: Vec<i64>,
    by_db_id: HashMap<i64, usize>,
    span_ns: Option<(u64, u64)>,
    timestamp_index: bool,
    /// The query for the current wanted set, and that set.
    query: String,
    query_for: Vec<bool>,
    /// The last row read: (timestamp, id).
    last: Option<(i64, i64)>,
    rows_read: u64,
}

fn uri_of(path: &Path) -> String {
    let mut s = String::from("file:");
    for c in path.to_string_lossy().chars() {
        match c {
            '%' => s.push_str("%25"),
            '?' => s.push_str("%3f"),
            '#' => s.push_str("%23"),
            c => s.push(c),
        }
    }
    s.push_str("?immutable=1");
    s
}

impl SqliteStore {
    /// Opens a `.db3` file and lists its topics.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let err = |at: &str, e: rusqlite::Error| ReadError::malformed(path, at, e.to_string());
        let conn = Connection::open_with_flags(
            uri_of(path),
            OpenFlags::SQLITE_OPEN_READ_ONLY
                | OpenFlags::SQLITE_OPEN_URI
                | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| err("opening the database", e))?;
        let mut topics = Vec::new();
        let mut db_ids = Vec::new();
        {
            let mut stmt = conn
                .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
                .map_err(|e| err("table topics", e))?;
            let rows = stmt
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                    ))
                })
                .map_err(|e| err("table topics", e))?;
            for row in rows {
                let (id, name, type_name, format) = row.map_err(|e| err("table topics", e))?;
                db_ids.push(id);
                topics.push(TopicInfo {
                    name,
                    type_name,
                    encoding: match format.as_str() {
                        "cdr" => Some(Encoding::Cdr),
                        _ => None,
                    },
                    message_count: Some(0),
                });
            }
        }
        let by_db_id: HashMap<i64, usize> =
            db_ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
        {
            let mut stmt = conn
                .prepare("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")
                .map_err(|e| err("table messages", e))?;
            let rows = stmt
                .query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, i64>(1)?)))
                .map_err(|e| err("table messages", e))?;
            for row in rows {
                let (id, n) = row.map_err(|e| err("table messages", e))?;
                let i = *by_db_id.get(&id).ok_or_else(|| {
                    ReadError::malformed(
                        path,
                        "table messages",
                        format!("messages of topic id {id}, which table topics does not hold"),
                    )
                })?;
                topics[i].message_count = Some(n.max(0) as u64);
            }
        }
        let span_ns = conn
            .query_row(
                "SELECT MIN(timestamp), MAX(timestamp) FROM messages",
                [],
                |r| Ok((r.get::<_, Option<i64>>(0)?, r.get::<_, Option<i64>>(1)?)),
            )
            .map_err(|e| err("table messages", e))?;
        let span_ns = match span_ns {
            (Some(a), Some(b)) => Some((a.max(0) as u64, b.max(0) as u64)),
            _ => None,
        };
        let timestamp_index: bool = conn
            .query_row(
                "SELECT COUNT(*) FROM sqlite_master WHERE type = 'index' AND tbl_name = 'messages' \
                 AND sql LIKE '%(timestamp%'",
                [],
                |r| r.get::<_, i64>(0),
            )
            .map_err(|e| err("schema", e))?
            > 0;
        Ok(Self {
            path: path.to_path_buf(),
            conn,
            topics,
            db_ids,
            by_db_id,
            span_ns,
            timestamp_index,
            query: String::new(),
            query_for: Vec::new(),
            last: None,
            rows_read: 0,
        })
    }

    fn build_query(&mut self, wanted: &[bool]) {
        let ids: Vec<String> = self
            .db_ids
            .iter()
            .zip(wanted)
            .filter(|&(_, &w)| w)
            .map(|(id, _)| id.to_string())
            .collect();
        let set = ids.join(",");
        self.query = if self.timestamp_index {
            format!(
                "SELECT id, topic_id, timestamp, data FROM messages WHERE topic_id IN ({set}) \
                 AND (timestamp, id) > (?1, ?2) ORDER BY timestamp, id LIMIT 1"
            )
        } else {
            format!(
                "SELECT id, topic_id, timestamp, data FROM messages WHERE topic_id IN ({set}) \
                 AND id > ?2 AND ?1 = ?1 ORDER BY id LIMIT 1"
            )
        };
        self.query_for = wanted.to_vec();
    }
}

impl MessageStore for SqliteStore {
    fn path(&self) -> &Path {
        &self.path
    }

    fn format(&self) -> String {
        "rosbag2 SQLite (.db3)".into()
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn time_span_ns(&self) -> Option<(u64, u64)> {
        self.span_ns
    }

    fn details(&self) -> Vec<(String, String)> {
        vec![(
            "message order".into(),
            if self.timestamp_index {
                "timestamp, id".into()
            } else {
                "id (no timestamp index)".into()
            },
        )]
    }

    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError> {
        if self.query_for != wanted {
            self.build_query(wanted);
        }
        let (after_ts, after_id) = self.last.unwrap_or((i64::MIN, i64::MIN));
        let at = format!("table messages, after row {}", self.rows_read);
        let err = |e: rusqlite::Error| ReadError::malformed(&self.path, at.clone(), e.to_string());
        let mut stmt = self.conn.prepare_cached(&self.query).map_err(err)?;
        let row = stmt
            .query_row([after_ts, after_id], |r| {
                let id: i64 = r.get(0)?;
                let topic_id: i64 = r.get(1)?;
                let ts: i64 = r.get(2)?;
                let data = r.get_ref(3)?.as_blob()?;
                msg.data.clear();
                msg.data.extend_from_slice(data);
                Ok((id, topic_id, ts))
            })
            .optional()
            .map_err(err)?;
        drop(stmt);
        let Some((id, topic_id, ts)) = row else {
            return Ok(false);
        };
        self.rows_read += 1;
        self.last = Some((ts, id));
        msg.topic = *self.by_db_id.get(&topic_id).ok_or_else(|| {
            ReadError::malformed(&self.path, format!("message id {id}"), "unknown topic id")
        })?;
        msg.log_time_ns = ts.max(0) as u64;
        msg.at = format!("message id {id} (timestamp {ts} ns)");
        Ok(true)
    }
}
