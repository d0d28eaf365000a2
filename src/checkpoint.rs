//! Checkpoints: the full state needed to continue bit for bit: per particle the checkpointed
//! fields of `particles::record` (named in `/checkpoint/particles@fields`), the step, the
//! observable accumulators. Written by rank 0 to `<path>.tmp`, then renamed, so a crash
//! mid-write never leaves a half checkpoint under the real name.

use crate::output::h5::H5File;
use crate::particles::record::{Layout, Use};
use crate::particles::Particles;
use std::path::Path;

const FORMAT: i64 = 2;

/// The checkpoint's particle rows for a payload of `extra_stride` words.
pub fn layout(extra_stride: usize) -> Layout {
    Layout::new(Use::Checkpoint, extra_stride)
}

/// Appends this rank's owned particles as checkpoint rows; `x_built[i]` is particle i's
/// position at the last rebuild.
pub fn pack_local(p: &Particles, x_built: &[[f64; 3]], out: &mut Vec<f64>) {
    assert_eq!(
        x_built.len(),
        p.n_local,
        "one build position per owned particle"
    );
    let l = layout(p.extra_stride);
    out.clear();
    for (i, xb) in x_built.iter().enumerate() {
        l.pack(p, i, Some(xb), out);
    }
}

pub struct Loaded {
    pub step: u64,
    pub wall_seconds: f64,
    pub width: usize,
    pub rows: Vec<f64>,
    pub observer: Vec<f64>,
    pub scene_toml: String,
    /// The wall controllers' state and integer sums (FBC, EBC), when the run had them.
    pub controllers: Option<(Vec<f64>, Vec<i64>)>,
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
    controllers: Option<(&[f64], &[i64])>,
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
        if let Some((values, sums)) = controllers {
            f.write_f64("/checkpoint/controllers/state", values, &[values.len()])?;
            f.write_i64("/checkpoint/controllers/sums", sums, &[sums.len()])?;
        }
        f.set_attr_i64("/checkpoint", "step", step as i64)?;
        f.set_attr_i64("/checkpoint", "format", FORMAT)?;
        let fields = layout(width.saturating_sub(layout(0).width)).describe();
        f.set_attr_str("/checkpoint/particles", "fields", &fields)?;
        f.set_attr_i64("/checkpoint", "n_ranks", n_ranks as i64)?;
        f.set_attr_f64("/checkpoint", "wall_seconds", wall_seconds)?;
        let sum = checksum(step, rows_sorted, observer, controllers, scene_toml);
        f.set_attr_i64("/checkpoint", "checksum", sum as i64)?;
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
    if shape.len() != 2 || shape[1] < layout(0).width {
        return Err(bad("particle table has the wrong shape"));
    }
    let (observer, _) = f.read_f64("/checkpoint/observer")?;
    let step = read_attr_i64(&f, "step").ok_or_else(|| bad("no step attribute"))?;
    let wall = read_attr_f64(&f, "wall_seconds").unwrap_or(0.0);
    let controllers = if f.exists("/checkpoint/controllers/state") {
        let (values, _) = f.read_f64("/checkpoint/controllers/state")?;
        let (sums, _) = f.read_i64("/checkpoint/controllers/sums")?;
        Some((values, sums))
    } else {
        None
    };
    let scene_toml = f.read_string("/checkpoint/scene_toml").unwrap_or_default();
    // Checkpoints written before the checksum existed have none and are taken as they are.
    if let Some(want) = read_attr_i64(&f, "checksum") {
        let c = controllers.as_ref().map(|(v, s)| (&v[..], &s[..]));
        if checksum(step as u64, &rows, &observer, c, &scene_toml) as i64 != want {
            return Err(format!(
                "'{}' is corrupt: its data does not match the checksum written with it",
                path.display()
            ));
        }
    }
    Ok(Loaded {
        step: step as u64,
        wall_seconds: wall,
        width: shape[1],
        rows,
        observer,
        scene_toml,
        controllers,
    })
}

/// FNV-1a (64 bits) over the step, every bit of the particle table, the observers' and the
/// controllers' state, and the scene: a flipped bit anywhere in them is caught on reading.
fn checksum(
    step: u64,
    rows: &[f64],
    observer: &[f64],
    controllers: Option<(&[f64], &[i64])>,
    scene: &str,
) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: [u8; 8]| {
        for b in bytes {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(step.to_le_bytes());
    let (values, sums) = controllers.unwrap_or((&[], &[]));
    for x in rows.iter().chain(observer).chain(values) {
        eat(x.to_bits().to_le_bytes());
    }
    sums.iter().for_each(|q| eat(q.to_le_bytes()));
    for chunk in scene.as_bytes().chunks(8) {
        let mut b = [0u8; 8];
        b[..chunk.len()].copy_from_slice(chunk);
        eat(b);
    }
    h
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
        let w = layout(0).width;
        let rows: Vec<f64> = (0..2 * w).map(|k| k as f64).collect();
        write(&path, 7, 1.5, 2, &rows, w, &[0.25], "[run]", None).unwrap();
        let l = read(&path).unwrap();
        assert_eq!(
            (l.step, l.width, l.rows, l.observer),
            (7, w, rows, vec![0.25])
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
