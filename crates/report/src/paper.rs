//! The published values of Chatterjee & Heine, Phys. Rev. E 82, 021401 (2010), that the report puts beside
//! ours: the numbers the text and Tables I–II state. The figures' curves were not digitised (only their stated
//! trends are used); each value carries where in the paper it is.

/// Shear-layer thickness at 60 % loading, in σ_c (Sec. III A, "close to 14σ_c ... for the four driving forces").
pub const LAYER_THICKNESS_60: f64 = 14.0;

/// Power-law index of τ(γ̇) in the shear layer: (φ, n, R²) (Figs. 7 and 8).
pub const POWER_LAW: [(f64, f64, f64); 2] = [(0.50, 0.67, 0.9824), (0.60, 0.30, 0.9582)];

/// Table I: yield surfaces τ_xx = c2·τ_xy² + c1·τ_xy + c0 and the τ_yy plane: (φ, [c0, c1, c2], τ_yy).
pub const YIELD_SURFACES: [(f64, [f64; 3], f64); 3] = [
    (0.60, [-306.0, 2421.0, -6759.0], -18.0),
    (0.50, [677.0, -4375.0, -2070.0], -13.5),
    (0.40, [313.0, -7073.0, -15911.0], -11.0),
];

/// Table II (60 %, λ = 2σ_c): topologies in the table's column order.
pub const TOPOLOGIES: [&str; 4] = ["planar", "sawtooth", "square", "sinusoid"];

/// Table II: driving forces of its rows.
pub const TABLE_II_FORCES: [f64; 3] = [0.08, 0.10, 0.12];

/// Table II: |τ_yy| averaged across the channel, rows F_D = 0.08, 0.1, 0.12, columns as [`TOPOLOGIES`].
pub const TABLE_II_TAU_YY: [[f64; 4]; 3] = [
    [18.0, 21.4, 21.8, 24.8],
    [18.0, 21.7, 21.9, 25.1],
    [18.0, 20.8, 21.6, 25.1],
];

/// Table II: plug velocity, same layout.
pub const TABLE_II_PLUG_VELOCITY: [[f64; 4]; 3] = [
    [12.5, 2.6, 2.8, 1.8],
    [17.6, 6.0, 6.2, 5.2],
    [22.7, 8.5, 8.7, 6.5],
];

/// Average slow-down of the plug by rough walls against planar ones (Sec. IV, "a factor of 3.7 on average").
pub const ROUGH_SLOWDOWN: f64 = 3.7;
