//! The study database: one SQLite file per study, the one place a participant's data lives.
//!
//! **Crash-safe.** Write-ahead logging with `synchronous = FULL`: a transaction the console has
//! confirmed (its HTTP answer is sent after the commit) survives the process being killed, and the
//! machine losing power. Every change is one transaction. A trial that was running when the
//! process died is marked `interrupted` when the database is next opened (its partial recording
//! is kept, and named in the log), and may be run again.
//!
//! **Versioned.** `PRAGMA user_version` is the schema's version; [`MIGRATIONS`] take any older
//! file to the current one in a transaction each, and a file from a newer hrc is refused.

use hrc_core::design;
use hrc_core::metrics::Metric;
use hrc_core::policy::PolicyKind;
use hrc_survey::{Questionnaire, Rating};
use rusqlite::{
    Connection, OpenFlags, OptionalExtension, Transaction, TransactionBehavior, params,
};
use serde::Serialize;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The schema, one step per version: `MIGRATIONS[v]` takes version `v` to `v + 1`.
pub const MIGRATIONS: &[&str] = &[
    // 1: the study, its participants, their schedule and trials, and their answers.
    "CREATE TABLE study (
        id INTEGER PRIMARY KEY CHECK (id = 1),
        name TEXT NOT NULL,
        scene_name TEXT NOT NULL,
        scene_toml TEXT NOT NULL,
        questionnaire_toml TEXT NOT NULL,
        design TEXT NOT NULL,
        created REAL NOT NULL
    );
    CREATE TABLE participant (
        id INTEGER PRIMARY KEY,
        code TEXT NOT NULL UNIQUE,
        consent_at REAL NOT NULL,
        excluded_reason TEXT,
        excluded_at REAL,
        created REAL NOT NULL
    );
    CREATE TABLE trial (
        participant INTEGER NOT NULL REFERENCES participant(id),
        position INTEGER NOT NULL,
        algorithm TEXT NOT NULL,
        status TEXT NOT NULL DEFAULT 'pending'
            CHECK (status IN ('pending', 'running', 'done', 'stopped', 'interrupted', 'failed')),
        attempts INTEGER NOT NULL DEFAULT 0,
        started REAL,
        ended REAL,
        completed INTEGER,
        recording TEXT,
        checksum TEXT,
        metrics TEXT,
        tracking TEXT,
        error TEXT,
        PRIMARY KEY (participant, position)
    );
    CREATE TABLE answer (
        participant INTEGER NOT NULL,
        position INTEGER NOT NULL,
        item TEXT NOT NULL,
        value INTEGER NOT NULL,
        at REAL NOT NULL,
        PRIMARY KEY (participant, position, item),
        FOREIGN KEY (participant, position) REFERENCES trial(participant, position)
    );
    CREATE TABLE survey (
        participant INTEGER NOT NULL,
        position INTEGER NOT NULL,
        submitted REAL NOT NULL,
        PRIMARY KEY (participant, position),
        FOREIGN KEY (participant, position) REFERENCES trial(participant, position)
    );
    CREATE TABLE log (
        id INTEGER PRIMARY KEY,
        at REAL NOT NULL,
        what TEXT NOT NULL
    );",
];

#[derive(Debug, thiserror::Error)]
pub enum DbError {
    #[error("the study database {path}: {source}")]
    Sqlite {
        path: PathBuf,
        source: rusqlite::Error,
    },
    #[error(
        "{path} has schema version {found}; this hrc knows up to {known}: it was written by a newer hrc"
    )]
    Newer {
        path: PathBuf,
        found: i64,
        known: usize,
    },
    #[error(
        "{path} is open in another hrc session (its lock {lock} is held): one session writes a study at a time"
    )]
    Locked { path: PathBuf, lock: PathBuf },
    #[error("{path}: {why}")]
    Io { path: PathBuf, why: String },
    #[error(
        "{path} has schema version {found}, older than this hrc's {known}: open it once with `hrc people session` to migrate it"
    )]
    Older {
        path: PathBuf,
        found: i64,
        known: usize,
    },
    #[error("{0}")]
    Refused(String),
    #[error("the stored {what} is not valid: {why}")]
    Corrupt { what: &'static str, why: String },
}

pub type Result<T> = std::result::Result<T, DbError>;

/// The database at `path`'s error, with the path.
fn sqlite(path: &Path) -> impl Fn(rusqlite::Error) -> DbError + Copy + '_ {
    move |source| DbError::Sqlite {
        path: path.to_owned(),
        source,
    }
}

fn refused<T>(why: impl Into<String>) -> Result<T> {
    Err(DbError::Refused(why.into()))
}

fn log_to(conn: &Connection, what: &str) -> rusqlite::Result<()> {
    conn.execute(
        "INSERT INTO log (at, what) VALUES (?1, ?2)",
        params![now(), what],
    )
    .map(|_| ())
}

/// A participant's code as part of a file name.
fn file_safe(code: &str) -> String {
    code.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The study, as it was set up.
#[derive(Clone, Debug, Serialize)]
pub struct Study {
    pub name: String,
    pub scene_name: String,
    #[serde(skip)]
    pub scene_toml: String,
    #[serde(skip)]
    pub questionnaire_toml: String,
    pub design: String,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Participant {
    pub id: i64,
    /// The lab's pseudonym, never a name.
    pub code: String,
    /// In registration order, 1-based: the schedule's row.
    pub number: usize,
    pub consent_at: f64,
    pub excluded: Option<String>,
    pub trials: Vec<Trial>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trial {
    pub position: usize,
    pub algorithm: PolicyKind,
    pub status: String,
    pub attempts: u32,
    pub completed: Option<bool>,
    pub recording: Option<String>,
    pub checksum: Option<String>,
    pub metrics: Option<serde_json::Value>,
    pub tracking: Option<serde_json::Value>,
    pub error: Option<String>,
    pub surveyed: bool,
}

/// A trial about to run: what the cell must do, and where it records.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Start {
    pub participant: i64,
    pub code: String,
    pub number: usize,
    pub position: usize,
    pub algorithm: PolicyKind,
    pub attempt: u32,
    /// Where the trial records: unique to the participant, trial and attempt.
    pub recording: PathBuf,
}

/// How a trial ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Finish {
    /// `done` (the task completed or its time ran out), `stopped` (the experimenter) or `failed`.
    pub status: &'static str,
    pub completed: bool,
    pub recording: Option<String>,
    pub checksum: Option<String>,
    pub metrics: Option<serde_json::Value>,
    pub tracking: Option<serde_json::Value>,
    pub error: Option<String>,
}

/// The survey the participant's screen should show: the earliest finished trial, of a
/// participant still in the study, without a submitted survey.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PendingSurvey {
    pub participant: i64,
    pub position: usize,
    /// What was answered so far (a reload shows it again).
    pub answers: Vec<(String, i64)>,
}

/// One rating, with the trial it follows.
#[derive(Clone, Debug, PartialEq)]
pub struct Rated {
    pub rating: Rating,
    pub position: usize,
    pub participant_id: i64,
}

pub struct Db {
    conn: Connection,
    path: PathBuf,
    /// The writer's lock (`<db>.lock`), held while this is open; `None` read-only.
    _lock: Option<File>,
}

impl Db {
    /// Open (or create) the database at `path`, migrate it, and mark trials left running by a
    /// process that died as interrupted.
    pub fn open(path: &Path) -> Result<Self> {
        let lock_path = path.with_extension("lock");
        let lock = File::create(&lock_path).map_err(|e| DbError::Io {
            path: lock_path.clone(),
            why: e.to_string(),
        })?;
        if lock.try_lock().is_err() {
            return Err(DbError::Locked {
                path: path.to_owned(),
                lock: lock_path,
            });
        }
        let sql = sqlite(path);
        let conn = Connection::open(path).map_err(sql)?;
        conn.pragma_update(None, "journal_mode", "WAL")
            .map_err(sql)?;
        conn.pragma_update(None, "synchronous", "FULL")
            .map_err(sql)?;
        conn.pragma_update(None, "foreign_keys", "ON")
            .map_err(sql)?;
        conn.busy_timeout(std::time::Duration::from_secs(5))
            .map_err(sql)?;
        let mut db = Self {
            conn,
            path: path.to_owned(),
            _lock: Some(lock),
        };
        db.migrate()?;
        db.recover()?;
        Ok(db)
    }

    /// Open the database to read, beside a session that may be writing it: no migration, no
    /// recovery, no lock.
    pub fn open_read_only(path: &Path) -> Result<Self> {
        let sql = sqlite(path);
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(sql)?;
        conn.busy_timeout(std::time::Duration::from_secs(5))
            .map_err(sqlite(path))?;
        let db = Self {
            conn,
            path: path.to_owned(),
            _lock: None,
        };
        let found = db.version()?;
        let known = MIGRATIONS.len();
        if found > known as i64 {
            return Err(DbError::Newer {
                path: path.to_owned(),
                found,
                known,
            });
        }
        if found < known as i64 {
            return Err(DbError::Older {
                path: path.to_owned(),
                found,
                known,
            });
        }
        Ok(db)
    }

    /// One transaction, taken at once (no other writer can come between its reads and writes),
    /// committed if `f` succeeds and rolled back if not.
    fn write<T>(&mut self, f: impl FnOnce(&Transaction) -> Result<T>) -> Result<T> {
        let sql = sqlite(&self.path);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(&sql)?;
        let out = f(&tx)?;
        tx.commit().map_err(sql)?;
        Ok(out)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn sql(&self, source: rusqlite::Error) -> DbError {
        sqlite(&self.path)(source)
    }

    /// The schema version of the file.
    pub fn version(&self) -> Result<i64> {
        self.conn
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .map_err(|e| self.sql(e))
    }

    fn migrate(&mut self) -> Result<()> {
        let found = self.version()?;
        if found > MIGRATIONS.len() as i64 {
            return Err(DbError::Newer {
                path: self.path.clone(),
                found,
                known: MIGRATIONS.len(),
            });
        }
        for (v, step) in MIGRATIONS.iter().enumerate().skip(found as usize) {
            let sql = sqlite(&self.path);
            let tx = self
                .conn
                .transaction_with_behavior(TransactionBehavior::Exclusive)
                .map_err(sql)?;
            tx.execute_batch(step).map_err(sql)?;
            tx.pragma_update(None, "user_version", v as i64 + 1)
                .map_err(sql)?;
            tx.commit().map_err(sql)?;
        }
        Ok(())
    }

    fn recover(&mut self) -> Result<()> {
        let sql = sqlite(&self.path);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let left: Vec<(i64, i64, Option<String>)> = {
            let mut q = tx
                .prepare(
                    "SELECT participant, position, recording FROM trial WHERE status = 'running'",
                )
                .map_err(sql)?;
            q.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
                .map_err(sql)?
                .collect::<std::result::Result<_, _>>()
                .map_err(sql)?
        };
        for (p, pos, rec) in left {
            tx.execute(
                "UPDATE trial SET status = 'interrupted', ended = ?3, \
                 error = 'the session stopped while the trial ran' \
                 WHERE participant = ?1 AND position = ?2",
                params![p, pos, now()],
            )
            .map_err(sql)?;
            tx.execute(
                "INSERT INTO log (at, what) VALUES (?1, ?2)",
                params![
                    now(),
                    format!(
                        "participant {p}, trial {}: interrupted by a restart; its partial recording {} is kept",
                        pos + 1,
                        rec.as_deref().unwrap_or("(none)")
                    )
                ],
            )
            .map_err(sql)?;
        }
        tx.commit().map_err(sql)
    }

    /// Set the study up once; opening it again with another scene or questionnaire is refused,
    /// so a study's data never mixes two set-ups.
    pub fn set_up(&self, study: &Study) -> Result<Study> {
        match self.study()? {
            Some(have) => {
                if have.scene_toml != study.scene_toml {
                    return refused(format!(
                        "{} was set up with scene {:?}, not this one: a study keeps its scene (start a new database for another)",
                        self.path.display(),
                        have.scene_name
                    ));
                }
                if have.questionnaire_toml != study.questionnaire_toml {
                    return refused(format!(
                        "{} was set up with another questionnaire: a study keeps its questionnaire",
                        self.path.display()
                    ));
                }
                Ok(have)
            }
            None => {
                self.conn
                    .execute(
                        "INSERT INTO study (id, name, scene_name, scene_toml, questionnaire_toml, design, created) \
                         VALUES (1, ?1, ?2, ?3, ?4, ?5, ?6)",
                        params![
                            study.name,
                            study.scene_name,
                            study.scene_toml,
                            study.questionnaire_toml,
                            study.design,
                            now()
                        ],
                    )
                    .map_err(|e| self.sql(e))?;
                Ok(study.clone())
            }
        }
    }

    pub fn study(&self) -> Result<Option<Study>> {
        self.conn
            .query_row(
                "SELECT name, scene_name, scene_toml, questionnaire_toml, design FROM study WHERE id = 1",
                [],
                |r| {
                    Ok(Study {
                        name: r.get(0)?,
                        scene_name: r.get(1)?,
                        scene_toml: r.get(2)?,
                        questionnaire_toml: r.get(3)?,
                        design: r.get(4)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.sql(e))
    }

    /// The study's questionnaire, as stored.
    pub fn questionnaire(&self) -> Result<Questionnaire> {
        let study = self
            .study()?
            .ok_or_else(|| DbError::Refused("the study is not set up".into()))?;
        Questionnaire::from_toml(&study.questionnaire_toml).map_err(|e| DbError::Corrupt {
            what: "questionnaire",
            why: e.to_string(),
        })
    }

    /// Register a participant who has consented, with their schedule (the design's next order).
    pub fn register(&mut self, code: &str, consent: bool) -> Result<Participant> {
        let code = code.trim();
        if code.is_empty() || code.chars().count() > 64 || code.chars().any(char::is_control) {
            return refused("a participant's code is 1 to 64 printable characters");
        }
        if !consent {
            return refused("consent must be recorded before a participant is registered");
        }
        let sql = sqlite(&self.path);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let taken: bool = tx
            .query_row(
                "SELECT EXISTS (SELECT 1 FROM participant WHERE code = ?1)",
                [code],
                |r| r.get(0),
            )
            .map_err(sql)?;
        if taken {
            return refused(format!("participant {code:?} is registered already"));
        }
        let n: i64 = tx
            .query_row("SELECT COUNT(*) FROM participant", [], |r| r.get(0))
            .map_err(sql)?;
        let t = now();
        tx.execute(
            "INSERT INTO participant (code, consent_at, created) VALUES (?1, ?2, ?2)",
            params![code, t],
        )
        .map_err(sql)?;
        let id = tx.last_insert_rowid();
        for (pos, k) in design::order(n as usize + 1).iter().enumerate() {
            tx.execute(
                "INSERT INTO trial (participant, position, algorithm) VALUES (?1, ?2, ?3)",
                params![id, pos as i64, k.name()],
            )
            .map_err(sql)?;
        }
        tx.execute(
            "INSERT INTO log (at, what) VALUES (?1, ?2)",
            params![
                t,
                format!("participant {code:?} registered, consent recorded")
            ],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)?;
        self.participant(id)
    }

    /// Mark a participant as excluded (non-compliance), with why. Their data stay, out of the
    /// analysis.
    pub fn exclude(&mut self, id: i64, reason: &str) -> Result<()> {
        let reason = reason.trim();
        if reason.is_empty() {
            return refused("an exclusion needs its reason");
        }
        let path = self.path.clone();
        let sql = sqlite(&path);
        self.write(|tx| {
            let n = tx
                .execute(
                    "UPDATE participant SET excluded_reason = ?2, excluded_at = ?3 WHERE id = ?1",
                    params![id, reason, now()],
                )
                .map_err(sql)?;
            if n == 0 {
                return refused(format!("no participant {id}"));
            }
            log_to(tx, &format!("participant {id} excluded: {reason}")).map_err(sql)
        })
    }

    /// The log, oldest first.
    pub fn log_lines(&self) -> Result<Vec<(f64, String)>> {
        let mut q = self
            .conn
            .prepare("SELECT at, what FROM log ORDER BY id")
            .map_err(|e| self.sql(e))?;
        q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .map_err(|e| self.sql(e))?
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| self.sql(e))
    }

    pub fn participant(&self, id: i64) -> Result<Participant> {
        self.participants()?
            .into_iter()
            .find(|p| p.id == id)
            .ok_or_else(|| DbError::Refused(format!("no participant {id}")))
    }

    /// Every participant with their schedule and trials, in registration order.
    pub fn participants(&self) -> Result<Vec<Participant>> {
        let sql = |e| self.sql(e);
        let mut q = self
            .conn
            .prepare("SELECT id, code, consent_at, excluded_reason FROM participant ORDER BY id")
            .map_err(sql)?;
        let mut out: Vec<Participant> = q
            .query_map([], |r| {
                Ok(Participant {
                    id: r.get(0)?,
                    code: r.get(1)?,
                    number: 0,
                    consent_at: r.get(2)?,
                    excluded: r.get(3)?,
                    trials: vec![],
                })
            })
            .map_err(sql)?
            .collect::<std::result::Result<_, _>>()
            .map_err(sql)?;
        let mut q = self
            .conn
            .prepare(
                "SELECT t.position, t.algorithm, t.status, t.attempts, t.completed, t.recording, \
                 t.checksum, t.metrics, t.tracking, t.error, \
                 EXISTS (SELECT 1 FROM survey s WHERE s.participant = t.participant AND s.position = t.position) \
                 FROM trial t WHERE t.participant = ?1 ORDER BY t.position",
            )
            .map_err(sql)?;
        for (i, p) in out.iter_mut().enumerate() {
            p.number = i + 1;
            let rows = q
                .query_map([p.id], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, u32>(3)?,
                        r.get::<_, Option<bool>>(4)?,
                        r.get::<_, Option<String>>(5)?,
                        r.get::<_, Option<String>>(6)?,
                        r.get::<_, Option<String>>(7)?,
                        r.get::<_, Option<String>>(8)?,
                        r.get::<_, Option<String>>(9)?,
                        r.get::<_, bool>(10)?,
                    ))
                })
                .map_err(sql)?;
            for row in rows {
                let (pos, alg, status, attempts, completed, recording, checksum, m, t, error, s) =
                    row.map_err(sql)?;
                let json = |what, v: Option<String>| {
                    v.map(|v| {
                        serde_json::from_str(&v).map_err(|e| DbError::Corrupt {
                            what,
                            why: e.to_string(),
                        })
                    })
                    .transpose()
                };
                p.trials.push(Trial {
                    position: pos as usize,
                    algorithm: alg.parse().map_err(|e: hrc_core::policy::UnknownPolicy| {
                        DbError::Corrupt {
                            what: "algorithm",
                            why: e.to_string(),
                        }
                    })?,
                    status,
                    attempts,
                    completed,
                    recording,
                    checksum,
                    metrics: json("metrics", m)?,
                    tracking: json("tracking", t)?,
                    error,
                    surveyed: s,
                });
            }
        }
        Ok(out)
    }

    /// Start participant `id`'s trial at `position`, recording into `recordings`: it must be the
    /// next one, every earlier trial finished and surveyed, no trial running and no survey open
    /// anywhere (the survey page shows one participant's at a time), and the participant not
    /// excluded.
    pub fn start(&mut self, id: i64, position: usize, recordings: &Path) -> Result<Start> {
        let all = self.participants()?;
        if let Some(open) = self.pending_survey()? {
            let code = all
                .iter()
                .find(|p| p.id == open.participant)
                .map_or("?", |p| p.code.as_str());
            return refused(format!(
                "participant {code}'s survey of trial {} is open: it comes before any other trial",
                open.position.saturating_add(1)
            ));
        }
        if let Some((p, t)) = all.iter().find_map(|p| {
            p.trials
                .iter()
                .find(|t| t.status == "running")
                .map(|t| (p, t))
        }) {
            return refused(format!(
                "participant {}'s trial {} is running: stop it first",
                p.code,
                t.position.saturating_add(1)
            ));
        }
        let p = all
            .iter()
            .find(|p| p.id == id)
            .ok_or_else(|| DbError::Refused(format!("no participant {id}")))?;
        if let Some(why) = &p.excluded {
            return refused(format!("participant {} is excluded ({why})", p.code));
        }
        let t = p.trials.get(position).ok_or_else(|| {
            DbError::Refused(format!(
                "participant {} has no trial {}",
                p.code,
                position.saturating_add(1)
            ))
        })?;
        if let Some(before) = p.trials[..position]
            .iter()
            .find(|t| !(matches!(t.status.as_str(), "done" | "stopped") && t.surveyed))
        {
            return refused(format!(
                "participant {}'s trial {} comes first, and its survey ({}{})",
                p.code,
                before.position.saturating_add(1),
                before.status,
                if before.surveyed {
                    ", surveyed"
                } else {
                    ", not surveyed"
                }
            ));
        }
        if !matches!(t.status.as_str(), "pending" | "interrupted" | "failed") {
            return refused(format!(
                "participant {}'s trial {} is {} already",
                p.code,
                position.saturating_add(1),
                t.status
            ));
        }
        let attempt = t.attempts + 1;
        // The participant's id makes the name unique whatever two codes become in a file name.
        let recording = recordings.join(format!(
            "p{id}-{}-t{}-{}-a{attempt}.mcap",
            file_safe(&p.code),
            position.saturating_add(1),
            t.algorithm
        ));
        let start = Start {
            participant: id,
            code: p.code.clone(),
            number: p.number,
            position,
            algorithm: t.algorithm,
            attempt,
            recording,
        };
        let path = self.path.clone();
        let sql = sqlite(&path);
        self.write(|tx| {
            tx.execute(
                "UPDATE trial SET status = 'running', attempts = ?3, started = ?4, ended = NULL, \
                 error = NULL, recording = ?5 WHERE participant = ?1 AND position = ?2",
                params![
                    id,
                    position as i64,
                    attempt,
                    now(),
                    start.recording.display().to_string()
                ],
            )
            .map_err(sql)?;
            log_to(
                tx,
                &format!(
                    "participant {} trial {} ({}) started, attempt {attempt}, recording {}",
                    start.code,
                    position.saturating_add(1),
                    start.algorithm,
                    start.recording.display()
                ),
            )
            .map_err(sql)
        })?;
        Ok(start)
    }

    /// Record how the running trial ended.
    pub fn finish(&mut self, id: i64, position: usize, f: &Finish) -> Result<()> {
        let js = |v: &Option<serde_json::Value>| v.as_ref().map(|v| v.to_string());
        let path = self.path.clone();
        let sql = sqlite(&path);
        self.write(|tx| {
        let n = tx
            .execute(
                "UPDATE trial SET status = ?3, ended = ?4, completed = ?5, recording = COALESCE(?6, recording), \
                 checksum = ?7, metrics = ?8, tracking = ?9, error = ?10 \
                 WHERE participant = ?1 AND position = ?2 AND status = 'running'",
                params![
                    id,
                    position as i64,
                    f.status,
                    now(),
                    f.completed,
                    f.recording,
                    f.checksum,
                    js(&f.metrics),
                    js(&f.tracking),
                    f.error
                ],
            )
            .map_err(sql)?;
        if n == 0 {
            return refused(format!(
                "participant {id}'s trial {} is not running",
                position.saturating_add(1)
            ));
        }
        log_to(tx, &format!(
            "participant {id} trial {} {}{}",
            position.saturating_add(1),
            f.status,
            f.error
                .as_deref()
                .map_or(String::new(), |e| format!(": {e}"))
        )).map_err(sql)
        })
    }

    /// The survey to show now, if any.
    pub fn pending_survey(&self) -> Result<Option<PendingSurvey>> {
        for p in self.participants()? {
            if p.excluded.is_some() {
                continue;
            }
            if let Some(t) = p
                .trials
                .iter()
                .find(|t| matches!(t.status.as_str(), "done" | "stopped") && !t.surveyed)
            {
                let mut q = self
                    .conn
                    .prepare(
                        "SELECT item, value FROM answer WHERE participant = ?1 AND position = ?2 ORDER BY item",
                    )
                    .map_err(|e| self.sql(e))?;
                let answers = q
                    .query_map(params![p.id, t.position as i64], |r| {
                        Ok((r.get(0)?, r.get(1)?))
                    })
                    .map_err(|e| self.sql(e))?
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|e| self.sql(e))?;
                return Ok(Some(PendingSurvey {
                    participant: p.id,
                    position: t.position,
                    answers,
                }));
            }
        }
        Ok(None)
    }

    /// Keep one answer of the pending survey (each tap is kept: a reload loses nothing).
    pub fn answer(&self, id: i64, position: usize, item: &str, value: i64) -> Result<()> {
        let q = self.questionnaire()?;
        if !q.items.iter().any(|i| i.id == item) {
            return refused(format!("the questionnaire has no item {item:?}"));
        }
        if !q.on_scale(value) {
            return refused(format!(
                "{value} is outside the scale [{}, {}]",
                q.scale[0], q.scale[1]
            ));
        }
        match self.pending_survey()? {
            Some(s) if s.participant == id && s.position == position => {}
            _ => {
                return refused(format!(
                    "participant {id}'s trial {} has no survey open",
                    position.saturating_add(1)
                ));
            }
        }
        self.conn
            .execute(
                "INSERT INTO answer (participant, position, item, value, at) VALUES (?1, ?2, ?3, ?4, ?5) \
                 ON CONFLICT (participant, position, item) DO UPDATE SET value = excluded.value, at = excluded.at",
                params![id, position as i64, item, value, now()],
            )
            .map(|_| ())
            .map_err(|e| self.sql(e))
    }

    /// Submit the pending survey: refused unless every item is answered.
    pub fn submit(&mut self, id: i64, position: usize) -> Result<()> {
        let q = self.questionnaire()?;
        let pending = match self.pending_survey()? {
            Some(s) if s.participant == id && s.position == position => s,
            _ => {
                return refused(format!(
                    "participant {id}'s trial {} has no survey open",
                    position.saturating_add(1)
                ));
            }
        };
        let missing: Vec<&str> = q
            .items
            .iter()
            .filter(|i| !pending.answers.iter().any(|(a, _)| a == &i.id))
            .map(|i| i.id.as_str())
            .collect();
        if !missing.is_empty() {
            return refused(format!("not answered yet: {}", missing.join(", ")));
        }
        let path = self.path.clone();
        let sql = sqlite(&path);
        self.write(|tx| {
            tx.execute(
                "INSERT INTO survey (participant, position, submitted) VALUES (?1, ?2, ?3)",
                params![id, position as i64, now()],
            )
            .map_err(sql)?;
            log_to(
                tx,
                &format!(
                    "participant {id} survey {} submitted",
                    position.saturating_add(1)
                ),
            )
            .map_err(sql)
        })
    }

    /// Every submitted survey of participants still in the study, with whether its trial had a
    /// collision (from its metrics: any collision time or contact).
    pub fn ratings(&self) -> Result<Vec<Rated>> {
        let q = self.questionnaire()?;
        let mut out = vec![];
        for p in self.participants()? {
            if p.excluded.is_some() {
                continue;
            }
            for t in p.trials.iter().filter(|t| t.surveyed) {
                let mut stmt = self
                    .conn
                    .prepare(
                        "SELECT item, value FROM answer WHERE participant = ?1 AND position = ?2",
                    )
                    .map_err(|e| self.sql(e))?;
                let got: Vec<(String, i64)> = stmt
                    .query_map(params![p.id, t.position as i64], |r| {
                        Ok((r.get(0)?, r.get(1)?))
                    })
                    .map_err(|e| self.sql(e))?
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|e| self.sql(e))?;
                let answers = q
                    .items
                    .iter()
                    .map(|i| {
                        got.iter().find(|(k, _)| k == &i.id).map(|(_, v)| *v).ok_or(
                            DbError::Corrupt {
                                what: "survey",
                                why: format!(
                                    "participant {} trial {} lacks {}",
                                    p.code,
                                    t.position.saturating_add(1),
                                    i.id
                                ),
                            },
                        )
                    })
                    .collect::<Result<Vec<_>>>()?;
                out.push(Rated {
                    rating: Rating {
                        participant: p.code.clone(),
                        algorithm: t.algorithm,
                        collision: collided(t.metrics.as_ref()),
                        answers,
                    },
                    position: t.position,
                    participant_id: p.id,
                });
            }
        }
        Ok(out)
    }
}

/// Whether a trial's metrics show a collision: time in collision, or contact, above zero.
pub fn collided(metrics: Option<&serde_json::Value>) -> bool {
    let v = |k: Metric| {
        metrics
            .and_then(|m| m.get(k.name()))
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(0.0)
    };
    v(Metric::CollisionTimePct) > 0.0 || v(Metric::ContactS) > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study() -> Study {
        Study {
            name: "t".into(),
            scene_name: "gift-wrapping".into(),
            scene_toml: "scene".into(),
            questionnaire_toml: Questionnaire::paper_toml().into(),
            design: "williams-3".into(),
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hrc-db-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("study.sqlite")
    }

    fn done(db: &mut Db, id: i64, pos: usize) {
        db.start(id, pos, Path::new("rec")).unwrap();
        db.finish(
            id,
            pos,
            &Finish {
                status: "done",
                completed: true,
                recording: Some("r.mcap".into()),
                checksum: None,
                metrics: Some(serde_json::json!({"collision_time_pct": 0.5})),
                tracking: None,
                error: None,
            },
        )
        .unwrap();
    }

    #[test]
    fn a_session_in_order_with_surveys_between_trials() {
        let path = scratch("order");
        let mut db = Db::open(&path).unwrap();
        assert_eq!(db.version().unwrap(), MIGRATIONS.len() as i64);
        db.set_up(&study()).unwrap();
        assert!(
            db.register("p1", false).is_err(),
            "no consent, no participant"
        );
        let p = db.register("p1", true).unwrap();
        assert_eq!(p.trials.len(), 3);
        assert_eq!(
            p.trials.iter().map(|t| t.algorithm).collect::<Vec<_>>(),
            design::order(1)
        );
        assert!(db.register("p1", true).is_err(), "codes are unique");
        assert!(
            db.start(p.id, 1, Path::new("rec")).is_err(),
            "the first trial comes first"
        );
        done(&mut db, p.id, 0);
        let err = db.start(p.id, 1, Path::new("rec")).unwrap_err().to_string();
        assert!(err.contains("survey of trial 1 is open"), "{err}");
        // Nor may another participant's trial come before the open survey.
        let q = db.register("p2", true).unwrap();
        let err = db.start(q.id, 0, Path::new("rec")).unwrap_err().to_string();
        assert!(err.contains("p1's survey of trial 1 is open"), "{err}");
        for (j, item) in ["q1", "q2", "q3", "q4", "q5", "q6", "q7"]
            .iter()
            .enumerate()
        {
            db.answer(p.id, 0, item, 1 + j as i64 % 7).unwrap();
        }
        assert!(db.answer(p.id, 0, "q8", 9).is_err(), "off the scale");
        let err = db.submit(p.id, 0).unwrap_err().to_string();
        assert_eq!(err, "not answered yet: q8");
        db.answer(p.id, 0, "q8", 4).unwrap();
        db.answer(p.id, 0, "q8", 5).unwrap(); // a change of mind replaces
        db.submit(p.id, 0).unwrap();
        let r = db.ratings().unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].rating.answers, [1, 2, 3, 4, 5, 6, 7, 5]);
        assert!(r[0].rating.collision);
        db.start(p.id, 1, Path::new("rec")).unwrap();
        assert!(
            db.start(p.id, 2, Path::new("rec")).is_err(),
            "one trial at a time"
        );
        // A second writer is refused while this one has the study; a reader is not.
        assert!(matches!(Db::open(&path), Err(DbError::Locked { .. })));
        let reader = Db::open_read_only(&path).unwrap();
        assert_eq!(
            reader.participant(p.id).unwrap().trials[1].status,
            "running"
        );
    }

    #[test]
    fn a_restart_keeps_everything_and_interrupts_the_running_trial() {
        let path = scratch("restart");
        let id = {
            let mut db = Db::open(&path).unwrap();
            db.set_up(&study()).unwrap();
            let p = db.register("p1", true).unwrap();
            db.start(p.id, 0, Path::new("rec")).unwrap();
            p.id
            // Dropped without finishing: as a killed process leaves it.
        };
        let mut db = Db::open(&path).unwrap();
        let t = &db.participant(id).unwrap().trials[0];
        assert_eq!(t.status, "interrupted");
        assert_eq!(
            t.recording.as_deref(),
            Some("rec/p1-p1-t1-hindsight-a1.mcap")
        );
        assert!(
            db.log_lines()
                .unwrap()
                .iter()
                .any(|(_, l)| l.contains("interrupted"))
        );
        let again = db.start(id, 0, Path::new("rec")).unwrap();
        assert_eq!(again.attempt, 2);
        assert_eq!(again.recording, Path::new("rec/p1-p1-t1-hindsight-a2.mcap"));
        // Another set-up is refused.
        let mut other = study();
        other.scene_toml = "another".into();
        assert!(db.set_up(&other).is_err());
    }

    #[test]
    fn a_file_from_a_newer_hrc_is_refused() {
        let path = scratch("newer");
        {
            let c = Connection::open(&path).unwrap();
            c.pragma_update(None, "user_version", 99).unwrap();
        }
        let err = Db::open(&path).err().unwrap().to_string();
        assert!(err.contains("newer hrc"), "{err}");
    }
}
