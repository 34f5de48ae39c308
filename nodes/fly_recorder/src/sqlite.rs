//! rosbag2's `sqlite3` storage (the default from Foxy to Humble), read-only: a `.db3` file's
//! `topics` and `messages` tables (and, where the schema has them, `type_description_hash` and
//! `message_definitions`), read as rosbag2's `rosbag2_storage_default_plugins` writes them.
//!
//! Messages are read in pages ordered by `(timestamp, id)` (the `timestamp_idx` index every
//! schema version has), so a large bag is never held in memory.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rusqlite::{params, Connection, OpenFlags};

use crate::error::{BagError, BagResult};
use crate::reader::{BagMessage, MessageFilter, TopicInfo};

/// The first 16 bytes of every SQLite 3 database file.
pub(crate) const MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// Rows fetched per query while iterating.
const PAGE: i64 = 1024;

/// One open `.db3` file.
pub(crate) struct SqliteFile {
    /// The bag's file (for a file-compressed bag, the `.zstd` one).
    pub path: PathBuf,
    pub file_bytes: u64,
    /// The decompressed database of a file-compressed bag, removed when the bag is closed.
    _decompressed: Option<tempfile::TempPath>,
    /// Behind a lock so that an open bag can be shared between threads (the player's).
    conn: Mutex<Connection>,
    /// `topics.id` -> (name, type).
    topic_of: BTreeMap<i64, (Arc<str>, Arc<str>)>,
    pub topics: Vec<TopicInfo>,
    /// First and last message timestamp, ns.
    pub range: Option<(u64, u64)>,
}

fn damaged(path: &Path, e: impl std::fmt::Display) -> BagError {
    BagError::Damaged {
        path: path.to_owned(),
        reason: format!("sqlite3: {e}"),
        messages_read: 0,
        bytes_read: 0,
        file_bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
    }
}

/// Whether `table` has a column `column`.
fn has_column(conn: &Connection, table: &str, column: &str) -> rusqlite::Result<bool> {
    let mut st = conn.prepare(&format!("PRAGMA table_info({table})"))?;
    let names = st.query_map([], |r| r.get::<_, String>(1))?;
    for n in names {
        if n? == column {
            return Ok(true);
        }
    }
    Ok(false)
}

fn has_table(conn: &Connection, table: &str) -> rusqlite::Result<bool> {
    conn.query_row(
        "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = ?1",
        [table],
        |r| r.get::<_, i64>(0),
    )
    .map(|n| n > 0)
}

impl SqliteFile {
    /// Opens `path` read-only and reads its topics, message counts and time range.
    pub fn open(path: PathBuf) -> BagResult<Self> {
        Self::open_at(path, None)
    }

    /// Opens the database rosbag2 compressed whole into `path` (`<file>.db3.zstd`), given its
    /// decompressed bytes: they go to a temporary file (SQLite reads files).
    pub fn open_decompressed(path: PathBuf, db: &[u8]) -> BagResult<Self> {
        let mut tmp = tempfile::Builder::new()
            .prefix("flystand-bag-")
            .suffix(".db3")
            .tempfile()
            .map_err(|e| BagError::io(std::env::temp_dir(), e))?;
        std::io::Write::write_all(&mut tmp, db).map_err(|e| BagError::io(tmp.path(), e))?;
        Self::open_at(path, Some(tmp.into_temp_path()))
    }

    fn open_at(path: PathBuf, decompressed: Option<tempfile::TempPath>) -> BagResult<Self> {
        let file_bytes = match std::fs::metadata(&path) {
            Ok(m) => m.len(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(BagError::MissingFile { path })
            }
            Err(e) => return Err(BagError::io(path, e)),
        };
        let db_path = decompressed.as_ref().map_or(path.as_path(), |t| t.as_ref());
        let conn = Connection::open_with_flags(
            db_path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| damaged(&path, e))?;
        let mut file = SqliteFile {
            path,
            file_bytes,
            _decompressed: decompressed,
            conn: Mutex::new(conn),
            topic_of: BTreeMap::new(),
            topics: Vec::new(),
            range: None,
        };
        let loaded = file.load();
        loaded.map_err(|e| damaged(&file.path, e))??;
        Ok(file)
    }

    /// Reads the tables; the outer error is SQLite's, the inner one a foreign bag.
    fn load(&mut self) -> rusqlite::Result<BagResult<()>> {
        let guard = self
            .conn
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let conn = &*guard;
        for table in ["topics", "messages"] {
            if !has_table(conn, table)? {
                return Ok(Err(BagError::Foreign {
                    path: self.path.clone(),
                    field: "table",
                    value: format!("{table} (missing)"),
                    expected: "rosbag2's sqlite3 tables `topics` and `messages`",
                }));
            }
        }
        let hash_col = has_column(conn, "topics", "type_description_hash")?;
        let mut definitions: BTreeMap<String, String> = BTreeMap::new();
        if has_table(conn, "message_definitions")? {
            let mut st = conn.prepare(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
            )?;
            let rows = st.query_map([], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                ))
            })?;
            for row in rows {
                let (ty, encoding, def) = row?;
                if encoding == "ros2msg" {
                    definitions.insert(ty, def);
                }
            }
        }
        let mut counts: BTreeMap<i64, u64> = BTreeMap::new();
        {
            let mut st =
                conn.prepare("SELECT topic_id, count(*) FROM messages GROUP BY topic_id")?;
            let rows = st.query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, i64>(1)?)))?;
            for row in rows {
                let (id, n) = row?;
                counts.insert(id, n.max(0) as u64);
            }
        }
        let sql = if hash_col {
            "SELECT id, name, type, serialization_format, offered_qos_profiles, \
             type_description_hash FROM topics ORDER BY id"
        } else {
            "SELECT id, name, type, serialization_format, offered_qos_profiles, '' \
             FROM topics ORDER BY id"
        };
        let mut st = conn.prepare(sql)?;
        let rows = st.query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
                r.get::<_, String>(3)?,
                r.get::<_, String>(4)?,
                r.get::<_, String>(5)?,
            ))
        })?;
        for row in rows {
            let (id, name, type_name, format, qos, hash) = row?;
            if format != "cdr" {
                return Ok(Err(BagError::Unsupported {
                    path: self.path.clone(),
                    field: "serialization_format",
                    value: format!("{format} (topic {name})"),
                    expected: "cdr",
                }));
            }
            self.topic_of.insert(
                id,
                (Arc::from(name.as_str()), Arc::from(type_name.as_str())),
            );
            self.topics.push(TopicInfo {
                definition: definitions.get(&type_name).cloned().unwrap_or_default(),
                name,
                type_name,
                type_hash: hash,
                offered_qos_profiles: qos,
                serialization_format: format,
                message_count: counts.get(&id).copied().unwrap_or(0),
            });
        }
        drop(st);
        let (lo, hi): (Option<i64>, Option<i64>) = conn.query_row(
            "SELECT min(timestamp), max(timestamp) FROM messages",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        self.range = lo.zip(hi).map(|(a, b)| (a.max(0) as u64, b.max(0) as u64));
        Ok(Ok(()))
    }

    /// This file's messages matching `filter`, in `(timestamp, id)` order.
    pub fn cursor(&self, filter: &MessageFilter) -> SqliteCursor<'_> {
        SqliteCursor {
            file: self,
            filter: filter.clone(),
            after: None,
            page: VecDeque::new(),
            done: false,
        }
    }
}

/// Iterator over one `.db3` file's messages.
pub(crate) struct SqliteCursor<'a> {
    file: &'a SqliteFile,
    filter: MessageFilter,
    /// The last row read: (timestamp, id).
    after: Option<(i64, i64)>,
    page: VecDeque<BagMessage>,
    done: bool,
}

impl SqliteCursor<'_> {
    fn fetch(&mut self) -> rusqlite::Result<()> {
        let start = self
            .filter
            .start_ns
            .map_or(i64::MIN, |s| s.min(i64::MAX as u64) as i64);
        let end = self
            .filter
            .end_ns
            .map_or(i64::MAX, |e| e.min(i64::MAX as u64) as i64);
        let (ts, id) = self.after.unwrap_or((i64::MIN, i64::MIN));
        let conn = self
            .file
            .conn
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut st = conn.prepare_cached(
            "SELECT id, topic_id, timestamp, data FROM messages \
             WHERE (timestamp > ?1 OR (timestamp = ?1 AND id > ?2)) \
               AND timestamp >= ?3 AND timestamp < ?4 \
             ORDER BY timestamp, id LIMIT ?5",
        )?;
        let rows = st.query_map(params![ts, id, start, end, PAGE], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, i64>(2)?,
                r.get::<_, Vec<u8>>(3)?,
            ))
        })?;
        let mut n = 0;
        for row in rows {
            let (id, topic_id, timestamp, data) = row?;
            n += 1;
            self.after = Some((timestamp, id));
            // A message of a topic the table does not list is skipped, as rosbag2 does.
            let Some((topic, ty)) = self.file.topic_of.get(&topic_id) else {
                continue;
            };
            let t = timestamp.max(0) as u64;
            if !self.filter.accepts(topic, t) {
                continue;
            }
            self.page.push_back(BagMessage {
                topic: topic.clone(),
                type_name: ty.clone(),
                log_time_ns: t,
                // sqlite3 bags store one time per message: the receive time.
                publish_time_ns: t,
                sequence: 0,
                data,
            });
        }
        if n < PAGE {
            self.done = true;
        }
        Ok(())
    }

    pub fn next_message(&mut self) -> Option<BagResult<BagMessage>> {
        while self.page.is_empty() && !self.done {
            if let Err(e) = self.fetch() {
                self.done = true;
                return Some(Err(damaged(&self.file.path, e)));
            }
        }
        self.page.pop_front().map(Ok)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // test code

    use super::*;

    /// A bag file as rosbag2's sqlite3 plugin writes it (schema of Foxy/Galactic: no hash).
    fn write_db(path: &Path, rows: &[(i64, i64)]) {
        let mut c = Connection::open(path).unwrap();
        c.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
               serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
               timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             CREATE INDEX timestamp_idx ON messages (timestamp ASC);
             INSERT INTO topics VALUES (7, '/a', 'std_msgs/msg/String', 'cdr', '');
             INSERT INTO topics VALUES (9, '/b', 'std_msgs/msg/Empty', 'cdr', '');",
        )
        .unwrap();
        let tx = c.transaction().unwrap();
        {
            let mut st = tx
                .prepare("INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)")
                .unwrap();
            for (i, (topic, t)) in rows.iter().enumerate() {
                st.execute(params![topic, t, (i as u32).to_le_bytes().to_vec()])
                    .unwrap();
            }
        }
        tx.commit().unwrap();
    }

    fn all(f: &SqliteFile, filter: &MessageFilter) -> Vec<BagMessage> {
        let mut c = f.cursor(filter);
        std::iter::from_fn(|| c.next_message())
            .map(Result::unwrap)
            .collect()
    }

    #[test]
    fn messages_come_in_time_then_insertion_order_across_pages_with_filters() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("b_0.db3");
        // More rows than three pages; times out of insertion order, many equal (ties keep the
        // insertion order, as rosbag2's `ORDER BY timestamp` on its rowid-ordered table).
        let rows: Vec<(i64, i64)> = (0..3500)
            .map(|i| (if i % 3 == 0 { 9 } else { 7 }, (3500 - i) / 7 * 1000))
            .collect();
        write_db(&path, &rows);
        let f = SqliteFile::open(path).unwrap();
        let counts: Vec<(&str, u64)> = f
            .topics
            .iter()
            .map(|t| (t.name.as_str(), t.message_count))
            .collect();
        assert_eq!(counts, [("/a", 2333), ("/b", 1167)]);
        assert_eq!(f.range, Some((0, 500_000)));

        let got = all(&f, &MessageFilter::default());
        let mut want: Vec<(usize, &(i64, i64))> = rows.iter().enumerate().collect();
        want.sort_by_key(|(i, (_, t))| (*t, *i));
        assert_eq!(got.len(), want.len());
        for (m, (i, (topic, t))) in got.iter().zip(&want) {
            assert_eq!(m.log_time_ns, *t as u64);
            assert_eq!(m.data, (*i as u32).to_le_bytes());
            assert_eq!(&*m.topic, if *topic == 7 { "/a" } else { "/b" });
        }

        let filter = MessageFilter {
            topics: vec!["/b".into()],
            start_ns: Some(100_000),
            end_ns: Some(200_000),
        };
        let got = all(&f, &filter);
        let n = rows
            .iter()
            .filter(|(topic, t)| *topic == 9 && (100_000..200_000).contains(t))
            .count();
        assert!(n > 0);
        assert_eq!(got.len(), n);
        assert!(got.iter().all(|m| &*m.topic == "/b"
            && &*m.type_name == "std_msgs/msg/Empty"
            && (100_000..200_000).contains(&m.log_time_ns)));
    }

    #[test]
    fn a_file_that_is_not_a_rosbag2_database_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("x.db3");
        Connection::open(&path)
            .unwrap()
            .execute_batch("CREATE TABLE other(id INTEGER)")
            .unwrap();
        let e = SqliteFile::open(path.clone()).err().unwrap().to_string();
        assert!(e.contains("x.db3") && e.contains("topics (missing)"), "{e}");
        std::fs::write(&path, b"not a database at all, just text").unwrap();
        let e = SqliteFile::open(path).err().unwrap().to_string();
        assert!(e.contains("x.db3") && e.contains("sqlite3"), "{e}");
    }
}
