//! The release validation report (`cfddem validate`): one HTML page with
//! the build and machine it ran on, a summary per area, every checked
//! quantity with its tolerance, kind and reason, the open shortfalls with
//! their explanations, and the plots the cases drew (inline SVG).

use crate::verify::{CaseEntry, Compare, Record};
use std::fmt::Write;
use std::path::Path;

use super::xml_escape as esc;

/// Where the report says it ran: version, commit, date, cores, threads.
#[derive(Debug, Clone)]
pub struct Provenance {
    pub version: String,
    pub commit: String,
    pub date_utc: String,
    /// The machine: host name, CPU model and operating system.
    pub machine: String,
    pub cores: usize,
    pub threads: usize,
    pub tier: String,
    pub wall_seconds: f64,
}

impl Provenance {
    /// Fill in what can be found: the git commit (if the tree is a
    /// checkout), the date from `date -u`, the core count.
    pub fn detect(tier: &str, threads: usize, wall_seconds: f64) -> Provenance {
        let cmd = |c: &str, args: &[&str]| {
            std::process::Command::new(c)
                .args(args)
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
                .unwrap_or_else(|| "unknown".into())
        };
        Provenance {
            version: env!("CARGO_PKG_VERSION").into(),
            commit: cmd("git", &["rev-parse", "--short", "HEAD"]),
            date_utc: cmd("date", &["-u", "+%Y-%m-%dT%H:%M:%SZ"]),
            machine: {
                let cpu = std::fs::read_to_string("/proc/cpuinfo")
                    .ok()
                    .and_then(|t| {
                        t.lines()
                            .find(|l| l.starts_with("model name"))
                            .and_then(|l| l.split(':').nth(1))
                            .map(|m| m.trim().to_string())
                    })
                    .unwrap_or_else(|| "unknown CPU".into());
                format!(
                    "{} ({cpu}, {} {})",
                    cmd("hostname", &[]),
                    std::env::consts::OS,
                    std::env::consts::ARCH
                )
            },
            cores: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            threads,
            tier: tier.into(),
            wall_seconds,
        }
    }
}

fn status(r: &Record) -> (&'static str, &'static str) {
    match (r.pass, &r.open) {
        (true, _) => ("pass", "#2ca02c"),
        (false, None) => ("FAIL", "#d62728"),
        (false, Some(_)) => ("open", "#ff7f0e"),
    }
}

fn tolerance_text(r: &Record) -> String {
    match r.compare {
        Compare::Relative => format!("±{:.2e} (relative)", r.tolerance),
        Compare::Absolute => format!("±{:.2e}", r.tolerance),
        Compare::Below => format!("≤ expected + {:.1e}", r.tolerance),
        Compare::Above => format!("≥ expected − {:.1e}", r.tolerance),
    }
}

/// Write `report.html` into `dir`; `case_out(case)` is the folder where the
/// case wrote its artifacts (its `.svg` plots are embedded).
pub fn write_report(
    dir: &Path,
    prov: &Provenance,
    cases: &[CaseEntry],
    records: &[Record],
    case_out: impl Fn(&CaseEntry) -> std::path::PathBuf,
) -> std::io::Result<std::path::PathBuf> {
    let passed = records.iter().filter(|r| r.pass).count();
    let open = records.iter().filter(|r| !r.pass && r.open.is_some()).count();
    let failed = records.iter().filter(|r| r.fails_run()).count();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>cfddem validation report</title>\n<style>\
         body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}} table{{border-collapse:collapse;width:100%;font-size:13px}}\
         td,th{{border:1px solid #ccc;padding:3px 6px;vertical-align:top}} th{{background:#f3f3f3}} .num{{text-align:right;font-family:monospace}}\
         .open{{background:#fff6e8}} .fail{{background:#fdeaea}} figure{{display:inline-block;margin:0.5em}}</style></head><body>\n"
    );
    let _ = writeln!(h, "<h1>cfddem validation report</h1>");
    let _ = writeln!(
        h,
        "<p>cfddem {} (commit {}), {} tier, run {} on {}, {} cores with {} threads, {:.0} s.</p>",
        esc(&prov.version),
        esc(&prov.commit),
        esc(&prov.tier),
        esc(&prov.date_utc),
        esc(&prov.machine),
        prov.cores,
        prov.threads,
        prov.wall_seconds
    );
    let _ = writeln!(
        h,
        "<p><b>{passed} passed, {failed} failed, {open} open</b> (open: known shortfalls, each explained below) over {} cases.</p>",
        cases.len()
    );
    // Summary per area.
    let _ = writeln!(
        h,
        "<h2>Summary</h2><table><tr><th>area</th><th>cases</th><th>pass</th><th>fail</th><th>open</th></tr>"
    );
    for area in crate::verify::AREAS {
        let rs: Vec<&Record> = records.iter().filter(|r| r.case.starts_with(&format!("{area}/"))).collect();
        let nc = cases.iter().filter(|c| c.name.starts_with(&format!("{area}/"))).count();
        if nc == 0 {
            continue;
        }
        let _ = writeln!(
            h,
            "<tr><td>{area}</td><td class=num>{nc}</td><td class=num>{}</td><td class=num>{}</td><td class=num>{}</td></tr>",
            rs.iter().filter(|r| r.pass).count(),
            rs.iter().filter(|r| r.fails_run()).count(),
            rs.iter().filter(|r| !r.pass && r.open.is_some()).count()
        );
    }
    let _ = writeln!(h, "</table>");
    // Open shortfalls.
    if open > 0 {
        let _ = writeln!(h, "<h2>Open shortfalls</h2><ul>");
        for r in records.iter().filter(|r| !r.pass && r.open.is_some()) {
            let _ = writeln!(
                h,
                "<li><b>{} · {}</b>: {:.6e} against {:.6e}. {}</li>",
                esc(&r.case),
                esc(&r.quantity),
                r.value,
                r.expected,
                esc(r.open.as_deref().unwrap_or(""))
            );
        }
        let _ = writeln!(h, "</ul>");
    }
    // Per case.
    for c in cases {
        let _ = writeln!(h, "<h2 id=\"{}\">{}</h2>", esc(&c.name), esc(&c.name));
        let _ = writeln!(h, "<p>{}</p>", esc(&c.expected.physics));
        let _ = writeln!(
            h,
            "<table><tr><th>quantity</th><th>value</th><th>expected</th><th>tolerance</th><th>kind</th><th>result</th><th>source and reason</th></tr>"
        );
        let mut secs = 0.0;
        for r in records.iter().filter(|r| r.case == c.name) {
            secs = r.case_seconds;
            let (st, col) = status(r);
            let cls = match st {
                "open" => " class=open",
                "FAIL" => " class=fail",
                _ => "",
            };
            let _ = writeln!(
                h,
                "<tr{cls}><td>{}</td><td class=num>{:.6e}</td><td class=num>{:.6e}</td><td>{}</td><td>{}</td><td style=\"color:{col}\"><b>{st}</b></td><td>{}{}</td></tr>",
                esc(&r.quantity),
                r.value,
                r.expected,
                tolerance_text(r),
                format!("{:?}", r.kind).to_lowercase(),
                if r.source.is_empty() { String::new() } else { format!("<i>{}</i><br>", esc(&r.source)) },
                esc(&r.reason)
            );
        }
        let _ = writeln!(h, "</table><p><small>case wall time {secs:.1} s</small></p>");
        let out = case_out(c);
        if let Ok(rd) = std::fs::read_dir(&out) {
            let mut svgs: Vec<_> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "svg"))
                .collect();
            svgs.sort();
            for p in svgs {
                if let Ok(svg) = std::fs::read_to_string(&p) {
                    let _ = writeln!(
                        h,
                        "<figure>{svg}<figcaption>{}</figcaption></figure>",
                        esc(&p.file_name().unwrap_or_default().to_string_lossy())
                    );
                }
            }
        }
    }
    h += "</body></html>\n";
    let path = dir.join("report.html");
    super::write_atomic(&path, h.as_bytes())?;
    Ok(path)
}
