//! The console in a real headless browser (Debian's `chromium` + `chromium-driver`, over
//! WebDriver with fantoccini) on a real simulator run: the page draws the map and the robot
//! (DOM state and canvas pixels), the initial pose and the goal are set by pointer drags on the
//! map, start is pressed, and the page shows the robot reaching the goal. Screenshots go to
//! `target/tmp/console_*.png` for a person to look at.
//!
//! With `CI=true` a missing browser fails the test; elsewhere it is skipped with a note.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
mod console_common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::repo;
use console_common::console_with;
use fantoccini::actions::{InputSource, MouseActions, PointerAction, MOUSE_BUTTON_LEFT};
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{json, Value};
use shared_types::map::{load_map, OCCUPIED};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
/// The thesis start A (configs/scenarios/thesis_a_to_b.toml) and a goal on the way to B.
const START: (f64, f64, f64) = (0.5, 1.0, std::f64::consts::FRAC_PI_4);
const GOAL: (f64, f64, f64) = (2.0, 4.0, 0.0);

/// Children killed (rt-loop first: neutral duties) when the test ends, however it ends.
struct Processes(Vec<Child>);

impl Drop for Processes {
    fn drop(&mut self) {
        for child in self.0.iter_mut().rev() {
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            let end = Instant::now() + Duration::from_secs(3);
            while Instant::now() < end && !matches!(child.try_wait(), Ok(Some(_))) {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The process binaries beside `robot`, built from this tree in its profile
/// ([`common::ensure_siblings`], once per test process).
fn process_binary(name: &str) -> PathBuf {
    static BUILT: std::sync::Once = std::sync::Once::new();
    BUILT.call_once(common::ensure_siblings);
    PathBuf::from(env!("CARGO_BIN_EXE_robot")).with_file_name(name)
}

/// Spawns `program args…` and waits (60 s) for its stdout line starting with `ready`.
fn spawn_ready(program: &Path, args: &[&str], ready: &str, log: &Path, into: &mut Processes) -> String {
    let err = std::fs::File::create(log).unwrap();
    let mut child = Command::new(program).args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(err).spawn().unwrap();
    let stdout = child.stdout.take().unwrap();
    into.0.push(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let end = Instant::now() + Duration::from_secs(60);
    while let Ok(line) = rx.recv_timeout(end.saturating_duration_since(Instant::now())) {
        if line.starts_with(ready) {
            return line;
        }
    }
    panic!("{} never printed `{ready}`; see {}", program.display(), log.display());
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

async fn js(client: &Client, script: &str) -> Value {
    client.execute(script, vec![]).await.unwrap()
}

async fn data(client: &Client, key: &str) -> String {
    js(client, &format!("return document.body.dataset.{key} || ''")).await.as_str().unwrap_or("").to_string()
}

/// Waits until `data-<key>` satisfies `ok` (polling every 200 ms), or fails after `limit`.
async fn wait_data(client: &Client, key: &str, limit: Duration, ok: impl Fn(&str) -> bool) -> String {
    let end = Instant::now() + limit;
    loop {
        let value = data(client, key).await;
        if ok(&value) {
            return value;
        }
        if Instant::now() > end {
            let state = js(client, "return Object.assign({}, document.body.dataset)").await;
            panic!("data-{key} is `{value}` after {limit:?}; page state {state}");
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

async fn client_point(client: &Client, x: f64, y: f64) -> (f64, f64) {
    let p = js(client, &format!("return window.robotConsole.toClient({x}, {y})")).await;
    (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap())
}

/// Presses the mode button, then presses at (x, y) on the map and drags 60 px towards `theta`.
async fn drag_pose(client: &Client, mode: &str, (x, y, theta): (f64, f64, f64)) {
    client.find(Locator::Id(&format!("mode-{mode}"))).await.unwrap().click().await.unwrap();
    let (px, py) = client_point(client, x, y).await;
    let (ex, ey) = (px + 60.0 * theta.cos(), py - 60.0 * theta.sin());
    let drag = MouseActions::new("finger".into())
        .then(PointerAction::MoveTo { duration: None, x: px.round(), y: py.round() })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::MoveTo { duration: Some(Duration::from_millis(150)), x: (px + (ex - px) / 2.0).round(), y: (py + (ey - py) / 2.0).round() })
        .then(PointerAction::MoveTo { duration: Some(Duration::from_millis(150)), x: ex.round(), y: ey.round() })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    client.perform_actions(drag).await.unwrap();
    wait_data(client, "lastCommand", Duration::from_secs(10), |v| v.starts_with(mode)).await;
    let message = client.find(Locator::Id("message")).await.unwrap().text().await.unwrap();
    assert_eq!(data(client, "lastCommand").await, format!("{mode}:ok"), "{message}");
}

fn luminance(rgba: &Value) -> f64 {
    let c: Vec<f64> = rgba.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2]
}

async fn screenshot(client: &Client, name: &str) {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, client.screenshot().await.unwrap()).unwrap();
    eprintln!("console browser test: screenshot {}", path.display());
}

#[test]
fn page_drives_a_simulated_run_to_its_goal() {
    if !(Path::new(CHROMIUM).is_file() && Path::new(CHROMEDRIVER).is_file()) {
        let note = "console browser test: needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)";
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}: missing on CI");
        eprintln!("{note}; SKIPPED");
        return;
    }
    let prefix = common::unique_prefix("console-browser");
    let logs = tempfile::tempdir().unwrap();
    let configs = repo().join("configs/fast");
    let (robot_toml, scenario) = (configs.join("robot.toml"), repo().join("configs/scenarios/thesis_a_to_b.toml"));
    let mut processes = Processes(Vec::new());
    let link = logs.path().join("lidar");
    let ready = spawn_ready(
        &process_binary("sim"),
        &["--scenario", scenario.to_str().unwrap(), "--robot", robot_toml.to_str().unwrap(), "--prefix", &prefix, "--lidar-link", link.to_str().unwrap()],
        "sim: ready",
        &logs.path().join("sim.log"),
        &mut processes,
    );
    let lidar = ready.split_whitespace().find_map(|w| w.strip_prefix("lidar=")).unwrap().to_string();
    let perception_toml = configs.join("perception.toml");
    spawn_ready(
        &process_binary("perception"),
        &["run", "--config", perception_toml.to_str().unwrap(), "--robot", robot_toml.to_str().unwrap(), "--prefix", &prefix, "--device", &lidar],
        "perception: ready",
        &logs.path().join("perception.log"),
        &mut processes,
    );
    let rt_toml = configs.join("rt-loop.toml");
    spawn_ready(
        &process_binary("rt-loop"),
        &["--config", rt_toml.to_str().unwrap(), "--robot", robot_toml.to_str().unwrap(), "--prefix", &prefix, "--motor", "sim"],
        "rt-loop: ready",
        &logs.path().join("rt-loop.log"),
        &mut processes,
    );
    let console = console_with("127.0.0.1:0", Some(&configs), Some(&prefix), &[]);
    let driver_port = free_port();
    processes.0.insert(0, Command::new(CHROMEDRIVER).arg(format!("--port={driver_port}")).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap());

    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    runtime.block_on(async {
        let mut capabilities = serde_json::Map::new();
        capabilities.insert(
            "goog:chromeOptions".into(),
            json!({ "binary": CHROMIUM, "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars", "--window-size=412,1000"] }),
        );
        let end = Instant::now() + Duration::from_secs(30);
        let client = loop {
            let connector = hyper_util::client::legacy::connect::HttpConnector::new();
            match ClientBuilder::new(connector).capabilities(capabilities.clone()).connect(&format!("http://127.0.0.1:{driver_port}")).await {
                Ok(client) => break client,
                Err(e) if Instant::now() > end => panic!("chromedriver did not start a session: {e}"),
                Err(_) => tokio::time::sleep(Duration::from_millis(300)).await,
            }
        };
        client.goto(&format!("http://127.0.0.1:{}/", console.port)).await.unwrap();

        // The map and the robot are drawn: the page says so, and the canvas shows walls dark,
        // open floor light.
        wait_data(&client, "connection", Duration::from_secs(20), |v| v == "open").await;
        wait_data(&client, "mapDrawn", Duration::from_secs(20), |v| v == "1").await;
        drag_pose(&client, "pose", START).await;
        wait_data(&client, "robotDrawn", Duration::from_secs(20), |v| v == "1").await;
        wait_data(&client, "localized", Duration::from_secs(60), |v| v == "1").await;
        let (_, grid) = load_map(&repo().join("maps/lab.yaml")).unwrap();
        let (mut walls_dark, mut walls) = (0, 0);
        for iy in (0..grid.height as i64).step_by(7) {
            for ix in (0..grid.width as i64).step_by(7) {
                let solid = (-2..=2).all(|d: i64| grid.get(ix + d, iy) == Some(OCCUPIED) && grid.get(ix, iy + d) == Some(OCCUPIED));
                if solid {
                    let (x, y) = grid.cell_center(ix, iy);
                    walls += 1;
                    walls_dark += usize::from(luminance(&js(&client, &format!("return window.robotConsole.pixel({x}, {y})")).await) < 90.0);
                }
            }
        }
        assert!(walls > 10 && walls_dark * 10 >= walls * 8, "{walls_dark} of {walls} wall cells drawn dark");
        let floor = js(&client, "return window.robotConsole.pixel(1.0, 3.3)").await;
        assert!(luminance(&floor) > 200.0, "open floor at (1.0, 3.3) drawn {floor}");
        let robot = js(&client, &format!("return window.robotConsole.pixel({}, {})", START.0 + 0.1, START.1 - 0.05)).await;
        let rgb: Vec<f64> = robot.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert!(rgb[2] > rgb[0] + 40.0, "the robot's footprint is not drawn blue at the start: {robot}");
        screenshot(&client, "console_browser_start.png").await;

        drag_pose(&client, "goal", GOAL).await;
        wait_data(&client, "goal", Duration::from_secs(10), |v| !v.is_empty()).await;
        wait_data(&client, "rtPlan", Duration::from_secs(60), |v| v.parse::<u64>().is_ok_and(|id| id > 0)).await;
        let goal: Vec<f64> = data(&client, "goal").await.split(',').map(|v| v.parse().unwrap()).collect();
        assert!((goal[0] - GOAL.0).hypot(goal[1] - GOAL.1) < 0.02, "goal set by the drag: {goal:?}");
        assert!((goal[2] - GOAL.2).abs() < 0.05, "heading set by the drag: {goal:?}");
        client.find(Locator::Id("start")).await.unwrap().click().await.unwrap();
        wait_data(&client, "state", Duration::from_secs(30), |v| v != "waiting").await;
        tokio::time::sleep(Duration::from_secs(8)).await;
        screenshot(&client, "console_browser_driving.png").await;
        // On a loaded machine perception's heartbeat can come late and rt-loop faults (LOST); the
        // operator then presses Reset and Start on the page, as `robot run`'s supervisor would.
        let end = Instant::now() + Duration::from_secs(300);
        let mut resumes = 0;
        while data(&client, "state").await != "done" {
            assert!(Instant::now() < end, "the robot did not reach the goal within 300 s ({resumes} resumes)");
            if data(&client, "state").await == "fault" && data(&client, "localized").await == "1" && resumes < 30 {
                let reason = data(&client, "reason").await;
                assert!(reason == "heartbeat_lost" || reason == "pose_fix_lost", "fault {reason}");
                client.find(Locator::Id("reset")).await.unwrap().click().await.unwrap();
                tokio::time::sleep(Duration::from_millis(300)).await;
                client.find(Locator::Id("start")).await.unwrap().click().await.unwrap();
                resumes += 1;
            }
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
        eprintln!("console browser test: goal reached after {resumes} resume(s) from the page");
        wait_data(&client, "summary", Duration::from_secs(10), |v| v == "done").await;
        assert_eq!(data(&client, "state").await, "done");
        let summary = client.find(Locator::Id("summary")).await.unwrap().text().await.unwrap();
        assert!(summary.contains("outcome") && summary.contains("done"), "{summary}");
        let label = client.find(Locator::Id("state")).await.unwrap().text().await.unwrap();
        assert_eq!(label, "Goal reached");
        screenshot(&client, "console_browser_done.png").await;
        client.set_window_size(1280, 900).await.unwrap();
        tokio::time::sleep(Duration::from_millis(500)).await;
        screenshot(&client, "console_browser_wide.png").await;
        client.close().await.unwrap();
    });
    drop(console);
}
