//! One reader per TOML section. Each checks the rules its own keys obey; rules that tie
//! sections together are in [`super::validate`]. Defaults that depend on another section are
//! left as `None` here and resolved there.

use super::reader::Reader;
use super::{
    BodyCorrection, BondedParams, Correction, FluidReference, InputError, Msd, Noise, Output, Rdf,
    Reflection, Run, Species, Thermostat, ThermostatKind, WallBoundary, Walls,
};
use crate::bodies::Shape;

/// The sections that are tables (the arrays of tables are checked by `Reader::array_len`).
pub const TABLES: [&str; 14] = [
    "box",
    "fluid",
    "thermostat",
    "forcing",
    "run",
    "output",
    "observe",
    "observe.msd",
    "observe.rdf",
    "observe.profile",
    "reference",
    "walls",
    "bonds",
    "angles",
];

/// `[fluid]`: the free fluid (species 0) and the units it sets.
pub struct FluidSection {
    pub rc: f64,
    pub density: f64,
    pub kt: f64,
    pub species: Species,
    pub initial_velocity: [f64; 3],
}

pub fn fluid(r: &mut Reader) -> Result<FluidSection, InputError> {
    Ok(FluidSection {
        rc: r.positive("fluid.rc", Some(1.0))?,
        density: r.positive("fluid.density", None)?,
        kt: r.positive("fluid.kT", Some(1.0))?,
        species: Species {
            name: "fluid".into(),
            a: r.non_negative("fluid.a", Some(25.0))?,
            mass: r.positive("fluid.mass", Some(1.0))?,
            frozen: false,
            body_force: r.vec3("fluid.body_force", Some([0.0; 3]))?,
        },
        initial_velocity: r.vec3("fluid.initial_velocity", Some([0.0; 3]))?,
    })
}

pub fn box_length(r: &mut Reader) -> Result<[f64; 3], InputError> {
    r.vec3("box.length", None)
}

/// `[[species]]` after the fluid; `a` defaults to the fluid's.
pub fn species(r: &mut Reader, fluid: &Species) -> Result<Vec<Species>, InputError> {
    let mut all = vec![fluid.clone()];
    for i in 0..r.array_len("species")? {
        let p = format!("species[{i}]");
        let name = r.string(&format!("{p}.name"), None)?;
        if all.iter().any(|s| s.name == name) {
            return Err(r.err(
                &format!("{p}.name"),
                &format!("{name:?}"),
                "species names must be unique ('fluid' is taken)",
            ));
        }
        all.push(Species {
            name,
            a: r.non_negative(&format!("{p}.a"), Some(fluid.a))?,
            mass: r.positive(&format!("{p}.mass"), Some(1.0))?,
            frozen: r.bool(&format!("{p}.frozen"), false)?,
            body_force: r.vec3(&format!("{p}.body_force"), Some([0.0; 3]))?,
        });
    }
    Ok(all)
}

/// A `[[particles]]` entry as written: names are resolved by the validation.
pub struct PlacedEntry {
    pub species: String,
    pub position: [f64; 3],
    pub body: Option<String>,
}

pub fn particles(r: &mut Reader) -> Result<Vec<PlacedEntry>, InputError> {
    let mut out = Vec::new();
    for i in 0..r.array_len("particles")? {
        let p = format!("particles[{i}]");
        let species = r.string(&format!("{p}.species"), None)?;
        let position = r.vec3(&format!("{p}.position"), None)?;
        let body = r.optional(&format!("{p}.body"), |r, k| r.string(k, None))?;
        out.push(PlacedEntry {
            species,
            position,
            body,
        });
    }
    Ok(out)
}

/// A required array of three numbers, for [`Reader::optional`].
fn vec3(r: &mut Reader, key: &str) -> Result<[f64; 3], InputError> {
    r.vec3(key, None)
}

/// A `[[bodies]]` entry as written; defaults that need the box or `[reference]` stay `None`.
pub struct BodyEntry {
    pub name: String,
    pub shape: Shape,
    pub n: Option<u64>,
    pub spacing: Option<f64>,
    pub centre: Option<[f64; 3]>,
    pub axis: Option<[f64; 3]>,
    pub in_plane: Option<[f64; 3]>,
    pub species: Option<String>,
    pub correction: Option<BodyCorrection>,
}

pub fn bodies(r: &mut Reader) -> Result<Vec<BodyEntry>, InputError> {
    let mut out = Vec::new();
    for i in 0..r.array_len("bodies")? {
        let p = |k: &str| format!("bodies[{i}].{k}");
        let written = r.string(&p("shape"), None)?;
        let shape = match written.as_str() {
            "sphere" => Shape::Sphere,
            "pair" => Shape::Pair,
            "chain" => Shape::Chain,
            "hcp" => Shape::Hcp,
            _ => {
                return Err(r.err(
                    &p("shape"),
                    &format!("{written:?}"),
                    "must be one of sphere, pair, chain, hcp",
                ))
            }
        };
        out.push(BodyEntry {
            name: r.string(&p("name"), None)?,
            shape,
            n: r.optional(&p("n"), |r, k| r.u64(k, None))?,
            spacing: r.optional(&p("spacing"), |r, k| r.positive(k, None))?,
            centre: r.optional(&p("centre"), vec3)?,
            axis: r.optional(&p("axis"), vec3)?,
            in_plane: r.optional(&p("in_plane"), vec3)?,
            species: r.optional(&p("species"), |r, k| r.string(k, None))?,
            correction: match r
                .choice(
                    &p("correction"),
                    "auto",
                    &["auto", "pair-across", "pair-along", "shape-factor", "none"],
                )?
                .as_str()
            {
                "pair-across" => Some(BodyCorrection::PairAcross),
                "pair-along" => Some(BodyCorrection::PairAlong),
                "shape-factor" => Some(BodyCorrection::ShapeFactor),
                "none" => Some(BodyCorrection::None),
                _ => None,
            },
        });
    }
    Ok(out)
}

pub fn thermostat(r: &mut Reader) -> Result<Thermostat, InputError> {
    let kind = match r
        .choice("thermostat.kind", "dpd", &["dpd", "lowe-andersen", "none"])?
        .as_str()
    {
        "lowe-andersen" => ThermostatKind::LoweAndersen,
        "none" => ThermostatKind::None,
        _ => ThermostatKind::Dpd,
    };
    let lowe = kind == ThermostatKind::LoweAndersen;
    // Keys of the other thermostat are errors, not silently ignored.
    let foreign: &[&str] = if lowe {
        &["thermostat.gamma", "thermostat.k", "thermostat.noise"]
    } else {
        &["thermostat.rate", "thermostat.frozen_mass"]
    };
    for key in foreign {
        if r.has(key) {
            return Err(r.err(
                key,
                &r.shown(key),
                format!("does not apply to thermostat.kind = \"{}\"", kind.name()),
            ));
        }
    }
    if lowe {
        let rate = r.positive("thermostat.rate", None)?;
        let frozen_own_mass = r.choice(
            "thermostat.frozen_mass",
            "species",
            &["species", "infinite"],
        )? == "species";
        return Ok(Thermostat {
            kind,
            gamma: 0.0,
            k: 1.0,
            noise: Noise::Gaussian,
            rate,
            frozen_own_mass,
        });
    }
    Ok(Thermostat {
        kind,
        gamma: r.non_negative("thermostat.gamma", Some(4.5))?,
        k: r.positive("thermostat.k", Some(1.0))?,
        noise: match r
            .choice("thermostat.noise", "uniform", &["uniform", "gaussian"])?
            .as_str()
        {
            "gaussian" => Noise::Gaussian,
            _ => Noise::Uniform,
        },
        rate: 0.0,
        frozen_own_mass: false,
    })
}

/// `[forcing]`: the reverse-Poiseuille g, if that is the forcing.
pub fn forcing(r: &mut Reader) -> Result<Option<f64>, InputError> {
    let kind = r.choice("forcing.kind", "none", &["none", "reverse-poiseuille"])?;
    if kind == "reverse-poiseuille" {
        let g = r.f64("forcing.g", None)?;
        if !g.is_finite() || g == 0.0 {
            return Err(r.err(
                "forcing.g",
                &g.to_string(),
                "must be a finite non-zero number",
            ));
        }
        return Ok(Some(g));
    }
    if r.has("forcing.g") {
        return Err(r.err(
            "forcing.g",
            &r.shown("forcing.g"),
            "needs forcing.kind = \"reverse-poiseuille\"",
        ));
    }
    Ok(None)
}

pub fn run(r: &mut Reader) -> Result<Run, InputError> {
    let dt = r.positive("run.dt", None)?;
    let lambda = r.f64("run.lambda", Some(0.65))?;
    if !(0.0..=1.0).contains(&lambda) {
        return Err(r.err("run.lambda", &lambda.to_string(), "must be in [0, 1]"));
    }
    let run = Run {
        dt,
        lambda,
        steps: r.u64("run.steps", None)?,
        equilibrate: r.u64("run.equilibrate", Some(0))?,
        seed: r.u64("run.seed", Some(1))?,
        skin: r.non_negative("run.skin", Some(0.3))?,
        balance_every: r.u64("run.balance_every", Some(0))?,
    };
    if run.steps >= (1u64 << 48) {
        return Err(r.err("run.steps", &run.steps.to_string(), "must be below 2^48"));
    }
    Ok(run)
}

pub fn output(r: &mut Reader) -> Result<Output, InputError> {
    let file = r.string("output.file", Some("dpd-par.h5"))?;
    if file.is_empty() {
        return Err(r.err("output.file", "\"\"", "must not be empty"));
    }
    let default_ckpt = match file.strip_suffix(".h5") {
        Some(stem) => format!("{stem}.checkpoint.h5"),
        None => format!("{file}.checkpoint.h5"),
    };
    let checkpoint = r.string("output.checkpoint", Some(&default_ckpt))?;
    if checkpoint.is_empty() || checkpoint == file {
        return Err(r.err(
            "output.checkpoint",
            &format!("{checkpoint:?}"),
            format!(
                "must be a path other than output.file = {file:?} (a checkpoint replaces its file)"
            ),
        ));
    }
    Ok(Output {
        snapshot_every: r.u64("output.snapshot_every", Some(0))?,
        checkpoint_every: r.u64("output.checkpoint_every", Some(0))?,
        checkpoint,
        progress_every: r.u64("output.progress_every", Some(0))?,
        file,
    })
}

/// `[observe]` as written: the switches whose defaults depend on the scene stay `None`.
pub struct ObserveSection {
    pub every: u64,
    pub momentum: bool,
    pub drag: Option<bool>,
    pub streaming_velocity: Option<bool>,
    pub viscosity: Option<bool>,
    pub msd: Option<Msd>,
    pub rdf: Option<Rdf>,
    /// `(axis, bins)` when `[observe.profile]` is given.
    pub profile: Option<(usize, usize)>,
}

pub fn observe(r: &mut Reader) -> Result<ObserveSection, InputError> {
    let every = r.u64("observe.every", Some(10))?;
    if every == 0 {
        return Err(r.err("observe.every", "0", "must be >= 1"));
    }
    let optional = |r: &mut Reader, key: &str| r.optional(key, |r, k| r.bool(k, false));
    Ok(ObserveSection {
        every,
        momentum: r.bool("observe.momentum", false)?,
        drag: optional(r, "observe.drag")?,
        streaming_velocity: optional(r, "observe.streaming_velocity")?,
        viscosity: optional(r, "observe.viscosity")?,
        msd: msd(r)?,
        rdf: rdf(r)?,
        profile: r.optional("observe.profile", |r, _| profile(r))?,
    })
}

fn msd(r: &mut Reader) -> Result<Option<Msd>, InputError> {
    if !r.has("observe.msd") {
        return Ok(None);
    }
    let window = r.positive("observe.msd.window", Some(20.0))?;
    let origins = r.u64("observe.msd.origins", Some(4))? as usize;
    if !(1..=64).contains(&origins) {
        return Err(r.err(
            "observe.msd.origins",
            &origins.to_string(),
            "must be in 1..=64",
        ));
    }
    let fit_from = r.f64("observe.msd.fit_from", Some(0.5))?;
    if !(0.0..1.0).contains(&fit_from) {
        return Err(r.err(
            "observe.msd.fit_from",
            &fit_from.to_string(),
            "must be in [0, 1)",
        ));
    }
    Ok(Some(Msd {
        window,
        origins,
        fit_from,
    }))
}

fn rdf(r: &mut Reader) -> Result<Option<Rdf>, InputError> {
    if !r.has("observe.rdf") {
        return Ok(None);
    }
    let r_max = r.positive("observe.rdf.r_max", Some(3.0))?;
    let bins = r.u64("observe.rdf.bins", Some(150))? as usize;
    if bins == 0 {
        return Err(r.err("observe.rdf.bins", "0", "must be >= 1"));
    }
    Ok(Some(Rdf {
        r_max,
        bins,
        every: r.u64("observe.rdf.every", Some(100))?.max(1),
    }))
}

/// `[observe.profile]` (also the defaults when the viscosity fit asks for a profile).
pub fn profile(r: &mut Reader) -> Result<(usize, usize), InputError> {
    let axis = match r
        .choice("observe.profile.axis", "z", &["x", "y", "z"])?
        .as_str()
    {
        "x" => 0,
        "y" => 1,
        _ => 2,
    };
    let bins = r.u64("observe.profile.bins", Some(40))? as usize;
    if bins < 2 {
        return Err(r.err("observe.profile.bins", &bins.to_string(), "must be >= 2"));
    }
    Ok((axis, bins))
}

pub fn reference(r: &mut Reader) -> Result<Option<FluidReference>, InputError> {
    if !r.has("reference") {
        return Ok(None);
    }
    Ok(Some(FluidReference {
        viscosity: r.positive("reference.viscosity", None)?,
        viscosity_err: r.non_negative("reference.viscosity_err", Some(0.0))?,
        stokes_einstein_radius: r.positive("reference.stokes_einstein_radius", None)?,
        stokes_einstein_radius_err: r
            .non_negative("reference.stokes_einstein_radius_err", Some(0.0))?,
        balance: r.choice("reference.drag", "balance", &["balance", "measured"])? == "balance",
        correction: if r.has("reference.correction") {
            Some(
                match r
                    .choice(
                        "reference.correction",
                        "hasimoto",
                        &["hasimoto", "wall-uniform", "wall-poiseuille"],
                    )?
                    .as_str()
                {
                    "wall-uniform" => Correction::WallUniform,
                    "wall-poiseuille" => Correction::WallPoiseuille,
                    _ => Correction::Hasimoto,
                },
            )
        } else {
            None
        },
        height: r.optional("reference.height", |r, k| r.positive(k, None))?,
        velocity: if r.has("reference.velocity") {
            let u = r.f64("reference.velocity", None)?;
            if !u.is_finite() {
                return Err(r.err(
                    "reference.velocity",
                    &u.to_string(),
                    "must be a finite number",
                ));
            }
            Some(u)
        } else {
            None
        },
        velocity_err: r.optional("reference.velocity_err", |r, k| r.non_negative(k, None))?,
    }))
}

/// A `[[filaments]]` entry as written.
pub struct FilamentEntry {
    pub n: u64,
    pub bond_length: f64,
    pub species: String,
    pub start: [f64; 3],
    pub direction: [f64; 3],
    /// The force per bead, as written (`force`), or from the bending number (`B`).
    pub force: Option<[f64; 3]>,
    pub b: Option<f64>,
    pub force_direction: Option<[f64; 3]>,
}

pub fn filaments(r: &mut Reader) -> Result<Vec<FilamentEntry>, InputError> {
    let mut out = Vec::new();
    for i in 0..r.array_len("filaments")? {
        let p = |k: &str| format!("filaments[{i}].{k}");
        let n = r.u64(&p("n"), None)?;
        if n < 2 {
            return Err(r.err(&p("n"), &n.to_string(), "a filament needs n >= 2 beads"));
        }
        out.push(FilamentEntry {
            n,
            bond_length: r.positive(&p("bond_length"), None)?,
            species: r.string(&p("species"), None)?,
            start: r.vec3(&p("start"), None)?,
            direction: r.vec3(&p("direction"), Some([1.0, 0.0, 0.0]))?,
            force: r.optional(&p("force"), vec3)?,
            b: r.optional(&p("B"), |r, k| r.non_negative(k, None))?,
            force_direction: r.optional(&p("force_direction"), vec3)?,
        });
    }
    Ok(out)
}

/// `[bonds]` and `[angles]`: Table IX's values by default (read when there are filaments).
pub fn bonded(r: &mut Reader) -> Result<BondedParams, InputError> {
    Ok(BondedParams {
        k_s: r.non_negative("bonds.k_s", Some(400.0))?,
        r_max: r.positive("bonds.r_max", Some(1.0))?,
        eps: r.non_negative("bonds.eps", Some(4.0))?,
        sigma: r.positive("bonds.sigma", Some(0.45))?,
        k_b: r.non_negative("angles.k_b", Some(100.0))?,
    })
}

/// `[walls]`; the rules against the box and the fluid are the validation's.
pub fn walls(r: &mut Reader) -> Result<Option<Walls>, InputError> {
    if !r.has("walls") {
        return Ok(None);
    }
    let boundary = match r
        .choice("walls.boundary", "particles", &["particles", "fbc", "ebc"])?
        .as_str()
    {
        "fbc" => WallBoundary::Fbc,
        "ebc" => WallBoundary::Ebc,
        _ => WallBoundary::Particles,
    };
    let velocity = |r: &mut Reader, key: &str| -> Result<[f64; 3], InputError> {
        let u = r.vec3(key, Some([0.0; 3]))?;
        if u[2] != 0.0 {
            return Err(r.err(
                key,
                &format!("{u:?}"),
                "a wall moves in its own plane: the z component must be 0",
            ));
        }
        Ok(u)
    };
    let lower_velocity = velocity(r, "walls.lower_velocity")?;
    let upper_velocity = velocity(r, "walls.upper_velocity")?;
    let reflection = match r
        .choice(
            "walls.reflection",
            "bounce-back",
            &["bounce-back", "specular"],
        )?
        .as_str()
    {
        "specular" => Reflection::Specular,
        _ => Reflection::BounceBack,
    };
    let controlled = boundary != WallBoundary::Particles;
    for key in WALL_CONTROL_KEYS {
        if !controlled && r.has(key) {
            return Err(r.err(
                key,
                &r.shown(key),
                "applies to walls.boundary = \"fbc\" or \"ebc\" (the plain frozen layers have no controller)",
            ));
        }
    }
    let ebc = boundary == WallBoundary::Ebc;
    let density_bins = r.u64("walls.density_bins", Some(10))?;
    if !(1..=1000).contains(&density_bins) {
        return Err(r.err(
            "walls.density_bins",
            &density_bins.to_string(),
            "must be 1 to 1000",
        ));
    }
    let shear_power = r.non_negative("walls.shear_power", Some(4.0))?;
    if shear_power > 16.0 {
        return Err(r.err(
            "walls.shear_power",
            &shear_power.to_string(),
            "must be at most 16",
        ));
    }
    let shear_range = r.positive("walls.shear_range", Some(1.0))?;
    let slip_length = r.non_negative("walls.slip_length", Some(0.0))?;
    if slip_length > shear_range {
        return Err(r.err(
            "walls.slip_length",
            &slip_length.to_string(),
            format!("must be at most walls.shear_range = {shear_range} (the bins it is read from)"),
        ));
    }
    let update_every = r.u64("walls.update_every", Some(400))?;
    if update_every == 0 {
        return Err(r.err("walls.update_every", "0", "must be >= 1"));
    }
    Ok(Some(Walls {
        boundary,
        lower_velocity,
        upper_velocity,
        reflection,
        thickness: r.positive("walls.thickness", Some(1.2))?,
        equilibrate: r.u64("walls.equilibrate", Some(1000))?,
        density_bins,
        density_gain: r.non_negative(
            "walls.density_gain",
            Some(match boundary {
                WallBoundary::Fbc => 4.0,
                WallBoundary::Ebc => 1.0,
                WallBoundary::Particles => 0.0,
            }),
        )?,
        shear_range,
        shear_power,
        shear_gain: r.non_negative("walls.shear_gain", Some(if ebc { 1.0 } else { 0.0 }))?,
        slip_length,
        update_every,
    }))
}

/// The controllers' keys, which only FBC and EBC read.
const WALL_CONTROL_KEYS: [&str; 7] = [
    "walls.density_bins",
    "walls.density_gain",
    "walls.shear_range",
    "walls.shear_power",
    "walls.shear_gain",
    "walls.slip_length",
    "walls.update_every",
];
