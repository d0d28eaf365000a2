//! Checkpoints: the full state needed to continue bit for bit — per particle id, species,
//! body, x, v, f (the integrator's f(t)), image counts, x at the last rebuild (the
//! Lowe-Andersen order comes from that build) and the MSD payload; the step; the observable
//! accumulators. Written by rank 0 to `<path>.tmp`, then renamed, so a crash
//! mid-write never leaves a half checkpoint under the real name.

use crate::output::h5::H5File;
use crate::particles::Particles;
use std::path::Path;

/// Words per particle before the extra payload.
pub const FIXED_WORDS: usize = 18;
const FORMAT: i64 = 2;

/// Appends this rank's owned particles as rows; `x_built[i]` is particle i's position at
/// the last rebuild.
pub fn pack_local(p: &Particles, x_built: &[[f64; 3]], out: &mut Vec<f64>) {
    assert_eq!(
        x_built.len(),
        p.n_local,
        "one build position per owned particle"
    );
    out.clear();
    let st = p.extra_stride;
    for (i, xb) in x_built.iter().enumerate() {
        out.push(p.id[i] as f64);
        out.push(p.species[i] as f64);
        out.push(p.body[i] as f64);
        out.extend_from_slice(&p.x[i]);
        out.extend_from_slice(&p.v[i]);
        out.extend_from_slice(&p.f[i]);
        out.extend(p.image[i].iter().map(|&k| k as f64));
        out.extend_from_slice(xb);
        out.extend_from_slice(&p.extra[i * st..(i + 1) * st]);
    }
}

/// Rows reordered by particle id (the first word).
pub fn sort_rows(rows: &[f64], width: usize) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..rows.len() / width).collect();
    idx.sort_by_key(|&i| rows[i * width] as u64);
    let mut out = Vec::with_capacity(rows.len());
    for i in idx {
        out.extend_from_slice(&rows[i * width..(i + 1) * width]);
    }
    out
}

pub struct Loaded {
    pub step: u64,
    pub wall_seconds: f64,
    pub width: usize,
    pub rows: Vec<f64>,
    pub observer: Vec<f64>,
    pub scene_toml: String,
}

#[allow(clippy::too_many_arguments)]
pub fn write(
    path: &Path,
    step: u64,
    wall_seconds: f64,
    n_ranks: usize,
    rows_sorted: &[f64],
    width: usize,
    observer: &[f64],
    scene_toml: &str,
) -> Result<(), String> {
    let tmp = path.with_extension("h5.tmp");
    {
        let f = H5File::create(&tmp)?;
        f.write_string("/checkpoint/scene_toml", scene_toml)?;
        f.write_f64(
            "/checkpoint/particles",
            rows_sorted,
            &[rows_sorted.len() / width, width],
        )?;
        f.write_f64("/checkpoint/observer", observer, &[observer.len()])?;
        f.set_attr_i64("/checkpoint", "step", step as i64)?;
        f.set_attr_i64("/checkpoint", "format", FORMAT)?;
        f.set_attr_i64("/checkpoint", "n_ranks", n_ranks as i64)?;
        f.set_attr_f64("/checkpoint", "wall_seconds", wall_seconds)?;
        f.flush()?;
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        format!(
            "cannot rename checkpoint '{}' to '{}': {e}",
            tmp.display(),
            path.display()
        )
    })
}

pub fn read(path: &Path) -> Result<Loaded, String> {
    let f = H5File::open_read(path)?;
    let bad = |what: &str| format!("'{}' is not a dpd-par checkpoint ({what})", path.display());
    if !f.exists("/checkpoint/particles") {
        return Err(bad("no /checkpoint/particles"));
    }
    let format = f.get_attr_i64("/checkpoint", "format").unwrap_or(0);
    if format != FORMAT {
        return Err(format!(
            "'{}': checkpoint format {format}, this dpd-par reads format {FORMAT} only (rerun from the start)",
            path.display()
        ));
    }
    let (rows, shape) = f.read_f64("/checkpoint/particles")?;
    if shape.len() != 2 || shape[1] < FIXED_WORDS {
        return Err(bad("particle table has the wrong shape"));
    }
    let (observer, _) = f.read_f64("/checkpoint/observer")?;
    let step = read_attr_i64(&f, "step").ok_or_else(|| bad("no step attribute"))?;
    let wall = read_attr_f64(&f, "wall_seconds").unwrap_or(0.0);
    Ok(Loaded {
        step: step as u64,
        wall_seconds: wall,
        width: shape[1],
        rows,
        observer,
        scene_toml: f.read_string("/checkpoint/scene_toml").unwrap_or_default(),
    })
}

fn read_attr_i64(f: &H5File, name: &str) -> Option<i64> {
    f.get_attr_i64("/checkpoint", name).ok()
}

fn read_attr_f64(f: &H5File, name: &str) -> Option<f64> {
    f.get_attr_f64("/checkpoint", name).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint reads back; one of another format (rows of another layout) is refused
    /// with a message that names the format.
    #[test]
    fn checkpoints_round_trip_and_other_formats_are_refused() {
        let dir = std::env::temp_dir().join(format!("dpd-par-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.h5");
        let rows: Vec<f64> = (0..2 * FIXED_WORDS).map(|k| k as f64).collect();
        write(&path, 7, 1.5, 2, &rows, FIXED_WORDS, &[0.25], "[run]").unwrap();
        let l = read(&path).unwrap();
        assert_eq!(
            (l.step, l.width, l.rows, l.observer),
            (7, FIXED_WORDS, rows, vec![0.25])
        );

        let old = dir.join("old.h5");
        {
            let f = H5File::create(&old).unwrap();
            f.write_f64("/checkpoint/particles", &[0.0; 15], &[1, 15])
                .unwrap();
            f.write_f64("/checkpoint/observer", &[0.0], &[1]).unwrap();
            f.set_attr_i64("/checkpoint", "step", 3).unwrap();
            f.set_attr_i64("/checkpoint", "format", 1).unwrap();
        }
        let e = read(&old).err().unwrap();
        assert!(e.contains("format 1") && e.contains("format 2"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
