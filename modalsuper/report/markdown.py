"""Markdown and HTML report of the demo (`modalsuper.workflows.demo`).

`demo_markdown` turns the demo summary (the content of ``summary.json``) and
the frequency tables into Markdown; `markdown_to_html` is a minimal converter
for exactly the subset it writes (headings, paragraphs, bullet lists, pipe
tables, fenced code, images, ``**bold**`` and ``code``), so the HTML report
needs no extra dependency. `write_report` writes ``report.md`` and
``report.html`` with the same content.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

from .output import atomic_write_text

__all__ = ["demo_markdown", "tumbling_markdown", "markdown_to_html", "write_report",
           "SAMPLING_RULE"]

#: The sampling rule, stated in the report (`modalsuper.workflows.demo.sampling_plan`).
SAMPLING_RULE = (
    "Sampling rule: fs = ceil({fs_factor} x f_top), f_top the highest elastic mode kept "
    "(so every mode carrying energy lies below the Nyquist frequency 1.25 f_top; checked "
    "with check_aliasing); record length T = clip(k / df_min, {t_min:g} s, {t_max:g} s) "
    "after the pulse, df_min the smallest gap among the first {n_resolve} elastic "
    "frequencies and k = 2.0 the Hann window's -6 dB main-lobe width in bins (the spectra "
    "start at the first sample after the pulse; Hann window, mean removed). Clusters "
    "closer than the resulting resolution k / T stay unresolved and are listed."
)

_NAMES = {"constrained": "Constrained horse (rigid block free along x; dim H0 = 1)",
          "free": "Free horse (no block; dim H0 = 6; rigid motion removed exactly)"}
_TUMBLING_NAME = "Free horse (no block; dim H0 = 6; it bounces off the wall and tumbles)"


def _f(x, fmt=".4g"):
    return "n/a" if x is None else format(x, fmt)


def _list(xs, fmt=".4g", limit=None):
    xs = list(xs)
    more = ""
    if limit is not None and len(xs) > limit:
        more, xs = f" ... (+{len(xs) - limit})", xs[:limit]
    return ", ".join("-" if v is None else format(v, fmt) if isinstance(v, float) else str(v)
                     for v in xs) + more


def _table(rows, header):
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def _freq_table(s, table, n=100):
    rows = [(f"H0-{i + 1}", "0 (rigid: " + lab + ")", "", "", "")
            for i, lab in enumerate(s["rigid_labels"])]
    for r in table[:n]:
        rows.append((int(r["mode"]), f"{r['freq_hz']:.6g}", f"{r['x']:.3g}", f"{r['y']:.3g}",
                     f"{r['z']:.3g}"))
    return _table(rows, ["mode", "freq (Hz)", "eff. mass x", "eff. mass y", "eff. mass z"])


def _impact_line(imp):
    if imp.get("model") != "contact":
        return (f"- impact (prescribed pulse): speed {imp['speed']:g} m/s, pulse "
                f"{imp['duration']:.4g} s, impulse {imp['impulse']:.6g} N s (mass "
                f"{imp['mass']:.6g} kg); after it: rigid {imp['rigid_energy_J']:.4g} J, "
                f"vibration {imp['elastic_energy_J']:.4g} J")
    eps = "; ".join(f"{e['t_start']:.4g}-{e['t_end']:.4g} s, impulse {e['impulse']:.4g} N s, "
                    f"peak {e['peak_force']:.4g} N" for e in imp["episodes"])
    v = ", ".join(f"{x:.4g}" for x in imp["rebound_velocity"])
    return (f"- impact (contact): speed {imp['speed']:g} m/s, mass {imp['mass']:.6g} kg; "
            f"{len(imp['episodes'])} episode(s): {eps}; energy before "
            f"{imp['energy_before_J']:.6g} J, after {imp['energy_after_J']:.6g} J (wall work "
            f"{imp['work_J']:.3g} J), of which rigid {imp['rigid_energy_J']:.4g} J and vibration "
            f"{imp['elastic_energy_J']:.4g} J; rebound velocity of the centre of mass ({v}) m/s; "
            f"largest penetration {imp['max_penetration_m']:.2g} m; stability number "
            f"{imp['stability']:.3g} (step {imp['dt']:.3g} s, {imp['n_modes_contact']} dynamic "
            f"modes, {imp['n_candidates']} candidate nodes)")


_KINDS = ("mode", "rotation", "sideband", "unexplained")


def _shares_cells(sh):
    return [f"{sh['n_peaks']}"] + [
        f"{_f(sh['count'].get(k), '.2f')} / {_f(sh['energy'].get(k), '.3f')}" for k in _KINDS]


def tumbling_markdown(s) -> list:
    """The free variant's tumbling section: lines of Markdown (empty without ``tumbling``).

    Parameters
    ----------
    s : dict
        ``variants.free`` of summary.json (`modalsuper.workflows.demo`), with
        ``tumbling``, ``rotation`` and ``spectra_shares``.

    Returns
    -------
    list of str

    Examples
    --------
    >>> tumbling_markdown({})
    []
    """
    tu = s.get("tumbling")
    if not tu:
        return []
    ro, sp = s.get("rotation") or {}, s.get("spectra_shares") or {}
    times = ", ".join(f"{a:.4g} s" for a, _ in tu["contact_times"][1:]) or "none"
    L = ["### Tumbling: contacts and flights in the floating frame", "",
         f"The horse is followed over the whole record (`tumbling_motion`): {tu['n_contacts']} "
         f"contact(s) with the wall up to t = {tu['t_end']:.6g} s; re-contacts at {times}. "
         "Each contact is solved in the linear theory about the body's current orientation, "
         "each flight between contacts in the floating frame (finite rotation). The sensor "
         "signals are the inertial velocities of this motion.", "",
         f"- floating-frame model: **{tu['frame']}**"
         + (" (last flight)" if len(set(tu.get("frames", ()))) > 1 else "")
         + f": {tu['frame_note']}"
         + (" (the neglected gyroscopic and centrifugal terms are of these relative sizes)"
            if tu.get("frame_asked", "floating-decoupled") == "floating-decoupled" else ""),
         f"- hand-over from each contact's linear theory to the floating frame: largest node "
         f"offset {tu['handover_max_m']:.3g} m, largest energy jump {tu['energy_jump_max']:.2g}",
         f"- energy: approach {tu['energy_approach_J']:.6g} J, first flight "
         f"{_f(tu['energy_first_flight_J'], '.6g')} J, last flight "
         f"{_f(tu['energy_last_flight_J'], '.6g')} J; largest variation within a flight "
         f"{_f(tu['energy_flight_rel_variation_max'], '.2e')} (relative)"]
    if tu.get("record_cut"):
        L += [f"- the record ends at t = {tu['t_end']:.6g} s, at the next return to the wall "
              f"(max_contacts = {tu['max_contacts']})"]
    if ro:
        L += [f"- rotation after the last contact: regime {ro['regime']}, period of the body "
              f"angular velocity {_f(ro['period_s'], '.4g')} s, |Omega| "
              f"{ro['omega_end']:.3g} rad/s; rotation angle at the end of the record "
              f"{ro['angle_end_deg']:.1f} deg"]
    L += [""]
    rows = []
    for k, f in enumerate(tu["flights"]):
        v = ", ".join(f"{x:.3g}" for x in f["com_velocity"])
        h = ", ".join(f"{x:.3g}" for x in f["angular_momentum"])
        rows.append((k + 1, f"{f['t_start']:.4g}", f"{f['t_end']:.4g}", f"{f['energy_J']:.6g}",
                     f"{f['energy_rel_variation']:.1e}", f"({v})", f"({h})",
                     f"{f['handover_m']:.2g}", f"{f['energy_jump']:.2g}",
                     f"{_f(f['coupling']['omega_ratio'], '.3g')}"))
    L += _table(rows, ["flight", "from (s)", "to (s)", "energy (J)", "variation",
                       "com velocity (m/s)", "angular momentum (kg m²/s)", "hand-over (m)",
                       "energy jump", "Omega/omega_1"])
    L += ["", "Centre-of-mass velocity and angular momentum about the centre of mass are "
          "constant on each flight and jump at each contact (the wall's impulse); the energy "
          "stays that of the approach (a rigid frictionless wall does no work).", ""]
    if tu.get("notes"):
        notes = tu["notes"]
        L += ["Notes of the tumble:", ""] + [f"- {x}" for x in notes[:20]]
        if len(notes) > 20:
            L += [f"- ... {len(notes) - 20} more in summary.json"]
        L += [""]
    if sp:
        L += ["### Spectra of the tumbling sensors", "",
              f"The inertial sensor velocities (elastic and rigid) after the last contact "
              f"(from t = {sp['t_start']:.4g} s) are identified against the rotating sensor's "
              "predicted line spectrum (`rotating_line_spectrum` of the last flight): elastic "
              "mode lines, rotation lines and sidebands f_k +- f_rot. Shares per kind, "
              "count / energy:", ""]
        rows = [[n] + _shares_cells(sh) for n, sh in sp["sensors"].items()]
        rows.append(["**all sensors**"] + _shares_cells(sp["total"]))
        L += _table(rows, ["sensor", "peaks"] + list(_KINDS))
        L += [""]
        if ro.get("f_rot_min_hz") is not None:
            L += [f"Rotation lines: f_body = {ro['f_body_hz']:.4g} Hz, f_prec = "
                  f"{ro['f_prec_hz']:.4g} Hz; the slowest rotation line is at "
                  f"{ro['f_rot_min_hz']:.3g} Hz against a resolution of "
                  f"{ro['resolution_hz']:.3g} Hz: "
                  + ("the sidebands are resolved from their modes." if ro["sidebands_resolved"]
                     else "**the sidebands f_k +- f_rot are not resolved from their mode "
                          "lines**: such a peak is the mode and its sidebands together, "
                          "labelled by the strongest predicted line within the resolution "
                          "(often the sideband, since the rotation turns most of the mode's "
                          "inertial amplitude into f_k +- f_rot)."), ""]
        only = [(n, sh["rotation_only"]) for n, sh in sp["sensors"].items()
                if sh["rotation_only"]]
        L += ["Peaks that only the rotation explains (the paper's \"peaks that cannot yet be "
              "identified\"):", ""]
        L += [f"- {n}: " + ", ".join(f"{x['freq_hz']:.4g} Hz ({x['label']})" for x in xs[:15])
              + (f" ... (+{len(xs) - 15})" if len(xs) > 15 else "") for n, xs in only] \
            or ["- none"]
        L += [""]
    return L


def demo_markdown(summary, tables=None) -> str:
    """The demo report as Markdown.

    Parameters
    ----------
    summary : dict
        As written to ``summary.json`` (`modalsuper.workflows.demo.write_demo`).
    tables : dict of str to structured ndarray, optional
        Per variant, `ModalBasis.table` (mode, freq_hz, effective masses);
        without it the table lists frequencies only.

    Returns
    -------
    str
    """
    st = summary["settings"]
    m, mat = summary["mesh"], summary["material"]
    L = ["# modalsuper demo: the elastic horse hits a rigid wall", ""]
    wall = ("a rigid wall (a unilateral frictionless contact: its force, duration and "
            "episodes are found by the solver, `modalsuper.contact`)"
            if st.get("wall", "contact") == "contact" else
            f"a rigid wall modelled as a prescribed pulse (restitution {st['restitution']:g}, "
            f"{st['shape']} of the default duration 2 L / c; `--wall pulse`: a teaching tool "
            "that does work a rigid wall never does)")
    L += [f"After *Animal Shapes, Modal Analysis, and Visualization of Motion (II)*: the horse "
          f"moving toward -x at {st['speed']:g} m/s hits {wall} and "
          "bounces off; six velocity sensors (left foreleg, left hindleg, nose, left ear, tail, "
          "belly); their spectra are matched with the modal frequencies; energy and momentum "
          "are checked against the impulse. The response is the closed-form modal solution "
          "(no time stepping).", ""]
    L += [f"- mesh: built-in horse, h = {st['h']:g} m, P{m['order']}, {m['n_nodes']} nodes, "
          f"{m['n_cells']} cells, {m['n_dofs']} DOFs (constrained variant)",
          f"- material: E = {mat['E']:g} Pa, nu = {mat['nu']:g}, rho = {mat['rho']:g} kg/m^3",
          f"- modes: {st['n_modes']} elastic modes per variant"
          + (" (**--quick** run: fewer modes, shorter record)" if st["quick"] else ""),
          "- variants: **constrained** (rigid block in the torso, free along x only: the "
          "paper's Fig. 3 / Table 2) and **free** (no block; the case the paper could not "
          + ("analyse: it bounces off the wall and tumbles, followed with the finite rotation "
             "through every return to the wall; its spectra are those of the inertial sensor "
             "signals, identified against the rotating sensor's line spectrum)"
             if summary["variants"].get("free", {}).get("tumbling") else
             "analyse: its rigid motion is removed exactly through the modal coordinates "
             "before the spectra)"), ""]
    L += ["## Sampling", "",
          SAMPLING_RULE.format(fs_factor=st["fs_factor"], t_min=st["t_min"], t_max=st["t_max"],
                               n_resolve=st["n_resolve"]), ""]
    rows = []
    for v, s in summary["variants"].items():
        r = s["record"]
        rows.append((v, f"{r['f_top_hz']:.4g}", f"{r['fs']:g}", f"{r['t_spectrum']:.4g}",
                     r["n_t"], f"{r['resolution_hz']:.3g}",
                     f"{r['df_min_hz']:.3g} (modes {r['pair'][0]}, {r['pair'][1]})",
                     f"{r['t_needed_s']:.4g}" + (" (capped)" if r["capped"] else ""),
                     _list(r["aliased"]) or "none"))
    L += _table(rows, ["variant", "f_top (Hz)", "fs (Hz)", "T analysed (s)", "samples",
                       "resolution (Hz)", "df_min (Hz)", "T needed (s)", "aliased modes"])
    L += [""]
    for v, s in summary["variants"].items():
        r = s["record"]
        if r["unresolved"]:
            L += [f"- {v}: clusters among the first {st['n_resolve']} modes that stay "
                  f"unresolved at {r['resolution_hz']:.3g} Hz: "
                  + "; ".join("modes " + ", ".join(map(str, c)) for c in r["unresolved"])]
    L += [""]

    for v, s in summary["variants"].items():
        L += [f"## {_NAMES.get(v, v) if not s.get('tumbling') else _TUMBLING_NAME}", ""]
        imp, c, tr = s["impact"], s["conservation"], s["truncation"]
        L += [f"- dim H0 = {s['n_rigid']} ({', '.join(s['rigid_labels'])}); FE DOFs "
              f"{s['n_dofs']}; mesh {s['mesh']['n_nodes']} nodes, {s['mesh']['n_cells']} cells",
              _impact_line(imp),
              f"- truncation, {len(s['freq_hz'])} modes kept: "
              f"{tr['pulse_energy_below_f_max']:.4f} of the force history's spectral energy "
              "lies below the highest kept mode (what the omitted modes could be driven "
              f"dynamically by is the rest); the kept modes carry "
              f"{tr['static_compliance_kept']:.3f} of the load's static (inertia-relief) "
              "compliance; effective mass kept "
              + ", ".join(f"{k} {val:.3f}" for k, val in tr["effective_mass_kept"].items())
              + f". (For comparison, the share of F^T M^-1 F the kept modes do not carry is "
              f"{tr['load_participation_omitted']:.3g}: a worst case that ignores the time "
              "shape of the force and is dominated by modes far above anything it excites.)",
              ""]
        L += tumbling_markdown(s)
        L += ["### Conservation" + (" (linear theory of the first contact)"
                                    if s.get("tumbling") else ""), "",
              f"- energy after the pulse {c['energy_J']:.6g} J (before: {c['energy_before_J']:.6g}"
              f" J, work of the wall force {c['work_J']:.6g} J); relative drift "
              f"{c['energy_rel_drift']:.2e}. "
              + ("The wall is a contact: a rigid wall does no work, so the energy after equals "
                 "the approach energy to the accuracy of the contact step."
                 if imp.get("model") == "contact" else
                 "The wall is a prescribed force pulse (`WallImpact`: impulse (1 + e) m v on "
                 "the contact patch), not a unilateral contact: its work on the deforming patch "
                 "is what it is, and the energy after the pulse is not bounded by the approach "
                 "energy."),
              f"- momentum change minus impulse (free directions) {c['momentum_rel_error']:.2e};"
              f" angular {c['angular_momentum_rel_error']:.2e}",
              f"- work minus energy change {c['work_rel_error']:.2e}; modal vs nodal route "
              f"{c['route_rel_error']:.2e}; all within tolerance: **{c['ok']}**"]
        if c["held"]:
            L += ["- impulse of the block's reaction (held directions): "
                  + ", ".join(f"{k} {val:.4g}" for k, val in c["reaction_max"].items())]
        L += ["", "### Modes identified per sensor", ""]
        rows = []
        for name, se in s["sensors"].items():
            matched = sorted({x for x in se["matched_modes"] if x is not None})
            rows.append((name, "(" + ", ".join(f"{x:.3f}" for x in se["position"]) + ")",
                         _list(se["peaks_hz"], ".4g", 15), _list(matched, limit=25) or "none",
                         _list(se["missed_modes"], limit=20) or "none",
                         _f(se["precision"], ".2f"), _f(se["recall"], ".2f")))
        L += _table(rows, ["sensor", "position (m)", "peaks (Hz)", "modes matched",
                           "predicted but missed", "precision", "recall"])
        L += ["", "Precision: share of the detected peaks explained by a predicted line; "
              "recall: share of the predicted lines (the exact line spectrum of the modal "
              "solution, lines above the detection threshold) found among the peaks."
              + (" For the tumbling horse the lines are the rotating sensor's (modes, "
                 "rotation lines and sidebands) and the peaks are those after the last "
                 "contact." if s.get("tumbling") else ""), ""]
        notes = [(n, x) for n, se in s["sensors"].items() for x in se["notes"]]
        if notes:
            L += ["Notes:", ""] + [f"- {n}: {x}" for n, x in notes[:40]]
            if len(notes) > 40:
                L += [f"- ... {len(notes) - 40} more notes in summary.json"]
            L += [""]
        figs = [f for f in summary.get("figures", []) if f.startswith(v + "_")]
        if figs:
            L += ["### Figures", ""] + [f"![{f}](figures/{f})" for f in figs] + [""]
        mo = summary.get("motion", {}).get(v) or {}
        if mo.get("pvd"):  # the motion (modalsuper.workflows.animate.write_motion)
            L += ["### Motion", "", f"The body from the closed form at {mo['n_frames']} frame "
                  f"times, {mo['t_first']:.3g} s to {mo['t_last']:.3g} s (approach, contact, "
                  f"{mo.get('n_periods', 3):g} periods of mode {mo['mode']['number']}, "
                  f"{mo['mode']['freq_hz']:.4g} Hz): elastic deformation x {mo['scale']:g}, "
                  "rigid motion true to scale, "
                  f"colour: speed. ParaView: `{mo['pvd']}` (Warp By Vector on `displacement`, "
                  "scale 1).", ""]
            L += [f"![{Path(x).name}]({x})" for x in (mo.get("strip"), mo.get("video")) if x]
            L += [""]
        L += [f"### Frequency table ({v}; first 100 elastic modes and the rigid ones)", ""]
        if tables is not None and v in tables:
            L += _freq_table(s, tables[v])
        else:
            L += _table([(i + 1, f"{f:.6g}") for i, f in enumerate(s["freq_hz"][:100])],
                        ["mode", "freq (Hz)"])
        L += ["", "Effective mass: fraction of the total mass (the modal mass participation "
              "along x, y, z). For the free body the elastic modes are M-orthogonal to all "
              "rigid motions, so their effective masses are zero (rounding only).", ""]
        L += ["### Timings (s)", "", "```",
              "  ".join(f"{k} {val:.2f}" for k, val in s["timings_s"].items())
              + f"  (basis from cache: {s['basis_cache_hit']})", "```", ""]
    if not summary.get("figures"):
        L += ["## Figures", "", "No figures: " + str(summary.get("figures_note")), ""]
    L += ["## Files", "",
          "- `summary.json`: every number above (keys documented in `modalsuper/demo.py`)",
          "- `results.h5`: `/<variant>/time`, `/<variant>/velocity/<sensor>` (3, n_t) m/s, "
          "`/<variant>/velocity_elastic/<sensor>` (rigid part removed), "
          "`/<variant>/spectrum/freq` and `/<variant>/spectrum/<sensor>`, "
          "`/<variant>/freq_hz`; variants `constrained` and `free`",
          "- `body.vtu`, `body_free.vtu`: the meshes with every mode shape (ParaView: Warp By "
          "Vector)", ""]
    return "\n".join(L)


def _inline(text):
    text = html.escape(text, quote=False)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", text)
    text = re.sub(r"\*([^*]+)\*", r"<em>\1</em>", text)
    return text


def markdown_to_html(md, title="modalsuper report") -> str:
    """A minimal Markdown to HTML conversion (the subset `demo_markdown` writes).

    Examples
    --------
    >>> from modalsuper.report.markdown import markdown_to_html
    >>> "<h1>A</h1>" in markdown_to_html("# A\\n\\n| x | y |\\n|---|---|\\n| 1 | 2 |")
    True
    """
    out, lines, i = [], md.split("\n"), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            out.append("<pre>" + html.escape("\n".join(lines[i + 1:j])) + "</pre>")
            i = j + 1
            continue
        m = re.match(r"(#{1,6}) (.*)", line)
        if m:
            k = len(m.group(1))
            out.append(f"<h{k}>{_inline(m.group(2))}</h{k}>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
                i += 1
            body = [r for r in rows[1:] if not all(set(c) <= set("-:") for c in r)]
            out.append("<table><thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in rows[0])
                       + "</tr></thead><tbody>" + "".join(
                           "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                           for r in body) + "</tbody></table>")
            continue
        elif line.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(lines[i][2:])
                i += 1
            out.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in items) + "</ul>")
            continue
        elif (m := re.match(r"!\[([^\]]*)\]\(([^)]+)\.mp4\)", line)):   # a video
            out.append(f'<p><video controls src="{html.escape(m.group(2))}.mp4" '
                       f'title="{html.escape(m.group(1))}" style="max-width:100%"></video></p>')
        elif (m := re.match(r"!\[([^\]]*)\]\(([^)]+)\)", line)):
            out.append(f'<p><img alt="{html.escape(m.group(1))}" src="{html.escape(m.group(2))}"'
                       ' style="max-width:100%"></p>')
        elif line.strip():
            para = [line]
            while (i + 1 < len(lines) and lines[i + 1].strip()
                   and not re.match(r"(#|\||- |```|!\[)", lines[i + 1])):
                i += 1
                para.append(lines[i])
            out.append("<p>" + _inline(" ".join(para)) + "</p>")
        i += 1
    style = ("body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em}"
             "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;"
             "padding:2px 6px}pre{background:#f4f4f4;padding:.5em;overflow-x:auto}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{html.escape(title)}"
            f"</title><style>{style}</style></head><body>\n" + "\n".join(out)
            + "\n</body></html>\n")


def write_report(summary, tables, out_dir) -> tuple:
    """Write ``report.md`` and ``report.html`` (same content) to `out_dir`.

    Returns
    -------
    (Path, Path)
    """
    out = Path(out_dir)
    md = demo_markdown(summary, tables)
    p_md, p_html = out / "report.md", out / "report.html"
    atomic_write_text(p_md, md)  # renamed into place when complete
    atomic_write_text(p_html, markdown_to_html(md, "modalsuper demo: the horse hits a wall"))
    return p_md, p_html

