"""Cross-check mocapdb's equal-length weighted multichannel DTW against tslearn and dtaidistance.

Each case holds a query q and a window x (frames x channels), channel weights w and a band
radius r. Both peers run on the channels scaled by sqrt(w): tslearn's dtw with a Sakoe-Chiba
radius r, and dtaidistance's dtw_ndim with window r + 1 (it allows shifts smaller than the
window). Both return sqrt of the minimal sum of squared Euclidean frame distances, as mocapdb
does. Usage: python3 compare_dtw.py CASES.json
"""

import json
import sys

import numpy as np
from dtaidistance import dtw_ndim
from tslearn.metrics import dtw as ts_dtw


def main() -> int:
    cases = json.load(open(sys.argv[1]))
    failed = 0
    worst = 0.0
    for k, c in enumerate(cases):
        scale = np.sqrt(np.asarray(c["w"], dtype=np.float64))
        q = np.asarray(c["q"], dtype=np.float64) * scale
        x = np.asarray(c["x"], dtype=np.float64) * scale
        r = int(c["r"])
        ours = float(c["ours"])
        t = float(ts_dtw(q, x, global_constraint="sakoe_chiba", sakoe_chiba_radius=r))
        d = float(dtw_ndim.distance(q.astype(np.double), x.astype(np.double), window=r + 1))
        for name, theirs in (("tslearn", t), ("dtaidistance", d)):
            rel = abs(ours - theirs) / max(abs(theirs), 1e-9)
            worst = max(worst, rel)
            if rel > 1e-5:
                failed += 1
                print(f"case {k}: mocapdb {ours} vs {name} {theirs} (n={len(q)}, r={r})")
    checks = 2 * len(cases)
    print(f"DTW cross-check: {len(cases)} cases, worst relative difference {worst:.2e}")
    print(f"{checks - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
