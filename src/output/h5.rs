//! Thin HDF5 output layer (H5MD-flavoured) on top of the `hdf5` crate.
//!
//! Every error is a `String` naming the file and the object involved, so the
//! caller can print it as-is. Paths are absolute HDF5 paths ("/a/b/c"); a path
//! without a leading '/' is taken relative to the root all the same.

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;

use hdf5::types::{TypeDescriptor, VarLenAscii, VarLenUnicode};
use hdf5::{Dataset, File, Group, H5Type, Hyperslab, Location, LocationType, SliceOrIndex};

/// Rows per chunk for `step`/`time` and for small `value` rows.
const MAX_ROWS_PER_CHUNK: usize = 1024;
/// Aim for chunks of about this many bytes when rows are small.
const TARGET_CHUNK_BYTES: usize = 64 * 1024;
/// Rows bigger than this are split along their first axis so a chunk stays
/// below roughly this size (keeps partial reads, e.g. one particle, cheap).
const MAX_CHUNK_BYTES: usize = 1 << 20;

/// Which element type a time series' `value` holds; mixing is refused.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kind {
    F64,
    I64,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::F64 => "f64",
            Kind::I64 => "i64",
        }
    }
}

/// Open handles of one time-series group, kept so that appending is cheap.
struct Series {
    step: Dataset,
    time: Dataset,
    value: Dataset,
    rows: usize,
    row_shape: Vec<usize>,
    kind: Kind,
}

/// An HDF5 file opened for output (or read-only for restart/tests).
pub struct H5File {
    // Declared before `file` so the cached dataset handles are closed first.
    series: RefCell<HashMap<String, Series>>,
    file: File,
    path: String,
}

/// Either kind of object that can carry attributes.
enum Obj {
    Group(Group),
    Dataset(Dataset),
}

impl Obj {
    fn loc(&self) -> &Location {
        match self {
            Obj::Group(g) => g,
            Obj::Dataset(d) => d,
        }
    }
}

/// Split "/a//b/c/" into ["a", "b", "c"]; "" and "/" are the root (no parts).
fn components(path: &str) -> Vec<&str> {
    path.split('/').filter(|s| !s.is_empty()).collect()
}

/// Canonical absolute form, used both for HDF5 calls and as cache key.
fn normalize(path: &str) -> String {
    let parts = components(path);
    if parts.is_empty() {
        "/".to_string()
    } else {
        format!("/{}", parts.join("/"))
    }
}

/// (parent, leaf) of a non-root path.
fn split_leaf(path: &str) -> Option<(String, String)> {
    let mut parts = components(path);
    let leaf = parts.pop()?.to_string();
    Some((format!("/{}", parts.join("/")), leaf))
}

fn check_shape(len: usize, shape: &[usize]) -> Result<(), String> {
    let n: usize = shape.iter().product();
    if n != len {
        return Err(format!(
            "data has {len} elements but shape {shape:?} needs {n}"
        ));
    }
    Ok(())
}

/// Chunk shape for a `value` dataset of rows shaped `row_shape`.
fn value_chunk(row_shape: &[usize], elem_bytes: usize) -> Vec<usize> {
    let row_elems: usize = row_shape.iter().product();
    let row_bytes = row_elems * elem_bytes;
    let rows = (TARGET_CHUNK_BYTES / row_bytes.max(1)).clamp(1, MAX_ROWS_PER_CHUNK);
    let mut chunk = Vec::with_capacity(row_shape.len() + 1);
    chunk.push(rows);
    chunk.extend_from_slice(row_shape);
    if row_bytes > MAX_CHUNK_BYTES {
        // One row per chunk, and cut the row's first axis so a chunk stays ~1 MiB.
        let inner_bytes = row_bytes / row_shape[0];
        chunk[1] = (MAX_CHUNK_BYTES / inner_bytes.max(1)).clamp(1, row_shape[0]);
    }
    chunk
}

/// Widest last-axis band written in one call; wider rows go in several bands.
const MAX_BAND: usize = 16;

/// Write row `n` of a dataset shaped [rows, row_shape...].
///
/// The `hdf5` crate only accepts ndarray views, and without depending on
/// ndarray ourselves we can build just 1-D views (from `&[T]`) and 2-D views
/// (from `&[[T; W]]`, W known at compile time). So rank-0/1 rows are written
/// whole, and higher ranks as 2-D [row_shape[0], band] pieces: a single
/// zero-copy write for the usual [N, 3] case, gathered copies otherwise
/// (middle axes indexed one at a time, last axes wider than 16 in bands).
fn write_row<T: H5Type + Copy>(
    ds: &Dataset,
    n: usize,
    row: &[T],
    row_shape: &[usize],
) -> hdf5::Result<()> {
    match row_shape.len() {
        0 => ds.write_slice(row, n..n + 1),
        1 => ds.write_slice(
            row,
            Hyperslab::from(vec![SliceOrIndex::Index(n), SliceOrIndex::from(..)]),
        ),
        k => {
            let a = row_shape[0];
            let w = row_shape[k - 1];
            let mid = &row_shape[1..k - 1];
            let n_mid: usize = mid.iter().product();
            let mut buf = Vec::new();
            for m in 0..n_mid {
                let mut sel = Vec::with_capacity(k + 1);
                sel.push(SliceOrIndex::Index(n));
                sel.push(SliceOrIndex::from(..));
                sel.extend(unravel(m, mid).into_iter().map(SliceOrIndex::Index));
                for c0 in (0..w).step_by(MAX_BAND) {
                    let wb = MAX_BAND.min(w - c0);
                    let block: &[T] = if n_mid == 1 && wb == w {
                        row
                    } else {
                        buf.clear();
                        for i in 0..a {
                            let start = (i * n_mid + m) * w + c0;
                            buf.extend_from_slice(&row[start..start + wb]);
                        }
                        &buf
                    };
                    let mut s = sel.clone();
                    s.push(SliceOrIndex::from(c0..c0 + wb));
                    write_2d(ds, s, block, wb)?;
                }
            }
            Ok(())
        }
    }
}

/// Multi-index of flat index `i` in a C-ordered array of shape `shape`.
fn unravel(mut i: usize, shape: &[usize]) -> Vec<usize> {
    let mut idx = vec![0; shape.len()];
    for (slot, &d) in idx.iter_mut().zip(shape).rev() {
        *slot = i % d;
        i /= d;
    }
    idx
}

/// Write a C-ordered [len / w, w] block (1 <= w <= MAX_BAND) to a 2-D selection.
fn write_2d<T: H5Type>(
    ds: &Dataset,
    sel: Vec<SliceOrIndex>,
    block: &[T],
    w: usize,
) -> hdf5::Result<()> {
    macro_rules! by_width {
        ($($w:literal)*) => {
            match w {
                // T is pinned so `&[[T; W]]` means a 2-D view of T, not a
                // 1-D view of `[T; W]` array elements.
                $($w => ds.write_slice::<_, T, _, _>(
                    block.as_chunks::<$w>().0,
                    Hyperslab::from(sel),
                ),)*
                _ => unreachable!("band width {w} outside 1..={MAX_BAND}"),
            }
        };
    }
    by_width!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
}

impl H5File {
    /// Create (or truncate) `path`; fails with "cannot create output file '<path>': <reason>".
    pub fn create(path: &Path) -> Result<Self, String> {
        let file = File::create(path)
            .map_err(|e| format!("cannot create output file '{}': {e}", path.display()))?;
        Ok(Self::wrap(file, path))
    }

    /// Open an existing file read-only (restart, tests).
    pub fn open_read(path: &Path) -> Result<Self, String> {
        let file = File::open(path).map_err(|e| {
            format!(
                "cannot open HDF5 file '{}' for reading: {e}",
                path.display()
            )
        })?;
        Ok(Self::wrap(file, path))
    }

    fn wrap(file: File, path: &Path) -> Self {
        H5File {
            series: RefCell::new(HashMap::new()),
            file,
            path: path.display().to_string(),
        }
    }

    /// H5Fflush, so a run killed afterwards leaves a readable file.
    pub fn flush(&self) -> Result<(), String> {
        self.file
            .flush()
            .map_err(|e| format!("cannot flush '{}': {e}", self.path))
    }

    /// `"<file>: <what> '<obj>': <err>"`, the shape of every error from here.
    fn err(&self, what: &str, obj: &str, e: impl std::fmt::Display) -> String {
        format!("{}: {what} '{obj}': {e}", self.path)
    }

    /// Refuse writes up front: HDF5's own error for a read-only file is vague.
    fn writable(&self, obj: &str) -> Result<(), String> {
        if self.file.is_read_only() {
            return Err(self.err("cannot modify", obj, "file is open read-only"));
        }
        Ok(())
    }

    /// True if every component of `path` exists (the root always does).
    pub fn exists(&self, path: &str) -> bool {
        let mut cur = String::new();
        for part in components(path) {
            cur.push('/');
            cur.push_str(part);
            // Checked level by level: H5Lexists fails on a missing intermediate.
            if !self.file.link_exists(&cur) {
                return false;
            }
        }
        true
    }

    /// Open the group at `path`, creating it and any missing parents.
    fn ensure_group(&self, path: &str) -> Result<Group, String> {
        let mut group = self
            .file
            .group("/")
            .map_err(|e| self.err("cannot open group", "/", e))?;
        let mut cur = String::new();
        for part in components(path) {
            cur.push('/');
            cur.push_str(part);
            group = if group.link_exists(part) {
                group
                    .group(part)
                    .map_err(|e| self.err("not a group", &cur, e))?
            } else {
                self.writable(&cur)?;
                group
                    .create_group(part)
                    .map_err(|e| self.err("cannot create group", &cur, e))?
            };
        }
        Ok(group)
    }

    /// Parent group of a dataset path (created if needed) and the dataset's
    /// name, after removing any old dataset there so it can be rewritten.
    fn prepare_dataset(&self, path: &str) -> Result<(Group, String), String> {
        let (parent, leaf) =
            split_leaf(path).ok_or_else(|| self.err("invalid dataset path", path, "empty path"))?;
        self.writable(path)?;
        let group = self.ensure_group(&parent)?;
        if group.link_exists(&leaf) {
            let full = normalize(path);
            match self.file.loc_type_by_name(&full) {
                Ok(LocationType::Dataset) => {}
                _ => return Err(self.err("cannot overwrite non-dataset", &full, "object exists")),
            }
            // Cached series handles under this path would point at the old object.
            self.series
                .borrow_mut()
                .retain(|k, _| !(full == *k || full.starts_with(&format!("{k}/"))));
            group
                .unlink(&leaf)
                .map_err(|e| self.err("cannot replace dataset", &full, e))?;
        }
        Ok((group, leaf))
    }

    /// A scalar string dataset (variable-length UTF-8), creating parent groups, e.g. "/parameters/input_toml".
    pub fn write_string(&self, path: &str, text: &str) -> Result<(), String> {
        let value: VarLenUnicode = text
            .parse()
            .map_err(|e| self.err("cannot store string in", path, e))?;
        let (group, leaf) = self.prepare_dataset(path)?;
        let ds = group
            .new_dataset::<VarLenUnicode>()
            .create(leaf.as_str())
            .map_err(|e| self.err("cannot create dataset", path, e))?;
        ds.write_scalar(&value)
            .map_err(|e| self.err("cannot write dataset", path, e))
    }

    /// Read a scalar string dataset written by `write_string` (or any
    /// variable-length ASCII/UTF-8 scalar).
    pub fn read_string(&self, path: &str) -> Result<String, String> {
        let ds = self.open_dataset(path)?;
        match ds.read_scalar::<VarLenUnicode>() {
            Ok(s) => Ok(s.as_str().to_string()),
            Err(e) => match ds.read_scalar::<VarLenAscii>() {
                Ok(s) => Ok(s.as_str().to_string()),
                Err(_) => Err(self.err("cannot read string dataset", path, e)),
            },
        }
    }

    fn open_dataset(&self, path: &str) -> Result<Dataset, String> {
        let full = normalize(path);
        if !self.exists(&full) {
            return Err(self.err("no dataset", &full, "not found"));
        }
        self.file
            .dataset(&full)
            .map_err(|e| self.err("cannot open dataset", &full, e))
    }

    /// The object at `obj_path`; missing objects are created as groups.
    fn object(&self, obj_path: &str) -> Result<Obj, String> {
        let full = normalize(obj_path);
        if !self.exists(&full) {
            return self.ensure_group(&full).map(Obj::Group);
        }
        match self.file.loc_type_by_name(&full) {
            Ok(LocationType::Dataset) => self
                .file
                .dataset(&full)
                .map(Obj::Dataset)
                .map_err(|e| self.err("cannot open dataset", &full, e)),
            _ => self
                .file
                .group(&full)
                .map(Obj::Group)
                .map_err(|e| self.err("cannot open group", &full, e)),
        }
    }

    /// Open `obj_path` and drop an existing attribute `name` so it can be
    /// recreated with possibly another type/shape.
    fn attr_target(&self, obj_path: &str, name: &str) -> Result<Obj, String> {
        self.writable(&format!("{obj_path}@{name}"))?;
        let obj = self.object(obj_path)?;
        let loc = obj.loc();
        let names = loc
            .attr_names()
            .map_err(|e| self.err("cannot list attributes of", obj_path, e))?;
        if names.iter().any(|n| n == name) {
            loc.delete_attr(name).map_err(|e| {
                self.err("cannot replace attribute", &format!("{obj_path}@{name}"), e)
            })?;
        }
        Ok(obj)
    }

    fn set_attr_scalar<T: H5Type>(&self, obj_path: &str, name: &str, v: &T) -> Result<(), String> {
        let obj = self.attr_target(obj_path, name)?;
        let what = format!("{}@{name}", normalize(obj_path));
        let attr = obj
            .loc()
            .new_attr::<T>()
            .create(name)
            .map_err(|e| self.err("cannot create attribute", &what, e))?;
        attr.write_scalar(v)
            .map_err(|e| self.err("cannot write attribute", &what, e))
    }

    /// 1-D array attribute (e.g. H5MD's `version = [1, 1]`).
    fn set_attr_array<T: H5Type>(&self, obj_path: &str, name: &str, v: &[T]) -> Result<(), String> {
        let obj = self.attr_target(obj_path, name)?;
        let what = format!("{}@{name}", normalize(obj_path));
        let attr = obj
            .loc()
            .new_attr::<T>()
            .shape(v.len())
            .create(name)
            .map_err(|e| self.err("cannot create attribute", &what, e))?;
        attr.write_raw(v)
            .map_err(|e| self.err("cannot write attribute", &what, e))
    }

    /// f64 scalar attribute on a group/dataset (missing objects become groups).
    pub fn set_attr_f64(&self, obj_path: &str, name: &str, v: f64) -> Result<(), String> {
        self.set_attr_scalar(obj_path, name, &v)
    }

    /// i64 scalar attribute on a group/dataset (missing objects become groups).
    pub fn set_attr_i64(&self, obj_path: &str, name: &str, v: i64) -> Result<(), String> {
        self.set_attr_scalar(obj_path, name, &v)
    }

    /// Variable-length UTF-8 string attribute (missing objects become groups).
    pub fn set_attr_str(&self, obj_path: &str, name: &str, v: &str) -> Result<(), String> {
        let s: VarLenUnicode = v.parse().map_err(|e| {
            self.err(
                "cannot store string in attribute",
                &format!("{obj_path}@{name}"),
                e,
            )
        })?;
        self.set_attr_scalar(obj_path, name, &s)
    }

    /// Read back a scalar attribute of any HDF5-convertible type.
    fn get_attr<T: H5Type>(
        &self,
        obj_path: &str,
        name: &str,
        integer_only: bool,
    ) -> Result<T, String> {
        let what = format!("{}@{name}", normalize(obj_path));
        if !self.exists(obj_path) {
            return Err(self.err("no object for attribute", &what, "not found"));
        }
        let obj = self.object(obj_path)?;
        let attr = obj
            .loc()
            .attr(name)
            .map_err(|e| self.err("no attribute", &what, e))?;
        if integer_only {
            self.ensure_integer(attr.dtype(), &what)?;
        }
        attr.read_scalar::<T>()
            .map_err(|e| self.err("cannot read attribute", &what, e))
    }

    /// Scalar f64 attribute (ints are converted), e.g. for restart.
    pub fn get_attr_f64(&self, obj_path: &str, name: &str) -> Result<f64, String> {
        self.get_attr(obj_path, name, false)
    }

    /// Scalar i64 attribute (a float attribute is refused, not truncated).
    pub fn get_attr_i64(&self, obj_path: &str, name: &str) -> Result<i64, String> {
        self.get_attr(obj_path, name, true)
    }

    /// Scalar string attribute.
    pub fn get_attr_str(&self, obj_path: &str, name: &str) -> Result<String, String> {
        self.get_attr::<VarLenUnicode>(obj_path, name, false)
            .map(|s| s.as_str().to_string())
    }

    fn write_array<T: H5Type>(
        &self,
        path: &str,
        data: &[T],
        shape: &[usize],
    ) -> Result<(), String> {
        check_shape(data.len(), shape).map_err(|e| self.err("cannot write dataset", path, e))?;
        let (group, leaf) = self.prepare_dataset(path)?;
        let builder = group.new_dataset::<T>();
        let ds = if shape.is_empty() {
            builder.create(leaf.as_str())
        } else {
            builder.shape(shape).create(leaf.as_str())
        }
        .map_err(|e| self.err("cannot create dataset", path, e))?;
        if data.is_empty() {
            return Ok(());
        }
        ds.write_raw(data)
            .map_err(|e| self.err("cannot write dataset", path, e))
    }

    fn read_array<T: H5Type>(
        &self,
        path: &str,
        integer_only: bool,
    ) -> Result<(Vec<T>, Vec<usize>), String> {
        let ds = self.open_dataset(path)?;
        if integer_only {
            self.ensure_integer(ds.dtype(), path)?;
        }
        let shape = ds.shape();
        if shape.iter().product::<usize>() == 0 && !shape.is_empty() {
            return Ok((Vec::new(), shape));
        }
        let data = ds
            .read_raw::<T>()
            .map_err(|e| self.err("cannot read dataset", path, e))?;
        Ok((data, shape))
    }

    /// HDF5 would silently truncate floats read as ints; for restart data
    /// that hides bugs, so integer reads insist on an integer type.
    fn ensure_integer(&self, dtype: hdf5::Result<hdf5::Datatype>, obj: &str) -> Result<(), String> {
        let desc = dtype
            .and_then(|t| t.to_descriptor())
            .map_err(|e| self.err("cannot read type of", obj, e))?;
        match desc {
            TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => Ok(()),
            other => Err(self.err("not integer-typed", obj, format!("stored as {other:?}"))),
        }
    }

    /// Whole dataset of f64 with the given shape ([] = scalar); replaces an existing one.
    pub fn write_f64(&self, path: &str, data: &[f64], shape: &[usize]) -> Result<(), String> {
        self.write_array(path, data, shape)
    }

    /// Whole dataset of i64 with the given shape ([] = scalar); replaces an existing one.
    pub fn write_i64(&self, path: &str, data: &[i64], shape: &[usize]) -> Result<(), String> {
        self.write_array(path, data, shape)
    }

    /// Whole dataset of u64 with the given shape ([] = scalar); replaces an existing one.
    pub fn write_u64(&self, path: &str, data: &[u64], shape: &[usize]) -> Result<(), String> {
        self.write_array(path, data, shape)
    }

    /// Data (C order) and shape of a dataset, converting numeric types if needed.
    pub fn read_f64(&self, path: &str) -> Result<(Vec<f64>, Vec<usize>), String> {
        self.read_array(path, false)
    }

    /// Data (C order) and shape of an integer dataset (float datasets are refused).
    pub fn read_i64(&self, path: &str) -> Result<(Vec<i64>, Vec<usize>), String> {
        self.read_array(path, true)
    }

    /// Data (C order) and shape of an integer dataset (float datasets are refused).
    pub fn read_u64(&self, path: &str) -> Result<(Vec<u64>, Vec<usize>), String> {
        self.read_array(path, true)
    }

    /// Time series in H5MD style: group `path` gets extendable (chunked, unlimited first dim) datasets
    /// `step` (i64), `time` (f64), `value` (f64, shape [n, width...]). Each call appends one row.
    /// `row_shape` is the per-row shape ([] for scalar, [3] for a vector, [N,3] for particle data).
    pub fn append_row(
        &self,
        path: &str,
        step: i64,
        time: f64,
        row: &[f64],
        row_shape: &[usize],
    ) -> Result<(), String> {
        self.append::<f64>(path, step, time, row, row_shape, Kind::F64)
    }

    /// Same as `append_row`, for integer-valued rows (particle ids, species).
    pub fn append_row_i64(
        &self,
        path: &str,
        step: i64,
        time: f64,
        row: &[i64],
        row_shape: &[usize],
    ) -> Result<(), String> {
        self.append::<i64>(path, step, time, row, row_shape, Kind::I64)
    }

    fn append<T: H5Type + Copy>(
        &self,
        path: &str,
        step: i64,
        time: f64,
        row: &[T],
        row_shape: &[usize],
        kind: Kind,
    ) -> Result<(), String> {
        let key = normalize(path);
        check_shape(row.len(), row_shape).map_err(|e| self.err("cannot append to", &key, e))?;
        let mut cache = self.series.borrow_mut();
        if !cache.contains_key(&key) {
            self.writable(&key)?;
            let s = self.open_or_create_series::<T>(&key, row_shape, kind)?;
            cache.insert(key.clone(), s);
        }
        let s = cache.get_mut(&key).expect("just inserted");
        if s.kind != kind || s.row_shape != row_shape {
            return Err(self.err(
                "row does not match time series",
                &key,
                format!(
                    "got {} row of shape {:?}, series holds {} rows of shape {:?}",
                    kind.name(),
                    row_shape,
                    s.kind.name(),
                    s.row_shape
                ),
            ));
        }
        let n = s.rows;
        let mut vshape = Vec::with_capacity(row_shape.len() + 1);
        vshape.push(n + 1);
        vshape.extend_from_slice(row_shape);
        let res = (|| -> hdf5::Result<()> {
            s.step.resize(n + 1)?;
            s.time.resize(n + 1)?;
            s.value.resize(vshape.as_slice())?;
            s.step.write_slice(&[step][..], n..n + 1)?;
            s.time.write_slice(&[time][..], n..n + 1)?;
            write_row(&s.value, n, row, row_shape)
        })();
        match res {
            Ok(()) => {
                s.rows = n + 1;
                Ok(())
            }
            Err(e) => {
                // Handles may now disagree on length; reopen from the file next time.
                cache.remove(&key);
                Err(self.err("cannot append row to", &key, e))
            }
        }
    }

    /// Open a series group already in the file, or create its three datasets.
    fn open_or_create_series<T: H5Type>(
        &self,
        key: &str,
        row_shape: &[usize],
        kind: Kind,
    ) -> Result<Series, String> {
        if row_shape.contains(&0) {
            return Err(self.err(
                "cannot create time series",
                key,
                format!("row shape {row_shape:?} has a zero axis"),
            ));
        }
        if self.exists(&format!("{key}/value")) {
            let open = |name: &str| {
                let p = format!("{key}/{name}");
                self.file
                    .dataset(&p)
                    .map_err(|e| self.err("cannot open dataset", &p, e))
            };
            let (step, time, value) = (open("step")?, open("time")?, open("value")?);
            let vshape = value.shape();
            let rows = *vshape.first().unwrap_or(&0);
            if step.shape() != [rows] || time.shape() != [rows] {
                return Err(self.err(
                    "inconsistent time series",
                    key,
                    "step/time/value lengths differ",
                ));
            }
            let is_float = value.dtype().is_ok_and(|t| t.is::<f64>() || t.is::<f32>());
            let file_kind = if is_float { Kind::F64 } else { Kind::I64 };
            return Ok(Series {
                step,
                time,
                value,
                rows,
                row_shape: vshape[1..].to_vec(),
                kind: file_kind,
            });
        }
        let group = self.ensure_group(key)?;
        let mk = |name: &str| format!("{key}/{name}");
        let step = group
            .new_dataset::<i64>()
            .chunk(MAX_ROWS_PER_CHUNK)
            .shape(0..)
            .create("step")
            .map_err(|e| self.err("cannot create dataset", &mk("step"), e))?;
        let time = group
            .new_dataset::<f64>()
            .chunk(MAX_ROWS_PER_CHUNK)
            .shape(0..)
            .create("time")
            .map_err(|e| self.err("cannot create dataset", &mk("time"), e))?;
        let mut extents: Vec<hdf5::Extent> = vec![hdf5::Extent::resizable(0)];
        extents.extend(row_shape.iter().map(|&d| hdf5::Extent::fixed(d)));
        let value = group
            .new_dataset::<T>()
            .chunk(value_chunk(row_shape, std::mem::size_of::<T>()))
            .shape(extents)
            .create("value")
            .map_err(|e| self.err("cannot create dataset", &mk("value"), e))?;
        Ok(Series {
            step,
            time,
            value,
            rows: 0,
            row_shape: row_shape.to_vec(),
            kind,
        })
    }
}

/// Write the H5MD 1.1 `/h5md` group: `version = [1, 1]`, `author/name`, `creator/{name,version}`.
pub fn write_h5md_header(f: &H5File, program: &str, version: &str) -> Result<(), String> {
    f.set_attr_array::<i32>("/h5md", "version", &[1, 1])?;
    // H5MD wants a person here; the login name is the best we know.
    let author = std::env::var("USER")
        .or_else(|_| std::env::var("LOGNAME"))
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_string());
    f.set_attr_str("/h5md/author", "name", &author)?;
    f.set_attr_str("/h5md/creator", "name", program)?;
    f.set_attr_str("/h5md/creator", "version", version)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// Unique temp file per test (tests run in parallel threads).
    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("dpd_h5_{}_{name}.h5", std::process::id()))
    }

    /// HDF5 opens files without O_CLOEXEC, so a child spawned by the crash
    /// test would inherit (and keep flock-locked) files other tests have
    /// open. Normal tests share this lock; the spawning test takes it alone.
    static FORK_LOCK: std::sync::RwLock<()> = std::sync::RwLock::new(());

    fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
        FORK_LOCK.read().unwrap_or_else(|e| e.into_inner())
    }

    #[test]
    fn strings_roundtrip_and_overwrite() {
        let _g = shared();
        let p = tmp("strings");
        let f = H5File::create(&p).unwrap();
        let toml = "[box]\nl = [10.0, 10.0, 10.0]\n# ünïcødé ✓\n";
        f.write_string("/parameters/input_toml", toml).unwrap();
        assert_eq!(f.read_string("/parameters/input_toml").unwrap(), toml);
        f.write_string("/parameters/input_toml", "").unwrap();
        assert_eq!(f.read_string("/parameters/input_toml").unwrap(), "");
        assert!(f.exists("/parameters"));
        assert!(f.exists("/parameters/input_toml"));
        assert!(!f.exists("/parameters/nope"));
        assert!(!f.exists("/nope/deeper/still"));
        let e = f.read_string("/parameters/missing").unwrap_err();
        assert!(e.contains("/parameters/missing"), "{e}");
        drop(f);
        let r = H5File::open_read(&p).unwrap();
        assert_eq!(r.read_string("parameters/input_toml").unwrap(), "");
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn attributes_roundtrip() {
        let _g = shared();
        let p = tmp("attrs");
        let f = H5File::create(&p).unwrap();
        f.set_attr_f64("/observables", "dt", 0.01).unwrap();
        f.set_attr_i64("/observables", "seed", -42).unwrap();
        f.set_attr_str("/observables", "unit", "kT").unwrap();
        // Overwrite with another type.
        f.set_attr_f64("/observables", "seed", 1.5).unwrap();
        f.set_attr_i64("/observables", "n", 7).unwrap();
        f.write_f64("/data/x", &[1.0, 2.0], &[2]).unwrap();
        f.set_attr_str("/data/x", "unit", "sigma").unwrap();
        drop(f);
        let r = H5File::open_read(&p).unwrap();
        assert_eq!(r.get_attr_f64("/observables", "dt").unwrap(), 0.01);
        assert_eq!(r.get_attr_f64("/observables", "seed").unwrap(), 1.5);
        assert!(r
            .get_attr_i64("/observables", "seed")
            .unwrap_err()
            .contains("@seed"));
        assert_eq!(r.get_attr_i64("/observables", "n").unwrap(), 7);
        assert_eq!(r.get_attr_f64("/observables", "n").unwrap(), 7.0);
        assert_eq!(r.get_attr_str("/observables", "unit").unwrap(), "kT");
        assert_eq!(r.get_attr_str("/data/x", "unit").unwrap(), "sigma");
        let e = r.get_attr_f64("/observables", "missing").unwrap_err();
        assert!(e.contains("/observables@missing"), "{e}");
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn arrays_roundtrip() {
        let _g = shared();
        let p = tmp("arrays");
        let f = H5File::create(&p).unwrap();
        let a: Vec<f64> = (0..12).map(|i| i as f64 * 0.5).collect();
        f.write_f64("/restart/pos", &a, &[4, 3]).unwrap();
        f.write_i64("/restart/ids", &[-1, 0, 7], &[3]).unwrap();
        f.write_u64("/restart/rng", &[u64::MAX, 1], &[2]).unwrap();
        f.write_f64("/restart/scalar", &[3.25], &[]).unwrap();
        f.write_f64("/restart/empty", &[], &[0]).unwrap();
        // Overwrite with a different shape.
        f.write_f64("/restart/pos", &a[..6], &[2, 3]).unwrap();
        assert!(f
            .write_f64("/restart/bad", &a, &[5])
            .unwrap_err()
            .contains("/restart/bad"));
        drop(f);
        let r = H5File::open_read(&p).unwrap();
        assert_eq!(
            r.read_f64("/restart/pos").unwrap(),
            (a[..6].to_vec(), vec![2, 3])
        );
        assert_eq!(
            r.read_i64("/restart/ids").unwrap(),
            (vec![-1, 0, 7], vec![3])
        );
        assert_eq!(
            r.read_u64("/restart/rng").unwrap(),
            (vec![u64::MAX, 1], vec![2])
        );
        assert_eq!(r.read_f64("/restart/scalar").unwrap(), (vec![3.25], vec![]));
        assert_eq!(r.read_f64("/restart/empty").unwrap(), (vec![], vec![0]));
        assert!(r
            .read_f64("/restart/none")
            .unwrap_err()
            .contains("/restart/none"));
        // Ints widen to f64; floats are not silently truncated to ints.
        assert_eq!(r.read_f64("/restart/ids").unwrap().0, vec![-1.0, 0.0, 7.0]);
        assert!(r
            .read_i64("/restart/pos")
            .unwrap_err()
            .contains("/restart/pos"));
        let e = r.write_f64("/restart/new", &[1.0], &[1]).unwrap_err();
        assert!(e.contains("/restart/new") && e.contains("read-only"), "{e}");
        assert!(r
            .append_row("/obs/x", 0, 0.0, &[1.0], &[])
            .unwrap_err()
            .contains("read-only"));
        assert!(r
            .set_attr_f64("/", "x", 1.0)
            .unwrap_err()
            .contains("read-only"));
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn create_error_names_path() {
        let _g = shared();
        let p = Path::new("/nonexistent-dir-for-h5-test/out.h5");
        let e = H5File::create(p).err().unwrap();
        assert!(
            e.starts_with("cannot create output file '/nonexistent-dir-for-h5-test/out.h5': "),
            "{e}"
        );
    }

    #[test]
    fn time_series_append() {
        let _g = shared();
        let p = tmp("series");
        let f = H5File::create(&p).unwrap();
        write_h5md_header(&f, "dpd-par", "0.1.0").unwrap();
        for i in 0..1000 {
            f.append_row(
                "/observables/temperature",
                i * 10,
                i as f64 * 0.1,
                &[1.0 + i as f64],
                &[],
            )
            .unwrap();
        }
        for k in 0..3 {
            let row: Vec<f64> = (0..12).map(|j| (100 * k + j) as f64).collect();
            f.append_row("/particles/all/position", k, k as f64, &row, &[4, 3])
                .unwrap();
            let ids: Vec<i64> = (0..4).map(|j| 10 * k + j).collect();
            f.append_row_i64("/particles/all/id", k, k as f64, &ids, &[4])
                .unwrap();
        }
        // Last axis split into bands (16 + 1), and rank-3 rows (gathered pieces).
        let wide: Vec<f64> = (0..2 * 17).map(|j| j as f64).collect();
        f.append_row("/x/wide", 0, 0.0, &wide, &[2, 17]).unwrap();
        f.append_row("/x/wide", 1, 1.0, &wide, &[2, 17]).unwrap();
        let cube: Vec<f64> = (0..24).map(|j| j as f64).collect();
        f.append_row("/x/cube", 5, 0.5, &cube, &[2, 4, 3]).unwrap();
        let big: Vec<i64> = (0..2 * 3 * 2 * 20).collect();
        for half in big.chunks(120) {
            f.append_row_i64("/x/big", 0, 0.0, half, &[3, 2, 20])
                .unwrap();
        }
        // Mismatches are refused and name the series.
        let e = f
            .append_row("/particles/all/position", 3, 3.0, &[0.0; 9], &[3, 3])
            .unwrap_err();
        assert!(e.contains("/particles/all/position"), "{e}");
        assert!(f
            .append_row("/particles/all/id", 3, 3.0, &[0.0; 4], &[4])
            .is_err());
        assert!(f
            .append_row("/observables/t2", 0, 0.0, &[1.0, 2.0], &[])
            .is_err());
        f.flush().unwrap();
        drop(f);

        let r = H5File::open_read(&p).unwrap();
        let (v, s) = r.read_f64("/observables/temperature/value").unwrap();
        assert_eq!(s, vec![1000]);
        assert!(v.iter().enumerate().all(|(i, &x)| x == 1.0 + i as f64));
        let (st, s) = r.read_i64("/observables/temperature/step").unwrap();
        assert_eq!(s, vec![1000]);
        assert_eq!(st[999], 9990);
        let (t, _) = r.read_f64("/observables/temperature/time").unwrap();
        assert_eq!(t[10], 10.0 * 0.1);
        let (pos, s) = r.read_f64("/particles/all/position/value").unwrap();
        assert_eq!(s, vec![3, 4, 3]);
        let want: Vec<f64> = (0..3)
            .flat_map(|k| (0..12).map(move |j| (100 * k + j) as f64))
            .collect();
        assert_eq!(pos, want);
        let (ids, s) = r.read_i64("/particles/all/id/value").unwrap();
        assert_eq!(s, vec![3, 4]);
        assert_eq!(ids[4..8], [10, 11, 12, 13]);
        let (w, s) = r.read_f64("/x/wide/value").unwrap();
        assert_eq!(s, vec![2, 2, 17]);
        assert_eq!(w[34..], wide[..]);
        assert_eq!(
            r.read_f64("/x/cube/value").unwrap(),
            (cube, vec![1, 2, 4, 3])
        );
        assert_eq!(
            r.read_i64("/x/big/value").unwrap(),
            (big, vec![2, 3, 2, 20])
        );
        assert_eq!(r.get_attr_str("/h5md/creator", "name").unwrap(), "dpd-par");
        assert!(r.get_attr_str("/h5md/author", "name").is_ok());
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn series_reopened_after_cache_drop() {
        let _g = shared();
        // A row written, cache dropped (as after an error), next append continues at row 1.
        let p = tmp("reopen");
        let f = H5File::create(&p).unwrap();
        f.append_row("/obs/e", 0, 0.0, &[1.0, 2.0, 3.0], &[3])
            .unwrap();
        f.series.borrow_mut().clear();
        f.append_row("/obs/e", 1, 0.5, &[4.0, 5.0, 6.0], &[3])
            .unwrap();
        assert_eq!(
            f.read_f64("/obs/e/value").unwrap(),
            ((1..=6).map(f64::from).collect(), vec![2, 3])
        );
        assert_eq!(f.read_i64("/obs/e/step").unwrap().0, vec![0, 1]);
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn chunk_shapes() {
        assert_eq!(value_chunk(&[], 8), vec![1024]);
        assert_eq!(value_chunk(&[3], 8), vec![1024, 3]);
        assert_eq!(value_chunk(&[4, 3], 8), vec![682, 4, 3]);
        assert_eq!(value_chunk(&[10_000, 3], 8), vec![1, 10_000, 3]);
        assert_eq!(value_chunk(&[1_000_000, 3], 8), vec![1, 43_690, 3]);
    }

    /// Child half of `killed_writer_leaves_readable_file`: does nothing unless
    /// the parent set the env var, then writes, flushes and aborts.
    #[test]
    #[ignore = "child process of killed_writer_leaves_readable_file"]
    fn crash_child() {
        let Ok(path) = std::env::var("DPD_H5_CRASH_FILE") else {
            return;
        };
        let f = H5File::create(Path::new(&path)).unwrap();
        write_h5md_header(&f, "dpd-par", "test").unwrap();
        f.write_string("/parameters/input_toml", "steps = 10")
            .unwrap();
        for i in 0..500 {
            f.append_row("/observables/energy", i, i as f64, &[i as f64], &[])
                .unwrap();
            f.append_row(
                "/particles/all/position",
                i,
                i as f64,
                &[i as f64; 30],
                &[10, 3],
            )
            .unwrap();
        }
        f.flush().unwrap();
        // Unflushed work after the last flush may be lost, but must not spoil the file.
        for i in 500..510 {
            f.append_row("/observables/energy", i, i as f64, &[i as f64], &[])
                .unwrap();
        }
        std::process::abort();
    }

    #[test]
    fn killed_writer_leaves_readable_file() {
        let _g = FORK_LOCK.write().unwrap_or_else(|e| e.into_inner());
        let p = tmp("crash");
        // libtest names tests without the crate prefix that module_path! carries.
        let module = module_path!()
            .split_once("::")
            .map_or(module_path!(), |(_, m)| m);
        let status = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                &format!("{module}::crash_child"),
                "--ignored",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("DPD_H5_CRASH_FILE", &p)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(!status.success(), "child should have aborted");
        let r = H5File::open_read(&p).unwrap();
        assert_eq!(
            r.read_string("/parameters/input_toml").unwrap(),
            "steps = 10"
        );
        let (e, s) = r.read_f64("/observables/energy/value").unwrap();
        assert!(s[0] >= 500, "rows up to the flush survive: {s:?}");
        assert_eq!(e[499], 499.0);
        let (pos, s) = r.read_f64("/particles/all/position/value").unwrap();
        assert_eq!(s, vec![500, 10, 3]);
        assert_eq!(pos[499 * 30], 499.0);
        std::fs::remove_file(&p).ok();
    }
}
