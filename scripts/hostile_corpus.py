"""Run the hostile-input corpus of issue 28 (tests/hostile/corpus.py) and print a tally.

    python scripts/hostile_corpus.py            # every case
    python scripts/hostile_corpus.py --fast     # the cases not marked slow
    python scripts/hostile_corpus.py -k yaml    # the cases whose name or family holds 'yaml'

Each case runs in its own child process (3 GiB of address space, its own timeout); a case
holds when the exit status, the one line of at most 200 characters, the absence of a
traceback and of any written file are as docs/promises.md promises. Exit status 0 when
every case held."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from hostile.corpus import cases, run_case  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="skip the cases marked slow")
    ap.add_argument("-k", default="", help="only cases whose name or family holds this")
    ap.add_argument("-v", action="store_true", help="print every case's line")
    args = ap.parse_args()
    chosen = [
        c for c in cases() if (not args.fast or not c.slow) and args.k in f"{c.family} {c.name}"
    ]
    tally: Counter[str] = Counter()
    held = 0
    for case in chosen:
        o = run_case(case)
        held += o.ok
        tally[case.family] += 0 if o.ok else 1
        mark = "ok  " if o.ok else "FAIL"
        if args.v or not o.ok:
            print(f"{mark} [{case.family}] {case.name}: {o.why or 'held'} ({o.seconds:.1f} s, "
                  f"{o.peak_rss / 1e6:.0f} MB) | {o.line[:160]}")  # fmt: skip
    families = Counter(c.family for c in chosen)
    for fam, n in sorted(families.items()):
        print(f"{fam}: {n - tally[fam]} of {n} held")
    print(f"total: {held} of {len(chosen)} held")
    return 0 if held == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
