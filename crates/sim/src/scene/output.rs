//! `[output]`: what the run records and how often.

use plugflow_core::SimBox;

use super::{Check, OutputSettings, SceneFile};
use crate::SimError;

pub(super) fn output(
    file: &SceneFile,
    simbox: &SimBox,
    c: &Check,
) -> Result<OutputSettings, SimError> {
    let o = &file.output;
    for (key, v) in [
        ("output.thermo_interval", o.thermo_interval),
        ("output.sample_interval", o.sample_interval),
        ("output.frame_interval", o.frame_interval),
        ("output.checkpoint_interval", o.checkpoint_interval),
        ("output.stress_samples", o.stress_samples),
    ] {
        if v == 0 {
            return Err(c.bad(key, "must be at least 1".into()));
        }
    }
    if !(0.0..1.0).contains(&o.equilibration_fraction) {
        return Err(c.bad(
            "output.equilibration_fraction",
            format!("must lie in [0, 1), got {}", o.equilibration_fraction),
        ));
    }
    if o.blocks < 2 {
        return Err(c.bad(
            "output.blocks",
            format!(
                "at least 2 blocks are needed for an error bar, got {}",
                o.blocks
            ),
        ));
    }
    if !o.frame_interval.is_multiple_of(o.stress_samples) {
        return Err(c.bad(
            "output.stress_samples",
            format!(
                "must divide output.frame_interval = {} (the samples are evenly spaced between frames), got {}",
                o.frame_interval, o.stress_samples
            ),
        ));
    }
    let width = o.profile_bin_width;
    if !(width.is_finite() && width > 0.0 && width <= simbox.lengths()[1]) {
        return Err(c.bad(
            "output.profile_bin_width",
            format!("must be positive and at most L_y, got {width}"),
        ));
    }
    // The profile holds 5 sums per bin and species; finer than 10⁵ bins resolves nothing the run has.
    if simbox.lengths()[1] / width > 1e5 {
        return Err(c.bad(
            "output.profile_bin_width",
            format!(
                "{width} gives {:.3e} bins over L_y = {}: at most 100000",
                simbox.lengths()[1] / width,
                simbox.lengths()[1]
            ),
        ));
    }
    let output = OutputSettings {
        profile_bin_width: width,
        frame_interval: o.frame_interval,
        checkpoint_interval: o.checkpoint_interval,
        stress_samples: o.stress_samples,
        thermo_interval: o.thermo_interval,
        sample_interval: o.sample_interval,
        equilibration_fraction: o.equilibration_fraction,
        blocks: o.blocks,
    };
    Ok(output)
}
