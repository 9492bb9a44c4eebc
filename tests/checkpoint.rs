//! Checkpoints: a run split by a checkpoint and a resume gives the same bits
//! as the uninterrupted run (the coupled riser with insertion, outlets,
//! pulses and analyses; the DEM-only pour).

use cfddem::case::Case;
use cfddem::checkpoint::Checkpoint;
use cfddem::simulation::Simulation;
use std::path::Path;

fn riser(duration: f64) -> Simulation {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("cases/riser_small.toml")).unwrap();
    let text = text
        .replace("duration = 0.15", &format!("duration = {duration}"))
        .replace("series_interval = 0.005", "series_interval = 0.0005")
        .replace("[analysis]\nstart = 0.08", "[analysis]\nstart = 0.001\nsample_every = 3")
        .replace("snapshot_every = 20", "snapshot_every = 7")
        .replace("start = 0.08\nwidth = 0.01", "start = 0.0015\nwidth = 0.001");
    Simulation::new(Case::from_toml(&text, root).unwrap()).unwrap()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_same(a: &Simulation, b: &Simulation) {
    assert_eq!(a.steps_done, b.steps_done);
    assert_eq!(a.time.to_bits(), b.time.to_bits());
    if let (Some(da), Some(db)) = (&a.dem, &b.dem) {
        let (pa, pb) = (&da.particles, &db.particles);
        assert_eq!(pa.id, pb.id, "particle ids and storage order");
        for i in 0..pa.len() {
            for d in 0..3 {
                assert_eq!(pa.x[i][d].to_bits(), pb.x[i][d].to_bits(), "x of particle {}", pa.id[i]);
                assert_eq!(pa.v[i][d].to_bits(), pb.v[i][d].to_bits(), "v of particle {}", pa.id[i]);
                assert_eq!(pa.w[i][d].to_bits(), pb.w[i][d].to_bits(), "w of particle {}", pa.id[i]);
            }
        }
        assert_eq!(pa.active, pb.active);
        assert_eq!(
            da.wall_springs.in_use_by_id(pa),
            db.wall_springs.in_use_by_id(pb),
            "wall springs in use"
        );
        assert_eq!(da.solids_budget(), db.solids_budget());
    }
    if let (Some(ga), Some(gb)) = (&a.gas, &b.gas) {
        for d in 0..3 {
            assert_eq!(bits(&ga.u[d]), bits(&gb.u[d]), "gas velocity {d}");
        }
        assert_eq!(bits(&ga.p), bits(&gb.p), "pressure");
        for (sa, sb) in ga.species.iter().zip(&gb.species) {
            assert_eq!(bits(&sa.w), bits(&sb.w), "species {}", sa.name);
        }
    }
    let ser = |s: &Simulation| serde_json::to_string(&s.series).unwrap();
    assert_eq!(ser(a), ser(b), "run series");
    if let (Some(sa), Some(sb)) = (&a.sampler, &b.sampler) {
        let ra = serde_json::to_string(&cfddem::riser::analyse(sa, None)).unwrap();
        let rb = serde_json::to_string(&cfddem::riser::analyse(sb, None)).unwrap();
        assert_eq!(ra, rb, "riser analyses");
        assert_eq!(bits(&sa.avg.phi), bits(&sb.avg.phi));
    }
}

fn split_and_resume(mut first: Simulation, total: f64) -> Simulation {
    let (_, r) = first.run(|_, _| {});
    r.expect("first half");
    let path = std::env::temp_dir().join(format!(
        "cfddem_checkpoint_test_{}.bin",
        std::process::id() ^ (total.to_bits() as u32)
    ));
    Checkpoint::of(&first, None).write(&path).expect("write");
    drop(first);
    let (mut resumed, _) = Checkpoint::read(&path).expect("read").restore(Some(total)).expect("restore");
    let _ = std::fs::remove_file(&path);
    let (_, r) = resumed.run(|_, _| {});
    r.expect("second half");
    resumed
}

/// 80 gas steps of the reduced riser, split at 40: particles, gas, species,
/// series and analyses bit for bit.
#[test]
fn riser_resumed_is_bit_identical() {
    let mut whole = riser(0.004);
    let (_, r) = whole.run(|_, _| {});
    r.expect("uninterrupted");
    let resumed = split_and_resume(riser(0.002), 0.004);
    assert!(whole.dem.as_ref().unwrap().solids_budget().inserted > 50);
    assert_same(&whole, &resumed);
}

/// The DEM-only pour (built-in default before the riser), split in the middle.
#[test]
fn pour_resumed_is_bit_identical() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("cases/pour.toml")).unwrap();
    // The checkpoint keeps the case's text, so the settings go into the text.
    let dur = |t: f64| {
        let text = text
            .replace("duration = 0.15", &format!("duration = {t}"))
            .replace("[output]", "[output]\nseries_interval = 0.001");
        Simulation::new(Case::from_toml(&text, root).unwrap()).unwrap()
    };
    let mut whole = dur(0.02);
    let (_, r) = whole.run(|_, _| {});
    r.expect("uninterrupted");
    let resumed = split_and_resume(dur(0.01), 0.02);
    assert_same(&whole, &resumed);
}
