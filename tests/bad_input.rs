//! Bad input, key by key: one table with a row for every key the scene reader accepts (every
//! section and sub-table, the arrays of tables, the rules between sections) and for the
//! command-line options that have rules (`--steps`, `--target-error`, `--restart`,
//! `--output`, the `--set` syntax). Each row breaks one rule (a wrong type, a value out of
//! range, an unknown word, a wrong array length, a rule that ties two sections) on a tiny base
//! scene, and the run must stop before it starts with exactly one `error:` line that names
//! the key as written, the bad value as printed and the rule, with exit code 2 and no panic.
//! Every row runs on 1 rank, every [`SAMPLE_EVERY`]-th on 2 ranks as well; every base scene
//! must pass `--check` (so each row's error is its own key's). All failures are collected and
//! reported together, each naming its row.

mod common;
use common::*;
use std::path::Path;
use std::process::Output;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A periodic DPD box: 192 particles, 2 steps.
const PERIODIC: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[run]
dt = 0.01
steps = 2
"#;

/// Lowe-Andersen (4 rc per side, the least it takes; 2 x-columns per rank on 2 ranks).
const LOWE_ANDERSEN: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[thermostat]
kind = "lowe-andersen"
rate = 10.0
[run]
dt = 0.01
steps = 2
"#;

/// One frozen particle (a body) in a periodic box, with a `[reference]`.
const BODY: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
body_force = [0.01, 0, 0]
[[species]]
name = "solid"
frozen = true
[[particles]]
species = "solid"
position = [2, 2, 2]
body = "sphere"
[reference]
viscosity = 1.0
stokes_einstein_radius = 0.2
[run]
dt = 0.01
steps = 2
"#;

/// A chain of three touching spheres (a `[[bodies]]` shape) with a `[reference]`.
const CLUSTER: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
body_force = [0.01, 0, 0]
[[species]]
name = "solid"
frozen = true
[[bodies]]
name = "chain"
shape = "chain"
n = 3
[reference]
viscosity = 1.0
stokes_einstein_radius = 0.2
[run]
dt = 0.01
steps = 2
"#;

/// A 5-bead filament with its `[bonds]` and `[angles]` given.
const FILAMENT: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[[species]]
name = "bead"
[[filaments]]
n = 5
bond_length = 0.45
species = "bead"
start = [0.5, 2, 2]
[bonds]
k_s = 400
[angles]
k_b = 100
[run]
dt = 0.01
steps = 2
"#;

/// Couette walls of plain frozen layers (no controllers).
const WALLS: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[walls]
lower_velocity = [-0.1, 0, 0]
upper_velocity = [0.1, 0, 0]
equilibrate = 10
[run]
dt = 0.01
steps = 2
"#;

/// EBC walls: every controller key applies.
const WALLS_EBC: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[walls]
boundary = "ebc"
equilibrate = 10
update_every = 1
[run]
dt = 0.01
steps = 2
"#;

/// A body at h = H/4 between resting walls in a channel flow (Eq. 15's scene).
const WALLS_BODY: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
body_force = [0.01, 0, 0]
[[species]]
name = "solid"
frozen = true
[[particles]]
species = "solid"
position = [2, 2, 1]
[walls]
equilibrate = 10
[reference]
viscosity = 1.0
stokes_einstein_radius = 0.2
[run]
dt = 0.01
steps = 2
"#;

/// A body between walls moving together (Eq. 14's scene).
const WALLS_MOVING: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[[species]]
name = "solid"
frozen = true
[[particles]]
species = "solid"
position = [2, 2, 1]
[walls]
lower_velocity = [0.1, 0, 0]
upper_velocity = [0.1, 0, 0]
equilibrate = 10
[reference]
viscosity = 1.0
stokes_einstein_radius = 0.2
correction = "wall-uniform"
[run]
dt = 0.01
steps = 2
"#;

/// Reverse-Poiseuille forcing: the viscosity fit and its profile are on.
const POISEUILLE: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[forcing]
kind = "reverse-poiseuille"
g = 0.05
[run]
dt = 0.01
steps = 2
"#;

/// Every observer table given.
const OBSERVE: &str = r#"
[box]
length = [4, 4, 4]
[fluid]
density = 3.0
[run]
dt = 0.01
steps = 2
[observe]
every = 1
[observe.msd]
window = 1.0
[observe.rdf]
r_max = 1.5
bins = 10
[observe.profile]
bins = 4
"#;

const BASES: [(&str, &str); 11] = [
    ("periodic", PERIODIC),
    ("cluster", CLUSTER),
    ("filament", FILAMENT),
    ("lowe-andersen", LOWE_ANDERSEN),
    ("body", BODY),
    ("walls", WALLS),
    ("walls-ebc", WALLS_EBC),
    ("walls-body", WALLS_BODY),
    ("walls-moving", WALLS_MOVING),
    ("poiseuille", POISEUILLE),
    ("observe", OBSERVE),
];

const P: &str = "periodic";
const LA: &str = "lowe-andersen";
const B: &str = "body";
const C: &str = "cluster";
const F: &str = "filament";
const W: &str = "walls";
const WE: &str = "walls-ebc";
const WB: &str = "walls-body";
const WM: &str = "walls-moving";
const RP: &str = "poiseuille";
const O: &str = "observe";

/// (base scene, key, bad value, words the error line must contain). A key is set with
/// `--set KEY=VALUE`, except the options (`--steps VALUE`, ...; `--set` then takes VALUE
/// as the whole assignment). `{dir}` is the scratch directory, `{out}` the row's own output
/// file (every row gets `--output` unless it is about the output file itself), `{ckpt}` a
/// checkpoint that the periodic scene wrote with run.dt = 0.005, `{h5}` that run's output.
type Row = (
    &'static str,
    &'static str,
    &'static str,
    &'static [&'static str],
);

#[rustfmt::skip]
const ROWS: &[Row] = &[
    // [box]
    (P, "box.length", "[4, 4]", &["'box.length'", "= [4, 4]:", "array of 3 finite numbers"]),
    (P, "box.length", "\"big\"", &["'box.length'", "\"big\"", "must be an array of 3 numbers"]),
    (P, "box.length", "[4, nan, 4]", &["'box.length'", "[4, nan, 4]", "finite"]),
    (P, "box.length", "[4, -4, 4]", &["'box.length'", "[4.0, -4.0, 4.0]", "at least 3 rc = 3", "side 1 is -4"]),
    (LA, "box.length", "[3.5, 4, 4]", &["'box.length'", "[3.5, 4.0, 4.0]", "Lowe-Andersen needs every side at least 4 rc = 4"]),
    (P, "box", "{}", &["'box.length'", "(missing)", "required array of 3 numbers"]),
    (P, "box", "3", &["'box'", "= 3:", "must be a table"]),
    (P, "box.width", "4", &["'box.width'", "= 4:", "unknown key"]),
    // [fluid]
    (P, "fluid.density", "-3", &["'fluid.density'", "= -3:", "> 0"]),
    (P, "fluid.density", "\"dense\"", &["'fluid.density'", "\"dense\"", "must be a number"]),
    (P, "fluid", "{}", &["'fluid.density'", "(missing)", "required number"]),
    (P, "fluid.kT", "0", &["'fluid.kT'", "= 0:", "> 0"]),
    (P, "fluid.kT", "inf", &["'fluid.kT'", "= inf:", "finite number > 0"]),
    (P, "fluid.rc", "-1", &["'fluid.rc'", "= -1:", "> 0"]),
    (P, "fluid.rc", "2", &["'box.length'", "[4.0, 4.0, 4.0]", "at least 3 rc = 6"]),
    (P, "fluid.a", "-1", &["'fluid.a'", "= -1:", ">= 0"]),
    (P, "fluid.mass", "0", &["'fluid.mass'", "= 0:", "> 0"]),
    (P, "fluid.body_force", "[1, 0]", &["'fluid.body_force'", "= [1, 0]:", "array of 3 finite numbers"]),
    (P, "fluid.initial_velocity", "\"fast\"", &["'fluid.initial_velocity'", "\"fast\"", "array of 3 numbers"]),
    (P, "fluid.initial_velocity", "[0, inf, 0]", &["'fluid.initial_velocity'", "[0, inf, 0]", "finite"]),
    (P, "fluid.colour", "\"red\"", &["'fluid.colour'", "\"red\"", "unknown key"]),
    (P, "fluid", "3", &["'fluid'", "= 3:", "must be a table"]),
    // [[species]]
    (B, "species[0].name", "\"fluid\"", &["'species[0].name'", "\"fluid\"", "must be unique"]),
    (B, "species[0].name", "3", &["'species[0].name'", "= 3:", "must be a string"]),
    (B, "species", "[{frozen = true}]", &["'species[0].name'", "(missing)", "required string"]),
    (B, "species", "[{name = \"a\"}, {name = \"a\"}]", &["'species[1].name'", "\"a\"", "must be unique"]),
    (B, "species[0].a", "-1", &["'species[0].a'", "= -1:", ">= 0"]),
    (B, "species[0].mass", "0", &["'species[0].mass'", "= 0:", "> 0"]),
    (B, "species[0].frozen", "\"yes\"", &["'species[0].frozen'", "\"yes\"", "true or false"]),
    (B, "species[0].body_force", "[0, 0]", &["'species[0].body_force'", "= [0, 0]:", "array of 3 finite numbers"]),
    (B, "species[0].colour", "1", &["'species[0].colour'", "= 1:", "unknown key"]),
    (P, "species", "3", &["'species'", "= 3:", "array of tables ([[species]])"]),
    (P, "species", "[1, 2]", &["'species'", "= [1, 2]:", "array of tables ([[species]])"]),
    // [[particles]]
    (B, "particles[0].species", "\"rock\"", &["'particles[0].species'", "\"rock\"", "names no species"]),
    (B, "particles[0].species", "1", &["'particles[0].species'", "= 1:", "must be a string"]),
    (B, "particles", "[{position = [1, 1, 1]}]", &["'particles[0].species'", "(missing)", "required string"]),
    (B, "particles", "[{species = \"solid\"}]", &["'particles[0].position'", "(missing)", "required array of 3 numbers"]),
    (B, "particles[0].position", "[4, 1, 1]", &["'particles[0].position'", "[4.0, 1.0, 1.0]", "inside the box"]),
    (B, "particles[0].position", "[1, 1]", &["'particles[0].position'", "= [1, 1]:", "array of 3 finite numbers"]),
    (WB, "particles[0].position", "[2, 2, 0]", &["'particles[0].position'", "[2.0, 2.0, 0.0]", "lower wall's surface", "0 < z <"]),
    (B, "particles[0].body", "7", &["'particles[0].body'", "= 7:", "must be a string"]),
    (B, "particles[0].species", "\"fluid\"", &["'particles[0].body'", "\"sphere\"", "only frozen particles"]),
    (B, "particles[0].colour", "1", &["'particles[0].colour'", "= 1:", "unknown key"]),
    // [[bodies]]
    (C, "bodies[0].shape", "\"cube\"", &["'bodies[0].shape'", "\"cube\"", "must be one of sphere, pair, chain, hcp"]),
    (C, "bodies[0].name", "3", &["'bodies[0].name'", "= 3:", "must be a string"]),
    (C, "bodies", "[{shape = \"sphere\"}]", &["'bodies[0].name'", "(missing)", "required string"]),
    (C, "bodies", "[{name = \"a\"}]", &["'bodies[0].shape'", "(missing)", "required string"]),
    (C, "bodies[0].n", "1", &["'bodies[0].n'", "= 1:", "a chain needs n in 2..=10000"]),
    (C, "bodies[0].n", "-3", &["'bodies[0].n'", "-3", "integer"]),
    (C, "bodies", "[{name = \"a\", shape = \"hcp\", n = 4}]", &["'bodies[0].n'", "= 4:", "an hcp aggregate needs n in [3, 5, 13]"]),
    (C, "bodies", "[{name = \"a\", shape = \"hcp\"}]", &["'bodies[0].n'", "(missing)", "an hcp aggregate needs n in [3, 5, 13]"]),
    (C, "bodies", "[{name = \"a\", shape = \"pair\", n = 3}]", &["'bodies[0].n'", "= 3:", "a pair has n = 2"]),
    (C, "bodies", "[{name = \"a\", shape = \"sphere\", n = 2}]", &["'bodies[0].n'", "= 2:", "a sphere has n = 1"]),
    (C, "bodies[0].spacing", "0", &["'bodies[0].spacing'", "= 0:", "must be a finite number > 0"]),
    (C, "bodies[0].spacing", "-0.4", &["'bodies[0].spacing'", "-0.4", "must be a finite number > 0"]),
    (P, "bodies", "[{name = \"a\", shape = \"sphere\"}]", &["'bodies[0].spacing'", "(missing)", "required without [reference]"]),
    (P, "bodies", "[{name = \"a\", shape = \"sphere\", spacing = 0.4}]", &["'bodies[0].species'", "(missing)", "no frozen species is declared"]),
    (C, "bodies[0].species", "\"rock\"", &["'bodies[0].species'", "\"rock\"", "names no species"]),
    (C, "bodies[0].species", "\"fluid\"", &["'bodies[0].species'", "\"fluid\"", "must be a frozen species"]),
    (C, "bodies[0].centre", "[2, 3.7, 2]", &["'bodies[0].centre'", "[2.0, 3.7, 2.0]", "sphere 2 of the chain", "outside the box [0, L)"]),
    (C, "bodies[0].centre", "[2, 2]", &["'bodies[0].centre'", "= [2, 2]:", "array of 3 finite numbers"]),
    (C, "bodies[0].axis", "[0, 0, 0]", &["'bodies[0].axis'", "[0.0, 0.0, 0.0]", "must not be the zero vector"]),
    (C, "bodies[0].in_plane", "[1, 0, 0]", &["'bodies[0].in_plane'", "[1.0, 0.0, 0.0]", "only for shape = \"hcp\""]),
    (C, "bodies", "[{name = \"a\", shape = \"hcp\", n = 3, in_plane = [0, 0, 2]}]", &["'bodies[0].in_plane'", "[0.0, 0.0, 2.0]", "must not be parallel to the axis"]),
    (C, "bodies[0].correction", "\"pair-across\"", &["'bodies[0].correction'", "\"pair-across\"", "applies to shape = \"pair\" only"]),
    (C, "bodies[0].correction", "\"magic\"", &["'bodies[0].correction'", "\"magic\"", "must be one of auto, pair-across"]),
    (C, "bodies[0].colour", "1", &["'bodies[0].colour'", "= 1:", "unknown key"]),
    (C, "bodies", "[{name = \"a\", shape = \"chain\", n = 3}, {name = \"b\", shape = \"sphere\", centre = [2.1, 2, 2]}]", &["'bodies[1].centre'", "[2.1, 2.0, 2.0]", "sphere 0 overlaps sphere 1 of bodies[0] (\"a\")"]),
    (C, "bodies", "[{name = \"a\", shape = \"sphere\", centre = [1, 1, 1]}, {name = \"a\", shape = \"sphere\", centre = [3, 3, 3]}]", &["'bodies[1].name'", "\"a\"", "body names must be unique"]),
    (B, "bodies", "[{name = \"c\", shape = \"sphere\", centre = [2.1, 2, 2]}]", &["'bodies[0].centre'", "[2.1, 2.0, 2.0]", "holds particles[0]"]),
    (B, "bodies", "[{name = \"sphere\", shape = \"sphere\", centre = [1, 1, 1]}]", &["'bodies[0].name'", "\"sphere\"", "is a [[particles]] body's name"]),
    // [[filaments]], [bonds], [angles]
    (F, "filaments[0].n", "1", &["'filaments[0].n'", "= 1:", "a filament needs n >= 2 beads"]),
    (F, "filaments[0].n", "9", &["'filaments[0].n'", "= 9:", "spans 3.6000 along axis 0", "its own periodic image"]),
    (F, "filaments[0].bond_length", "0", &["'filaments[0].bond_length'", "= 0:", "> 0"]),
    (F, "filaments[0].bond_length", "1.0", &["'bonds.r_max'", "= 1:", "must exceed filaments[0].bond_length = 1"]),
    (F, "filaments[0].species", "\"rock\"", &["'filaments[0].species'", "\"rock\"", "names no species"]),
    (F, "filaments[0].start", "[4, 2, 2]", &["'filaments[0].start'", "[4.0, 2.0, 2.0]", "inside the box"]),
    (F, "filaments[0].direction", "[0, 0, 0]", &["'filaments[0].direction'", "[0.0, 0.0, 0.0]", "must not be the zero vector"]),
    (F, "filaments[0].colour", "1", &["'filaments[0].colour'", "= 1:", "unknown key"]),
    (F, "particles", "[{species = \"bead\", position = [1.5, 2.1, 2]}]", &["'filaments[0].start'", "[0.5, 2.0, 2.0]", "bead 2 at", "within half a bond length (0.225) of a placed particle"]),
    (F, "filaments[0].B", "-1", &["'filaments[0].B'", "-1", ">= 0"]),
    (F, "filaments", "[{n = 5, bond_length = 0.45, species = \"bead\", start = [0.5, 2, 2], B = 10, force = [0, 0, 1]}]", &["'filaments[0].B'", "= 10:", "give filaments[0].force or filaments[0].B, not both"]),
    (F, "filaments", "[{n = 5, bond_length = 0.45, species = \"bead\", start = [0.5, 2, 2], B = 10, force_direction = [0, 0, 0]}]", &["'filaments[0].force_direction'", "[0.0, 0.0, 0.0]", "must not be the zero vector"]),
    (F, "filaments[0].force_direction", "[0, 0, 1]", &["'filaments[0].force_direction'", "[0.0, 0.0, 1.0]", "only with filaments[0].B"]),
    (F, "filaments[0].force", "[0, 0, 1, 2]", &["'filaments[0].force'", "array of 3 finite numbers"]),
    (F, "filaments", "[{n = 5, bond_length = 0.45, species = \"fluid\", start = [0.5, 2, 2], B = 10}]", &["'filaments[0].species'", "\"fluid\"", "a species of their own"]),
    (F, "bonds.k_s", "-400", &["'bonds.k_s'", "-400", ">= 0"]),
    (F, "angles.k_b", "-1", &["'angles.k_b'", "-1", ">= 0"]),
    (F, "bonds.r_max", "0.45", &["'bonds.r_max'", "= 0.45:", "must exceed filaments[0].bond_length = 0.45"]),
    (F, "bonds.r_max", "1.5", &["'bonds.r_max'", "= 1.5:", "must be at most rc = 1"]),
    (F, "bonds.sigma", "0", &["'bonds.sigma'", "= 0:", "> 0"]),
    (F, "bonds.colour", "1", &["'bonds.colour'", "= 1:", "unknown key"]),
    (P, "bonds", "{k_s = 1}", &["'bonds' (the section)", "needs [[filaments]] to bond"]),
    (P, "angles", "{k_b = 1}", &["'angles' (the section)", "needs [[filaments]] to bond"]),
    (P, "particles", "\"x\"", &["'particles'", "\"x\"", "array of tables ([[particles]])"]),
    // [thermostat]
    (P, "thermostat.kind", "\"lowe\"", &["'thermostat.kind'", "\"lowe\"", "one of dpd, lowe-andersen, none"]),
    (P, "thermostat.kind", "3", &["'thermostat.kind'", "= 3:", "must be a string"]),
    (P, "thermostat.kind", "lowe-andersen", &["'thermostat.rate'", "(missing)", "required number"]),
    (P, "thermostat.gamma", "-1", &["'thermostat.gamma'", "= -1:", ">= 0"]),
    (P, "thermostat.k", "0", &["'thermostat.k'", "= 0:", "> 0"]),
    (P, "thermostat.noise", "\"pink\"", &["'thermostat.noise'", "\"pink\"", "one of uniform, gaussian"]),
    (P, "thermostat.rate", "10", &["'thermostat.rate'", "= 10:", "does not apply to thermostat.kind = \"dpd\""]),
    (P, "thermostat.frozen_mass", "\"species\"", &["'thermostat.frozen_mass'", "\"species\"", "does not apply to thermostat.kind = \"dpd\""]),
    (LA, "thermostat.gamma", "4.5", &["'thermostat.gamma'", "= 4.5:", "does not apply to thermostat.kind = \"lowe-andersen\""]),
    (LA, "thermostat.k", "1", &["'thermostat.k'", "= 1:", "does not apply to thermostat.kind = \"lowe-andersen\""]),
    (LA, "thermostat.noise", "\"gaussian\"", &["'thermostat.noise'", "\"gaussian\"", "does not apply"]),
    (LA, "thermostat.rate", "0", &["'thermostat.rate'", "= 0:", "> 0"]),
    (LA, "thermostat.rate", "200", &["'thermostat.rate'", "= 200:", "Gamma*dt = 2 exceeds 1"]),
    (LA, "thermostat.frozen_mass", "\"zero\"", &["'thermostat.frozen_mass'", "\"zero\"", "one of species, infinite"]),
    (P, "thermostat.colour", "1", &["'thermostat.colour'", "= 1:", "unknown key"]),
    (P, "thermostat", "\"lowe-andersen\"", &["'thermostat'", "\"lowe-andersen\"", "must be a table"]),
    // [forcing]
    (P, "forcing.kind", "\"couette\"", &["'forcing.kind'", "\"couette\"", "one of none, reverse-poiseuille"]),
    (P, "forcing.kind", "reverse-poiseuille", &["'forcing.g'", "(missing)", "required number"]),
    (RP, "forcing.g", "0", &["'forcing.g'", "= 0:", "finite non-zero"]),
    (RP, "forcing.g", "\"x\"", &["'forcing.g'", "\"x\"", "must be a number"]),
    (P, "forcing.g", "0.1", &["'forcing.g'", "= 0.1:", "needs forcing.kind = \"reverse-poiseuille\""]),
    (W, "forcing", "{kind = \"reverse-poiseuille\", g = 0.05}", &["'forcing.kind'", "\"reverse-poiseuille\"", "cannot be combined with [walls]"]),
    (P, "forcing", "1", &["'forcing'", "= 1:", "must be a table"]),
    // [run]
    (P, "run.dt", "0", &["'run.dt'", "= 0:", "> 0"]),
    (P, "run.dt", "\"big\"", &["'run.dt'", "\"big\"", "must be a number"]),
    (P, "run", "{steps = 2}", &["'run.dt'", "(missing)", "required number"]),
    (P, "run.lambda", "1.5", &["'run.lambda'", "= 1.5:", "in [0, 1]"]),
    (P, "run.lambda", "-0.1", &["'run.lambda'", "= -0.1:", "in [0, 1]"]),
    (P, "run.steps", "-1", &["'run.steps'", "= -1:", "integer >= 0"]),
    (P, "run.steps", "1e5", &["'run.steps'", "= 100000.0:", "integer >= 0"]),
    (P, "run.steps", "281474976710656", &["'run.steps'", "= 281474976710656:", "below 2^48"]),
    (P, "run", "{dt = 0.01}", &["'run.steps'", "(missing)", "required integer"]),
    (P, "run.equilibrate", "-5", &["'run.equilibrate'", "= -5:", "integer >= 0"]),
    (P, "run.seed", "1.5", &["'run.seed'", "= 1.5:", "integer >= 0"]),
    (P, "run.skin", "-0.1", &["'run.skin'", "= -0.1:", ">= 0"]),
    (P, "run.balance_every", "-1", &["'run.balance_every'", "= -1:", "integer >= 0"]),
    (P, "run.colour", "3", &["'run.colour'", "= 3:", "unknown key"]),
    // [output]
    (P, "output.file", "\"\"", &["'output.file'", "= \"\":", "must not be empty"]),
    (P, "output.file", "3", &["'output.file'", "= 3:", "must be a string"]),
    (P, "--output", "{dir}/no-such-dir/x.h5", &["'output.file'", "no-such-dir/x.h5", "cannot create"]),
    (P, "output.snapshot_every", "-1", &["'output.snapshot_every'", "= -1:", "integer >= 0"]),
    (P, "output.checkpoint_every", "2.5", &["'output.checkpoint_every'", "= 2.5:", "integer >= 0"]),
    (P, "output.checkpoint", "3", &["'output.checkpoint'", "= 3:", "must be a string"]),
    (P, "output.checkpoint", "\"\"", &["'output.checkpoint'", "= \"\":", "a path other than output.file"]),
    (P, "output.checkpoint", "\"{out}\"", &["'output.checkpoint'", ".h5\":", "a path other than output.file", "replaces its file"]),
    (P, "output.progress_every", "-1", &["'output.progress_every'", "= -1:", "integer >= 0"]),
    (P, "output.colour", "1", &["'output.colour'", "= 1:", "unknown key"]),
    // [observe]
    (O, "observe.every", "0", &["'observe.every'", "= 0:", ">= 1"]),
    (O, "observe.every", "-1", &["'observe.every'", "= -1:", "integer >= 0"]),
    (O, "observe.momentum", "\"yes\"", &["'observe.momentum'", "\"yes\"", "true or false"]),
    (P, "observe.drag", "true", &["'observe.drag'", "= true:", "needs at least one frozen particle"]),
    (B, "observe.drag", "1", &["'observe.drag'", "= 1:", "true or false"]),
    (B, "observe.drag", "false", &["'reference'", "observe.drag and observe.streaming_velocity"]),
    (B, "observe.streaming_velocity", "\"no\"", &["'observe.streaming_velocity'", "\"no\"", "true or false"]),
    (B, "observe.streaming_velocity", "false", &["'reference'", "observe.drag and observe.streaming_velocity"]),
    (P, "observe.viscosity", "true", &["'observe.viscosity'", "= true:", "needs forcing.kind = \"reverse-poiseuille\""]),
    (RP, "observe.viscosity", "2", &["'observe.viscosity'", "= 2:", "true or false"]),
    (O, "observe.colour", "1", &["'observe.colour'", "= 1:", "unknown key"]),
    (P, "observe", "10", &["'observe'", "= 10:", "must be a table"]),
    // [observe.msd]
    (O, "observe.msd.window", "0", &["'observe.msd.window'", "= 0:", "> 0"]),
    (O, "observe.msd.window", "0.05", &["'observe.msd.window'", "= 0.05:", "at least 10 samples"]),
    (O, "observe.msd.origins", "0", &["'observe.msd.origins'", "= 0:", "in 1..=64"]),
    (O, "observe.msd.origins", "65", &["'observe.msd.origins'", "= 65:", "in 1..=64"]),
    (O, "observe.msd.fit_from", "1", &["'observe.msd.fit_from'", "= 1:", "in [0, 1)"]),
    (O, "observe.msd.fit_from", "\"half\"", &["'observe.msd.fit_from'", "\"half\"", "must be a number"]),
    (O, "observe.msd.colour", "1", &["'observe.msd.colour'", "= 1:", "unknown key"]),
    (P, "observe.msd", "true", &["'observe.msd'", "= true:", "must be a table"]),
    // [observe.rdf]
    (O, "observe.rdf.r_max", "3", &["'observe.rdf.r_max'", "= 3:", "at most half the shortest box side (2)"]),
    (O, "observe.rdf.r_max", "-1", &["'observe.rdf.r_max'", "= -1:", "> 0"]),
    (O, "observe.rdf.bins", "0", &["'observe.rdf.bins'", "= 0:", ">= 1"]),
    (O, "observe.rdf.every", "-1", &["'observe.rdf.every'", "= -1:", "integer >= 0"]),
    (W, "observe.rdf", "{}", &["'observe.rdf'", "periodic box", "not with [walls]"]),
    (P, "observe.rdf", "1", &["'observe.rdf'", "= 1:", "must be a table"]),
    // [observe.profile]
    (O, "observe.profile.axis", "\"w\"", &["'observe.profile.axis'", "\"w\"", "one of x, y, z"]),
    (RP, "observe.profile.axis", "x", &["'observe.profile.axis'", "\"x\"", "the viscosity fit needs the profile along z"]),
    (W, "observe.profile.axis", "y", &["'observe.profile.axis'", "\"y\"", "with [walls] the profile is along z"]),
    (O, "observe.profile.bins", "1", &["'observe.profile.bins'", "= 1:", ">= 2"]),
    (P, "observe.profile", "\"z\"", &["'observe.profile'", "\"z\"", "must be a table"]),
    // [reference]
    (B, "reference.viscosity", "0", &["'reference.viscosity'", "= 0:", "> 0"]),
    (B, "reference", "{stokes_einstein_radius = 0.2}", &["'reference.viscosity'", "(missing)", "required number"]),
    (B, "reference.viscosity_err", "-0.1", &["'reference.viscosity_err'", "= -0.1:", ">= 0"]),
    (B, "reference.stokes_einstein_radius", "-0.2", &["'reference.stokes_einstein_radius'", "= -0.2:", "> 0"]),
    (B, "reference", "{viscosity = 1.0}", &["'reference.stokes_einstein_radius'", "(missing)", "required number"]),
    (B, "reference.stokes_einstein_radius_err", "\"x\"", &["'reference.stokes_einstein_radius_err'", "\"x\"", "must be a number"]),
    (B, "reference.drag", "measurd", &["'reference.drag'", "\"measurd\"", "one of balance, measured"]),
    (WB, "reference.drag", "balance", &["'reference.drag'", "\"balance\"", "use \"measured\""]),
    (B, "reference.correction", "\"stokes\"", &["'reference.correction'", "\"stokes\"", "one of hasimoto, wall-uniform, wall-poiseuille"]),
    (B, "reference.correction", "wall-uniform", &["'reference.correction'", "\"wall-uniform\"", "need [walls]"]),
    (WB, "reference.correction", "hasimoto", &["'reference.correction'", "\"hasimoto\"", "is for a periodic box"]),
    (WB, "reference.correction", "wall-uniform", &["'walls.upper_velocity'", "[0.0, 0.0, 0.0]", "both walls moving at the same U"]),
    (WB, "fluid.body_force", "[0, 0, 0]", &["'fluid.body_force'", "[0.0, 0.0, 0.0]", "resting walls and a body force along x"]),
    (WB, "reference.height", "1.5", &["'reference.height'", "= 1.5:", "h = H/4 = 1"]),
    (B, "reference.height", "1", &["'reference.height'", "= 1:", "needs [walls]"]),
    (WM, "reference.height", "3", &["'reference.height'", "= 3:", "(0, H/2] (H = 4)"]),
    (WM, "reference.height", "-1", &["'reference.height'", "= -1:", "> 0"]),
    (B, "reference.velocity", "0.1", &["'reference.velocity'", "= 0.1:", "needs [walls]"]),
    (WM, "reference.velocity", "nan", &["'reference.velocity'", "= NaN:", "finite number"]),
    (WM, "reference.velocity", "\"fast\"", &["'reference.velocity'", "\"fast\"", "must be a number"]),
    (B, "reference.velocity_err", "0.01", &["'reference.velocity_err'", "= 0.01:", "needs [walls]"]),
    (WM, "reference.velocity_err", "0.01", &["'reference.velocity_err'", "= 0.01:", "needs reference.velocity"]),
    (WM, "reference.velocity_err", "-1", &["'reference.velocity_err'", "= -1:", ">= 0"]),
    (P, "reference", "{viscosity = 1.0, stokes_einstein_radius = 0.2}", &["'reference'", "needs a frozen particle"]),
    (B, "reference.colour", "1", &["'reference.colour'", "= 1:", "unknown key"]),
    (B, "reference", "1", &["'reference'", "= 1:", "must be a table"]),
    // [walls]
    (W, "walls.boundary", "\"dpd\"", &["'walls.boundary'", "\"dpd\"", "one of particles, fbc, ebc"]),
    (W, "walls.lower_velocity", "[0, 0, 0.1]", &["'walls.lower_velocity'", "[0.0, 0.0, 0.1]", "the z component must be 0"]),
    (W, "walls.upper_velocity", "[1, 0]", &["'walls.upper_velocity'", "= [1, 0]:", "array of 3 finite numbers"]),
    (W, "walls.reflection", "diffuse", &["'walls.reflection'", "\"diffuse\"", "one of bounce-back, specular"]),
    (W, "walls.thickness", "0.5", &["'walls.thickness'", "= 0.5:", "at least rc = 1"]),
    (W, "walls.thickness", "0", &["'walls.thickness'", "= 0:", "> 0"]),
    (W, "walls.equilibrate", "-1", &["'walls.equilibrate'", "= -1:", "integer >= 0"]),
    (W, "walls.density_bins", "10", &["'walls.density_bins'", "= 10:", "applies to walls.boundary = \"fbc\" or \"ebc\""]),
    (W, "walls.density_gain", "1", &["'walls.density_gain'", "= 1:", "applies to walls.boundary = \"fbc\" or \"ebc\""]),
    (W, "walls.shear_range", "1", &["'walls.shear_range'", "= 1:", "applies to walls.boundary"]),
    (W, "walls.shear_power", "4", &["'walls.shear_power'", "= 4:", "applies to walls.boundary"]),
    (W, "walls.shear_gain", "1", &["'walls.shear_gain'", "= 1:", "applies to walls.boundary"]),
    (W, "walls.slip_length", "0.1", &["'walls.slip_length'", "= 0.1:", "applies to walls.boundary"]),
    (W, "walls.update_every", "10", &["'walls.update_every'", "= 10:", "applies to walls.boundary"]),
    (WE, "walls.density_bins", "0", &["'walls.density_bins'", "= 0:", "1 to 1000"]),
    (WE, "walls.density_bins", "1001", &["'walls.density_bins'", "= 1001:", "1 to 1000"]),
    (WE, "walls.density_gain", "-1", &["'walls.density_gain'", "= -1:", ">= 0"]),
    (WE, "walls.shear_range", "0", &["'walls.shear_range'", "= 0:", "> 0"]),
    (WE, "walls.shear_range", "3", &["'walls.shear_range'", "= 3:", "at most half the gap (box.length[2] / 2 = 2)"]),
    (WE, "walls.shear_power", "17", &["'walls.shear_power'", "= 17:", "at most 16"]),
    (WE, "walls.shear_power", "-1", &["'walls.shear_power'", "= -1:", ">= 0"]),
    (WE, "walls.shear_gain", "-1", &["'walls.shear_gain'", "= -1:", ">= 0"]),
    (WE, "walls.slip_length", "2", &["'walls.slip_length'", "= 2:", "at most walls.shear_range = 1"]),
    (WE, "walls.slip_length", "-0.1", &["'walls.slip_length'", "= -0.1:", ">= 0"]),
    (WE, "walls.update_every", "0", &["'walls.update_every'", "= 0:", ">= 1"]),
    (W, "walls.colour", "1", &["'walls.colour'", "= 1:", "unknown key"]),
    (P, "walls", "1", &["'walls'", "= 1:", "must be a table"]),
    // A section nobody reads.
    (P, "colour.x", "1", &["'colour'", "{ x = 1 }", "unknown key"]),
    // The command line.
    (P, "--steps", "ten", &["'--steps <STEPS>'", "'ten'", "invalid digit"]),
    (P, "--steps", "-1", &["'-1'", "unexpected argument"]),
    (P, "--steps", "281474976710656", &["'run.steps'", "= 281474976710656:", "below 2^48"]),
    (P, "--target-error", "-0.5", &["'--target-error'", "\"-0.5\"", "in (0, 1)"]),
    (P, "--target-error", "1", &["'--target-error'", "\"1\"", "in (0, 1)"]),
    (P, "--target-error", "abc", &["'--target-error'", "\"abc\"", "in (0, 1)"]),
    (P, "--target-error", "NaN", &["'--target-error'", "\"NaN\"", "in (0, 1)"]),
    (P, "--restart", "{dir}/missing.checkpoint.h5", &["--restart", "missing.checkpoint.h5", "cannot open"]),
    (P, "--restart", "{dir}/periodic.toml", &["--restart", "periodic.toml", "cannot open HDF5 file"]),
    (P, "--restart", "{h5}", &["--restart", "prep.h5", "is not a dpd-par checkpoint"]),
    (P, "--restart", "{ckpt}", &["--restart", "'run.dt' = 0.01", "differs from the checkpoint's 0.005", "may change only"]),
    (P, "--set", "run.dt", &["--set", "'run.dt'", "expected key.path=value"]),
    (P, "--set", "run..dt=1", &["--set", "'run..dt'", "expected key.path=value"]),
    (P, "--set", "=1", &["--set", "expected key.path=value"]),
    (B, "--set", "particles[x].position=[1, 1, 1]", &["--set", "'particles[x].position'", "name[index]"]),
    (B, "--set", "species[5].a=1", &["--set", "'species[5].a'", "no entry 5 of [[species]]"]),
    (P, "--set", "run[0].dt=1", &["--set", "'run[0].dt'", "run is not an array of tables"]),
    (P, "--set", "box.length.x=1", &["--set", "'box.length.x'", "a parent of this key is not a table"]),
    (B, "--set", "particles[0]=1", &["--set", "'particles[0]'", "set key by key"]),
];

/// Every k-th row runs on 2 ranks too (13 rows, spread over the sections).
const SAMPLE_EVERY: usize = 16;
/// Runs at once: much of each start is MPI's start-up waiting, not CPU.
const WORKERS: usize = 6;
/// `dpd-par ARGS` on `ranks` (1: without mpirun, so without MPI).
fn launch(ranks: usize, args: &[&str]) -> Output {
    run(ranks, args)
}

/// clap refuses these before MPI starts: only the launcher's rank 0 prints (src/main.rs),
/// so they run on 2 ranks too.
fn parsed_by_clap(row: &Row) -> bool {
    row.1 == "--steps" && row.2.parse::<u64>().is_err()
}

/// The arguments of row `i` on `ranks`, with the placeholders filled in.
fn row_args(i: usize, ranks: usize, row: &Row, dir: &Path) -> Vec<String> {
    let (base, key, value, _) = *row;
    let d = dir.to_str().unwrap();
    let out = format!("{d}/row{i}-{ranks}.h5");
    let fill = |s: &str| {
        s.replace("{dir}", d)
            .replace("{out}", &out)
            .replace("{ckpt}", &format!("{d}/prep.checkpoint.h5"))
            .replace("{h5}", &format!("{d}/prep.h5"))
    };
    let mut a = vec![format!("{d}/{base}.toml")];
    match key {
        "--set" | "--steps" | "--target-error" | "--restart" | "--output" => {
            a.extend([key.to_string(), fill(value)])
        }
        _ => a.extend(["--set".to_string(), fill(&format!("{key}={value}"))]),
    }
    if key != "--output" && key != "output.file" {
        a.extend(["--output".into(), out.clone()]);
    }
    a
}

#[test]
fn every_key_refuses_a_bad_value_with_one_line_naming_key_value_and_rule() {
    let start = std::time::Instant::now();
    let dir = scratch("bad-input");
    for (name, text) in BASES {
        write(&dir, &format!("{name}.toml"), text);
    }
    // The checkpoint the restart rows continue from: the periodic scene at another dt.
    let d = dir.to_str().unwrap();
    run_ok(
        1,
        &[
            &format!("{d}/periodic.toml"),
            "--quiet",
            "--set",
            "run.dt=0.005",
            "--set",
            "output.checkpoint_every=2",
            "--set",
            &format!("output.checkpoint=\"{d}/prep.checkpoint.h5\""),
            "--output",
            &format!("{d}/prep.h5"),
        ],
    );

    // Jobs: every base must pass --check; every row on 1 rank; a sample on 2.
    enum Job {
        Base(&'static str),
        Row(usize, usize),
    }
    let mut jobs: Vec<Job> = BASES.iter().map(|(n, _)| Job::Base(n)).collect();
    jobs.extend((0..ROWS.len()).map(|i| Job::Row(i, 1)));
    let sampled: Vec<usize> = (0..ROWS.len())
        .filter(|&i| i % SAMPLE_EVERY == 0 || parsed_by_clap(&ROWS[i]))
        .collect();
    jobs.extend(sampled.iter().map(|&i| Job::Row(i, 2)));
    assert!(sampled.len() >= 8, "only {} rows sampled", sampled.len());

    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..WORKERS {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(k) else { break };
                let (order, what, verdict) = match *job {
                    Job::Base(name) => {
                        let scene = format!("{d}/{name}.toml");
                        let o = launch(1, &[&scene, "--check", "--quiet"]);
                        let v = if o.status.success() {
                            Ok(())
                        } else {
                            Err(format!("not valid: {}", stderr(&o)))
                        };
                        ((0, 0), format!("base scene {name}"), v)
                    }
                    Job::Row(i, ranks) => {
                        let row = &ROWS[i];
                        let args = row_args(i, ranks, row, &dir);
                        let args: Vec<&str> = args.iter().map(String::as_str).collect();
                        let o = launch(ranks, &args);
                        (
                            (i + 1, ranks),
                            format!(
                                "row {i} ({} on {ranks} rank(s): {} {})",
                                row.0, row.1, row.2
                            ),
                            one_error_line(&o, 2, row.3).map(drop),
                        )
                    }
                };
                if let Err(e) = verdict {
                    failures
                        .lock()
                        .unwrap()
                        .push((order, format!("{what}: {e}")));
                }
            });
        }
    });
    let mut failures = failures.into_inner().unwrap();
    failures.sort();
    let failures: Vec<String> = failures.into_iter().map(|(_, f)| f).collect();
    println!(
        "{} rows ({} also on 2 ranks), {} base scenes, in {:.1} s",
        ROWS.len(),
        sampled.len(),
        BASES.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {} checks failed:\n{}",
        failures.len(),
        jobs.len(),
        failures.join("\n")
    );
}
