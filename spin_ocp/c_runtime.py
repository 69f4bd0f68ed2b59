"""Edits to the runtime helpers in the generated C of the compiled NLPs: the B-spline contraction
as loops, the hot helpers at -O3, a memo of table values, products of fixed shape and inline moves.
All keep the arithmetic, so results are bit for bit the same.

Every B-spline table of spin_ocp evaluates, in CasADi's generated C, through the runtime routine
``casadi_tensor_ttv``: the contraction of the local (degree + 1)^d block of coefficients with
the per-axis basis values. CasADi writes it as a recursion over the axes, one function call per
coefficient row of the first axis (192 calls for the 5-D base table), and a profile of the
compiled recovery NLP puts a third of its time there. :func:`with_loop_contraction` replaces
that routine in the generated text by the same contraction written as loops (an odometer over
the outer axes, the rows of the second axis, one update per output and row): the same products
in the same order (the weight of a row is still ``((1 * w[d-1]) * w[d-2]) ... * w[1]``, rows are
visited in the same order, every output accumulates in the same sequence), so the results are
bit-for-bit those of CasADi's routine; only the calls are gone.

The routine keeps CasADi's name and signature, so :func:`spin_ocp.compile_cache.split_code`
treats it like every other runtime helper. The replacement applies only to the exact routine text of the CasADi versions it was checked
against (:data:`RECURSIVE_TTV`); any other text is left as CasADi wrote it.

:func:`with_hot_helpers` marks the definitions of the helpers where the compiled recovery spends
most of its time (:data:`HOT_HELPERS`) for -O3 under GCC, inside code compiled at -O1, and on
x86-64 with glibc also cloned for AVX2 (GCC's ``target_clones``: the loader picks the AVX2 body
on CPUs that have it, the baseline body elsewhere). Neither clone contracts products into fused
multiply-adds (no FMA target), so both give the baseline body's results exactly.

:func:`with_table_memo` lets each thread remember its last B-spline table values. CasADi generates
every derivative function separately, and each one evaluates again the tables it reads: the Hessian
of one RK4 stage reads the 5-D base table's value four times and each of its five first-derivative
tables five times, at the same point. The call sites of constant tables go through
``casadi_nd_boor_memo``, which looks up (table, point) in a per-thread hash table and evaluates only
on a miss. A hit returns the bits the evaluation stored, so results are bit for bit the same.

:func:`with_shaped_products` sends each dense product of literal sizes (the 2 x 17 spline
coefficients times the 17 basis values of the alpha-dot loop, 3 x 3 rotations, ...) to a function of
that shape, where the compiler knows the loop bounds; :func:`with_inline_moves` writes the clears and
copies of work vectors as builtins that GCC and Clang expand inline. At -O1 both were calls of
general loops (a fifth of the recovery solve together). Same products in the same order, same bits.
"""

from __future__ import annotations

import re

#: CasADi's recursive routine (casadi 3.8), as it appears in the generated C
RECURSIVE_TTV = """void casadi_tensor_ttv(casadi_real* ret, casadi_int dim, casadi_int n_dims,
    const casadi_real* all_w, const casadi_int* w_offset,
    const casadi_int* starts, const casadi_int* strides,
    const casadi_real* c, casadi_int m,
    casadi_real weight, casadi_int offset) {
  casadi_int i, j, n_w;
  const casadi_real* w;
  n_w = w_offset[dim+1] - w_offset[dim];
  w = all_w + w_offset[dim];
  if (dim == 0) {
    const casadi_real* coeff = c + offset + starts[0]*m;
    for (i = 0; i < n_w; ++i) {
      casadi_real ww = weight * w[i];
      for (j = 0; j < m; ++j)
        ret[j] += ww * coeff[i*m + j];
    }
  } else {
    for (i = 0; i < n_w; ++i) {
      casadi_tensor_ttv(ret, dim-1, n_dims, all_w, w_offset,
        starts, strides, c, m,
        weight * w[i],
        offset + (starts[dim]+i)*strides[dim]);
    }
  }
}
"""

#: the same contraction as loops: an odometer over axes 2..dim, then the rows of axis 1 and the
#: basis values of axis 0 (innermost); each output takes a row's 1-4 products in one update, in the
#: recursion's order, and with m = 6 (the aerodynamic base tables) the outputs stay in vector registers
LOOP_TTV = """void casadi_tensor_ttv(casadi_real* ret, casadi_int dim, casadi_int n_dims,
    const casadi_real* all_w, const casadi_int* w_offset,
    const casadi_int* starts, const casadi_int* strides,
    const casadi_real* c, casadi_int m,
    casadi_real weight, casadi_int offset) {
  /* spin_ocp: CasADi's recursive contraction as loops; same products in the same order */
  casadi_int idx[SPIN_OCP_TTV_MAX_DIM + 1], off[SPIN_OCP_TTV_MAX_DIM + 2];
  casadi_real wt[SPIN_OCP_TTV_MAX_DIM + 2], ww[4], acc6[6], *acc;
  casadi_int i, j, d, k, n_w0, n_w1, i1, off2;
  const casadi_real *w0, *w1, *coeff;
  casadi_real wt1, wt2;
  (void) n_dims;
  if (dim > SPIN_OCP_TTV_MAX_DIM) {
    spin_ocp_tensor_ttv_recursive(ret, dim, n_dims, all_w, w_offset, starts, strides, c, m, weight, offset);
    return;
  }
  n_w0 = w_offset[1] - w_offset[0];
  w0 = all_w + w_offset[0];
  if (dim == 0) {  /* one row */
    acc = ret;
    wt1 = weight;
    coeff = c + offset + starts[0] * m;
    for (i = 0; i < n_w0 && i < 4; ++i) ww[i] = wt1 * w0[i];
    SPIN_OCP_TTV_ROW(m)
    return;
  }
  n_w1 = w_offset[2] - w_offset[1];
  w1 = all_w + w_offset[1];
  wt[dim + 1] = weight;
  off[dim + 1] = offset;
  for (d = dim; d >= 2; --d) {
    idx[d] = 0;
    wt[d] = wt[d + 1] * all_w[w_offset[d]];
    off[d] = off[d + 1] + starts[d] * strides[d];
  }
  if (m == 6) for (j = 0; j < 6; ++j) acc6[j] = ret[j];
  while (1) {
    wt2 = wt[2];  /* the weight and offset of axes 2..dim (for dim = 1: weight, offset) */
    off2 = off[2];
    for (i1 = 0; i1 < n_w1; ++i1) {
      wt1 = wt2 * w1[i1];
      coeff = c + off2 + (starts[1] + i1) * strides[1] + starts[0] * m;
      for (i = 0; i < n_w0 && i < 4; ++i) ww[i] = wt1 * w0[i];
      if (m == 6) {
        acc = acc6;
        SPIN_OCP_TTV_ROW6
      } else {
        acc = ret;
        SPIN_OCP_TTV_ROW(m)
      }
    }
    for (d = 2; d <= dim; ++d) {
      if (++idx[d] < w_offset[d + 1] - w_offset[d]) break;
      idx[d] = 0;
    }
    if (d > dim) break;
    for (k = d; k >= 2; --k) {
      wt[k] = wt[k + 1] * all_w[w_offset[k] + idx[k]];
      off[k] = off[k + 1] + (starts[k] + idx[k]) * strides[k];
    }
  }
  if (m == 6) for (j = 0; j < 6; ++j) ret[j] = acc6[j];
}
"""

#: one row of the contraction: acc[j] = acc[j] + ww[0] c[j] + ww[1] c[M + j] + ... left to right
#: (the recursion's order); rows of more than 4 basis values (degree > 3) add one value at a time
ROW_MACRO = """#define SPIN_OCP_TTV_ROW(M) \\
  if (n_w0 == 3) { \\
    for (j = 0; j < (M); ++j) acc[j] = acc[j] + ww[0] * coeff[j] + ww[1] * coeff[(M) + j] + ww[2] * coeff[2 * (M) + j]; \\
  } else if (n_w0 == 4) { \\
    for (j = 0; j < (M); ++j) \\
      acc[j] = acc[j] + ww[0] * coeff[j] + ww[1] * coeff[(M) + j] + ww[2] * coeff[2 * (M) + j] + ww[3] * coeff[3 * (M) + j]; \\
  } else if (n_w0 == 2) { \\
    for (j = 0; j < (M); ++j) acc[j] = acc[j] + ww[0] * coeff[j] + ww[1] * coeff[(M) + j]; \\
  } else if (n_w0 == 1) { \\
    for (j = 0; j < (M); ++j) acc[j] = acc[j] + ww[0] * coeff[j]; \\
  } else { \\
    for (i = 0; i < n_w0; ++i) { \\
      casadi_real wwi = wt1 * w0[i]; \\
      for (j = 0; j < (M); ++j) acc[j] += wwi * coeff[i * (M) + j]; \\
    } \\
  }

/* the six-output row in vector lanes (4 + 2), where GCC and Clang have vector types: each lane
   takes its output's products in the scalar row's order, so the same bits */
#if defined(__GNUC__)
typedef double spin_ocp_v4d __attribute__((vector_size(32)));
typedef double spin_ocp_v2d __attribute__((vector_size(16)));
#define SPIN_OCP_LANES(T, A, O, N) { \\
  T a_, c0_, c1_, c2_, c3_; \\
  __builtin_memcpy(&a_, (A) + (O), sizeof a_); \\
  __builtin_memcpy(&c0_, coeff + (O), sizeof a_); \\
  if (n_w0 >= 2) __builtin_memcpy(&c1_, coeff + 6 + (O), sizeof a_); \\
  if (n_w0 >= 3) __builtin_memcpy(&c2_, coeff + 12 + (O), sizeof a_); \\
  if (n_w0 >= 4) __builtin_memcpy(&c3_, coeff + 18 + (O), sizeof a_); \\
  if ((N) == 1) a_ = a_ + ww[0] * c0_; \\
  else if ((N) == 2) a_ = a_ + ww[0] * c0_ + ww[1] * c1_; \\
  else if ((N) == 3) a_ = a_ + ww[0] * c0_ + ww[1] * c1_ + ww[2] * c2_; \\
  else a_ = a_ + ww[0] * c0_ + ww[1] * c1_ + ww[2] * c2_ + ww[3] * c3_; \\
  __builtin_memcpy((A) + (O), &a_, sizeof a_); }
#define SPIN_OCP_TTV_ROW6 \\
  if (n_w0 >= 1 && n_w0 <= 4) { \\
    SPIN_OCP_LANES(spin_ocp_v4d, acc, 0, n_w0) \\
    SPIN_OCP_LANES(spin_ocp_v2d, acc, 4, n_w0) \\
  } else { \\
    SPIN_OCP_TTV_ROW(6) \\
  }
#else
#define SPIN_OCP_TTV_ROW6 SPIN_OCP_TTV_ROW(6)
#endif
"""

VERSION = "tensor_ttv loops 2.1 (rows by axis 1), mtimes_dense sums in registers 1, table memo 3, hot helpers O3 + AVX2 clones, leaf helpers O3, shaped products 1, inline moves 1, six-output rows in lanes 1"  #: part of the cache key of compiled code (a new version compiles anew)
MAX_DIM = 16  #: tables with more axes fall back to CasADi's recursion (spin_ocp's have at most 5)


#: CasADi's dense product z += x y (or x' y with ``tr``; casadi 3.8), as it appears in the generated C
PLAIN_MTIMES = """void casadi_mtimes_dense(const casadi_real* x, casadi_int nrow_x, casadi_int ncol_x,
    const casadi_real* y, casadi_int ncol_y, casadi_real* z, casadi_int tr) {
  casadi_int i, j, k;
  if (tr) {
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<ncol_x; ++j) {
        for (k=0; k<nrow_x; ++k) {
          z[j + i*ncol_x] += x[k + j*nrow_x] * y[k + i*nrow_x];
        }
      }
    }
  } else {
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<nrow_x; ++j) {
        for (k=0; k<ncol_x; ++k) {
          z[j + i*nrow_x] += x[j + k*nrow_x] * y[k + i*ncol_x];
        }
      }
    }
  }
}
"""

#: the same product with each output's sum in a register, four rows of x at a time: every output
#: still starts from its old value and adds its products in CasADi's order (k ascending), so the
#: results are bit for bit the same. CasADi's calls (2 x 17 spline coefficients times 17 basis
#: values, 3 x 3 rotations, ...) never overlap z with x or y; where they would, CasADi's loops run
REGISTER_MTIMES = """#define SPIN_OCP_OVERLAP(a, na, b, nb) ((unsigned long long) (a) < (unsigned long long) ((b) + (nb)) && (unsigned long long) (b) < (unsigned long long) ((a) + (na)))
static inline __attribute__((always_inline)) void spin_ocp_mtimes_dense_body(const casadi_real* x,
    casadi_int nrow_x, casadi_int ncol_x, const casadi_real* y, casadi_int ncol_y, casadi_real* z, casadi_int tr) {
  /* spin_ocp: CasADi's dense product with the sums in registers; same products in the same order */
  casadi_int i, j, k, nz;
  const casadi_real *yi, *xj;
  casadi_real *zi, a0, a1, a2, a3, yk;
  nz = (tr ? ncol_x : nrow_x) * ncol_y;
  if (SPIN_OCP_OVERLAP(z, nz, x, nrow_x * ncol_x) || SPIN_OCP_OVERLAP(z, nz, y, (tr ? nrow_x : ncol_x) * ncol_y)) {
    spin_ocp_mtimes_dense_plain(x, nrow_x, ncol_x, y, ncol_y, z, tr);
    return;
  }
  if (tr) {  /* z[j, i] += column j of x . column i of y */
    for (i = 0; i < ncol_y; ++i) {
      yi = y + i * nrow_x;
      zi = z + i * ncol_x;
      for (j = 0; j < ncol_x; ++j) {
        xj = x + j * nrow_x;
        a0 = zi[j];
        for (k = 0; k < nrow_x; ++k) a0 += xj[k] * yi[k];
        zi[j] = a0;
      }
    }
    return;
  }
  for (i = 0; i < ncol_y; ++i) {  /* column i of z += x times column i of y, rows 4, 2, 1 at a time */
    yi = y + i * ncol_x;
    zi = z + i * nrow_x;
    for (j = 0; j + 4 <= nrow_x; j += 4) {
      a0 = zi[j]; a1 = zi[j + 1]; a2 = zi[j + 2]; a3 = zi[j + 3];
      for (k = 0; k < ncol_x; ++k) {
        xj = x + j + k * nrow_x;
        yk = yi[k];
        a0 += xj[0] * yk; a1 += xj[1] * yk; a2 += xj[2] * yk; a3 += xj[3] * yk;
      }
      zi[j] = a0; zi[j + 1] = a1; zi[j + 2] = a2; zi[j + 3] = a3;
    }
    if (j + 2 <= nrow_x) {
      a0 = zi[j]; a1 = zi[j + 1];
      for (k = 0; k < ncol_x; ++k) {
        xj = x + j + k * nrow_x;
        yk = yi[k];
        a0 += xj[0] * yk; a1 += xj[1] * yk;
      }
      zi[j] = a0; zi[j + 1] = a1;
      j += 2;
    }
    if (j < nrow_x) {
      a0 = zi[j];
      for (k = 0; k < ncol_x; ++k) a0 += x[j + k * nrow_x] * yi[k];
      zi[j] = a0;
    }
  }
}
void casadi_mtimes_dense(const casadi_real* x, casadi_int nrow_x, casadi_int ncol_x,
    const casadi_real* y, casadi_int ncol_y, casadi_real* z, casadi_int tr) {
  spin_ocp_mtimes_dense_body(x, nrow_x, ncol_x, y, ncol_y, z, tr);
}
"""

#: one dense product of fixed shape (nrow_x, ncol_x, ncol_y, tr): the same loops with the sizes
#: known to the compiler, so that it unrolls them; same products in the same order
SHAPED_MTIMES = """SPIN_OCP_SHAPED void spin_ocp_mtimes_dense_{r}_{c}_{k}_{t}(const casadi_real* x, const casadi_real* y, casadi_real* z) {{
  spin_ocp_mtimes_dense_body(x, {r}, {c}, y, {k}, z, {t});
}}
"""
SHAPED_MACRO = """#if defined(__GNUC__) && !defined(__clang__)
#define SPIN_OCP_SHAPED static __attribute__((optimize("O3")))
#else
#define SPIN_OCP_SHAPED static
#endif
"""
#: a call of the dense product with literal sizes: (x, nrow_x, ncol_x, y, ncol_y, z, tr)
_SHAPED_CALL = re.compile(r"(?<=\s)casadi_mtimes_dense\(([^,()]+|\(&\w+\)), ?(\d+), ?(\d+), ?([^,()]+|\(&\w+\)), ?(\d+), "
                          r"?([^,()]+|\(&\w+\)), ?([01])\);")


def with_shaped_products(c_text: str) -> tuple[str, bool]:
    """``(text, replaced)``: ``c_text`` (after :func:`with_register_products`) with every call of
    the dense product whose sizes are literals going to a function of that shape
    (:data:`SHAPED_MTIMES`, defined after the helper), or unchanged (``replaced`` False) where the
    register product is absent. Same products in the same order, so the same bits."""
    marker = "  spin_ocp_mtimes_dense_body(x, nrow_x, ncol_x, y, ncol_y, z, tr);\n}\n"
    at = c_text.find(marker)
    if at < 0:
        return c_text, False
    at += len(marker)
    shapes = {}

    def shaped(m):
        x, r, c, y, k, z, t = m.groups()
        shapes[(r, c, k, t)] = None
        return f"spin_ocp_mtimes_dense_{r}_{c}_{k}_{t}({x}, {y}, {z});"

    start = _functions_start(c_text, at)
    body = _SHAPED_CALL.sub(shaped, c_text[start:])
    if not shapes:
        return c_text, False
    defs = "".join(SHAPED_MTIMES.format(r=r, c=c, k=k, t=t) for r, c, k, t in sorted(shapes))
    return c_text[:at] + SHAPED_MACRO + defs + c_text[at:start] + body, True


def _functions_start(c_text: str, at: int) -> int:
    """Where the generated functions begin (after ``at``; their calls are rewritten, not the
    constant tables before them, nine tenths of a large NLP's text), or the end of the text."""
    first = c_text.find("\nstatic int casadi_f", at)
    return len(c_text) if first < 0 else first


def _recursive_fallback() -> str:
    """CasADi's routine under its own name, for tables beyond :data:`MAX_DIM` axes."""
    body = RECURSIVE_TTV.replace("void casadi_tensor_ttv(", "static void spin_ocp_tensor_ttv_recursive(", 1)
    return body.replace("      casadi_tensor_ttv(ret, dim-1,", "      spin_ocp_tensor_ttv_recursive(ret, dim-1,")


#: runtime helpers where the compiled NLPs spend most of their time (a profile of the N = 100
#: recovery: the B-spline contraction and basis, and the dense products of the spline derivatives
#: with the AD seeds); compiled at -O3 inside otherwise -O1 code, where GCC allows it
HOT_HELPERS = ("casadi_tensor_ttv", "casadi_mtimes_dense", "casadi_nd_boor_eval", "casadi_de_boor",
               "casadi_nd_boor_memo")
#: the small helpers the generated functions call thousands of times per evaluation (clearing and
#: copying work vectors, dot products, sparse products and transposes): at -O1 their loops run one
#: element per step (a tenth of the N = 100 recovery's solve); at -O3 they are vectorised where that
#: keeps the arithmetic (no reassociated sums), with no CPU-specific clones (direct calls)
LEAF_HELPERS = ("casadi_copy", "casadi_fill", "casadi_clear", "casadi_scal", "casadi_dot", "casadi_trans",
                "casadi_densify", "casadi_sparsify", "casadi_project", "casadi_mtimes",
                "casadi_mtimes_dense_sparse")
HOT_MACRO = """#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__)
#define SPIN_OCP_HOT __attribute__((optimize("O3"), target_clones("avx2", "default")))
#elif defined(__GNUC__) && !defined(__clang__)
#define SPIN_OCP_HOT __attribute__((optimize("O3")))
#else
#define SPIN_OCP_HOT
#endif
#if defined(__GNUC__) && !defined(__clang__)
#define SPIN_OCP_LEAF __attribute__((optimize("O3")))
#else
#define SPIN_OCP_LEAF
#endif
"""


def _marked(text: str, names, mark: str) -> str:
    pattern = re.compile(rf"^((?:void|casadi_real|casadi_int) (?:{'|'.join(names)})\()", re.MULTILINE)
    return pattern.sub(rf"{mark}\n\1", text)


def with_hot_helpers(c_text: str) -> str:
    """``c_text`` with the definitions of :data:`HOT_HELPERS` marked ``SPIN_OCP_HOT`` and of
    :data:`LEAF_HELPERS` ``SPIN_OCP_LEAF`` (-O3 under GCC, nothing elsewhere): the same arithmetic,
    vectorised. The mark sits on its own line, so the helpers stay recognisable to
    :func:`spin_ocp.compile_cache.split_code`."""
    # CasADi writes its runtime helpers before the sparsity patterns, constants and functions: the
    # patterns scan that head only (the whole text of a large NLP is 100+ MB, mostly constants)
    end = c_text.find("\nstatic const casadi_")
    end = len(c_text) if end < 0 else end
    head = _marked(_marked(c_text[:end], HOT_HELPERS, "SPIN_OCP_HOT"), LEAF_HELPERS, "SPIN_OCP_LEAF")
    if head == c_text[:end]:
        return c_text
    at = min(i for i in (head.find("SPIN_OCP_HOT\n"), head.find("SPIN_OCP_LEAF\n")) if i >= 0)
    return head[:at] + HOT_MACRO + head[at:] + c_text[end:]


def with_register_products(c_text: str) -> tuple[str, bool]:
    """``(text, replaced)``: ``c_text`` with CasADi's ``casadi_mtimes_dense`` replaced by
    :data:`REGISTER_MTIMES` (CasADi's loops kept under another name for overlapping arguments),
    or unchanged (``replaced`` False) where the routine is absent or differs."""
    if c_text.count(PLAIN_MTIMES) != 1:
        return c_text, False
    plain = PLAIN_MTIMES.replace("void casadi_mtimes_dense(", "static void spin_ocp_mtimes_dense_plain(", 1)
    return c_text.replace(PLAIN_MTIMES, plain + "\n" + REGISTER_MTIMES, 1), True


def with_loop_contraction(c_text: str) -> tuple[str, bool]:
    """``(text, replaced)``: ``c_text`` with CasADi's recursive ``casadi_tensor_ttv`` replaced by
    :data:`LOOP_TTV`, or unchanged (``replaced`` False) where the routine is absent or differs."""
    if c_text.count(RECURSIVE_TTV) != 1:
        return c_text, False
    head = f"#define SPIN_OCP_TTV_MAX_DIM {MAX_DIM}\n" + ROW_MACRO + _recursive_fallback() + "\n"
    return c_text.replace(RECURSIVE_TTV, head + LOOP_TTV, 1), True


#: CasADi's B-spline evaluation (casadi 3.8): its signature, as it appears in the generated C
BOOR_SIGNATURE = ("void casadi_nd_boor_eval(casadi_real* ret, casadi_int n_dims, const casadi_real* all_knots, "
                  "const casadi_int* offset, const casadi_int* all_degree, const casadi_int* strides, "
                  "const casadi_real* c, casadi_int m, const casadi_real* all_x, const casadi_int* lookup_mode, "
                  "casadi_int* iw, casadi_real* w) {")
MEMO_SLOTS = 1024  #: entries of each thread's table of remembered values (a power of two)
MEMO_MAX_M = 40  #: tables with more outputs, or more than MEMO_MAX_DIM axes, are evaluated every time
MEMO_MAX_DIM = 6

#: the memo: a direct-mapped per-thread table keyed by the table's number (given to each distinct
#: table of the generated text: its knots, degrees, strides, coefficients and lookup modes, which
#: the code units copy under the same names) and the bits of the point. The evaluation accumulates
#: into ret, which CasADi clears before each call; a call whose ret is not all +0.0 is evaluated as
#: written. The table is a weak thread-local symbol, so the code units of one library share it; a
#: new thread starts with an empty table (number 0 is never given). Only GCC-compatible compilers on
#: ELF platforms (Linux, the BSDs) get the memo; elsewhere the call evaluates as CasADi wrote it.
#: Compiled with -DSPIN_OCP_MEMO_STATS it counts its hits and misses (the tests read them).
TABLE_MEMO = f"""#define casadi_nd_boor_memo CASADI_PREFIX(nd_boor_memo)
#define SPIN_OCP_MEMO_SLOTS {MEMO_SLOTS}
#define SPIN_OCP_MEMO_MAX_M {MEMO_MAX_M}
#define SPIN_OCP_MEMO_MAX_DIM {MEMO_MAX_DIM}
#if defined(__GNUC__) && defined(__ELF__)
typedef struct {{
  casadi_int table;
  casadi_real x[SPIN_OCP_MEMO_MAX_DIM], v[SPIN_OCP_MEMO_MAX_M];
}} spin_ocp_memo_entry;
__attribute__((weak, visibility("hidden"))) __thread spin_ocp_memo_entry spin_ocp_memo_table[SPIN_OCP_MEMO_SLOTS];
#ifdef SPIN_OCP_MEMO_STATS
__attribute__((weak)) long long spin_ocp_memo_hits, spin_ocp_memo_misses;
#define SPIN_OCP_MEMO_COUNT(n) __atomic_fetch_add(&(n), 1, __ATOMIC_RELAXED)
#else
#define SPIN_OCP_MEMO_COUNT(n)
#endif
#endif
void casadi_nd_boor_memo(casadi_int table, casadi_real* ret, casadi_int n_dims, const casadi_real* all_knots, const casadi_int* offset, const casadi_int* all_degree, const casadi_int* strides, const casadi_real* c, casadi_int m, const casadi_real* all_x, const casadi_int* lookup_mode, casadi_int* iw, casadi_real* w) {{
  /* spin_ocp: casadi_nd_boor_eval remembered per thread; a hit gives the stored bits */
#if defined(__GNUC__) && defined(__ELF__)
  unsigned long long h, b;
  casadi_int k;
  spin_ocp_memo_entry* e;
  if (n_dims > SPIN_OCP_MEMO_MAX_DIM || m > SPIN_OCP_MEMO_MAX_M) {{
    casadi_nd_boor_eval(ret, n_dims, all_knots, offset, all_degree, strides, c, m, all_x, lookup_mode, iw, w);
    return;
  }}
  for (k = 0; k < m; ++k) {{
    __builtin_memcpy(&b, ret + k, sizeof b);
    if (b) {{
      casadi_nd_boor_eval(ret, n_dims, all_knots, offset, all_degree, strides, c, m, all_x, lookup_mode, iw, w);
      return;
    }}
  }}
  h = (unsigned long long) table * 0x9E3779B97F4A7C15ULL;
  for (k = 0; k < n_dims; ++k) {{
    __builtin_memcpy(&b, all_x + k, sizeof b);
    h = (h ^ b) * 0x9E3779B97F4A7C15ULL;
    h ^= h >> 29;
  }}
  e = spin_ocp_memo_table + (h >> 40) % SPIN_OCP_MEMO_SLOTS;
  if (e->table == table && __builtin_memcmp(e->x, all_x, n_dims * sizeof(casadi_real)) == 0) {{
    SPIN_OCP_MEMO_COUNT(spin_ocp_memo_hits);
    for (k = 0; k < m; ++k) ret[k] = e->v[k];
    return;
  }}
  SPIN_OCP_MEMO_COUNT(spin_ocp_memo_misses);
  casadi_nd_boor_eval(ret, n_dims, all_knots, offset, all_degree, strides, c, m, all_x, lookup_mode, iw, w);
  e->table = table;
  __builtin_memcpy(e->x, all_x, n_dims * sizeof(casadi_real));
  __builtin_memcpy(e->v, ret, m * sizeof(casadi_real));
#else
  (void) table;
  casadi_nd_boor_eval(ret, n_dims, all_knots, offset, all_degree, strides, c, m, all_x, lookup_mode, iw, w);
#endif
}}
"""

#: a call of a constant table: (ret, n_dims, knots, offset, degree, strides, coefficients, m, x,
#: lookup mode); the knots and coefficients are generated constants ``casadi_c<k>``
_CONSTANT_TABLE_CALL = re.compile(r"CASADI_PREFIX\(nd_boor_eval\)\((\w+),(\d+),(casadi_c\d+),(casadi_s\d+),"
                                  r"(casadi_s\d+),(casadi_s\d+),(casadi_c\d+),(\d+),(\w+),(casadi_s\d+),")


def with_table_memo(c_text: str) -> tuple[str, bool]:
    """``(text, replaced)``: ``c_text`` with the calls of constant B-spline tables going through
    :data:`TABLE_MEMO` (defined after CasADi's ``casadi_nd_boor_eval``), or unchanged (``replaced``
    False) where that routine is absent or its signature differs. Each distinct table (the names of
    its constants) gets its number; tables beyond ``MEMO_MAX_DIM`` axes or ``MEMO_MAX_M`` outputs,
    and tables whose coefficients are not generated constants, keep CasADi's call."""
    at = c_text.find(BOOR_SIGNATURE)
    if at < 0 or c_text.count(BOOR_SIGNATURE) != 1:
        return c_text, False
    end = c_text.find("\n}\n", at)
    if end < 0:
        return c_text, False
    end += 3
    numbers = {}

    def memo_call(m):
        ret, n_dims, knots, offset, degree, strides, coef, n_out, x, lookup = m.groups()
        if int(n_dims) > MEMO_MAX_DIM or int(n_out) > MEMO_MAX_M:
            return m.group(0)
        table = numbers.setdefault((n_dims, knots, offset, degree, strides, coef, n_out, lookup), len(numbers) + 1)
        return (f"CASADI_PREFIX(nd_boor_memo)({table},{ret},{n_dims},{knots},{offset},{degree},{strides},{coef},"
                f"{n_out},{x},{lookup},")

    body = _CONSTANT_TABLE_CALL.sub(memo_call, c_text[end:])
    if not numbers:
        return c_text, False
    return c_text[:end] + TABLE_MEMO + body, True


#: ``casadi_clear`` / ``casadi_copy`` of a literal number of values between work vectors of a
#: generated function (``w12``, ``(&w3)``, ``w7+5``). CasADi gives each work vector its own region of
#: ``w``, never null, so a copy between two different ones never overlaps
_WORK = r"(w\d+|\(&w\d+\))(\+\d+)?"
_CLEAR_CALL = re.compile(rf"(?<=\s)casadi_clear\({_WORK}, (\d+)\);")
_COPY_CALL = re.compile(rf"(?<=\s)casadi_copy\({_WORK}, (\d+), {_WORK}\);")


def _name(ref: str) -> str:
    """The work vector a reference names: ``w3`` for ``(&w3)`` and ``w3``."""
    return ref.strip("(&)")


def with_inline_moves(c_text: str) -> tuple[str, bool]:
    """``(text, replaced)``: ``c_text`` with the clears and copies of a literal number of values
    between work vectors (:data:`_CLEAR_CALL`, :data:`_COPY_CALL`) as ``__builtin_memset`` and
    ``__builtin_memcpy``, which GCC and Clang expand inline (a call each at -O1 otherwise, a tenth
    of the recovery solve): zeros and copied bits, as before. A copy within one work vector keeps
    CasADi's call; so does every other call, and every compiler but GCC and Clang."""
    at = c_text.find("\nstatic const casadi_")  # the functions follow the runtime helpers
    if at < 0:
        return c_text, False
    n = 0

    def clear(m):
        nonlocal n
        n += 1
        return f"SPIN_OCP_CLEAR({m.group(1)}{m.group(2) or ''}, {m.group(3)});"

    def copy(m):
        nonlocal n
        src, so, k, dst, do = m.groups()
        if _name(src) == _name(dst):
            return m.group(0)
        n += 1
        return f"SPIN_OCP_COPY({src}{so or ''}, {k}, {dst}{do or ''});"

    start = _functions_start(c_text, at)
    body = _COPY_CALL.sub(copy, _CLEAR_CALL.sub(clear, c_text[start:]))
    if n == 0:
        return c_text, False
    return c_text[:at] + "\n" + INLINE_MOVES + c_text[at:start] + body, True


INLINE_MOVES = """#if defined(__GNUC__)
#define SPIN_OCP_CLEAR(x, n) __builtin_memset(x, 0, (n) * sizeof(casadi_real))
#define SPIN_OCP_COPY(x, n, y) __builtin_memcpy(y, x, (n) * sizeof(casadi_real))
#else
#define SPIN_OCP_CLEAR(x, n) casadi_clear(x, n)
#define SPIN_OCP_COPY(x, n, y) casadi_copy(x, n, y)
#endif"""
