"""The fixed-point C printer: the operations of a ``FixedPlan`` as integer-only C99."""
from __future__ import annotations

from .qformat import RAW_MAX as RAW_LIMIT
from .qformat import int_literal as _int_literal
from .qformat import q_name


def _u32(v: int) -> str:
    return f"{v % 2 ** 32}U"


class FixedPrinter:
    """Prints the operations of a ``formats.fixed.FixedPlan`` as integer-only C99.

    Sums are formed on offset operands in ``uint32_t`` (every partial product and every
    intermediate wraps, which is defined; the proof keeps the final sum inside its 31 bits), then
    shifted and offset back into ``int32_t`` by ``<prefix>_q_out``: no 64-bit type, no right
    shift of a signed value.  ``helpers()`` tells which ``<prefix>_q_*`` helper functions the
    printed operations call, decided from the plan's operations by the same rules the printing
    follows.
    """

    def __init__(self, plan, prefix: str):
        self.plan = plan
        self.p = prefix

    def helpers(self) -> frozenset[str]:
        """The helpers the step and init call besides q_clamp (always emitted): any of "out",
        "mul_sign", "sgn" and "sqrt" (which brings q_abs)."""
        used = set()
        for op in self.plan.ops + self.plan.init_ops:
            if op.kind == "lin" and not self._is_constant(op) and self._exact_signed(op) is None:
                used.add("out")
            elif op.kind == "clamp" and op.out_shift < 0:
                used.add("out")
            elif op.kind == "sign":
                used.add("sgn")
            elif op.kind == "sign_mul":
                used.add("mul_sign")
            elif op.kind == "sqrt_abs":
                used.add("sqrt")
        return frozenset(used)

    def _is_constant(self, op) -> bool:
        return op.arith_err == 0.0   # a lowered sum always has its constant's rounding

    @staticmethod
    def _times(x: str, k: int) -> str:
        return x if k == 1 else f"({x} * {_u32(k)})"

    def _term(self, t) -> str:
        x = t.factors[0]
        xo = f"(uint32_t){x}"
        if t.offset > 0:
            xo = f"({xo} - {_u32(t.offset)})"
        elif t.offset < 0:
            xo = f"({xo} + {_u32(-t.offset)})"
        if t.form in ("shift", "mul1", "mul2"):
            xr = f"({xo} >> {t.pre}U)" if t.pre else xo
            if t.form != "mul2":
                return self._times(xr, t.k[0])
            lo = f"({self._times(xr, t.k[1])} >> {t.k[2]}U)"
            return f"({self._times(xr, t.k[0])} + {lo})" if t.k[0] else lo
        xh, xl = f"({xo} >> 16U)", f"({xo} & 65535U)"
        s = 16 - t.pre
        parts = [self._times(self._times(xh, t.k[0]), 1 << t.pre)] if t.k[0] else []
        for a, k in ((xl, t.k[0]), (xh, t.k[1])):
            if k:
                parts.append(f"({self._times(a, k)} >> {s}U)" if s else self._times(a, k))
        if t.form == "mul4" and t.k[1]:
            parts.append(f"({self._times(xl, t.k[1])} >> {32 - t.pre}U)")
        return f"({' + '.join(parts)})"

    def _exact_signed(self, op) -> str | None:
        """An exact sum of power-of-two multiples (no shift back, no rounding: e = y - x1_hat) as
        plain int32_t arithmetic, where the proved raw ranges keep every partial sum inside int32;
        None otherwise.  The value is the offset form's, bit for bit."""
        if op.sum_shift != 0 or op.base or not op.terms or any(t.form != "shift" or t.pre for t in op.terms):
            return None
        const = op.const_value * 2.0 ** op.acc_frac
        if const != round(const):
            return None
        lo = hi = 0
        parts = []
        for t in op.terms:
            xlo, xhi = self.plan.raw_ranges[t.factors[0]]
            a, b = sorted((t.sign * t.k[0] * xlo, t.sign * t.k[0] * xhi))
            lo, hi = lo + a, hi + b
            if not (-RAW_LIMIT <= a and b <= RAW_LIMIT and -RAW_LIMIT <= lo and hi <= RAW_LIMIT):
                return None
            x = self._times(t.factors[0], t.k[0]) if t.k[0] == 1 else f"({t.factors[0]} * {t.k[0]})"
            parts.append(("+" if t.sign > 0 else "-", x))
        c = int(round(const))
        if not -RAW_LIMIT <= lo + c <= hi + c <= RAW_LIMIT:
            return None
        text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
        text += "".join(f" {sg} {x}" for sg, x in parts[1:])
        if c:
            text += f" {'+' if c > 0 else '-'} {_int_literal(abs(c))}"
        return text

    def rhs(self, op) -> str:
        p = self.p
        if op.kind == "lin":
            if self._is_constant(op):   # a constant (an initial value)
                return _int_literal(op.const_raw)
            exact = self._exact_signed(op)
            if exact is not None:
                return exact
            acc = _u32(op.const_raw)
            for t in op.terms:
                if t.form != "zero":      # below the sum's tolerance: folded in its constant
                    acc += f" {'+' if t.sign > 0 else '-'} {self._term(t)}"
            out = f"{p}_q_out({acc}, {op.sum_shift}U, {_int_literal(op.sum_off)})"
            return f"{op.base} + {out}" if op.base else out
        if op.kind == "clamp":
            x, lo, hi = op.args
            clamped = f"{p}_q_clamp({x}, {_int_literal(lo)}, {_int_literal(hi)})"
            if op.out_shift > 0:   # exact: the clamped value fits the finer format by construction
                return f"({clamped} * {_int_literal(1 << op.out_shift)})"
            if op.out_shift < 0:
                return f"{p}_q_out((uint32_t){clamped} + {_u32(op.const_raw)}, {-op.out_shift}U, " \
                       f"{_int_literal(op.sum_off)})"
            return clamped
        if op.kind == "gate":
            dv, ueq, u, sense = op.args
            up, down = (">", "<") if sense > 0 else ("<", ">")
            return f"((({ueq} > {u}) && ({dv} {up} 0)) || (({ueq} < {u}) && ({dv} {down} 0))) ? 0 : {dv}"
        if op.kind == "sign":
            return f"{p}_q_sgn({op.args[0]})"
        if op.kind == "sign_mul":
            return f"{p}_q_mul_sign({op.args[0]}, {op.args[1]})"
        if op.kind == "sqrt_abs":
            x = op.args[0]
            k = op.sqrt_shift
            mag = f"{p}_q_abs({x})"
            if k > 0:
                mag = f"({mag} << {k}U)"
            elif k < 0:
                mag = f"(({mag} + {1 << (-k - 1)}U) >> {-k}U)"
            return f"{p}_q_sqrt({mag})"
        raise AssertionError(op.kind)

    def describe(self, op) -> str:
        iv = self.plan.ranges[op.target]
        lo, hi = self.plan.raw_ranges[op.target]
        text = f"{q_name(self.plan.frac[op.target])}, proved range [{iv.lo:.6g}, {iv.hi:.6g}], raw [{lo}, {hi}]"
        if op.kind == "lin" and op.terms:
            forms = ", ".join(f"{t.factors[0]}: {t.form}" for t in op.terms)
            text += f"; sum in Q{31 - op.acc_frac}.{op.acc_frac}, products {forms}"
        return text
