//! `robot console` over real HTTP and WebSocket against real shared memory: refused without a
//! token on a non-loopback address, bad commands refused with their reason and nothing sent,
//! good ones arrive on `robot/command`, an unreachable goal is answered as such, commands are
//! rate-limited, and a stalled page does not hold up another one.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
mod console_common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use console_common::{console, node, split_map_configs, Console};
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Command, CommandKind, Odometry, ScanRecord, Status};
use shared_types::{Pose2, Stamp};

/// One HTTP/1.1 request; returns (status, body).
fn http(port: u16, method: &str, path: &str, headers: &[(&str, &str)], body: &str) -> (u16, String) {
    let mut stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut request = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\nContent-Length: {}\r\n", body.len());
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        request.push_str(&format!("Host: 127.0.0.1:{port}\r\n"));
    }
    for (k, v) in headers {
        request.push_str(&format!("{k}: {v}\r\n"));
    }
    request.push_str("\r\n");
    request.push_str(body);
    stream.write_all(request.as_bytes()).unwrap();
    let mut response = String::new();
    stream.read_to_string(&mut response).unwrap();
    let status = response.split_whitespace().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let body = response.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default();
    (status, body)
}

const JSON: (&str, &str) = ("Content-Type", "application/json");

fn post(c: &Console, body: &str, extra: &[(&str, &str)]) -> (u16, String) {
    let auth = c.token.as_ref().map(|t| format!("Bearer {t}"));
    let mut headers = vec![JSON];
    if let Some(a) = &auth {
        headers.push(("Authorization", a.as_str()));
    }
    headers.extend_from_slice(extra);
    http(c.port, "POST", "/api/command", &headers, body)
}

fn commands_received(sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, Command, ()>) -> Vec<Command> {
    // The hub sends within 10 ms of the answer; give it time to land.
    std::thread::sleep(Duration::from_millis(100));
    let mut out = Vec::new();
    while let Some(s) = sub.receive().unwrap() {
        out.push(*s.payload());
    }
    out
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn ws(port: u16, token: Option<&str>, origin: Option<&str>) -> Result<Ws, u16> {
    use tungstenite::client::IntoClientRequest;
    let url = format!("ws://127.0.0.1:{port}/ws{}", token.map(|t| format!("?token={t}")).unwrap_or_default());
    let mut request = url.into_client_request().unwrap();
    if let Some(o) = origin {
        request.headers_mut().insert("Origin", o.parse().unwrap());
    }
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    match tungstenite::client(request, tungstenite::stream::MaybeTlsStream::Plain(stream)) {
        Ok((socket, _)) => Ok(socket),
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(response))) => Err(response.status().as_u16()),
        Err(e) => panic!("WebSocket handshake: {e}"),
    }
}

/// The next frame of type `t` (other frames skipped), within 20 s.
fn next_frame(socket: &mut Ws, t: &str) -> serde_json::Value {
    let end = Instant::now() + Duration::from_secs(20);
    while Instant::now() < end {
        if let tungstenite::Message::Text(text) = socket.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            if v["t"] == t {
                return v;
            }
        }
    }
    panic!("no `{t}` frame within 20 s");
}

#[test]
fn non_loopback_needs_the_token_everywhere() {
    let c = console("0.0.0.0:0", None);
    let token = c.token.clone().expect("a console on 0.0.0.0 prints a generated token as a URL");
    assert!(c.stdout.iter().any(|l| l.contains(&format!("#token={token}"))), "{:?}", c.stdout);
    let node = node();
    let sub = open::<ipc::Service, Command>(&node, &c.prefix).unwrap().subscriber_builder().create().unwrap();

    // Connected over 127.0.0.1, but the console listens on every interface: the token counts.
    let (status, body) = http(c.port, "POST", "/api/command", &[JSON], r#"{"kind":"start"}"#);
    assert_eq!(status, 401, "{body}");
    assert!(body.contains("token"), "{body}");
    let (status, _) = http(c.port, "POST", "/api/command", &[JSON, ("Authorization", "Bearer 0123456789abcdef0123456789abcdeX")], r#"{"kind":"start"}"#);
    assert_eq!(status, 401);
    assert_eq!(ws(c.port, None, None).err(), Some(401));
    assert_eq!(ws(c.port, Some("wrong-token-0123456789"), None).err(), Some(401));
    assert_eq!(ws(c.port, Some(&token), Some("http://evil.example")).err(), Some(403));
    assert!(commands_received(&sub).is_empty(), "a refused request sent something");

    let mut socket = ws(c.port, Some(&token), Some(&format!("http://127.0.0.1:{}", c.port))).unwrap();
    let hello = next_frame(&mut socket, "hello");
    assert_eq!(hello["token_required"], true);
    let (status, body) = post(&c, r#"{"kind":"start"}"#, &[]);
    assert_eq!(status, 200, "{body}");
    let got = commands_received(&sub);
    assert_eq!(got.len(), 1);
    assert_eq!(CommandKind::from_u32(got[0].kind), Some(CommandKind::Start));
    // The page itself is public (it holds no data and no token).
    assert_eq!(http(c.port, "GET", "/", &[], "").0, 200);
}

#[test]
fn bad_commands_are_refused_with_their_reason_and_send_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let configs = split_map_configs(dir.path());
    let c = console("127.0.0.1:0", Some(&configs));
    assert!(c.token.is_none(), "loopback needs no token");
    let node = node();
    let sub = open::<ipc::Service, Command>(&node, &c.prefix).unwrap().subscriber_builder().create().unwrap();

    type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], u16, &'a str);
    let cases: &[Case] = &[
        ("not json", &[], 400, "bad command JSON"),
        (r#"{"kind":"goal","x":1.0,"y":1.0}"#, &[], 400, "needs `theta`"),
        (r#"{"kind":"goal","x":"1","y":1.0,"theta":0}"#, &[], 400, "bad command JSON"),
        (r#"{"kind":"goal","x":1e999,"y":1.0,"theta":0}"#, &[], 400, "bad command JSON"),
        (r#"{"kind":"jump"}"#, &[], 400, "unknown command kind"),
        (r#"{"kind":"goal","x":40.0,"y":1.0,"theta":0}"#, &[], 422, "outside the map"),
        (r#"{"kind":"goal","x":2.0,"y":1.0,"theta":0}"#, &[], 422, "not free"),
        (r#"{"kind":"pose","x":0.1,"y":1.0,"theta":0}"#, &[], 422, "initial pose"),
        (r#"{"kind":"teleop"}"#, &[], 501, "Manual state"),
        (r#"{"kind":"start"}"#, &[("Origin", "http://evil.example")], 403, "Origin"),
        (r#"{"kind":"start"}"#, &[("Host", "evil.example:8080")], 403, "Host"),
    ];
    for (body, extra, status, reason) in cases {
        let (got, text) = post(&c, body, extra);
        assert_eq!(got, *status, "{body}: {text}");
        assert!(text.contains(reason), "{body}: `{text}` does not say `{reason}`");
    }
    let (got, text) = http(c.port, "POST", "/api/command", &[], r#"{"kind":"start"}"#);
    assert_eq!((got, text.contains("application/json")), (415, true), "{text}");
    assert!(commands_received(&sub).is_empty(), "a refused command was sent");
    // Refused commands count against the rate limit too: let the bucket refill.
    std::thread::sleep(Duration::from_secs(2));

    // Without a robot pose the goal is sent with a note; with one in the other room it is refused.
    let (got, text) = post(&c, r#"{"kind":"goal","x":3.0,"y":1.0,"theta":0.5}"#, &[]);
    assert_eq!(got, 200, "{text}");
    assert!(text.contains("reachability not checked"), "{text}");
    let odometry = open::<ipc::Service, Odometry>(&node, &c.prefix).unwrap().publisher_builder().create().unwrap();
    let odo = Odometry { stamp: Stamp::now(), pose_in_map: Pose2::new(1.0, 1.0, 0.0), ..Default::default() };
    odometry.loan_uninit().unwrap().write_payload(odo).send().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let (got, text) = post(&c, r#"{"kind":"goal","x":3.0,"y":1.0,"theta":0.5}"#, &[]);
    assert_eq!(got, 422, "{text}");
    assert!(text.contains("unreachable"), "{text}");
    let (got, text) = post(&c, r#"{"kind":"goal","x":1.5,"y":1.2,"theta":0.25}"#, &[]);
    assert_eq!(got, 200, "{text}");
    let (got, text) = post(&c, r#"{"kind":"pose","x":1.0,"y":0.9,"theta":-0.5}"#, &[]);
    assert_eq!(got, 200, "{text}");
    let sent = commands_received(&sub);
    let kinds: Vec<_> = sent.iter().map(|c| (CommandKind::from_u32(c.kind), c.pose_in_map)).collect();
    assert_eq!(
        kinds,
        vec![
            (Some(CommandKind::SetGoal), Pose2::new(3.0, 1.0, 0.5)),
            (Some(CommandKind::SetGoal), Pose2::new(1.5, 1.2, 0.25)),
            (Some(CommandKind::SetInitialPose), Pose2::new(1.0, 0.9, -0.5)),
        ]
    );

    // Rate limit: a burst beyond the bucket is answered 429 and only the accepted ones go out.
    std::thread::sleep(Duration::from_secs(3));
    let answers: Vec<u16> = (0..25).map(|_| post(&c, r#"{"kind":"stop"}"#, &[]).0).collect();
    let accepted = answers.iter().filter(|&&s| s == 200).count();
    assert!(answers.contains(&429), "{answers:?}");
    assert!(answers.iter().all(|&s| s == 200 || s == 429), "{answers:?}");
    assert_eq!(commands_received(&sub).len(), accepted);
}

#[test]
fn live_frames_and_a_stalled_page_does_not_hold_up_another() {
    let c = console("127.0.0.1:0", None);
    let node = node();
    let mut stalled = ws(c.port, None, None).unwrap();
    let hello = next_frame(&mut stalled, "hello");
    assert_eq!((hello["map"]["width"].as_u64().unwrap() as usize) * (hello["map"]["height"].as_u64().unwrap() as usize), hello["map"]["cells"].as_str().unwrap().len());
    // From here on `stalled` is never read again.
    let mut reader = ws(c.port, None, None).unwrap();
    next_frame(&mut reader, "hello");
    let status = open::<ipc::Service, Status>(&node, &c.prefix).unwrap().publisher_builder().create().unwrap();
    let scans = open::<ipc::Service, ScanRecord>(&node, &c.prefix).unwrap().publisher_builder().create().unwrap();
    status.loan_uninit().unwrap().write_payload(Status { stamp: Stamp::now(), run_state: 2, overruns: 7, pose_in_map: Pose2::new(0.5, 1.0, 0.0), ..Default::default() }).send().unwrap();
    let mut state = next_frame(&mut reader, "state");
    for _ in 0..100 {
        if state["state"] == "following" {
            break;
        }
        state = next_frame(&mut reader, "state");
    }
    assert_eq!((&state["state"], &state["figures"]["overruns"]), (&serde_json::json!("following"), &serde_json::json!(7)));

    // Scans far beyond what the stalled socket's buffers hold; the reader sees the last one.
    let mut scan = Box::new(ScanRecord::EMPTY);
    scan.ranges_len = 682;
    scan.ranges_mm[..682].fill(1500);
    scan.angle_min = -2.0;
    scan.angle_increment = 0.006;
    scan.pose_in_map = Pose2::new(1.0, 1.0, 0.0);
    let last_seq = 600;
    let reader_thread = std::thread::spawn(move || {
        let end = Instant::now() + Duration::from_secs(60);
        let mut seen = 0;
        while seen < last_seq && Instant::now() < end {
            let v = next_frame(&mut reader, "scan");
            assert_eq!(v["points"].as_array().unwrap().len(), 2 * 682);
            seen = v["seq"].as_u64().unwrap();
        }
        seen
    });
    for seq in 1..=last_seq {
        scan.seq = seq;
        scans.loan_uninit().unwrap().write_payload(*scan).send().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(reader_thread.join().unwrap(), last_seq, "the reading page fell behind a stalled one");
    drop(stalled);
}
