//! Statistical error estimates for correlated time series.
//!
//! Blocking analysis: H. Flyvbjerg and H. G. Petersen, "Error estimates on
//! averages of correlated data", J. Chem. Phys. 91, 461 (1989).

/// Fewest blocks a level needs before its error estimate is trusted.
/// The relative error of a level's stderr is about 1/sqrt(2(n_b - 1)),
/// i.e. ~18 % at 16 blocks.
pub const MIN_BLOCKS: u64 = 16;

/// Format tag leading `to_state()`, so a foreign or stale slice is rejected.
const STATE_TAG: f64 = 0x0B10_C0A1 as f64;
const FIELDS_PER_LEVEL: usize = 5;

/// One blocking level: the series of means of 2^l consecutive samples.
///
/// Mean and M2 = sum (x - mean)^2 are accumulated by Welford's update instead
/// of raw sum / sum of squares: same information, but no catastrophic
/// cancellation when |mean| >> stddev (e.g. pressure or energy series).
#[derive(Clone, Debug, PartialEq)]
struct Level {
    n: u64,
    mean: f64,
    m2: f64,
    /// First half of the next block of level l+1, waiting for its partner.
    pending: Option<f64>,
}

impl Level {
    fn new() -> Self {
        Level {
            n: 0,
            mean: 0.0,
            m2: 0.0,
            pending: None,
        }
    }

    fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    /// Unbiased variance of this level's block means.
    fn variance(&self) -> f64 {
        if self.n < 2 {
            f64::NAN
        } else {
            self.m2 / (self.n - 1) as f64
        }
    }

    /// Standard error of the mean, treating blocks as independent:
    /// sqrt(s_l^2 / n_l).
    fn stderr(&self) -> f64 {
        (self.variance() / self.n as f64).sqrt()
    }
}

/// Mean with a statistical error bar.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    pub mean: f64,
    pub stderr: f64,
    /// Effective number of independent samples, sample variance / stderr^2.
    pub n_eff: f64,
}

/// Streaming Flyvbjerg-Petersen blocking with O(log2 N) memory.
///
/// Level l holds the means of consecutive blocks of 2^l samples; each sample
/// costs amortised O(1) (two level updates on average).
#[derive(Clone, Debug, PartialEq)]
pub struct BlockAverager {
    levels: Vec<Level>,
}

impl Default for BlockAverager {
    fn default() -> Self {
        Self::new()
    }
}

impl BlockAverager {
    pub fn new() -> Self {
        BlockAverager {
            levels: vec![Level::new()],
        }
    }

    pub fn push(&mut self, x: f64) {
        let mut value = x;
        let mut l = 0;
        loop {
            if l == self.levels.len() {
                self.levels.push(Level::new());
            }
            let level = &mut self.levels[l];
            level.add(value);
            match level.pending.take() {
                None => {
                    level.pending = Some(value);
                    return;
                }
                Some(first) => {
                    value = 0.5 * (first + value);
                    l += 1;
                }
            }
        }
    }

    /// Number of samples pushed.
    pub fn count(&self) -> u64 {
        self.levels[0].n
    }

    /// Mean of all samples (NaN if none).
    pub fn mean(&self) -> f64 {
        if self.count() == 0 {
            f64::NAN
        } else {
            self.levels[0].mean
        }
    }

    /// Unbiased sample variance of the raw samples (NaN if n < 2).
    pub fn variance(&self) -> f64 {
        self.levels[0].variance()
    }

    /// Standard error of the mean at every level with >= 2 blocks:
    /// (level, block size 2^l, number of blocks, stderr). For plotting the
    /// blocking curve when the automatic plateau is in doubt.
    pub fn levels(&self) -> Vec<(usize, u64, u64, f64)> {
        self.levels
            .iter()
            .enumerate()
            .filter(|(_, lv)| lv.n >= 2)
            .map(|(l, lv)| (l, 1u64 << l, lv.n, lv.stderr()))
            .collect()
    }

    /// Standard error of the mean at the blocking plateau.
    ///
    /// Level l gives SE_l = sqrt(s_l^2 / n_l), s_l^2 the unbiased variance of its
    /// n_l block means (Flyvbjerg-Petersen eq. 29). Only levels with
    /// n_l >= `MIN_BLOCKS` are candidates. The plateau is the smallest block size
    /// B = 2^l with B^3 > 2 N (SE_l / SE_0)^4, the bias/noise optimum of
    /// R. M. Lee et al., Phys. Rev. E 83, 066706 (2011), eq. 14 (also U. Wolff,
    /// Comput. Phys. Commun. 156, 143 (2004), eq. 47).
    /// If no candidate satisfies it (too little data for the correlation time,
    /// see `converged`), falls back to `stderr_max`.
    /// n < `MIN_BLOCKS`: naive sqrt(s^2 / n), which ignores correlations.
    /// n < 2: NaN.
    pub fn stderr(&self) -> f64 {
        match self.plateau_level() {
            Some(l) => self.levels[l].stderr(),
            None => self.stderr_max(),
        }
    }

    /// Conservative estimate: max over levels with n_l >= `MIN_BLOCKS` of SE_l
    /// (same small-n rules as `stderr`). Biased high by ~10 % even for iid data
    /// because the top levels, with 16-31 blocks, carry ~15 % noise and the max
    /// picks the upward fluctuations; `stderr` avoids that.
    pub fn stderr_max(&self) -> f64 {
        let n = self.count();
        if n < 2 {
            return f64::NAN;
        }
        if n < MIN_BLOCKS {
            return self.levels[0].stderr();
        }
        self.levels
            .iter()
            .filter(|lv| lv.n >= MIN_BLOCKS)
            .map(Level::stderr)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// True if some level meets the Lee et al. criterion, i.e. the run is long
    /// enough compared with the correlation time for `stderr` to be trusted.
    pub fn converged(&self) -> bool {
        self.plateau_level().is_some()
    }

    fn plateau_level(&self) -> Option<usize> {
        let n = self.count();
        if n < MIN_BLOCKS {
            return None;
        }
        let se0 = self.levels[0].stderr();
        let two_n = 2.0 * n as f64;
        self.levels
            .iter()
            .enumerate()
            .take_while(|(_, lv)| lv.n >= MIN_BLOCKS)
            .find(|(l, lv)| {
                let b = (1u64 << l) as f64;
                // NaN ratio (constant data, SE_0 = 0) compares false: no plateau.
                b * b * b > two_n * (lv.stderr() / se0).powi(4)
            })
            .map(|(l, _)| l)
    }

    /// n_eff = s^2 / stderr^2, clamped to [1, n]; NaN when n < 2.
    /// If the data are constant (stderr = 0) this is n.
    pub fn n_eff(&self) -> f64 {
        let n = self.count();
        if n < 2 {
            return f64::NAN;
        }
        let se = self.stderr();
        let ratio = self.variance() / (se * se);
        if ratio.is_nan() {
            // 0/0: constant series, every sample carries the same information.
            n as f64
        } else {
            ratio.clamp(1.0, n as f64)
        }
    }

    pub fn estimate(&self) -> Estimate {
        Estimate {
            mean: self.mean(),
            stderr: self.stderr(),
            n_eff: self.n_eff(),
        }
    }

    /// Serialises the accumulator exactly (every f64 bit is kept; counts are
    /// exact below 2^53). Layout: [tag, n_levels, then per level
    /// n, mean, m2, has_pending (0/1), pending].
    pub fn to_state(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(2 + FIELDS_PER_LEVEL * self.levels.len());
        s.push(STATE_TAG);
        s.push(self.levels.len() as f64);
        for lv in &self.levels {
            s.push(lv.n as f64);
            s.push(lv.mean);
            s.push(lv.m2);
            s.push(if lv.pending.is_some() { 1.0 } else { 0.0 });
            s.push(lv.pending.unwrap_or(0.0));
        }
        s
    }

    /// Inverse of `to_state`. Refuses a slice that `to_state` cannot have produced, with what
    /// is wrong: silently restarting statistics from garbage would be worse.
    pub fn from_state(state: &[f64]) -> Result<Self, String> {
        if state.len() < 2 || state[0] != STATE_TAG {
            return Err("a block average's state has a bad tag".into());
        }
        let nl = as_count(state[1])? as usize;
        if nl < 1 || state.len() != 2 + FIELDS_PER_LEVEL * nl {
            return Err(format!(
                "a block average's state has length {} for {nl} levels",
                state.len()
            ));
        }
        let levels = state[2..]
            .chunks_exact(FIELDS_PER_LEVEL)
            .map(|f| {
                let pending = match f[3] {
                    0.0 => None,
                    1.0 => Some(f[4]),
                    x => return Err(format!("a block average's pending flag is {x}")),
                };
                Ok(Level {
                    n: as_count(f[0])?,
                    mean: f[1],
                    m2: f[2],
                    pending,
                })
            })
            .collect::<Result<_, String>>()?;
        Ok(BlockAverager { levels })
    }
}

fn as_count(x: f64) -> Result<u64, String> {
    if x >= 0.0 && x.fract() == 0.0 && x < 9_007_199_254_740_992.0 {
        Ok(x as u64)
    } else {
        Err(format!("a block average's count is {x}"))
    }
}

/// Ordinary least squares y = slope x + intercept.
///
/// slope = Sxy / Sxx, intercept = ybar - slope xbar,
/// stderr(slope) = sqrt( sum r_i^2 / ((n - 2) Sxx) ) with r_i the residuals
/// (NaN for n < 3). Uses centred sums for accuracy. Panics if the lengths
/// differ; returns NaNs if n < 2 or all x are equal.
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    assert_eq!(x.len(), y.len(), "linear_fit: x and y lengths differ");
    let n = x.len();
    if n < 2 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let nf = n as f64;
    let xbar = x.iter().sum::<f64>() / nf;
    let ybar = y.iter().sum::<f64>() / nf;
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (&xi, &yi) in x.iter().zip(y) {
        let dx = xi - xbar;
        sxx += dx * dx;
        sxy += dx * (yi - ybar);
    }
    if sxx == 0.0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let slope = sxy / sxx;
    let intercept = ybar - slope * xbar;
    let slope_err = if n < 3 {
        f64::NAN
    } else {
        let rss: f64 = x
            .iter()
            .zip(y)
            .map(|(&xi, &yi)| (yi - intercept - slope * xi).powi(2))
            .sum();
        (rss / ((nf - 2.0) * sxx)).sqrt()
    };
    (slope, intercept, slope_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift64* (Vigna, ACM TOMS 42 (2016)) + Box-Muller; test-only.
    struct Normal {
        s: u64,
    }
    impl Normal {
        fn new(seed: u64) -> Self {
            Normal {
                s: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            }
        }
        fn u01(&mut self) -> f64 {
            self.s ^= self.s >> 12;
            self.s ^= self.s << 25;
            self.s ^= self.s >> 27;
            let r = self.s.wrapping_mul(0x2545_F491_4F6C_DD1D);
            ((r >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
        }
        fn next(&mut self) -> f64 {
            let (u1, u2) = (self.u01(), self.u01());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
    }

    fn ar1(seed: u64, phi: f64, n: usize, offset: f64) -> Vec<f64> {
        // Noise variance 1 - phi^2 makes sigma_x = 1; start in the stationary state.
        let mut g = Normal::new(seed);
        let a = (1.0 - phi * phi).sqrt();
        let mut x = g.next();
        (0..n)
            .map(|_| {
                let out = x + offset;
                x = phi * x + a * g.next();
                out
            })
            .collect()
    }

    #[test]
    fn iid_stderr() {
        // Several seeds: a single lucky seed would prove little.
        let n = 1 << 18;
        let want = 1.0 / (n as f64).sqrt();
        for seed in 1..=8 {
            let mut b = BlockAverager::new();
            let mut g = Normal::new(seed);
            for _ in 0..n {
                b.push(g.next());
            }
            let e = b.estimate();
            assert_eq!(b.count(), n as u64);
            assert!(b.converged());
            assert!(e.mean.abs() < 5.0 * want, "mean {}", e.mean);
            assert!((b.variance() - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt());
            assert!(
                (e.stderr / want - 1.0).abs() < 0.15,
                "seed {seed}: stderr {} want {want}",
                e.stderr
            );
            assert!(
                e.n_eff > 0.7 * n as f64 && e.n_eff <= n as f64,
                "n_eff {}",
                e.n_eff
            );
            assert!(b.stderr_max() >= e.stderr);
        }
    }

    #[test]
    fn ar1_stderr() {
        let (phi, n) = (0.9, 1 << 21);
        // Var(mean) -> sigma_x^2 (1+phi)/(1-phi) / N for AR(1); sigma_x = 1 here.
        let tau = (1.0 + phi) / (1.0 - phi);
        let want = (tau / n as f64).sqrt();
        for seed in 1..=4 {
            let mut b = BlockAverager::new();
            // Offset 1e3 exercises the cancellation-free accumulation.
            for x in ar1(seed, phi, n, 1e3) {
                b.push(x);
            }
            let e = b.estimate();
            assert!(b.converged());
            assert!(
                (e.stderr / want - 1.0).abs() < 0.25,
                "seed {seed}: stderr {} want {want}",
                e.stderr
            );
            let naive = (b.variance() / n as f64).sqrt();
            assert!(e.stderr > 3.0 * naive, "blocking must see the correlation");
            assert!(
                (e.n_eff * tau / n as f64 - 1.0).abs() < 0.5,
                "n_eff {}",
                e.n_eff
            );
            assert!((e.mean - 1e3).abs() < 5.0 * want);
        }
    }

    #[test]
    fn too_short_for_correlation_time() {
        // tau = 1999 >> what 4096 samples can resolve: no plateau, fall back to the max.
        let mut b = BlockAverager::new();
        ar1(6, 0.999, 4096, 0.0).iter().for_each(|&x| b.push(x));
        assert!(!b.converged());
        assert_eq!(b.stderr().to_bits(), b.stderr_max().to_bits());
    }

    #[test]
    fn small_samples() {
        let mut b = BlockAverager::new();
        assert!(b.mean().is_nan() && b.stderr().is_nan() && b.n_eff().is_nan());
        b.push(3.0);
        assert_eq!(b.mean(), 3.0);
        assert!(b.stderr().is_nan());
        for x in [1.0, 2.0, 4.0, 5.0] {
            b.push(x);
        }
        // Naive: s^2 = 2.5 over the samples 1..5, n = 5.
        assert!((b.stderr() - (2.5f64 / 5.0).sqrt()).abs() < 1e-15);
        assert!((b.n_eff() - 5.0).abs() < 1e-12);
        let mut c = BlockAverager::new();
        for _ in 0..100 {
            c.push(7.0);
        }
        assert_eq!(
            c.estimate(),
            Estimate {
                mean: 7.0,
                stderr: 0.0,
                n_eff: 100.0
            }
        );
    }

    #[test]
    fn levels_match_direct_blocking() {
        let data = ar1(3, 0.5, 1000, 0.0);
        let mut b = BlockAverager::new();
        data.iter().for_each(|&x| b.push(x));
        for (l, size, nb, se) in b.levels() {
            let means: Vec<f64> = data
                .chunks_exact(size as usize)
                .map(|c| c.iter().sum::<f64>() / size as f64)
                .collect();
            assert_eq!(means.len() as u64, nb, "level {l}");
            let m = means.iter().sum::<f64>() / nb as f64;
            let v = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (nb - 1) as f64;
            assert!(
                (se - (v / nb as f64).sqrt()).abs() < 1e-12 * se.max(1e-300),
                "level {l}"
            );
        }
    }

    #[test]
    fn state_round_trip_is_bit_exact() {
        let data = ar1(4, 0.8, 100_003, -2.5);
        let (first, rest) = data.split_at(54_321);
        let mut whole = BlockAverager::new();
        data.iter().for_each(|&x| whole.push(x));
        let mut a = BlockAverager::new();
        first.iter().for_each(|&x| a.push(x));
        let state = a.to_state();
        let mut b = BlockAverager::from_state(&state).unwrap();
        assert_eq!(b, a);
        assert_eq!(
            b.to_state().iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            state.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        rest.iter().for_each(|&x| b.push(x));
        assert_eq!(b, whole);
        let (eb, ew) = (b.estimate(), whole.estimate());
        assert_eq!(eb.mean.to_bits(), ew.mean.to_bits());
        assert_eq!(eb.stderr.to_bits(), ew.stderr.to_bits());
        assert_eq!(eb.n_eff.to_bits(), ew.n_eff.to_bits());
        assert_eq!(
            BlockAverager::from_state(&BlockAverager::new().to_state()).unwrap(),
            BlockAverager::new()
        );
    }

    #[test]
    fn from_state_refuses_what_to_state_cannot_write() {
        let mut a = BlockAverager::new();
        (0..10).for_each(|i| a.push(i as f64));
        let s = a.to_state();
        let refuse = |s: &[f64], words: &str| {
            let e = BlockAverager::from_state(s).unwrap_err();
            assert!(e.contains(words), "{e}");
        };
        refuse(&s[..s.len() - 1], "length");
        refuse(&s[..1], "bad tag");
        let mut t = s.clone();
        t[0] += 1.0;
        refuse(&t, "bad tag");
        let mut t = s.clone();
        t[2] = 2.5;
        refuse(&t, "count is 2.5");
        let mut t = s.clone();
        t[5] = 0.5;
        refuse(&t, "pending flag is 0.5");
        assert_eq!(BlockAverager::from_state(&s).unwrap(), a);
    }

    #[test]
    fn linear_fit_exact_and_noisy() {
        let x: Vec<f64> = (0..50).map(|i| 0.1 * i as f64).collect();
        let y: Vec<f64> = x.iter().map(|&t| 2.5 * t - 1.25).collect();
        let (m, c, se) = linear_fit(&x, &y);
        assert!(
            (m - 2.5).abs() < 1e-12 && (c + 1.25).abs() < 1e-12,
            "{m} {c}"
        );
        assert!(se < 1e-12);
        // Noisy: slope error from the fit should match the known noise level.
        let mut g = Normal::new(5);
        let x: Vec<f64> = (0..10_000).map(|i| i as f64 / 10_000.0).collect();
        let y: Vec<f64> = x.iter().map(|&t| -3.0 * t + 7.0 + 0.1 * g.next()).collect();
        let (m, c, se) = linear_fit(&x, &y);
        let sxx: f64 = x.iter().map(|t| (t - 0.49995).powi(2)).sum();
        let want = 0.1 / sxx.sqrt();
        assert!((se / want - 1.0).abs() < 0.05, "se {se} want {want}");
        assert!(
            (m + 3.0).abs() < 5.0 * want && (c - 7.0).abs() < 0.02,
            "{m} {c}"
        );
        assert!(linear_fit(&[1.0, 1.0], &[2.0, 3.0]).0.is_nan());
        assert!(linear_fit(&[1.0, 2.0], &[2.0, 3.0]).2.is_nan());
    }
}
