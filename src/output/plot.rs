//! Small SVG charts (x-y lines and markers, linear or log axes) for the
//! verification cases, the riser analyses and the validation report. The
//! SVG is written by hand and opens in any browser and in the report's HTML;
//! [`Plot::write`] puts a PNG beside it (twice the SVG's pixel size),
//! rasterised by `resvg` with a bundled font (Ubuntu Light from
//! `epaint_default_fonts`), so the PNG looks the same on a machine without
//! any system fonts.

use std::fmt::Write;
use std::path::Path;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    Markers,
    LineMarkers,
    /// Dashed line (reference solutions).
    Dashed,
}

/// One named series of points.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    /// Optional text beside each point (same order as `points`; empty: none),
    /// e.g. the setting of a work–precision point.
    pub labels: Vec<String>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Self {
            name: name.into(),
            points,
            style,
            labels: Vec::new(),
        }
    }

    /// The same series with a label beside each point.
    pub fn labelled(mut self, labels: Vec<String>) -> Self {
        self.labels = labels;
        self
    }
}

/// A chart: title, axis labels (with units), log flags and series.
#[derive(Debug, Clone, Default)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
}

const W: f64 = 640.0;
const H: f64 = 420.0;
const L: f64 = 78.0;
const R: f64 = 170.0;
const T: f64 = 36.0;
const B: f64 = 56.0;
const COLOURS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

use super::xml_escape as esc;

/// "Nice" tick values covering `[lo, hi]` (linear axis).
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step && out.len() < 20 {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        // The fewest mantissa digits that still tell the tick apart
        // (1.5e-3 stays 1.5e-3, not 2e-3).
        (0..4)
            .map(|p| format!("{v:.p$e}"))
            .find(|t| t.parse::<f64>().is_ok_and(|x| (x - v).abs() <= 1e-9 * v.abs()))
            .unwrap_or_else(|| format!("{v:.3e}"))
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

impl Plot {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Default::default()
        }
    }

    pub fn log_log(mut self) -> Self {
        self.x_log = true;
        self.y_log = true;
        self
    }

    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// The SVG text.
    pub fn svg(&self) -> String {
        let tx = |v: f64, log: bool| if log { v.log10() } else { v };
        let usable = |x: f64, y: f64| x.is_finite() && y.is_finite() && (!self.x_log || x > 0.0) && (!self.y_log || y > 0.0);
        let pts: Vec<(f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|&(x, y)| usable(x, y))
            .map(|(x, y)| (tx(x, self.x_log), tx(y, self.y_log)))
            .collect();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in &pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if pts.is_empty() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = |a: f64, b: f64, log: bool| {
            if log {
                (a.floor().min(a - 0.05), b.ceil().max(b + 0.05))
            } else if b - a <= 0.0 {
                (a - 0.5 * a.abs().max(1.0), b + 0.5 * b.abs().max(1.0))
            } else {
                (a - 0.05 * (b - a), b + 0.05 * (b - a))
            }
        };
        let (x0, x1) = pad(x0, x1, self.x_log);
        let (y0, y1) = pad(y0, y1, self.y_log);
        let px = |x: f64| L + (x - x0) / (x1 - x0) * (W - L - R);
        let py = |y: f64| H - B - (y - y0) / (y1 - y0) * (H - T - B);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\" font-size=\"12\">"
        );
        let _ = writeln!(s, "<rect width=\"{W}\" height=\"{H}\" fill=\"white\"/>");
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">{}</text>",
            (L + W - R) / 2.0,
            esc(&self.title)
        );
        // Axes and ticks.
        let _ = writeln!(
            s,
            "<rect x=\"{L}\" y=\"{T}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#333\"/>",
            W - L - R,
            H - T - B
        );
        let axis_ticks = |lo: f64, hi: f64, log: bool| -> Vec<(f64, String)> {
            if log {
                let mut v = Vec::new();
                let mut e = lo.ceil();
                while e <= hi + 1e-9 {
                    v.push((e, format!("1e{}", e as i64)));
                    e += 1.0;
                }
                v
            } else {
                ticks(lo, hi).into_iter().map(|t| (t, fmt_tick(t))).collect()
            }
        };
        for (t, label) in axis_ticks(x0, x1, self.x_log) {
            let x = px(t);
            let _ = writeln!(s, "<line x1=\"{x:.1}\" y1=\"{}\" x2=\"{x:.1}\" y2=\"{T}\" stroke=\"#ddd\"/>", H - B);
            let _ = writeln!(
                s,
                "<text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
                H - B + 16.0,
                esc(&label)
            );
        }
        for (t, label) in axis_ticks(y0, y1, self.y_log) {
            let y = py(t);
            let _ = writeln!(s, "<line x1=\"{L}\" y1=\"{y:.1}\" x2=\"{}\" y2=\"{y:.1}\" stroke=\"#ddd\"/>", W - R);
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                L - 6.0,
                y + 4.0,
                esc(&label)
            );
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            (L + W - R) / 2.0,
            H - 14.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            "<text x=\"16\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {})\">{}</text>",
            (T + H - B) / 2.0,
            (T + H - B) / 2.0,
            esc(&self.y_label)
        );
        // Series and legend.
        for (n, ser) in self.series.iter().enumerate() {
            let c = COLOURS[n % COLOURS.len()];
            let kept: Vec<usize> = (0..ser.points.len())
                .filter(|&i| usable(ser.points[i].0, ser.points[i].1))
                .collect();
            let p: Vec<(f64, f64)> = kept
                .iter()
                .map(|&i| ser.points[i])
                .map(|(x, y)| (px(tx(x, self.x_log)), py(tx(y, self.y_log))))
                .collect();
            for (&i, (x, y)) in kept.iter().zip(&p) {
                if let Some(label) = ser.labels.get(i).filter(|l| !l.is_empty()) {
                    let _ = writeln!(
                        s,
                        "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" fill=\"{c}\">{}</text>",
                        x + 5.0,
                        y - 5.0,
                        esc(label)
                    );
                }
            }
            let line = matches!(ser.style, Style::Line | Style::LineMarkers | Style::Dashed);
            let marks = matches!(ser.style, Style::Markers | Style::LineMarkers);
            if line && p.len() > 1 {
                let d: Vec<String> = p.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let dash = if ser.style == Style::Dashed {
                    " stroke-dasharray=\"6 4\""
                } else {
                    ""
                };
                let _ = writeln!(
                    s,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1.8\"{dash}/>",
                    d.join(" ")
                );
            }
            if marks {
                for (x, y) in &p {
                    let _ = writeln!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3\" fill=\"{c}\"/>");
                }
            }
            let ly = T + 14.0 + 18.0 * n as f64;
            let lx = W - R + 12.0;
            let dash = if ser.style == Style::Dashed {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "<line x1=\"{lx}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{c}\" stroke-width=\"2\"{dash}/>",
                lx + 20.0
            );
            let _ = writeln!(s, "<text x=\"{}\" y=\"{}\">{}</text>", lx + 26.0, ly + 4.0, esc(&ser.name));
        }
        s += "</svg>\n";
        s
    }

    /// Write the SVG at `path` and the PNG beside it (`path` with the
    /// extension `png`), both atomically.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let svg = self.svg();
        super::write_atomic(path, svg.as_bytes())?;
        super::write_atomic(&path.with_extension("png"), &png(&svg)?)
    }
}

/// The fonts the rasteriser knows: the bundled one only, as every family.
fn fonts() -> std::sync::Arc<resvg::usvg::fontdb::Database> {
    static DB: std::sync::OnceLock<std::sync::Arc<resvg::usvg::fontdb::Database>> = std::sync::OnceLock::new();
    DB.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(epaint_default_fonts::UBUNTU_LIGHT.to_vec());
        let family = db
            .faces()
            .next()
            .and_then(|f| f.families.first().map(|(name, _)| name.clone()))
            .unwrap_or_else(|| "Ubuntu".into());
        db.set_sans_serif_family(family.clone());
        db.set_serif_family(family.clone());
        db.set_monospace_family(family);
        std::sync::Arc::new(db)
    })
    .clone()
}

/// PNG bytes of an SVG document, rendered at twice its size.
pub fn png(svg: &str) -> std::io::Result<Vec<u8>> {
    use resvg::{tiny_skia, usvg};
    let opt = usvg::Options {
        fontdb: fonts(),
        ..Default::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt).map_err(std::io::Error::other)?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(2 * size.width(), 2 * size.height()).ok_or_else(|| std::io::Error::other("empty chart"))?;
    resvg::render(&tree, tiny_skia::Transform::from_scale(2.0, 2.0), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(std::io::Error::other)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_cover_the_range() {
        let t = ticks(0.13, 0.97);
        assert_eq!(t.first().copied(), Some(0.2));
        assert!(t.iter().all(|v| (0.13..=0.97).contains(v)));
        assert!(t.len() >= 4);
    }

    #[test]
    fn svg_has_every_series_and_skips_bad_points() {
        let p = Plot::new("err", "h [m]", "L1 error")
            .log_log()
            .with(Series::new(
                "upwind",
                vec![(0.1, 1e-2), (0.05, 5e-3), (0.0, 1.0)],
                Style::LineMarkers,
            ))
            .with(Series::new("slope 2", vec![(0.1, 1e-3), (0.05, 2.5e-4)], Style::Dashed));
        let s = p.svg();
        assert!(s.contains(">upwind</text>") && s.contains(">slope 2</text>"));
        assert_eq!(s.matches("<circle").count(), 2, "the x = 0 point has no place on a log axis");
        assert!(!s.contains("NaN"));
    }

    #[test]
    fn small_ticks_keep_the_digits_that_tell_them_apart() {
        assert_eq!(fmt_tick(1.5e-3), "1.5e-3");
        assert_eq!(fmt_tick(2e-3), "2e-3");
        assert_eq!(fmt_tick(0.25), "0.25");
    }

    #[test]
    fn png_is_drawn_with_its_text() {
        let base = Plot::new("", "", "").with(Series::new("", vec![(0.0, 0.0), (1.0, 1.0)], Style::Line));
        let titled =
            Plot::new("Plug-flow fit", "Phi / U [s]", "ln w [-]").with(Series::new("ln w", vec![(0.0, 0.0), (1.0, 1.0)], Style::Line));
        let decode = |bytes: Vec<u8>| resvg::tiny_skia::Pixmap::decode_png(&bytes).unwrap();
        let (a, b) = (decode(png(&base.svg()).unwrap()), decode(png(&titled.svg()).unwrap()));
        assert_eq!((a.width(), a.height()), (2 * W as u32, 2 * H as u32));
        let dark = |p: &resvg::tiny_skia::Pixmap| p.pixels().iter().filter(|c| c.red() < 128).count();
        // The bundled font draws the title and labels: many more dark pixels.
        assert!(dark(&b) > dark(&a) + 500, "text drawn: {} against {}", dark(&b), dark(&a));
    }

    #[test]
    fn labels_follow_their_points() {
        let p = Plot::new("wp", "wall time [s]", "error").log_log().with(
            Series::new("a", vec![(1.0, 1.0), (0.0, 1.0), (2.0, 0.5)], Style::LineMarkers).labelled(vec![
                "dt=t_c/10".into(),
                "skipped".into(),
                "dt=t_c/20".into(),
            ]),
        );
        let s = p.svg();
        assert!(s.contains(">dt=t_c/10</text>") && s.contains(">dt=t_c/20</text>"));
        assert!(!s.contains(">skipped</text>"), "a point off the log axis has no label");
    }
}
