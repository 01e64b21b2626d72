#!/usr/bin/python3
"""Per strategy of a run folder, from scans.csv and comparison.md: 4-DoF ATE (and its ratio to the first strategy),
keyframes per submap, thread-CPU ms per scan (ratio), Alg. 2's generation ms per scan and its share of the scan,
merged-submap rebuilds (share of scans) and kd-tree searches per scan. Markdown rows on stdout.

usage: table.py RUN [STRATEGY ...]   (default: every strategy of comparison.md, the first is the reference)"""
import csv
import sys


def comparison(run):
    rows = {}
    lines = [l for l in open(f"{run}/comparison.md") if l.startswith("|")]
    head = [c.strip() for c in lines[0].strip().strip("|").split("|")]
    for l in lines[2:]:
        cells = [c.strip() for c in l.strip().strip("|").split("|")]
        rows[cells[0]] = dict(zip(head, cells))
    return rows


def means(run, name):
    rows = list(csv.DictReader(open(f"{run}/{name}/scans.csv")))
    def mean(col):
        v = [float(r[col]) for r in rows if r[col] not in ("", "nan")]
        return sum(v) / max(1, len(v))
    return {"cpu": mean("total_cpu_ms"), "gen": mean("submap_select_ms"), "queries": mean("submap_queries"),
            "rebuilt": sum(r["submap_rebuilt"] == "1" for r in rows) / max(1, len(rows)), "scans": len(rows)}


def main():
    run = sys.argv[1]
    table = comparison(run)
    names = sys.argv[2:] or list(table)
    ref = None
    print("| strategy | ATE 4-DoF [m] (x ref) | tilt rms [deg] | keyframes/submap | CPU ms/scan (x ref) | "
          "generation ms (share) | rebuilt | searches/scan |")
    print("|---|---|---|---|---|---|---|---|")
    for n in names:
        m = means(run, n)
        ate = float(table[n]["ATE 4-DoF [m]"])
        if ref is None:
            ref = (ate, m["cpu"])
        gen = "" if m["queries"] == 0 else f"{m['gen']:.2f} ({100 * m['gen'] / m['cpu']:.1f} %)"
        print(f"| {n} | {ate:.3f} ({ate / ref[0]:.2f}) | {table[n]['tilt rms [deg]']} | "
              f"{table[n]['keyframes/submap']} | {m['cpu']:.1f} ({m['cpu'] / ref[1]:.2f}) | {gen} | "
              f"{100 * m['rebuilt']:.0f} % | {m['queries']:.0f} |")


if __name__ == "__main__":
    main()
