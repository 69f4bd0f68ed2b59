"""Build ``A.fmu``: generated C of the dynamics, spin_ocp's FMI 2.0 / 3.0 wrapper, modelDescription.xml, binary.

Stages of :func:`build_fmu`: check the request -> CasADi functions (``spin_f``, ``spin_outputs``
of :class:`~spin_ocp.dynamics.SpinModel`, named as in :mod:`spin_ocp.codegen`, and their
forward derivatives; and the fast ``spin_f_fast`` of :mod:`spin_ocp.codegen_fast` for the
co-simulation RK4 substeps) -> C code into a staging folder ``sources/`` -> modelDescription.xml, documentation, licences -> gcc builds
``binaries/<platform>/<id>.so`` from exactly those sources -> zip.

The generated Jacobian of :mod:`spin_ocp.codegen` (``spin_f_jac``, 13x17 dense) is not used:
fmi2GetDirectionalDerivative wants one direction at a time, which CasADi's forward mode gives
directly, and its C compiles in about half the time of the dense Jacobian's.
"""

from __future__ import annotations

import hashlib
import math
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

from ..results import output_dir
from . import description as md
from .provenance import FmuError, documentation_html, read_provenance

HERE = Path(__file__).parent
CORE = HERE / "spin_fmu_core.h"
#: per FMI version: wrapper, standard headers, header licence
VERSIONS = {
    "2": {"wrapper": HERE / "fmi2_wrapper.c", "licence": HERE / "fmi2" / "LICENSE.txt",
          "headers": tuple(HERE / "fmi2" / n for n in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"))},
    "3": {"wrapper": HERE / "fmi3_wrapper.c", "licence": HERE / "fmi3" / "LICENSE.txt",
          "headers": tuple(HERE / "fmi3" / n for n in ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"))},
}
SOURCES = ("spin_fmu.c", "spin_fmu_model.c", "spin_ocp_fast.c")  # the last: co-simulation's RK4 f
MODEL_BASENAME = "spin_fmu_model"
KINDS = {"me": ("me",), "cs": ("cs",), "both": ("me", "cs")}
#: default largest RK4 substep of a co-simulation step, s (see the README's measured agreement)
DEFAULT_STEP_S = 1e-3
#: inputs may exceed their declared min/max by this (rad/N): rounding of degrees converted to rad
INPUT_TOL = 1e-9
CFLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=")


def fmi_platform(version="2") -> tuple[str, str]:
    """(binaries/ folder for FMI ``version``, shared-library suffix) of this machine; FmuError where not supported."""
    system, machine = platform.system(), platform.machine().lower()
    arch = {"x86_64": "x86_64", "amd64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine)
    if system == "Linux" and arch == "x86_64":
        return ("linux64" if version == "2" else "x86_64-linux"), ".so"
    if system == "Darwin" and arch is not None:
        return ("darwin64" if version == "2" else f"{arch}-darwin"), ".dylib"
    raise FmuError(f"building the FMU binary on {system} {machine} is not supported (FMI names x86_64 "
                   "Linux and macOS binaries here); build on one of those, or compile the FMU's sources/ yourself")


def model_identifier(aircraft) -> str:
    """A C identifier from the aircraft name (the FMU's modelIdentifier and file stem)."""
    ident = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in aircraft.name)
    return ident if ident and not ident[0].isdigit() else "spin_" + ident


def build_fmu(aircraft, out_dir, *, fmi_version=2, kind="both", x0=None, u0=None, step=DEFAULT_STEP_S,
              directional=True, force=False, keep_build=None) -> Path:
    """Write ``out_dir/<aircraft>.fmu`` (FMI ``fmi_version`` 2 or 3, ``kind`` 'me', 'cs' or 'both'); returns its path.

    ``x0`` (13, SI/rad) and ``u0`` (4) are the start values of the initial-state parameters and
    inputs (default: :func:`spin_ocp.codegen.example_initial_state`, a developed spin at 3000 m);
    ``step`` (s) is the default co-simulation RK4 substep; ``directional`` adds exact directional
    derivatives (forward-mode C, about 4x the code). ``keep_build`` (a folder) keeps the unzipped
    tree. Refuses to overwrite an existing FMU unless ``force``. FMI 3.0 co-simulation holds the
    inputs over a step (FMI 3.0 has no input derivatives).
    """
    version, kinds = _check_request(fmi_version, kind, step)
    ident = model_identifier(aircraft)
    out = output_dir(out_dir, (ident + ".fmu",), force)
    x0, u0 = _initial(aircraft, x0, u0)
    u_min, u_max = _input_limits(aircraft, u0)
    prov = read_provenance(aircraft)
    cfg = dict(x0=x0, u0=u0, u_min=u_min, u_max=u_max, step=step, kinds=kinds, directional=directional)
    with tempfile.TemporaryDirectory(prefix="spin_fmu_") as tmp:
        root = _staging(keep_build, tmp)
        cfg["guid"] = _write_sources(root / "sources", aircraft, ident, version, cfg)
        plat, suffix = fmi_platform(version)
        command = _compile_command(ident + suffix)
        _write_documentation(root, prov, ident, kinds, directional, step, " ".join(command), version)
        _write_description(root, ident, version, prov, cfg)
        _compile(root / "sources", command, root / "binaries" / plat / (ident + suffix))
        return _zip(root, out / (ident + ".fmu"))


# ------------------------------------------------------------------------------------------ stages
def _check_request(fmi_version, kind, step):
    version = str(fmi_version)
    if version not in VERSIONS:
        raise FmuError(f"unknown FMI version {fmi_version!r}; choose 2 or 3")
    if kind not in KINDS:
        raise FmuError(f"unknown FMU kind {kind!r}; choose 'me' (model exchange), 'cs' (co-simulation) or 'both'")
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise FmuError(f"co-simulation RK4 step {step!r} s must be a positive number")
    return version, KINDS[kind]


def _initial(aircraft, x0, u0):
    import numpy as np

    from ..codegen import example_initial_state

    if x0 is None or u0 is None:
        ex, eu = example_initial_state(aircraft)
        x0 = ex if x0 is None else x0
        u0 = eu if u0 is None else u0
    x0, u0 = np.asarray(x0, float).ravel(), np.asarray(u0, float).ravel()
    if x0.size != md.NX or u0.size != md.NU or not (np.all(np.isfinite(x0)) and np.all(np.isfinite(u0))):
        raise FmuError(f"initial state x0 needs {md.NX} finite numbers and u0 {md.NU}; got {x0.size} and {u0.size}")
    if np.linalg.norm(x0[6:10]) < 1e-6:
        raise FmuError("initial quaternion x0[6:10] is zero; give a unit quaternion (scalar first)")
    return [float(v) for v in x0], [float(v) for v in u0]


def _input_limits(aircraft, u0):
    """(min, max) of the inputs from the aircraft's control and thrust limits; ``u0`` must lie inside."""
    lim = aircraft.controls.limits
    u_min = [lim["de"][0], lim["dr"][0], lim["da"][0], 0.0]
    u_max = [lim["de"][1], lim["dr"][1], lim["da"][1], float(aircraft.thrust.max_N)]
    for i, name in enumerate(("de", "dr", "da", "thrust")):
        if not u_min[i] - INPUT_TOL <= u0[i] <= u_max[i] + INPUT_TOL:
            raise FmuError(f"start value of input {name} = {u0[i]:.6g} is outside its limits "
                           f"[{u_min[i]:.6g}, {u_max[i]:.6g}] of {aircraft.name}; give u0 inside them")
    return u_min, u_max


def _staging(keep_build, tmp):
    root = Path(keep_build) if keep_build is not None else Path(tmp)
    if keep_build is not None and root.exists() and any(root.iterdir()):
        raise FmuError(f"keep_build folder {root} is not empty; give a new or empty folder")
    return root


def _write_sources(src, aircraft, ident, version, cfg):
    """Model C, config header, wrapper, core and FMI headers into ``src``; returns the GUID."""
    src.mkdir(parents=True)
    model_c = _write_model_c(aircraft, src, cfg["directional"]) + _write_fast_c(aircraft, src)
    digest = _digest(model_c, cfg["x0"], cfg["u0"], cfg["kinds"], cfg["step"], version)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"spin_ocp:{ident}:{digest}")) + "}"
    (src / "spin_fmu_config.h").write_text(md.config_header(guid=guid, input_tol=INPUT_TOL, **cfg))
    spec = VERSIONS[version]
    shutil.copy(spec["wrapper"], src / "spin_fmu.c")
    shutil.copy(CORE, src / CORE.name)
    for h in spec["headers"]:
        shutil.copy(h, src / h.name)
    if version == "3":
        (src / "buildDescription.xml").write_text(md.build_description_fmi3(ident, SOURCES))
    return guid


def _write_description(root, ident, version, prov, cfg):
    describe = md.model_description if version == "2" else md.model_description_fmi3
    (root / "modelDescription.xml").write_text(describe(
        model_identifier=ident, description=prov.summary, copyright=prov.notice or None,
        licence=prov.licence or None, author="spin_ocp", source_files=SOURCES,
        generation_tool=_generation_tool(), **cfg))


def model_functions(aircraft, directional=True):
    """The CasADi Functions compiled into the FMU, dict name -> Function: ``spin_f`` (x, u) -> xdot,
    ``spin_outputs`` (x, u) -> y (as in :func:`spin_ocp.codegen.build_functions`) and, if
    ``directional``, ``spin_f_fwd`` / ``spin_outputs_fwd`` (x, u, dx, du) -> J (dx; du)."""
    import casadi as ca

    from ..dynamics import SpinModel

    model = SpinModel(aircraft)
    x, u, sx, su = ca.MX.sym("x", md.NX), ca.MX.sym("u", md.NU), ca.MX.sym("dx", md.NX), ca.MX.sym("du", md.NU)
    f, y = model.f(x, u), model.outputs(x, u)
    funs = {"spin_f": ca.Function("spin_f", [x, u], [f], ["x", "u"], ["xdot"]),
            "spin_outputs": ca.Function("spin_outputs", [x, u], [y], ["x", "u"], ["y"])}
    if directional:
        xu, seed = ca.vertcat(x, u), ca.vertcat(sx, su)
        for name, expr, out in (("spin_f_fwd", f, "dxdot"), ("spin_outputs_fwd", y, "dy")):
            funs[name] = ca.Function(name, [x, u, sx, su], [ca.jtimes(expr, xu, seed)], ["x", "u", "dx", "du"], [out])
    return funs


def _write_model_c(aircraft, src, directional):
    """CasADi C of :func:`model_functions` into ``src``; returns the C text."""
    import casadi as ca

    gen = ca.CodeGenerator(MODEL_BASENAME + ".c", {"with_header": True})
    for fun in model_functions(aircraft, directional).values():
        gen.add(fun)
    gen.generate(str(src) + "/")
    text = (src / (MODEL_BASENAME + ".c")).read_text()
    if "#error" in text:
        raise FmuError("the generated model C contains '#error': a function of the model cannot be "
                       "code-generated (rootfinder or external call in it)")
    return text


def _write_fast_c(aircraft, src):
    """The fast evaluator of :mod:`spin_ocp.codegen_fast` (``spin_f_fast``, used by the
    co-simulation RK4 substeps) into ``src``; returns its C text."""
    from ..codegen_fast import FAST_C, FAST_HEADER, c_text
    from ..dynamics import SpinModel

    header, text = c_text(SpinModel(aircraft))
    (src / FAST_HEADER).write_text(header)
    (src / FAST_C).write_text(text)
    return text


def _digest(model_c, x0, u0, kinds, step, version):
    h = hashlib.sha256(model_c.encode())
    h.update(repr((x0, u0, kinds, step, version)).encode())
    return h.hexdigest()


def _generation_tool():
    import casadi as ca

    from .. import __version__

    return f"spin_ocp {__version__} (casadi {ca.__version__})"


def _write_documentation(root, prov, ident, kinds, directional, step, command, version):
    doc = root / "documentation"
    (doc / "licenses").mkdir(parents=True)
    (doc / "index.html").write_text(documentation_html(prov, ident, kinds, directional, step, command, version))
    (doc / "licenses" / "spin_ocp.txt").write_text(
        "The FMI wrapper (sources/spin_fmu.c) and the generated C are part of spin_ocp, BSD-3-Clause.\n"
        f"The aerodynamic data embedded in sources/spin_fmu_model.c and sources/spin_ocp_fast.c: {prov.statement}\n"
        f"Data licence: {prov.licence or 'not stated'}\n" + (f"Notice: {prov.notice}\n" if prov.notice else ""))
    shutil.copy(VERSIONS[version]["licence"], doc / "licenses" / f"fmi{version}_headers.txt")
    for p in prov.notice_files:
        shutil.copy(p, doc / "licenses" / p.name)


def _compile_command(lib_name):
    return ["gcc", *CFLAGS, "-I.", "-o", lib_name, *SOURCES, "-lm"]


def _compile(src, command, lib_path, timeout=900):
    if shutil.which("gcc") is None:
        raise FmuError("building the FMU binary needs gcc on PATH; install it (apt-get install gcc)")
    proc = subprocess.run(command, cwd=src, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-20:])
        raise FmuError(f"compiling the FMU failed ({' '.join(command)} in {src}):\n{tail}")
    lib_path.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(src / command[command.index("-o") + 1]), lib_path)


def _zip(root, fmu_path):
    tmp = fmu_path.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(root).as_posix())
    tmp.replace(fmu_path)
    return fmu_path
