//! Clusters and cluster contact efficiency on one snapshot (ANALYSES.md 4).
//!
//! Input: interior-cell arrays indexed `i + nx (j + ny k)` (x, y, z; `y` the
//! thin direction). Everything below works on the x-z projection, indexed
//! `i + nx k`, with cell centres at `origin + ((i + 1/2) dx, (k + 1/2) dz)`.
//!
//! Choices:
//! - Projection ([`project`]): `phi` is the plain y-mean (the cells of a
//!   column have equal volume); `w` is weighted by gas volume `1 - phi`, so it
//!   is the mass fraction of the column's gas (NaN for a column with no gas);
//!   the solids vertical velocity is weighted by solids volume `phi` over the
//!   cells that hold particles (finite `vz`), so it is the column's mean
//!   particle velocity (NaN where no cell does).
//! - Regions are 4-connected (edge neighbours only) in x and z, with no
//!   wrap-around: two dense cells touching at a corner are separate regions.
//!   The flood fill is iterative (an explicit stack), so region size is not
//!   limited by the call stack.
//! - Area is the projected cell count times `dx dz`, compared with the
//!   threshold with a relative slack of 1e-12 so that a region of exactly the
//!   threshold area is not lost to round-off in `n dx dz`.
//! - Bulk `wbar_k`: the mean `w` (plain mean over cells of equal area) of the
//!   row-`k` cells in no *accepted* cluster. Dense regions that fail the area
//!   or core test count as bulk: they are what the definition calls "not a
//!   cluster", and excluding them would make the bulk depend on sub-threshold
//!   structure that the table does not report. Rows where every cell is in a
//!   cluster (or has no gas) have no `wbar_k` and are left out of the
//!   weighting; with no such row `wbar` and `gamma_cl` are NaN.
//! - `mean_phi` is the plain mean over the cluster's cells; `mean_vz` is the
//!   `phi`-weighted mean of the cells' projected `vz` (cells with NaN `vz`
//!   skipped, NaN if none); cells with NaN `w` (no gas) are skipped in `w_cl`
//!   (their weight `1 - phi` is zero anyway).
//! - Clusters are returned ordered by their smallest cell index; `cells` is
//!   sorted.

use super::stats::{mean_se, MeanSe};
use serde::{Deserialize, Serialize};

/// The x-z projection of a snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Projected {
    /// Columns in x.
    pub nx: usize,
    /// Rows in z.
    pub nz: usize,
    /// Cell width in x, m.
    pub dx: f64,
    /// Cell height in z, m.
    pub dz: f64,
    /// Position `(x, z)` of the lower-left corner of cell `(0, 0)`, m.
    /// [`project`] sets `[0, 0]`; set it to place centroids in the riser's
    /// frame.
    pub origin: [f64; 2],
    /// y-mean solids volume fraction, `i + nx k`.
    pub phi: Vec<f64>,
    /// Gas-volume-weighted y-mean reactant mass fraction (NaN: no gas).
    pub w: Vec<f64>,
    /// Solids-volume-weighted y-mean particle vertical velocity, m/s (NaN:
    /// no particles in the column, or no `vz` given).
    pub vz: Vec<f64>,
}

/// Project cell fields onto the x-z plane (module docs for the weights).
///
/// # Panics
/// If `phi3`, `w3` (or `vz3`) do not hold `nx ny nz` values.
#[allow(clippy::too_many_arguments)]
pub fn project(nx: usize, ny: usize, nz: usize, dx: f64, dz: f64, phi3: &[f64], w3: &[f64], vz3: Option<&[f64]>) -> Projected {
    let n3 = nx * ny * nz;
    assert_eq!(phi3.len(), n3, "phi3 length");
    assert_eq!(w3.len(), n3, "w3 length");
    if let Some(v) = vz3 {
        assert_eq!(v.len(), n3, "vz3 length");
    }
    let n2 = nx * nz;
    let (mut phi, mut w, mut vz) = (vec![0.0; n2], vec![f64::NAN; n2], vec![f64::NAN; n2]);
    for k in 0..nz {
        for i in 0..nx {
            let (mut sp, mut sg, mut sgw, mut ss, mut ssv) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for j in 0..ny {
                let c = i + nx * (j + ny * k);
                let p = phi3[c];
                sp += p;
                let g = 1.0 - p;
                if g > 0.0 {
                    sg += g;
                    sgw += g * w3[c];
                }
                if let Some(v) = vz3 {
                    if v[c].is_finite() && p > 0.0 {
                        ss += p;
                        ssv += p * v[c];
                    }
                }
            }
            let c2 = i + nx * k;
            phi[c2] = if ny > 0 { sp / ny as f64 } else { f64::NAN };
            if sg > 0.0 {
                w[c2] = sgw / sg;
            }
            if ss > 0.0 {
                vz[c2] = ssv / ss;
            }
        }
    }
    Projected {
        nx,
        nz,
        dx,
        dz,
        origin: [0.0, 0.0],
        phi,
        w,
        vz,
    }
}

/// Cluster thresholds (case settings).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClusterParams {
    /// Every cell of a cluster has `phi > phi_edge`.
    pub phi_edge: f64,
    /// A cluster holds at least one cell with `phi > phi_core`.
    pub phi_core: f64,
    /// Least projected area, m^2.
    pub min_area: f64,
}

impl Default for ClusterParams {
    /// The reference study: 0.2, 0.4, 60 mm^2.
    fn default() -> Self {
        ClusterParams {
            phi_edge: 0.2,
            phi_core: 0.4,
            min_area: 60e-6,
        }
    }
}

/// One detected cluster.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cluster {
    /// Snapshot time, s.
    pub time: f64,
    /// Projected cell indices `i + nx k`, ascending.
    pub cells: Vec<usize>,
    /// Projected area, m^2.
    pub area: f64,
    /// Equivalent diameter `sqrt(4 area / pi)`, m.
    pub d_eq: f64,
    /// Centroid `(x, z)` of the cell centres, m.
    pub centroid: [f64; 2],
    /// Mean projected solids fraction.
    pub mean_phi: f64,
    /// Solids-weighted mean particle vertical velocity, m/s (NaN: none).
    pub mean_vz: f64,
    /// Gas-volume-weighted cluster mass fraction.
    pub w_cl: f64,
    /// Row-weighted bulk mass fraction around the cluster.
    pub w_bulk: f64,
    /// Contact efficiency `w_cl / w_bulk` (NaN if undefined).
    pub gamma_cl: f64,
}

/// 4-connected regions of cells with `phi > edge`, each sorted, ordered by
/// smallest index.
fn regions(p: &Projected, edge: f64) -> Vec<Vec<usize>> {
    let (nx, nz) = (p.nx, p.nz);
    let mut seen = vec![false; nx * nz];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    let dense = |c: usize| p.phi[c] > edge;
    for seed in 0..nx * nz {
        if seen[seed] || !dense(seed) {
            continue;
        }
        seen[seed] = true;
        stack.push(seed);
        let mut cells = Vec::new();
        while let Some(c) = stack.pop() {
            cells.push(c);
            let (i, k) = (c % nx, c / nx);
            let mut nb = [usize::MAX; 4];
            if i > 0 {
                nb[0] = c - 1;
            }
            if i + 1 < nx {
                nb[1] = c + 1;
            }
            if k > 0 {
                nb[2] = c - nx;
            }
            if k + 1 < nz {
                nb[3] = c + nx;
            }
            for n in nb {
                if n != usize::MAX && !seen[n] && dense(n) {
                    seen[n] = true;
                    stack.push(n);
                }
            }
        }
        cells.sort_unstable();
        out.push(cells);
    }
    out
}

/// Detect the clusters of one projected snapshot at `time` (s) and compute
/// their contact efficiencies (module docs for every choice).
pub fn detect(p: &Projected, params: &ClusterParams, time: f64) -> Vec<Cluster> {
    let (nx, nz) = (p.nx, p.nz);
    let cell_area = p.dx * p.dz;
    let accepted: Vec<Vec<usize>> = regions(p, params.phi_edge)
        .into_iter()
        .filter(|cells| {
            cells.len() as f64 * cell_area >= params.min_area * (1.0 - 1e-12) && cells.iter().any(|&c| p.phi[c] > params.phi_core)
        })
        .collect();
    let mut in_cluster = vec![false; nx * nz];
    for c in accepted.iter().flatten() {
        in_cluster[*c] = true;
    }
    // Bulk mean w per row, over cells in no accepted cluster with a finite w.
    let wbar_row: Vec<Option<f64>> = (0..nz)
        .map(|k| {
            let (mut s, mut n) = (0.0, 0usize);
            let row = k * nx..(k + 1) * nx;
            for (&inside, &w) in in_cluster[row.clone()].iter().zip(&p.w[row]) {
                if !inside && w.is_finite() {
                    s += w;
                    n += 1;
                }
            }
            (n > 0).then(|| s / n as f64)
        })
        .collect();
    accepted
        .into_iter()
        .map(|cells| {
            let n = cells.len() as f64;
            let area = n * cell_area;
            let (mut sx, mut sz, mut sphi) = (0.0, 0.0, 0.0);
            let (mut sg, mut sgw, mut ss, mut ssv) = (0.0, 0.0, 0.0, 0.0);
            let mut rows = vec![0usize; nz];
            for &c in &cells {
                let (i, k) = (c % nx, c / nx);
                sx += (i as f64 + 0.5) * p.dx;
                sz += (k as f64 + 0.5) * p.dz;
                let phi = p.phi[c];
                sphi += phi;
                if p.w[c].is_finite() {
                    sg += 1.0 - phi;
                    sgw += (1.0 - phi) * p.w[c];
                }
                if p.vz[c].is_finite() {
                    ss += phi;
                    ssv += phi * p.vz[c];
                }
                rows[k] += 1;
            }
            let w_cl = if sg > 0.0 { sgw / sg } else { f64::NAN };
            let (mut nw, mut nsum) = (0.0, 0usize);
            for (k, &nk) in rows.iter().enumerate() {
                if let (true, Some(wb)) = (nk > 0, wbar_row[k]) {
                    nw += nk as f64 * wb;
                    nsum += nk;
                }
            }
            let w_bulk = if nsum > 0 { nw / nsum as f64 } else { f64::NAN };
            let gamma_cl = if w_bulk.is_finite() && w_bulk != 0.0 {
                w_cl / w_bulk
            } else {
                f64::NAN
            };
            Cluster {
                time,
                area,
                d_eq: (4.0 * area / std::f64::consts::PI).sqrt(),
                centroid: [p.origin[0] + sx / n, p.origin[1] + sz / n],
                mean_phi: sphi / n,
                mean_vz: if ss > 0.0 { ssv / ss } else { f64::NAN },
                w_cl,
                w_bulk,
                gamma_cl,
                cells,
            }
        })
        .collect()
}

/// How near one projected snapshot came to holding a cluster, whether or
/// not it held one: what a run with no clusters reports, so that a user can
/// see how far its flow lies from the thresholds (case settings).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Nearness {
    /// Snapshot time, s.
    pub time: f64,
    /// The largest projected `phi` of the snapshot.
    pub max_phi: f64,
    /// The largest projected area (m^2) of a 4-connected region with
    /// `phi > phi_edge`, core or not (0 if no cell exceeds `phi_edge`).
    pub largest_edge_area: f64,
    /// Projected cells with `phi > phi_edge`.
    pub cells_above_edge: u64,
    /// Projected cells with `phi > phi_core`.
    pub cells_above_core: u64,
    /// Projected cells examined.
    pub cells: u64,
}

/// [`Nearness`] of one projected snapshot at `time` (s) for the thresholds
/// of `params` (its `min_area` is not used).
pub fn nearness(p: &Projected, params: &ClusterParams, time: f64) -> Nearness {
    let largest = regions(p, params.phi_edge).iter().map(Vec::len).max().unwrap_or(0);
    let count = |t: f64| p.phi.iter().filter(|&&x| x > t).count() as u64;
    Nearness {
        time,
        max_phi: p.phi.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        largest_edge_area: largest as f64 * p.dx * p.dz,
        cells_above_edge: count(params.phi_edge),
        cells_above_core: count(params.phi_core),
        cells: p.phi.len() as u64,
    }
}

/// Per-snapshot [`Nearness`] as CSV, header
/// `time,max_phi,largest_edge_area_m2,cells_above_edge,cells_above_core,cells`.
pub fn nearness_csv(rows: &[Nearness]) -> String {
    let mut s = String::from("time,max_phi,largest_edge_area_m2,cells_above_edge,cells_above_core,cells\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{}\n",
            r.time, r.max_phi, r.largest_edge_area, r.cells_above_edge, r.cells_above_core, r.cells
        ));
    }
    s
}

/// The cluster table as CSV, one row per cluster, header
/// `time,area_m2,d_eq_m,x_m,z_m,mean_phi,mean_vz_m_s,w_cl,w_bulk,gamma_cl,cells`;
/// `cells` is the projected indices joined by `;`.
pub fn clusters_csv(clusters: &[Cluster]) -> String {
    let mut s = String::from("time,area_m2,d_eq_m,x_m,z_m,mean_phi,mean_vz_m_s,w_cl,w_bulk,gamma_cl,cells\n");
    for c in clusters {
        let cells: Vec<String> = c.cells.iter().map(|i| i.to_string()).collect();
        s.push_str(&format!(
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}\n",
            c.time,
            c.area,
            c.d_eq,
            c.centroid[0],
            c.centroid[1],
            c.mean_phi,
            c.mean_vz,
            c.w_cl,
            c.w_bulk,
            c.gamma_cl,
            cells.join(";")
        ));
    }
    s
}

/// Cluster-averaged `gamma_cl` with its iid standard error, over the clusters
/// with a finite `gamma_cl` (clusters of one snapshot are treated as
/// independent samples; pass clusters from well-separated snapshots).
pub fn gamma_summary(clusters: &[Cluster]) -> MeanSe {
    let g: Vec<f64> = clusters.iter().map(|c| c.gamma_cl).filter(|g| g.is_finite()).collect();
    mean_se(&g)
}

/// `gamma_cl` against equivalent diameter: `(bin centre, MeanSe)` (m) per bin
/// of `edges` (m, increasing; bin `b` is `[edges[b], edges[b+1])`, the last
/// bin also takes its upper edge). Fixed edges, not bins fitted to the data,
/// so that runs are compared bin by bin. Clusters outside the edges or with a
/// non-finite `gamma_cl` are left out; an empty bin has `n = 0`, NaN mean.
/// Fewer than 2 edges give an empty list.
pub fn gamma_vs_deq(clusters: &[Cluster], edges: &[f64]) -> Vec<(f64, MeanSe)> {
    if edges.len() < 2 {
        return Vec::new();
    }
    let nb = edges.len() - 1;
    let mut per: Vec<Vec<f64>> = vec![Vec::new(); nb];
    for c in clusters.iter().filter(|c| c.gamma_cl.is_finite()) {
        let d = c.d_eq;
        let b = (0..nb).find(|&b| d >= edges[b] && (d < edges[b + 1] || (b == nb - 1 && d <= edges[b + 1])));
        if let Some(b) = b {
            per[b].push(c.gamma_cl);
        }
    }
    per.iter()
        .enumerate()
        .map(|(b, g)| (0.5 * (edges[b] + edges[b + 1]), mean_se(g)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A projected field with `phi = 0.01`, `w = 0.5`, no `vz`, 1 mm cells.
    fn background(nx: usize, nz: usize) -> Projected {
        Projected {
            nx,
            nz,
            dx: 1e-3,
            dz: 1e-3,
            origin: [0.0, 0.0],
            phi: vec![0.01; nx * nz],
            w: vec![0.5; nx * nz],
            vz: vec![f64::NAN; nx * nz],
        }
    }

    fn set(p: &mut Projected, i: usize, k: usize, phi: f64, w: f64) {
        let c = i + p.nx * k;
        p.phi[c] = phi;
        p.w[c] = w;
    }

    /// Cells of a rectangle `[i0, i1) x [k0, k1)`, sorted.
    fn rect(nx: usize, i0: usize, i1: usize, k0: usize, k1: usize) -> Vec<usize> {
        let mut v: Vec<usize> = (k0..k1).flat_map(|k| (i0..i1).map(move |i| i + nx * k)).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn nearness_reports_a_region_too_small_to_count() {
        // Two dense regions, neither a cluster: a 3 x 2 patch above the edge
        // with no core, and a single core cell (area 1 mm^2 < 60 mm^2).
        let mut p = background(20, 20);
        for c in rect(20, 2, 5, 3, 5) {
            p.phi[c] = 0.25;
        }
        set(&mut p, 10, 10, 0.45, 0.5);
        let params = ClusterParams::default();
        assert!(detect(&p, &params, 0.0).is_empty());
        let n = nearness(&p, &params, 1.5);
        assert_eq!(n.time, 1.5);
        assert_eq!(n.max_phi, 0.45);
        assert!((n.largest_edge_area - 6e-6).abs() < 1e-18, "{}", n.largest_edge_area);
        assert_eq!((n.cells_above_edge, n.cells_above_core, n.cells), (7, 1, 400));
        let csv = nearness_csv(&[n]);
        assert_eq!(csv.lines().count(), 2);
        assert!(csv.lines().nth(1).unwrap().starts_with("1.5,0.45,"), "{csv}");
        // A field below the edge everywhere: no region, area 0.
        let q = background(4, 4);
        let m = nearness(&q, &params, 0.0);
        assert_eq!((m.max_phi, m.largest_edge_area, m.cells_above_edge), (0.01, 0.0, 0));
    }

    #[test]
    fn drawn_clusters_give_exact_cells_and_efficiencies() {
        // 20 x 20 mm, 1 mm cells, min area 6 cells (6 mm^2).
        let (nx, nz) = (20, 20);
        let mut p = background(nx, nz);
        p.origin = [0.1, 0.2];
        let params = ClusterParams {
            phi_edge: 0.2,
            phi_core: 0.4,
            min_area: 6e-6,
        };
        // A: 3 x 3 at i 2..5, k 2..5, phi 0.3 with a core (phi 0.5) at the
        // centre; w 0.2 in the rim, 0.1 in the core.
        for c in rect(nx, 2, 5, 2, 5) {
            set(&mut p, c % nx, c / nx, 0.3, 0.2);
        }
        set(&mut p, 3, 3, 0.5, 0.1);
        // B: 4 x 2 at i 10..14, k 2..4, phi 0.3, no core -> rejected; its w
        // (0.05) stays in the bulk of rows 2 and 3.
        for c in rect(nx, 10, 14, 2, 4) {
            set(&mut p, c % nx, c / nx, 0.3, 0.05);
        }
        // C: 2 x 2 at i 15..17, k 10..12 with a core, area 4 < 6 -> rejected.
        for c in rect(nx, 15, 17, 10, 12) {
            set(&mut p, c % nx, c / nx, 0.6, 0.3);
        }
        // D: six cells (exactly the minimum area) over rows 10..13, core at
        // (5, 11); it shares rows 10 and 11 with the rejected C, whose cells
        // (w 0.3) then count as bulk.
        for (i, k) in [(4, 11), (5, 10), (5, 12), (6, 10), (6, 12)] {
            set(&mut p, i, k, 0.25, 0.4);
        }
        set(&mut p, 5, 11, 0.45, 0.3);
        p.vz[5 + nx * 11] = -0.2;
        p.vz[4 + nx * 11] = 0.1;
        // A bulk cell in row 12 with a different w.
        set(&mut p, 9, 12, 0.01, 0.9);

        let cl = detect(&p, &params, 1.5);
        assert_eq!(cl.len(), 2, "{cl:?}");
        // All values below are sums of a few products: 1e-12 covers their
        // round-off with a wide margin.
        let tol = 1e-12;

        // Cluster A.
        let a = &cl[0];
        assert_eq!(a.cells, rect(nx, 2, 5, 2, 5));
        assert_eq!(a.time, 1.5);
        assert!((a.area - 9e-6).abs() < tol * 1e-6);
        assert!((a.d_eq - (4.0 * 9e-6 / std::f64::consts::PI).sqrt()).abs() < tol * 1e-3);
        assert!((a.centroid[0] - (0.1 + 3.5e-3)).abs() < tol);
        assert!((a.centroid[1] - (0.2 + 3.5e-3)).abs() < tol);
        assert!((a.mean_phi - (8.0 * 0.3 + 0.5) / 9.0).abs() < tol);
        assert!(a.mean_vz.is_nan());
        let w_cl = (8.0 * 0.7 * 0.2 + 0.5 * 0.1) / (8.0 * 0.7 + 0.5);
        assert!((a.w_cl - w_cl).abs() < tol);
        // Rows 2, 3 (3 cells each): 13 bulk cells at 0.5 plus the 4 of B at
        // 0.05; row 4 (3 cells): 17 cells at 0.5.
        let wb23 = (13.0 * 0.5 + 4.0 * 0.05) / 17.0;
        let wbar = (3.0 * wb23 + 3.0 * wb23 + 3.0 * 0.5) / 9.0;
        assert!((a.w_bulk - wbar).abs() < tol);
        assert!((a.gamma_cl - w_cl / wbar).abs() < tol);

        // Cluster D.
        let d = &cl[1];
        let mut want: Vec<usize> = [(5, 10), (6, 10), (4, 11), (5, 11), (5, 12), (6, 12)]
            .iter()
            .map(|(i, k)| i + nx * k)
            .collect();
        want.sort_unstable();
        assert_eq!(d.cells, want);
        assert!((d.area - 6e-6).abs() < tol * 1e-6);
        assert!((d.centroid[0] - (0.1 + 34.0 / 6.0 * 1e-3)).abs() < tol);
        assert!((d.centroid[1] - (0.2 + 11.5e-3)).abs() < tol);
        assert!((d.mean_phi - (5.0 * 0.25 + 0.45) / 6.0).abs() < tol);
        let vz = (0.45 * -0.2 + 0.25 * 0.1) / (0.45 + 0.25);
        assert!((d.mean_vz - vz).abs() < tol);
        let w_cl = (5.0 * 0.75 * 0.4 + 0.55 * 0.3) / (5.0 * 0.75 + 0.55);
        assert!((d.w_cl - w_cl).abs() < tol);
        let wb10 = (16.0 * 0.5 + 2.0 * 0.3) / 18.0;
        let wb12 = (17.0 * 0.5 + 0.9) / 18.0;
        let wbar = (2.0 * wb10 + 2.0 * wb10 + 2.0 * wb12) / 6.0;
        assert!((d.w_bulk - wbar).abs() < tol);
        assert!((d.gamma_cl - w_cl / wbar).abs() < tol);

        let csv = clusters_csv(&cl);
        assert!(csv.starts_with("time,area_m2,d_eq_m,x_m,z_m,mean_phi,mean_vz_m_s,w_cl,w_bulk,gamma_cl,cells\n"));
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.lines().nth(2).unwrap().ends_with(",205;206;224;225;245;246"));
    }

    #[test]
    fn homogeneous_w_gives_unit_efficiency() {
        // Random dense blobs over a dilute field, w = 0.37 everywhere: w_cl and
        // wbar are the same weighted mean of one value, equal to a few ulps.
        let (nx, nz) = (40, 60);
        let mut p = background(nx, nz);
        p.w = vec![0.37; nx * nz];
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..25 {
            let (ci, ck) = (rng.range(0.0, nx as f64), rng.range(0.0, nz as f64));
            let r = rng.range(1.5, 5.0);
            for k in 0..nz {
                for i in 0..nx {
                    let d2 = (i as f64 + 0.5 - ci).powi(2) + (k as f64 + 0.5 - ck).powi(2);
                    if d2 < r * r {
                        p.phi[i + nx * k] = 0.21 + 0.4 * (1.0 - d2 / (r * r));
                    }
                }
            }
        }
        let cl = detect(&p, &ClusterParams::default(), 0.0);
        assert!(cl.len() >= 3, "{}", cl.len());
        for c in &cl {
            assert!((c.gamma_cl - 1.0).abs() < 1e-14, "{c:?}");
        }
        let g = gamma_summary(&cl);
        assert!((g.mean - 1.0).abs() < 1e-14 && g.n == cl.len());
    }

    #[test]
    fn diagonal_contact_is_two_clusters() {
        let (nx, nz) = (10, 10);
        let mut p = background(nx, nz);
        for c in rect(nx, 2, 5, 2, 5).into_iter().chain(rect(nx, 5, 8, 5, 8)) {
            p.phi[c] = 0.5;
        }
        let params = ClusterParams {
            min_area: 9e-6,
            ..ClusterParams::default()
        };
        let cl = detect(&p, &params, 0.0);
        assert_eq!(cl.len(), 2);
        assert_eq!(cl[0].cells, rect(nx, 2, 5, 2, 5));
        assert_eq!(cl[1].cells, rect(nx, 5, 8, 5, 8));
        // One more cell joining them by an edge makes one 19-cell cluster.
        p.phi[5 + nx * 4] = 0.5;
        let one = detect(&p, &params, 0.0);
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].cells.len(), 19);
    }

    #[test]
    fn projection_weights_by_hand() {
        // nx = 2, ny = 3, nz = 1. Column 0: phi 0.1, 0.4, 1.0; w 0.2, 0.5 and
        // 7.0 in the cell with no gas (ignored); vz 1, -2, NaN.
        // phi = 0.5, w = (0.9*0.2 + 0.6*0.5)/1.5 = 0.32,
        // vz = (0.1*1 - 0.4*2)/0.5 = -1.4. Column 1: no solids, w 0.1, 0.2,
        // 0.6 equally weighted = 0.3, vz NaN.
        let (nx, ny, nz) = (2, 3, 1);
        let idx = |i: usize, j: usize| i + nx * j;
        let mut phi3 = vec![0.0; 6];
        let mut w3 = vec![0.0; 6];
        let mut vz3 = vec![f64::NAN; 6];
        for (j, (ph, w, v)) in [(0.1, 0.2, 1.0), (0.4, 0.5, -2.0), (1.0, 7.0, f64::NAN)].into_iter().enumerate() {
            phi3[idx(0, j)] = ph;
            w3[idx(0, j)] = w;
            vz3[idx(0, j)] = v;
        }
        for (j, w) in [0.1, 0.2, 0.6].into_iter().enumerate() {
            w3[idx(1, j)] = w;
        }
        let p = project(nx, ny, nz, 2e-3, 3e-3, &phi3, &w3, Some(&vz3));
        // Sums of three products: 1e-15.
        assert!((p.phi[0] - 0.5).abs() < 1e-15);
        assert!((p.w[0] - 0.32).abs() < 1e-15);
        assert!((p.vz[0] + 1.4).abs() < 1e-15);
        assert_eq!(p.phi[1], 0.0);
        assert!((p.w[1] - 0.3).abs() < 1e-15);
        assert!(p.vz[1].is_nan());
        let nv = project(nx, ny, nz, 2e-3, 3e-3, &phi3, &w3, None);
        assert!(nv.vz.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn empty_inputs_give_empty_outputs() {
        let p = project(0, 0, 0, 1e-3, 1e-3, &[], &[], None);
        assert!(p.phi.is_empty());
        assert!(detect(&p, &ClusterParams::default(), 0.0).is_empty());
        assert!(gamma_summary(&[]).mean.is_nan());
        assert!(gamma_vs_deq(&[], &[0.0]).is_empty());
        assert_eq!(clusters_csv(&[]).lines().count(), 1);
    }

    #[test]
    fn gamma_binned_by_diameter() {
        let mk = |d_eq: f64, gamma_cl: f64| Cluster {
            time: 0.0,
            cells: vec![],
            area: 0.0,
            d_eq,
            centroid: [0.0; 2],
            mean_phi: 0.0,
            mean_vz: 0.0,
            w_cl: 0.0,
            w_bulk: 0.0,
            gamma_cl,
        };
        let cl = [
            mk(0.005, 0.8),
            mk(0.007, 0.6),
            mk(0.012, 0.4),
            mk(0.02, 0.2), // on the last edge: in the last bin
            mk(0.015, f64::NAN),
            mk(0.03, 0.9), // outside
        ];
        let b = gamma_vs_deq(&cl, &[0.0, 0.01, 0.02]);
        assert_eq!(b.len(), 2);
        assert!((b[0].0 - 0.005).abs() < 1e-15 && b[0].1.n == 2);
        assert!((b[0].1.mean - 0.7).abs() < 1e-15);
        assert!((b[1].1.mean - 0.3).abs() < 1e-15 && b[1].1.n == 2);
        let s = gamma_summary(&cl);
        assert_eq!(s.n, 5);
        assert!((s.mean - 2.9 / 5.0).abs() < 1e-15);
    }
}
