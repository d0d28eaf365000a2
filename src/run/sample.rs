//! Sampling: at a sample step every rank fills its share of the observables, one sum makes
//! them global, rank 0 absorbs them and writes the time series. A runaway temperature stops
//! the run here, naming the fastest particle.

use super::setup::Sim;
use crate::comm::Transport;
use crate::error::Failure;
use crate::observe::Observer;
use crate::output::RunOutput;
use crate::sim::Engine;

/// Temperature above this many kBT stops the run as unstable.
const RUNAWAY_TEMPERATURE: f64 = 100.0;

pub fn sample_if_due(t: &dyn Transport, sim: &mut Sim, step: u64) -> Result<(), Failure> {
    let Sim {
        engine: e,
        observer: ob,
        out,
        rows,
        gathered,
        ..
    } = sim;
    if let Some((_, _, every)) = ob.spec.rdf {
        if step >= ob.spec.first && step.is_multiple_of(every) {
            rows.clear();
            for i in 0..e.p.n_local {
                if !e.species.frozen[e.p.species[i] as usize] {
                    rows.extend_from_slice(&e.p.x[i]);
                }
            }
            t.gather_f64(rows, gathered);
            if t.rank() == 0 {
                if let Some(r) = &mut ob.rdf {
                    r.sample(gathered, &e.bx);
                }
            }
        }
    }
    if !ob.is_sample_step(step) {
        return Ok(());
    }
    let wall_force = e
        .walls
        .as_mut()
        .map_or([[0.0; 3]; 2], |w| w.take_force(e.dt));
    let impulse = e.lowe_andersen().map(|l| &l.impulse[..]).unwrap_or(&[]);
    ob.fill_local(
        &e.p,
        &e.species.mass,
        &e.species.frozen,
        impulse,
        1.0 / e.dt,
        &wall_force,
    );
    t.sum_f64(&mut ob.buf);
    ob.absorb(step);
    ob.after_absorb(step, &mut e.p);
    let temp = ob.last_temperature;
    if !temp.is_finite() || temp > RUNAWAY_TEMPERATURE * ob.spec.kt {
        return Err(runaway(t, e, step, temp));
    }
    match out {
        Some(out) => write_series(out, ob, step).map_err(Failure::Io),
        None => Ok(()),
    }
}

/// Names the fastest particle: max of |v|^2 (positive f64 bits order like integers), then
/// the lowest id that has it.
fn runaway(t: &dyn Transport, e: &Engine, step: u64, temp: f64) -> Failure {
    let mut best = (f64::NEG_INFINITY, u32::MAX);
    for i in 0..e.p.n_local {
        let v = e.p.v[i];
        let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let v2 = if v2.is_finite() { v2 } else { f64::MAX };
        if v2 > best.0 || (v2 == best.0 && e.p.id[i] < best.1) {
            best = (v2, e.p.id[i]);
        }
    }
    let mut key = [if best.0 >= 0.0 {
        best.0.to_bits() as i64
    } else {
        -1
    }];
    t.max_i64(&mut key);
    let mut who = [if key[0] >= 0 && best.0.to_bits() as i64 == key[0] {
        -(best.1 as i64)
    } else {
        i64::MIN
    }];
    t.max_i64(&mut who);
    let speed = f64::from_bits(key[0].max(0) as u64).sqrt();
    Failure::Unstable(format!(
        "step {step}: particle {}: speed = {speed:.4e} while the temperature = {temp:.4e} kBT exceeds {RUNAWAY_TEMPERATURE} kT; hint: reduce run.dt (or the forcing, or a)",
        -who[0]
    ))
}

fn write_series(out: &RunOutput, ob: &Observer, step: u64) -> Result<(), String> {
    let time = step as f64 * ob.spec.dt;
    out.series("temperature", step, time, &[ob.last_temperature], &[])?;
    if ob.spec.momentum {
        out.series("momentum", step, time, &ob.last_momentum, &[3])?;
    }
    if ob.spec.drag {
        out.series("drag", step, time, &ob.last_drag, &[ob.spec.n_bodies, 3])?;
    }
    if ob.spec.streaming {
        out.series("streaming_velocity", step, time, &ob.last_streaming, &[3])?;
    }
    Ok(())
}
