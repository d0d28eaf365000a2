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
        let bad = || "MSD state in the checkpoint does not match observe.msd".to_string();
        if s.len() < need || s[0] as usize != self.origins {
            return Err(bad());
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
        let d = s.get(at + 1..at + 1 + nd).ok_or_else(bad)?;
        self.d = BlockAverager::from_state(d).map_err(|e| format!("{}: {e}", bad()))?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::test_lcg as lcg;

    /// Runs the tracker as the driver does (sums, record, then start the origins due) on
    /// particles that `step` moves between samples; returns the tracker.
    fn track(
        bx: &SimBox,
        p: &mut Particles,
        mut tracker: MsdTracker,
        samples: u64,
        mut step: impl FnMut(&mut Particles),
    ) -> MsdTracker {
        let frozen = [false];
        let mut sums = vec![0.0; tracker.n_sums()];
        for k in 0..samples {
            let at = tracker.first + k * tracker.every;
            if k > 0 {
                step(p);
                for i in 0..p.n_local {
                    bx.wrap(&mut p.x[i], &mut p.image[i]);
                }
            }
            tracker.local_sums(p, bx, &frozen, &mut sums);
            tracker.record(at, &sums, p.n_local as f64);
            tracker.start_due(at, p, bx);
        }
        tracker
    }

    fn particles(n: usize, bx: &SimBox, stride: usize, rnd: &mut impl FnMut() -> f64) -> Particles {
        let mut p = Particles::with_capacity(n, stride);
        let l = bx.length;
        for i in 0..n {
            let x = [rnd() * l[0], rnd() * l[1], rnd() * l[2]];
            let v = [rnd() - 0.5, 2.0 * rnd() - 1.0, rnd()].map(|c| 3.0 * c);
            p.push_local(
                i as u32,
                0,
                0,
                x,
                v,
                v,
                [0.0; 3],
                [0; 3],
                &vec![0.0; stride],
            );
        }
        p
    }

    /// Straight lines at constant velocity through a small periodic box (many crossings):
    /// MSD(t) = <v^2> t^2 on every lag, and the least-squares slope of t^2 over the fit's
    /// evenly spaced times is 2 t_mean, so D = <v^2> t_mean / 3 exactly.
    #[test]
    fn ballistic_motion_gives_v2_t2() {
        let bx = SimBox::new([3.0, 2.0, 2.5]);
        let (dt, every, origins) = (0.01, 5, 3);
        let tracker = MsdTracker::new(2.0, origins, 0.5, dt, every, 100);
        let mut rnd = lcg(4);
        let mut p = particles(50, &bx, 3 * origins, &mut rnd);
        let v2 =
            p.v.iter()
                .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                .sum::<f64>()
                / 50.0;
        let h = dt * every as f64;
        let t = track(&bx, &mut p, tracker, 200, |p| {
            for i in 0..p.n_local {
                let v = p.v[i];
                (0..3).for_each(|c| p.x[i][c] += v[c] * h);
            }
        });
        assert!(p.image.iter().any(|m| m.iter().any(|&k| k.abs() > 2)));
        // Windows of 40 samples, origins every 13: a window completes at each of
        // 40, 53, 66, ... 196 after the first sample.
        let windows = (0..origins as u64)
            .map(|k| (199 - 13 * k) / 40)
            .sum::<u64>();
        assert_eq!((t.n_curves, t.d.count()), (windows, windows));
        let (time, msd) = t.curve();
        assert_eq!(msd.len(), 41);
        for (s, m) in time.iter().zip(&msd) {
            assert!(
                (m - v2 * s * s).abs() <= 1e-12 * (1.0 + v2 * s * s),
                "t = {s}: {m}"
            );
        }
        let (from, to) = t.fit_window();
        assert_eq!((from, to), (1.0, 2.0));
        let want = v2 * 0.5 * (from + to) / 3.0;
        assert!(
            (t.d.mean() / want - 1.0).abs() < 1e-12,
            "{} vs {want}",
            t.d.mean()
        );
    }

    /// Independent random steps of variance 2 D0 h per component: MSD(t) = 6 D0 t, and D
    /// within its error bar of D0.
    #[test]
    fn a_random_walk_gives_its_diffusion_coefficient() {
        let bx = SimBox::new([5.0, 5.0, 5.0]);
        let (dt, every, origins, d0) = (0.01, 10, 4, 0.3);
        let tracker = MsdTracker::new(1.0, origins, 0.5, dt, every, 0);
        let mut rnd = lcg(11);
        let n = 2000;
        let mut p = particles(n, &bx, 3 * origins, &mut rnd);
        // Uniform on [-a, a] has variance a^2 / 3.
        let a = (6.0 * d0 * dt * every as f64).sqrt();
        let t = track(&bx, &mut p, tracker, 1001, |p| {
            for x in p.x.iter_mut() {
                (0..3).for_each(|c| x[c] += a * (2.0 * rnd() - 1.0));
            }
        });
        let e = t.d.estimate();
        assert!(t.n_curves > 30);
        assert!(e.stderr > 0.0 && e.stderr < 0.01 * d0, "{e:?}");
        assert!(
            (e.mean - d0).abs() < 4.0 * e.stderr,
            "D = {e:?} against {d0}"
        );
        let (time, msd) = t.curve();
        for (s, m) in time.iter().zip(&msd).skip(1) {
            let want = 6.0 * d0 * s;
            assert!((m / want - 1.0).abs() < 0.03, "t = {s}: {m} against {want}");
        }
        // The state round-trips, and a cut one is refused.
        let s = t.to_state();
        let mut back = MsdTracker::new(1.0, origins, 0.5, dt, every, 0);
        back.restore(&s).unwrap();
        assert_eq!(back.to_state(), s);
        assert!(back.restore(&s[..s.len() - 1]).is_err());
    }
}
