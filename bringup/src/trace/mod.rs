//! `robot trace report <file> [--json] [--svg out.svg]`: latency figures and anomaly flags from a
//! recording's timing traces (definitions in `report.rs`, flags in `anomalies.rs`).

mod anomalies;
mod load;
mod report;
mod svg;

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};

pub use anomalies::Thresholds;
pub use load::load;
pub use report::{report, Report, Summary};

/// `robot trace …`.
#[derive(Debug, clap::Subcommand)]
pub enum TraceCommand {
    /// Latency percentiles, deadline misses, pose-fix latencies and anomalies of a recording.
    Report(ReportArgs),
}

/// Arguments of `robot trace report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Print the report as JSON (stable field names, durations in ns).
    #[arg(long)]
    pub json: bool,
    /// Also write the plots (time plot and histograms) to this SVG file.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// A pose fix is stale when older than this at a cycle (s).
    #[arg(long, default_value_t = 1.5)]
    pub stale_fix_s: f64,
    /// A wake-up is late when later than this after its deadline (µs).
    #[arg(long, default_value_t = 200.0)]
    pub late_wake_us: f64,
    /// Consecutive late wake-ups that make a burst.
    #[arg(long, default_value_t = 5)]
    pub burst_cycles: usize,
}

/// Runs a `robot trace` subcommand.
pub fn trace_command(command: &TraceCommand) -> Result<()> {
    match command {
        TraceCommand::Report(args) => report_command(args),
    }
}

fn report_command(args: &ReportArgs) -> Result<()> {
    if !(args.stale_fix_s.is_finite() && args.stale_fix_s > 0.0 && args.late_wake_us.is_finite() && args.late_wake_us >= 0.0) {
        bail!("--stale-fix-s must be > 0 and --late-wake-us ≥ 0");
    }
    let thresholds = Thresholds {
        stale_fix_ns: (args.stale_fix_s * 1e9).round() as u64,
        late_wake_ns: (args.late_wake_us * 1e3).round() as u64,
        burst_min_cycles: args.burst_cycles.max(1),
    };
    let trace = load(&args.file)?;
    if let Some(warning) = &trace.warning {
        eprintln!("robot: warning: {warning}");
    }
    let report = report(&args.file.display().to_string(), &trace, &thresholds);
    if let Some(path) = &args.svg {
        std::fs::write(path, svg::render(&report, &trace.cycles)).with_context(|| format!("cannot write {}", path.display()))?;
    }
    let mut text = if args.json { serde_json::to_string_pretty(&report).context("cannot encode the report")? } else { text(&report).context("cannot format the report")? };
    if !text.ends_with('\n') {
        text.push('\n');
    }
    // `robot trace report … | head`: a reader that stops early is not an error.
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("cannot write the report"),
        _ => Ok(()),
    }
}

fn us(v: Option<i64>) -> String {
    v.map(|v| format!("{:.1}", v as f64 * 1e-3)).unwrap_or_else(|| "–".into())
}

fn ms(v: Option<i64>) -> String {
    v.map(|v| format!("{:.1}", v as f64 * 1e-6)).unwrap_or_else(|| "–".into())
}

fn row(out: &mut String, name: &str, s: &Summary, unit: &str, f: fn(Option<i64>) -> String) -> std::fmt::Result {
    writeln!(out, "  {name:<26} {:>8} {:>10} {:>10} {:>10} {:>10}  {unit}", s.count, f(s.p50_ns), f(s.p99_ns), f(s.p999_ns), f(s.max_ns))
}

/// The text report (into a string: a closed pipe is then one write error, not a panic).
fn text(r: &Report) -> Result<String, std::fmt::Error> {
    let mut out = String::new();
    writeln!(out, "{}: {} messages, {} cycles over {:.2} s (period {}, {} lost)", r.file, r.messages, r.cycles, r.duration_s,
        r.period_ns.map(|p| format!("{} µs", p as f64 * 1e-3)).unwrap_or_else(|| "?".into()), r.cycles_lost)?;
    writeln!(out, "  {:<26} {:>8} {:>10} {:>10} {:>10} {:>10}", "", "count", "p50", "p99", "p99.9", "max")?;
    row(&mut out, "wake latency", &r.wake_latency_ns, "µs", us)?;
    row(&mut out, "compute time", &r.compute_ns, "µs", us)?;
    row(&mut out, "scan → pose fix", &r.scan_to_fix_ns, "ms", ms)?;
    row(&mut out, "pose fix → applied", &r.fix_to_applied_ns, "ms", ms)?;
    row(&mut out, "pose fix age at use", &r.fix_age_at_use_ns, "ms", ms)?;
    row(&mut out, "pose fix age (every cycle)", &r.fix_age_ns, "ms", ms)?;
    let p = &r.perception;
    row(&mut out, "perception decode", &p.decode_ns, "ms", ms)?;
    row(&mut out, "perception filters", &p.filter_ns, "ms", ms)?;
    row(&mut out, "perception ICP", &p.icp_ns, "ms", ms)?;
    row(&mut out, "perception plan", &p.plan_ns, "ms", ms)?;
    row(&mut out, "scan → scan record", &p.scan_to_publish_ns, "ms", ms)?;
    let a = &r.anomalies;
    writeln!(out, "deadline misses: {} ({} deadlines skipped)", r.deadline_misses, r.deadlines_skipped)?;
    let max_step = r.max_step_ns.map(|s| format!(", longest step {:.3} ms", s as f64 * 1e-6)).unwrap_or_default();
    writeln!(out, "long steps (measured time after skipped deadlines): {} ({} bounded){max_step}", r.long_steps, r.bounded_steps)?;
    for m in a.missed_deadlines.iter().take(20) {
        let why = if m.woke_after_next_deadline { "woke after the next deadline" } else { "computed past the next deadline" };
        writeln!(out, "  cycle {} at t = {:.4} s, {:.1} µs past the next deadline ({why})", m.cycle, m.t_s, m.late_by_ns as f64 * 1e-3)?;
    }
    writeln!(out, "stale pose fixes (> {:.2} s): {}", a.thresholds.stale_fix_ns as f64 * 1e-9, a.stale_fix_count)?;
    for e in a.stale_fixes.iter().take(20) {
        writeln!(out, "  t = {:.3} … {:.3} s ({} cycles), oldest {:.3} s", e.start_t_s, e.end_t_s, e.cycles, e.max_ns as f64 * 1e-9)?;
    }
    writeln!(out, "late-wake bursts (≥ {} cycles > {:.0} µs): {}", a.thresholds.burst_min_cycles, a.thresholds.late_wake_ns as f64 * 1e-3, a.late_wake_burst_count)?;
    for e in a.late_wake_bursts.iter().take(20) {
        writeln!(out, "  t = {:.4} … {:.4} s ({} cycles), worst {:.1} µs", e.start_t_s, e.end_t_s, e.cycles, e.max_ns as f64 * 1e-3)?;
    }
    Ok(out)
}
