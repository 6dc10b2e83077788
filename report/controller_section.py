"""Text of the report's ``controller`` section (implementable controllers against DP, co-design), from results.json:
the studies' numbers formatted, no physics. Wired into :mod:`report.content` (headline and section text)."""

from __future__ import annotations

from typing import Any

from report.latex import Latex, fmt_number, is_number, join, latex_escape

NB = Latex("~")


def controller_sentence(c: dict) -> Latex | None:
    """One sentence: the best policy's held-out gap to DP on each design, and how much the rule left on the table.

    Parameters
    ----------
    c : dict
        results.json ``controller``.

    Returns
    -------
    Latex or None
        The sentence, or None when the block lacks the numbers.
    """
    per = c.get("per_design")
    best = c.get("best_policy")
    if not isinstance(per, dict) or not best or not is_number(c.get("best_heldout_gap_pct")):
        return None
    items = [join([name, " ", fmt_number(b["best_heldout_gap_pct"], ".2f"), NB, "%"]) for name, b in
             per.items() if isinstance(b, dict) and is_number(b.get("best_heldout_gap_pct"))]
    parts: list[Any] = ["Controllers: the implementable policy ", Latex(r"\texttt{"), latex_escape(best), Latex("}"),
                        " is ", fmt_number(c["best_heldout_gap_pct"], ".2f"), NB, "% above dynamic programming on the "
                        "held-out cycles (", ", ".join(c.get("heldout_cycles", [])), ") with the default design "
                        "(per design: ", join(items, sep="; "), ")"]
    default = per.get("default", {})
    if is_number(default.get("controller_share_pct")) and is_number(default.get("rule_gap_pct")):
        parts += ["; the rule of Fig.", NB, "4 spends ", fmt_number(default["rule_gap_pct"], ".2f"), NB,
                  "% more than DP there: ", fmt_number(default["controller_share_pct"], ".2f"), NB,
                  "% of the design's energy was the controller's (the policy saves it)"]
    return join([*parts, "."])


def codesign_sentence(p: dict) -> Latex | None:
    """One sentence on the co-design: its ratios and whether the ranking of designs changes.

    Parameters
    ----------
    p : dict
        results.json ``pso_vs_dp``.

    Returns
    -------
    Latex or None
        The sentence, or None when ``pso_vs_dp`` has no co-design block.
    """
    co = p.get("codesign") if isinstance(p, dict) else None
    if not isinstance(co, dict) or not isinstance(co.get("designs"), dict):
        return None
    d = co["designs"].get("codesign", {})
    if not all(is_number(d.get(k)) for k in ("k", "i1", "i0")):
        return None
    better = co.get("better_design", {})
    return join([
        "Co-design under ", Latex(r"\texttt{"), latex_escape(co.get("policy", "")), Latex("}"), ": ", Latex("$k="),
        fmt_number(d["k"], ".2f"), Latex("$, $i_1="), fmt_number(d["i1"], ".2f"), Latex("$, $i_0="),
        fmt_number(d["i0"], ".2f"),
        Latex("$"), "; better design under the rule / the policy / DP: ",
        " / ".join(str(better.get(x, "?")) for x in ("rule", "policy", "dp")),
        " (the ranking ", "changes" if co.get("ranking_changed") else "does not change", ")."])


def section_paragraphs(results: dict) -> list[Latex]:
    """The paragraphs that open the ``controller`` section.

    Parameters
    ----------
    results : dict
        The whole results.json.

    Returns
    -------
    list of Latex
        The controller sentence and the co-design sentence, those that exist.
    """
    out = []
    if isinstance(results.get("controller"), dict):
        text = controller_sentence(results["controller"])
        if text:
            out.append(text)
    if isinstance(results.get("pso_vs_dp"), dict):
        text = codesign_sentence(results["pso_vs_dp"])
        if text:
            out.append(text)
    return out
