//! `accuracy long-run`: long-run stability over 10^6 steps.
//!
//! 1. The elastic gas: the built-in `gas` scene (500 spheres, periodic, no gravity) made elastic and
//!    frictionless (e = 1, mu = 0), so that its total energy E = kinetic + elastic is exactly
//!    conserved by the physics. Step sizes: dt = 0.1 t_h (fraction_hertz at its default threshold),
//!    the largest dt the default thresholds allow (`dt_limit` at fraction_r = fraction_h = 0.1 for
//!    the initial state; here the Rayleigh criterion binds), and 0.05, 0.02 and 0.01 t_h (to show what
//!    a drift target needs). E is sampled every
//!    `SAMPLE_EVERY` steps, e(t) = (E(t) - E0)/E0, and reported as
//!    - bounded fluctuation: max |e| and the root mean square of e about its trend;
//!    - secular drift: the slope of the least-squares line through e(t), times the run's duration
//!      (the drift the trend accumulates over the run), and the difference between the means of e
//!      over the last and the first tenth of the run. A line fit is used because the gas is never
//!      free of contacts (about 20 are active at any time), so there are no contact-free instants at
//!      which E would be kinetic only.
//! 2. The damped bed at rest: the built-in `bed` (2000 spheres, e = 0.5, mu = 0.5) settled until its
//!    kinetic energy is below 1e-9 of its potential energy above the floor, then 10^6 further steps at
//!    the default dt (= 0.1 t_r: at rest the Rayleigh criterion is the only one). Reported: the
//!    kinetic energy (largest over the run and over its last half, and at the end), the total energy's
//!    change and line-fit slope (creeping energy would show as a rise), the largest displacement of
//!    any particle (creep) and the change of the packing height; and, to tell the time step's part
//!    from the model's, the first tenth of the run repeated from the same settled state at dt/2.

use std::path::Path;

use dem_step_monitor::dem::scene::Scene;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::monitor::Monitor;
use indicatif::{ProgressBar, ProgressStyle};

use super::csv::Csv;
use super::scenes;
use dem_testkit::stress::{cpu_seconds, default_settings};

pub const SKIN: f64 = 0.0005;
pub const SAMPLE_EVERY: u64 = 100;
/// Rows of the time-series CSV per run.
pub const CSV_ROWS: u64 = 500;

/// The built-in gas, elastic and frictionless.
pub fn elastic_gas() -> Scene {
    let mut s = scenes::load("gas");
    s.restitution = vec![vec![1.0]];
    s.friction = vec![vec![0.0]];
    s.source = "built-in gas with e = 1, mu = 0".into();
    s
}

fn line_fit(t: &[f64], y: &[f64]) -> (f64, f64) {
    let n = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sty: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let stt: f64 = t.iter().map(|a| (a - mt) * (a - mt)).sum();
    let slope = sty / stt;
    (slope, my - slope * mt)
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(ProgressStyle::with_template(&format!("  {what} {{bar:40}} {{pos}}/{{len}} {{eta}}")).unwrap());
    b
}

pub struct GasResult {
    pub label: String,
    pub dt: f64,
    pub fraction_rayleigh: f64,
    pub fraction_hertz: f64,
    pub max_fraction_hertz: f64,
    pub steps: u64,
    pub max_abs: f64,
    pub rms_about_trend: f64,
    pub trend_drift: f64,
    pub tenth_drift: f64,
    pub end: f64,
    pub mean_contacts: f64,
    pub cpu_seconds: f64,
}

fn gas_run(csv: &mut Csv, label: &str, dt: f64, steps: u64) -> std::io::Result<GasResult> {
    let c0 = cpu_seconds();
    let scene = elastic_gas();
    let mut w = World::new(&scene, SKIN).expect("scene");
    let monitor = Monitor::new(&w, false);
    let settings = default_settings(SKIN);
    let c = monitor.check(&w, dt, &settings);
    let (fr, fh) = (c.fraction_rayleigh, c.fraction_hertz);
    let mut max_fh = fh;
    let e0 = w.energy().total();
    let (mut ts, mut es) = (Vec::new(), Vec::new());
    let mut contacts = 0.0;
    let b = bar(steps, label);
    let csv_every = (steps / CSV_ROWS).max(SAMPLE_EVERY);
    let mut t = 0.0;
    for n in 1..=steps {
        w.step(dt, t).unwrap_or_else(|e| panic!("{label}: step {n}: {e}"));
        t = n as f64 * dt;
        max_fh = max_fh.max(monitor.check(&w, dt, &settings).fraction_hertz);
        if n % SAMPLE_EVERY == 0 {
            let e = (w.energy().total() - e0) / e0;
            ts.push(t);
            es.push(e);
            contacts += w.stats.n_contacts as f64;
            if n % csv_every == 0 {
                csv.row(vec![label.into(), n.into(), t.into(), e.into(), w.stats.kinetic_energy.into(), w.stats.n_contacts.into()])?;
            }
        }
        if n % 10_000 == 0 {
            b.set_position(n);
        }
    }
    b.finish_and_clear();
    let (slope, icpt) = line_fit(&ts, &es);
    let duration = steps as f64 * dt;
    let rms = (ts.iter().zip(&es).map(|(t, e)| (e - (icpt + slope * t)).powi(2)).sum::<f64>() / es.len() as f64).sqrt();
    let tenth = es.len() / 10;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Ok(GasResult {
        label: label.into(),
        dt,
        fraction_rayleigh: fr,
        fraction_hertz: fh,
        max_fraction_hertz: max_fh,
        steps,
        max_abs: es.iter().fold(0.0, |m: f64, e| m.max(e.abs())),
        rms_about_trend: rms,
        trend_drift: slope * duration,
        tenth_drift: mean(&es[es.len() - tenth..]) - mean(&es[..tenth]),
        end: *es.last().unwrap(),
        mean_contacts: contacts / es.len() as f64,
        cpu_seconds: cpu_seconds() - c0,
    })
}

pub struct BedResult {
    pub dt: f64,
    pub settle_steps: u64,
    pub steps: u64,
    pub potential: f64,
    pub ke_start: f64,
    pub ke_max: f64,
    pub ke_max_second_half: f64,
    pub ke_end: f64,
    pub energy_change: f64,
    pub max_energy_rise: f64,
    pub trend_drift: f64,
    pub max_displacement: f64,
    pub height_change: f64,
    pub radius: f64,
    /// The same settled state run for the first tenth of the run's time at dt and at dt/2:
    /// (steps, energy change, largest kinetic energy) for each.
    pub check_dt: (u64, f64, f64),
    pub check_half_dt: (u64, f64, f64),
    pub cpu_seconds: f64,
}

/// Run a clone of `w` for `steps` steps of dt from time t: (energy change, largest kinetic energy).
fn window(w: &World, dt: f64, t: f64, steps: u64) -> (f64, f64) {
    let mut v = w.clone();
    let e0 = v.energy().total();
    let mut ke: f64 = v.stats.kinetic_energy;
    for k in 1..=steps {
        v.step(dt, t + (k - 1) as f64 * dt).unwrap_or_else(|e| panic!("bed window: {e}"));
        ke = ke.max(v.stats.kinetic_energy);
    }
    (v.energy().total() - e0, ke)
}

fn height(w: &World) -> f64 {
    2.0 * w.particles.x.iter().map(|x| x.z).sum::<f64>() / w.n_particles() as f64
}

fn bed_run(csv: &mut Csv, steps: u64) -> std::io::Result<BedResult> {
    let c0 = cpu_seconds();
    let scene = scenes::load("bed");
    let mut w = World::new(&scene, SKIN).expect("scene");
    let monitor = Monitor::new(&w, false);
    let dt = monitor.check(&w, 1.0, &default_settings(SKIN)).dt_limit;
    // Settle: until KE < 1e-9 of the potential energy above the floor (checked every 1000 steps).
    let mut t = 0.0;
    let mut n = 0u64;
    let b = bar(2_000_000, "bed settling (steps, at most)");
    loop {
        w.step(dt, t).unwrap_or_else(|e| panic!("bed settling: {e}"));
        n += 1;
        t = n as f64 * dt;
        if n.is_multiple_of(1000) {
            b.set_position(n);
            let pe = w.energy().gravitational;
            if w.stats.kinetic_energy < 1e-9 * pe || n >= 2_000_000 {
                break;
            }
        }
    }
    b.finish_and_clear();
    let settle_steps = n;
    // Is what happens at rest a matter of the time step? The first tenth at dt and at dt/2.
    let tenth = (steps / 10).max(1);
    let b = bar(3 * tenth, "bed at rest, dt and dt/2 from the same state");
    let (de1, ke1) = window(&w, dt, t, tenth);
    b.set_position(tenth);
    let (de2, ke2) = window(&w, 0.5 * dt, t, 2 * tenth);
    b.finish_and_clear();
    let e_start = w.energy();
    let ke_start = w.stats.kinetic_energy;
    let h0 = height(&w);
    let ids = w.particles.id.clone();
    let mut x0 = vec![w.particles.x[0]; w.n_particles()];
    for (k, &id) in ids.iter().enumerate() {
        x0[id as usize] = w.particles.x[k];
    }
    let (mut ts, mut es) = (Vec::new(), Vec::new());
    let (mut ke_max, mut ke_max2): (f64, f64) = (ke_start, 0.0);
    let mut e_max = e_start.total();
    let b = bar(steps, "bed at rest");
    let csv_every = (steps / CSV_ROWS).max(SAMPLE_EVERY);
    for k in 1..=steps {
        w.step(dt, t).unwrap_or_else(|e| panic!("bed at rest: step {k}: {e}"));
        n += 1;
        t = n as f64 * dt;
        let ke = w.stats.kinetic_energy;
        ke_max = ke_max.max(ke);
        if k > steps / 2 {
            ke_max2 = ke_max2.max(ke);
        }
        if k % SAMPLE_EVERY == 0 {
            let e = w.energy().total();
            e_max = e_max.max(e);
            ts.push(t);
            es.push(e - e_start.total());
            if k % csv_every == 0 {
                csv.row(vec![
                    "bed_at_rest".into(),
                    k.into(),
                    t.into(),
                    ((e - e_start.total()) / e_start.gravitational).into(),
                    ke.into(),
                    w.stats.n_contacts.into(),
                ])?;
            }
        }
        if k % 10_000 == 0 {
            b.set_position(k);
        }
    }
    b.finish_and_clear();
    let (slope, _) = line_fit(&ts, &es);
    let p = &w.particles;
    let max_disp = (0..p.len()).map(|k| (p.x[k] - x0[p.id[k] as usize]).norm()).fold(0.0, f64::max);
    let e_end = w.energy().total();
    Ok(BedResult {
        dt,
        settle_steps,
        steps,
        potential: e_start.gravitational,
        ke_start,
        ke_max,
        ke_max_second_half: ke_max2,
        ke_end: w.stats.kinetic_energy,
        energy_change: e_end - e_start.total(),
        max_energy_rise: e_max - e_start.total(),
        trend_drift: slope * steps as f64 * dt,
        max_displacement: max_disp,
        height_change: height(&w) - h0,
        radius: p.radius.iter().cloned().fold(f64::INFINITY, f64::min),
        check_dt: (tenth, de1, ke1),
        check_half_dt: (2 * tenth, de2, ke2),
        cpu_seconds: cpu_seconds() - c0,
    })
}

/// Both long runs (`steps` each); writes long_run.csv and returns the Markdown summary.
pub fn run_all(out: &Path, steps: u64) -> std::io::Result<String> {
    let mut csv =
        Csv::create(&out.join("long_run.csv"), &["run", "step", "time", "relative_energy_change", "kinetic_energy", "n_contacts"])?;
    let scene = elastic_gas();
    let w = World::new(&scene, SKIN).expect("scene");
    let c = Monitor::new(&w, false).check(&w, 1.0, &default_settings(SKIN));
    let dt_limit = c.dt_limit;
    let dt_hertz = 0.1 * c.hertz_time;
    eprintln!(
        "elastic gas: dt_limit = {dt_limit:.4e} s (t_r = {:.4e} s, t_h = {:.4e} s); dt = 0.1 t_h = {dt_hertz:.4e} s",
        c.rayleigh_time, c.hertz_time
    );
    let gases = vec![
        gas_run(&mut csv, "gas_0.1_t_h", dt_hertz, steps)?,
        gas_run(&mut csv, "gas_dt_limit", dt_limit, steps)?,
        gas_run(&mut csv, "gas_0.05_t_h", 0.5 * dt_hertz, steps)?,
        gas_run(&mut csv, "gas_0.02_t_h", 0.2 * dt_hertz, steps)?,
        gas_run(&mut csv, "gas_0.01_t_h", 0.1 * dt_hertz, steps)?,
    ];
    let bed = bed_run(&mut csv, steps)?;
    csv.finish()?;
    let mut s = String::new();
    s.push_str(
        "Elastic gas (built-in gas, e = 1, mu = 0, 500 spheres), relative energy change e(t) = (E(t) - E0)/E0 sampled every 100 steps:\n\n",
    );
    s.push_str("| run | dt | fraction_r | fraction_h (initial, max) | steps | contacts (mean) | max abs(e) | rms of e about its trend | trend drift over the run | last tenth - first tenth | e at the end | CPU |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for g in &gases {
        s.push_str(&format!(
            "| {} | {:.4e} s | {:.3} | {:.3}, {:.3} | {} | {:.1} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.0} s |\n",
            g.label,
            g.dt,
            g.fraction_rayleigh,
            g.fraction_hertz,
            g.max_fraction_hertz,
            g.steps,
            g.mean_contacts,
            g.max_abs,
            g.rms_about_trend,
            g.trend_drift,
            g.tenth_drift,
            g.end,
            g.cpu_seconds
        ));
    }
    s.push_str(&format!(
        "\nDamped bed at rest (built-in bed, 2000 spheres, e = 0.5, mu = 0.5): settled in {} steps at dt = {:.4e} s (= 0.1 t_r), then {} steps ({:.1} s):\n\n",
        bed.settle_steps,
        bed.dt,
        bed.steps,
        bed.steps as f64 * bed.dt
    ));
    s.push_str(&format!(
        "- potential energy above the floor {:.4e} J; kinetic energy at the start {:.2e} J, largest {:.2e} J (largest over the second half {:.2e} J), at the end {:.2e} J\n",
        bed.potential, bed.ke_start, bed.ke_max, bed.ke_max_second_half, bed.ke_end
    ));
    s.push_str(&format!(
        "- total energy change over the run {:.2e} J ({:.2e} of the potential energy), largest rise above the start {:.2e} J ({:.2e}), line-fit trend over the run {:.2e} J\n",
        bed.energy_change,
        bed.energy_change / bed.potential,
        bed.max_energy_rise,
        bed.max_energy_rise / bed.potential,
        bed.trend_drift
    ));
    s.push_str(&format!(
        "- largest displacement of any particle {:.2e} m ({:.2e} of the smallest radius); packing height change {:.2e} m\n",
        bed.max_displacement,
        bed.max_displacement / bed.radius,
        bed.height_change
    ));
    s.push_str(&format!(
        "- from the same settled state over {:.2} s: at dt, {} steps: energy change {:.3e} J, largest kinetic energy {:.3e} J; at dt/2, {} steps: {:.3e} J, {:.3e} J\n- CPU {:.0} s\n",
        bed.check_dt.0 as f64 * bed.dt,
        bed.check_dt.0,
        bed.check_dt.1,
        bed.check_dt.2,
        bed.check_half_dt.0,
        bed.check_half_dt.1,
        bed.check_half_dt.2,
        bed.cpu_seconds
    ));
    Ok(s)
}
