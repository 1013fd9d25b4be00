//! Shear viscosity of the standard DPD fluid from reverse-Poiseuille flow
//! (`pipelines/scenes/reverse-poiseuille.toml`; the measurement is `reverse_poiseuille_viscosity` in the support
//! library, shared with the channel validation).
//!
//! Reference: MODEL.md, "reverse-Poiseuille measurements of this fluid give about 0.86" (kinetic theory, Eq. 8 of
//! the paper, gives 0.957, which neglects the conservative force's contribution and overestimates).
//! Tolerance 3 % (the issue's); the run's statistical error, from five blocks, is ≈ 0.7 % and is checked to be
//! under 1 %.

use plugflow_validation::reverse_poiseuille_viscosity;

#[test]
fn reverse_poiseuille_viscosity_is_0_86() {
    let v = reverse_poiseuille_viscosity();
    assert!(
        v.stderr < 0.01 * v.eta,
        "the run is too short: η stderr {} is over 1 %",
        v.stderr
    );
    assert!(
        (v.eta - 0.86).abs() < 0.03 * 0.86,
        "η = {:.4} is not within 3 % of 0.86",
        v.eta
    );
}
