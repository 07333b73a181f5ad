"""Regenerate the README's picture: the course's octocopter seen from above.

Run: ``python tools/readme_figure.py`` (writes docs/octocopter.png).
"""
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from multirotor_lib.physics import airframe
from multirotor_lib.plotting import drawing  # noqa: E402

out = Path(__file__).resolve().parents[1] / "docs" / "octocopter.png"
fig, ax = plt.subplots(figsize=(4.5, 4.5))
drawing.draw_airframe(airframe.octocopter(0.3), ax=ax, title="Octocopter seen from above (FRD body axes)")
fig.savefig(out, dpi=110, bbox_inches="tight")
print(f"wrote {out}")
