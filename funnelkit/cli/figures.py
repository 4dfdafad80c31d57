"""``funnelkit figures``: the paper's Figures 3-5 into docs/figures/."""

from __future__ import annotations
