//! What the bench files share: a median timer, a `main` that runs criterion then prints a
//! summary, and a small SVG plot with a log-scaled x axis for the committed charts.

#![allow(dead_code)]

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use criterion::Criterion;

/// The median over `reps` batches of `inner` calls of the time of one call of `f`, each
/// batch run at another depth of the stack ([`at_stack_depth`]).
pub fn median(reps: usize, inner: usize, mut f: impl FnMut()) -> Duration {
    let mut t: Vec<Duration> = (0..reps)
        .map(|rep| {
            at_stack_depth(rep, &mut || {
                let s = Instant::now();
                for _ in 0..inner {
                    f();
                }
                s.elapsed() / inner as u32
            })
        })
        .collect();
    t.sort();
    t[reps / 2]
}

/// Runs `f` with the stack `k % 16` frames of about 300 bytes deeper than it is here.
///
/// Where the stack sits changes a small scene's step time by up to 1.7x on the machine of
/// docs/PERFORMANCE.md: run again with only the environment a few bytes longer, the same
/// binary steps the pendulum of `cargo bench --bench overhead` in 370 or 630 ns, most
/// likely as stores to the stack and loads of the points' arrays at the same address
/// modulo 4 KiB falsely wait on one another. The benches time their batches at 16 depths
/// (about 4.8 KiB in all) and take the median, so a figure does not depend on which depth
/// the process started at.
pub fn at_stack_depth<R>(k: usize, f: &mut dyn FnMut() -> R) -> R {
    #[inline(never)]
    fn deeper<R>(k: usize, f: &mut dyn FnMut() -> R) -> R {
        let pad = std::hint::black_box([0u8; 300]);
        let r = if k == 0 { f() } else { deeper(k - 1, f) };
        std::hint::black_box(pad);
        r
    }
    deeper(k % 16, f)
}

/// Runs the criterion benches, then (unless criterion was only listing or testing them)
/// the summary that prints the ratios the docs quote.
pub fn main_with_summary(benches: fn(&mut Criterion), summary: fn()) {
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    c.final_summary();
    if !std::env::args().any(|a| a == "--list" || a == "--test") {
        summary();
    }
}

/// An SVG chart whose x axis is log10-scaled, with decade grid lines.
pub struct Plot {
    pub w: f64,
    pub h: f64,
    pub left: f64,
    pub right: f64,
    pub top: f64,
    pub bottom: f64,
    /// The x range, in decades.
    x0: f64,
    x1: f64,
    body: String,
    legend: usize,
}

impl Plot {
    /// A blank chart titled `title` over the decades `x0..x1` (log10 of the data).
    pub fn new(title: &str, w: f64, h: f64, x0: f64, x1: f64) -> Self {
        let (left, right, top, bottom) = (80.0, 200.0, 40.0, 60.0);
        let mut p = Plot {
            w,
            h,
            left,
            right,
            top,
            bottom,
            x0,
            x1,
            body: String::new(),
            legend: 0,
        };
        let _ = writeln!(
            p.body,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(p.body, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            p.body,
            r#"<text x="{left}" y="22" font-size="14">{title}</text>"#
        );
        for d in (x0 as i32)..=(x1 as i32) {
            let x = p.px(d as f64);
            p.line(x, top, x, h - bottom, "#ddd", 1.0);
            let _ = writeln!(
                p.body,
                r#"<text x="{x}" y="{}" text-anchor="middle">1e{d}</text>"#,
                h - bottom + 18.0
            );
        }
        p
    }

    /// The pixel x of a data point at log10 `x`.
    pub fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x0) / (self.x1 - self.x0) * (self.w - self.left - self.right)
    }

    /// The height of the plotting area in pixels.
    pub fn inner_height(&self) -> f64 {
        self.h - self.top - self.bottom
    }

    /// A horizontal grid line at pixel `y`, labelled `label` on the left.
    pub fn y_grid(&mut self, y: f64, label: &str) {
        let (l, r) = (self.left, self.w - self.right);
        self.line(l, y, r, y, "#ddd", 1.0);
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}" text-anchor="end">{label}</text>"#,
            l - 6.0,
            y + 4.0
        );
    }

    /// The axis titles.
    pub fn axes(&mut self, x: &str, y: &str) {
        let cx = self.left + (self.w - self.left - self.right) / 2.0;
        let cy = self.top + self.inner_height() / 2.0;
        let _ = writeln!(
            self.body,
            r#"<text x="{cx}" y="{}" text-anchor="middle">{x}</text>"#,
            self.h - 16.0
        );
        let _ = writeln!(
            self.body,
            r#"<text x="18" y="{cy}" transform="rotate(-90 18 {cy})" text-anchor="middle">{y}</text>"#
        );
    }

    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, colour: &str, width: f64) {
        let _ = writeln!(
            self.body,
            r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{colour}" stroke-width="{width}"/>"#
        );
    }

    /// A dot, with `tip` as its hover text.
    pub fn dot(&mut self, x: f64, y: f64, r: f64, colour: &str, opacity: f64, tip: &str) {
        let _ = writeln!(
            self.body,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="{colour}" fill-opacity="{opacity}"><title>{tip}</title></circle>"#
        );
    }

    /// A path (SVG path data), unfilled.
    pub fn path(&mut self, d: &str, colour: &str, width: f64) {
        let _ = writeln!(
            self.body,
            r#"<path d="{d}" fill="none" stroke="{colour}" stroke-width="{width}"/>"#
        );
    }

    /// The next legend entry: a dot (or a line when `line`) and its label.
    pub fn legend(&mut self, colour: &str, label: &str, line: bool) {
        let (x, y) = (
            self.w - self.right + 20.0,
            self.top + 14.0 + 20.0 * self.legend as f64,
        );
        if line {
            self.line(x - 8.0, y, x + 8.0, y, colour, 2.0);
        } else {
            let _ = writeln!(
                self.body,
                r#"<circle cx="{x}" cy="{y}" r="5" fill="{colour}"/>"#
            );
        }
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}">{label}</text>"#,
            x + 14.0,
            y + 4.0
        );
        self.legend += 1;
    }

    /// A note under the legend.
    pub fn note(&mut self, text: &str) {
        let (x, y) = (
            self.w - self.right + 12.0,
            self.top + 18.0 + 20.0 * self.legend as f64,
        );
        let _ = writeln!(
            self.body,
            r##"<text x="{x}" y="{y}" fill="#555">{text}</text>"##
        );
        self.legend += 1;
    }

    pub fn finish(mut self) -> String {
        self.body.push_str("</svg>\n");
        self.body
    }
}
