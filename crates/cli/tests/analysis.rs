//! The analysis stage on a real channel run: the momentum balance of the recorded stress (issue 6).
//!
//! Quantity: τ_xy(y) of the re-binned frames against the integral of the body force density across the channel,
//! rms residual over the bins beyond the walls' reach relative to the rms of the prediction. Reference: the
//! exact steady-state momentum balance dτ_xy/dy = −F·n(y). Tolerance: 2 % (the issue's). Why it can pass: the
//! residual of a balance that holds is the statistical error of the bin stresses, and that error is set by the
//! frame count against the signal: the bin's τ_xy scatters by ≈ 0.5 kT/r_c³ per frame whatever the drive, while
//! the signal grows with F_D. At F_D = 0.12, 2 000 frames 40 steps apart over 800 τ gave a block noise of 1.3 % and
//! a residual of 1.29 %, and half that run (400 τ) a residual of 1.90 % at a block noise of 1.07 % (blocks of 40 τ
//! underrate the slow hydrodynamic fluctuations; the channel's slowest shear mode lives 35 τ). Driving twice as
//! hard halves the relative noise for the same frames, so this test runs F_D = 0.24 (centre velocity 5.2) for
//! 400 τ, 2 000 frames 20 steps apart: residual 0.44 % at a block noise of 0.67 %, at 60 % of the steps. Setting:
//! the validation channel (10 × 12 × 12, walls at y = 1 and 11), after 200 τ, six viscous times H²/(π²ν), to reach
//! the steady state (the balance is exact in any steady state, the shear heating of the harder drive included).

mod common;
use common::plugflow_ok;

use std::path::Path;
use std::process::Command;

#[test]
fn the_recorded_stress_of_a_channel_balances_the_body_force_within_2_percent() {
    let root = std::env::temp_dir().join(format!("plugflow-momentum-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../pipelines/scenes/channel-validation.toml"
    );
    let force = "body_force.force=[0.24, 0.0, 0.0]";
    let (warm, run, analysis) = (root.join("warm"), root.join("run"), root.join("analysis"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    plugflow_ok(&[
        "simulate",
        scene,
        "--out",
        &s(&warm),
        "--steps",
        "20000",
        "--quiet",
        "--set",
        force,
        "--set",
        "output.frame_interval=1000000000",
        "--set",
        "output.checkpoint_interval=1000000000",
    ]);
    plugflow_ok(&[
        "simulate",
        scene,
        "--out",
        &s(&run),
        "--initial",
        &s(&warm.join("checkpoint.bin")),
        "--steps",
        "40000",
        "--quiet",
        "--set",
        force,
        "--set",
        "output.frame_interval=20",
        "--set",
        "output.checkpoint_interval=1000000000",
        "--set",
        "output.equilibration_fraction=0.0",
    ]);
    plugflow_ok(&[
        "analyze",
        "channel",
        &s(&run),
        "--width",
        "1.0",
        "--from",
        "0",
        "--out",
        &s(&analysis),
    ]);
    let text = std::fs::read_to_string(analysis.join("channel.json")).unwrap();
    let c: serde_json::Value = serde_json::from_str(&text).unwrap();
    let residual = c["momentum"]["residual"].as_f64().unwrap();
    let noise = c["momentum"]["noise"].as_f64().unwrap();
    let used = c["momentum"]["y"].as_array().unwrap().len();
    eprintln!(
        "momentum balance over {used} bins: residual {:.2} %, noise {:.2} %",
        100.0 * residual,
        100.0 * noise
    );
    assert_eq!(
        used, 8,
        "bins of width 1 from y = 2 to 10 lie beyond the walls' reach"
    );
    assert!(
        noise < 0.02,
        "the run is too noisy ({:.2} %) to test a 2 % balance",
        100.0 * noise
    );
    assert!(
        residual < 0.02,
        "momentum balance residual {:.2} % (noise {:.2} %)",
        100.0 * residual,
        100.0 * noise
    );
    eprintln!(
        "wall shear stress: force balance {}, line through the interior bins {}, wall counters {}",
        c["wall_stress"]["force_balance"], c["wall_stress"]["profile"], c["wall_stress"]["thermo"]
    );
    // The tables are for sharing: pyarrow and DuckDB read them, and they agree with their CSV twins.
    let python = std::env::var("PLUGFLOW_PYTHON").unwrap_or_else(|_| {
        panic!("set PLUGFLOW_PYTHON to a Python with pyarrow and duckdb installed (`make test` does: .venv/bin/python)")
    });
    let clients = Command::new(&python)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/clients/read_analysis.py"
        ))
        .arg(&analysis)
        .output()
        .expect("run python");
    assert!(
        clients.status.success(),
        "the clients could not read the tables:\n{}",
        String::from_utf8_lossy(&clients.stderr)
    );
    std::fs::remove_dir_all(&root).unwrap();
}
