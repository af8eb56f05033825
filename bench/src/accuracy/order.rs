//! `accuracy order`: the observed order of the two time integration schemes (`Integrator`) on
//! single damped impacts, against the exact solution of the contact equation (`exact`).
//!
//! Cases: two spheres head-on (the built-in `impact`: r = 2 mm, 1 m/s relative) and a sphere onto
//! a floor under gravity (the built-in `wall_impact`, 1 m/s), each at e = 1, 0.9 and 0.5, with
//! the scenes' friction (mu = 0.5: the tangential history law runs, with zero tangential
//! velocity) and without (the frictionless kernel). Steps per contact n = t_c / dt =
//! 25 2^(j/4), j = -12..=16 (3.1 to 400; the orders are fitted over 25..400). Each run starts
//! with the surfaces (2 + phi) v dt apart, so that the first touch falls at the fraction phi of a
//! step, for PHASES values of phi evenly spread over [0, 1); the errors are averaged over phi (and
//! their largest value is kept too).
//!
//! Metrics (relative errors, measured as the work-precision study measures them): the rebound
//! speed, the maximum overlap (parabola through the three samples around the largest) and the
//! contact duration (gap interpolated linearly around its sign changes).
//!
//! Also: both schemes at the step the default fractions allow (the monitor's `dt_limit` at
//! fraction_r = fraction_h = 0.1, at the initial state), and the work-precision relation of each
//! scheme: the largest fraction_h (dt over the monitor's Hertz time) whose largest error over the
//! three metrics and all phases stays within a target (log-log interpolation between the sweep's
//! steps).

use std::path::Path;

use dem_step_monitor::dem::integrator::Integrator;
use dem_step_monitor::dem::material::PairProps;
use dem_step_monitor::dem::scene::{Scene, TangentialModel};
use dem_step_monitor::dem::world::World;
use dem_step_monitor::monitor::Monitor;
use dem_testkit::stress::default_settings;

use super::csv::Csv;
use super::exact::{ContactOde, Impact};
use super::scenes;
use super::workprec::SKIN;

/// Touch positions within a step per (case, scheme, n).
pub const PHASES: usize = 16;
/// Steps per contact: N_BASE 2^(j/4) for j in J_RANGE; the orders are fitted over j >= 0.
pub const N_BASE: f64 = 25.0;
pub const J_RANGE: std::ops::RangeInclusive<i32> = -12..=16;
/// Target errors of the work-precision relation.
pub const TARGETS: [f64; 3] = [1e-2, 1e-3, 1e-4];
pub const SCHEMES: [Integrator; 2] = [Integrator::Liggghts, Integrator::SecondOrder];

/// One impact case.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    pub wall: bool,
    pub e: f64,
    pub friction: bool,
}

impl Case {
    pub fn name(&self) -> String {
        format!("{}_e{}_{}", if self.wall { "wall" } else { "pair" }, self.e, if self.friction { "friction" } else { "frictionless" })
    }
}

pub fn cases() -> Vec<Case> {
    let mut v = vec![];
    for wall in [false, true] {
        for e in [1.0, 0.9, 0.5] {
            for friction in [true, false] {
                v.push(Case { wall, e, friction });
            }
        }
    }
    v
}

/// The scene of a case with the surfaces `gap` apart.
pub fn scene(c: &Case, gap: f64) -> Scene {
    let mut s = scenes::load(if c.wall { "wall_impact" } else { "impact" });
    s.restitution = vec![vec![c.e]];
    if !c.friction {
        s.friction = vec![vec![0.0]];
        s.contact.tangential = TangentialModel::None;
    }
    if c.wall {
        let r = s.particles[0].radius;
        s.particles[0].position.z = r + gap;
    } else {
        let (ra, rb) = (s.particles[0].radius, s.particles[1].radius);
        s.particles[0].position.x = -(ra + 0.5 * gap);
        s.particles[1].position.x = rb + 0.5 * gap;
    }
    s.source = c.name();
    s
}

/// (gap, separation speed) of the case's pair (particle ids 0 and 1, or particle 0 and wall 0).
fn state(w: &World, wall: bool) -> (f64, f64) {
    let p = &w.particles;
    if wall {
        let wl = &w.walls[0];
        (wl.distance(&p.x[0]) - p.radius[0], p.v[0].dot(&wl.normal))
    } else {
        let a = p.id.iter().position(|&k| k == 0).expect("particle 0");
        let b = p.id.iter().position(|&k| k == 1).expect("particle 1");
        let d = p.x[b] - p.x[a];
        let n = d / d.norm();
        (d.norm() - p.radius[a] - p.radius[b], (p.v[b] - p.v[a]).dot(&n))
    }
}

/// The exact impact of a scene, and the acceleration into the contact (gravity to the floor).
pub fn exact(s: &Scene, wall: bool) -> (Impact, f64) {
    let w = World::new(s, SKIN).expect("scene");
    let p = &w.particles;
    let (e, mu) = (s.restitution[0][0], s.friction[0][0]);
    let m = &s.materials;
    let (gap, vn) = state(&w, wall);
    let (m_eff, r_eff, props, v, push) = if wall {
        let wl = &w.walls[0];
        let g_n = -s.gravity.dot(&wl.normal);
        (
            p.mass[0],
            p.radius[0],
            PairProps::new(&m[p.material[0] as usize], &m[wl.material as usize], e, mu),
            (vn * vn + 2.0 * g_n * gap).sqrt(),
            g_n,
        )
    } else {
        (0.5 * p.mass[0], 0.5 * p.radius[0], PairProps::new(&m[0], &m[0], e, mu), -vn, 0.0)
    };
    let ode = ContactOde { m_eff, r_eff, y_eff: props.y_eff, gn_coef: props.gn_coef, push, limit_force: s.contact.limit_force };
    (ode.solve(v, 1e-12), push)
}

/// Relative errors of one run: (rebound, max overlap, duration).
pub fn run(c: &Case, scheme: Integrator, dt: f64, phase: f64) -> Result<[f64; 3], String> {
    let s = scene(c, (2.0 + phase) * 1.0 * dt);
    let (ex, push) = exact(&s, c.wall);
    let mut w = World::new(&s, SKIN)?;
    w.set_integrator(scheme);
    let (mut prev, _) = state(&w, c.wall);
    let (mut start, mut ov) = (None, Vec::new());
    let max_steps = (3.0 * ex.duration / dt).ceil() as u64 + 10;
    for k in 1..=max_steps {
        let t0 = (k - 1) as f64 * dt;
        w.step(dt, t0).map_err(|e| e.message)?;
        let t = k as f64 * dt;
        let (g, vsep) = state(&w, c.wall);
        if start.is_none() && g < 0.0 && prev >= 0.0 {
            start = Some(t0 + dt * prev / (prev - g));
        }
        if let Some(a) = start {
            if g < 0.0 {
                ov.push(-g);
            } else {
                let te = t0 + dt * prev / (prev - g);
                let rebound = vsep + push * (t - te);
                let k = ov.iter().enumerate().fold(0, |b, (i, &x)| if x > ov[b] { i } else { b });
                let max_overlap = if k > 0 && k + 1 < ov.len() {
                    let (a, b, c) = (ov[k - 1], ov[k], ov[k + 1]);
                    let den = a - 2.0 * b + c;
                    if den != 0.0 {
                        b - 0.125 * (a - c) * (a - c) / den
                    } else {
                        b
                    }
                } else {
                    ov[k]
                };
                let rel = |x: f64, y: f64| (x / y - 1.0).abs();
                return Ok([rel(rebound, ex.rebound_speed), rel(max_overlap, ex.max_overlap), rel(te - a, ex.duration)]);
            }
        }
        prev = g;
    }
    Err("the contact did not end".into())
}

/// Errors averaged and maximised over the touch positions: ([mean; 3], [max; 3]).
pub fn phase_errors(c: &Case, scheme: Integrator, dt: f64) -> Result<([f64; 3], [f64; 3]), String> {
    let (mut mean, mut max) = ([0.0; 3], [0.0f64; 3]);
    for k in 0..PHASES {
        let e = run(c, scheme, dt, (k as f64 + 0.5) / PHASES as f64)?;
        for q in 0..3 {
            mean[q] += e[q] / PHASES as f64;
            max[q] = max[q].max(e[q]);
        }
    }
    Ok((mean, max))
}

/// (contact duration, Hertz time, default dt_limit) of a case at its initial state.
pub fn times(c: &Case) -> (f64, f64, f64) {
    let s = scene(c, 1e-4);
    let (ex, _) = exact(&s, c.wall);
    let w = World::new(&s, SKIN).expect("scene");
    let chk = Monitor::new(&w, false).check(&w, 1e-6, &default_settings(SKIN));
    (ex.duration, chk.hertz_time, chk.dt_limit)
}

/// One row of the sweep.
#[derive(Clone, Debug)]
pub struct Point {
    pub case: Case,
    pub scheme: Integrator,
    pub n: f64,
    pub dt: f64,
    pub fraction_h: f64,
    pub mean: [f64; 3],
    pub max: [f64; 3],
}

/// Least-squares slope of -log(err) against log(n).
pub fn fitted_order(pts: &[(f64, f64)]) -> f64 {
    let k = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), &(n, e)| (a + n.ln(), b + e.ln()));
    let (mx, my) = (sx / k, sy / k);
    let (num, den) = pts.iter().fold((0.0, 0.0), |(a, b), &(n, e)| (a + (n.ln() - mx) * (e.ln() - my), b + (n.ln() - mx).powi(2)));
    -num / den
}

pub const METRICS: [&str; 3] = ["rebound", "max_overlap", "duration"];

/// Run the study; CSV files into `out`; returns the Markdown summary.
pub fn run_all(out: &Path) -> std::io::Result<String> {
    let mut pts: Vec<Point> = vec![];
    let mut csv = Csv::create(
        &out.join("order.csv"),
        &[
            "case",
            "geometry",
            "e",
            "friction",
            "integrator",
            "steps_per_contact",
            "dt",
            "fraction_h",
            "rebound_mean",
            "max_overlap_mean",
            "duration_mean",
            "rebound_max",
            "max_overlap_max",
            "duration_max",
        ],
    )?;
    let mut defaults = vec![];
    for c in cases() {
        let (tc, th, dt_default) = times(&c);
        for scheme in SCHEMES {
            for j in J_RANGE {
                let n = N_BASE * 2f64.powf(j as f64 / 4.0);
                let dt = tc / n;
                let (mean, max) = phase_errors(&c, scheme, dt).map_err(std::io::Error::other)?;
                let p = Point { case: c, scheme, n, dt, fraction_h: dt / th, mean, max };
                csv.row(vec![
                    c.name().into(),
                    (if c.wall { "sphere-wall" } else { "sphere-sphere" }).into(),
                    c.e.into(),
                    c.friction.into(),
                    scheme.name().into(),
                    n.into(),
                    dt.into(),
                    p.fraction_h.into(),
                    mean[0].into(),
                    mean[1].into(),
                    mean[2].into(),
                    max[0].into(),
                    max[1].into(),
                    max[2].into(),
                ])?;
                pts.push(p);
            }
            let (mean, _) = phase_errors(&c, scheme, dt_default).map_err(std::io::Error::other)?;
            defaults.push((c, scheme, dt_default, tc / dt_default, mean));
        }
        eprintln!("order: {} done", c.name());
    }
    csv.finish()?;

    let mut md = String::new();
    md.push_str("# Order of the time integration schemes on single damped impacts\n\n");
    md.push_str("Written by `cargo run --release -p dem-bench --bin accuracy -- order` (bench/src/accuracy/order.rs); data in `order.csv`, plot `order.png` (`python3 bench/scripts/plot_order.py`).\n\n");
    md.push_str(&format!(
        "Errors are relative, against the exact solution of the contact equation, averaged over {PHASES} positions of the first touch within a step. Observed order: least-squares slope of log(error) against log(steps per contact) over 25..400 steps per contact; in brackets the local orders between 25-50, 50-100, 100-200, 200-400.\n\n"
    ));
    md.push_str("| case | integrator | rebound | max overlap | duration |\n|---|---|---|---|---|\n");
    for c in cases() {
        for scheme in SCHEMES {
            let sel: Vec<&Point> =
                pts.iter().filter(|p| p.case.name() == c.name() && p.scheme == scheme && p.n >= N_BASE * 0.999).collect();
            let mut cells = vec![];
            for q in 0..3 {
                let xy: Vec<(f64, f64)> = sel.iter().map(|p| (p.n, p.mean[q])).collect();
                let local: Vec<String> = [0usize, 4, 8, 12]
                    .iter()
                    .map(|&a| {
                        let (p, r) = (xy[a], xy[a + 4]);
                        format!("{:.2}", -(r.1 / p.1).ln() / (r.0 / p.0).ln())
                    })
                    .collect();
                cells.push(format!("{:.2} ({})", fitted_order(&xy), local.join(", ")));
            }
            md.push_str(&format!("| {} | {} | {} | {} | {} |\n", c.name(), scheme.name(), cells[0], cells[1], cells[2]));
        }
    }
    md.push_str("\n## At the default fractions (dt = the monitor's dt_limit at fraction_r = fraction_h = 0.1)\n\n");
    md.push_str("| case | steps per contact | liggghts: rebound, overlap, duration | second_order: rebound, overlap, duration | ratio liggghts / second_order (rebound, overlap, duration) |\n|---|---|---|---|---|\n");
    for c in cases() {
        let l = defaults.iter().find(|d| d.0.name() == c.name() && d.1 == Integrator::Liggghts).unwrap();
        let s = defaults.iter().find(|d| d.0.name() == c.name() && d.1 == Integrator::SecondOrder).unwrap();
        let f = |e: &[f64; 3]| format!("{:.2e}, {:.2e}, {:.2e}", e[0], e[1], e[2]);
        md.push_str(&format!(
            "| {} | {:.1} | {} | {} | {:.1}, {:.1}, {:.1} |\n",
            c.name(),
            l.3,
            f(&l.4),
            f(&s.4),
            l.4[0] / s.4[0],
            l.4[1] / s.4[1],
            l.4[2] / s.4[2]
        ));
    }
    md.push_str("\n## Work-precision relation: the largest fraction_h (dt / Hertz time) meeting a target\n\n");
    md.push_str("Error = the largest of the three metrics' relative errors over all touch positions (the worst case); log-log interpolation between the sweep's steps (3.1 to 400 steps per contact). Frictionless and friction cases alike are listed; `-` = not reached within the sweep.\n\n");
    let mut wp = Csv::create(
        &out.join("order_work_precision.csv"),
        &["case", "geometry", "e", "friction", "integrator", "target_error", "fraction_h", "steps_per_contact"],
    )?;
    md.push_str("| case | integrator | 1e-2 | 1e-3 | 1e-4 |\n|---|---|---|---|---|\n");
    for c in cases() {
        for scheme in SCHEMES {
            let mut sel: Vec<&Point> = pts.iter().filter(|p| p.case.name() == c.name() && p.scheme == scheme).collect();
            sel.sort_by(|a, b| b.fraction_h.total_cmp(&a.fraction_h));
            let mut cells = vec![];
            for target in TARGETS {
                let got = largest_fraction(&sel, target);
                wp.row(vec![
                    c.name().into(),
                    (if c.wall { "sphere-wall" } else { "sphere-sphere" }).into(),
                    c.e.into(),
                    c.friction.into(),
                    scheme.name().into(),
                    target.into(),
                    got.map(|g| g.0).unwrap_or(f64::NAN).into(),
                    got.map(|g| g.1).unwrap_or(f64::NAN).into(),
                ])?;
                cells.push(got.map(|(f, n)| format!("{f:.3} ({n:.0} steps)")).unwrap_or_else(|| "-".into()));
            }
            md.push_str(&format!("| {} | {} | {} | {} | {} |\n", c.name(), scheme.name(), cells[0], cells[1], cells[2]));
        }
    }
    wp.finish()?;
    Ok(md)
}

/// The largest fraction_h from which on (towards smaller steps) the worst error stays within
/// `target`: log-log interpolation between the last failing and the first passing step.
/// `sel` sorted by decreasing fraction_h. (fraction_h, steps per contact).
fn largest_fraction(sel: &[&Point], target: f64) -> Option<(f64, f64)> {
    let worst = |p: &Point| p.max.iter().cloned().fold(0.0, f64::max);
    // The first index from which on every finer step passes.
    let k = (0..sel.len()).rev().take_while(|&k| worst(sel[k]) <= target).last()?;
    if k == 0 {
        return Some((sel[0].fraction_h, sel[0].n));
    }
    let (a, b) = (sel[k - 1], sel[k]);
    let (ea, eb) = (worst(a).ln(), worst(b).ln());
    let s = (target.ln() - eb) / (ea - eb);
    let lf = b.fraction_h.ln() + s * (a.fraction_h.ln() - b.fraction_h.ln());
    let ln = b.n.ln() + s * (a.n.ln() - b.n.ln());
    Some((lf.exp(), ln.exp()))
}

/// The elastic gas (`longrun::elastic_gas`) over `steps` steps with each scheme, at dt = 0.1 t_h
/// and at the default dt_limit: the energy error e(t) = (E(t) - E0) / E0 sampled every
/// `longrun::SAMPLE_EVERY` steps. Returns the Markdown summary; CSV `energy_drift.csv` (one row per
/// run: max |e|, e at the end, the least-squares trend times the duration, and a hash of the final
/// positions and velocities: equal hashes say the two schemes ran the same trajectory).
pub fn gas_drift(out: &Path, steps: u64) -> std::io::Result<String> {
    use super::longrun::{elastic_gas, SAMPLE_EVERY};
    use dem_testkit::stress::cpu_seconds;
    let scene = elastic_gas();
    let w0 = World::new(&scene, SKIN).expect("scene");
    let chk = Monitor::new(&w0, false).check(&w0, 1e-6, &default_settings(SKIN));
    let mut csv = Csv::create(
        &out.join("energy_drift.csv"),
        &[
            "scene",
            "integrator",
            "dt_label",
            "dt",
            "steps",
            "max_abs_energy_error",
            "end_energy_error",
            "trend_drift",
            "cpu_seconds",
            "state_hash",
        ],
    )?;
    let mut md = String::from("# The elastic gas: energy drift of the two schemes\n\n");
    md.push_str(&format!(
        "Written by `cargo run --release -p dem-bench --bin accuracy -- energy-drift --steps {steps}`; `energy_drift.csv`. The built-in gas with e = 1, mu = 0 (500 spheres), e(t) = (E(t) - E0)/E0 every {SAMPLE_EVERY} steps.\n\n"
    ));
    md.push_str("| dt | integrator | steps | max abs e | e at the end | trend x duration | CPU s | state hash |\n|---|---|---|---|---|---|---|---|\n");
    for (label, dt) in [("0.1 t_h", 0.1 * chk.hertz_time), ("default dt_limit", chk.dt_limit)] {
        for scheme in SCHEMES {
            let c0 = cpu_seconds();
            let mut w = World::new(&scene, SKIN).expect("scene");
            w.set_integrator(scheme);
            let e0 = w.energy().total();
            let (mut ts, mut es) = (vec![], vec![]);
            for k in 1..=steps {
                w.step(dt, (k - 1) as f64 * dt).map_err(|e| std::io::Error::other(e.message))?;
                if k % SAMPLE_EVERY == 0 {
                    ts.push(k as f64 * dt);
                    es.push((w.energy().total() - e0) / e0);
                }
            }
            let cpu = cpu_seconds() - c0;
            let n = ts.len() as f64;
            let (mt, me) = (ts.iter().sum::<f64>() / n, es.iter().sum::<f64>() / n);
            let slope =
                ts.iter().zip(&es).map(|(t, e)| (t - mt) * (e - me)).sum::<f64>() / ts.iter().map(|t| (t - mt).powi(2)).sum::<f64>();
            let max_abs = es.iter().fold(0.0f64, |m, e| m.max(e.abs()));
            let end = *es.last().unwrap_or(&0.0);
            let trend = slope * steps as f64 * dt;
            let mut h = 0xcbf2_9ce4_8422_2325u64;
            for a in [&w.particles.x, &w.particles.v] {
                for q in a.iter() {
                    for c in q.iter() {
                        h = (h ^ c.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
                    }
                }
            }
            csv.row(vec![
                "elastic gas".into(),
                scheme.name().into(),
                label.into(),
                dt.into(),
                steps.into(),
                max_abs.into(),
                end.into(),
                trend.into(),
                cpu.into(),
                format!("{h:016x}").into(),
            ])?;
            md.push_str(&format!(
                "| {label} ({dt:.3e} s) | {} | {steps} | {max_abs:.3e} | {end:.3e} | {trend:.3e} | {cpu:.1} | {h:016x} |\n",
                scheme.name()
            ));
            eprintln!("energy-drift: {label} {} done", scheme.name());
        }
    }
    csv.finish()?;
    Ok(md)
}
