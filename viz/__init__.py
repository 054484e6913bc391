"""Rerun dashboard of AVGCN predictions (``avgcn viz``, ``avgcn compare sgan``).

``viz.runs``: windows and model outputs; ``viz.recording``: the .rrd (entities, blueprint);
``viz.style``: colours and class names; ``viz.commands``: the commands; ``viz.viewer``: a
headless viewer for screenshots and tests; ``viz.bench``: speed.
"""

DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"  # a local viewer started with `rerun`
