"""The colours and resolution that every flight picture shares (2-D and 3-D)."""

DPI = 130
FUNNEL_COLOR = "tab:blue"
FUNNEL_ALPHA = 0.12
KNOWN_COLOR = "0.25"
UNKNOWN_COLOR = "0.8"
PATH_COLOR = "tab:red"
OUTCOME_COLORS = {
    "goal": "tab:green",
    "collision": "tab:red",
    "left_forest": "tab:brown",
    "no_safe_plan": "tab:orange",
    "timeout": "tab:purple",
}
