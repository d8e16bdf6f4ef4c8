//! The report's pictures as one hand-written SVG: wake latency and compute time over time (with
//! missed deadlines, late-wake bursts and stale fixes marked), pose-fix age over time, and the
//! histograms of wake latency and compute time (log count).

use std::fmt::Write;

use super::load::Cycle;
use super::report::Report;

const WIDTH: f64 = 960.0;
const PANEL_H: f64 = 200.0;
const LEFT: f64 = 70.0;
const PLOT_W: f64 = WIDTH - LEFT - 30.0;
/// Points per curve at most: each is the largest value of its slice of time.
const BUCKETS: usize = 1500;

struct Panel {
    top: f64,
    x_max: f64,
    y_max: f64,
}

impl Panel {
    fn x(&self, v: f64) -> f64 {
        LEFT + (v / self.x_max).clamp(0.0, 1.0) * PLOT_W
    }
    fn y(&self, v: f64) -> f64 {
        self.top + PANEL_H - (v / self.y_max).clamp(0.0, 1.0) * PANEL_H
    }
}

fn nice_max(v: f64) -> f64 {
    if !(v.is_finite() && v > 0.0) {
        return 1.0;
    }
    let magnitude = 10f64.powf(v.log10().floor());
    [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * magnitude).find(|&m| m >= v).unwrap_or(10.0 * magnitude)
}

fn axes(svg: &mut String, p: &Panel, title: &str, x_label: &str, y_label: &str) {
    let (top, bottom) = (p.top, p.top + PANEL_H);
    let _ = writeln!(svg, r##"<text x="{LEFT}" y="{:.1}" font-size="14" font-weight="bold">{title}</text>"##, top - 8.0);
    let _ = writeln!(svg, r##"<rect x="{LEFT}" y="{top:.1}" width="{PLOT_W}" height="{PANEL_H}" fill="none" stroke="#888"/>"##);
    for i in 0..=4 {
        let f = f64::from(i) / 4.0;
        let (xv, yv) = (p.x_max * f, p.y_max * f);
        let _ = writeln!(svg, r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="middle">{}</text>"##, p.x(xv), bottom + 14.0, short(xv));
        let _ = writeln!(svg, r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end">{}</text>"##, LEFT - 4.0, p.y(yv) + 3.0, short(yv));
    }
    let _ = writeln!(svg, r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{x_label}</text>"##, LEFT + PLOT_W / 2.0, bottom + 28.0);
    let _ = writeln!(svg, r##"<text x="14" y="{:.1}" font-size="11" transform="rotate(-90 14 {:.1})" text-anchor="middle">{y_label}</text>"##, top + PANEL_H / 2.0, top + PANEL_H / 2.0);
}

fn short(v: f64) -> String {
    if v == 0.0 || (v.abs() >= 0.01 && v.abs() < 10_000.0) {
        format!("{}", (v * 100.0).round() / 100.0)
    } else {
        format!("{v:.1e}")
    }
}

/// (t s, value) per bucket: the largest value of each slice of time.
fn bucketed(cycles: &[Cycle], start: u64, duration: f64, value: impl Fn(&Cycle) -> Option<f64>) -> Vec<(f64, f64)> {
    let mut max = vec![f64::NAN; BUCKETS];
    for c in cycles {
        let (Some(v), t) = (value(c), c.wake.saturating_sub(start) as f64 * 1e-9) else { continue };
        let b = ((t / duration) * (BUCKETS - 1) as f64).round().clamp(0.0, (BUCKETS - 1) as f64) as usize;
        if max[b].is_nan() || v > max[b] {
            max[b] = v;
        }
    }
    max.iter().enumerate().filter(|(_, v)| !v.is_nan()).map(|(i, &v)| (i as f64 / (BUCKETS - 1) as f64 * duration, v)).collect()
}

fn polyline(svg: &mut String, p: &Panel, points: &[(f64, f64)], color: &str) {
    let coords: Vec<String> = points.iter().map(|&(x, y)| format!("{:.1},{:.1}", p.x(x), p.y(y))).collect();
    let _ = writeln!(svg, r##"<polyline fill="none" stroke="{color}" stroke-width="1" points="{}"/>"##, coords.join(" "));
}

fn band(svg: &mut String, p: &Panel, from: f64, to: f64, color: &str) {
    let (a, b) = (p.x(from), p.x(to).max(p.x(from) + 1.0));
    let _ = writeln!(svg, r##"<rect x="{a:.1}" y="{:.1}" width="{:.1}" height="{PANEL_H}" fill="{color}" opacity="0.25"/>"##, p.top, b - a);
}

fn histogram(svg: &mut String, top: f64, title: &str, values_us: &[f64], color: &str) {
    const BINS: usize = 60;
    let x_max = nice_max(values_us.iter().copied().fold(0.0, f64::max));
    let mut counts = [0u64; BINS];
    for &v in values_us {
        counts[((v / x_max) * BINS as f64).floor().clamp(0.0, (BINS - 1) as f64) as usize] += 1;
    }
    let log_max = (counts.iter().copied().max().unwrap_or(0) as f64 + 1.0).log10().max(1.0);
    let p = Panel { top, x_max, y_max: log_max };
    axes(svg, &p, title, "µs", "log10(count + 1)");
    for (i, &n) in counts.iter().enumerate() {
        let h = (n as f64 + 1.0).log10();
        let (x0, x1) = (p.x(i as f64 * x_max / BINS as f64), p.x((i + 1) as f64 * x_max / BINS as f64));
        let _ = writeln!(svg, r##"<rect x="{x0:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{color}"/>"##, p.y(h), (x1 - x0 - 0.5).max(0.5), top + PANEL_H - p.y(h));
    }
}

/// The SVG document for `report` over `cycles`.
pub fn render(report: &Report, cycles: &[Cycle]) -> String {
    let mut svg = String::new();
    let height = 4.0 * (PANEL_H + 70.0) + 40.0;
    let _ = writeln!(svg, r##"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" font-family="sans-serif">"##);
    let _ = writeln!(svg, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let start = report.start_ns.unwrap_or(0);
    let duration = report.duration_s.max(1e-3);
    let us = 1e-3;
    let wake = bucketed(cycles, start, duration, |c| Some(c.wake.saturating_sub(c.deadline) as f64 * us));
    let compute = bucketed(cycles, start, duration, |c| Some(c.compute_end.saturating_sub(c.wake) as f64 * us));
    let y_max = nice_max(wake.iter().chain(&compute).map(|p| p.1).fold(0.0, f64::max));
    let p = Panel { top: 40.0, x_max: duration, y_max };
    axes(&mut svg, &p, "rt-loop: wake latency (blue), compute time (green); red: missed deadline, dashed: period, purple: late-wake burst", "t (s)", "µs");
    for b in &report.anomalies.late_wake_bursts {
        band(&mut svg, &p, b.start_t_s, b.end_t_s, "purple");
    }
    for m in &report.anomalies.missed_deadlines {
        let x = p.x(m.t_s);
        let _ = writeln!(svg, r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="red"/>"##, p.top, p.top + PANEL_H);
    }
    if let Some(period) = report.period_ns {
        // A cycle whose latency + compute crosses this line missed its deadline.
        let y = p.y(period as f64 * us);
        let _ = writeln!(svg, r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#c00" stroke-dasharray="4 3"/>"##, LEFT + PLOT_W);
    }
    polyline(&mut svg, &p, &wake, "#1f5fbf");
    polyline(&mut svg, &p, &compute, "#2a9d3a");

    let age = bucketed(cycles, start, duration, |c| (c.pose_fix_scan_stamp != 0).then(|| c.wake.saturating_sub(c.pose_fix_scan_stamp) as f64 * 1e-9));
    let threshold = report.anomalies.thresholds.stale_fix_ns as f64 * 1e-9;
    let p = Panel { top: 40.0 + PANEL_H + 70.0, x_max: duration, y_max: nice_max(age.iter().map(|a| a.1).fold(threshold, f64::max)) };
    axes(&mut svg, &p, "age of the newest pose fix (orange: stale, dashed: threshold)", "t (s)", "s");
    for e in &report.anomalies.stale_fixes {
        band(&mut svg, &p, e.start_t_s, e.end_t_s, "orange");
    }
    let y = p.y(threshold);
    let _ = writeln!(svg, r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#c60" stroke-dasharray="4 3"/>"##, LEFT + PLOT_W);
    polyline(&mut svg, &p, &age, "#333");

    let wake_us: Vec<f64> = cycles.iter().map(|c| c.wake.saturating_sub(c.deadline) as f64 * us).collect();
    let compute_us: Vec<f64> = cycles.iter().map(|c| c.compute_end.saturating_sub(c.wake) as f64 * us).collect();
    histogram(&mut svg, 40.0 + 2.0 * (PANEL_H + 70.0), "wake latency histogram", &wake_us, "#1f5fbf");
    histogram(&mut svg, 40.0 + 3.0 * (PANEL_H + 70.0), "compute time histogram", &compute_us, "#2a9d3a");
    svg.push_str("</svg>\n");
    svg
}
