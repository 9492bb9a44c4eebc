#!/usr/bin/env python3
"""Print a Markdown summary of a riser run from its output folder:

    python3 verification/riser/summarise.py OUT [OUT ...]

reads OUT/summary.json and OUT/riser/analysis.json (written by `cfddem run`)
and prints one table row per run: holdup, outlet solids flux, pressure drop,
K_ov (R2), gamma_pf, mean gamma_cl, cluster count, D_ax, solids count and
deferred insertions, wall time per simulated second, threads. Standard
library only."""
import json
import math
import sys
from pathlib import Path


def ms(m, fmt="{:.4g}"):
    if m is None or m.get("mean") is None:
        return "n/a"
    mean, se = m["mean"], m.get("se")
    if se is None or (isinstance(se, float) and math.isnan(se)):
        return fmt.format(mean)
    return (fmt + " ± " + "{:.2g}").format(mean, se)


def row(out):
    out = Path(out)
    s = json.loads((out / "summary.json").read_text())
    a = json.loads((out / "riser" / "analysis.json").read_text())
    fit = a.get("fit") or {}
    rtd = a.get("rtd") or {}
    solids = a.get("solids") or {}
    removed = sum(r[1] for r in solids.get("removed", []))
    steady = []
    for k in ("holdup_steadiness", "outlet_flux_steadiness"):
        v = a.get(k)
        steady.append("n/a" if v is None else ("steady" if v["steady"] else "NOT steady"))
    return {
        "case": s["case"],
        "simulated s": "{:.3f}".format(s["simulated_time"]),
        "averaged s": "{:.3f}–{:.3f}".format(a["start"], a["end"]),
        "holdup": ms(a["holdup"]),
        "outlet flux kg/(m2 s)": ms(a["outlet_flux"]),
        "fed kg/(m2 s)": "{:.3g}".format(a["inlet_flux"]),
        "dp Pa": ms(a["dp"]),
        "K_ov 1/s": ("{:.4g} ± {:.2g} (R2 {:.3f})".format(fit["k_ov"], fit["se"], fit["r2"]) if fit else "n/a"),
        "gamma_pf": ("{:.4g}".format(a["gamma_pf"]) if a.get("gamma_pf") is not None else "n/a"),
        "mean gamma_cl": ms(a["clusters"]["gamma"]),
        "clusters": str(a["clusters"]["clusters"]),
        "D_ax m2/s (closed)": ("{:.3g}".format(rtd["d_ax_closed"]) if rtd.get("d_ax_closed") is not None else "n/a"),
        "k_mt dense / dilute m/s": ms(a["particles"]["k_mt"][1]) + " / " + ms(a["particles"]["k_mt"][2]),
        "inserted / removed / held / deferred": "{} / {} / {} / {}".format(
            solids.get("inserted"), removed, solids.get("held"), solids.get("deferred")
        ),
        "steadiness (holdup, flux)": ", ".join(steady),
        "wall s per simulated s": "{:.0f}".format(a["wall_per_simulated_second"]),
        "threads": str(s["threads"]),
        "warnings": len(a.get("warnings", [])),
    }


def main(outs):
    rows = [row(o) for o in outs]
    keys = list(rows[0].keys())
    # One column per run: the quantities are many, the runs few.
    print("| quantity | " + " | ".join(r["case"] for r in rows) + " |")
    print("|---|" + "---|" * len(rows))
    for k in keys[1:]:
        print("| " + k + " | " + " | ".join(str(r[k]) for r in rows) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
