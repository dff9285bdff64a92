"""Symbolic derivation of the exact platform dynamics (docs/model.md, sections 2-3); writes the model terms.

Development-time tool (needs sympy): ``python -m plant_fmu.generate_dynamics`` (re)writes
``plant_fmu/dynamics_generated.py``, a plain-Python module that the FMUs import without sympy, and from the
same expressions and common subexpressions ``plant_fmu/native/dynamics_generated.{c,h}`` for the native
core: each C statement is the Python statement's evaluation tree, printed in C (see :func:`c_expression`).

Derivation, in the minimal coordinates q = [l1, l2, l3, gamma] with the panel pose (p_z, alpha, beta):

* pose rates x_dot = R q_dot with R = [E4; J_p], J_p = [J_z; J_alpha; J_beta] (model section 2);
* T = robot (section 3.1) + the person as a rigid body fixed to the panel (section 3.5), written in the
  7 rates x_dot; M_bar = Hessian of T in x_dot and M = R^T M_bar R = Hessian of T(R q_dot) in q_dot;
* h = C(q, dq) dq = M_dot dq - 1/2 d/dq (dq^T M dq), with d/dq_i = J_alpha,i d/dalpha + J_beta,i d/dbeta;
  the emitted code uses the equal projected form h = R^T (M_bar R_dot dq + c_bar) of eq. (8) (half the
  operations), and generation fails unless both forms agree numerically at sample states;
* D = dV_robot/dq for V_robot = g [m_2 (l1 + l2 + l3) + m_p p_z] and Z = dz_h/dq (person CoM height).

sin/cos of alpha and beta are symbols (sa, ca, sb, cb) throughout; d/dalpha acts on them by the chain rule.
"""

from __future__ import annotations

import ast
import functools
import math
import sys
import time
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from plant_fmu.parameters import PERSON_FIELDS, ROBOT_FIELDS, STROKE_FIELDS

PARAMETER_ORDER = tuple(n for n in ROBOT_FIELDS if n not in STROKE_FIELDS) + PERSON_FIELDS
"""Order of the parameter tuple P passed to the generated ``model_terms``."""

OUTPUT_ORDER = (
    "M11",
    "M12",
    "M13",
    "M14",
    "M22",
    "M23",
    "M24",
    "M33",
    "M34",
    "M44",
    "h1",
    "h2",
    "h3",
    "h4",
    "D1",
    "D2",
    "D3",
    "D4",
    "Z1",
    "Z2",
    "Z3",
    "Z4",
)
"""Order of the flat tuple returned by the generated ``model_terms``."""

RATE_NAMES = ("dl1", "dl2", "dl3", "dgamma")
"""Names of the joint rates q_dot = [dl1, dl2, dl3, dgamma] [m/s, rad/s] in the generated code."""

ANGLE_FUNCTIONS = (
    ("sa", "sin", "alpha"),
    ("ca", "cos", "alpha"),
    ("sb", "sin", "beta"),
    ("cb", "cos", "beta"),
)
"""The symbols sa, ca, sb, cb as the generated code computes them from the panel tilt alpha, beta [rad]."""

TARGET = Path(__file__).with_name("dynamics_generated.py")
"""File written by ``python -m plant_fmu.generate_dynamics``."""

C_TARGET = Path(__file__).with_name("native") / "dynamics_generated.c"
H_TARGET = C_TARGET.with_suffix(".h")
"""The native flavour's model terms, written by the same run from the same expressions."""

_UPPER = ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))


class _Symbols:
    """All sympy symbols of the derivation (parameters, sin/cos of the angles, rates)."""

    def __init__(self) -> None:
        self.par = {name: sp.Symbol(name, real=True) for name in PARAMETER_ORDER}
        self.sa, self.ca, self.sb, self.cb = sp.symbols("sa ca sb cb", real=True)
        self.dq = sp.Matrix(sp.symbols(" ".join(RATE_NAMES), real=True))


def _d_alpha(s: _Symbols, expr: sp.Expr) -> sp.Expr:
    """d/dalpha of an expression in (sa, ca, sb, cb): d sa = ca, d ca = -sa."""
    return s.ca * sp.diff(expr, s.sa) - s.sa * sp.diff(expr, s.ca)


def _d_beta(s: _Symbols, expr: sp.Expr) -> sp.Expr:
    """d/dbeta of an expression in (sa, ca, sb, cb): d sb = cb, d cb = -sb."""
    return s.cb * sp.diff(expr, s.sb) - s.sb * sp.diff(expr, s.cb)


def _canonical(s: _Symbols, expr: sp.Expr) -> sp.Expr:
    """Expand and use sa^2 = 1 - ca^2, sb^2 = 1 - cb^2: a Laurent polynomial in ca, cb, at most linear in sa, sb."""

    def is_even_power(e: sp.Expr) -> bool:
        return e.is_Pow and e.base in (s.sa, s.sb) and e.exp.is_Integer and int(e.exp) >= 2

    def reduce_power(e: sp.Pow) -> sp.Expr:
        n = int(e.exp)
        partner = s.ca if e.base == s.sa else s.cb
        return e.base ** (n % 2) * (1 - partner**2) ** (n // 2)

    return sp.expand(sp.expand(expr).replace(is_even_power, reduce_power))


def pose_jacobian_rows(s: _Symbols) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Rows J_z, J_alpha, J_beta of J_p = dp/dq (model section 2) as 1x4 sympy matrices."""
    a, sa, ca, sb, cb = s.par["a"], s.sa, s.ca, s.sb, s.cb
    r3 = sp.sqrt(3)
    j_z = sp.Matrix([[1, 1, 1, 0]]) / 3
    j_alpha = sp.Matrix([[0, 1, -1, 0]]) / (2 * r3 * a * ca)
    j_beta = sp.Matrix([[-2 * ca, ca + r3 * sa * sb, ca - r3 * sa * sb, 0]]) / (6 * a * ca**2 * cb)
    return j_z, j_alpha, j_beta


def _check_pose_jacobian(s: _Symbols, rows: tuple[sp.Matrix, sp.Matrix, sp.Matrix]) -> None:
    """Check J_p = -Phi_z^-1 Phi_a of the constraint c_i = l_i - p_z - y_i sa + x_i ca sb at sample angles."""
    a = s.par["a"]
    r3 = sp.sqrt(3)
    joints = ((2 * a, 0), (-a, r3 * a), (-a, -r3 * a))
    phi_z = sp.Matrix([[-1, -(y * s.ca + x * s.sa * s.sb), x * s.ca * s.cb] for x, y in joints])
    phi_a = sp.Matrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]])
    for alpha, beta in ((sp.Rational(3, 10), sp.Rational(-2, 10)), (sp.Rational(-1, 10), sp.Rational(4, 10))):
        point = {s.sa: sp.sin(alpha), s.ca: sp.cos(alpha), s.sb: sp.sin(beta), s.cb: sp.cos(beta), a: 0.5}
        j_p = (-phi_z.subs(point).inv() * phi_a).evalf()
        expected = sp.Matrix.vstack(*rows).subs(point).evalf()
        if max(abs(v) for v in (j_p - expected)) > 1e-12:
            raise RuntimeError(f"pose Jacobian disagrees with the constraint at alpha={alpha}, beta={beta}")


def _rotation(s: _Symbols, sg: sp.Symbol, cg: sp.Symbol) -> sp.Matrix:
    """Panel orientation Rz(gamma) Rx(alpha) Ry(beta) in terms of sin/cos symbols."""
    rz = sp.Matrix([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    rx = sp.Matrix([[1, 0, 0], [0, s.ca, -s.sa], [0, s.sa, s.ca]])
    ry = sp.Matrix([[s.cb, 0, s.sb], [0, 1, 0], [-s.sb, 0, s.cb]])
    return rz * rx * ry


def body_angular_velocity(s: _Symbols, dgamma: sp.Expr, dalpha: sp.Expr, dbeta: sp.Expr) -> sp.Matrix:
    """omega_b = vee(R^T R_dot) of the panel (model section 3.1), in panel axes [rad/s]."""
    sa, ca, sb, cb = s.sa, s.ca, s.sb, s.cb
    return sp.Matrix([dalpha * cb - dgamma * sb * ca, dbeta + dgamma * sa, dalpha * sb + dgamma * ca * cb])


def _check_panel_velocities(s: _Symbols) -> None:
    """Check omega_b (section 3.1) and the person's CoM velocity in panel axes against R = Rz Rx Ry directly.

    omega_b must equal vee(R^T R_dot) and R^T (dp_z e_z + R_dot r_h) must equal dp_z R^T e_z + omega_b x r_h,
    identically in gamma (which is why T does not depend on gamma).
    """
    sg, cg = sp.symbols("sg cg", real=True)
    w_g, w_a, w_b, w_z = sp.symbols("w_g w_a w_b w_z", real=True)
    r_h = sp.Matrix([s.par["x_h"], s.par["y_h"], s.par["h_h"]])
    rot = _rotation(s, sg, cg)
    rot_dot = (
        (cg * rot.diff(sg) - sg * rot.diff(cg)) * w_g
        + (s.ca * rot.diff(s.sa) - s.sa * rot.diff(s.ca)) * w_a
        + (s.cb * rot.diff(s.sb) - s.sb * rot.diff(s.cb)) * w_b
    )
    omega_hat = rot.T * rot_dot
    omega = body_angular_velocity(s, w_g, w_a, w_b)
    v_world = w_z * sp.Matrix([0, 0, 1]) + rot_dot * r_h
    v_body = w_z * _e_z_in_panel_axes(s) + omega.cross(r_h)
    unit = {cg**2: 1 - sg**2, s.ca**2: 1 - s.sa**2, s.cb**2: 1 - s.sb**2}
    for label, lhs, rhs in (
        ("omega_b", sp.Matrix([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]]), omega),
        ("person velocity", rot.T * v_world, v_body),
    ):
        diff = (lhs - rhs).applyfunc(lambda e: sp.expand(sp.expand(e).subs(unit)))
        if any(e != 0 for e in diff):
            raise RuntimeError(f"{label} disagrees with the rotation matrices: {list(diff)}")


def _e_z_in_panel_axes(s: _Symbols) -> sp.Matrix:
    """World vertical R^T e_z expressed in panel axes (independent of gamma)."""
    return sp.Matrix([-s.sb * s.ca, s.sa, s.ca * s.cb])


def _coriolis_lagrange(
    s: _Symbols, m_full: sp.Matrix, j_alpha: sp.Matrix, j_beta: sp.Matrix
) -> list[sp.Expr]:
    """h = M_dot dq - 1/2 d/dq(dq^T M dq), d/dq_i = J_alpha,i d/dalpha + J_beta,i d/dbeta (model 3.4)."""
    dq = s.dq
    alpha_dot = (j_alpha * dq)[0, 0]
    beta_dot = (j_beta * dq)[0, 0]
    m_dq = m_full * dq
    m_alpha_dq = m_dq.applyfunc(lambda e: _d_alpha(s, e))
    m_beta_dq = m_dq.applyfunc(lambda e: _d_beta(s, e))
    half_da = (dq.T * m_alpha_dq)[0, 0] / 2
    half_db = (dq.T * m_beta_dq)[0, 0] / 2
    return [
        m_alpha_dq[k] * alpha_dot + m_beta_dq[k] * beta_dot - j_alpha[k] * half_da - j_beta[k] * half_db
        for k in range(4)
    ]


def _coriolis_projected(s: _Symbols, m_bar: sp.Matrix, r_mat: sp.Matrix) -> list[sp.Expr]:
    """The same h in the projected form of eq. (8): h = R^T (M_bar R_dot dq + c_bar(x_dot)), x_dot = R dq.

    c_bar = M_bar_dot x_dot - 1/2 d/dx(x_dot^T M_bar x_dot) is the Coriolis vector of the redundant
    coordinates x (M_bar depends on alpha, beta only); it needs far fewer operations than the Lagrange form.
    """
    dq = s.dq
    x_dot = r_mat * dq
    alpha_dot, beta_dot = x_dot[5], x_dot[6]
    mb_a = m_bar.applyfunc(lambda e: _d_alpha(s, e))
    mb_b = m_bar.applyfunc(lambda e: _d_beta(s, e))
    c_bar = (mb_a * alpha_dot + mb_b * beta_dot) * x_dot
    c_bar[5] -= (x_dot.T * mb_a * x_dot)[0, 0] / 2
    c_bar[6] -= (x_dot.T * mb_b * x_dot)[0, 0] / 2
    r_dot = r_mat.applyfunc(lambda e: _d_alpha(s, e) * alpha_dot + _d_beta(s, e) * beta_dot)
    return list(r_mat.T * (m_bar * (r_dot * dq) + c_bar))


def _check_coriolis_forms(s: _Symbols, h_lagrange: list[sp.Expr], h_projected: list[sp.Expr]) -> None:
    """Check that the Lagrange and the projected forms of h agree at sample states (relative 1e-12)."""
    args = [s.par[name] for name in PARAMETER_ORDER] + [s.sa, s.ca, s.sb, s.cb] + list(s.dq)
    f_lagrange = sp.lambdify(args, h_lagrange, modules="math")
    f_projected = sp.lambdify(args, h_projected, modules="math")
    params = (0.5, 30.0, 10.0, 3.0, 3.6, 4.1, 7.2, 50.0, 9.8, 91.8, 0.03, -0.02, 0.4, 8.0, 7.0, 3.0)
    for alpha, beta, rates in ((0.2, -0.15, (0.3, -0.2, 0.1, 0.7)), (-0.1, 0.25, (-0.4, 0.5, 0.2, -1.1))):
        values = (*params, math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta), *rates)
        lhs, rhs = f_lagrange(*values), f_projected(*values)
        scale = max(abs(v) for v in lhs)
        if max(abs(x - y) for x, y in zip(lhs, rhs)) > 1e-12 * scale:
            raise RuntimeError(f"Lagrange and projected forms of h disagree: {lhs} vs {rhs}")


def derive(s: _Symbols) -> dict[str, sp.Expr]:
    """Symbolic M (upper triangle), h = C dq, D_robot and Z as expressions in parameters, sin/cos, rates."""
    p = s.par
    sa, ca, sb, cb = s.sa, s.ca, s.sb, s.cb
    j_z, j_alpha, j_beta = pose_jacobian_rows(s)
    _check_pose_jacobian(s, (j_z, j_alpha, j_beta))
    _check_panel_velocities(s)

    # T in the seven rates x_dot = [dl1, dl2, dl3, dgamma, dp_z, dalpha, dbeta]
    xd = sp.Matrix(sp.symbols("xd_l1 xd_l2 xd_l3 xd_gamma xd_pz xd_alpha xd_beta", real=True))
    d_pz, d_alpha, d_beta = xd[4], xd[5], xd[6]
    omega = body_angular_velocity(s, xd[3], d_alpha, d_beta)
    i_p = sp.diag(p["I_px"], p["I_py"], p["I_pz"])
    i_h = sp.diag(p["I_hx"], p["I_hy"], p["I_hz"])
    r_h = sp.Matrix([p["x_h"], p["y_h"], p["h_h"]])
    # person CoM velocity in panel axes: R^T (dp_z e_z) + omega_b x r_h (|.| is that of the world velocity)
    v_h = d_pz * _e_z_in_panel_axes(s) + omega.cross(r_h)
    kinetic = (
        sp.Rational(1, 2) * (p["m_2"] + p["m_dc"]) * (xd[0] ** 2 + xd[1] ** 2 + xd[2] ** 2)
        + sp.Rational(1, 2) * p["I_gamma0"] * xd[3] ** 2
        + sp.Rational(1, 2) * p["m_p"] * d_pz**2
        + sp.Rational(1, 2) * (omega.T * (i_p + i_h) * omega)[0, 0]
        + sp.Rational(1, 2) * p["m_h"] * (v_h.T * v_h)[0, 0]
    )
    m_bar = sp.hessian(kinetic, list(xd)).applyfunc(lambda e: _canonical(s, e))
    r_mat = sp.Matrix.vstack(sp.eye(4), j_z, j_alpha, j_beta)
    m_full = r_mat.T * m_bar * r_mat

    # h = C dq: the Lagrange form of section 3.4 is the definition; the equal projected form is emitted
    h = _coriolis_projected(s, m_bar, r_mat)
    _check_coriolis_forms(s, _coriolis_lagrange(s, m_full, j_alpha, j_beta), h)

    # gravity: D = dV_robot/dq, Z = dz_h/dq (chain rule through p_z, alpha, beta)
    leg = sp.Matrix([[1, 1, 1, 0]])
    d_robot = p["g"] * (p["m_2"] * leg + p["m_p"] * j_z)
    z_tilt = p["y_h"] * sa - p["x_h"] * ca * sb + p["h_h"] * ca * cb  # z_h - p_z
    z_grad = j_z + _d_alpha(s, z_tilt) * j_alpha + _d_beta(s, z_tilt) * j_beta

    out: dict[str, sp.Expr] = {}
    for name, (i, j) in zip(OUTPUT_ORDER[:10], _UPPER):
        out[name] = m_full[i, j]
    for k in range(4):
        out[f"h{k + 1}"] = h[k]
        out[f"D{k + 1}"] = d_robot[k]
        out[f"Z{k + 1}"] = z_grad[k]
    return out


class _FastPrinter(PythonCodePrinter):
    """Python printer that writes small integer powers as (parenthesised) products (faster than ``**``)."""

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        base, exp = expr.base, expr.exp
        if exp.is_Integer and 1 <= abs(int(exp)) <= 4:
            b = self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"] + 1)
            prod = "*".join([b] * abs(int(exp)))
            if int(exp) == 1:
                return b
            if int(exp) > 0:
                return f"({prod})"  # parenthesised: the Mul printer may put it in a denominator
            return f"(1/{b})" if int(exp) == -1 else f"(1/({prod}))"
        if exp == sp.Rational(1, 2):
            return f"math.sqrt({self._print(base)})"
        return super()._print_Pow(expr, rational=rational)


@functools.lru_cache(maxsize=1)
def _printed_terms() -> tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str], ...], int]:
    """Python code of the CSE temporaries and of the 22 outputs as (name, code) pairs, and the operation count."""
    s = _Symbols()
    exprs = derive(s)
    sqrt3 = sp.Symbol("SQRT3", positive=True)
    outputs = [exprs[name].xreplace({sp.sqrt(3): sqrt3}) for name in OUTPUT_ORDER]
    replacements, reduced = sp.cse(outputs, symbols=sp.numbered_symbols("x"), order="canonical")
    printer = _FastPrinter({"standard": "python3", "fully_qualified_modules": True})
    n_ops = sum(sp.count_ops(e) for _, e in replacements) + sum(sp.count_ops(e) for e in reduced)
    temporaries = tuple((str(sym), printer.doprint(expr)) for sym, expr in replacements)
    results = tuple(
        (name, repr(float(expr)) if expr.is_Number else printer.doprint(expr))
        for name, expr in zip(OUTPUT_ORDER, reduced)
    )
    return temporaries, results, n_ops


def generate_source() -> str:
    """Text of plant_fmu/dynamics_generated.py; deterministic for a given sympy version."""
    temporaries, results, n_ops = _printed_terms()

    lines = [
        "# GENERATED FILE - do not edit by hand.",
        "# Generated by `python -m plant_fmu.generate_dynamics` from plant_fmu/generate_dynamics.py",
        f"# (sympy {sp.__version__}); regenerate after changing the derivation there.",
        '"""Exact nonlinear dynamics terms M(alpha, beta), h = C(q, dq) dq, D, Z of the platform (generated).',
        "",
        "Plain Python (math only). Use plant_fmu.dynamics, which documents units and packs the parameters.",
        '"""',
        "",
        "import math",
        "",
        f"PARAMETER_ORDER = {PARAMETER_ORDER!r}",
        '"""Order of the parameter tuple P of model_terms (SI units: m, kg, kg*m^2, m/s^2)."""',
        "",
        f"OUTPUT_ORDER = {OUTPUT_ORDER!r}",
        '"""Order of the 22 floats returned by model_terms."""',
        "",
        "SQRT3 = math.sqrt(3.0)",
        "",
        f"OPERATION_COUNT = {n_ops}",
        '"""Number of arithmetic operations after common-subexpression elimination (sympy count_ops)."""',
        "",
        "",
        "def model_terms(P, alpha, beta, dl1, dl2, dl3, dgamma):",
        '    """Upper triangle of M [kg, kg*m, kg*m^2], h = C dq [N, N*m], D_robot [N], Z = dz_h/dq [1, m/rad].',
        "",
        "    P follows PARAMETER_ORDER; alpha, beta [rad] is the panel tilt; dl1..dl3 [m/s], dgamma [rad/s].",
        '    """',
        "    " + ", ".join(PARAMETER_ORDER) + " = P",
    ]
    lines += [f"    {name} = math.{function}({angle})" for name, function, angle in ANGLE_FUNCTIONS]
    for name, code in temporaries:
        lines.append(f"    {name} = {code}")
    for name, code in results:
        lines.append(f"    {name} = {code}")
    lines.append("    return (" + ", ".join(OUTPUT_ORDER[:10]) + ",")
    lines.append("            " + ", ".join(OUTPUT_ORDER[10:]) + ")")
    text = "\n".join(lines) + "\n"
    compile(text, str(TARGET), "exec")  # fail here rather than at import time
    return text


# ---------------------------------------------------------------------------------------------------
# C printer: the Python statements' evaluation trees in C99

_C_PRECEDENCE = {ast.Add: 1, ast.Sub: 1, ast.Mult: 2, ast.Div: 2}
_C_OPERATOR = {ast.Add: " + ", ast.Sub: " - ", ast.Mult: "*", ast.Div: "/"}
_C_UNARY = 3
_C_ATOM = 4


def _c_number(value: object) -> str:
    """C double literal of a Python int or float constant with the same value (ints exact below 2**53)."""
    if type(value) is int and abs(value) < 2**53:
        return f"{value}.0"
    if type(value) is float and math.isfinite(value):
        text = repr(value)
        return text if any(c in text for c in ".e") else text + ".0"
    raise ValueError(f"the C printer cannot write the constant {value!r}")


def _is_number(node: ast.expr) -> bool:
    """A literal number, possibly negated (-1)."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        node = node.operand
    return isinstance(node, ast.Constant)


def _c_node(node: ast.expr) -> tuple[str, int]:
    """C text of one Python expression node and its C precedence (higher binds tighter)."""
    if isinstance(node, ast.BinOp) and type(node.op) in _C_PRECEDENCE:
        precedence = _C_PRECEDENCE[type(node.op)]
        left, left_precedence = _c_node(node.left)
        right, right_precedence = _c_node(node.right)
        # both languages associate + - * / to the left: a right operand of equal precedence needs parentheses
        if left_precedence < precedence:
            left = f"({left})"
        if right_precedence <= precedence:
            right = f"({right})"
        text = left + _C_OPERATOR[type(node.op)] + right
        if _is_number(node.left) and isinstance(node.right, ast.Constant):
            # a constant such as 1/3: Python divides the two numbers at run time, C as a constant expression,
            # both correctly rounded; the parentheses only keep it readable as one number
            return f"({text})", _C_ATOM
        return text, precedence
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        operand, operand_precedence = _c_node(node.operand)
        if operand_precedence <= _C_UNARY:  # also keeps "- -x" from becoming the C decrement "--x"
            operand = f"({operand})"
        return "-" + operand, _C_UNARY
    if isinstance(node, ast.Constant):
        return _c_number(node.value), _C_ATOM
    if isinstance(node, ast.Name):
        return node.id, _C_ATOM
    if (
        isinstance(node, ast.Call)
        and ast.unparse(node.func) == "math.sqrt"
        and len(node.args) == 1
        and not node.keywords
    ):
        return f"sqrt({_c_node(node.args[0])[0]})", _C_ATOM
    raise ValueError(f"the C printer cannot write {ast.unparse(node)!r}")


def _normalised_tree(code: str) -> str:
    """Evaluation tree of a Python or C expression with numbers as floats and math.sqrt as sqrt."""

    class Normalise(ast.NodeTransformer):
        def visit_Constant(self, node: ast.Constant) -> ast.Constant:
            return ast.Constant(float(node.value))

        def visit_Attribute(self, node: ast.Attribute) -> ast.expr:
            return ast.Name(node.attr, ast.Load()) if ast.unparse(node) == "math.sqrt" else node

    return ast.dump(Normalise().visit(ast.parse(code, mode="eval")))


def c_expression(code: str) -> str:
    """C99 text of a printed Python expression with the same evaluation tree: the same operations in the same order.

    Python and C agree on the precedence and left associativity of + - * / and unary minus, so the tree is
    written with parentheses where C needs them. Integer literals become doubles: Python's int-float
    arithmetic and true division (1/3) compute exactly what C computes on the doubles. Fails on anything
    else (``**``, other calls), and checks the result by parsing it back (the C text is Python syntax too).
    """
    text, _ = _c_node(ast.parse(code, mode="eval").body)
    if _normalised_tree(text) != _normalised_tree(code):
        raise RuntimeError(f"C printer changed the evaluation tree of {code!r}: {text!r}")
    return text


def _c_name(name: str) -> str:
    """Upper-case C identifier part of a parameter or output name (I_px -> I_PX)."""
    return name.upper()


def generate_c_header() -> str:
    """Text of plant_fmu/native/dynamics_generated.h (index names, counts and the function)."""
    parameters = ",\n".join(f"    FDSC_PARAM_{_c_name(name)} = {i}" for i, name in enumerate(PARAMETER_ORDER))
    terms = ",\n".join(f"    FDSC_TERM_{_c_name(name)} = {i}" for i, name in enumerate(OUTPUT_ORDER))
    return f"""/* GENERATED FILE - do not edit by hand.
 * Generated by `python -m plant_fmu.generate_dynamics` from plant_fmu/generate_dynamics.py
 * (sympy {sp.__version__}); regenerate after changing the derivation there.
 *
 * Exact nonlinear dynamics terms of the platform for the native core: the C twin of
 * plant_fmu/dynamics_generated.py (same expressions, same common subexpressions, same order of operations).
 */
#ifndef FDSC_DYNAMICS_GENERATED_H
#define FDSC_DYNAMICS_GENERATED_H

#define FDSC_MODEL_PARAMETER_COUNT {len(PARAMETER_ORDER)}
#define FDSC_MODEL_TERM_COUNT {len(OUTPUT_ORDER)}

/* Index of each entry of the parameter vector P (Python: PARAMETER_ORDER) [SI units: m, kg, kg*m^2, m/s^2]. */
enum FdscModelParameter {{
{parameters}
}};

/* Index of each model term in out[] (Python: OUTPUT_ORDER): upper triangle of M [kg, kg*m, kg*m^2],
 * h = C(q, dq) dq [N, N*m], D_robot [N], Z = dz_h/dq [1, m/rad]. */
enum FdscModelTerm {{
{terms}
}};

/* The 22 model terms at the panel tilt (alpha, beta) [rad] and the joint rates dl1..dl3 [m/s],
 * dgamma [rad/s], bit for bit what plant_fmu.dynamics_generated.model_terms returns (glibc, no FMA).
 * P follows enum FdscModelParameter. */
void fdsc_model_terms(const double P[FDSC_MODEL_PARAMETER_COUNT], double alpha, double beta, double dl1,
                      double dl2, double dl3, double dgamma, double out[FDSC_MODEL_TERM_COUNT]);

#endif
"""


def generate_c_source() -> str:
    """Text of plant_fmu/native/dynamics_generated.c; deterministic for a given sympy version."""
    temporaries, results, n_ops = _printed_terms()
    used = set()
    for _, code in (*temporaries, *results):
        used.update(node.id for node in ast.walk(ast.parse(code, mode="eval")) if isinstance(node, ast.Name))
    lines = [
        "/* GENERATED FILE - do not edit by hand.",
        " * Generated by `python -m plant_fmu.generate_dynamics` from plant_fmu/generate_dynamics.py",
        f" * (sympy {sp.__version__}); regenerate after changing the derivation there.",
        " *",
        " * Every statement is the evaluation tree of the same statement of plant_fmu/dynamics_generated.py",
        f" * ({n_ops} operations after common-subexpression elimination); compile without FP contraction.",
        " */",
        '#include "fdsc_fp.h"',
        "",
        '#include "dynamics_generated.h"',
        "",
        "#include <math.h>",
        "",
        "void fdsc_model_terms(const double P[FDSC_MODEL_PARAMETER_COUNT], double alpha, double beta, double dl1,",
        "                      double dl2, double dl3, double dgamma, double out[FDSC_MODEL_TERM_COUNT]) {",
        f"    const double SQRT3 = {math.sqrt(3.0)!r}; /* math.sqrt(3.0) */",
    ]
    for name in PARAMETER_ORDER:
        if name in used:
            lines.append(f"    const double {name} = P[FDSC_PARAM_{_c_name(name)}];")
    lines += [f"    const double {name} = {function}({angle});" for name, function, angle in ANGLE_FUNCTIONS]
    for name, code in temporaries:
        lines.append(f"    const double {name} = {c_expression(code)};")
    for name, code in results:
        lines.append(f"    out[FDSC_TERM_{_c_name(name)}] = {c_expression(code)};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def generate_sources() -> dict[Path, str]:
    """Every generated file and its text, from one derivation."""
    return {TARGET: generate_source(), C_TARGET: generate_c_source(), H_TARGET: generate_c_header()}


def main() -> int:
    """Regenerate plant_fmu/dynamics_generated.py and plant_fmu/native/dynamics_generated.{c,h}; report the time [s]."""
    start = time.perf_counter()
    for target, text in generate_sources().items():
        target.write_text(text, encoding="utf-8")
        print(f"wrote {target} ({len(text.splitlines())} lines)")
    print(f"in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
