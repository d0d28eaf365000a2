"""Every number of the analysis that is not in a run's file, each defined here once.

Eq. 10's Hasimoto coefficient (1.7601) is not among them: the binary writes the one it uses
as /parameters@hasimoto_coefficient, and the analysis reads it from there
(`h5run.hasimoto_coefficient`). Scene parameters (dt, kT, density, box, forces, thermostats)
come from each run's /parameters/resolved_toml or from inputs/fluids/, not from here.
Equations are those of Pan et al., PRE 78, 046706 (2008).
"""
import math

PI = math.pi

# Yeh and Hummer, J. Phys. Chem. B 108, 15873 (2004): D_inf = D_L + 2.8373 kBT/(6 pi mu L)
# for a periodic cube of side L. The same number is Hasimoto's for a sphere taken as F/(6 pi mu
# L): 1.7601 c^(1/3) with c = (4 pi/3)(R/L)^3 is 2.8373 R/L.
YEH_HUMMER = 2.8373

# Table II of the paper as printed there (strings: the tables show the paper's own digits).
PAPER_TABLE2 = {  # fluid: (mu, D, R_SE, Sc)
    1: ("4.291", "0.0609", "0.203", "23.487"),
    2: ("20.96", "0.0119", "0.213", "587.17"),
    3: ("34.81", "0.0074", "0.206", "1567.8"),
    4: ("40.61", "0.0061", "0.214", "2218.9"),
    5: ("64.48", "0.0040", "0.206", "5373.3"),
    6: ("0.848", "0.299", "0.209", "0.945"),
    7: ("1.622", "0.152", "0.215", "3.557"),
}
ALL_FLUIDS = tuple(PAPER_TABLE2)

# table2.sh --quick: (equilibrate, steps, MSD window) of every run, which checks the pipeline.
TABLE2_QUICK = (100, 600, 1.0)

# Fig. 2 / Table III runs: one fixed particle at the centre of a periodic cube of fluid, as in
# the paper (Sec. III B). The diffusion runs of table2.sh (inputs/fluids/*-diffusion.toml),
# whose D gives R_SE, use the same cube: L_D = FIG2_BOX in the finite-size correction.
FIG2_BOX = 10.0
FIG2_DENSITY = 3.0
FIG2_KT = 1.0
FIG2_N_FREE = round(FIG2_DENSITY * FIG2_BOX**3)  # 3000 free particles
FIG2_OBSERVE_EVERY = 10
# Equilibration: 3 momentum-relaxation times for the Lowe-Andersen fluids (started far from
# steady state), 2 for the DPD ones, and at least this many time units.
FIG2_EQUILIBRATE_TAU = {"lowe-andersen": 3, "dpd": 2}
FIG2_EQUILIBRATE_MIN_T = 20.0
# A run stops at --target-error eps or after this many times the predicted length for eps.
FIG2_RUN_MARGIN = 1.3
FIG2_QUICK_STEPS = (100, 400)  # --quick: (equilibrate, steps)
# Fig. 2 (the paper's) drops the Hasimoto correction above this Re.
FIG2_HASIMOTO_RE_MAX = 0.1
# Table III: (Re bound, the paper's difference between R_SE and R_S in %, as printed).
TABLE3_RE_BINS = (("1.0", "4.8"), ("0.1", "1.9"), ("0.01", "1.5"), ("0.005", "0.97"), ("0.002", "0.0"))
# By Peclet number: bounds (the last takes every run), fluid 6 left out (Sc < 1).
TABLE3_PE_BINS = ("3", "10", "30", "1e9")
TABLE3_PE_ALL = 1e8
TABLE3_PE_SKIP_FLUID = 6
# Stokes' drag on a no-slip sphere of radius R_SE: Cs = 6 (Oseen's law adds 3 Re / 16).
STOKES_CS = 6.0
FULL_SLIP_CS = 4.0  # the same sphere with full slip

# validate.sh: fluid 6 (Table II) and its tolerances.
VALIDATE_KT_TOLERANCE = 0.01
VALIDATE_TABLE2_TOLERANCE = 0.03
VALIDATE_FLUID = 6
VALIDATE_DRAG_SIGMAS = 3.0

# la_stability.sh: 60 time units after 10 of equilibration at each (Gamma, dt).
LA_RUN_T = 60.0
LA_EQUILIBRATE_T = 10.0
LA_POINTS = (
    [(g, "0.01") for g in ("5", "10", "25", "50", "75", "100")]
    + [("10", d) for d in ("0.0025", "0.005", "0.02", "0.03", "0.04", "0.05", "0.07", "0.1")]
    + [("5", d) for d in ("0.15", "0.2")]
    + [("150", d) for d in ("0.0025", "0.005", "0.00666")]
)
