"""``modelDescription.xml`` (FMI 2.0 and 3.0) of the spin model and the variable layout it shares with the C wrappers.

Variables, all Real / Float64, value reference = position in the FMI 2.0 ModelVariables - 1 (the
VR_* ranges of spin_fmu_core.h; FMI 3.0 lists ``time`` first, same value references):

============ ============================= ==================== ============================
VR           names                         causality            notes
============ ============================= ==================== ============================
0-12         states (``STATE_NAMES``)      local, continuous    initial = calculated (from x0_*)
13-25        der(state)                    local, continuous    derivative of the state
26-29        de, dr, da, thrust            input, continuous    min/max = the aircraft's limits
30-59        outputs (``OUTPUT_NAMES``)    output, continuous
60-72        x0_<state>                    parameter, fixed     initial state
73           rk4_step                      parameter, fixed     co-simulation RK4 step, s
74           time                          independent          s
============ ============================= ==================== ============================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

from ..dynamics import CONTROL_NAMES, CONTROL_UNITS, OUTPUT_NAMES, STATE_NAMES, STATE_UNITS
from ..units import DEG, FT, G0, KT

NX, NU, NY = len(STATE_NAMES), len(CONTROL_NAMES), len(OUTPUT_NAMES)
VR_X, VR_DX, VR_U, VR_Y = 0, NX, 2 * NX, 2 * NX + NU
VR_X0 = VR_Y + NY
VR_STEP = VR_X0 + NX
VR_TIME = VR_STEP + 1

#: spin_ocp unit spelling -> FMI unit name
FMI_UNIT = {"mps": "m/s", "rad": "rad", "radps": "rad/s", "m": "m", "N": "N", "Pa": "Pa", "s": "s",
            "g": "1", "": "1"}

#: FMI UnitDefinitions: name -> (base-unit exponents, [(display unit, factor)])
UNIT_DEFINITIONS = {
    "m/s": ({"m": 1, "s": -1}, [("kt", 1 / KT)]),
    "rad": ({"rad": 1}, [("deg", 1 / DEG)]),
    "rad/s": ({"rad": 1, "s": -1}, [("deg/s", 1 / DEG)]),
    "m": ({"m": 1}, [("ft", 1 / FT)]),
    "N": ({"kg": 1, "m": 1, "s": -2}, []),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, []),
    "s": ({"s": 1}, []),
    "m/s2": ({"m": 1, "s": -2}, []),
    "rad/s2": ({"rad": 1, "s": -2}, []),
    "1/s": ({"s": -1}, []),
    "1": ({}, []),
}

STATE_TEXT = {
    "V": "true airspeed", "alpha": "angle of attack", "beta": "sideslip angle",
    "p": "body roll rate", "q": "body pitch rate", "r": "body yaw rate",
    "q0": "attitude quaternion, scalar part (NED to body)", "q1": "attitude quaternion, x part",
    "q2": "attitude quaternion, y part", "q3": "attitude quaternion, z part",
    "north": "position north", "east": "position east", "altitude": "altitude above sea level",
}
CONTROL_TEXT = {"de": "elevator, positive trailing edge down",
                "dr": "rudder, positive trailing edge to port (negative: starboard spin)",
                "da": "aileron, positive right aileron down", "thrust": "thrust along body x"}
OUTPUT_TEXT = {
    "omega_star": "non-dimensional spin rate Omega b / (2 V)", "Omega": "spin rate about the flight path",
    "omega_residual": "residual of the alpha-dot fixed point", "alpha_dot": "rate of angle of attack",
    "beta_dot": "rate of sideslip", "phi": "Euler roll angle", "theta": "Euler pitch angle",
    "psi": "Euler heading", "gamma": "flight-path angle", "track": "track angle",
    "nz": f"load factor along -z body, multiples of g0 = {G0} m/s2", "ny": "load factor along y body, multiples of g0",
    "nx": "load factor along x body, multiples of g0", "qbar": "dynamic pressure",
    "p_rot": "rotary part of p", "q_rot": "rotary part of q", "r_rot": "rotary part of r",
    "p_dist": "disturbance part of p", "q_dist": "disturbance part of q", "r_dist": "disturbance part of r",
    "Cx": "body x force coefficient", "Cy": "body y force coefficient", "Cz": "body z force coefficient",
    "Cl": "rolling moment coefficient", "Cm": "pitching moment coefficient", "Cn": "yawing moment coefficient",
    "CL": "lift coefficient", "CD": "drag coefficient", "quat_norm": "norm of the attitude quaternion",
    "sink_rate": "rate of descent",
}

#: nominal magnitudes of the states (FMI nominal; FMPy's CVODE scales its absolute tolerance with them)
STATE_NOMINAL = {"V": 50.0, "alpha": 1.0, "beta": 1.0, "p": 1.0, "q": 1.0, "r": 1.0, "q0": 1.0, "q1": 1.0,
                 "q2": 1.0, "q3": 1.0, "north": 1000.0, "east": 1000.0, "altitude": 1000.0}


def output_units():
    """FMI unit of each output, in ``OUTPUT_NAMES`` order."""
    from ..codegen import OUTPUT_UNITS

    return [FMI_UNIT[OUTPUT_UNITS[n]] for n in OUTPUT_NAMES]


@dataclass(frozen=True)
class Variable:
    """One ScalarVariable of the model description."""

    name: str
    vr: int
    causality: str
    variability: str
    unit: str
    description: str
    initial: str | None = None
    start: float | None = None
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    derivative: int | None = None  #: 1-based index of the state this is the derivative of


def variables(x0, u0, u_min, u_max, step):
    """All variables in value-reference order (see the module table)."""
    su = [FMI_UNIT[un] for un in STATE_UNITS]
    out = [Variable(n, VR_X + i, "local", "continuous", su[i], STATE_TEXT[n], initial="calculated",
                    nominal=STATE_NOMINAL[n]) for i, n in enumerate(STATE_NAMES)]
    out += [Variable(f"der({n})", VR_DX + i, "local", "continuous", _der_unit(su[i]), f"time derivative of {n}",
                     initial="calculated", derivative=VR_X + i + 1) for i, n in enumerate(STATE_NAMES)]
    out += [Variable(n, VR_U + i, "input", "continuous", FMI_UNIT[CONTROL_UNITS[i]], CONTROL_TEXT[n],
                     start=u0[i], min=u_min[i], max=u_max[i]) for i, n in enumerate(CONTROL_NAMES)]
    out += [Variable(n, VR_Y + i, "output", "continuous", un, OUTPUT_TEXT[n])
            for i, (n, un) in enumerate(zip(OUTPUT_NAMES, output_units()))]
    out += [Variable(f"x0_{n}", VR_X0 + i, "parameter", "fixed", su[i], f"initial {STATE_TEXT[n]}"
                     + (" (the quaternion is normalised at initialisation)" if n.startswith("q") and len(n) == 2 else ""),
                     initial="exact", start=x0[i]) for i, n in enumerate(STATE_NAMES)]
    out.append(Variable("rk4_step", VR_STEP, "parameter", "fixed", "s",
                        "co-simulation: largest classical RK4 step inside fmi2DoStep; a communication step "
                        "is split into equal substeps no longer than this (model exchange ignores it)",
                        initial="exact", start=step))
    out.append(Variable("time", VR_TIME, "independent", "continuous", "s", "simulation time"))
    return out


def _der_unit(unit):
    """FMI unit of the time derivative of a state in ``unit``."""
    return {"m/s": "m/s2", "rad": "rad/s", "rad/s": "rad/s2", "m": "m/s", "1": "1/s"}[unit]


def _num(v):
    return repr(float(v)) if math.isfinite(v) else "0"


def _shared_sections(step):
    """Unit definitions, log categories and the default experiment: the same in FMI 2.0 and 3.0."""
    lines = ["  <UnitDefinitions>"]
    for name, (base, display) in UNIT_DEFINITIONS.items():
        b = _attrs([(k, v) for k, v in base.items()])
        disp = "".join(f'<DisplayUnit name="{escape(d)}" factor="{f!r}"/>' for d, f in display)
        lines.append(f'    <Unit name="{escape(name)}"><BaseUnit{" " + b if b else ""}/>{disp}</Unit>')
    lines.append("  </UnitDefinitions>")
    lines.append('  <LogCategories>\n    <Category name="logStatusError" description="errors: bad input, '
                 'non-finite model values, calls in the wrong state"/>\n  </LogCategories>')
    lines.append(f'  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-08" stepSize="{step!r}"/>')
    return lines


def _attrs(pairs):
    return " ".join(f"{k}={quoteattr(str(v))}" for k, v in pairs if v is not None)


def model_description(*, model_identifier, guid, description, copyright, licence, author, x0, u0, u_min,
                      u_max, step, kinds, directional, source_files, generation_tool):
    """The modelDescription.xml text (FMI 2.0) for ``kinds`` in {'me', 'cs'}."""
    vs = variables(x0, u0, u_min, u_max, step)
    head = _attrs([("fmiVersion", "2.0"), ("modelName", model_identifier), ("guid", guid),
                   ("description", description), ("author", author), ("copyright", copyright),
                   ("license", licence), ("generationTool", generation_tool),
                   ("variableNamingConvention", "structured"), ("numberOfEventIndicators", "0")])
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<fmiModelDescription {head}>"]
    files = "".join(f'\n      <File name="{escape(f)}"/>' for f in source_files)
    dd = "true" if directional else "false"
    if "me" in kinds:
        lines.append(f'  <ModelExchange modelIdentifier="{model_identifier}" completedIntegratorStepNotNeeded="true" '
                     f'canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
                     f'providesDirectionalDerivative="{dd}">\n    <SourceFiles>{files}\n    </SourceFiles>\n'
                     "  </ModelExchange>")
    if "cs" in kinds:
        lines.append(f'  <CoSimulation modelIdentifier="{model_identifier}" canHandleVariableCommunicationStepSize="true" '
                     'canInterpolateInputs="true" maxOutputDerivativeOrder="0" canGetAndSetFMUstate="false" '
                     f'canSerializeFMUstate="false" providesDirectionalDerivative="{dd}">\n'
                     f"    <SourceFiles>{files}\n    </SourceFiles>\n  </CoSimulation>")
    lines += _shared_sections(step)
    lines.append("  <ModelVariables>")
    for v in vs:
        lines.append(_scalar_variable(v))
    lines.append("  </ModelVariables>")
    lines.append(_model_structure(vs))
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def _scalar_variable(v):
    head = _attrs([("name", v.name), ("valueReference", v.vr), ("description", v.description),
                   ("causality", v.causality), ("variability", v.variability), ("initial", v.initial)])
    display = UNIT_DEFINITIONS.get(v.unit, ({}, []))[1]
    real = _attrs([("unit", v.unit), ("displayUnit", display[0][0] if display else None),
                   ("derivative", v.derivative),
                   ("start", _num(v.start) if v.start is not None else None),
                   ("min", _num(v.min) if v.min is not None else None),
                   ("max", _num(v.max) if v.max is not None else None),
                   ("nominal", _num(v.nominal) if v.nominal is not None else None)])
    return f"    <!-- {v.vr + 1} --><ScalarVariable {head}><Real {real}/></ScalarVariable>"


def _model_structure(vs):
    idx = {v.name: v.vr + 1 for v in vs}
    outs = [idx[n] for n in OUTPUT_NAMES]
    ders = [idx[f"der({n})"] for n in STATE_NAMES]
    initial = sorted([idx[n] for n in STATE_NAMES] + ders + outs)

    def block(tag, items):
        return f"    <{tag}>\n" + "".join(f'      <Unknown index="{i}"/>\n' for i in items) + f"    </{tag}>\n"

    return ("  <ModelStructure>\n" + block("Outputs", outs) + block("Derivatives", ders)
            + block("InitialUnknowns", initial) + "  </ModelStructure>")


def config_header(*, guid, x0, u0, u_min, u_max, step, kinds, directional, input_tol):
    """``spin_fmu_config.h``: the numbers the C wrapper needs, consistent with the XML."""
    def arr(vals):
        return "{" + ", ".join(f"{float(v):.17g}" for v in vals) + "}"

    def strs(vals):
        return "{" + ", ".join(f'"{s}"' for s in vals) + "}"

    return f"""/* spin_fmu_config.h -- generated by spin_ocp.fmu; consistent with modelDescription.xml. Do not edit. */
#ifndef SPIN_FMU_CONFIG_H
#define SPIN_FMU_CONFIG_H
#define SPIN_FMU_GUID "{guid}"
#define SPIN_FMU_HAS_ME {int('me' in kinds)}
#define SPIN_FMU_HAS_CS {int('cs' in kinds)}
#define SPIN_FMU_HAS_FWD {int(bool(directional))}
#define SPIN_FMU_NX {NX}
#define SPIN_FMU_NU {NU}
#define SPIN_FMU_NY {NY}
#define VR_X {VR_X}
#define VR_DX {VR_DX}
#define VR_U {VR_U}
#define VR_Y {VR_Y}
#define VR_X0 {VR_X0}
#define VR_STEP {VR_STEP}
#define VR_TIME {VR_TIME}
#define SPIN_FMU_STEP_START {float(step)!r}
#define SPIN_FMU_INPUT_TOL {float(input_tol)!r} /* inputs may exceed min/max by this (rounding of rad) */
static const double SPIN_FMU_X0_START[SPIN_FMU_NX] = {arr(x0)};
static const double SPIN_FMU_X_NOMINAL[SPIN_FMU_NX] = {arr(STATE_NOMINAL[n] for n in STATE_NAMES)};
static const double SPIN_FMU_U_START[SPIN_FMU_NU] = {arr(u0)};
static const double SPIN_FMU_U_MIN[SPIN_FMU_NU] = {arr(u_min)};
static const double SPIN_FMU_U_MAX[SPIN_FMU_NU] = {arr(u_max)};
static const char* const SPIN_FMU_U_NAMES[SPIN_FMU_NU] = {strs(CONTROL_NAMES)};
static const char* const SPIN_FMU_U_UNITS[SPIN_FMU_NU] = {strs(FMI_UNIT[u] for u in CONTROL_UNITS)};
#endif
"""


# --------------------------------------------------------------------------------------- FMI 3.0
def model_description_fmi3(*, model_identifier, guid, description, copyright, licence, author, x0, u0, u_min,
                           u_max, step, kinds, directional, generation_tool, **_):
    """The modelDescription.xml text (FMI 3.0) for ``kinds`` in {'me', 'cs'}: the same variables
    (Float64, same value references), ``time`` as the independent variable."""
    vs = variables(x0, u0, u_min, u_max, step)
    head = _attrs([("fmiVersion", "3.0"), ("modelName", model_identifier), ("instantiationToken", guid),
                   ("description", description), ("author", author), ("copyright", copyright),
                   ("license", licence), ("generationTool", generation_tool),
                   ("variableNamingConvention", "structured")])
    dd = "true" if directional else "false"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<fmiModelDescription {head}>"]
    if "me" in kinds:
        lines.append(f'  <ModelExchange modelIdentifier="{model_identifier}" needsCompletedIntegratorStep="false" '
                     f'canGetAndSetFMUState="false" canSerializeFMUState="false" providesDirectionalDerivatives="{dd}"/>')
    if "cs" in kinds:
        lines.append(f'  <CoSimulation modelIdentifier="{model_identifier}" canHandleVariableCommunicationStepSize="true" '
                     'maxOutputDerivativeOrder="0" canGetAndSetFMUState="false" canSerializeFMUState="false" '
                     f'providesDirectionalDerivatives="{dd}" hasEventMode="false"/>')
    lines += _shared_sections(step)
    lines.append("  <ModelVariables>")
    for v in sorted(vs, key=lambda v: v.causality != "independent"):
        lines.append(_float64_variable(v))
    lines.append("  </ModelVariables>")
    by = {v.name: v.vr for v in vs}
    outs = [by[n] for n in OUTPUT_NAMES]
    ders = [by[f"der({n})"] for n in STATE_NAMES]
    initial = outs + ders + [by[n] for n in STATE_NAMES]
    lines.append("  <ModelStructure>")
    lines += [f'    <Output valueReference="{r}"/>' for r in outs]
    lines += [f'    <ContinuousStateDerivative valueReference="{r}"/>' for r in ders]
    lines += [f'    <InitialUnknown valueReference="{r}"/>' for r in sorted(initial)]
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def _float64_variable(v):
    display = UNIT_DEFINITIONS.get(v.unit, ({}, []))[1]
    attrs = _attrs([("name", v.name), ("valueReference", v.vr), ("description", v.description),
                    ("causality", v.causality), ("variability", v.variability), ("initial", v.initial),
                    ("unit", v.unit), ("displayUnit", display[0][0] if display else None),
                    ("derivative", v.derivative - 1 if v.derivative is not None else None),
                    ("start", _num(v.start) if v.start is not None else None),
                    ("min", _num(v.min) if v.min is not None else None),
                    ("max", _num(v.max) if v.max is not None else None),
                    ("nominal", _num(v.nominal) if v.nominal is not None else None)])
    return f"    <Float64 {attrs}/>"


def build_description_fmi3(model_identifier, source_files):
    """``sources/buildDescription.xml`` (FMI 3.0): how to compile the sources."""
    files = "".join(f'\n      <SourceFile name="{escape(f)}"/>' for f in source_files)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{model_identifier}">
    <SourceFileSet language="C99">{files}
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""
