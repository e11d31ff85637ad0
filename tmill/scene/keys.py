"""The scene key table: every section's keys with type, default, unit, range and meaning.

One table validates input (one-line errors naming the dotted key), fills defaults, generates
docs/scenes.md, and defines the fields of the typed sections in :mod:`tmill.scene.model`.
"""

from __future__ import annotations

from tmill.fracture import ENERGIES, SPLITS, ImpactFracture, WeibullStress
from tmill.schema import REQUIRED, Key, table_markdown

#: ``[contact]``: the pair law and its parameters (also the wall material's values).
CONTACT_KEYS: list[Key] = [
    Key(
        "stiffness",
        "float",
        8.0e6,
        "g/s²",
        "normal spring constant Y (force per overlap); hertz_history: k_n in "
        "F_N = √(ξ R_eff)(k_n ξ − m_eff γ_N v_n), g/(cm s²)",
        lo=0.0,
        lo_open=True,
    ),
    Key("gamma_n", "float", 800.0, "1/s", "normal damping γ_N", lo=0.0),
    Key(
        "gamma_t",
        "float",
        3000.0,
        "1/s",
        "tangential damping γ_T (haff_werner: the friction rate; history models: the "
        "tangential dashpot)",
        lo=0.0,
    ),
    Key("mu", "float", 0.5, "", "Coulomb friction coefficient μ", lo=0.0),
    Key(
        "clamp_normal",
        "bool",
        False,
        "",
        "clamp F_N ≥ 0 (the paper's formula is unclamped: slightly attractive at release)",
    ),
    Key(
        "model",
        "choice",
        "haff_werner",
        "",
        "pair law: the paper's spring–dashpot with Haff–Werner friction (no static part), "
        "or LAMMPS gran/hooke/history or gran/hertz/history (tangential spring with "
        "Coulomb truncation; docs/model.md)",
        choices=("haff_werner", "hooke_history", "hertz_history"),
    ),
    Key(
        "stiffness_t",
        "float",
        None,
        "g/s²",
        "tangential spring k_t of the history models (hertz_history: scaled by "
        "√(ξ R_eff) like k_n); default 2/7 of `stiffness`",
        lo=0.0,
    ),
]
#: The contact values a material ([[species]]) or a pair ([[contact_pairs]]) may set; their
#: types, units and ranges are those of the same keys of [contact].
MATERIAL_KEYS = ("stiffness", "stiffness_t", "gamma_n", "gamma_t", "mu")
_MATERIAL_KEYS = [next(k for k in CONTACT_KEYS if k.name == name) for name in MATERIAL_KEYS]
_MEANING = {"stiffness": "normal spring Y", "stiffness_t": "tangential spring k_t",
            "gamma_n": "normal damping γ_N", "gamma_t": "tangential damping γ_T",
            "mu": "friction coefficient μ"}
_KT_DEFAULT = ", else 2/7 of this species' `stiffness`"
_KT_PAIR = "; a pair that sets `stiffness` but not this takes 2/7 of it (unless `contact` sets it)"
_WEIBULL, _IMPACT = WeibullStress(), ImpactFracture()
#: The most pieces one grain may break into (``breakage.fragments``).
MAX_FRAGMENTS = 32

#: ``[breakage]``: grains that break while the mill turns. ``fragments`` is of the kind
#: ``"fractions"`` (an integer k or a list of mass fractions), which tmill.scene.breakage
#: validates; the Weibull and impact keys default to tmill.fracture's models.
BREAKAGE_KEYS: list[Key] = [
    Key("model", "choice", REQUIRED, "", "threshold: a grain breaks when its pressure P_i "
        "reaches `pressure`; weibull: with probability 1 − exp(−h Δt) of the Weibull stress "
        "hazard h (`sigma0` … `thickness`); energy: by the specific energy of the impacts "
        "that ended since the last check, log-normal (`e_inf` … `gamma`; docs/comminution.md)",
        choices=("weibull", "energy", "threshold")),
    Key("check_interval", "float", 0.005, "s", "simulated time between breakage checks "
        "(Δt of the hazard)", lo=0.0, lo_open=True),
    Key("fragments", "fractions", 2, "", f"the pieces of a broken grain: an integer k (2 … "
        f"{MAX_FRAGMENTS}), k equal pieces, or a list of their mass fractions (each > 0, "
        "summing to 1 within 1e-9; normalised); each piece has radius R√f (the parent's area "
        "kept) and is placed inside the parent at a reduced size that must be at least half"),
    Key("min_radius", "float", REQUIRED, "cm", "pieces smaller than this leave the mill as "
        "fines (their mass is recorded); below the largest grain radius", lo=0.0,
        lo_open=True),
    Key("species", "str", None, "", "the material that breaks (a `[[species]]` name); "
        "default: every grain"),
    Key("capacity", "float", 4.0, "", "grain slots the engine holds, × the initial count",
        lo=1.0),
    Key("pressure", "float", 3000.0, "dyn", "threshold: the pressure P_i = Σ_j F^N_ij at "
        "which a grain breaks", lo=0.0, lo_open=True),
    Key("sigma0", "float", _WEIBULL.sigma0, "dyn/cm²", "weibull: scale stress σ₀ of "
        "σ = P_i/(2 R t)", lo=0.0, lo_open=True),
    Key("modulus", "float", _WEIBULL.modulus, "", "weibull: Weibull modulus m", lo=0.0,
        lo_open=True),
    Key("r0", "float", _WEIBULL.r0, "cm", "weibull: reference radius R₀ of the size factor "
        "(R/R₀)^d", lo=0.0, lo_open=True),
    Key("dim", "float", _WEIBULL.dim, "", "weibull: exponent d of the size factor", lo=0.0),
    Key("tau", "float", _WEIBULL.tau, "s", "weibull: time scale τ of the hazard "
        "h = (1/τ)(R/R₀)^d (σ/σ₀)^m", lo=0.0, lo_open=True),
    Key("thickness", "float", _WEIBULL.thickness, "cm", "weibull: disc thickness t of the "
        "stress", lo=0.0, lo_open=True),
    Key("e_inf", "float", _IMPACT.e_inf, "erg/g", "energy: E_∞ of the median fracture energy "
        "E₅₀ = E_∞[1 + (d₀/d)^φ]", lo=0.0, lo_open=True),
    Key("d0", "float", _IMPACT.d0, "cm", "energy: size scale d₀ of E₅₀", lo=0.0),
    Key("phi", "float", _IMPACT.phi, "", "energy: size exponent φ of E₅₀", lo=0.0),
    Key("sigma_ln", "float", _IMPACT.sigma_ln, "", "energy: standard deviation of ln E of "
        "the log-normal fracture energies", lo=0.0, lo_open=True),
    Key("energy", "choice", _IMPACT.energy, "", "energy: the stressing energy of an impact: "
        "½ m_eff v_n² or the energy the contact dissipated", choices=ENERGIES),
    Key("split", "choice", _IMPACT.split, "", "energy: the share of each grain, by "
        "compliance (halves; all of it at a wall) or by centre-of-mass kinetic share",
        choices=SPLITS),
    Key("damage", "bool", _IMPACT.damage, "", "energy: sub-critical impacts weaken the grain "
        "(Tavares–King damage)"),
    Key("gamma", "float", _IMPACT.gamma, "", "energy: damage coefficient γ", lo=0.0,
        lo_open=True),
]

SECTIONS: dict[str, list[Key]] = {
    "grains": [
        Key(
            "count",
            "int",
            None,
            "",
            "number of grains inserted at random (needs `radius`)",
            lo=1,
            hi=5_000_000,
        ),
        Key(
            "radius",
            "range2",
            None,
            "cm",
            "radii drawn uniformly from [min, max]",
            lo=0.0,
            lo_open=True,
        ),
        Key("seed", "int", 0, "", "seed of the insertion (radii and positions)", lo=0),
        Key(
            "region",
            "floats",
            None,
            "cm",
            "insertion box [xmin, ymin, xmax, ymax]; default: the drum",
        ),
        Key("positions", "vec2s", None, "cm", "explicit grain centres [[x, y], ...]"),
        Key(
            "radii", "floats", None, "cm", "explicit radii, one per position", lo=0.0, lo_open=True
        ),
        Key("velocities", "vec2s", None, "cm/s", "explicit initial velocities (default 0)"),
        Key("spins", "floats", None, "rad/s", "explicit initial angular velocities, CCW"),
        Key("density", "float", 2.5, "g/cm³", "material density", lo=0.0, lo_open=True),
        Key(
            "mass_model",
            "choice",
            "disc",
            "",
            "disc: m = ρπR², I = mR²/2 (unit thickness); sphere: m = 4/3 ρπR³, I = 2/5 mR²",
            choices=("disc", "sphere"),
        ),
        Key("allow_overlap", "bool", False, "", "accept overlapping explicit grains (hard cases)"),
    ],
    "species": [
        Key("name", "str", REQUIRED, "",
            "the material's name (letters, digits, _ and -; unique, not \"wall\"), used in "
            "`[[contact_pairs]]`, the run file and the per-species analysis"),
        Key("count", "int", REQUIRED, "", "number of grains of this species", lo=1,
            hi=5_000_000),
        Key("radius", "range2", REQUIRED, "cm", "radii drawn uniformly from [min, max]", lo=0.0,
            lo_open=True),
        Key("density", "float", None, "g/cm³", "material density; default `grains.density`",
            lo=0.0, lo_open=True),
        Key("mass_model", "choice", None, "", "as `grains.mass_model`, which is the default",
            choices=("disc", "sphere")),
        *(Key(k.name, k.kind, None, k.unit, f"{_MEANING[k.name]} of this material; default "
              f"`contact.{k.name}`" + (_KT_DEFAULT if k.name == "stiffness_t" else ""),
              lo=k.lo, lo_open=k.lo_open) for k in _MATERIAL_KEYS),
    ],
    "contact": CONTACT_KEYS,
    "contact_pair": [
        Key("between", "str2", REQUIRED, "",
            'two different materials: species names or "wall" (the drum and straight walls)'),
        *(Key(k.name, k.kind, None, k.unit, f"{_MEANING[k.name]} of this pair; default: the "
              "mixing rule "
              "(with `contact_mixing = \"none\"`: `contact`'s)"
              + (_KT_PAIR if k.name == "stiffness_t" else ""), lo=k.lo, lo_open=k.lo_open)
          for k in _MATERIAL_KEYS),
    ],
    "mill": [
        Key("diameter", "float", 8.0, "cm", "inner diameter D of the drum", lo=0.0, lo_open=True),
        Key("omega", "float", 0.0, "rad/s", "drum angular velocity Ω, counter-clockwise positive"),
    ],
    "lifters": [
        Key("count", "int", REQUIRED, "", "lifter bars, evenly spaced around the shell (0: "
            "none, a smooth drum, e.g. for a study over bar counts)", lo=0, hi=360),
        Key("height", "float", None, "cm", "radial height of a bar above the shell (with "
            "`width`; or give `polygon`)", lo=0.0, lo_open=True),
        Key("width", "float", None, "cm", "width of a bar at the shell", lo=0.0, lo_open=True),
        Key("face_angle", "float", 0.0, "degrees", "angle of both faces from radial: the bar "
            "is a trapezoid narrowing inward (0: a rectangle)", lo=0.0, hi=80.0),
        Key("offset", "float", 0.0, "degrees", "drum-frame angle of the first bar's centre "
            "line from +x at t = 0, counter-clockwise"),
        Key("polygon", "vec2s", None, "cm", "instead of height and width: the first bar as a "
            "convex polygon in the drum frame at t = 0 (repeated `count` times, rotated)"),
    ],
    "liner": [
        Key("profile", "vec2s", REQUIRED, "cm", "one period of the shell's inner outline in the "
            "drum frame at t = 0, counter-clockwise (the polyline from one period's first point "
            "to the next period's)"),
        Key("repeat", "int", 1, "", "periods around the drum: the profile turned by 2πk/repeat, "
            "joined into one closed outline", lo=1, hi=10_000),
    ],
    "wall": [
        Key("point", "vec2", REQUIRED, "cm", "a point on the wall"),
        Key("normal", "vec2", REQUIRED, "", "normal pointing into the grains' side (normalised)"),
    ],
    "gravity": [
        Key("g", "float", 981.0, "cm/s²", "gravitational acceleration along −y", lo=0.0),
    ],
    "integrator": [
        Key(
            "scheme",
            "choice",
            "gear5",
            "",
            "Gear 5th-order predictor–corrector or velocity Verlet",
            choices=("gear5", "verlet"),
        ),
        Key("dt", "float", 5.0e-6, "s", "time step", lo=0.0, lo_open=True),
        Key(
            "gear_c0",
            "float",
            3.0 / 20.0,
            "",
            "Gear corrector c₀: 3/20 for velocity-dependent forces, 3/16 for position-only",
            lo=0.0,
            lo_open=True,
            hi=1.0,
        ),
        Key(
            "crossing_correction",
            "bool",
            True,
            "",
            "correct the step in which a contact starts or ends for the force's jump there "
            "(docs/model.md); false: plain sampling, first-order in dt",
        ),
    ],
    "run": [
        Key("settle_time", "float", 0.5, "s", "drum at rest, grains settle (not recorded)", lo=0.0),
        Key("spinup_time", "float", 1.0, "s", "drum rotating, not recorded", lo=0.0),
        Key("measure_time", "float", 2.0, "s", "drum rotating, frames recorded", lo=0.0),
        Key(
            "frame_interval",
            "float",
            0.01,
            "s",
            "simulated time between recorded frames",
            lo=0.0,
            lo_open=True,
        ),
    ],
    "output": [
        Key("velocity", "bool", True, "", "record grain velocities"),
        Key("angle", "bool", True, "", "record grain angles"),
        Key("omega", "bool", True, "", "record grain angular velocities"),
        Key("contacts", "bool", True, "", "record the contact list (i, j, F_N, F_T) per frame"),
        Key(
            "checkpoint_interval",
            "float",
            30.0,
            "s (wall clock)",
            "longest gap between checkpoints; the first comes after 2 s of stepping and the "
            "gaps double up to this (0: at every frame)",
            lo=0.0,
        ),
        Key("collisions", "bool", False, "",
            "record every contact from first touch to release (impact speeds, peak force, "
            "dissipated energy) between frames"),
        Key("wear", "bool", False, "",
            "accumulate the sliding work Σ|F_N||g_t|Δt on the shell sectors and the lifter "
            "faces (docs/model.md, liner wear)"),
        Key("wear_sectors", "int", 72, "", "shell sectors of the wear record", lo=1,
            hi=100_000),
    ],
    "engine": [
        Key(
            "skin",
            "float",
            None,
            "cm",
            "Verlet-list skin; default 1.6 × smallest radius",
            lo=0.0,
            lo_open=True,
        ),
        Key(
            "steps_per_call", "int", 200, "", "steps fused into one kernel call", lo=1, hi=1_000_000
        ),
        Key(
            "guard_overlap",
            "float",
            0.5,
            "",
            "stop when an overlap exceeds this fraction of the smaller radius "
            "(impacts at 250 cm/s reach ~0.3)",
            lo=0.0,
            lo_open=True,
            hi=2.0,
        ),
        Key(
            "parallel",
            "choice",
            "auto",
            "",
            "the parallel step (threads, GPUs; bitwise reproducible for any thread count) or "
            "the serial one; auto: parallel on GPUs and from engine.parallel_min_n grains on",
            choices=("auto", "on", "off"),
        ),
        Key("parallel_min_n", "int", 10_000, "", "auto switches to the parallel step from here",
            lo=1),
        Key(
            "spatial_sort",
            "bool",
            True,
            "",
            "reorder grains by cell at every list build, for memory locality (results are "
            "reported in the scene's grain order either way)",
        ),
        Key(
            "list_sizing",
            "choice",
            "auto",
            "",
            "size the Verlet list (and the arrays beside it) by a packing bound, or by the "
            "pairs measured with engine.list_headroom, grown when they outgrow it; auto: "
            "measured from 10000 grains on",
            choices=("auto", "bound", "measured"),
        ),
        Key("list_headroom", "float", 1.5, "",
            "measured list sizing: slots per measured pair (at least 4 pairs per grain)",
            lo=1.0, lo_open=True),
    ],
    "breakage": BREAKAGE_KEYS,
}
#: ``contact_mixing``, a top-level key: how the pairs that ``[[contact_pairs]]`` does not list
#: get their contact values (docs/model.md, "Two or more materials").
MIXING = Key(
    "contact_mixing",
    "choice",
    "series_geometric",
    "",
    "series_geometric: stiffnesses as two half-springs in series, 2k₁k₂/(k₁+k₂); damping rates "
    "and μ as geometric means √(x₁x₂); none: no rule, every pair of two different materials "
    "must be listed in `[[contact_pairs]]`",
    choices=("series_geometric", "none"),
)
#: Top-level keys holding an array of tables → the section of SECTIONS for one entry.
ARRAY_SECTIONS = {"walls": "wall", "species": "species", "contact_pairs": "contact_pair"}
TOP_KEYS = (
    "name",
    "description",
    "extends",
    "grains",
    "species",
    "contact",
    "contact_pairs",
    "contact_mixing",
    "mill",
    "walls",
    "gravity",
    "integrator",
    "run",
    "output",
    "engine",
    "breakage",
)
OPTIONAL_TABLES = ("mill", "breakage")  # absent table = feature absent
#: Optional tables inside a table: section → the table holding it (``[mill.lifters]``).
SUB_TABLES = {"lifters": "mill", "liner": "mill"}


def schema_markdown() -> str:
    """docs/scenes.md, generated from SECTIONS (a test checks that the file is current)."""
    intro = {
        "grains": "Either random insertion (`count`, `radius`, `seed`, optional `region`) or "
        "explicit grains (`positions`, `radii`, optional `velocities`, `spins`). With "
        "`[[species]]` the grains come from the species tables: `[grains]` then gives only "
        "`seed`, `region` and the default `density` and `mass_model`.",
        "species": "Optional: two or more materials (e.g. steel balls and ore), one table each. "
        "All species are inserted together at random, without overlap, from `grains.seed`; "
        "grains are stored species by species, in table order, and each grain's species is "
        "in the run file. `contact.model` and `contact.clamp_normal` stay global; the five "
        "contact values below are this material's, used for its own pairs and mixed for the "
        "others (`[[contact_pairs]]`).",
        "contact": "The pair law of every contact, and the values of the walls' material "
        '(`"wall"` in `[[contact_pairs]]`).',
        "contact_pair": "Optional, with `[[species]]`: the contact values of a pair of two "
        "different materials. Pairs not listed, and values a listed pair leaves out, follow the "
        f"top-level key `{MIXING.name}`: `\"series_geometric\"` (default) mixes the two "
        "materials' values, stiffnesses as two half-springs in series, 2k₁k₂/(k₁+k₂), damping "
        "rates and μ as geometric means √(x₁x₂); `\"none\"` mixes nothing: every pair of two "
        "different materials that can touch must be listed (a missing one is named in the "
        "error), and the values it leaves out are `[contact]`'s. A pair of one species takes "
        "that species' values (set them in its `[[species]]` table). docs/model.md gives the "
        "reasons for the rule.",
        "mill": "Optional: a scene without `[mill]` has no drum.",
        "lifters": "Optional, inside `[mill]`: lifter bars that turn with the drum (the "
        "scene's contact law, m_eff = m_i, the bar's surface velocity Ω ẑ × r at the contact "
        "point). Either `height` and `width` (and `face_angle`), or `polygon`. A grain may "
        "touch one bar at a time: neighbouring bars must leave a gap wider than the largest "
        "grain diameter plus the list skin.",
        "liner": "Optional, inside `[mill]`: a profiled shell (a closed polyline in the drum "
        "frame, turning with it) in place of the circle of `diameter`, which must enclose it. "
        "Segments not next to each other must stay more than the largest grain diameter apart, "
        "so a grain touches at most two, and those next to each other.",
        "wall": "Each `[[walls]]` entry is a straight, static wall with the same contact law "
        "(m_eff = m_i).",
        "run": "Times are converted once to integer step counts (rounded to the nearest step).",
        "breakage": "Optional: grains break while the mill turns (without the table they never "
        "do). Every `check_interval` each grain that may break is tested by `model`; a broken "
        "grain becomes `fragments` pieces of mass M·f, placed inside it at radius s·R√f (one "
        "factor s for all, the largest at which they fit: 0.71 for 2 equal pieces, 0.83 for "
        "4; the missing area becomes pore space, the mass is kept); pieces below `min_radius` "
        "leave as fines. The Weibull "
        "keys serve `model = \"weibull\"`, `pressure` serves `\"threshold\"`, the keys from "
        "`e_inf` on serve `\"energy\"` (the engine records the impacts itself); the defaults "
        "are those of the analysis (`tmill analyze`, docs/comminution.md).",
    }
    titles = {name: f"[[{top}]]" for top, name in ARRAY_SECTIONS.items()}
    titles.update({name: f"[{top}.{name}]" for name, top in SUB_TABLES.items()})
    parts = [
        "# Scene reference\n",
        "Generated from `tmill/scene/keys.py` (`python -m tmill.scene > docs/scenes.md`); a test "
        "keeps it current. Units are cgs. Top-level keys: `name` (string, default the file name), "
        "`description`, `extends` (a base scene file, relative to this one; tables merge key by "
        f"key), `{MIXING.name}` (see `[[contact_pairs]]`), and the tables below. Unknown keys are "
        "errors.\n",
    ]
    for section, keys in SECTIONS.items():
        title = titles.get(section, f"[{section}]")
        parts.append(table_markdown(title, keys, intro.get(section, "")))
    return "\n".join(parts)
