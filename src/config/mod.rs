//! Scene files: TOML in, a validated [`Scene`] out. Nothing here knows about MPI or physics
//! kernels; every rule a value must obey is checked here, once, with a one-line error.

pub mod reader;
pub mod restart;
mod sections;
mod validate;

pub use reader::InputError;
use reader::Reader;
use serde::{Serialize, Serializer};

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
    /// The particle's drag slot (frozen particles of a body only): its index among those,
    /// in order. Not part of the scene's record: it follows from the particles.
    #[serde(skip)]
    pub slot: Option<usize>,
}

/// `bodies[i].correction`: how a body's drag is normalised (resolved from its shape and axis
/// against the flow along x unless the scene names it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BodyCorrection {
    /// Two spheres across the flow: Eq. 16, touching Eq. 17.
    PairAcross,
    /// Two spheres along the flow: Eq. 18 and its touching limit.
    PairAlong,
    /// The dynamic shape factor Ks of Eq. 19.
    ShapeFactor,
    /// Drag and torque only.
    None,
}

impl BodyCorrection {
    /// The scene's spelling.
    pub fn name(self) -> &'static str {
        match self {
            BodyCorrection::PairAcross => "pair-across",
            BodyCorrection::PairAlong => "pair-along",
            BodyCorrection::ShapeFactor => "shape-factor",
            BodyCorrection::None => "none",
        }
    }
}

/// `[bonds]` (FENE + repulsive LJ, Eq. 5) and `[angles]` (cosine bending, Eq. 6).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct BondedParams {
    pub k_s: f64,
    pub r_max: f64,
    pub eps: f64,
    pub sigma: f64,
    pub k_b: f64,
}

/// A `[[filaments]]` entry, resolved: beads `first..first + n` of `Scene::particles`,
/// bonded in order, with a bending triple at every inner bead.
#[derive(Clone, Debug, Serialize)]
pub struct Filament {
    pub first: usize,
    pub n: usize,
    pub bond_length: f64,
    pub species: usize,
    pub start: [f64; 3],
    /// Unit direction from the first bead to the last.
    pub direction: [f64; 3],
    /// The driving force on each bead (Eq. 22; the solvent takes -f N_f / N_s each through
    /// the species' body forces), zero when undriven.
    pub force: [f64; 3],
}

/// A `[[bodies]]` entry, resolved: its particles are in `Scene::particles` with its body.
#[derive(Clone, Debug, Serialize)]
pub struct BodyShape {
    pub name: String,
    /// Index into `Scene::bodies`.
    pub body: usize,
    pub shape: crate::bodies::Shape,
    pub n: usize,
    /// Centre spacing of touching spheres, 2 R.
    pub spacing: f64,
    pub centre: [f64; 3],
    /// Unit line of centres (pair, chain) or three-fold axis (hcp).
    pub axis: [f64; 3],
    /// Unit direction normal to the axis toward the aggregate's first in-plane sphere.
    pub in_plane: [f64; 3],
    pub correction: BodyCorrection,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Noise {
    Uniform,
    Gaussian,
}

/// `thermostat.kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThermostatKind {
    /// Pairwise dissipative and random forces (Eqs. 1-4).
    Dpd,
    /// Pairwise velocity exchanges after the step (Lowe-Andersen).
    LoweAndersen,
    /// Conservative forces only (NVE).
    None,
}

impl ThermostatKind {
    /// The scene's spelling.
    pub fn name(self) -> &'static str {
        match self {
            ThermostatKind::Dpd => "dpd",
            ThermostatKind::LoweAndersen => "lowe-andersen",
            ThermostatKind::None => "none",
        }
    }
}

/// `forcing.kind`: an external field on the free particles beyond their species' body force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Forcing {
    None,
    /// +g x for z < Lz/2, -g x above.
    ReversePoiseuille {
        g: f64,
    },
}

impl Forcing {
    pub fn reverse_poiseuille_g(&self) -> Option<f64> {
        match *self {
            Forcing::ReversePoiseuille { g } => Some(g),
            Forcing::None => None,
        }
    }
}

/// The resolved scene keeps the form it has always had: `reverse_poiseuille_g = g`.
fn forcing_as_g<S: Serializer>(f: &Forcing, s: S) -> Result<S::Ok, S::Error> {
    f.reverse_poiseuille_g().serialize(s)
}

#[derive(Clone, Debug, Serialize)]
pub struct Thermostat {
    pub kind: ThermostatKind,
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

/// `walls.reflection`: what a particle that crossed a wall's surface in a step does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reflection {
    /// v -> 2 U_w - v: no slip on average.
    BounceBack,
    /// Only the normal component reversed.
    Specular,
}

/// `walls.boundary`: how the fluid beyond the surface is made up for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallBoundary {
    /// Frozen layers of the equilibrated fluid, nothing more.
    Particles,
    /// The layers' conservative force replaced by a uniform half-space's, with an adaptive
    /// density correction (Pivkin and Karniadakis 2005, 2006).
    Fbc,
    /// The layers' conservative force replaced by one weighted with the fluid's own g(r),
    /// with an adaptive shear force (Fedosov, Pivkin and Karniadakis 2008).
    Ebc,
}

/// Two planar walls normal to z, at z = 0 and z = box.length[2]; x and y stay periodic.
#[derive(Clone, Debug, Serialize)]
pub struct Walls {
    pub boundary: WallBoundary,
    /// Tangential velocities of the lower and upper wall.
    pub lower_velocity: [f64; 3],
    pub upper_velocity: [f64; 3],
    pub reflection: Reflection,
    /// Thickness of each frozen layer beyond the surface (at least rc).
    pub thickness: f64,
    /// Steps of the bulk run whose particles become the frozen layers.
    pub equilibrate: u64,
    /// Density controller (FBC's and EBC's by default): bins over 0 <= h < rc, and the gain
    /// K of its update, force per unit of (n_k - n_{k+1}) / n_interior (0: off).
    pub density_bins: u64,
    pub density_gain: f64,
    /// Shear controller (EBC's by default): range r_s, weight exponent p, and the gain K
    /// (force per unit slip velocity per update; 0: off).
    pub shear_range: f64,
    pub shear_power: f64,
    pub shear_gain: f64,
    /// The near-wall layer's slip length the shear controller compensates (0: the paper's).
    pub slip_length: f64,
    /// Steps between controller updates.
    pub update_every: u64,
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
    /// List builds between slab balances on more than one rank (0: slabs stay equal).
    /// Speed only: no trajectory depends on where the slabs are cut.
    pub balance_every: u64,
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
    /// How U_inf follows from the drag (resolved from the scene when not given).
    pub correction: Option<Correction>,
    /// With walls: the body's distance h from the nearer surface.
    pub height: Option<f64>,
    /// With walls: the undisturbed velocity at the body (U of Eq. 14, u(h) of Eq. 15) and
    /// its error, when it is measured rather than the walls' U or the analytic parabola.
    pub velocity: Option<f64>,
    pub velocity_err: Option<f64>,
}

/// `reference.correction`: the undisturbed velocity U_inf a fixed body's drag is set against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Correction {
    /// Periodic array of spacing L (Eq. 10).
    Hasimoto,
    /// Both walls moving at U, the body at height h (Eq. 14).
    WallUniform,
    /// Plane Poiseuille flow between resting walls, the body at h = H/4 (Eq. 15).
    WallPoiseuille,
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
    /// The bodies given as shapes (`[[bodies]]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub shapes: Vec<BodyShape>,
    /// Bead chains (`[[filaments]]`) and their bonded parameters.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub filaments: Vec<Filament>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bonded: Option<BondedParams>,
    pub particles: Vec<Placed>,
    pub thermostat: Thermostat,
    /// Added to every fluid particle's initial velocity (start a driven flow near its
    /// steady state).
    pub initial_velocity: [f64; 3],
    #[serde(rename = "reverse_poiseuille_g", serialize_with = "forcing_as_g")]
    pub forcing: Forcing,
    pub walls: Option<Walls>,
    pub run: Run,
    pub output: Output,
    pub observe: Observe,
}

impl Scene {
    /// Drag slots: one per frozen particle of a body.
    pub fn n_slots(&self) -> usize {
        self.particles.iter().filter(|p| p.slot.is_some()).count()
    }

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

/// The scene, section by section, then the rules between sections.
fn read_scene(r: &mut Reader) -> Result<Scene, InputError> {
    r.tables(&sections::TABLES)?;
    let fluid = sections::fluid(r)?;
    let s = validate::Sections {
        box_length: sections::box_length(r)?,
        species: sections::species(r, &fluid.species)?,
        particles: sections::particles(r)?,
        bodies: sections::bodies(r)?,
        filaments: sections::filaments(r)?,
        bonded_section: if r.has("bonds") {
            "bonds"
        } else if r.has("angles") {
            "angles"
        } else {
            ""
        },
        bonded: if r.has("bonds") || r.has("angles") || r.has("filaments") {
            Some(sections::bonded(r)?)
        } else {
            None
        },
        thermostat: sections::thermostat(r)?,
        forcing: sections::forcing(r)?,
        run: sections::run(r)?,
        output: sections::output(r)?,
        observe: sections::observe(r)?,
        reference: sections::reference(r)?,
        walls: sections::walls(r)?,
        fluid,
    };
    validate::scene(r, s)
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
