//! What a run prints on rank 0: the start-up summary of what is switched on, the headline
//! line of the progress display, the results with their errors, the error-against-time
//! table and the time by section.

use super::observers::total_body_force_x;
use crate::config::{self, Scene, WallBoundary};
use crate::observe::Observer;
use crate::physics::wall_force::BoundaryForce;
use crate::sim::Engine;
use crate::stats::Estimate;
use crate::timing;

/// The time-by-section table: min, mean and max over ranks, and each mean's share.
pub(super) fn print_sections(sections: &[[f64; 3]; timing::SECTIONS], ranks: usize) {
    let total: f64 = sections.iter().map(|s| s[1]).sum();
    println!(
        "time by section over the loop (s; min / mean / max over {ranks} rank(s), share of the mean):"
    );
    for (name, s) in timing::NAMES.iter().zip(sections) {
        if s[2] > 0.0 {
            println!(
                "  {name:<11} {:>9.3} {:>9.3} {:>9.3}  {:>5.1} %",
                s[0],
                s[1],
                s[2],
                100.0 * s[1] / total.max(1e-12)
            );
        }
    }
}

pub(super) fn headline_text(ob: &Observer) -> String {
    if ob.samples == 0 {
        return "(equilibrating)".into();
    }
    ob.headlines()
        .iter()
        .filter(|(n, _)| {
            matches!(
                n.as_str(),
                "temperature" | "viscosity" | "diffusion" | "drag_x" | "streaming_velocity"
            )
        })
        .map(|(n, e)| format!("{n} = {}", fmt_est(e)))
        .collect::<Vec<_>>()
        .join("  ")
}

pub fn fmt_est(e: &Estimate) -> String {
    if !e.stderr.is_finite() {
        return format!("{:.5} +- ?", e.mean);
    }
    format!("{:.5} +- {:.5}", e.mean, e.stderr)
}

pub(super) fn print_startup(
    scene: &Scene,
    e: &Engine,
    ob: &Observer,
    counts: &[f64],
    start_step: u64,
) {
    let d = &e.dec;
    println!("dpd-par {}", env!("CARGO_PKG_VERSION"));
    println!(
        "  box {:?}, rc {}, {} free + {} placed particles, dt {}, lambda {}, steps {} (from {start_step}), seed {}",
        scene.box_length,
        scene.rc,
        scene.n_fluid(),
        scene.particles.len(),
        scene.run.dt,
        scene.run.lambda,
        scene.run.steps,
        scene.run.seed
    );
    let terms = switched_on(scene, e);
    println!("  on: {}", terms.join(", "));
    let s = &ob.spec;
    let mut obs = vec![format!(
        "temperature (every {} steps from step {})",
        s.every, s.first
    )];
    if s.momentum {
        obs.push("momentum".into());
    }
    if s.drag {
        obs.push(if s.bodies.is_empty() {
            "drag".into()
        } else {
            "drag per body and per particle, torque".into()
        });
    }
    if s.streaming {
        obs.push("streaming velocity".into());
    }
    if let Some((axis, bins)) = s.profile {
        obs.push(format!(
            "profile along {} ({bins} bins)",
            ["x", "y", "z"][axis]
        ));
    }
    if s.viscosity.is_some() {
        obs.push("viscosity fit".into());
    }
    if let Some(m) = &ob.msd {
        let (a, b) = m.fit_window();
        obs.push(format!("MSD (fit t in [{a}, {b}])"));
    }
    if s.rdf.is_some() {
        obs.push("g(r)".into());
    }
    println!("  observing: {}", obs.join(", "));
    if scene.run.steps < s.first {
        println!(
            "  warning: the run ends at step {} and sampling starts at step {} (run.equilibrate): nothing will be sampled",
            scene.run.steps, s.first
        );
    }
    let parts: Vec<String> = counts.iter().map(|c| format!("{c}")).collect();
    println!(
        "  decomposition: {} rank(s), slabs along x of {} columns ({} per rank), cells {}x{} in y,z, Verlet skin {:.3}",
        d.nranks,
        d.ncx_global,
        d.columns_text(),
        d.ncy,
        d.ncz,
        e.skin()
    );
    if let Some(b) = &e.balance {
        println!(
            "  slab balance: every {} list builds, by the ranks' compute time, in whole columns (run.balance_every)",
            b.every()
        );
    }
    println!("  particles per rank: {}", parts.join(" "));
    println!("  vector kernels: {}", crate::cpu::describe());
}

/// One row of the error history: wall seconds, simulated time, and each headline number's
/// estimate then.
pub(super) type HistoryRow = (f64, f64, Vec<(String, Estimate)>);

/// Error against wall-clock time for each headline number (relative error where the mean is
/// not zero), so a user sees what a target precision costs.
pub(super) fn print_history(h: &[HistoryRow], skip: impl Fn(&str) -> bool) {
    let Some(last) = h.last().filter(|_| h.len() >= 2) else {
        return;
    };
    println!("error against run time (wall s, simulated t: stderr):");
    let names: Vec<&str> = last
        .2
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| !skip(n))
        .collect();
    // At most six rows, spread over the run.
    let pick: Vec<usize> = if h.len() <= 6 {
        (0..h.len()).collect()
    } else {
        (0..6).map(|k| k * (h.len() - 1) / 5).collect()
    };
    for name in names {
        let cells: Vec<String> = pick
            .iter()
            .filter_map(|&k| {
                let (w, t, es) = &h[k];
                es.iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, e)| format!("{w:.1} s/t={t:.0}: {:.2e}", e.stderr))
            })
            .collect();
        println!("  {name:<20} {}", cells.join("  "));
    }
}

pub(super) fn print_results(
    scene: &Scene,
    ob: &Observer,
    heads: &[(String, Estimate)],
    wall: f64,
    n_free: usize,
    last_step: u64,
) {
    if ob.samples == 0 {
        // Say why every number is NaN instead of printing a table of them.
        println!(
            "results: none, no step was sampled: sampling starts at step {} (run.equilibrate), the run ended at step {last_step}; /results holds NaN (wall {wall:.1} s)",
            ob.spec.first
        );
        return;
    }
    println!("results (mean +- standard error, n_eff; wall {wall:.1} s):");
    let mut k = 0;
    while k < heads.len() {
        let (name, e) = &heads[k];
        // A body's drag and torque components on one line each.
        if let (Some(stem), true) = (
            name.strip_suffix("_x"),
            super::observers::is_body_detail(ob, name) && k + 2 < heads.len(),
        ) {
            let [y, z] = [&heads[k + 1], &heads[k + 2]];
            if y.0 == format!("{stem}_y") && z.0 == format!("{stem}_z") {
                println!(
                    "  {:<20} x {}  y {}  z {}",
                    stem,
                    fmt_est(e),
                    fmt_est(&y.1),
                    fmt_est(&z.1)
                );
                k += 3;
                continue;
            }
        }
        println!("  {name:<20} {}  (n_eff {:.0})", fmt_est(e), e.n_eff);
        k += 1;
    }
    for (body, acc) in ob.spec.bodies.iter().zip(&ob.body_drag) {
        if let [a, b] = &acc.members[..] {
            let (a, b) = (a[0].estimate(), b[0].estimate());
            let z = (a.mean - b.mean) / (a.stderr.powi(2) + b.stderr.powi(2)).sqrt();
            println!(
                "  {}: its two particles' drag_x {} and {} differ by {z:.2} standard errors (errors in quadrature)",
                body.name,
                fmt_est(&a),
                fmt_est(&b)
            );
        }
    }
    if ob.spec.drag {
        let f_body = total_body_force_x(scene);
        let d = ob.drag[0].estimate();
        println!(
            "  balance: drag_x - N_free f_x = {:.5} +- {:.5} (N_free f_x = {f_body:.5}, {n_free} free particles)",
            d.mean - f_body,
            d.stderr
        );
    }
    if let Some(m) = &ob.spec.relaxation {
        let (blocked, u) = (ob.streaming[0].estimate(), ob.streaming_velocity());
        let (tau, t) = (m.tau(u.mean), ob.sampled_time());
        println!(
            "  streaming velocity: momentum relaxes over M U/F = {tau:.3} t, sampled {t:.1} t ({:.1} of them); stderr {} (relaxation model {:.5}, blocking {:.5})",
            t / tau,
            if ob.streaming_from_model() { "from the relaxation model" } else { "from blocking" },
            m.stderr(u.mean, t),
            blocked.stderr
        );
    }
    let unconverged = ob.unconverged();
    if !unconverged.is_empty() {
        println!(
            "  no blocking plateau for {}: the run is short against their correlation time, so these errors are lower bounds",
            unconverged.join(", ")
        );
    }
    if let Some(res) = ob.poiseuille_residual() {
        println!(
            "  Poiseuille fit: A = {:.6}, rms residual / u_max = {res:.4}",
            ob.amplitude.mean()
        );
    }
}

/// FBC's or EBC's boundary force and controllers, for the start-up report.
fn boundary_terms(w: &config::Walls, b: &BoundaryForce) -> String {
    let s = &b.spec;
    let mut t = format!(
        "{:?} boundary: the layers' conservative force replaced by {} (F(0) = {:.3})",
        w.boundary,
        if w.boundary == WallBoundary::Ebc {
            "the bulk's g(r)-weighted half-space force"
        } else {
            "a uniform half-space's"
        },
        s.normal.at(0.0)
    );
    if let Some(d) = &s.density {
        t += &format!(
            ", density controller ({} bins over h < rc, gain {})",
            d.bins, d.gain
        );
    }
    if let Some(c) = &s.shear {
        let slip = match c.slip_length {
            0.0 => String::new(),
            b => format!(", slip length {b} compensated"),
        };
        t += &format!(
            ", shear controller (h < {}, weight (1 - h/{})^{}, gain {}{slip})",
            c.range, c.range, c.power, c.gain
        );
    }
    if b.has_controllers() {
        t += &format!(", updated every {} steps from integer sums", s.update_every);
    }
    t
}

/// What the run switched on, for the start-up report.
fn switched_on(scene: &Scene, e: &Engine) -> Vec<String> {
    let mut terms = vec![format!("pair: {}", e.describe_pair())];
    if let Some(la) = e.lowe_andersen() {
        let g = &la.grid;
        terms.push(format!(
            "Lowe-Andersen thermostat (Gamma = {}, Gamma dt = {}, sequential over a {}x{}x{} cell grid in 8 colours, pairs listed within rc + skin = {:.3})",
            scene.thermostat.rate,
            scene.thermostat.rate * scene.run.dt,
            g.n[0],
            g.n[1],
            g.n[2],
            e.rc + e.skin()
        ));
    }
    if e.external_forces_active() {
        terms.push("body forces".into());
    }
    if let Some(w) = &scene.walls {
        terms.push(format!(
            "walls at z = 0 and {} ({:?} reflection, frozen layers {} thick from an equilibrated bulk, velocities {:?} and {:?})",
            scene.box_length[2],
            w.reflection,
            w.thickness,
            w.lower_velocity,
            w.upper_velocity
        ));
        if let Some(b) = e.walls.as_ref().and_then(|w| w.boundary.as_ref()) {
            terms.push(boundary_terms(w, b));
        }
    }
    if let Some(g) = scene.forcing.reverse_poiseuille_g() {
        terms.push(format!("reverse-Poiseuille g = {g}"));
    }
    if let (Some(b), Some((nb, na))) = (&scene.bonded, e.bonded_terms()) {
        terms.push(format!(
            "bonded: {} filament(s), {nb} FENE + LJ bonds (k_s = {}, r_max = {}, eps = {}, sigma = {}), {na} bending angles (k_b = {})",
            scene.filaments.len(),
            b.k_s,
            b.r_max,
            b.eps,
            b.sigma,
            b.k_b
        ));
    }
    if scene.species.iter().any(|s| s.frozen) && !scene.particles.is_empty() {
        let mut t = format!(
            "{} frozen bodies ({} particles)",
            scene.bodies.len(),
            scene.n_slots()
        );
        for sh in &scene.shapes {
            t += &format!(
                "; {}: {} of {} spheres {} apart, correction {}",
                sh.name,
                sh.shape.name(),
                sh.n,
                sh.spacing,
                sh.correction.name()
            );
        }
        terms.push(t);
    }
    terms
}
