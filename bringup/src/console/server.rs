//! The HTTP side: the embedded page, `POST /api/command` and the live WebSocket `/ws`.
//! Every command and the upgrade pass [`Access::check`]; commands are rate-limited, parsed and
//! validated before the hub sends them, and a refusal is a 4xx whose body says why.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use serde_json::json;
use shared_types::channels::CommandKind;
use tokio::sync::broadcast::error::RecvError;

use super::auth::{Access, Refusal};
use super::hub::{lock, Outgoing, Shared};
use super::validate::{parse, Invalid, RateLimit, Validator};

/// A client whose socket takes longer than this to accept one frame is disconnected.
const SEND_TIMEOUT: Duration = Duration::from_secs(5);

const INDEX_HTML: &str = include_str!("../../console/index.html");
const APP_JS: &str = include_str!("../../console/app.js");
const STYLE_CSS: &str = include_str!("../../console/style.css");

/// What every handler shares.
pub struct App {
    /// Token, Origin and Host policy.
    pub access: Access,
    /// Frames from the hub.
    pub shared: Arc<Shared>,
    /// The `hello` frame (map, footprint), sent first on every connection.
    pub hello: Arc<str>,
    /// Commands to the hub thread, which owns the publisher.
    pub commands: std::sync::mpsc::Sender<Outgoing>,
    /// Pose and goal checks (the planner is not shared between threads while it plans).
    pub validator: Arc<Mutex<Validator>>,
    /// Commands per second, over all clients.
    pub limit: Mutex<RateLimit>,
}

/// The router of the console.
pub fn router(app: Arc<App>) -> Router {
    Router::new()
        .route("/", get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }))
        .route("/app.js", get(|| async { page(APP_JS, "text/javascript; charset=utf-8") }))
        .route("/style.css", get(|| async { page(STYLE_CSS, "text/css; charset=utf-8") }))
        .route("/api/command", post(command))
        .route("/ws", get(live))
        .with_state(app)
}

fn page(body: &'static str, content_type: &'static str) -> Response {
    let mut response = body.into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    // Nothing from anywhere else: the robot has no internet, and no other site may frame us.
    headers.insert(header::CONTENT_SECURITY_POLICY, HeaderValue::from_static("default-src 'self'; frame-ancestors 'none'"));
    headers.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    response
}

fn error(status: u16, message: &str) -> Response {
    let status = StatusCode::from_u16(status).unwrap_or(StatusCode::BAD_REQUEST);
    (status, [(header::CACHE_CONTROL, "no-store")], axum::Json(json!({ "error": message }))).into_response()
}

fn refusal(r: &Refusal) -> Response {
    tracing::warn!("console: refused: {r}");
    let status = match r {
        Refusal::Token => 401,
        Refusal::Origin(_) | Refusal::Host(_) => 403,
        Refusal::NoHost => 400,
    };
    error(status, &r.to_string())
}

fn header_str(headers: &HeaderMap, name: header::HeaderName) -> Option<&str> {
    headers.get(name).and_then(|v| v.to_str().ok())
}

fn check(app: &App, headers: &HeaderMap, token: Option<&str>) -> Result<(), Refusal> {
    app.access.check(token, header_str(headers, header::ORIGIN), header_str(headers, header::HOST))
}

async fn command(State(app): State<Arc<App>>, headers: HeaderMap, body: Bytes) -> Response {
    let bearer = header_str(&headers, header::AUTHORIZATION).and_then(|v| v.strip_prefix("Bearer "));
    if let Err(r) = check(&app, &headers, bearer) {
        return refusal(&r);
    }
    // A form post from another page cannot set this type without a CORS preflight.
    if !header_str(&headers, header::CONTENT_TYPE).is_some_and(|t| t.starts_with("application/json")) {
        return error(415, "commands are JSON: Content-Type: application/json");
    }
    if !lock(&app.limit).allow(Instant::now()) {
        return error(429, "too many commands: at most 10 at once and 5 per second");
    }
    match accept(&app, &body).await {
        Ok(reply) => (StatusCode::OK, axum::Json(reply)).into_response(),
        Err(e) => {
            tracing::warn!("console: command refused ({}): {}", e.status, e.message);
            error(e.status, &e.message)
        }
    }
}

/// Parses, validates and sends one command; the JSON answer or why not.
async fn accept(app: &Arc<App>, body: &[u8]) -> Result<serde_json::Value, Invalid> {
    let parsed = parse(body)?;
    let validator = app.validator.clone();
    let from = *lock(&app.shared.robot_pose);
    // The planner takes milliseconds: off the async thread.
    let note = tokio::task::spawn_blocking(move || {
        let mut v = lock(&validator);
        match parsed.kind {
            CommandKind::SetGoal => v.check_goal(parsed.pose_in_map, from),
            CommandKind::SetInitialPose => v.check_pose("initial pose", parsed.pose_in_map).map(|()| None),
            _ => Ok(None),
        }
    })
    .await
    .map_err(|e| Invalid { status: 500, message: format!("validation failed: {e}") })??;
    let (reply, answer) = tokio::sync::oneshot::channel();
    let unavailable = |m: String| Invalid { status: 503, message: m };
    app.commands
        .send(Outgoing { kind: parsed.kind, pose_in_map: parsed.pose_in_map, reply })
        .map_err(|_| unavailable("the console's robot link has stopped".into()))?;
    let seq = answer.await.map_err(|_| unavailable("the console's robot link has stopped".into()))?.map_err(unavailable)?;
    let p = parsed.pose_in_map;
    tracing::info!("console: sent {:?} ({:.3}, {:.3}, {:.3}) seq {seq}", parsed.kind, p.x, p.y, p.theta);
    Ok(json!({ "sent": format!("{:?}", parsed.kind), "seq": seq, "pose": [p.x, p.y, p.theta], "note": note }))
}

async fn live(State(app): State<Arc<App>>, headers: HeaderMap, Query(query): Query<HashMap<String, String>>, upgrade: WebSocketUpgrade) -> Response {
    if let Err(r) = check(&app, &headers, query.get("token").map(String::as_str)) {
        return refusal(&r);
    }
    upgrade.on_upgrade(move |socket| client(socket, app))
}

async fn send(socket: &mut WebSocket, frame: &str) -> bool {
    matches!(tokio::time::timeout(SEND_TIMEOUT, socket.send(Message::Text(frame.into()))).await, Ok(Ok(())))
}

/// One page: the stored frames first, then the live ones. A page that reads too slowly skips
/// frames (bounded ring) and is told how many; one that stops reading is disconnected.
async fn client(mut socket: WebSocket, app: Arc<App>) {
    let mut frames = app.shared.frames.subscribe();
    let stored = [lock(&app.shared.last_path).clone(), lock(&app.shared.last_state).clone(), lock(&app.shared.last_summary).clone()];
    if !send(&mut socket, &app.hello).await {
        return;
    }
    for frame in stored.into_iter().flatten() {
        if !send(&mut socket, &frame).await {
            return;
        }
    }
    loop {
        tokio::select! {
            frame = frames.recv() => match frame {
                Ok(frame) => if !send(&mut socket, &frame).await { break },
                Err(RecvError::Lagged(n)) => {
                    app.shared.dropped_frames.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
                    if !send(&mut socket, &json!({ "t": "dropped", "frames": n }).to_string()).await { break }
                }
                Err(RecvError::Closed) => break,
            },
            incoming = socket.recv() => match incoming {
                // The page sends nothing but pings (answered by axum) and its close.
                Some(Ok(Message::Close(_))) | Some(Err(_)) | None => break,
                Some(Ok(_)) => {}
            },
        }
    }
}
