//! ParaView output: VTK XML files with raw appended binary data.
//!
//! - Gas fields: `ImageData` (`.vti`) on the cell grid, one value per cell
//!   (pressure, voidage, species mass fractions, and the velocity as the
//!   cell-centre mean of the two face values of each component).
//! - Particles: `PolyData` (`.vtp`) points with id, radius, velocity,
//!   angular velocity, material and the active flag; in ParaView use the
//!   `Glyph` filter (sphere, scale by `radius`, factor 2) to see spheres.
//! - A `.pvd` collection per series lists the snapshots with their times,
//!   so ParaView opens the whole run as one time-dependent source.
//!
//! Every file is written atomically (see [`super::write_atomic`]). The data
//! are little-endian `Float64` / `Int64` / `UInt8` arrays, each preceded by
//! its byte count as `UInt64` (`header_type="UInt64"`).

use crate::dem::particles::Particles;
use crate::grid::{Field, Grid};
use std::path::{Path, PathBuf};

/// One array of the appended block, written when the file is.
type Part<'a> = Box<dyn Fn(&mut dyn std::io::Write) -> std::io::Result<()> + 'a>;

/// Builds one VTK XML file: the XML head with `DataArray` entries pointing
/// into the appended block, then the block. The arrays are written straight
/// from their source when the file is ([`finish`]), not gathered into one
/// buffer first (at 80,000 particles that buffer was 15 MB).
struct Appended<'a> {
    arrays: String,
    /// Bytes of the appended block so far, counts included.
    offset: usize,
    parts: Vec<Part<'a>>,
}

impl<'a> Appended<'a> {
    fn new() -> Self {
        Self {
            arrays: String::new(),
            offset: 0,
            parts: Vec::new(),
        }
    }

    /// An array of `values` items of `K` bytes each, from `make()` (called
    /// when the file is written; it must yield `values` items).
    fn put<const K: usize, I, F>(&mut self, vtk_type: &str, name: &str, components: usize, values: usize, make: F)
    where
        I: Iterator<Item = [u8; K]>,
        F: Fn() -> I + 'a,
    {
        self.arrays += &format!(
            "        <DataArray type=\"{vtk_type}\" Name=\"{}\" NumberOfComponents=\"{components}\" format=\"appended\" offset=\"{}\"/>\n",
            super::xml_escape(name),
            self.offset
        );
        let bytes = K * values;
        self.offset += 8 + bytes;
        let name = name.to_string();
        self.parts.push(Box::new(move |w| {
            w.write_all(&(bytes as u64).to_le_bytes())?;
            let mut buf = [0u8; 8192];
            let (mut len, mut count) = (0, 0);
            for item in make() {
                if len + K > buf.len() {
                    w.write_all(&buf[..len])?;
                    len = 0;
                }
                buf[len..len + K].copy_from_slice(&item);
                len += K;
                count += 1;
            }
            if count != values {
                return Err(std::io::Error::other(format!(
                    "VTK array {name}: {count} values written, {values} declared"
                )));
            }
            w.write_all(&buf[..len])
        }));
    }

    /// A `Float64` array of `values` numbers from `make()`.
    fn f64s<I: Iterator<Item = f64>>(&mut self, name: &str, components: usize, values: usize, make: impl Fn() -> I + 'a) {
        self.put("Float64", name, components, values, move || make().map(f64::to_le_bytes));
    }

    /// A `Float64` array that the file keeps until it is written.
    fn f64s_owned(&mut self, name: &str, components: usize, v: Vec<f64>) {
        let v = std::rc::Rc::new(v);
        let n = v.len();
        self.put("Float64", name, components, n, move || {
            let v = v.clone();
            (0..n).map(move |i| v[i].to_le_bytes())
        });
    }

    /// Take the array entries written so far (for one XML section).
    fn take_arrays(&mut self) -> String {
        std::mem::take(&mut self.arrays)
    }
}

/// Write the file: `head`, then the appended block, streamed array by
/// array.
fn finish(path: &Path, head: &str, ap: &Appended) -> std::io::Result<()> {
    super::write_atomic_with(path, |w| {
        w.write_all(head.as_bytes())?;
        w.write_all(b"  <AppendedData encoding=\"raw\">\n_")?;
        for part in &ap.parts {
            part(w)?;
        }
        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
    })
}

/// A named cell field for [`write_gas_vti`].
pub struct CellField<'a> {
    pub name: &'a str,
    pub values: &'a Field,
}

/// Write the gas state as `ImageData`: the given cell fields and the
/// cell-centred velocity `u` (m/s), at `time` (s).
pub fn write_gas_vti(path: &Path, grid: &Grid, time: f64, fields: &[CellField], u: &[Field; 3]) -> std::io::Result<()> {
    let [nx, ny, nz] = grid.n;
    let mut ap = Appended::new();
    let cells = |f: &Field| {
        let mut v = Vec::with_capacity(nx * ny * nz);
        grid.for_each_cell(|_, _, _, c| v.push(f[c]));
        v
    };
    for cf in fields {
        ap.f64s_owned(cf.name, 1, cells(cf.values));
    }
    let mut vel = Vec::with_capacity(3 * nx * ny * nz);
    grid.for_each_cell(|_, _, _, c| {
        for (d, ud) in u.iter().enumerate() {
            vel.push(0.5 * (ud[c] + ud[c + grid.stride(d)]));
        }
    });
    ap.f64s_owned("velocity", 3, vel);
    let cell_arrays = ap.take_arrays();
    ap.f64s("TimeValue", 1, 1, move || std::iter::once(time));
    let field_arrays = ap.take_arrays();
    let [hx, hy, hz] = grid.h;
    let [ox, oy, oz] = grid.origin;
    let head = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n\
  <ImageData WholeExtent=\"0 {nx} 0 {ny} 0 {nz}\" Origin=\"{ox:e} {oy:e} {oz:e}\" Spacing=\"{hx:e} {hy:e} {hz:e}\">\n\
    <FieldData>\n{field_arrays}    </FieldData>\n\
    <Piece Extent=\"0 {nx} 0 {ny} 0 {nz}\">\n      <CellData Scalars=\"{}\" Vectors=\"velocity\">\n{cell_arrays}      </CellData>\n    </Piece>\n  </ImageData>\n",
        super::xml_escape(fields.first().map(|f| f.name).unwrap_or("velocity"))
    );
    finish(path, &head, &ap)
}

/// Write cell arrays already in interior order (`i + nx (j + ny k)`, each
/// value `components` wide) as `ImageData` of `n` cells of size `h` (m)
/// from `origin` (m): time averages and maps of the analyses.
pub fn write_cell_image(
    path: &Path,
    n: [usize; 3],
    h: [f64; 3],
    origin: [f64; 3],
    arrays: &[(&str, usize, &[f64])],
) -> std::io::Result<()> {
    let [nx, ny, nz] = n;
    let mut ap = Appended::new();
    for (name, comps, v) in arrays {
        if v.len() != comps * nx * ny * nz {
            return Err(std::io::Error::other(format!(
                "array {name}: {} values for {} cells x {comps}",
                v.len(),
                nx * ny * nz
            )));
        }
        ap.f64s(name, *comps, v.len(), move || v.iter().copied());
    }
    let cell_arrays = ap.take_arrays();
    let [hx, hy, hz] = h;
    let [ox, oy, oz] = origin;
    let head = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n\
  <ImageData WholeExtent=\"0 {nx} 0 {ny} 0 {nz}\" Origin=\"{ox:e} {oy:e} {oz:e}\" Spacing=\"{hx:e} {hy:e} {hz:e}\">\n\
    <Piece Extent=\"0 {nx} 0 {ny} 0 {nz}\">\n      <CellData>\n{cell_arrays}      </CellData>\n    </Piece>\n  </ImageData>\n"
    );
    finish(path, &head, &ap)
}

/// Write the particles as `PolyData` points at `time` (s), with `extra`
/// per-particle arrays in storage order (the coupling's diagnostics).
pub fn write_particles_vtp(path: &Path, p: &Particles, time: f64, extra: &[(String, Vec<f64>)]) -> std::io::Result<()> {
    let n = p.len();
    let mut ap = Appended::new();
    ap.f64s("Points", 3, 3 * n, || p.x.iter().flat_map(|x| [x[0], x[1], x[2]]));
    let points = ap.take_arrays();
    ap.put("Int64", "id", 1, n, || p.id.iter().map(|&i| (i as i64).to_le_bytes()));
    ap.f64s("radius", 1, n, || p.radius.iter().copied());
    ap.f64s("velocity", 3, 3 * n, || p.v.iter().flat_map(|v| [v[0], v[1], v[2]]));
    ap.f64s("angular_velocity", 3, 3 * n, || p.w.iter().flat_map(|w| [w[0], w[1], w[2]]));
    ap.put("Int64", "material", 1, n, || p.material.iter().map(|&m| (m as i64).to_le_bytes()));
    ap.put("UInt8", "active", 1, n, || p.active.iter().map(|&a| [a as u8]));
    for (name, v) in extra {
        if v.len() == n {
            ap.f64s(name, 1, n, move || v.iter().copied());
        }
    }
    let point_arrays = ap.take_arrays();
    ap.f64s("TimeValue", 1, 1, move || std::iter::once(time));
    let field_arrays = ap.take_arrays();
    let head = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n\
  <PolyData>\n    <FieldData>\n{field_arrays}    </FieldData>\n\
    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n\
      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n{point_arrays}      </PointData>\n\
      <Points>\n{points}      </Points>\n    </Piece>\n  </PolyData>\n"
    );
    finish(path, &head, &ap)
}

/// The coupling's per-particle diagnostics of the last gas step, in the
/// particles' storage order (matched by id; NaN for a particle inserted
/// since): `re_p`, per species `k_mt_<name>` (m/s) and `w_p_<name>`, and
/// with the self-induced correction `self_induced_fraction` (the `x` of
/// [`crate::coupling::self_induced`]).
fn coupling_arrays(sim: &crate::simulation::Simulation) -> Vec<(String, Vec<f64>)> {
    let (Some(c), Some(d), Some(g)) = (&sim.coupling, &sim.dem, &sim.gas) else {
        return Vec::new();
    };
    let dg = &c.diag;
    let slots = dg.slots(&d.particles.id);
    let pick = |v: &[f64]| -> Vec<f64> {
        slots
            .iter()
            .map(|k| k.and_then(|k| v.get(k)).copied().unwrap_or(f64::NAN))
            .collect()
    };
    let mut out = vec![("re_p".to_string(), pick(&dg.re))];
    for (s, sp) in g.species.iter().enumerate() {
        out.push((format!("k_mt_{}", sp.name), pick(&dg.k_mt[s])));
        out.push((format!("w_p_{}", sp.name), pick(&dg.w_p[s])));
    }
    if c.params.self_induced_correction {
        out.push(("self_induced_fraction".to_string(), pick(&c.self_induced_x)));
    }
    out
}

/// A `.pvd` collection: the snapshots of one series with their times.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Collection {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl Collection {
    /// A collection written to `path` (`.pvd`); snapshot files are named
    /// relative to its folder.
    pub fn new(path: PathBuf) -> Self {
        Self { path, entries: Vec::new() }
    }

    /// Add a snapshot (its file name relative to the collection's folder)
    /// and rewrite the collection, so it is complete after every snapshot.
    pub fn add(&mut self, time: f64, file: &str) -> std::io::Result<()> {
        self.entries.push((time, file.to_string()));
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            s += &format!(
                "    <DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                super::xml_escape(f)
            );
        }
        s += "  </Collection>\n</VTKFile>\n";
        super::write_atomic(&self.path, s.as_bytes())
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// The ParaView snapshots of a run, in `dir`: `gas_NNNNN.vti` with
/// `gas.pvd`, `particles_NNNNN.vtp` with `particles.pvd`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Snapshots {
    dir: PathBuf,
    gas: Collection,
    particles: Collection,
}

impl Snapshots {
    pub fn new(dir: PathBuf) -> Self {
        Self {
            gas: Collection::new(dir.join("gas.pvd")),
            particles: Collection::new(dir.join("particles.pvd")),
            dir,
        }
    }

    /// Write the state of every part of `sim` at its current time.
    pub fn write(&mut self, sim: &crate::simulation::Simulation) -> std::io::Result<()> {
        if let Some(gas) = &sim.gas {
            let name = format!("gas_{:05}.vti", self.gas.len());
            let mut fields = vec![
                CellField {
                    name: "pressure",
                    values: &gas.p,
                },
                CellField {
                    name: "voidage",
                    values: &gas.eps,
                },
            ];
            for s in &gas.species {
                fields.push(CellField {
                    name: &s.name,
                    values: &s.w,
                });
            }
            write_gas_vti(&self.dir.join(&name), &gas.grid, sim.time, &fields, &gas.u)?;
            self.gas.add(sim.time, &name)?;
        }
        if let Some(dem) = &sim.dem {
            let name = format!("particles_{:05}.vtp", self.particles.len());
            write_particles_vtp(&self.dir.join(&name), &dem.particles, sim.time, &coupling_arrays(sim))?;
            self.particles.add(sim.time, &name)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Read back the appended block: the byte counts and values sit where
    /// the offsets say.
    #[test]
    fn vti_offsets_and_values() {
        let g = Grid::new([3, 2, 4], [0.3, 0.2, 0.4], [0.0; 3]);
        let mut p = g.field();
        g.for_each_cell(|i, j, k, c| p[c] = (i + 10 * j + 100 * k) as f64);
        let mut u = [g.field(), g.field(), g.field()];
        g.for_each_in(&crate::grid::IndexBox { lo: [0; 3], hi: [4, 3, 5] }, |_, _, k, c| {
            u[2][c] = k as f64
        });
        let dir = std::env::temp_dir().join(format!("cfddem-vtk-{}", std::process::id()));
        let path = dir.join("gas.vti");
        write_gas_vti(
            &path,
            &g,
            0.25,
            &[CellField {
                name: "pressure",
                values: &p,
            }],
            &u,
        )
        .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let start = text.find("<AppendedData encoding=\"raw\">\n_").unwrap() + "<AppendedData encoding=\"raw\">\n_".len();
        let off = |name: &str| -> usize {
            let a = text.find(&format!("Name=\"{name}\"")).unwrap();
            let o = text[a..].find("offset=\"").unwrap() + a + 8;
            text[o..o + text[o..].find('"').unwrap()].parse().unwrap()
        };
        let read = |at: usize| -> (u64, Vec<f64>) {
            let n = u64::from_le_bytes(bytes[start + at..start + at + 8].try_into().unwrap());
            let v = (0..n as usize / 8)
                .map(|q| f64::from_le_bytes(bytes[start + at + 8 + 8 * q..start + at + 16 + 8 * q].try_into().unwrap()))
                .collect();
            (n, v)
        };
        let (n, pv) = read(off("pressure"));
        assert_eq!(n, 24 * 8);
        assert_eq!(pv[1], 1.0); // x fastest
        assert_eq!(pv[3], 10.0);
        assert_eq!(pv[6], 100.0);
        let (_, vel) = read(off("velocity"));
        assert_eq!(vel.len(), 72);
        assert_eq!(vel[2], 0.5); // cell k = 0: faces 0 and 1
        let (_, t) = read(off("TimeValue"));
        assert_eq!(t, vec![0.25]);
        let mut col = Collection::new(dir.join("gas.pvd"));
        col.add(0.25, "gas.vti").unwrap();
        let pvd = std::fs::read_to_string(dir.join("gas.pvd")).unwrap();
        assert!(pvd.contains("file=\"gas.vti\""));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
