//! The analysis on a real recorded run: `data/sample-run`, a short suspension channel recorded by `plugflow
//! simulate pipelines/scenes/sample-channel.toml` (docs/analysis.md). Its profiles are not converged; what is
//! checked holds exactly for any recording: bin sums equal what the frames hold, whatever the width, and the
//! stages run end to end on the files as the simulator writes them.

use std::path::PathBuf;

use plugflow_analysis::bins::Profile;
use plugflow_analysis::channel::{Channel, ChannelSpec};
use plugflow_analysis::{BinSpec, KineticFrame, Run};
use polars::prelude::*;

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/sample-run")
}

#[test]
fn the_sample_run_opens_with_its_species_classes_and_volume_fractions() {
    let run = Run::open(sample()).unwrap();
    let names: Vec<&str> = run.species.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["fluid", "colloid", "wall"]);
    assert_eq!(
        run.classes,
        [
            "fluid_fluid",
            "fluid_wall",
            "fluid_colloid",
            "colloid_wall",
            "colloid_colloid"
        ]
    );
    let (phi_box, phi_free) = run.phi();
    // 0.30 of the free volume 8 × 14 × 8, rounded to whole colloids.
    assert!(
        (phi_free - 0.30).abs() < 0.5 * 8.18 / 896.0 + 1e-12,
        "φ_free {phi_free}"
    );
    assert!((phi_box / phi_free - 14.0 / 16.0).abs() < 1e-12);
    assert_eq!(run.f_d(), 0.12);
}

#[test]
fn bin_sums_of_the_sample_run_match_its_frames_at_any_width() {
    let run = Run::open(sample()).unwrap();
    // Straight from the frames: the configurational τ_xy summed over every particle, per frame, averaged.
    let frames = run
        .frames()
        .unwrap()
        .group_by([col("step")])
        .agg([col("s_xy").cast(DataType::Float64).sum().alias("s")])
        .collect()
        .unwrap();
    let direct = frames.column("s").unwrap().f64().unwrap().mean().unwrap();
    let [lx, ly, lz] = run.lengths;
    let solid =
        run.species[1].particles as f64 * 4.0 / 3.0 * std::f64::consts::PI * 1.25f64.powi(3);
    for width in [0.25, 0.5, 1.0, 2.5, 16.0 / 3.0] {
        let spec = BinSpec {
            width,
            from: Some(0.0),
            skip_edges: false,
            kinetic: KineticFrame::Laboratory,
            ..BinSpec::default()
        };
        let p = Profile::compute(&run, &spec).unwrap();
        assert_eq!(p.frames, 10, "a frame every 400 steps of 4 000");
        let sum = |f: &dyn Fn(&plugflow_analysis::bins::Bin) -> f64| -> f64 {
            p.bins.iter().map(|b| f(b) * b.volume).sum()
        };
        for (s, species) in run.species.iter().enumerate().filter(|(_, s)| !s.frozen) {
            let n = sum(&|b| b.density[s].mean);
            assert!(
                (n - species.particles as f64).abs() < 1e-9,
                "width {width}: {n} {}",
                species.name
            );
        }
        // Colloid centres stay R from the planar walls, so every sphere lies wholly in the box.
        let v = sum(&|b| b.phi.unwrap().mean);
        assert!(
            (v - solid).abs() < 1e-9 * solid,
            "width {width}: solid {v} vs {solid}"
        );
        let classes: f64 = (0..run.classes.len())
            .map(|k| sum(&|b| b.stress[k][3].mean))
            .sum();
        let config = sum(&|b| b.total[3].mean - b.kinetic[3].mean);
        assert!(
            (config - direct).abs() < 1e-9 * direct.abs().max(1.0),
            "width {width}: {config} vs {direct}"
        );
        assert!(
            (classes - direct).abs() < 1e-6 * direct.abs().max(1.0),
            "width {width}: classes {classes}"
        );
        assert!((p.bins.iter().map(|b| b.volume).sum::<f64>() - lx * ly * lz).abs() < 1e-9);
    }
}

#[test]
fn the_channel_stage_runs_on_the_sample() {
    let run = Run::open(sample()).unwrap();
    let (c, profile) =
        Channel::analyze(&run, &BinSpec::default(), &ChannelSpec::default()).unwrap();
    assert_eq!(
        profile.bins.len(),
        7,
        "16 / 2.5 → 7 bins, the last one partial"
    );
    // Force balance: 0.12 × N_fluid over the two walls.
    let n_fluid = run.species[0].particles as f64;
    assert!((c.wall_stress.force_balance - 0.12 * n_fluid / 128.0).abs() < 1e-12);
    assert!(c.wall_stress.thermo.is_some());
    assert!(c.momentum.residual.is_finite() && c.momentum.noise.is_finite());
    assert!(
        c.plug.is_some()
            || c.no_plug
                .as_deref()
                .is_some_and(|w| w.starts_with("no plug"))
    );
}
