//! The particle record: every per-particle field and where it travels. Migration, ghosts,
//! checkpoints and snapshots pack and unpack through a [`Layout`] made from [`SCHEMA`], so a
//! new field (a wall flag, a bond partner) is declared here once.

use super::{Particles, NO_BODY};

/// One per-particle field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Id,
    Species,
    Body,
    X,
    V,
    /// The velocity predictor v~; ghosts get it by `forward`, not with their record.
    Vt,
    F,
    Image,
    /// Position at the last neighbour-list build, held by the engine (restarts rebuild from
    /// it, so the next rebuild step and the Lowe-Andersen order are the interrupted run's).
    XBuilt,
    /// The observers' per-particle payload (MSD origins), `extra_stride` words.
    Extra,
}

/// What a record is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Use {
    /// An owned particle moving to a neighbour rank (exchange).
    Migrate,
    /// A ghost copy sent at a rebuild (borders).
    Ghost,
    /// The state a restart continues from, bit for bit.
    Checkpoint,
    /// The H5MD particle snapshot.
    Snapshot,
}

/// A field's words and the records it is part of.
#[derive(Clone, Copy, Debug)]
pub struct FieldSpec {
    pub field: Field,
    /// The name in checkpoints (`/checkpoint/particles@fields`).
    pub name: &'static str,
    /// Words per particle; 0 stands for `extra_stride`.
    pub words: usize,
    pub migrates: bool,
    pub ghost: bool,
    pub checkpointed: bool,
    pub snapshotted: bool,
}

const fn spec(
    field: Field,
    name: &'static str,
    words: usize,
    [migrates, ghost, checkpointed, snapshotted]: [bool; 4],
) -> FieldSpec {
    FieldSpec {
        field,
        name,
        words,
        migrates,
        ghost,
        checkpointed,
        snapshotted,
    }
}

/// The schema, in record order (checkpoint format 2 has its words in this order). Flags:
/// migrates, ghost, checkpointed, snapshotted. Forces are recomputed after every exchange,
/// so they do not migrate; they are checkpointed because the integrator's first half of the
/// next step uses f(t).
pub const SCHEMA: [FieldSpec; 10] = [
    spec(Field::Id, "id", 1, [true, true, true, true]),
    spec(Field::Species, "species", 1, [true, true, true, true]),
    spec(Field::Body, "body", 1, [true, true, true, false]),
    spec(Field::X, "position", 3, [true, true, true, true]),
    spec(Field::V, "velocity", 3, [true, false, true, true]),
    spec(
        Field::Vt,
        "velocity_predictor",
        3,
        [true, false, false, false],
    ),
    spec(Field::F, "force", 3, [false, false, true, false]),
    spec(Field::Image, "image", 3, [true, false, true, true]),
    spec(
        Field::XBuilt,
        "position_at_build",
        3,
        [false, false, true, false],
    ),
    spec(
        Field::Extra,
        "observer_payload",
        0,
        [true, false, true, false],
    ),
];

impl FieldSpec {
    fn part_of(&self, usage: Use) -> bool {
        match usage {
            Use::Migrate => self.migrates,
            Use::Ghost => self.ghost,
            Use::Checkpoint => self.checkpointed,
            Use::Snapshot => self.snapshotted,
        }
    }
}

/// The word offsets of one record kind.
#[derive(Clone, Debug)]
pub struct Layout {
    /// (field, offset, words) in record order.
    fields: Vec<(Field, usize, usize)>,
    /// Offset of each field by `Field as usize` ([`ABSENT`] when the record lacks it).
    offsets: [usize; SCHEMA.len()],
    pub width: usize,
}

const ABSENT: usize = usize::MAX;

impl Layout {
    pub fn new(usage: Use, extra_stride: usize) -> Self {
        let mut fields = Vec::new();
        let mut offsets = [ABSENT; SCHEMA.len()];
        let mut width = 0;
        for s in SCHEMA.iter().filter(|s| s.part_of(usage)) {
            let words = if s.field == Field::Extra {
                extra_stride
            } else {
                s.words
            };
            if words > 0 {
                fields.push((s.field, width, words));
                offsets[s.field as usize] = width;
                width += words;
            }
        }
        Layout {
            fields,
            offsets,
            width,
        }
    }

    /// Names of the fields, in order (with their word counts), for file attributes.
    pub fn describe(&self) -> String {
        let name = |f: Field| SCHEMA.iter().find(|s| s.field == f).map_or("?", |s| s.name);
        let parts: Vec<String> = self
            .fields
            .iter()
            .map(|&(f, _, w)| format!("{}:{w}", name(f)))
            .collect();
        parts.join(" ")
    }

    /// First word of `field`, if the record has it.
    #[inline]
    pub fn offset(&self, field: Field) -> Option<usize> {
        let o = self.offsets[field as usize];
        (o != ABSENT).then_some(o)
    }

    /// A 3-vector field of `row` (zero when the record lacks it).
    pub fn vec3(&self, row: &[f64], field: Field) -> [f64; 3] {
        self.offset(field)
            .map_or([0.0; 3], |o| [row[o], row[o + 1], row[o + 2]])
    }

    /// A one-word integer field of `row`.
    pub fn word(&self, row: &[f64], field: Field) -> Option<f64> {
        self.offset(field).map(|o| row[o])
    }

    /// Appends particle `i`'s record. `x_built` is needed only by layouts with
    /// [`Field::XBuilt`]. Integers travel as exact small f64 values.
    pub fn pack(&self, p: &Particles, i: usize, x_built: Option<&[f64; 3]>, out: &mut Vec<f64>) {
        for &(f, _, w) in &self.fields {
            match f {
                Field::Id => out.push(p.id[i] as f64),
                Field::Species => out.push(p.species[i] as f64),
                Field::Body => out.push(p.body[i] as f64),
                Field::X => out.extend_from_slice(&p.x[i]),
                Field::V => out.extend_from_slice(&p.v[i]),
                Field::Vt => out.extend_from_slice(&p.vt[i]),
                Field::F => out.extend_from_slice(&p.f[i]),
                Field::Image => out.extend(p.image[i].iter().map(|&k| k as f64)),
                Field::XBuilt => {
                    out.extend_from_slice(x_built.expect("this record needs x at the build"))
                }
                Field::Extra => out.extend_from_slice(&p.extra[i * w..(i + 1) * w]),
            }
        }
    }

    /// Appends the records of particles `range` (no build positions: not for checkpoints).
    pub fn pack_range(&self, p: &Particles, range: (usize, usize), out: &mut Vec<f64>) {
        out.reserve(self.width * (range.1 - range.0));
        for i in range.0..range.1 {
            self.pack(p, i, None, out);
        }
    }

    /// Appends `row` as an owned particle. Fields the record lacks start as: body none,
    /// v~ = v (the next first half sets it), f = 0 (recomputed), image 0, payload none (stride 0).
    pub fn push_owned(&self, row: &[f64], p: &mut Particles) {
        debug_assert_eq!(row.len(), self.width);
        let v = self.vec3(row, Field::V);
        let vt = self
            .offset(Field::Vt)
            .map_or(v, |_| self.vec3(row, Field::Vt));
        let image = self.vec3(row, Field::Image);
        // A record without the payload comes from a run that had none (stride 0).
        let extra = self
            .offset(Field::Extra)
            .map_or(&[][..], |o| &row[o..o + p.extra_stride]);
        p.push_local(
            self.id(row),
            self.species(row),
            self.body(row),
            self.vec3(row, Field::X),
            v,
            vt,
            self.vec3(row, Field::F),
            [image[0] as i32, image[1] as i32, image[2] as i32],
            extra,
        );
    }

    /// Appends the records in `rows` as ghosts (after the owned particles): the ghost
    /// fields only.
    pub fn push_ghosts(&self, rows: &[f64], p: &mut Particles) {
        let n = rows.len() / self.width;
        p.id.reserve(n);
        p.species.reserve(n);
        p.body.reserve(n);
        p.x.reserve(n);
        p.vt.reserve(n);
        for row in rows.chunks_exact(self.width) {
            p.id.push(self.id(row));
            p.species.push(self.species(row));
            p.body.push(self.body(row));
            p.x.push(self.vec3(row, Field::X));
            p.vt.push([0.0; 3]);
        }
    }

    pub fn id(&self, row: &[f64]) -> u32 {
        self.word(row, Field::Id).map_or(0, |w| w as u32)
    }

    fn species(&self, row: &[f64]) -> u16 {
        self.word(row, Field::Species).map_or(0, |w| w as u16)
    }

    fn body(&self, row: &[f64]) -> u16 {
        self.word(row, Field::Body).map_or(NO_BODY, |w| w as u16)
    }
}

/// Rows reordered by particle id (the first word of every layout).
pub fn sort_by_id(rows: &[f64], width: usize) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..rows.len() / width).collect();
    idx.sort_by_key(|&i| rows[i * width] as u64);
    let mut out = Vec::with_capacity(rows.len());
    for i in idx {
        out.extend_from_slice(&rows[i * width..(i + 1) * width]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Particles {
        let mut p = Particles::with_capacity(2, 2);
        for i in 0..2u32 {
            let f = i as f64 + 0.5;
            p.push_local(
                7 + i,
                1,
                3,
                [f, 2.0 * f, 3.0 * f],
                [-f; 3],
                [f * 0.25; 3],
                [1e-3 * f; 3],
                [-1, 0, 2],
                &[f, -f],
            );
        }
        p
    }

    /// Each record keeps its fields through pack and unpack, bit for bit.
    #[test]
    fn records_round_trip() {
        let p = sample();
        for usage in [Use::Migrate, Use::Checkpoint] {
            let l = Layout::new(usage, p.extra_stride);
            let mut rows = Vec::new();
            for i in 0..2 {
                l.pack(&p, i, Some(&[9.0; 3]), &mut rows);
            }
            assert_eq!(rows.len(), 2 * l.width);
            let mut q = Particles::with_capacity(2, 2);
            for r in rows.chunks_exact(l.width) {
                l.push_owned(r, &mut q);
            }
            assert_eq!((&q.id, &q.species, &q.body), (&p.id, &p.species, &p.body));
            assert_eq!(
                (&q.x, &q.v, &q.image, &q.extra),
                (&p.x, &p.v, &p.image, &p.extra)
            );
            match usage {
                Use::Migrate => assert_eq!(q.vt, p.vt),
                _ => assert_eq!(q.f, p.f),
            }
        }
        let g = Layout::new(Use::Ghost, 2);
        let mut row = Vec::new();
        g.pack(&p, 1, None, &mut row);
        assert_eq!(row, vec![8.0, 1.0, 3.0, 1.5, 3.0, 4.5]);
    }

    /// The layouts the files and messages have always had: checkpoint format 2 and the
    /// snapshot's columns.
    #[test]
    fn layouts_keep_their_word_order() {
        let c = Layout::new(Use::Checkpoint, 4);
        assert_eq!(c.width, 22);
        assert_eq!(
            c.describe(),
            "id:1 species:1 body:1 position:3 velocity:3 force:3 image:3 position_at_build:3 observer_payload:4"
        );
        assert_eq!(c.offset(Field::XBuilt), Some(15));
        assert_eq!(Layout::new(Use::Migrate, 0).width, 15);
        assert_eq!(Layout::new(Use::Ghost, 4).width, 6);
        let s = Layout::new(Use::Snapshot, 4);
        assert_eq!(s.describe(), "id:1 species:1 position:3 velocity:3 image:3");
    }
}
