"""MathML of sympy expressions for the report: the presentation printer with the project's symbol
names (accents, Greek letters, subscripts)."""
from __future__ import annotations

import html
import re

from sympy.printing.mathml import MathMLPresentationPrinter

# ----------------------------------------------------------------------------- MathML
ACCENTS = {"hat": "^", "dot": "\u02d9", "ddot": "\u00a8"}


GREEK = {"alpha": "\u03b1", "beta": "\u03b2", "gamma": "\u03b3", "tau": "\u03c4", "chi": "\u03c7",
         "xi": "\u03be", "omega": "\u03c9"}


class _MathML(MathMLPresentationPrinter):
    """sympy's presentation MathML with the project's names: x1_hat -> x&#770;1, r_dot -> r&#775;,
    beta2 -> &#946;2, u_eq -> u_eq, and sat / gate / sgn for the model's functions."""

    def _el(self, tag: str, text: str | None = None, **attrs):
        el = self.dom.createElement(tag)
        if text is not None:
            el.appendChild(self.dom.createTextNode(text))
        for k, v in attrs.items():
            el.setAttribute(k, v)
        return el

    def _print_Symbol(self, sym, style="plain"):
        base, *rest = sym.name.split("_")
        accents = [p for p in rest if p in ACCENTS]
        parts = [base] + [p for p in rest if p not in ACCENTS]
        m = re.fullmatch(r"([A-Za-z]+?)(\d*)", parts[0])
        letters, digits = (m.group(1), m.group(2)) if m else (parts[0], "")
        core = self._el("mi", GREEK.get(letters, letters))
        for a in accents:
            over = self._el("mover", accent="true")
            over.appendChild(core)
            over.appendChild(self._el("mo", ACCENTS[a]))
            core = over
        subs = ([self._el("mn", digits)] if digits else []) + [self._el("mi", p) for p in parts[1:]]
        if not subs:
            return core
        msub = self._el("msub")
        msub.appendChild(core)
        if len(subs) == 1:
            msub.appendChild(subs[0])
        else:
            row = self._el("mrow")
            for i, s in enumerate(subs):
                if i:
                    row.appendChild(self._el("mo", ","))
                row.appendChild(s)
            msub.appendChild(row)
        return msub

    def _named(self, name, args):
        row = self._el("mrow")
        row.appendChild(self._el("mi", name))
        row.appendChild(self._arguments(args))
        return row

    def _arguments(self, args):
        """(a, b, c) as <mo> fences and commas (sympy's own helper for it is not in sympy 1.12)."""
        row = self._el("mrow")
        row.appendChild(self._el("mo", "("))
        for i, a in enumerate(args):
            if i:
                row.appendChild(self._el("mo", ","))
            row.appendChild(self._print(a))
        row.appendChild(self._el("mo", ")"))
        return row

    def _print_sign(self, e):
        return self._named("sgn", e.args)

    def _print_Saturate(self, e):
        return self._named("sat", e.args)

    def _print_IntegralGate(self, e):
        return self._named("gate", e.args[:3])


def _mrow(expr) -> str:
    return _MathML().doprint(expr)


def math(*parts, block: bool = True) -> str:
    """A ``<math>`` element from sympy objects and ``str`` MathML fragments (``"="`` etc. as <mo>)."""
    out = []
    for p in parts:
        if isinstance(p, str):
            out.append(p if p.startswith("<") else f"<mo>{html.escape(p)}</mo>")
        else:
            out.append(_mrow(p))
    disp = ' display="block"' if block else ""
    body = "".join(out).replace("<mo>-</mo>", "<mo>&#x2212;</mo>").replace("<mn>-", "<mn>&#x2212;")
    return f'<math{disp}><mrow>{body}</mrow></math>'
