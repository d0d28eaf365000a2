//! Scene files: TOML in, a validated [`Scene`] out. Nothing here knows about MPI or physics
//! kernels; every rule a value must obey is checked here, once, with a one-line error.

pub mod reader;

pub use reader::InputError;
use reader::Reader;
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct Species {
    pub name: String,
    /// Conservative coefficient a_i; a_ij = sqrt(a_i a_j) (Eq. 2).
    pub a: f64,
    pub mass: f64,
    pub frozen: bool,
    pub body_force: [f64; 3],
}

#[derive(Clone, Debug, Serialize)]
pub struct Placed {
    pub species: usize,
    pub position: [f64; 3],
    /// Index into `Scene::bodies` (drag is reported per body).
    pub body: Option<usize>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Noise {
    Uniform,
    Gaussian,
}

#[derive(Clone, Debug, Serialize)]
pub struct Thermostat {
    /// "dpd", "lowe-andersen" or "none" (conservative forces only, NVE).
    pub kind: String,
    pub gamma: f64,
    /// Weight exponent k of w_R = (1 - r/rc)^k (Eq. 4).
    pub k: f64,
    pub noise: Noise,
    /// Lowe-Andersen collision rate Gamma (per pair and unit time).
    pub rate: f64,
    /// Lowe-Andersen with a frozen partner: `thermostat.frozen_mass = "species"` (default)
    /// relaxes the free particle's relative velocity as a free partner of the frozen
    /// species' mass would (thermally exact partial exchange); "infinite" resamples it fully.
    pub frozen_own_mass: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct Run {
    pub dt: f64,
    pub lambda: f64,
    pub steps: u64,
    pub equilibrate: u64,
    pub seed: u64,
    /// Verlet skin (speed only; trajectories do not depend on it).
    pub skin: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Output {
    pub file: String,
    /// Particle snapshot every N steps (0: final state only).
    pub snapshot_every: u64,
    pub checkpoint_every: u64,
    pub checkpoint: String,
    pub progress_every: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Msd {
    /// Length (time units) of one MSD window; D comes from the slope over its late part.
    pub window: f64,
    /// Staggered time origins alive at once.
    pub origins: usize,
    /// Fit the slope over t in [fit_from * window, window].
    pub fit_from: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Rdf {
    pub r_max: f64,
    pub bins: usize,
    pub every: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    /// 0, 1, 2 for x, y, z.
    pub axis: usize,
    pub bins: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct Observe {
    /// Sample interval in steps.
    pub every: u64,
    pub momentum: bool,
    pub drag: bool,
    pub streaming_velocity: bool,
    pub viscosity: bool,
    pub msd: Option<Msd>,
    pub rdf: Option<Rdf>,
    pub profile: Option<Profile>,
    /// Fluid properties that normalise the drag on a fixed particle (Sec. III B).
    pub reference: Option<FluidReference>,
}

/// The measured properties of the fluid (Table II or `scripts/table2.sh`).
#[derive(Clone, Debug, Serialize)]
pub struct FluidReference {
    pub viscosity: f64,
    pub viscosity_err: f64,
    pub stokes_einstein_radius: f64,
    pub stokes_einstein_radius_err: f64,
    /// F for the derived numbers: the total body force (true) or the measured drag.
    pub balance: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct Scene {
    pub box_length: [f64; 3],
    /// Number density of the free fluid particles (species 0).
    pub density: f64,
    pub kt: f64,
    pub rc: f64,
    /// species[0] is the fluid.
    pub species: Vec<Species>,
    pub bodies: Vec<String>,
    pub particles: Vec<Placed>,
    pub thermostat: Thermostat,
    /// Added to every fluid particle's initial velocity (start a driven flow near its
    /// steady state).
    pub initial_velocity: [f64; 3],
    /// Reverse-Poiseuille forcing: +g x for z < Lz/2, -g x above, on free particles.
    pub reverse_poiseuille_g: Option<f64>,
    pub run: Run,
    pub output: Output,
    pub observe: Observe,
}

impl Scene {
    pub fn n_fluid(&self) -> usize {
        (self.density * self.box_length[0] * self.box_length[1] * self.box_length[2]).round()
            as usize
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise: {e}"))
    }
}

/// Reads a scene file and applies `--set` overrides.
pub fn load(path: &str, sets: &[String]) -> Result<(String, Scene), InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError {
        file: path.into(),
        key: String::new(),
        value: String::new(),
        rule: format!("cannot read scene file: {e}"),
    })?;
    let scene = parse(path, &text, sets)?;
    Ok((text, scene))
}

pub fn parse(file: &str, text: &str, sets: &[String]) -> Result<Scene, InputError> {
    let mut root: toml::Table = text.parse().map_err(|e: toml::de::Error| InputError {
        file: file.into(),
        key: String::new(),
        value: String::new(),
        rule: format!("malformed TOML: {}", e.message().trim().replace('\n', "; "))
            + &line_of(text, &e),
    })?;
    for s in sets {
        reader::apply_set(&mut root, s)?;
    }
    let mut r = Reader::new(file, &root);
    let scene = read_scene(&mut r)?;
    r.finish()?;
    Ok(scene)
}

fn line_of(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(s) => {
            let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
            format!(" (line {line})")
        }
        None => {
            // The display form carries "at line N, column M" when the span is not exposed.
            let full = e.to_string();
            match full.find("line ") {
                Some(i) => format!(" ({})", full[i..].lines().next().unwrap_or("").trim()),
                None => String::new(),
            }
        }
    }
}

fn read_scene(r: &mut Reader) -> Result<Scene, InputError> {
    let rc = r.positive("fluid.rc", Some(1.0))?;
    let box_length = r.vec3("box.length", None)?;
    for (k, &l) in box_length.iter().enumerate() {
        if l.is_nan() || l < 3.0 * rc {
            return Err(r.err(
                "box.length",
                &format!("{box_length:?}"),
                format!(
                    "every side must be at least 3 rc = {} (side {k} is {l})",
                    3.0 * rc
                ),
            ));
        }
    }
    let density = r.positive("fluid.density", None)?;
    let kt = r.positive("fluid.kT", Some(1.0))?;
    let fluid = Species {
        name: "fluid".into(),
        a: r.non_negative("fluid.a", Some(25.0))?,
        mass: r.positive("fluid.mass", Some(1.0))?,
        frozen: false,
        body_force: r.vec3("fluid.body_force", Some([0.0; 3]))?,
    };
    let initial_velocity = r.vec3("fluid.initial_velocity", Some([0.0; 3]))?;
    let mut species = vec![fluid];
    for i in 0..r.array_len("species")? {
        let p = format!("species[{i}]");
        let name = r.string(&format!("{p}.name"), None)?;
        if species.iter().any(|s| s.name == name) {
            return Err(r.err(
                &format!("{p}.name"),
                &format!("{name:?}"),
                "species names must be unique ('fluid' is taken)",
            ));
        }
        species.push(Species {
            name,
            a: r.non_negative(&format!("{p}.a"), Some(species[0].a))?,
            mass: r.positive(&format!("{p}.mass"), Some(1.0))?,
            frozen: r.bool(&format!("{p}.frozen"), false)?,
            body_force: r.vec3(&format!("{p}.body_force"), Some([0.0; 3]))?,
        });
    }
    let mut bodies: Vec<String> = Vec::new();
    let mut particles = Vec::new();
    for i in 0..r.array_len("particles")? {
        let p = format!("particles[{i}]");
        let sp = r.string(&format!("{p}.species"), None)?;
        let s = species.iter().position(|s| s.name == sp).ok_or_else(|| {
            r.err(
                &format!("{p}.species"),
                &format!("{sp:?}"),
                "names no species declared in [[species]]",
            )
        })?;
        let position = r.vec3(&format!("{p}.position"), None)?;
        for k in 0..3 {
            if !(position[k] >= 0.0 && position[k] < box_length[k]) {
                return Err(r.err(
                    &format!("{p}.position"),
                    &format!("{position:?}"),
                    format!("must lie inside the box [0, L) with L = {box_length:?}"),
                ));
            }
        }
        let body = if r.has(&format!("{p}.body")) {
            let b = r.string(&format!("{p}.body"), None)?;
            if !species[s].frozen {
                return Err(r.err(
                    &format!("{p}.body"),
                    &format!("{b:?}"),
                    "only frozen particles can belong to a body",
                ));
            }
            Some(bodies.iter().position(|x| *x == b).unwrap_or_else(|| {
                bodies.push(b);
                bodies.len() - 1
            }))
        } else if species[s].frozen {
            // A frozen particle without a named body is a body of its own.
            bodies.push(format!("particle{i}"));
            Some(bodies.len() - 1)
        } else {
            None
        };
        particles.push(Placed {
            species: s,
            position,
            body,
        });
    }
    if species.len() > u16::MAX as usize || bodies.len() >= u16::MAX as usize {
        return Err(r.err("species", "", "too many species or bodies (limit 65534)"));
    }

    let kind = r.choice("thermostat.kind", "dpd", &["dpd", "lowe-andersen", "none"])?;
    let lowe = kind == "lowe-andersen";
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
                "",
                format!("does not apply to thermostat.kind = \"{kind}\""),
            ));
        }
    }
    let thermostat = Thermostat {
        gamma: if lowe {
            0.0
        } else {
            r.non_negative("thermostat.gamma", Some(4.5))?
        },
        k: if lowe {
            1.0
        } else {
            r.positive("thermostat.k", Some(1.0))?
        },
        noise: if lowe {
            Noise::Gaussian
        } else {
            match r
                .choice("thermostat.noise", "uniform", &["uniform", "gaussian"])?
                .as_str()
            {
                "gaussian" => Noise::Gaussian,
                _ => Noise::Uniform,
            }
        },
        rate: if lowe {
            r.positive("thermostat.rate", None)?
        } else {
            0.0
        },
        frozen_own_mass: lowe
            && r.choice(
                "thermostat.frozen_mass",
                "species",
                &["species", "infinite"],
            )? == "species",
        kind,
    };

    let forcing = r.choice("forcing.kind", "none", &["none", "reverse-poiseuille"])?;
    let reverse_poiseuille_g = if forcing == "reverse-poiseuille" {
        let g = r.f64("forcing.g", None)?;
        if !g.is_finite() || g == 0.0 {
            return Err(r.err(
                "forcing.g",
                &g.to_string(),
                "must be a finite non-zero number",
            ));
        }
        Some(g)
    } else {
        if r.has("forcing.g") {
            return Err(r.err(
                "forcing.g",
                "",
                "needs forcing.kind = \"reverse-poiseuille\"",
            ));
        }
        None
    };

    let dt = r.positive("run.dt", None)?;
    if lowe && thermostat.rate * dt > 1.0 {
        return Err(r.err(
            "thermostat.rate",
            &thermostat.rate.to_string(),
            format!(
                "Gamma*dt = {} exceeds 1 (it is the exchange probability per step); lower thermostat.rate or run.dt",
                thermostat.rate * dt
            ),
        ));
    }
    if lowe {
        for k in 0..3 {
            if box_length[k] < 4.0 * rc {
                return Err(r.err(
                    "box.length",
                    &format!("{box_length:?}"),
                    format!(
                        "Lowe-Andersen needs every side at least 4 rc = {} (side {k} is {})",
                        4.0 * rc,
                        box_length[k]
                    ),
                ));
            }
        }
    }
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
    };
    if run.steps >= (1u64 << 48) {
        return Err(r.err("run.steps", &run.steps.to_string(), "must be below 2^48"));
    }

    let file = r.string("output.file", Some("dpd-par.h5"))?;
    if file.is_empty() {
        return Err(r.err("output.file", "\"\"", "must not be empty"));
    }
    let default_ckpt = match file.strip_suffix(".h5") {
        Some(stem) => format!("{stem}.checkpoint.h5"),
        None => format!("{file}.checkpoint.h5"),
    };
    let output = Output {
        snapshot_every: r.u64("output.snapshot_every", Some(0))?,
        checkpoint_every: r.u64("output.checkpoint_every", Some(0))?,
        checkpoint: r.string("output.checkpoint", Some(&default_ckpt))?,
        progress_every: r.u64("output.progress_every", Some(0))?,
        file,
    };

    let every = r.u64("observe.every", Some(10))?;
    if every == 0 {
        return Err(r.err("observe.every", "0", "must be >= 1"));
    }
    let msd = if r.has("observe.msd") {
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
        if window / dt < 10.0 * every as f64 {
            return Err(r.err(
                "observe.msd.window",
                &window.to_string(),
                format!(
                    "must span at least 10 samples (10 * observe.every * run.dt = {})",
                    10.0 * every as f64 * dt
                ),
            ));
        }
        Some(Msd {
            window,
            origins,
            fit_from,
        })
    } else {
        None
    };
    let rdf = if r.has("observe.rdf") {
        let r_max = r.positive("observe.rdf.r_max", Some(3.0))?;
        let half = box_length.iter().cloned().fold(f64::INFINITY, f64::min) / 2.0;
        if r_max > half {
            return Err(r.err(
                "observe.rdf.r_max",
                &r_max.to_string(),
                format!("must be at most half the shortest box side ({half})"),
            ));
        }
        let bins = r.u64("observe.rdf.bins", Some(150))? as usize;
        if bins == 0 {
            return Err(r.err("observe.rdf.bins", "0", "must be >= 1"));
        }
        Some(Rdf {
            r_max,
            bins,
            every: r.u64("observe.rdf.every", Some(100))?.max(1),
        })
    } else {
        None
    };
    let viscosity = r.bool("observe.viscosity", reverse_poiseuille_g.is_some())?;
    if viscosity && reverse_poiseuille_g.is_none() {
        return Err(r.err(
            "observe.viscosity",
            "true",
            "needs forcing.kind = \"reverse-poiseuille\"",
        ));
    }
    let profile = if r.has("observe.profile") || viscosity {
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
        if viscosity && axis != 2 {
            return Err(r.err(
                "observe.profile.axis",
                "",
                "the viscosity fit needs the profile along z",
            ));
        }
        Some(Profile { axis, bins })
    } else {
        None
    };
    let has_bodies = !bodies.is_empty();
    let drag = r.bool("observe.drag", has_bodies)?;
    if drag && !has_bodies {
        return Err(r.err(
            "observe.drag",
            "true",
            "needs at least one frozen particle ([[particles]])",
        ));
    }
    let streaming_velocity = r.bool("observe.streaming_velocity", has_bodies)?;
    let reference = if r.has("reference") {
        let rf = FluidReference {
            viscosity: r.positive("reference.viscosity", None)?,
            viscosity_err: r.non_negative("reference.viscosity_err", Some(0.0))?,
            stokes_einstein_radius: r.positive("reference.stokes_einstein_radius", None)?,
            stokes_einstein_radius_err: r
                .non_negative("reference.stokes_einstein_radius_err", Some(0.0))?,
            balance: r.choice("reference.drag", "balance", &["balance", "measured"])? == "balance",
        };
        if !drag || !streaming_velocity {
            return Err(r.err(
                "reference",
                "",
                "normalises the drag on a fixed particle: needs a frozen particle, observe.drag and observe.streaming_velocity",
            ));
        }
        Some(rf)
    } else {
        None
    };
    let observe = Observe {
        every,
        momentum: r.bool("observe.momentum", false)?,
        streaming_velocity,
        drag,
        viscosity,
        msd,
        rdf,
        profile,
        reference,
    };

    Ok(Scene {
        box_length,
        density,
        kt,
        rc,
        species,
        bodies,
        particles,
        initial_velocity,
        thermostat,
        reverse_poiseuille_g,
        run,
        output,
        observe,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str =
        "[box]\nlength = [10, 10, 10]\n[fluid]\ndensity = 3\n[run]\ndt = 0.01\nsteps = 10\n";

    #[test]
    fn minimal_scene_resolves_defaults() {
        let s = parse("m.toml", MIN, &[]).unwrap();
        assert_eq!(s.n_fluid(), 3000);
        assert_eq!(s.run.lambda, 0.65);
        assert_eq!(s.output.checkpoint, "dpd-par.checkpoint.h5");
        assert!(s.observe.msd.is_none() && !s.observe.drag);
    }

    #[test]
    fn errors_name_key_value_rule() {
        let e = parse("m.toml", MIN, &["run.dt=-0.01".into()]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: key 'run.dt' = -0.01: must be a finite number > 0"
        );
        let e = parse("m.toml", "[box\n", &[]).unwrap_err();
        assert!(e.to_string().starts_with("m.toml: malformed TOML"), "{e}");
        let e = parse("m.toml", MIN, &["box.length=[2,10,10]".into()]).unwrap_err();
        assert!(e.rule.contains("at least 3 rc"), "{e}");
        let e = parse("m.toml", MIN, &["fluid.colour=\"red\"".into()]).unwrap_err();
        assert_eq!(e.key, "fluid.colour");
        let e = parse(
            "m.toml",
            &format!("{MIN}[[species]]\nname = \"s\"\nfrozen = true\n[[particles]]\nspecies = \"s\"\nposition = [11, 1, 1]\n"),
            &[],
        )
        .unwrap_err();
        assert_eq!(e.key, "particles[0].position");
    }
}
