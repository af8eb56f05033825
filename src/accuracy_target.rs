//! The accuracy target (`target_error`): the fractions of the time-step criteria that deliver a
//! given relative error of one contact, from the measured work-precision relation.
//!
//! The relation is measured by the benchmark command
//! `cargo run --release -p dem-bench --bin accuracy -- target-relation --integrator liggghts`
//! (bench/src/accuracy/target.rs, data in docs/accuracy/target_relation.csv): head-on
//! sphere-sphere and sphere-floor impacts of Hertz spheres with the restitution of the row, at
//! dt = t_h/N for a sweep of N and several positions of the first touch within a step, against the
//! exact solution of the contact equation. The error of a run is the largest relative error of
//! its rebound speed, maximum overlap and contact duration. A point (error, fraction_h,
//! fraction_r) of a row says: at dt <= fraction_h t_h and dt <= fraction_r t_r (t_h at the
//! impact's speed), every measured impact of both kinds had an error at most `error`, and so did
//! every finer step of the sweep.
//!
//! The table is keyed by integrator, then by restitution: a scheme with another error behaviour
//! gets rows of its own, measured by the same command with its `--integrator`.

/// A measured curve for one restitution: points in increasing error (and fractions).
#[derive(Clone, Copy, Debug)]
pub struct Row {
    pub restitution: f64,
    /// (error, fraction_h, fraction_r), error increasing.
    pub points: &'static [(f64, f64, f64)],
}

/// The relation of one integrator: rows in decreasing restitution.
#[derive(Clone, Copy, Debug)]
pub struct Relation {
    pub integrator: &'static str,
    pub rows: &'static [Row],
}

/// The smallest positive `target_error` accepted: the smallest error level every row reaches.
pub const SMALLEST_TARGET: f64 = 1e-4;

/// The fractions a target selects, and whether the scene's restitution is below the measured rows
/// (the lowest row is used).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Selection {
    pub fraction_h: f64,
    pub fraction_r: f64,
    /// The restitution of the row used.
    pub restitution: f64,
    /// The scene's lowest restitution is below every row's.
    pub extrapolated: bool,
}

/// The relation of `integrator`, if measured.
pub fn relation(integrator: &str) -> Option<&'static Relation> {
    RELATIONS.iter().find(|r| r.integrator == integrator)
}

/// The fractions for a relative error `target` (> 0) of contacts with restitution `restitution`
/// (the lowest of the scene): the row of the largest measured restitution not above it (lower
/// restitution needs smaller steps), and its point of the largest error not above `target`.
/// None when the integrator has no relation.
pub fn select(integrator: &str, restitution: f64, target: f64) -> Option<Selection> {
    let rel = relation(integrator)?;
    let lowest = rel.rows.last()?;
    // The pair constants hold ln e: exp(ln 0.9) may come back an ulp below 0.9.
    let (row, extrapolated) = match rel.rows.iter().find(|r| r.restitution <= restitution * (1.0 + 1e-12)) {
        Some(r) => (r, false),
        None => (lowest, true),
    };
    let &(_, fraction_h, fraction_r) = row.points.iter().take_while(|p| p.0 <= target).last().unwrap_or(&row.points[0]);
    Some(Selection { fraction_h, fraction_r, restitution: row.restitution, extrapolated })
}

/// The measured relations.
pub const RELATIONS: &[Relation] = &[Relation { integrator: "liggghts", rows: LIGGGHTS_ROWS }];

/// Integrator "liggghts" (velocity Verlet, damping at the half-step velocity).
const LIGGGHTS_ROWS: &[Row] = &[
    Row {
        restitution: 1.0,
        points: &[
            (1.000e-4, 1.3454e-2, 2.7287e-2),
            (1.334e-4, 1.4672e-2, 2.9757e-2),
            (1.778e-4, 1.7448e-2, 3.5387e-2),
            (2.371e-4, 2.0749e-2, 4.2082e-2),
            (3.162e-4, 2.2627e-2, 4.5891e-2),
            (4.217e-4, 2.6909e-2, 5.4574e-2),
            (5.623e-4, 3.2000e-2, 6.4899e-2),
            (7.499e-4, 3.4896e-2, 7.0773e-2),
            (1.000e-3, 4.1499e-2, 8.4164e-2),
            (1.334e-3, 4.9351e-2, 1.0009e-1),
            (1.778e-3, 5.3817e-2, 1.0915e-1),
            (2.371e-3, 6.4000e-2, 1.2980e-1),
            (3.162e-3, 7.6109e-2, 1.5436e-1),
            (4.217e-3, 8.2998e-2, 1.6833e-1),
            (5.623e-3, 9.0510e-2, 1.8356e-1),
            (7.499e-3, 1.0763e-1, 2.1829e-1),
            (1.000e-2, 1.2800e-1, 2.5960e-1),
            (1.334e-2, 1.3958e-1, 2.8309e-1),
            (1.778e-2, 1.5222e-1, 3.0872e-1),
            (2.371e-2, 1.8102e-1, 3.6713e-1),
            (3.162e-2, 2.1527e-1, 4.3659e-1),
            (4.217e-2, 2.3475e-1, 4.7610e-1),
            (5.623e-2, 2.7917e-1, 5.6619e-1),
            (7.499e-2, 3.0444e-1, 6.1743e-1),
            (1.000e-1, 3.3199e-1, 6.7331e-1),
        ],
    },
    Row {
        restitution: 0.9,
        points: &[
            (1.000e-4, 1.8340e-3, 3.7196e-3),
            (1.334e-4, 2.3784e-3, 4.8237e-3),
            (1.778e-4, 3.0844e-3, 6.2555e-3),
            (2.371e-4, 4.0000e-3, 8.1124e-3),
            (3.162e-4, 5.6569e-3, 1.1473e-2),
            (4.217e-4, 7.3360e-3, 1.4878e-2),
            (5.623e-4, 9.5137e-3, 1.9295e-2),
            (7.499e-4, 1.2338e-2, 2.5022e-2),
            (1.000e-3, 1.4672e-2, 2.9757e-2),
            (1.334e-3, 1.9027e-2, 3.8589e-2),
            (1.778e-3, 2.4675e-2, 5.0044e-2),
            (2.371e-3, 3.2000e-2, 6.4899e-2),
            (3.162e-3, 3.8055e-2, 7.7179e-2),
            (4.217e-3, 4.9351e-2, 1.0009e-1),
            (5.623e-3, 5.8688e-2, 1.1903e-1),
            (7.499e-3, 6.9792e-2, 1.4155e-1),
            (1.000e-2, 9.0510e-2, 1.8356e-1),
            (1.334e-2, 1.0763e-1, 2.1829e-1),
            (1.778e-2, 1.2800e-1, 2.5960e-1),
            (2.371e-2, 1.5222e-1, 3.0872e-1),
            (3.162e-2, 1.8102e-1, 3.6713e-1),
            (4.217e-2, 2.1527e-1, 4.3659e-1),
            (5.623e-2, 2.3475e-1, 4.7610e-1),
            (7.499e-2, 2.7917e-1, 5.6619e-1),
            (1.000e-1, 3.0444e-1, 6.1743e-1),
        ],
    },
    Row {
        restitution: 0.8,
        points: &[
            (1.000e-4, 8.4090e-4, 1.7054e-3),
            (1.334e-4, 1.0905e-3, 2.2117e-3),
            (1.778e-4, 1.4142e-3, 2.8682e-3),
            (2.371e-4, 2.0000e-3, 4.0562e-3),
            (3.162e-4, 2.5937e-3, 5.2603e-3),
            (4.217e-4, 3.3636e-3, 6.8217e-3),
            (5.623e-4, 4.3620e-3, 8.8467e-3),
            (7.499e-4, 5.6569e-3, 1.1473e-2),
            (1.000e-3, 8.0000e-3, 1.6225e-2),
            (1.334e-3, 1.0375e-2, 2.1041e-2),
            (1.778e-3, 1.3454e-2, 2.7287e-2),
            (2.371e-3, 1.9027e-2, 3.8589e-2),
            (3.162e-3, 2.4675e-2, 5.0044e-2),
            (4.217e-3, 2.9344e-2, 5.9513e-2),
            (5.623e-3, 3.8055e-2, 7.7179e-2),
            (7.499e-3, 4.9351e-2, 1.0009e-1),
            (1.000e-2, 5.8688e-2, 1.1903e-1),
            (1.334e-2, 7.6109e-2, 1.5436e-1),
            (1.778e-2, 9.8701e-2, 2.0018e-1),
            (2.371e-2, 1.1738e-1, 2.3805e-1),
            (3.162e-2, 1.3958e-1, 2.8309e-1),
            (4.217e-2, 1.5222e-1, 3.0872e-1),
            (5.623e-2, 1.8102e-1, 3.6713e-1),
            (7.499e-2, 2.3475e-1, 4.7610e-1),
            (1.000e-1, 2.7917e-1, 5.6619e-1),
        ],
    },
    Row {
        restitution: 0.7,
        points: &[
            (1.000e-4, 5.0000e-4, 1.0141e-3),
            (1.334e-4, 7.0711e-4, 1.4341e-3),
            (1.778e-4, 9.1700e-4, 1.8598e-3),
            (2.371e-4, 1.1892e-3, 2.4118e-3),
            (3.162e-4, 1.5422e-3, 3.1278e-3),
            (4.217e-4, 2.0000e-3, 4.0562e-3),
            (5.623e-4, 2.8284e-3, 5.7364e-3),
            (7.499e-4, 3.6680e-3, 7.4391e-3),
            (1.000e-3, 4.7568e-3, 9.6474e-3),
            (1.334e-3, 6.1688e-3, 1.2511e-2),
            (1.778e-3, 8.7241e-3, 1.7693e-2),
            (2.371e-3, 1.1314e-2, 2.2945e-2),
            (3.162e-3, 1.4672e-2, 2.9757e-2),
            (4.217e-3, 1.9027e-2, 3.8589e-2),
            (5.623e-3, 2.6909e-2, 5.4574e-2),
            (7.499e-3, 3.4896e-2, 7.0773e-2),
            (1.000e-2, 4.5255e-2, 9.1782e-2),
            (1.334e-2, 5.8688e-2, 1.1903e-1),
            (1.778e-2, 7.6109e-2, 1.5436e-1),
            (2.371e-2, 9.0510e-2, 1.8356e-1),
            (3.162e-2, 1.1738e-1, 2.3805e-1),
            (4.217e-2, 1.1738e-1, 2.3805e-1),
            (5.623e-2, 1.5222e-1, 3.0872e-1),
            (7.499e-2, 1.8102e-1, 3.6713e-1),
            (1.000e-1, 2.3475e-1, 4.7610e-1),
        ],
    },
    Row {
        restitution: 0.6,
        points: &[
            (1.000e-4, 3.5355e-4, 7.1704e-4),
            (1.334e-4, 4.5850e-4, 9.2989e-4),
            (1.778e-4, 6.4842e-4, 1.3151e-3),
            (2.371e-4, 8.4090e-4, 1.7054e-3),
            (3.162e-4, 1.0905e-3, 2.2117e-3),
            (4.217e-4, 1.4142e-3, 2.8682e-3),
            (5.623e-4, 2.0000e-3, 4.0562e-3),
            (7.499e-4, 2.5937e-3, 5.2603e-3),
            (1.000e-3, 3.3636e-3, 6.8217e-3),
            (1.334e-3, 4.3620e-3, 8.8467e-3),
            (1.778e-3, 5.6569e-3, 1.1473e-2),
            (2.371e-3, 8.0000e-3, 1.6225e-2),
            (3.162e-3, 1.0375e-2, 2.1041e-2),
            (4.217e-3, 1.3454e-2, 2.7287e-2),
            (5.623e-3, 1.7448e-2, 3.5387e-2),
            (7.499e-3, 2.2627e-2, 4.5891e-2),
            (1.000e-2, 3.2000e-2, 6.4899e-2),
            (1.334e-2, 4.1499e-2, 8.4164e-2),
            (1.778e-2, 5.3817e-2, 1.0915e-1),
            (2.371e-2, 6.4000e-2, 1.2980e-1),
            (3.162e-2, 9.0510e-2, 1.8356e-1),
            (4.217e-2, 1.1738e-1, 2.3805e-1),
            (5.623e-2, 1.1738e-1, 2.3805e-1),
            (7.499e-2, 1.8102e-1, 3.6713e-1),
            (1.000e-1, 1.8102e-1, 3.6713e-1),
        ],
    },
    Row {
        restitution: 0.5,
        points: &[
            (1.000e-4, 2.7263e-4, 5.5292e-4),
            (1.334e-4, 3.5355e-4, 7.1704e-4),
            (1.778e-4, 4.5850e-4, 9.2989e-4),
            (2.371e-4, 5.9460e-4, 1.2059e-3),
            (3.162e-4, 8.4090e-4, 1.7054e-3),
            (4.217e-4, 1.0905e-3, 2.2117e-3),
            (5.623e-4, 1.4142e-3, 2.8682e-3),
            (7.499e-4, 1.8340e-3, 3.7196e-3),
            (1.000e-3, 2.3784e-3, 4.8237e-3),
            (1.334e-3, 3.3636e-3, 6.8217e-3),
            (1.778e-3, 4.3620e-3, 8.8467e-3),
            (2.371e-3, 5.6569e-3, 1.1473e-2),
            (3.162e-3, 7.3360e-3, 1.4878e-2),
            (4.217e-3, 9.5137e-3, 1.9295e-2),
            (5.623e-3, 1.3454e-2, 2.7287e-2),
            (7.499e-3, 1.7448e-2, 3.5387e-2),
            (1.000e-2, 2.2627e-2, 4.5891e-2),
            (1.334e-2, 2.9344e-2, 5.9513e-2),
            (1.778e-2, 3.4896e-2, 7.0773e-2),
            (2.371e-2, 5.3817e-2, 1.0915e-1),
            (3.162e-2, 6.4000e-2, 1.2980e-1),
            (4.217e-2, 9.0510e-2, 1.8356e-1),
            (5.623e-2, 1.0763e-1, 2.1829e-1),
            (7.499e-2, 1.2800e-1, 2.5960e-1),
            (1.000e-1, 1.8102e-1, 3.6713e-1),
        ],
    },
    Row {
        restitution: 0.4,
        points: &[
            (1.000e-4, 1.9278e-4, 3.9097e-4),
            (1.334e-4, 2.7263e-4, 5.5292e-4),
            (1.778e-4, 3.5355e-4, 7.1704e-4),
            (2.371e-4, 4.5850e-4, 9.2989e-4),
            (3.162e-4, 5.9460e-4, 1.2059e-3),
            (4.217e-4, 8.4090e-4, 1.7054e-3),
            (5.623e-4, 1.0905e-3, 2.2117e-3),
            (7.499e-4, 1.4142e-3, 2.8682e-3),
            (1.000e-3, 1.8340e-3, 3.7196e-3),
            (1.334e-3, 2.3784e-3, 4.8237e-3),
            (1.778e-3, 3.3636e-3, 6.8217e-3),
            (2.371e-3, 4.3620e-3, 8.8467e-3),
            (3.162e-3, 5.6569e-3, 1.1473e-2),
            (4.217e-3, 7.3360e-3, 1.4878e-2),
            (5.623e-3, 9.5137e-3, 1.9295e-2),
            (7.499e-3, 1.3454e-2, 2.7287e-2),
            (1.000e-2, 1.6000e-2, 3.2450e-2),
            (1.334e-2, 2.2627e-2, 4.5891e-2),
            (1.778e-2, 2.6909e-2, 5.4574e-2),
            (2.371e-2, 3.4896e-2, 7.0773e-2),
            (3.162e-2, 4.5255e-2, 9.1782e-2),
            (4.217e-2, 5.8688e-2, 1.1903e-1),
            (5.623e-2, 7.6109e-2, 1.5436e-1),
            (7.499e-2, 1.1738e-1, 2.2599e-1),
            (1.000e-1, 1.5222e-1, 3.0872e-1),
        ],
    },
    Row {
        restitution: 0.3,
        points: &[
            (1.000e-4, 1.4865e-4, 3.0148e-4),
            (1.334e-4, 1.9278e-4, 3.9097e-4),
            (1.778e-4, 2.5000e-4, 5.0703e-4),
            (2.371e-4, 3.5355e-4, 7.1704e-4),
            (3.162e-4, 4.5850e-4, 9.2989e-4),
            (4.217e-4, 6.4842e-4, 1.3151e-3),
            (5.623e-4, 7.7111e-4, 1.5639e-3),
            (7.499e-4, 1.0000e-3, 2.0281e-3),
            (1.000e-3, 1.1892e-3, 2.4118e-3),
            (1.334e-3, 1.6818e-3, 3.4109e-3),
            (1.778e-3, 2.1810e-3, 4.4233e-3),
            (2.371e-3, 3.0844e-3, 6.2555e-3),
            (3.162e-3, 4.0000e-3, 8.1124e-3),
            (4.217e-3, 5.1874e-3, 1.0521e-2),
            (5.623e-3, 6.7272e-3, 1.3643e-2),
            (7.499e-3, 8.0000e-3, 1.6225e-2),
            (1.000e-2, 1.1314e-2, 2.2945e-2),
            (1.334e-2, 1.7448e-2, 3.3594e-2),
            (1.778e-2, 1.7448e-2, 3.5387e-2),
            (2.371e-2, 2.6909e-2, 5.4574e-2),
            (3.162e-2, 3.8055e-2, 7.3269e-2),
            (4.217e-2, 3.8055e-2, 7.7179e-2),
            (5.623e-2, 5.8688e-2, 1.1903e-1),
            (7.499e-2, 8.2998e-2, 1.5980e-1),
            (1.000e-1, 9.8701e-2, 2.0018e-1),
        ],
    },
    Row {
        restitution: 0.2,
        points: &[
            (1.000e-4, 8.8388e-5, 1.7926e-4),
            (1.334e-4, 1.0511e-4, 2.1318e-4),
            (1.778e-4, 1.4865e-4, 3.0148e-4),
            (2.371e-4, 1.9278e-4, 3.9097e-4),
            (3.162e-4, 2.7263e-4, 5.5292e-4),
            (4.217e-4, 3.2421e-4, 6.5753e-4),
            (5.623e-4, 4.5850e-4, 9.2989e-4),
            (7.499e-4, 5.9460e-4, 1.2059e-3),
            (1.000e-3, 7.7111e-4, 1.5639e-3),
            (1.334e-3, 1.0905e-3, 2.2117e-3),
            (1.778e-3, 1.2968e-3, 2.6301e-3),
            (2.371e-3, 2.0000e-3, 4.0562e-3),
            (3.162e-3, 2.5937e-3, 5.2603e-3),
            (4.217e-3, 3.0844e-3, 6.2555e-3),
            (5.623e-3, 4.0000e-3, 8.1124e-3),
            (7.499e-3, 5.1874e-3, 1.0521e-2),
            (1.000e-2, 7.3360e-3, 1.4878e-2),
            (1.334e-2, 9.5137e-3, 1.9295e-2),
            (1.778e-2, 1.1314e-2, 2.2945e-2),
            (2.371e-2, 1.7448e-2, 3.5387e-2),
            (3.162e-2, 2.4675e-2, 4.3566e-2),
            (4.217e-2, 3.2000e-2, 6.1612e-2),
            (5.623e-2, 3.4896e-2, 7.0773e-2),
            (7.499e-2, 4.9351e-2, 1.0009e-1),
            (1.000e-1, 6.9792e-2, 1.4155e-1),
        ],
    },
    Row {
        restitution: 0.1,
        points: &[
            (1.000e-4, 4.0526e-5, 8.2192e-5),
            (1.334e-4, 5.2556e-5, 1.0659e-4),
            (1.778e-4, 6.8157e-5, 1.3823e-4),
            (2.371e-4, 9.6388e-5, 1.9549e-4),
            (3.162e-4, 1.2500e-4, 2.5351e-4),
            (4.217e-4, 1.6210e-4, 3.2877e-4),
            (5.623e-4, 2.1022e-4, 4.2636e-4),
            (7.499e-4, 2.9730e-4, 6.0296e-4),
            (1.000e-3, 3.8555e-4, 7.8194e-4),
            (1.334e-3, 5.0000e-4, 1.0141e-3),
            (1.778e-3, 7.0711e-4, 1.4341e-3),
            (2.371e-3, 9.1700e-4, 1.8598e-3),
            (3.162e-3, 1.2968e-3, 2.4969e-3),
            (4.217e-3, 1.5422e-3, 3.1278e-3),
            (5.623e-3, 2.1810e-3, 4.4233e-3),
            (7.499e-3, 2.8284e-3, 5.7364e-3),
            (1.000e-2, 3.6680e-3, 7.4391e-3),
            (1.334e-2, 5.1874e-3, 9.9876e-3),
            (1.778e-2, 6.1688e-3, 1.2511e-2),
            (2.371e-2, 8.7241e-3, 1.7693e-2),
            (3.162e-2, 1.1314e-2, 2.2945e-2),
            (4.217e-2, 1.4672e-2, 2.9757e-2),
            (5.623e-2, 1.9027e-2, 3.8589e-2),
            (7.499e-2, 2.6909e-2, 5.4574e-2),
            (1.000e-1, 3.4896e-2, 7.0773e-2),
        ],
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_is_ordered_and_reaches_the_smallest_target() {
        for rel in RELATIONS {
            assert!(rel.rows.windows(2).all(|w| w[0].restitution > w[1].restitution), "{}", rel.integrator);
            for row in rel.rows {
                assert!(!row.points.is_empty());
                assert!(row.points[0].0 <= SMALLEST_TARGET * (1.0 + 1e-9), "{} e = {}", rel.integrator, row.restitution);
                for w in row.points.windows(2) {
                    assert!(w[0].0 < w[1].0 && w[0].1 <= w[1].1 && w[0].2 <= w[1].2, "{} e = {}: {w:?}", rel.integrator, row.restitution);
                }
                assert!(row.points.iter().all(|p| p.1 > 0.0 && p.2 > 0.0 && p.1.is_finite() && p.2.is_finite()));
            }
        }
    }

    #[test]
    fn lower_restitution_and_smaller_targets_select_smaller_fractions() {
        let a = select("liggghts", 0.9, 1e-2).unwrap();
        let b = select("liggghts", 0.5, 1e-2).unwrap();
        let c = select("liggghts", 0.5, 1e-4).unwrap();
        assert!(b.fraction_h <= a.fraction_h && b.fraction_r <= a.fraction_r, "{a:?} {b:?}");
        assert!(c.fraction_h < b.fraction_h && c.fraction_r < b.fraction_r, "{b:?} {c:?}");
        // Between rows: the row below (0.55 uses the 0.5 row).
        assert_eq!(select("liggghts", 0.55, 1e-3).unwrap().restitution, 0.5);
        assert!(!select("liggghts", 0.55, 1e-3).unwrap().extrapolated);
        let low = select("liggghts", 0.01, 1e-3).unwrap();
        assert!(low.extrapolated);
        assert_eq!(select("second_order_not_measured", 0.5, 1e-3), None);
    }
}
