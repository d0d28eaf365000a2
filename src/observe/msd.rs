//! Mean-square displacement with staggered time origins, D from the long-time slope (Eq. 8:
//! MSD = 6 D t). Each origin's unwrapped start position lives in the particle's `extra`
//! payload, so it migrates with the particle; the tracker only holds the per-origin curves.

use crate::domain::SimBox;
use crate::particles::Particles;
use crate::stats::{linear_fit, BlockAverager};

pub struct MsdTracker {
    /// Sample interval and window length, in steps.
    every: u64,
    window: u64,
    /// Steps between consecutive origins' starts.
    offset: u64,
    first: u64,
    origins: usize,
    fit_from: f64,
    dt: f64,
    /// Start step of each origin's current window (None before its first start).
    start: Vec<Option<u64>>,
    /// Running MSD curve of each origin, one value per sample lag.
    curve: Vec<Vec<f64>>,
    /// Sum of completed curves, for the output.
    pub mean_curve: Vec<f64>,
    pub n_curves: u64,
    /// D from each completed window.
    pub d: BlockAverager,
}

impl MsdTracker {
    /// `first` = first sampled step (after equilibration).
    pub fn new(
        window_time: f64,
        origins: usize,
        fit_from: f64,
        dt: f64,
        every: u64,
        first: u64,
    ) -> Self {
        let lags = ((window_time / dt) / every as f64).round().max(2.0) as u64;
        let window = lags * every;
        let offset = ((lags / origins as u64).max(1)) * every;
        MsdTracker {
            every,
            window,
            offset,
            first,
            origins,
            fit_from,
            dt,
            start: vec![None; origins],
            curve: vec![vec![0.0; lags as usize + 1]; origins],
            mean_curve: vec![0.0; lags as usize + 1],
            n_curves: 0,
            d: BlockAverager::new(),
        }
    }

    pub fn stride(&self) -> usize {
        3 * self.origins
    }

    pub fn n_sums(&self) -> usize {
        self.origins
    }

    pub fn fit_window(&self) -> (f64, f64) {
        (
            self.fit_from * self.window as f64 * self.dt,
            self.window as f64 * self.dt,
        )
    }

    /// Adds this rank's sum of squared displacements per running origin into `out`.
    pub fn local_sums(&self, p: &Particles, bx: &SimBox, frozen: &[bool], out: &mut [f64]) {
        let st = p.extra_stride;
        for k in 0..self.origins {
            out[k] = 0.0;
            if self.start[k].is_none() {
                continue;
            }
            let mut s = 0.0;
            for i in 0..p.n_local {
                if frozen[p.species[i] as usize] {
                    continue;
                }
                let u = unwrapped(bx, &p.x[i], &p.image[i]);
                let o = &p.extra[i * st + 3 * k..i * st + 3 * k + 3];
                s += (u[0] - o[0]).powi(2) + (u[1] - o[1]).powi(2) + (u[2] - o[2]).powi(2);
            }
            out[k] = s;
        }
    }

    /// (Re)starts the origins due at `step`, after `record` closed any completed window.
    pub fn start_due(&mut self, step: u64, p: &mut Particles, bx: &SimBox) {
        let st = p.extra_stride;
        for k in 0..self.origins {
            let due = match self.start[k] {
                None => step == self.first + k as u64 * self.offset,
                Some(s) => step == s + self.window,
            };
            if !due {
                continue;
            }
            for i in 0..p.n_local {
                let u = unwrapped(bx, &p.x[i], &p.image[i]);
                p.extra[i * st + 3 * k..i * st + 3 * k + 3].copy_from_slice(&u);
            }
            self.start[k] = Some(step);
            self.curve[k].iter_mut().for_each(|c| *c = 0.0);
        }
    }

    /// Records the reduced sums; a window that is complete yields one D estimate.
    pub fn record(&mut self, step: u64, sums: &[f64], n_free: f64) {
        for k in 0..self.origins {
            let Some(s) = self.start[k] else { continue };
            let lag = ((step - s) / self.every) as usize;
            self.curve[k][lag] = sums[k] / n_free;
            if step == s + self.window {
                let n = self.curve[k].len();
                let i0 = ((self.fit_from * (n - 1) as f64).ceil() as usize).min(n - 2);
                let t: Vec<f64> = (i0..n)
                    .map(|i| (i as u64 * self.every) as f64 * self.dt)
                    .collect();
                let (slope, _, _) = linear_fit(&t, &self.curve[k][i0..]);
                self.d.push(slope / 6.0);
                for (m, c) in self.mean_curve.iter_mut().zip(&self.curve[k]) {
                    *m += c;
                }
                self.n_curves += 1;
            }
        }
    }

    /// Averaged MSD curve: (time, msd).
    pub fn curve(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.n_curves.max(1) as f64;
        let t = (0..self.mean_curve.len())
            .map(|i| (i as u64 * self.every) as f64 * self.dt)
            .collect();
        (t, self.mean_curve.iter().map(|m| m / n).collect())
    }

    pub fn to_state(&self) -> Vec<f64> {
        let mut s = vec![self.origins as f64, self.n_curves as f64];
        for k in 0..self.origins {
            s.push(self.start[k].map(|x| x as f64).unwrap_or(-1.0));
            s.extend_from_slice(&self.curve[k]);
        }
        s.extend_from_slice(&self.mean_curve);
        let d = self.d.to_state();
        s.push(d.len() as f64);
        s.extend(d);
        s
    }

    pub fn restore(&mut self, s: &[f64]) -> Result<(), String> {
        let n = self.mean_curve.len();
        let need = 2 + self.origins * (n + 1) + n + 1;
        if s.len() < need || s[0] as usize != self.origins {
            return Err("MSD state in the checkpoint does not match observe.msd".into());
        }
        self.n_curves = s[1] as u64;
        let mut at = 2;
        for k in 0..self.origins {
            self.start[k] = if s[at] < 0.0 {
                None
            } else {
                Some(s[at] as u64)
            };
            self.curve[k].copy_from_slice(&s[at + 1..at + 1 + n]);
            at += n + 1;
        }
        self.mean_curve.copy_from_slice(&s[at..at + n]);
        at += n;
        let nd = s[at] as usize;
        self.d = BlockAverager::from_state(&s[at + 1..at + 1 + nd]);
        Ok(())
    }
}

#[inline(always)]
fn unwrapped(bx: &SimBox, x: &[f64; 3], img: &[i32; 3]) -> [f64; 3] {
    [
        x[0] + img[0] as f64 * bx.length[0],
        x[1] + img[1] as f64 * bx.length[1],
        x[2] + img[2] as f64 * bx.length[2],
    ]
}
