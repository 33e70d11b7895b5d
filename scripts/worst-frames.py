#!/usr/bin/env python3
"""Per-stage breakdown of a run's worst frames (the guide judges speed on p99).

  scripts/worst-frames.py OUT/stats.jsonl [MORE.jsonl ...] [--top N (4)]

Per file: median, p99 and max of timings_ms.total; every stage's p99 and median (those over
0.5 ms); and the N slowest frames with their four largest stages and the bubbles alive.
Example (the tablet preset, main's binary and this tree's):
  build/corrode run --scene tablet --render-every 0 --no-video --no-progress --threads 1 --out /tmp/t
  scripts/worst-frames.py /tmp/t/stats.jsonl
"""
import json
import sys


def q(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(p * (len(v) - 1) + 0.5))]


def main(argv):
    top = 4
    if "--top" in argv:
        i = argv.index("--top")
        top = int(argv[i + 1])
        del argv[i:i + 2]
    if not argv:
        print(__doc__.strip())
        return 2
    for path in argv:
        rows = [json.loads(line) for line in open(path) if line.strip()]
        t = [r["timings_ms"] for r in rows]
        keys = [k for k in t[0] if not isinstance(t[0][k], dict) and k != "total"]
        tot = [x["total"] for x in t]
        print(f"{path}: {len(rows)} frames, median {q(tot, .5):.1f} p99 {q(tot, .99):.1f} max {max(tot):.1f} ms")
        for name, p in (("p99", .99), ("median", .5)):
            vals = {k: q([x.get(k, 0.0) for x in t], p) for k in keys}
            print(f"  {name} per stage:", ", ".join(f"{k} {v:.1f}" for k, v in vals.items() if v > 0.5))
        for i in sorted(range(len(t)), key=lambda i: -t[i]["total"])[:top]:
            big = sorted(keys, key=lambda k: -t[i].get(k, 0.0))[:4]
            alive = rows[i].get("totals", {}).get("bubbles", "-")
            print(f"  frame {i}: total {t[i]['total']:.1f} (bubbles alive {alive}):",
                  ", ".join(f"{k} {t[i][k]:.1f}" for k in big))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
