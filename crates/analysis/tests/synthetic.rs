//! The analysis on synthetic recorded runs: particles on a lattice with a prescribed velocity and stress field,
//! written in the frames' own layout (docs/outputs.md), so every expected number is known in closed form.

use std::path::{Path, PathBuf};

use plugflow_analysis::bins::Profile;
use plugflow_analysis::channel::{Channel, ChannelSpec};
use plugflow_analysis::{AnalysisError, BinSpec, KineticFrame, Run, fit};
use plugflow_schema::Manifest;
use plugflow_schema::manifest::{BodyForceFacts, RunFacts, SpeciesRecord, WallFacts};
use polars::prelude::*;

const LX: f64 = 6.0;
const LY: f64 = 20.0;
const WALL: f64 = 1.0;
/// Lattice spacing along y: it divides every width tested, so each bin holds whole layers.
const DY: f64 = 0.25;
const PER_LAYER: usize = 16;
const COLLOID_MASS: f64 = 24.5;
const RADIUS: f64 = 1.25;
const DT: f64 = 0.01;
/// Per-particle volume: the stress × volume of a particle is its stress density times this.
const CELL: f64 = LX * LX * DY / PER_LAYER as f64;
const DENSITY: f64 = 1.0 / CELL;
const FORCE: f64 = 0.1;
/// Alternating v_y and in-bin τ_xz spread.
const VY: f64 = 0.3;
const SPREAD: f64 = 0.7;

/// A prescribed field: v_x(y) for frame f, and τ_xy(y).
struct Field {
    vx: Box<dyn Fn(f64, usize) -> f64>,
}

fn tau_xy(y: f64) -> f64 {
    // The momentum balance of a uniform fluid driven by FORCE: dτ_xy/dy = −F n.
    FORCE * DENSITY * (LY / 2.0 - y)
}

/// Writes a run directory with `frames` frames (every 500 steps) of fluid on the lattice between the walls and
/// `colloids` (y positions) of one colloid species.
fn write_run(dir: &Path, field: &Field, frames: usize, colloids: &[f64]) -> PathBuf {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir.join("particles.parquet")).expect("dir");
    let steps = 500 * (frames as u64 - 1).max(1);
    let scene = format!(
        "title = \"synthetic\"\n[box]\nlengths = [{LX}, {LY}, {LX}]\n[run]\ndt = {DT}\nsteps = {steps}\n\
         [output]\nequilibration_fraction = 0.0\n\
         [walls]\nspecies = \"wall\"\ntopology = \"planar\"\nthickness = {WALL}\n\
         [body_force]\nkind = \"constant\"\nforce = [{FORCE}, 0.0, 0.0]\nspecies = [\"fluid\"]\n"
    );
    std::fs::write(dir.join("scene.toml"), &scene).expect("scene");
    let layers = ((LY - 2.0 * WALL) / DY).round() as usize;
    let fluid = layers * PER_LAYER;
    // The manifest as the simulator would write it for this scene (the contract of plugflow-schema).
    let species =
        |name: &str, mass: f64, radius: f64, particles: usize, frozen: bool| SpeciesRecord {
            name: name.into(),
            mass,
            radius,
            particles,
            frozen,
        };
    let mut manifest = Manifest::new(&scene, "synthetic", 0);
    manifest.species = vec![
        species("fluid", 1.0, 0.0, fluid, false),
        species("colloid", COLLOID_MASS, RADIUS, colloids.len(), false),
        species("wall", 1.0, 0.0, 100, true),
    ];
    manifest.free_volume = Some(LX * LX * (LY - 2.0 * WALL));
    manifest.run = Some(RunFacts {
        title: "synthetic".into(),
        lengths: [LX, LY, LX],
        dt: DT,
        steps,
        equilibration_fraction: 0.0,
        frame_interval: 500,
        walls: Some(WallFacts {
            topology: "planar".into(),
            species: "wall".into(),
            thickness: WALL,
            amplitude: 0.0,
            wavelength: None,
        }),
        body_force: Some(BodyForceFacts {
            force: [FORCE, 0.0, 0.0],
            species: vec![0],
            per_mass: false,
        }),
        reverse_poiseuille: None,
        pairs: Vec::new(),
        wall_reach: 0.0,
    });
    manifest
        .write(&dir.join("manifest.json"))
        .expect("manifest");
    let side = (PER_LAYER as f64).sqrt() as usize;
    let mut cols: std::collections::BTreeMap<&str, Vec<f32>> = Default::default();
    let (mut step, mut time, mut id, mut species) = (vec![], vec![], vec![], vec![]);
    let names = [
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "s_xx",
        "s_yy",
        "s_zz",
        "s_xy",
        "s_xz",
        "s_yz",
        "s_fluid_fluid_xx",
        "s_fluid_fluid_yy",
        "s_fluid_fluid_zz",
        "s_fluid_fluid_xy",
        "s_fluid_fluid_xz",
        "s_fluid_fluid_yz",
    ];
    for f in 0..frames {
        for i in 0..fluid + colloids.len() {
            step.push(500 * f as u64);
            time.push(500.0 * f as f64 * DT);
            id.push(i as u32);
            let (y, x, z, sp) = if i < fluid {
                let layer = i / PER_LAYER;
                let k = i % PER_LAYER;
                let y = WALL + (layer as f64 + 0.5) * DY;
                let x = ((k % side) as f64 + 0.5) * LX / side as f64;
                let z = ((k / side) as f64 + 0.5) * LX / side as f64;
                (y, x, z, 0u16)
            } else {
                (colloids[i - fluid], 3.0, 3.0, 1u16)
            };
            species.push(sp);
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            let fluid_row = sp == 0;
            let mut put = |name: &'static str, v: f64| cols.entry(name).or_default().push(v as f32);
            put("x", x);
            put("y", y);
            put("z", z);
            put("vx", if fluid_row { (field.vx)(y, f) } else { 0.0 });
            put("vy", if fluid_row { sign * VY } else { 0.0 });
            put("vz", 0.0);
            let sxy = if fluid_row { tau_xy(y) * CELL } else { 0.0 };
            let sxz = if fluid_row {
                (sign * SPREAD + 0.1 * f as f64) * CELL
            } else {
                0.0
            };
            let sxx = if fluid_row { -2.0 * CELL } else { -5.0 };
            for (name, v) in [
                ("s_xx", sxx),
                ("s_yy", -CELL),
                ("s_zz", 0.0),
                ("s_xy", sxy),
                ("s_xz", sxz),
                ("s_yz", 0.0),
            ] {
                put(name, v);
            }
            // One class holding half of each component: the other half belongs to no recorded class.
            for (name, v) in [
                ("s_fluid_fluid_xx", sxx / 2.0),
                ("s_fluid_fluid_yy", -0.5 * CELL),
                ("s_fluid_fluid_zz", 0.0),
                ("s_fluid_fluid_xy", sxy / 2.0),
                ("s_fluid_fluid_xz", sxz / 2.0),
                ("s_fluid_fluid_yz", 0.0),
            ] {
                put(name, v);
            }
        }
    }
    let mut columns = vec![
        Column::new("step".into(), step),
        Column::new("time".into(), time),
        Column::new("id".into(), id),
        Column::new("species".into(), species),
    ];
    for name in names {
        columns.push(Column::new(name.into(), cols.remove(name).expect("column")));
    }
    let mut df = DataFrame::new_infer_height(columns).expect("frame");
    let file =
        std::fs::File::create(dir.join("particles.parquet/part-00000.parquet")).expect("part");
    ParquetWriter::new(file).finish(&mut df).expect("parquet");
    dir.to_path_buf()
}

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("plugflow-analysis-{}-{name}", std::process::id()))
}

/// v = 4 + 0.02 (y − 10)² − … a parabola, plus 0.1 per frame.
fn parabola() -> Field {
    Field {
        vx: Box::new(|y, f| 5.0 - 0.04 * (y - LY / 2.0).powi(2) + 0.1 * f as f64),
    }
}

fn spec(width: f64) -> BinSpec {
    BinSpec {
        width,
        skip_edges: false,
        from: Some(0.0),
        ..BinSpec::default()
    }
}

#[test]
fn rebinning_at_several_widths_reproduces_the_prescribed_profiles() {
    let dir = write_run(&scratch("profiles"), &parabola(), 4, &[]);
    let run = Run::open(&dir).unwrap();
    for width in [0.5, 1.0, 2.5] {
        for kinetic in [KineticFrame::Laboratory, KineticFrame::Relative] {
            let p = Profile::compute(
                &run,
                &BinSpec {
                    kinetic,
                    ..spec(width)
                },
            )
            .unwrap();
            assert_eq!(p.frames, 4);
            for b in p.bins.iter().filter(|b| b.lo >= WALL && b.hi <= LY - WALL) {
                let c = b.centre;
                let close = |got: f64, want: f64, what: &str| {
                    assert!(
                        (got - want).abs() <= 1e-5 * want.abs().max(1.0),
                        "width {width}, bin at {c}: {what} = {got}, want {want}"
                    )
                };
                close(b.density[0].mean, DENSITY, "fluid density");
                // The mean over whole lattice layers of a parabola: the value at the centre, plus f''·(w² − h²)/24,
                // plus the frames' mean shift 0.15.
                let curvature = -0.08;
                let want_v = 5.0 - 0.04 * (c - LY / 2.0).powi(2)
                    + curvature * (width * width - DY * DY) / 24.0
                    + 0.15;
                close(b.velocity[0].mean, want_v, "v_x");
                close(b.vx_species[0].mean, want_v, "fluid v_x");
                close(b.total[3].mean, tau_xy(c), "τ_xy");
                close(b.stress[0][3].mean, tau_xy(c) / 2.0, "fluid–fluid τ_xy");
                // Alternating v_y = ±0.3 with v_x even across each layer: −m n ⟨v_y²⟩, and no xy part.
                close(b.kinetic[1].mean, -DENSITY * VY * VY, "kinetic τ_yy");
                close(b.kinetic[3].mean, 0.0, "kinetic τ_xy");
                close(b.total[1].mean, -DENSITY * CELL - DENSITY * VY * VY, "τ_yy");
                // Eq. 9 within the bin: τ_xz of the particles is ±0.7 about the frame's 0.1·f.
                close(b.dtau2[4], SPREAD * SPREAD, "⟨Δτ_xz²⟩");
                // In time the bin's τ_xz runs 0, 0.1, 0.2, 0.3: variance 0.0125.
                close(b.var_tau[4], 0.0125, "var τ_xz");
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sums_over_bins_do_not_depend_on_the_width_or_offset() {
    let colloids = [0.3, 4.0, 9.9, 15.2, 19.6];
    let dir = write_run(&scratch("sums"), &parabola(), 2, &colloids);
    let run = Run::open(&dir).unwrap();
    let mut reference: Option<[f64; 4]> = None;
    for (width, offset) in [
        (0.5, 0.0),
        (1.0, 0.0),
        (2.5, 0.0),
        (0.7, 0.0),
        (1.3, 0.45),
        (20.0, 0.0),
    ] {
        let p = Profile::compute(
            &run,
            &BinSpec {
                offset,
                ..spec(width)
            },
        )
        .unwrap();
        let total_volume: f64 = p.bins.iter().map(|b| b.volume).sum();
        assert!(
            (total_volume - LX * LY * LX).abs() < 1e-9,
            "bins of {width} cover {total_volume}"
        );
        let sum = |f: &dyn Fn(&plugflow_analysis::bins::Bin) -> f64| {
            p.bins.iter().map(|b| f(b) * b.volume).sum::<f64>()
        };
        let sums = [
            sum(&|b| b.density[0].mean),
            sum(&|b| b.density[1].mean),
            sum(&|b| b.phi.unwrap().mean),
            sum(&|b| b.total[3].mean),
        ];
        let solid = colloids.len() as f64 * 4.0 / 3.0 * std::f64::consts::PI * RADIUS.powi(3);
        // A colloid at y = 0.3 or 19.6 pokes out of [0, L_y]: in a channel that part is wall, and the
        // analysis has no periodic image along y there, so it is cut.
        let cut = |d: f64| {
            std::f64::consts::PI * (RADIUS - d).powi(2) * (3.0 * RADIUS - (RADIUS - d)) / 3.0
        };
        let expected_solid = solid - cut(0.3f32 as f64) - cut(LY - 19.6f32 as f64);
        assert!(
            (sums[2] - expected_solid).abs() < 1e-9 * solid,
            "width {width}: solid {} vs {expected_solid}",
            sums[2]
        );
        assert!((sums[1] - colloids.len() as f64).abs() < 1e-9);
        match reference {
            None => reference = Some(sums),
            Some(r) => {
                for (a, b) in r.iter().zip(&sums) {
                    assert!(
                        (a - b).abs() <= 1e-9 * a.abs().max(1.0),
                        "width {width}, offset {offset}: {sums:?} vs {r:?}"
                    );
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_time_window_selects_frames_and_one_outside_the_run_is_rejected() {
    let dir = write_run(&scratch("window"), &parabola(), 4, &[]);
    let run = Run::open(&dir).unwrap();
    // Frames at τ = 0, 5, 10, 15; [5, 10] holds two, with mean shift 0.15 → 0.15 of frames 1 and 2.
    let p = Profile::compute(
        &run,
        &BinSpec {
            from: Some(5.0),
            to: Some(10.0),
            ..spec(1.0)
        },
    )
    .unwrap();
    assert_eq!(p.frames, 2);
    assert_eq!(p.window, (5.0, 10.0));
    let b = &p.bins[10];
    let want = 5.0 - 0.04 * (b.centre - LY / 2.0).powi(2) - 0.08 * (1.0 - DY * DY) / 24.0 + 0.15;
    assert!((b.velocity[0].mean - want).abs() < 1e-5);
    for (from, to) in [(20.0, 30.0), (-10.0, -1.0)] {
        let e = Profile::compute(
            &run,
            &BinSpec {
                from: Some(from),
                to: Some(to),
                ..spec(1.0)
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("outside the frames"), "{e}");
        assert!(e.to_string().contains("[0, 15]"), "{e}");
    }
    let e = Profile::compute(
        &run,
        &BinSpec {
            from: Some(10.0),
            to: Some(5.0),
            ..spec(1.0)
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("is empty"), "{e}");
    let e = Profile::compute(
        &run,
        &BinSpec {
            width: 0.0,
            ..spec(1.0)
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("positive"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Slip zone of v_s for d < D0 from each wall, a quadratic rise to v_c over B, the plug beyond.
const V_S: f64 = 1.0;
const V_C: f64 = 3.0;
const D0: f64 = 1.5;
const B: f64 = 5.0;

fn plug_profile(d: f64) -> f64 {
    if d < D0 {
        V_S
    } else if d < D0 + B {
        let s = (d - D0) / B;
        V_S + (V_C - V_S) * (1.0 - (1.0 - s).powi(2))
    } else {
        V_C
    }
}

#[test]
fn eq10_finds_the_prescribed_shear_layer_edge() {
    let field = Field {
        vx: Box::new(|y, _| plug_profile((y - WALL).min(LY - WALL - y))),
    };
    let dir = write_run(&scratch("edge"), &field, 2, &[]);
    let run = Run::open(&dir).unwrap();
    let bins = BinSpec {
        width: 0.5,
        from: Some(0.0),
        ..BinSpec::default()
    };
    let (c, _) = Channel::analyze(&run, &bins, &ChannelSpec::default()).unwrap();
    let plug = c.plug.as_ref().expect("a plug");
    assert!(
        (plug.velocity - V_C).abs() < 1e-5,
        "v_c = {}",
        plug.velocity
    );
    // With 0.5-wide bins the kept bin [0.5, 1) is inside the wall and empty: v_s is read in [1, 1.5), the first
    // bin wholly between the trough planes (the paper's second bin for its 2.5-wide bins).
    assert!((c.slip - V_S).abs() < 1e-5, "v_s = {}", c.slip);
    let layer = c.layer.as_ref().expect("a shear layer");
    // v = v_s + 0.95 (v_c − v_s) at d = D0 + B (1 − √0.05); linear interpolation of bin means is good to about
    // 0.75 w²/B = 0.04 (docs/analysis.md).
    let want = D0 + B * (1.0 - 0.05f64.sqrt());
    for edge in [&layer.lower, &layer.upper] {
        assert!(
            (edge.thickness - want).abs() < 0.04,
            "b = {}, want {want}",
            edge.thickness
        );
    }
    // The yield point reads the prescribed τ_xy at the edge.
    assert!((layer.yield_tau_xy - tau_xy(WALL + layer.lower.thickness)).abs() < 0.02);
    // The momentum balance of this field is exact: τ_xy is the integral of the body force.
    assert!(
        c.momentum.residual < 1e-5,
        "residual {}",
        c.momentum.residual
    );
    assert!((c.momentum.zero - LY / 2.0).abs() < 1e-4);
    assert!(
        (c.wall_stress.profile - c.wall_stress.force_balance).abs()
            < 1e-4 * c.wall_stress.force_balance
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_other_yield_criteria_find_their_own_edges() {
    use plugflow_analysis::channel::YieldCriterion;
    let field = Field {
        vx: Box::new(|y, _| plug_profile((y - WALL).min(LY - WALL - y))),
    };
    let dir = write_run(&scratch("criteria"), &field, 2, &[]);
    let run = Run::open(&dir).unwrap();
    let bins = BinSpec {
        width: 0.5,
        from: Some(0.0),
        ..BinSpec::default()
    };
    // Shear rate: γ̇ = 2 (v_c − v_s)(1 − s)/B falls to 10 % of its wall value at s = 0.9, d = D0 + 0.9 B; bin
    // centred differences on 0.5-wide bins place it to within a bin.
    let (c, _) = Channel::analyze(
        &run,
        &bins,
        &ChannelSpec {
            criterion: YieldCriterion::ShearRate,
            ..ChannelSpec::default()
        },
    )
    .unwrap();
    let layer = c
        .layer
        .clone()
        .unwrap_or_else(|| panic!("a layer by shear rate: {:?}", c.no_plug));
    let want = D0 + 0.9 * B;
    for edge in [&layer.lower, &layer.upper] {
        assert!(
            (edge.thickness - want).abs() < 0.5,
            "b = {}, want {want}",
            edge.thickness
        );
    }
    // Stress: in the layer τ_xy = τ_edge + (F n B / γ̇_wall)·γ̇, a Bingham law (n = 1) whose yield stress is τ_xy
    // at the end of the layer, d = D0 + B.
    let (c, _) = Channel::analyze(
        &run,
        &bins,
        &ChannelSpec {
            criterion: YieldCriterion::Stress,
            ..ChannelSpec::default()
        },
    )
    .unwrap();
    let layer = c.layer.expect("a layer by stress");
    let want = D0 + B;
    let hb = layer.herschel_bulkley[0]
        .as_ref()
        .expect("a Herschel–Bulkley fit");
    assert!((hb.n - 1.0).abs() < 0.15, "n = {}", hb.n);
    assert!(
        (hb.tau_y - tau_xy(WALL + want)).abs() < 0.05 * tau_xy(WALL),
        "τ_y = {}",
        hb.tau_y
    );
    for edge in [&layer.lower, &layer.upper] {
        assert!(
            (edge.thickness - want).abs() < 0.5,
            "b = {}, want {want}",
            edge.thickness
        );
    }
    // The velocity criterion's edge carries an error: zero here, where the frames repeat one field exactly.
    let (c, _) = Channel::analyze(&run, &bins, &ChannelSpec::default()).unwrap();
    let layer = c.layer.expect("a layer");
    assert!(
        layer.thickness_err.is_nan() || layer.thickness_err < 1e-6,
        "{}",
        layer.thickness_err
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_parabola_has_no_plug() {
    let dir = write_run(&scratch("parabola"), &parabola(), 2, &[]);
    let run = Run::open(&dir).unwrap();
    let bins = BinSpec {
        width: 0.5,
        from: Some(0.0),
        ..BinSpec::default()
    };
    let (c, _) = Channel::analyze(&run, &bins, &ChannelSpec::default()).unwrap();
    assert!(c.plug.is_none() && c.layer.is_none());
    let why = c.no_plug.unwrap();
    assert!(why.starts_with("no plug detected"), "{why}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fits_recover_known_laws_and_refuse_what_they_cannot_fit() {
    // τ = 2.5 γ̇^0.3 with ±2 % deterministic scatter.
    let x: Vec<f64> = (1..=12).map(|i| 0.01 * i as f64).collect();
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| 2.5 * v.powf(0.3) * (1.0 + 0.02 * if i % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let p = fit::power_law("test", &x, &y).unwrap();
    assert!(
        (p.n - 0.3).abs() < 0.01 && (p.k / 2.5 - 1.0).abs() < 0.05,
        "{p:?}"
    );
    assert!(p.r2 > 0.97 && p.r2 < 1.0);
    let exact: Vec<f64> = x.iter().map(|v| 2.5 * v.powf(0.3)).collect();
    let p = fit::power_law("test", &x, &exact).unwrap();
    assert!((p.n - 0.3).abs() < 1e-12 && (p.k - 2.5).abs() < 1e-10);
    // The paper's 60 % yield surface, τ_xx = −6759 τ_xy² + 2421 τ_xy − 306.
    let txy = [0.15, 0.16, 0.17, 0.18, 0.19];
    let txx: Vec<f64> = txy
        .iter()
        .map(|t| -6759.0 * t * t + 2421.0 * t - 306.0)
        .collect();
    let q = fit::polynomial("yield", &txy, &txx, 2).unwrap();
    for (got, want) in q.coefficients.iter().zip([-306.0, 2421.0, -6759.0]) {
        assert!((got - want).abs() < 1e-6 * want.abs(), "{q:?}");
    }
    let e = fit::power_law("two runs", &x[..2], &y[..2]).unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::TooFewPoints {
                points: 2,
                needed: 3,
                ..
            }
        ),
        "{e}"
    );
    let e =
        fit::polynomial("one v_c", &[1.0, 1.0, 1.0, 1.0], &[1.0, 2.0, 3.0, 4.0], 2).unwrap_err();
    assert!(matches!(e, AnalysisError::Singular { .. }), "{e}");
    assert!(e.to_string().contains("singular"));
    let e = fit::power_law("negative", &[1.0, 2.0, 3.0], &[1.0, -2.0, 3.0]).unwrap_err();
    assert!(e.to_string().contains("not positive"), "{e}");
}

#[test]
fn a_sweep_groups_runs_and_fits_across_them() {
    use plugflow_analysis::sweep::{Outcome, Sweep};
    // Three runs of one φ and walls whose plug moves at 1.5, 3 and 4.5 times the base profile.
    let mut channels = Vec::new();
    for (i, scale) in [0.5, 1.0, 1.5].into_iter().enumerate() {
        let field = Field {
            vx: Box::new(move |y, _| scale * plug_profile((y - WALL).min(LY - WALL - y))),
        };
        let dir = write_run(&scratch(&format!("sweep{i}")), &field, 2, &[]);
        let run = Run::open(&dir).unwrap();
        let bins = BinSpec {
            width: 0.5,
            from: Some(0.0),
            ..BinSpec::default()
        };
        channels.push(
            Channel::analyze(&run, &bins, &ChannelSpec::default())
                .unwrap()
                .0,
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
    let sweep = Sweep::new(&channels);
    assert_eq!(sweep.groups.len(), 1);
    let g = &sweep.groups[0];
    assert_eq!(
        (g.phi.as_str(), g.walls.as_str(), g.runs.len()),
        ("0.00", "planar", 3)
    );
    assert_eq!(sweep.topology.len(), 3);
    // The same stress field in every run and velocities scaled: τ_w does not depend on v_c (n = 0), and the
    // layer's shear rates scale with the runs while its stresses do not.
    match &g.wall_law {
        Outcome::Fit(p) => assert!(p.n.abs() < 1e-6, "{p:?}"),
        Outcome::Failed { error } => panic!("{error}"),
    }
    match &g.power_law {
        Outcome::Fit(p) => assert!(p.points > 6, "{p:?}"),
        Outcome::Failed { error } => panic!("{error}"),
    }
    // A quadratic through three (v_c, |τ_xx|) points is determined; the yield surface likewise.
    assert!(
        g.plug_stress.error().is_none(),
        "{:?}",
        g.plug_stress.error()
    );
    // The edge sits at the same distance in every run, so all three yield points coincide: no quadratic.
    let e = g
        .yield_surface
        .tau_xx
        .error()
        .expect("a singular yield-surface fit");
    assert!(e.contains("singular"), "{e}");
}

#[test]
fn the_species_temperature_is_the_spread_about_its_own_bin_mean() {
    // A v_x that is the same in every layer (shifting by frame) and v_y = ±0.3 alternating: in a bin of n fluid
    // particles m·Σ|v − v̄|² / (3(n − 1)) = 0.09·n / (3(n − 1)) in every frame, the frame's common v_x dropping
    // out. The two colloids sit in different bins, so no bin has a colloid temperature.
    let field = Field {
        vx: Box::new(|_, f| 2.0 + 0.1 * f as f64),
    };
    let dir = write_run(&scratch("temperature"), &field, 4, &[5.0, 12.0]);
    let run = Run::open(&dir).unwrap();
    for width in [0.5, 2.5] {
        let p = Profile::compute(&run, &spec(width)).unwrap();
        for b in p.bins.iter().filter(|b| b.lo >= WALL && b.hi <= LY - WALL) {
            let n = PER_LAYER as f64 * (b.hi - b.lo) / DY;
            let want = VY * VY * n / (3.0 * (n - 1.0));
            let got = b.kt_species[0].mean;
            assert!(
                (got - want).abs() < 1e-6 * want,
                "width {width}, bin at {}: fluid kT {got}, want {want}",
                b.centre
            );
            assert!(
                b.kt_species[1].mean.is_nan(),
                "a lone colloid has no temperature"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
