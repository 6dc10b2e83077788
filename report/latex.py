"""LaTeX text: the one escaping function for strings from data, and number formatting.

Everything that reaches ``report.tex`` is either :class:`Latex` (LaTeX source written by the
report itself: templates, headers, formatted numbers) or passes through :func:`latex_escape`.
The jinja environment of :mod:`report.build` enforces this: its ``finalize`` hook escapes every
value that is not :class:`Latex`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from numbers import Real
from typing import Any

import numpy as np


class Latex(str):
    """A string that is already LaTeX source (trusted: written by the report, not read from data).

    String operations (``+``, ``%``, ``.format``) return plain ``str``, i.e. untrusted again.
    """


_SPECIAL = {
    "\\": r"\textbackslash{}",
    "{": r"\{",
    "}": r"\}",
    "_": r"\_",
    "%": r"\%",
    "&": r"\&",
    "#": r"\#",
    "$": r"\$",
    "^": r"\textasciicircum{}",
    "~": r"\textasciitilde{}",
}
# Non-ASCII characters that pdflatex's utf8 input + T1 fonts do not cover, written as LaTeX.
_UNICODE = {
    "≤": r"$\leq$", "≥": r"$\geq$", "×": r"$\times$", "·": r"$\cdot$", "−": r"$-$", "±": r"$\pm$",
    "≈": r"$\approx$", "→": r"$\rightarrow$", "←": r"$\leftarrow$", "∞": r"$\infty$", "√": r"$\surd$",
    "Δ": r"$\Delta$", "δ": r"$\delta$", "α": r"$\alpha$", "β": r"$\beta$", "γ": r"$\gamma$", "η": r"$\eta$",
    "ζ": r"$\zeta$", "ω": r"$\omega$", "Ω": r"$\Omega$", "ρ": r"$\rho$", "φ": r"$\phi$", "ϕ": r"$\phi$",
    "μ": r"$\mu$", "µ": r"$\mu$", "π": r"$\pi$", "σ": r"$\sigma$", "θ": r"$\theta$", "λ": r"$\lambda$",
    "τ": r"$\tau$", "ε": r"$\varepsilon$", "∫": r"$\int$", "∑": r"$\sum$", "°": r"\textdegree{}",
    "²": r"\textsuperscript{2}", "³": r"\textsuperscript{3}", "–": "--", "—": "---", "‘": "`", "’": "'",
    "“": "``", "”": "''", "…": r"\dots{}", "\u00a0": "~", "\u2009": r"\,", "\u202f": r"\,",
}
_ESCAPE_RE = re.compile(r"[\\{}_%&#$^~]")


def latex_escape(text: Any) -> Latex:
    """``text`` (any value, shown as ``str``) as LaTeX that prints it literally.

    Escapes ``\\ { } _ % & # $ ^ ~``, maps common Unicode symbols (≤, ×, Greek, ...) to LaTeX,
    keeps Latin-1/Latin Extended-A letters (covered by T1 fonts), shows any other non-ASCII
    character as ``[U+XXXX]`` and turns line breaks into spaces.
    """
    out = []
    for ch in str(text):
        if ch in _SPECIAL:
            out.append(_SPECIAL[ch])
        elif ch in "\r\n\t\f\v":
            out.append(" ")
        elif ord(ch) < 128:
            out.append(ch if ch.isprintable() else " ")
        elif ch in _UNICODE:
            out.append(_UNICODE[ch])
        elif 0xC0 <= ord(ch) <= 0x17F or ch in "¡¿«»§£©®":
            out.append(ch)
        else:
            out.append(f"[U+{ord(ch):04X}]")
    return Latex("".join(out))


def join(parts: Iterable[Any], sep: str = "") -> Latex:
    """Concatenate: :class:`Latex` parts as they are, every other part escaped."""
    return Latex(sep.join(p if isinstance(p, Latex) else latex_escape(p) for p in parts))


# ----------------------------------------------------------------------------- numbers

MISSING = Latex("--")
_DEV_NAME = re.compile(r"(^|_)(dev|deviation|diff|gap|change|minus|delta|error)(_|$)")


def is_missing(value: Any) -> bool:
    """None, NaN, pandas NA, ±inf or an empty string."""
    if value is None:
        return True
    if isinstance(value, str):
        return value.strip() == ""
    try:
        return not math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def is_number(value: Any) -> bool:
    """A real number (not bool, not missing)."""
    return isinstance(value, (Real, np.number)) and not isinstance(value, (bool, np.bool_)) and not is_missing(value)


def _minus(text: str) -> str:
    return "$-$" + text[1:] if text.startswith("-") else text


def _sci(value: float, digits: int, sign: bool) -> Latex:
    if value == 0:
        return Latex("0")
    mantissa, exponent = f"{value:.{max(digits - 1, 0)}e}".split("e")
    if sign and not mantissa.startswith("-"):
        mantissa = "+" + mantissa
    return Latex(f"${mantissa}\\times10^{{{int(exponent)}}}$")


def _sig(value: float, digits: int, sign: bool) -> Latex:
    if value == 0:
        return Latex("0")
    if not 1e-4 <= abs(value) < 1e7:
        return _sci(value, digits, sign)
    decimals = max(digits - 1 - math.floor(math.log10(abs(value))), 0)
    text = format(value, f"{'+' if sign else ''}.{decimals}f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return Latex(_minus(text))


def fmt_number(value: Any, spec: str = "auto") -> Latex:
    """A number as LaTeX text. ``spec``: a Python float spec (``.2f``, ``+.1f``), ``int``,
    ``sig4`` (4 significant digits, trailing zeros dropped), ``sci2`` (2 significant digits,
    ×10^n) or ``auto``; a leading ``+`` shows the sign. Negatives get a proper minus sign, missing
    values print as ``--``, booleans as yes/no, other values are escaped text."""
    if isinstance(value, (bool, np.bool_)):
        return Latex("yes" if value else "no")
    if is_missing(value):
        return MISSING
    if not is_number(value):
        return latex_escape(value)
    x = float(value)
    if spec.lstrip("+") == "auto":
        spec = auto_spec([x], signed=spec.startswith("+"))
    sign = spec.startswith("+")
    kind = spec.lstrip("+")
    if kind.startswith("sci"):
        return _sci(x, int(kind[3:] or 2), sign)
    if kind.startswith("sig"):
        return _sig(x, int(kind[3:] or 4), sign)
    if kind == "int":
        spec = ("+" if sign else "") + ".0f"
    text = format(x, spec)
    if "e" in text.lower():
        return _sci(x, 3, sign)
    if re.fullmatch(r"[+-]?0(\.0*)?", text):  # no "-0.00" / "+0.00"
        text = text.lstrip("+-")
    return Latex(_minus(text))


def auto_spec(values: Iterable[Any], signed: bool = False) -> str:
    """One format for a whole column: integers without decimals; about four significant digits for
    the largest magnitude (0-4 decimals); ``sci2`` when every value is below 1e-3; ``sig4`` (per
    value) when the magnitudes span more than three decades (a column of mixed quantities)."""
    xs = [float(v) for v in values if is_number(v)]
    prefix = "+" if signed else ""
    if not xs:
        return prefix + ".2f"
    largest = max(abs(x) for x in xs)
    if all(x == round(x) for x in xs) and largest < 1e7:
        return prefix + "int"
    if largest < 1e-3:
        return prefix + "sci2"
    smallest = min((abs(x) for x in xs if x != round(x)), default=largest)
    if largest >= 1e7 or largest / smallest > 1e3:
        return prefix + "sig4"
    decimals = min(max(3 - math.floor(math.log10(largest)), 0), 4)
    return f"{prefix}.{decimals}f"


def signed_column(name: str) -> bool:
    """Whether a column holds a deviation/difference (shown with an explicit sign)."""
    return bool(_DEV_NAME.search(name.lower()))


_UNIT_SUFFIX = {
    "kwh": "kWh", "kw": "kW", "kmh": "km/h", "pct": "%", "pp": "pp", "s": "s", "rpm": "rpm", "nm": "N m",
    "ah": "Ah", "v": "V", "kg": "kg", "m": "m", "m2": "m2", "km": "km", "w": "W", "j": "J", "rad": "rad",
}


def pretty_header(name: str) -> Latex:
    """A column name for a generic table: underscores to spaces, a known unit suffix in brackets."""
    words = str(name).split("_")
    unit = None
    if len(words) > 1 and words[-1].lower() in _UNIT_SUFFIX:
        unit = _UNIT_SUFFIX[words.pop().lower()]
    text = " ".join(words)
    return latex_escape(f"{text} [{unit}]" if unit else text)


def label_id(name: str) -> Latex:
    """A LaTeX label made of letters, digits and hyphens."""
    return Latex(re.sub(r"[^A-Za-z0-9]+", "-", str(name)).strip("-") or "x")
