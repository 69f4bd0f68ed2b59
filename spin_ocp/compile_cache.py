"""On-disk cache of compiled CasADi C code, keyed by a content hash.

An entry is a folder ``<cache>/<key>/`` holding ``code.so`` (the shared library) and
``meta.json`` (the record: key, name, casadi version, platform, compiler, flags, sha256 of the
library, C size, compile time, creation time). The key is the sha256 of the content the C is
generated from (:mod:`spin_ocp.compiled` passes the serialized CasADi expression graph, which
holds every table constant, and the solver options) together with the compiler's identity, the
flags, the casadi version and the platform, so any change of the aircraft's tables, of the
problem's structure or of the toolchain gives a new entry.

Where the cache lives (platform convention, first that applies):

1. ``$SPIN_OCP_CACHE`` (tests and notebooks point it at a temporary folder);
2. ``$XDG_CACHE_HOME/spin_ocp``;
3. ``~/.cache/spin_ocp``.

Safety: an entry is used only when its record matches the key, the casadi version and the
platform and the library's sha256 matches the record; anything else (stale, foreign, corrupt,
half-written) is removed and rebuilt, never loaded. Entries are built in a temporary folder
inside the cache and renamed into place (atomic on POSIX), so a concurrent process sees either
no entry or a whole one. Processes that miss the same entry at the same time compile it once: the
first takes the entry's build lock (:func:`build_lock`, an ``flock`` on ``.lock-<key>``), the
others wait for it and then load its library.

Compilation: the generated file's large constant arrays (the B-spline tables and their
derivatives, and the large sparsity patterns) are split into a second translation unit,
assembled from raw bytes (or compiled without optimisation), in parallel with the code itself
(``-O1`` by default, its functions below :data:`SMALL_FUNCTION_BYTES` at -O2 under GCC): the tables
need no optimiser and were most of gcc's time.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .errors import SpinOcpError

ENV_CACHE = "SPIN_OCP_CACHE"
ENV_FLAGS = "SPIN_OCP_CFLAGS"  #: optimisation flags of the code units, e.g. "-O2" (default -O1)
LIBRARY = "code.so"
META = "meta.json"
FORMAT = 3  #: version of the entry layout and build (2: tables assembled from raw doubles, 3: small functions at -O2); part of the key
DEFAULT_FLAGS = ("-O1",)
#: at the default flags, GCC compiles the generated functions smaller than this (bytes of C) at -O2.
#: In the N = 100 recovery that is all but its six largest functions (0.6-1.9 MB each): its solve ran
#: 4 % faster for 5 s more of compiling. -O2 on the largest as well gained nothing more for 14 s more.
SMALL_FUNCTION_BYTES = 500_000
DATA_FLAGS = ("-O0",)
DATA_BIN = "data.bin"  #: raw doubles of the constant tables, read by the assembler (.incbin)


class CompileError(SpinOcpError):
    """The C compiler failed or is missing where compiling was required; the message says what to try."""


@dataclass(frozen=True)
class Compiler:
    """A C compiler: the command (argv prefix) and its ``--version`` first line."""

    command: tuple
    version: str


def cache_dir() -> Path:
    """The cache folder (not created): $SPIN_OCP_CACHE, $XDG_CACHE_HOME/spin_ocp or ~/.cache/spin_ocp."""
    env = os.environ.get(ENV_CACHE)
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "spin_ocp"


def default_flags(fallback=DEFAULT_FLAGS) -> tuple:
    """Flags of the code units: $SPIN_OCP_CFLAGS split on spaces, else ``fallback``
    (:data:`DEFAULT_FLAGS`, or a library's own default, e.g. the spin trim's -O3).

    -O1 is the measured compromise for the recovery NLP: -O0 code ran its Hessian slower than the
    virtual machine, -O1 several times faster, -O2 compiled longer for little more."""
    env = os.environ.get(ENV_FLAGS, "").strip()
    return tuple(shlex.split(env)) if env else tuple(fallback)


def find_compiler() -> Compiler | None:
    """The C compiler to use: ``$CC`` if set (None if it does not run), else gcc or cc on PATH."""
    cc = os.environ.get("CC")
    cands = [shlex.split(cc)] if cc else [[n] for n in ("gcc", "cc")]
    for cmd in cands:
        if not cmd or shutil.which(cmd[0]) is None:
            continue
        try:
            out = subprocess.run(cmd + ["--version"], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.SubprocessError):
            continue
        if out.returncode == 0:
            first = (out.stdout.strip().splitlines() or ["?"])[0]
            return Compiler(tuple(cmd), first)
    return None


def platform_tag() -> str:
    """Operating system, machine and Python ABI: an entry built elsewhere is foreign."""
    return f"{sys.platform}-{platform.machine()}-py{sys.version_info[0]}.{sys.version_info[1]}"


def _casadi_version():
    import casadi

    return casadi.__version__


def entry_key(content: str, compiler: Compiler, flags=None) -> str:
    """sha256 of ``content`` (what the C is generated from), compiler identity, flags, casadi
    version, platform and entry format."""
    flags = default_flags() if flags is None else tuple(flags)
    h = hashlib.sha256()
    for part in (f"format {FORMAT}", " ".join(compiler.command), compiler.version, " ".join(flags),
                 " ".join(DATA_FLAGS), _casadi_version(), platform_tag()):
        h.update(part.encode())
        h.update(b"\0")
    h.update(content.encode())
    return h.hexdigest()


def _sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---- lookup -----------------------------------------------------------------------------------
def check_entry(folder: Path, key: str | None = None) -> str | None:
    """None if ``folder`` is a valid entry (for ``key`` if given), else why it is not."""
    meta_path, lib = folder / META, folder / LIBRARY
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError):
        return "missing or unreadable meta.json"
    if not isinstance(meta, dict):
        return "meta.json is not a record"
    if key is not None and meta.get("key") != key:
        return "key differs from the folder name"
    if meta.get("key") != folder.name:
        return "key differs from the folder name"
    if meta.get("casadi") != _casadi_version():
        return f"built for casadi {meta.get('casadi')}, running {_casadi_version()}"
    if meta.get("platform") != platform_tag():
        return f"built on {meta.get('platform')}, running on {platform_tag()}"
    if not lib.is_file():
        return "library missing"
    if _sha256_file(lib) != meta.get("library_sha256"):
        return "library checksum differs from the record (corrupt or modified)"
    return None


def lookup(key: str, say=None) -> Path | None:
    """The library of a valid entry ``key``, or None; an invalid entry is removed (and said)."""
    folder = cache_dir() / key
    if not folder.exists():
        return None
    why = check_entry(folder, key)
    if why is None:
        return folder / LIBRARY
    if say:
        say(f"compiled cache: entry {key[:12]} rejected ({why}); rebuilding it")
    _remove(folder)
    return None


def _remove(folder: Path):
    """Remove an entry by first renaming it aside (so nobody loads it half-deleted)."""
    trash = folder.with_name(f".trash-{folder.name}-{os.getpid()}-{time.monotonic_ns()}")
    try:
        os.replace(folder, trash)
    except OSError:
        return
    shutil.rmtree(trash, ignore_errors=True)


# ---- build ------------------------------------------------------------------------------------
_CONST_HEAD = re.compile(r"static const (casadi_real|casadi_int) (casadi_[cs]\d+)\[(\d+)\] = \n?(?=  \{)")
_PREFIX = re.compile(r"#define CASADI_PREFIX\(ID\) (\w+)_ ## ID")
_INT_TYPE = re.compile(r"^#ifndef casadi_int\n#define casadi_int ([\w ]+)\n#endif\n", re.MULTILINE)
#: C type of an array in the data unit -> numpy type of its raw bytes
DATA_TYPES = {"double": "<f8", "casadi_int": "<i8"}


def _arrays(text, start, head):
    """``(begin, body_begin, end, match)`` of each constant array of ``text``: a line starting
    with ``start`` whose header matches ``head`` at that point, the body running to the first
    ``};`` that ends a line; ``text[body_begin:end]`` is the body, braces included, and ``end``
    is just past its newline. Plain ``str.find`` scanning: regular expressions spanning the
    bodies took seconds on the 116 MB of tables of the N = 100 recovery NLP."""
    i = text.find(start)
    while i >= 0:
        if i == 0 or text[i - 1] == "\n":
            m = head.match(text, i)
            if m is not None:
                close = text.find("};\n", m.end())
                if close < 0:
                    return
                yield i, m.end(), close + 3, m
                i = text.find(start, close + 3)
                continue
        i = text.find(start, i + 1)


def split_constants(c_text: str, min_size=1000):
    """(code, data): the C text with its large constant arrays moved to a second file: the
    tables (``casadi_c*``, doubles) and the sparsity patterns (``casadi_s*``, integers; 4 MB of
    the N = 100 recovery's code, parsed again by every code unit).

    In the code they become ``extern`` declarations; the data file defines them under the same
    (prefixed) symbol names, with the code's ``casadi_int`` type. Returns (c_text, None) when
    there is nothing large to move.
    """
    m = _PREFIX.search(c_text)
    if m is None:
        return c_text, None
    t = _INT_TYPE.search(c_text)
    int_type = t.group(1) if t else "long long int"
    prefix, data, code, pos = m.group(1), [], [], 0
    for begin, body, end, head in _arrays(c_text, "static const casadi_", _CONST_HEAD):
        kind, name, size = head.group(1), head.group(2), int(head.group(3))
        if size < min_size:
            continue
        sym = prefix + "_" + name[len("casadi_"):]
        data.append(f"const {'double' if kind == 'casadi_real' else 'casadi_int'} {sym}[{size}] =\n"
                    f"{c_text[body:end - 1]}\n")
        code += [c_text[pos:begin], f"extern const {kind} {name}[{size}];\n"]
        pos = end
    if not data:
        return c_text, None
    code.append(c_text[pos:])
    head = ("/* constant tables and sparsity patterns of the generated code (spin_ocp.compile_cache) */\n"
            f"#define casadi_int {int_type}\n")
    return "".join(code), head + "".join(data)


_DATA_HEAD = re.compile(r"const (double|casadi_int) (\w+)\[(\d+)\] =\n(?=  \{)")


def _parse_numbers(body: str, dtype):
    """The comma-separated literals of a C initializer as ``dtype`` (doubles correctly rounded,
    as ``float``), or None when the text does not parse to its end."""
    import warnings

    import numpy as np

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy warns (and stops early) on unparsable text
        try:
            return np.fromstring(body.replace("\n", " "), dtype=dtype, sep=",")
        except (ValueError, DeprecationWarning):
            return None


def data_assembly(data_text: str):
    """(assembly text, binary bytes) holding the arrays of ``data_text`` (the second file of
    :func:`split_constants`) as raw little-endian doubles and 64-bit integers, or None if an
    array does not parse or ``casadi_int`` is not ``long long int``.

    The assembler copies the bytes in (``.incbin``) where a C compiler parses tens of MB of
    decimal literals (15 s of the N = 100 recovery's compile); the values are the same doubles
    (the literals are parsed here, correctly rounded, as the C compiler does)."""
    t = re.search(r"^#define casadi_int ([\w ]+)$", data_text, re.MULTILINE)
    if t is not None and t.group(1).split() != ["long", "long", "int"]:
        return None
    asm = ["\t.section .rodata"]
    chunks, offset = [], 0
    for _, body, end, m in _arrays(data_text, "const ", _DATA_HEAD):
        kind, sym, size = m.group(1), m.group(2), int(m.group(3))
        dtype = DATA_TYPES[kind]
        values = _parse_numbers(data_text[body + 3:end - 3], dtype[1:])  # inside "  {" ... "};\n"
        if values is None or values.size != size:
            return None
        raw = values.astype(dtype).tobytes()
        asm += ["\t.balign 16", f"\t.globl {sym}", f"\t.type {sym}, @object", f"\t.size {sym}, {len(raw)}",
                f"{sym}:", f'\t.incbin "{DATA_BIN}", {offset}, {len(raw)}']
        chunks.append(raw)
        offset += len(raw)
    if not chunks:
        return None
    asm.append('\t.section .note.GNU-stack,"",@progbits')
    return "\n".join(asm) + "\n", b"".join(chunks)


_ITEM = re.compile(r"^(?:/\*[^\n]*\*/\n)?(?=static int casadi_f\d+\(|CASADI_SYMBOL_EXPORT |struct casadi_thread_worker)",
                   re.MULTILINE)
_HEADING = re.compile(r"\s*/\*[^\n]*\*/\s*")
_WORKER = re.compile(r"struct casadi_thread_worker")
_FDEF = re.compile(r"^static int (casadi_f\d+)\(", re.MULTILINE)
_FSIG = "(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)"


def _unit_cost(item: str) -> int:
    """Estimated compile cost of one item of generated code: its loops plus a tenth of its lines.

    gcc -O1 spent 1.3-2.4 ms per unit of this on each of the N = 100 recovery's ten largest
    functions (0.6-28 s each), where its time per byte varied 40-fold: a map function's index
    list is one long cheap line, a vector operation a short dear loop."""
    return item.count("for (") + item.count("\n") // 10 + 1


def split_code(code: str, parts=2, min_bytes=2_000_000):
    """The generated code as ``parts`` translation units that compile in parallel (list of texts).

    The preamble (macros, helpers, sparsity patterns) is copied into every unit. The function
    definitions are dealt to the units by estimated compile cost (:func:`_unit_cost`), the
    costliest first, each to the unit with the least so far, because the units compile at the
    same time and the dearest one sets the wall time (the N = 100 recovery's Hessian code of
    ``f`` alone is a third of it); the exported entry points stay in the first unit. Each unit
    keeps the definition order. Every ``casadi_f*`` function loses ``static`` (it may be called
    from another unit) and each unit gets prototypes of those defined elsewhere; the later
    units' copies of the preamble's global helpers and exported functions become ``static``.
    A thread-map worker stays with its map function. Small code (below ``min_bytes``) stays one unit.
    """
    first = _FDEF.search(code)
    if parts < 2 or len(code) < min_bytes or first is None:
        return [code]
    start = code.rfind("\n", 0, max(first.start() - 1, 0)) + 1
    if not code[start:first.start()].startswith("/*"):
        start = first.start()
    pre, body = code[:start], code[start:]
    cuts = [m.start() for m in _ITEM.finditer(body)] + [len(body)]
    items = [body[a:b] for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
    if cuts[0] > 0:
        items.insert(0, body[:cuts[0]])
    merged, heading = [], ""
    for it in items:
        if _HEADING.fullmatch(it):  # a function's heading comment goes with the function
            heading += it
            continue
        it, heading = heading + it, ""
        if merged and _WORKER.match(merged[-1].lstrip()) and not _FDEF.search(merged[-1]):
            merged[-1] += it  # a thread worker (struct + worker) stays with the map function after it
        else:
            merged.append(it)
    if heading:
        merged.append(heading)
    members, load = [[] for _ in range(parts)], [0] * parts
    functions = {i for i, it in enumerate(merged) if _FDEF.search(it)}
    for i in sorted(set(range(len(merged))) - functions):  # entry points: the first unit
        members[0].append(i)
        load[0] += _unit_cost(merged[i])
    for i in sorted(functions, key=lambda i: (-_unit_cost(merged[i]), i)):
        u = min(range(parts), key=load.__getitem__)
        members[u].append(i)
        load[u] += _unit_cost(merged[i])
    runs = ["".join(merged[i] for i in sorted(m)) for m in members if m]
    if len(runs) < 2:
        return [code]
    later_pre = re.sub(r"^CASADI_SYMBOL_EXPORT ", "static ", pre, flags=re.MULTILINE)
    later_pre = re.sub(r"^(void|casadi_real|casadi_int|int) (casadi_\w+\()", r"static \1 \2", later_pre,
                       flags=re.MULTILINE)
    defined = [_FDEF.findall(run) for run in runs]
    units = []
    for i, run in enumerate(runs):
        protos = "".join(f"int {f}{_FSIG};\n" for j, names in enumerate(defined) if j != i for f in names)
        units.append((pre if i == 0 else later_pre) + protos + _FDEF.sub(r"int \1(", run))
    return units


SMALL_AT_O2 = """#if defined(__GNUC__) && !defined(__clang__)
#define SPIN_OCP_SMALL_FUNCTION __attribute__((optimize("O2")))
#else
#define SPIN_OCP_SMALL_FUNCTION
#endif
"""
_UNIT_FDEF = re.compile(r"^(?:static )?int casadi_f\d+\(", re.MULTILINE)


def with_small_functions_at_o2(unit: str, limit=SMALL_FUNCTION_BYTES) -> str:
    """A code unit of :func:`split_code` with its functions below ``limit`` bytes marked
    ``SPIN_OCP_SMALL_FUNCTION`` (-O2 under GCC, nothing elsewhere); the definition lines keep
    their start, so the unit reads as before."""
    starts = [m.start() for m in _UNIT_FDEF.finditer(unit)]
    if not starts:
        return unit
    ends = starts[1:] + [len(unit)]
    out, last = [], 0
    for a, b in zip(starts, ends):
        if b - a < limit:
            out += [unit[last:a], "SPIN_OCP_SMALL_FUNCTION "]
            last = a
    out.append(unit[last:])
    return SMALL_AT_O2 + "".join(out)


def _compile(compiler, folder, c_text, flags, say, name):
    code, data = split_constants(c_text)
    objs, procs, units = [], [], []
    # twice as many code units as cores, dealt by cost: the cores stay busy while the dearest finishes
    for i, text in enumerate(split_code(code, parts=max(1, min(2 * (os.cpu_count() or 1), 8)))):
        if tuple(flags) == DEFAULT_FLAGS:
            text = with_small_functions_at_o2(text)
        (folder / f"code{i}.c").write_text(text)
        units.append((f"code{i}.c", flags))

    def start(src, fl):
        obj = src[:-2] + ".o"
        cmd = list(compiler.command) + list(fl) + ["-fPIC", "-c", src, "-o", obj]
        procs.append((cmd, subprocess.Popen(cmd, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                            text=True)))
        objs.append(obj)

    for src, fl in units:
        start(src, fl)
    if data is not None:  # while the code compiles
        src, fl = _data_unit(compiler, folder, data)
        units.append((src, fl))
        if fl is None:  # assembled already
            objs.append("data.o")
        else:
            start(src, fl)
    t0 = time.perf_counter()
    for cmd, p in procs:
        while True:
            try:
                out, _ = p.communicate(timeout=15)
                break
            except subprocess.TimeoutExpired:
                if say:
                    say(f"compiling {name}: {time.perf_counter() - t0:.0f} s ...")
        if p.returncode != 0:
            raise CompileError(f"C compiler failed on the generated code of {name} ({' '.join(cmd)}): "
                               f"{out.strip()[-800:]}; solve on the virtual machine (--no-compile) instead")
    link = list(compiler.command) + ["-shared", "-o", LIBRARY] + objs + ["-lm"]
    out = subprocess.run(link, cwd=folder, capture_output=True, text=True)
    if out.returncode != 0:
        raise CompileError(f"linking the generated code of {name} failed ({' '.join(link)}): "
                           f"{(out.stdout + out.stderr).strip()[-800:]}")
    for src, _ in units:  # keep only the library and its record
        (folder / src).unlink(missing_ok=True)
    for f in objs:
        (folder / f).unlink(missing_ok=True)
    return [src for src, _ in units]


def _data_unit(compiler, folder, data):
    """The constant tables as a unit to compile: assembly with the raw doubles (ELF platforms,
    when the assembler takes it), else the C file at -O0. Returns (source name, flags)."""
    import sys

    if sys.platform.startswith("linux"):
        made = data_assembly(data)
        if made is not None:
            asm, raw = made
            (folder / DATA_BIN).write_bytes(raw)
            (folder / "data.s").write_text(asm)
            done = subprocess.run(list(compiler.command) + ["-c", "data.s", "-o", "data.o"], cwd=folder, check=False,
                                  capture_output=True, text=True)
            (folder / DATA_BIN).unlink()
            if done.returncode == 0:
                return ("data.s", None)  # None: assembled here, nothing left to compile
    (folder / "data.c").write_text(data)
    return ("data.c", DATA_FLAGS)


def _children_cpu():
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def build(key: str, c_text: str, compiler: Compiler, name: str, flags=None, say=None, codegen_s=None) -> Path:
    """Compile ``c_text`` into entry ``key`` (atomically); returns the library path.
    ``codegen_s``: the time the caller took to hash the graph and generate ``c_text`` (s), kept
    in the record beside the compile time (a first run pays both)."""
    flags = default_flags() if flags is None else tuple(flags)
    root = cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        t0, cpu0 = time.perf_counter(), _children_cpu()
        if say:
            say(f"compiling {name}: {len(c_text) / 1e6:.1f} MB of C with {compiler.command[0]} "
                f"{' '.join(flags)} into {root} (once; later runs load it)")
        units = _compile(compiler, tmp, c_text, flags, say, name)
        dt, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
        meta = {"key": key, "name": name, "casadi": _casadi_version(), "platform": platform_tag(),
                "compiler": " ".join(compiler.command), "compiler_version": compiler.version,
                "flags": list(flags), "c_bytes": len(c_text), "compile_time_s": dt, "compile_cpu_s": cpu,
                "codegen_time_s": codegen_s,
                "units": units,
                "library_sha256": _sha256_file(tmp / LIBRARY), "created_utc": time.strftime(
                    "%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "format": FORMAT}
        (tmp / META).write_text(json.dumps(meta, indent=2) + "\n")
        if say:
            say(f"compiled {name} in {dt:.1f} s ({cpu:.0f} s of CPU over the parallel units)")
        final = root / key
        try:
            os.rename(tmp, final)  # atomic; fails if another process got there first
        except OSError:
            if check_entry(final, key) is not None:  # theirs is bad: replace it
                _remove(final)
                os.rename(tmp, final)
        return final / LIBRARY
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def build_lock(key: str, name: str = "", say=None, poll_s=1.0, report_s=15.0):
    """Hold the build lock of entry ``key`` (blocks while another process holds it).

    One process compiles a missing entry while the others wait here, then find it with
    :func:`lookup`. The lock is an ``flock`` on ``<cache>/.lock-<key>``, released when the holder
    exits or dies; where ``fcntl`` is missing (Windows), there is no lock and concurrent misses
    each compile (the rename keeps the entry whole). ``say`` hears that it waits, and every
    ``report_s`` seconds how long."""
    try:
        import fcntl
    except ImportError:  # no flock: each process builds, the atomic rename keeps one whole entry
        yield
        return
    root = cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    with open(root / f".lock-{key}", "a") as handle:
        t0 = time.perf_counter()
        told = None
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                waited = time.perf_counter() - t0
                if say and (told is None or waited - told >= report_s):
                    say(f"compiled cache: another process is compiling {name or key[:12]}; "
                        + ("waiting for it" if told is None else f"still waiting ({waited:.0f} s)"))
                    told = waited
                time.sleep(poll_s)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


# ---- listing ----------------------------------------------------------------------------------
def list_entries() -> list:
    """Records of every entry in the cache (each with 'valid' and, if not, 'problem'), newest first."""
    root = cache_dir()
    out = []
    if not root.is_dir():
        return out
    for folder in root.iterdir():
        if not folder.is_dir() or folder.name.startswith("."):
            continue
        try:
            meta = json.loads((folder / META).read_text())
        except (OSError, ValueError):
            meta = {}
        meta = meta if isinstance(meta, dict) else {}
        why = check_entry(folder)
        lib = folder / LIBRARY
        meta.update(folder=str(folder), valid=why is None, problem=why or "",
                    library_bytes=lib.stat().st_size if lib.is_file() else 0)
        out.append(meta)
    return sorted(out, key=lambda m: m.get("created_utc", ""), reverse=True)


def clear() -> int:
    """Remove every entry (and leftover temporary folders and build locks); returns how many
    folders were removed. A lock file removed while a process holds it costs at most a second
    compile of that entry, never a half-written one (the entry is renamed into place whole)."""
    root = cache_dir()
    n = 0
    if not root.is_dir():
        return 0
    for folder in root.iterdir():
        if folder.is_dir() and (len(folder.name) == 64 or folder.name.startswith((".build-", ".trash-"))):
            _remove(folder) if not folder.name.startswith(".") else shutil.rmtree(folder, ignore_errors=True)
            n += 1
        elif folder.is_file() and folder.name.startswith(".lock-"):
            folder.unlink(missing_ok=True)
    return n
