//! Radial distribution function from gathered positions (rank 0):
//! g(r) = H(r) / (N n 4 pi r^2 dr / 2) for unordered pairs (physics.md), averaged over samples.

use crate::domain::SimBox;

pub struct Rdf {
    pub r_max: f64,
    pub bins: usize,
    pub hist: Vec<f64>,
    pub samples: u64,
    /// Sum over samples of N * n / 2 (the ideal-gas pair density per unit volume of shell).
    norm: f64,
}

impl Rdf {
    pub fn new(r_max: f64, bins: usize) -> Self {
        Rdf {
            r_max,
            bins,
            hist: vec![0.0; bins],
            samples: 0,
            norm: 0.0,
        }
    }

    /// `x` holds 3 coordinates per particle.
    pub fn sample(&mut self, x: &[f64], bx: &SimBox) {
        let n = x.len() / 3;
        let pos: Vec<[f64; 3]> = x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let r2max = self.r_max * self.r_max;
        let inv_dr = self.bins as f64 / self.r_max;
        let nc: Vec<usize> = (0..3)
            .map(|k| (bx.length[k] / self.r_max).floor() as usize)
            .collect();
        let add = |a: &[f64; 3], b: &[f64; 3], hist: &mut Vec<f64>| {
            let d = bx.min_image(a, b);
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if r2 < r2max {
                let bin = ((r2.sqrt() * inv_dr) as usize).min(self.bins - 1);
                hist[bin] += 1.0;
            }
        };
        if nc.iter().all(|&c| c >= 3) {
            let cell = |p: &[f64; 3]| -> [usize; 3] {
                let mut c = [0; 3];
                for k in 0..3 {
                    c[k] = ((p[k] / bx.length[k] * nc[k] as f64) as usize).min(nc[k] - 1);
                }
                c
            };
            let ncell = nc[0] * nc[1] * nc[2];
            let mut members: Vec<Vec<usize>> = vec![Vec::new(); ncell];
            let flat = |c: [usize; 3]| (c[0] * nc[1] + c[1]) * nc[2] + c[2];
            for (i, p) in pos.iter().enumerate() {
                members[flat(cell(p))].push(i);
            }
            for cx in 0..nc[0] {
                for cy in 0..nc[1] {
                    for cz in 0..nc[2] {
                        let a = flat([cx, cy, cz]);
                        for dx in -1i64..=1 {
                            for dy in -1i64..=1 {
                                for dz in -1i64..=1 {
                                    let b = flat([
                                        (cx as i64 + dx).rem_euclid(nc[0] as i64) as usize,
                                        (cy as i64 + dy).rem_euclid(nc[1] as i64) as usize,
                                        (cz as i64 + dz).rem_euclid(nc[2] as i64) as usize,
                                    ]);
                                    if b < a {
                                        continue;
                                    }
                                    for &i in &members[a] {
                                        for &j in &members[b] {
                                            if a == b && j <= i {
                                                continue;
                                            }
                                            add(&pos[i], &pos[j], &mut self.hist);
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        } else {
            for i in 0..n {
                for j in i + 1..n {
                    add(&pos[i], &pos[j], &mut self.hist);
                }
            }
        }
        self.samples += 1;
        self.norm += n as f64 * (n as f64 / bx.volume()) / 2.0;
    }

    /// (r at bin centres, g(r)).
    pub fn result(&self) -> (Vec<f64>, Vec<f64>) {
        let dr = self.r_max / self.bins as f64;
        let r: Vec<f64> = (0..self.bins).map(|b| (b as f64 + 0.5) * dr).collect();
        let g = (0..self.bins)
            .map(|b| {
                let (r0, r1) = (b as f64 * dr, (b + 1) as f64 * dr);
                let shell = 4.0 / 3.0 * std::f64::consts::PI * (r1.powi(3) - r0.powi(3));
                if self.norm > 0.0 {
                    self.hist[b] / (self.norm * shell)
                } else {
                    0.0
                }
            })
            .collect();
        (r, g)
    }

    pub fn to_state(&self) -> Vec<f64> {
        let mut s = vec![self.samples as f64, self.norm];
        s.extend_from_slice(&self.hist);
        s
    }

    pub fn restore(&mut self, s: &[f64]) -> Result<(), String> {
        if s.len() != 2 + self.bins {
            return Err("g(r) state in the checkpoint does not match observe.rdf".into());
        }
        self.samples = s[0] as u64;
        self.norm = s[1];
        self.hist.copy_from_slice(&s[2..]);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_gas_has_g_of_one() {
        let bx = SimBox::new([10.0; 3]);
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 10.0
        };
        let x: Vec<f64> = (0..3 * 3000).map(|_| next()).collect();
        let mut r = Rdf::new(3.0, 10);
        r.sample(&x, &bx);
        let (_, g) = r.result();
        for v in &g[3..] {
            assert!((v - 1.0).abs() < 0.05, "{g:?}");
        }
        // Cell search and all-pairs agree.
        let mut r2 = Rdf::new(3.0, 10);
        let small = SimBox::new([10.0; 3]);
        r2.r_max = 3.0;
        let x2: Vec<f64> = x[..300].to_vec();
        r2.sample(&x2, &small);
        let mut brute = vec![0.0; 10];
        for i in 0..100 {
            for j in i + 1..100 {
                let a = [x2[3 * i], x2[3 * i + 1], x2[3 * i + 2]];
                let b = [x2[3 * j], x2[3 * j + 1], x2[3 * j + 2]];
                let d = small.min_image(&a, &b);
                let rr = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if rr < 3.0 {
                    brute[(rr / 0.3) as usize] += 1.0;
                }
            }
        }
        assert_eq!(r2.hist, brute);
    }
}
