//! The run's HDF5 file (rank 0 only). Layout:
//! - `/parameters/input_toml`, `/parameters/resolved_toml`; attributes with run facts;
//! - `/h5md` header and `/particles/all/{position,velocity,image,id,species}/{step,time,value}`
//!   (H5MD 1.1; rows sorted by particle id; the final state always), with
//!   `/particles/all/box/edges/{step,time,value}` beside them: H5MD allows a fixed `edges`
//!   dataset, but MDAnalysis's reader wants the time-dependent form;
//! - `/observables/<name>/{step,time,value}` time series;
//! - `/results/<name>`: scalar with attributes `stderr`, `n_eff`, `wall_seconds`, `plateau`;
//! - `/history/<name>/{step,time,value}`, value = [wall_seconds, sim_time, mean, stderr];
//! - `/profile/*`, `/rdf/*`, `/msd/*` when those observables are on.

pub mod h5;

use crate::stats::Estimate;
use h5::H5File;
use std::path::Path;

pub struct RunOutput {
    pub file: H5File,
    /// Orthorhombic box edges, written with every snapshot.
    edges: [f64; 3],
}

/// Particle state of the whole system on rank 0, sorted by id.
pub struct Snapshot {
    pub id: Vec<i64>,
    pub species: Vec<i64>,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub image: Vec<i64>,
}

impl RunOutput {
    /// A new file for a box of `edges`, periodic in every direction.
    pub fn create(
        path: &Path,
        input_toml: &str,
        resolved_toml: &str,
        edges: [f64; 3],
    ) -> Result<Self, String> {
        let file = H5File::create(path)?;
        h5::write_h5md_header(&file, "dpd-par", env!("CARGO_PKG_VERSION"))?;
        file.write_string("/parameters/input_toml", input_toml)?;
        file.write_string("/parameters/resolved_toml", resolved_toml)?;
        file.set_attr_i64("/particles/all/box", "dimension", 3)?;
        file.set_attr_str("/particles/all/box", "boundary", "periodic")?;
        file.flush()?;
        Ok(RunOutput { file, edges })
    }

    pub fn series(
        &self,
        name: &str,
        step: u64,
        time: f64,
        row: &[f64],
        shape: &[usize],
    ) -> Result<(), String> {
        self.file.append_row(
            &format!("/observables/{name}"),
            step as i64,
            time,
            row,
            shape,
        )
    }

    pub fn snapshot(&self, step: u64, time: f64, s: &Snapshot) -> Result<(), String> {
        let n = s.id.len();
        let (st, t) = (step as i64, time);
        self.file
            .append_row("/particles/all/box/edges", st, t, &self.edges, &[3])?;
        self.file
            .append_row("/particles/all/position", st, t, &s.x, &[n, 3])?;
        self.file
            .append_row("/particles/all/velocity", st, t, &s.v, &[n, 3])?;
        self.file
            .append_row_i64("/particles/all/image", st, t, &s.image, &[n, 3])?;
        self.file
            .append_row_i64("/particles/all/id", st, t, &s.id, &[n])?;
        self.file
            .append_row_i64("/particles/all/species", st, t, &s.species, &[n])?;
        Ok(())
    }

    /// A headline number; `plateau` says whether its error can be trusted (1) or is a lower
    /// bound (0).
    pub fn result(&self, name: &str, e: &Estimate, wall: f64, plateau: bool) -> Result<(), String> {
        let path = format!("/results/{name}");
        self.file.write_f64(&path, &[e.mean], &[])?;
        self.file.set_attr_f64(&path, "stderr", e.stderr)?;
        self.file.set_attr_f64(&path, "n_eff", e.n_eff)?;
        self.file.set_attr_f64(&path, "wall_seconds", wall)?;
        self.file.set_attr_i64(&path, "plateau", plateau as i64)
    }

    pub fn history(
        &self,
        name: &str,
        step: u64,
        time: f64,
        wall: f64,
        e: &Estimate,
    ) -> Result<(), String> {
        self.file.append_row(
            &format!("/history/{name}"),
            step as i64,
            time,
            &[wall, time, e.mean, e.stderr],
            &[4],
        )
    }

    pub fn flush(&self) -> Result<(), String> {
        self.file.flush()
    }
}
