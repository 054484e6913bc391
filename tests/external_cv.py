"""An 'external model' for tests/test_external.py: constant velocity from an `avgcn export windows` CSV,
written as a predictions CSV with 20 identical samples. Run as a script: python external_cv.py WINDOWS OUT."""
import sys

import numpy as np
import pandas as pd


def main(src: str, dst: str, samples: int = 20) -> None:
    w = pd.read_csv(src)
    last = w[w.step == 0].set_index(["window", "pedestrian"])[["x", "y"]]
    prev = w[w.step == -1].set_index(["window", "pedestrian"])[["x", "y"]].to_numpy(np.float32)
    keys = last.index
    last = last.to_numpy(np.float32)
    v = last - prev
    rows = []
    for k in range(samples):
        for t in range(1, 13):
            p = last + np.float32(t) * v
            rows.append(pd.DataFrame({"window": keys.get_level_values(0), "pedestrian": keys.get_level_values(1),
                                      "sample": k, "step": t, "x": p[:, 0], "y": p[:, 1]}))
    pd.concat(rows).to_csv(dst, index=False)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
