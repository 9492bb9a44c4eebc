//! Initial particles: listed in the case, read from a CSV file or a
//! LIGGGHTS/LAMMPS dump, or placed on a jittered lattice; and the overlap
//! check every initial state must pass.

use super::neighbor::PairList;
use super::particles::{NewParticle, Particles};
use super::walls::Wall;
use crate::case::{CaseError, InitSpec, ParticlesSection};
use crate::closures::contact::Vec3;
use crate::rng::Rng;
use std::path::Path;

/// One particle as read from a file.
#[derive(Debug, Clone, Copy)]
pub struct FileParticle {
    pub id: u64,
    pub x: Vec3,
    pub v: Vec3,
    pub w: Vec3,
    pub radius: Option<f64>,
}

/// Build the initial particles of a case.
pub fn build_particles(s: &ParticlesSection, base: &Path, seed: u64) -> Result<Particles, CaseError> {
    let mut p = Particles::default();
    let mut seen_ids = std::collections::HashSet::new();
    let mut rng = Rng::new(seed ^ 0x1A77_1CE5);
    let mat = |name: &str| -> (u16, f64) {
        let i = s.materials.iter().position(|m| m.name == name).unwrap_or(0);
        (i as u16, s.materials[i].density)
    };
    for (k, spec) in s.init.iter().enumerate() {
        match spec {
            InitSpec::List {
                material,
                frozen,
                particles,
            } => {
                let (m, rho) = mat(material);
                for q in particles {
                    p.push(NewParticle {
                        x: Vec3::from(q.x),
                        v: Vec3::from(q.v),
                        w: Vec3::from(q.w),
                        radius: 0.5 * q.d,
                        density: rho,
                        material: m,
                        frozen: *frozen,
                        active: true,
                        id: None,
                    });
                }
            }
            InitSpec::File {
                path,
                material,
                diameter,
                frozen,
            } => {
                let key = format!("particles.init[{k}].path");
                let full = base.join(path);
                let text =
                    std::fs::read_to_string(&full).map_err(|e| CaseError::new(&key, format!("cannot read {}: {e}", full.display())))?;
                let rows = if text.starts_with("ITEM:") {
                    read_dump(&text)
                } else {
                    read_csv(&text)
                }
                .map_err(|e| CaseError::new(&key, format!("{}: {e}", full.display())))?;
                drop(text);
                let (m, rho) = mat(material);
                for (line, r) in rows.iter().enumerate() {
                    let radius = match (r.radius, diameter) {
                        (Some(r), _) => r,
                        (None, Some(d)) => 0.5 * d,
                        (None, None) => {
                            return Err(CaseError::new(
                                format!("particles.init[{k}].diameter"),
                                "the file has no radius column: give a diameter",
                            ))
                        }
                    };
                    if !(radius >= 0.5 * crate::case::DIAMETER_RANGE.0 && radius <= 0.5 * crate::case::DIAMETER_RANGE.1) {
                        return Err(CaseError::new(
                            &key,
                            format!("particle {} (row {}) has radius {radius} m, out of range", r.id, line + 1),
                        ));
                    }
                    if !seen_ids.insert(r.id) {
                        return Err(CaseError::new(&key, format!("duplicate particle id {}", r.id)));
                    }
                    p.push(NewParticle {
                        x: r.x,
                        v: r.v,
                        w: r.w,
                        radius,
                        density: rho,
                        material: m,
                        frozen: *frozen,
                        active: true,
                        id: Some(r.id),
                    });
                }
            }
            InitSpec::Lattice {
                min,
                max,
                spacing,
                diameter,
                jitter,
                count,
                material,
                velocity,
                frozen,
                outside_circle,
                reactive,
            } => {
                let (m, rho) = mat(material);
                let r = 0.5 * diameter;
                let room = 0.5 * (spacing - diameter) * jitter;
                // Sites keep `room` clear of the box faces, so jittered particles stay inside.
                let n = [0, 1, 2].map(|d| (((max[d] - min[d] - diameter - 2.0 * room) / spacing).floor().max(-1.0) + 1.0) as usize);
                let mut placed = 0usize;
                'fill: for kz in 0..n[2] {
                    for ky in 0..n[1] {
                        for kx in 0..n[0] {
                            if count.is_some_and(|c| placed >= c) {
                                break 'fill;
                            }
                            let mut x = Vec3::new(
                                min[0] + r + room + kx as f64 * spacing,
                                min[1] + r + room + ky as f64 * spacing,
                                min[2] + r + room + kz as f64 * spacing,
                            );
                            for d in 0..3 {
                                x[d] += rng.range(-room, room);
                            }
                            if let Some(c) = outside_circle {
                                let (dx, dz) = (x[0] - c.centre[0], x[2] - c.centre[1]);
                                if (dx * dx + dz * dz).sqrt() < c.radius + r {
                                    continue;
                                }
                            }
                            p.push(NewParticle {
                                x,
                                v: Vec3::from(*velocity),
                                w: Vec3::zeros(),
                                radius: r,
                                density: rho,
                                material: m,
                                frozen: *frozen,
                                active: *reactive,
                                id: None,
                            });
                            placed += 1;
                        }
                    }
                }
                if let Some(c) = count {
                    if placed < *c {
                        return Err(CaseError::new(
                            format!("particles.init[{k}].count"),
                            format!("the lattice box holds only {placed} particles, {c} asked for"),
                        ));
                    }
                }
            }
        }
    }
    // Pushing one by one leaves up to half of each array's capacity
    // unused (at 80,000 particles about 17 MB); a scene that inserts more
    // grows them again as it goes.
    p.shrink_to_fit();
    Ok(p)
}

/// Refuse an initial state in which particles overlap each other or a wall.
/// `tol` is the overlap tolerated, as a fraction of the smaller radius.
pub fn check_initial_overlaps(p: &Particles, walls: &[Wall], tol: f64) -> Result<(), CaseError> {
    let mut list = PairList::new(0.0);
    list.build(p);
    for k in 0..list.len() {
        let (a, b) = (list.a[k] as usize, list.b[k] as usize);
        let dist = (p.x[b] - p.x[a]).norm();
        let sum = p.radius[a] + p.radius[b];
        if sum - dist > tol * p.radius[a].min(p.radius[b]) {
            return Err(CaseError::new(
                "particles.init",
                format!(
                    "particles {} at {:?} and {} at {:?} overlap by {:.3e} m at insertion (particles.initial_overlap allows a fraction of the radius)",
                    p.id[a],
                    p.x[a].as_slice(),
                    p.id[b],
                    p.x[b].as_slice(),
                    sum - dist
                ),
            ));
        }
    }
    for i in 0..p.len() {
        for (iw, w) in walls.iter().enumerate() {
            if w.covers(&p.x[i]) && w.distance(&p.x[i]) < p.radius[i] * (1.0 - tol) {
                return Err(CaseError::new(
                    format!("particles.walls[{iw}]"),
                    format!(
                        "particle {} at {:?} overlaps this wall (or lies outside it) at insertion",
                        p.id[i],
                        p.x[i].as_slice()
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn column_map(names: &[&str]) -> Result<[Option<usize>; 11], String> {
    let want = ["id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius"];
    let alias = |n: &str| -> String {
        match n {
            "omegax" => "wx".into(),
            "omegay" => "wy".into(),
            "omegaz" => "wz".into(),
            _ => n.to_string(),
        }
    };
    let mut map = [None; 11];
    for (c, n) in names.iter().enumerate() {
        let n = alias(n.trim());
        if let Some(k) = want.iter().position(|w| *w == n) {
            map[k] = Some(c);
        }
    }
    for (k, req) in ["id", "x", "y", "z"].iter().enumerate() {
        if map[k].is_none() {
            return Err(format!("missing column {req:?} (columns: {})", names.join(" ")));
        }
    }
    Ok(map)
}

fn row(fields: &[&str], map: &[Option<usize>; 11], line: usize) -> Result<FileParticle, String> {
    let get = |k: usize| -> Result<Option<f64>, String> {
        match map[k] {
            None => Ok(None),
            Some(c) => {
                let s = fields.get(c).ok_or_else(|| format!("line {line}: too few fields"))?;
                let v: f64 = s
                    .trim()
                    .parse()
                    .map_err(|_| format!("line {line}: cannot read {s:?} as a number"))?;
                if !v.is_finite() {
                    return Err(format!("line {line}: non-finite value {s:?}"));
                }
                Ok(Some(v))
            }
        }
    };
    let idf = get(0)?.unwrap_or(0.0);
    if idf < 0.0 || idf.fract() != 0.0 {
        return Err(format!("line {line}: id must be a non-negative integer"));
    }
    let v3 = |a: usize| -> Result<Vec3, String> {
        Ok(Vec3::new(
            get(a)?.unwrap_or(0.0),
            get(a + 1)?.unwrap_or(0.0),
            get(a + 2)?.unwrap_or(0.0),
        ))
    };
    Ok(FileParticle {
        id: idf as u64,
        x: v3(1)?,
        v: v3(4)?,
        w: v3(7)?,
        radius: get(10)?,
    })
}

/// Read particles from CSV with a header naming `id,x,y,z` and optionally
/// `vx,vy,vz`, `wx,wy,wz`, `radius` (SI units).
pub fn read_csv(text: &str) -> Result<Vec<FileParticle>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines.next().ok_or("empty file")?;
    let names: Vec<&str> = header.split(',').collect();
    let map = column_map(&names)?;
    lines.map(|(i, l)| row(&l.split(',').collect::<Vec<_>>(), &map, i + 1)).collect()
}

/// Read the last snapshot of a LIGGGHTS/LAMMPS text dump (`dump custom` with
/// an `ITEM: ATOMS id ... x y z ...` header; `omegax..` name the spin).
pub fn read_dump(text: &str) -> Result<Vec<FileParticle>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .rposition(|l| l.starts_with("ITEM: ATOMS"))
        .ok_or("no 'ITEM: ATOMS' line")?;
    let names: Vec<&str> = lines[start]["ITEM: ATOMS".len()..].split_whitespace().collect();
    let map = column_map(&names)?;
    lines[start + 1..]
        .iter()
        .enumerate()
        .take_while(|(_, l)| !l.starts_with("ITEM:"))
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| row(&l.split_whitespace().collect::<Vec<_>>(), &map, start + i + 2))
        .collect()
}

/// Write particles as CSV (`id,x,y,z,vx,vy,vz,wx,wy,wz,radius`), in id order.
pub fn write_csv(p: &Particles) -> String {
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_unstable_by_key(|&i| p.id[i]);
    let mut s = String::from("id,x,y,z,vx,vy,vz,wx,wy,wz,radius\n");
    for i in order {
        let (x, v, w) = (p.x[i], p.v[i], p.w[i]);
        s += &format!(
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}\n",
            p.id[i], x[0], x[1], x[2], v[0], v[1], v[2], w[0], w[1], w[2], p.radius[i]
        );
    }
    s
}
