//! The session's web server: the experimenter's console and the participant's survey page, on
//! the view's server ([`hrc_view::server::guarded`] and [`hrc_view::server::serve_router`]: the
//! same `Host` check, origin check, connection and time bounds, and headers).
//!
//! With a survey listener of its own (`--survey-listen`), that one serves only the survey's rows
//! (`/survey`, `/api/survey`, `/api/answer`, `/api/submit`): a tablet on the lab's network reaches
//! the questionnaire and nothing else, not the schedule, while the console stays on loopback.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the console: register and consent, the schedule, start and stop trials, exclude |
//! | `GET /survey` | the participant's survey page (a second screen or a tablet) |
//! | `GET /api/state` | the study, every participant with their trials, the running trial, the log |
//! | `POST /api/participants` | `{"code": "P07", "consent": true}` |
//! | `POST /api/exclude` | `{"participant": 3, "reason": "…"}` |
//! | `POST /api/start` | `{"participant": 3, "position": 0}`: the cell runs it, recording |
//! | `POST /api/stop` | the experimenter's stop of the running trial |
//! | `GET /api/survey` | the survey open now, if any, with the answers so far (not the algorithm) |
//! | `POST /api/answer` | `{"participant": 3, "position": 0, "item": "q1", "value": 6}`, kept at once |
//! | `POST /api/submit` | `{"participant": 3, "position": 0}`: refused while an item is unanswered |
//!
//! Every change is committed before it is answered: what the console shows as done survives the
//! process being killed.

use crate::db::{Db, DbError, Finish, Start};
use axum::Router;
use axum::extract::{Json, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use hrc_survey::Questionnaire;
use hrc_view::server::{Limits, Stats, guarded, refuse, same_origin, serve_router};
use serde::{Deserialize, Serialize};
use std::future::Future;
use std::path::PathBuf;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use tokio::net::TcpListener;
use tokio::sync::watch;

const CONSOLE: &str = include_str!("console.html");
const CONSOLE_JS: &str = include_str!("console.js");
const SURVEY: &str = include_str!("survey.html");
const SURVEY_JS: &str = include_str!("survey.js");

/// What a trial gave.
#[derive(Clone, Debug, Default)]
pub struct Ran {
    /// The task finished (every box tied and stamped) before the time limit.
    pub completed: bool,
    /// Ended by the experimenter's stop.
    pub stopped: bool,
    /// The paper's metrics, named as in `summary.json`.
    pub metrics: Option<serde_json::Value>,
    /// The recording's tracking quality.
    pub tracking: Option<serde_json::Value>,
}

pub type Running = Pin<Box<dyn Future<Output = Result<Ran, String>> + Send>>;

/// The cell the session runs trials on: with `start`'s algorithm, recording into `recording`,
/// until the task completes, its time runs out, or `stop` turns true.
pub trait Cell: Send + Sync + 'static {
    fn run(&self, start: Start, recording: PathBuf, stop: watch::Receiver<bool>) -> Running;
}

pub struct Session {
    /// A listener for the survey page alone (a tablet on the lab's network), so that the console
    /// can stay on loopback; the console serves the survey too.
    pub survey: Option<TcpListener>,
    pub db: Db,
    pub cell: Arc<dyn Cell>,
    /// Where recordings go.
    pub recordings: PathBuf,
    /// The live view's address, shown as a link.
    pub view_url: Option<String>,
    pub limits: Limits,
}

struct App {
    db: Mutex<Db>,
    cell: Arc<dyn Cell>,
    recordings: PathBuf,
    view_url: Option<String>,
    questionnaire: Questionnaire,
    /// The running trial's stop.
    stop: Mutex<Option<watch::Sender<bool>>>,
}

type Shared = State<Arc<App>>;

/// Serve the session on `listener` until the future is dropped.
pub async fn serve(listener: TcpListener, session: Session) -> std::io::Result<()> {
    let port = listener.local_addr()?.port();
    let questionnaire = session
        .db
        .questionnaire()
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    let limits = session.limits;
    let stats = Arc::new(Stats::default());
    let app = Arc::new(App {
        db: Mutex::new(session.db),
        cell: session.cell,
        recordings: session.recordings,
        view_url: session.view_url,
        questionnaire,
        stop: Mutex::new(None),
    });
    // The participant's page and what it calls: all a survey listener serves.
    let survey = || {
        Router::new()
            .route(
                "/survey",
                get(|| async { page(SURVEY, "text/html; charset=utf-8") }),
            )
            .route(
                "/survey.js",
                get(|| async { page(SURVEY_JS, "text/javascript; charset=utf-8") }),
            )
            .route("/api/survey", get(survey))
            .route("/api/answer", post(answer))
            .route("/api/submit", post(submit))
    };
    let console = survey()
        .route(
            "/",
            get(|| async { page(CONSOLE, "text/html; charset=utf-8") }),
        )
        .route(
            "/console.js",
            get(|| async { page(CONSOLE_JS, "text/javascript; charset=utf-8") }),
        )
        .route("/api/state", get(state))
        .route("/api/participants", post(register))
        .route("/api/exclude", post(exclude))
        .route("/api/start", post(start))
        .route("/api/stop", post(stop))
        .with_state(app.clone());
    let console = serve_router(
        listener,
        guarded(console, port, limits, stats.clone()),
        limits,
        stats.clone(),
    );
    match session.survey {
        None => console.await,
        Some(listener) => {
            let port = listener.local_addr()?.port();
            let survey = serve_router(
                listener,
                guarded(survey().with_state(app), port, limits, stats.clone()),
                limits,
                stats,
            );
            tokio::try_join!(console, survey).map(|_| ())
        }
    }
}

fn page(body: &'static str, kind: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

/// A database answer as HTTP: a refusal is the experimenter's to read (409), anything else the
/// lab's to fix (500), and either says what.
fn answer_of<T: Serialize>(r: Result<T, DbError>) -> Response {
    match r {
        Ok(v) => Json(v).into_response(),
        Err(DbError::Refused(why)) => refuse(StatusCode::CONFLICT, why),
        Err(e) => {
            tracing::error!("the study database: {e}");
            refuse(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())
        }
    }
}

impl App {
    fn db(&self) -> std::sync::MutexGuard<'_, Db> {
        // A handler that panicked holding it left no transaction open (each is committed or
        // rolled back on drop): the database is as good as before.
        self.db.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[derive(Serialize)]
struct StateView {
    study: Option<crate::db::Study>,
    participants: Vec<crate::db::Participant>,
    running: Option<(i64, usize)>,
    survey_open: Option<(i64, usize)>,
    view_url: Option<String>,
    log: Vec<(f64, String)>,
    next_order: Vec<String>,
}

async fn state(State(app): Shared) -> Response {
    let db = app.db();
    let r = (|| {
        let participants = db.participants()?;
        let running = participants.iter().find_map(|p| {
            p.trials
                .iter()
                .find(|t| t.status == "running")
                .map(|t| (p.id, t.position))
        });
        let mut log = db.log_lines()?;
        let keep = log.len().saturating_sub(30);
        log.drain(..keep);
        Ok(StateView {
            study: db.study()?,
            next_order: hrc_core::design::order(participants.len() + 1)
                .iter()
                .map(|k| k.name().to_owned())
                .collect(),
            participants,
            running,
            survey_open: db.pending_survey()?.map(|s| (s.participant, s.position)),
            view_url: app.view_url.clone(),
            log,
        })
    })();
    answer_of(r)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RegisterBody {
    code: String,
    consent: bool,
}

async fn register(State(app): Shared, headers: HeaderMap, body: Json<RegisterBody>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    answer_of(app.db().register(&body.code, body.consent))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ExcludeBody {
    participant: i64,
    reason: String,
}

async fn exclude(State(app): Shared, headers: HeaderMap, body: Json<ExcludeBody>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    answer_of(app.db().exclude(body.participant, &body.reason))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrialBody {
    participant: i64,
    position: usize,
}

async fn start(State(app): Shared, headers: HeaderMap, body: Json<TrialBody>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    // The trial is running (and its recording named) in the database before the cell starts it.
    let started = app
        .db()
        .start(body.participant, body.position, &app.recordings);
    let s = match started {
        Ok(s) => s,
        Err(e) => return answer_of::<()>(Err(e)),
    };
    let (tx, rx) = watch::channel(false);
    *app.stop.lock().unwrap_or_else(|e| e.into_inner()) = Some(tx);
    let file = s.recording.clone();
    // Its own task: a trial that panics ends `failed` here rather than leave the study running.
    let running = tokio::spawn(app.cell.run(s.clone(), file.clone(), rx));
    let app2 = app.clone();
    let view = s.clone();
    tokio::spawn(async move {
        let ran = running
            .await
            .unwrap_or_else(|e| Err(format!("the trial's task ended abnormally: {e}")));
        let (status, completed, metrics, tracking, error) = match ran {
            Ok(ran) => (
                if ran.stopped { "stopped" } else { "done" },
                ran.completed,
                ran.metrics,
                ran.tracking,
                None,
            ),
            Err(why) => ("failed", false, None, None, Some(why)),
        };
        let finish = Finish {
            status,
            completed,
            recording: Some(file.display().to_string()),
            checksum: checksum(&file),
            metrics,
            tracking,
            error,
        };
        *app2.stop.lock().unwrap_or_else(|e| e.into_inner()) = None;
        if let Err(e) = app2.db().finish(s.participant, s.position, &finish) {
            tracing::error!("recording the end of a trial: {e}");
        }
    });
    answer_of::<Start>(Ok(view))
}

/// The file's checksum (xxh3-64, hex), so that a recording later found changed is noticed.
pub fn checksum(path: &std::path::Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    Some(format!(
        "xxh3-64:{:016x}",
        xxhash_rust::xxh3::xxh3_64(&bytes)
    ))
}

async fn stop(State(app): Shared, headers: HeaderMap) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    match app.stop.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
        Some(tx) => {
            let _ = tx.send(true);
            Json(serde_json::json!({"stopping": true})).into_response()
        }
        None => refuse(StatusCode::CONFLICT, "no trial is running"),
    }
}

#[derive(Serialize)]
struct SurveyView {
    open: bool,
    participant: Option<i64>,
    position: Option<usize>,
    /// "Trial 2 of 3": what the participant may see; never the algorithm.
    trial: Option<String>,
    items: Vec<ItemView>,
    scale: [i64; 2],
    labels: Option<[String; 2]>,
    answers: std::collections::BTreeMap<String, i64>,
}

#[derive(Serialize)]
struct ItemView {
    id: String,
    text: String,
}

async fn survey(State(app): Shared) -> Response {
    let q = &app.questionnaire;
    let pending = app.db().pending_survey();
    answer_of(pending.map(|p| {
        SurveyView {
            open: p.is_some(),
            participant: p.as_ref().map(|p| p.participant),
            position: p.as_ref().map(|p| p.position),
            trial: p.as_ref().map(|p| format!("trial {} of 3", p.position + 1)),
            items: q
                .items
                .iter()
                .map(|i| ItemView {
                    id: i.id.clone(),
                    text: i.text.clone(),
                })
                .collect(),
            scale: q.scale,
            labels: q.labels.clone(),
            answers: p
                .map(|p| p.answers.into_iter().collect())
                .unwrap_or_default(),
        }
    }))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnswerBody {
    participant: i64,
    position: usize,
    item: String,
    value: i64,
}

async fn answer(State(app): Shared, headers: HeaderMap, body: Json<AnswerBody>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    answer_of(
        app.db()
            .answer(body.participant, body.position, &body.item, body.value)
            .map(|()| serde_json::json!({"kept": true})),
    )
}

async fn submit(State(app): Shared, headers: HeaderMap, body: Json<TrialBody>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    answer_of(
        app.db()
            .submit(body.participant, body.position)
            .map(|()| serde_json::json!({"submitted": true})),
    )
}
