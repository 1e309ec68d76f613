"""The fixed-point C printer: the operations of a ``FixedPlan`` as integer-only C99."""
from __future__ import annotations

from .ops import offset_fits_int32
from .qformat import RAW_MAX as RAW_LIMIT
from .qformat import int_literal as _int_literal
from .qformat import q_name

STATEMENT_INDENT = " " * 4      # the templates' indentation of a statement in a function body
CONTINUATION = STATEMENT_INDENT * 2
HELPER_FORMS = ("mul2", "mul3", "mul4")   # the product forms of more than one partial product
HELPER_LINE = 100     # a helper's return or a clamp's offset operand longer than this is broken (120 columns in all)
_HOW = {"mul2": "from two 32-bit products",
        "mul3": "from three 16 x 16-bit partial products of the halves of x (the low halves' product, below one "
                "unit of the sum, left out)",
        "mul4": "from all four 16 x 16-bit partial products of the halves of x"}


def _u32(v: int) -> str:
    return f"{v % 2 ** 32}U"


def _times(x: str, k: int) -> str:
    """``x`` times the constant ``k`` in uint32_t arithmetic (``x`` itself for 1)."""
    return x if k == 1 else f"({x} * {_u32(k)})"


def _wrapped_call(function: str, lines: list[str], tail: str) -> str:
    """``function(`` with ``lines`` one a line at CONTINUATION (the first argument), then ``tail``
    (the other arguments) on a line of its own."""
    body = "".join(f"\n{CONTINUATION}{line}" for line in lines)
    return f"{function}({body},\n{CONTINUATION}{tail})"


class FixedPrinter:
    """Prints the operations of a ``formats.fixed.FixedPlan`` as integer-only C99.

    Sums are formed on offset operands in ``uint32_t`` (every partial product and every
    intermediate wraps, which is defined; the proof keeps the final sum inside its 31 bits), then
    shifted and offset back into ``int32_t`` by ``<prefix>_q_out``: no 64-bit type, no right
    shift of a signed value.  ``helpers()`` tells which ``<prefix>_q_*`` helper functions the
    printed operations call, decided from the plan's operations by the same rules the printing
    follows.

    Layout (the statements sit at ``STATEMENT_INDENT`` in the step and the init): a sum of
    products goes one term a line at ``CONTINUATION``, its constant first and the shift and
    offset of ``q_out`` last.  A product of more than one partial product (``HELPER_FORMS``) is
    a call of its own ``static inline`` helper ``<prefix>_<sum>_<factor>_product`` on the offset
    operand (``product_helpers``): called once, so gcc inlines it at -O2 and -Os alike and the
    step costs what the same products written in the sum cost.
    """

    def __init__(self, plan, prefix: str):
        self.plan = plan
        self.p = prefix

    def helpers(self) -> frozenset[str]:
        """The helpers the step and init call besides q_clamp (always emitted) and the product
        helpers (``product_helpers``): any of "out", "offset", "mul_sign", "sgn" and "sqrt"
        (which brings q_abs)."""
        used = set()
        for op in self.plan.ops + self.plan.init_ops:
            summed = op.kind == "lin" and not self._is_constant(op) and self._exact_signed(op) is None
            if summed:
                used.add("out")
            elif op.kind == "clamp" and op.out_shift < 0:
                used.add("out")
            elif op.kind == "sign":
                used.add("sgn")
            elif op.kind == "sign_mul":
                used.add("mul_sign")
            elif op.kind == "sqrt_abs":
                used.add("sqrt")
            if (summed and any(t.form != "zero" and t.signed_offset for t in op.terms)) or \
                    (op.kind == "clamp" and op.out_shift < 0 and self._clamp_offset_signed(op)):
                used.add("offset")
        return frozenset(used)

    def _clamp_offset_signed(self, op) -> bool:
        """Whether a clamp into a coarser format forms its offset sum in int32_t (``Term.signed_offset``):
        over the clamped value's proved range (the clamp's limits and its operand's range)."""
        x, lo, hi = op.args
        xlo, xhi = self.plan.raw_ranges.get(x, (lo, hi))
        return offset_fits_int32(max(lo, xlo), min(hi, xhi), op.const_raw)

    def _is_constant(self, op) -> bool:
        return op.arith_err == 0.0   # a lowered sum always has its constant's rounding

    def _offset_operand(self, t) -> str:
        """The term's factor minus the low end of its raw range, as uint32_t (never negative): formed
        in int32_t where it fits (``Term.signed_offset``), else modulo 2^32."""
        if t.signed_offset:
            return f"{self.p}_q_offset({t.factors[0]}, {_int_literal(-t.offset)})"
        xo = f"(uint32_t){t.factors[0]}"
        if t.offset > 0:
            return f"{xo} - {_u32(t.offset)}"
        if t.offset < 0:
            return f"{xo} + {_u32(-t.offset)}"
        return xo

    @staticmethod
    def _offset_text(t) -> str:
        """The offset operand as arithmetic, for a comment."""
        x = t.factors[0]
        return f"{x} - {t.offset}" if t.offset > 0 else (f"{x} + {-t.offset}" if t.offset < 0 else x)

    def _helper_name(self, op, t) -> str:
        return f"{self.p}_{op.target}_{t.factors[0]}_product"

    def _term(self, op, t) -> str:
        """The product of one term of ``op``'s sum on its offset operand (``ops.Term`` gives each form)."""
        xo = self._offset_operand(t)
        if t.form in HELPER_FORMS:
            return f"{self._helper_name(op, t)}({xo})"
        wrapped = f"({xo})" if t.offset and not t.signed_offset else xo     # a sum, or one call
        if t.pre:
            return _times(f"({wrapped} >> {t.pre}U)", t.k[0])
        return _times(wrapped, t.k[0])

    def product_helpers(self) -> list[dict]:
        """The ``static inline`` helper of each product of ``HELPER_FORMS`` the init and the step
        call, in the order of the file: its name, what it computes (a comment) and its body's lines;
        each takes the offset operand ``x`` and returns the product as ``ops.product`` forms it."""
        out = []
        for op in self.plan.init_ops + self.plan.ops:
            if op.kind != "lin" or self._is_constant(op) or self._exact_signed(op) is not None:
                continue
            for t in op.terms:
                if t.form not in HELPER_FORMS:
                    continue
                doc = (f"The product of {t.factors[0]} in {op.target}: x * {t.scale():.6g} on the offset operand "
                       f"x = {self._offset_text(t)}, {_HOW[t.form]}.")
                out.append({"name": self._helper_name(op, t), "doc": doc, "lines": self._product_body(t)})
        return out

    @staticmethod
    def _product_body(t) -> list[str]:
        """The statements of a product helper on ``x`` (the forms of ``ops.Term``, constants folded in)."""
        def shifted(v: str, n: int) -> str:
            return f"({v} >> {n}U)" if n else v

        if t.form == "mul2":
            xr = "xr" if t.pre else "x"
            lines = [f"const uint32_t xr = x >> {t.pre}U;"] if t.pre else []
            parts = [_times(xr, t.k[0])] if t.k[0] else []
            parts.append(shifted(_times(xr, t.k[1]), t.k[2]))
            return lines + [f"return {' + '.join(parts)};"]
        s = 16 - t.pre
        # the halves as expressions of x, not locals: an analyser's intervals then see that both come
        # from one x (Eva bounds the sum of the partial products to the product's range)
        hi, lo = "(x >> 16U)", "(x & 65535U)"
        parts = []
        if t.k[0]:
            # times 2^pre, not << pre: gcc -Os then forms the sum exactly as from the products inline
            parts += [_times(_times(hi, t.k[0]), 1 << t.pre), shifted(_times(lo, t.k[0]), s)]
        if t.k[1]:
            parts.append(shifted(_times(hi, t.k[1]), s))
            if t.form == "mul4":
                parts.append(shifted(_times(lo, t.k[1]), 32 - t.pre))
        one = f"return {' + '.join(parts) or '0U'};"
        if len(one) <= HELPER_LINE:
            return [one]
        return [f"return {parts[0]}", *(f"    + {x}" for x in parts[1:-1]), f"    + {parts[-1]};"]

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
            x = _times(t.factors[0], t.k[0]) if t.k[0] == 1 else f"({t.factors[0]} * {t.k[0]})"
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
            # a term below the sum's tolerance ("zero") is folded in its constant
            terms = [f"{'+' if t.sign > 0 else '-'} {self._term(op, t)}" for t in op.terms if t.form != "zero"]
            tail = f"{op.sum_shift}U, {_int_literal(op.sum_off)}"
            if terms:
                out = _wrapped_call(f"{p}_q_out", [_u32(op.const_raw), *terms], tail)
            else:
                out = f"{p}_q_out({_u32(op.const_raw)}, {tail})"
            return f"{op.base} + {out}" if op.base else out
        if op.kind == "clamp":
            x, lo, hi = op.args
            clamped = f"{p}_q_clamp({x}, {_int_literal(lo)}, {_int_literal(hi)})"
            if op.out_shift > 0:   # exact: the clamped value fits the finer format by construction
                return f"({clamped} * {_int_literal(1 << op.out_shift)})"
            if op.out_shift < 0:
                if self._clamp_offset_signed(op):
                    call = f"{p}_q_offset("
                    operand = [f"{call}{clamped}, {_int_literal(op.const_raw)})"]
                    if len(CONTINUATION + operand[0]) > HELPER_LINE:     # the offset under the clamp
                        operand = [f"{call}{clamped},", f"{' ' * len(call)}{_int_literal(op.const_raw)})"]
                else:
                    operand = [f"(uint32_t){clamped} + {_u32(op.const_raw)}"]
                return _wrapped_call(f"{p}_q_out", operand, f"{-op.out_shift}U, {_int_literal(op.sum_off)}")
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
