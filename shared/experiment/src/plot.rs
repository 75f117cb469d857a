//! SVG bar charts, mean ± SD per algorithm, in the spirit of the paper's Figs. 5-7. The paper's
//! values, where its text gives them, are drawn as hollow diamonds with their SD.

use crate::stats::MeanSd;
use std::fmt::Write as _;

pub struct Bar {
    pub label: &'static str,
    pub value: MeanSd,
    pub paper: Option<MeanSd>,
}

pub struct Panel {
    pub title: &'static str,
    pub unit: &'static str,
    pub bars: Vec<Bar>,
}

const COLOURS: [&str; 3] = ["#1b9e77", "#d95f02", "#7570b3"];
const PANEL_W: f64 = 260.0;
const PANEL_H: f64 = 260.0;
const TOP: f64 = 60.0;

/// A figure of panels side by side.
pub fn figure(title: &str, panels: &[Panel]) -> String {
    let width = PANEL_W * panels.len() as f64 + 20.0;
    let height = TOP + PANEL_H + 70.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="24" font-size="16" text-anchor="middle">{}</text>"#,
        width / 2.0,
        escape(title)
    );
    for (i, p) in panels.iter().enumerate() {
        panel(&mut s, 10.0 + PANEL_W * i as f64, p);
    }
    // Legend.
    let y = TOP + PANEL_H + 50.0;
    let _ = writeln!(
        s,
        r#"<g font-size="11"><path d="M 20 {} l 6 -6 l 6 6 l -6 6 z" fill="none" stroke="black"/><text x="38" y="{}">paper (IROS 2016), where its text gives a value; bars: mean ± SD</text></g>"#,
        y,
        y + 4.0
    );
    s.push_str("</svg>\n");
    s
}

fn panel(s: &mut String, x0: f64, p: &Panel) {
    let (left, right, bottom) = (x0 + 50.0, x0 + PANEL_W - 15.0, TOP + PANEL_H - 40.0);
    let top = TOP + 20.0;
    let hi = p
        .bars
        .iter()
        .flat_map(|b| {
            [
                b.value.mean + b.value.sd,
                b.paper.map_or(0.0, |q| q.mean + q.sd),
            ]
        })
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let scale_max = nice_ceiling(hi);
    let y = |v: f64| bottom - (v / scale_max).clamp(0.0, 1.05) * (bottom - top);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-size="13" text-anchor="middle">{}</text>"#,
        (left + right) / 2.0,
        TOP + 5.0,
        escape(p.title)
    );
    // Axis and ticks.
    let _ = writeln!(
        s,
        r#"<line x1="{left}" y1="{top}" x2="{left}" y2="{bottom}" stroke="black"/><line x1="{left}" y1="{bottom}" x2="{right}" y2="{bottom}" stroke="black"/>"#
    );
    for k in 0..=4 {
        let v = scale_max * f64::from(k) / 4.0;
        let yy = y(v);
        let _ = writeln!(
            s,
            r##"<line x1="{}" y1="{yy}" x2="{left}" y2="{yy}" stroke="black"/><text x="{}" y="{}" font-size="10" text-anchor="end">{}</text><line x1="{left}" y1="{yy}" x2="{right}" y2="{yy}" stroke="#ddd"/>"##,
            left - 4.0,
            left - 6.0,
            yy + 3.0,
            tick(v)
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-size="10" transform="rotate(-90 {} {})" text-anchor="middle">{}</text>"#,
        x0 + 12.0,
        (top + bottom) / 2.0,
        x0 + 12.0,
        (top + bottom) / 2.0,
        escape(p.unit)
    );
    let n = p.bars.len().max(1) as f64;
    let slot = (right - left) / n;
    for (i, b) in p.bars.iter().enumerate() {
        let cx = left + slot * (i as f64 + 0.5);
        let w = slot * 0.5;
        let (m, sd) = (b.value.mean, b.value.sd);
        if m.is_finite() {
            let _ = writeln!(
                s,
                r#"<rect x="{}" y="{}" width="{w}" height="{}" fill="{}"/>"#,
                cx - w / 2.0,
                y(m),
                (bottom - y(m)).max(0.0),
                COLOURS[i % 3]
            );
            if sd.is_finite() && sd > 0.0 {
                let _ = writeln!(
                    s,
                    r#"<path d="M {cx} {} V {} M {} {} h 12 M {} {} h 12" stroke="black"/>"#,
                    y(m - sd),
                    y(m + sd),
                    cx - 6.0,
                    y(m + sd),
                    cx - 6.0,
                    y(m - sd)
                );
            }
            let _ = writeln!(
                s,
                r#"<text x="{cx}" y="{}" font-size="10" text-anchor="middle">{}</text>"#,
                y(m + sd.max(0.0)) - 5.0,
                tick(m)
            );
        }
        if let Some(q) = b.paper {
            let px = cx + w / 2.0 + 6.0;
            let _ = writeln!(
                s,
                r#"<path d="M {px} {} V {}" stroke="black" stroke-dasharray="2 2"/><path d="M {} {} l 5 -5 l 5 5 l -5 5 z" fill="white" stroke="black"/>"#,
                y(q.mean - q.sd),
                y(q.mean + q.sd),
                px - 5.0,
                y(q.mean)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{cx}" y="{}" font-size="10" text-anchor="middle">{}</text>"#,
            bottom + 14.0,
            escape(&b.label.replace('_', " "))
        );
    }
}

fn nice_ceiling(v: f64) -> f64 {
    if v <= 0.0 || !v.is_finite() {
        return 1.0;
    }
    let mag = 10f64.powf(v.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|&c| c >= v)
        .unwrap_or(10.0 * mag)
}

fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 10.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_is_well_formed_svg() {
        let ms = |mean, sd| MeanSd { mean, sd };
        let svg = figure(
            "t <x>",
            &[Panel {
                title: "a",
                unit: "s",
                bars: vec![
                    Bar {
                        label: "hindsight",
                        value: ms(1.0, 0.5),
                        paper: Some(ms(2.0, 0.1)),
                    },
                    Bar {
                        label: "control",
                        value: ms(0.0, 0.0),
                        paper: None,
                    },
                ],
            }],
        );
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("t &lt;x&gt;"));
        assert_eq!(svg.matches("<rect").count(), 3, "background and two bars");
        assert_eq!(nice_ceiling(0.37), 0.5);
        assert_eq!(nice_ceiling(64.0), 100.0);
    }
}
