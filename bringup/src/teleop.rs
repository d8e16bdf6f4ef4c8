//! `robot teleop`: drive by hand (issue 12). Interactive in a terminal (arrows/WASD change the
//! speed in steps, space stops, q quits with a Stop), or from a script (`--script FILE`, lines
//! `t v w`) for tests and repeatable drives. Either way teleop commands go out at a steady rate
//! (`--rate`, 20 Hz; rt-loop's deadman is 0.3 s), each followed by a `robot/rt_wake` notification
//! like every command of [`Link`].

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use crossterm::terminal;
use shared_types::channels::status::reason;
use shared_types::channels::CommandKind;
use shared_types::{Pose2, RunState};

use crate::link::{latest, Link};

/// Arguments of `robot teleop`.
#[derive(Debug, clap::Args)]
pub struct TeleopArgs {
    /// Drive from a script instead of the keyboard: one `t v w` per line (s since start, m/s,
    /// rad/s; `#` comments), each speed held until the next line's t; ends after the last line
    /// with a Stop.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// With `--script`: reset a `heartbeat_lost` fault once perception beats again, and drive
    /// on (a scripted drive on a loaded machine). Off by default: a fault stops the script,
    /// and a person decides whether the robot moves again.
    #[arg(long, requires = "script")]
    pub reset_heartbeat_faults: bool,
    /// Teleop commands per second (≥ 10: rt-loop's deadman is 0.3 s).
    #[arg(long, default_value_t = 20.0)]
    pub rate: f64,
    /// Forward speed change per key press (m/s).
    #[arg(long, default_value_t = 0.025)]
    pub step_linear: f64,
    /// Yaw-rate change per key press (rad/s).
    #[arg(long, default_value_t = 0.1)]
    pub step_angular: f64,
}

/// One script line: from `t` seconds on, drive at `v`, `w`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptStep {
    /// Seconds since the script started.
    pub t: f64,
    /// Forward speed (m/s).
    pub v: f64,
    /// Yaw rate (rad/s).
    pub w: f64,
}

/// Parses a teleop script; errors name the file and the line.
pub fn parse_script(name: &str, text: &str) -> Result<Vec<ScriptStep>> {
    let mut steps: Vec<ScriptStep> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let numbers: Option<Vec<f64>> = fields.iter().map(|f| f.parse::<f64>().ok().filter(|x| x.is_finite())).collect();
        let step = match numbers.as_deref() {
            Some([t, v, w]) => ScriptStep { t: *t, v: *v, w: *w },
            _ => bail!("{name}:{}: expected `t v w` (three finite numbers), got `{line}`", i + 1),
        };
        if step.t < 0.0 || steps.last().is_some_and(|last| step.t < last.t) {
            bail!("{name}:{}: t = {} s goes backwards (times must be ≥ 0 and not decrease)", i + 1, step.t);
        }
        steps.push(step);
    }
    if steps.is_empty() {
        bail!("{name}: no `t v w` lines");
    }
    Ok(steps)
}

/// The speed a script asks for `elapsed` seconds after its start; `None` once past its last line.
pub fn script_speed(steps: &[ScriptStep], elapsed: f64) -> Option<(f64, f64)> {
    let last = steps.last()?;
    if elapsed > last.t {
        return None;
    }
    let current = steps.iter().rev().find(|s| s.t <= elapsed).unwrap_or(&steps[0]);
    Some((current.v, current.w))
}

/// What a key press does to the requested speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeyAction {
    /// Drive at this (v, ω).
    Speed(f64, f64),
    /// Send Stop and leave.
    Quit,
    /// Not a teleop key.
    Ignore,
}

/// Applies one key to the speed `(v, w)` (steps from [`TeleopArgs`]).
pub fn apply_key(key: &KeyEvent, (v, w): (f64, f64), step_v: f64, step_w: f64) -> KeyAction {
    if key.kind == KeyEventKind::Release {
        return KeyAction::Ignore;
    }
    let ctrl_c = key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c');
    match key.code {
        _ if ctrl_c => KeyAction::Quit,
        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => KeyAction::Quit,
        KeyCode::Up | KeyCode::Char('w') | KeyCode::Char('W') => KeyAction::Speed(v + step_v, w),
        KeyCode::Down | KeyCode::Char('s') | KeyCode::Char('S') => KeyAction::Speed(v - step_v, w),
        KeyCode::Left | KeyCode::Char('a') | KeyCode::Char('A') => KeyAction::Speed(v, w + step_w),
        KeyCode::Right | KeyCode::Char('d') | KeyCode::Char('D') => KeyAction::Speed(v, w - step_w),
        KeyCode::Char(' ') => KeyAction::Speed(0.0, 0.0),
        _ => KeyAction::Ignore,
    }
}

/// Runs `robot teleop`.
pub fn teleop_command(prefix: &str, args: &TeleopArgs) -> Result<()> {
    if !(args.rate.is_finite() && (10.0..=200.0).contains(&args.rate)) {
        bail!("--rate {}: expected 10 … 200 commands per second (rt-loop's deadman is 0.3 s)", args.rate);
    }
    for (flag, step) in [("--step-linear", args.step_linear), ("--step-angular", args.step_angular)] {
        if !(step.is_finite() && step > 0.0 && step <= 1.0) {
            bail!("{flag} {step}: expected a step in (0, 1]");
        }
    }
    let script = match &args.script {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read the teleop script", path.display()))?;
            Some(parse_script(&path.display().to_string(), &text)?)
        }
        None => None,
    };
    if script.is_none() && !(std::io::stdin().is_terminal() && std::io::stdout().is_terminal()) {
        bail!("robot teleop needs a terminal for the keyboard (stdin and stdout must be a tty); to drive without one use --script FILE");
    }
    let mut link = Link::open(prefix)?;
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let result = match &script {
        Some(steps) => crate::teleop_script::drive_script(&mut link, prefix, steps, period, args.reset_heartbeat_faults),
        None => drive_keyboard(&mut link, args, period),
    };
    // Whatever happened, leave the robot stopped (Manual → Waiting, neutral at once).
    let stopped = link.send(CommandKind::Stop, Pose2::default());
    result.and(stopped)
}

/// Puts the terminal back however the keyboard loop ends.
struct RawMode;

impl Drop for RawMode {
    fn drop(&mut self) {
        let _ = terminal::disable_raw_mode();
        println!();
    }
}

fn drive_keyboard(link: &mut Link, args: &TeleopArgs, period: Duration) -> Result<()> {
    terminal::enable_raw_mode().context("cannot put the terminal into raw mode")?;
    let _raw = RawMode;
    print!("robot teleop: arrows/WASD change speed, space stops, q quits\r\n");
    let (mut v, mut w) = (0.0_f64, 0.0_f64);
    let (mut state, mut why, mut nearest) = ("?", reason::NONE, f64::NAN);
    let mut next = Instant::now();
    loop {
        // Keys until the next send; the send keeps its rate however fast keys come.
        while let Some(wait) = next.checked_duration_since(Instant::now()) {
            if !event::poll(wait).context("cannot read the keyboard")? {
                break;
            }
            if let Event::Key(key) = event::read().context("cannot read the keyboard")? {
                match apply_key(&key, (v, w), args.step_linear, args.step_angular) {
                    KeyAction::Speed(nv, nw) => (v, w) = (nv, nw),
                    KeyAction::Quit => return Ok(()),
                    KeyAction::Ignore => {}
                }
            }
        }
        // rt-loop clamps to its limits; refuse here only what it would reject as absurd.
        (v, w) = (v.clamp(-5.0, 5.0), w.clamp(-5.0, 5.0));
        link.send_teleop(v, w)?;
        next += period;
        if let Some(s) = latest(&link.status)? {
            state = RunState::from_u8(s.run_state).map_or("?", RunState::name);
            why = s.reason;
        }
        if let Some(s) = latest(&link.safety)? {
            nearest = s.nearest_m;
        }
        print!(
            "\r\x1b[2Kv {v:+.3} m/s  ω {w:+.3} rad/s  state {state} ({})  nearest {}",
            reason::name(why),
            if nearest.is_finite() { format!("{nearest:.2} m") } else { "—".to_string() }
        );
        std::io::stdout().flush().context("cannot write to the terminal")?;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn script_lines_parse_and_bad_ones_name_their_line() {
        let steps = parse_script("s.txt", "# drive\n0 0.1 0\n\n2.5 0 0.5  # turn\n4 0 0\n").unwrap();
        assert_eq!(steps.len(), 3);
        assert_eq!(script_speed(&steps, 0.0), Some((0.1, 0.0)));
        assert_eq!(script_speed(&steps, 3.0), Some((0.0, 0.5)));
        assert_eq!(script_speed(&steps, 4.0), Some((0.0, 0.0)));
        assert_eq!(script_speed(&steps, 4.1), None);
        let e = parse_script("s.txt", "0 0 0\n1 x 0\n").unwrap_err().to_string();
        assert!(e.contains("s.txt:2") && e.contains("`1 x 0`"), "{e}");
        let e = parse_script("s.txt", "1 0 0\n0.5 0 0\n").unwrap_err().to_string();
        assert!(e.contains("s.txt:2") && e.contains("backwards"), "{e}");
        assert!(parse_script("s.txt", "0 nan 0\n").is_err());
        assert!(parse_script("s.txt", "# nothing\n").unwrap_err().to_string().contains("no `t v w`"));
    }

    #[test]
    fn keys_step_the_speed_space_stops_q_quits() {
        let key = |code| KeyEvent::new(code, KeyModifiers::NONE);
        assert_eq!(apply_key(&key(KeyCode::Up), (0.0, 0.0), 0.1, 0.2), KeyAction::Speed(0.1, 0.0));
        assert_eq!(apply_key(&key(KeyCode::Char('s')), (0.1, 0.0), 0.1, 0.2), KeyAction::Speed(0.0, 0.0));
        assert_eq!(apply_key(&key(KeyCode::Char('a')), (0.0, 0.0), 0.1, 0.2), KeyAction::Speed(0.0, 0.2));
        assert_eq!(apply_key(&key(KeyCode::Right), (0.0, 0.2), 0.1, 0.2), KeyAction::Speed(0.0, 0.0));
        assert_eq!(apply_key(&key(KeyCode::Char(' ')), (0.3, 0.4), 0.1, 0.2), KeyAction::Speed(0.0, 0.0));
        assert_eq!(apply_key(&key(KeyCode::Char('q')), (0.3, 0.4), 0.1, 0.2), KeyAction::Quit);
        assert_eq!(apply_key(&KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL), (0.0, 0.0), 0.1, 0.2), KeyAction::Quit);
        assert_eq!(apply_key(&key(KeyCode::Char('x')), (0.0, 0.0), 0.1, 0.2), KeyAction::Ignore);
    }
}
