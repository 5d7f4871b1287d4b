"""The thesis' published values the study compares with (labelled as the thesis')."""

__all__ = ["THESIS_XII", "THESIS_IX", "THESIS_NEUTRAL_AREA", "THESIS_SHRINK"]

#: thesis Table XII (model without actuator dynamics), T = 0.1 s: theta min/max [deg],
#: q min/max [deg/s], area [rad^2/s]
THESIS_XII = {
    "aft": (-64.23, 120.91, -1271.92, 2394.18, 68.11),
    "half-aft": (-99.35, 133.11, -1967.32, 2635.83, 107.32),
    "neutral": (-124.32, 117.65, -2461.80, 2329.66, 116.52),
    "half-forward": (-122.24, 96.91, -2420.67, 1919.04, 95.59),
    "forward": (-95.27, 51.68, -1886.57, 1023.41, 42.90),
}
#: thesis Table IX: optimal (p_c, N_switch %)
THESIS_IX = {"aft": (0.3, 90), "half-aft": (0.4, 90), "neutral": (0.5, 100),
             "half-forward": (0.5, 100), "forward": (0.4, 90)}
#: the thesis' neutral set at T = 0.1 s with the default actuator dynamics [rad^2/s]
THESIS_NEUTRAL_AREA = 18.85
#: the thesis: actuator dynamics shrink area / angle range / rate range by about [%]
THESIS_SHRINK = {"area": 85.0, "theta": 60.0, "q": 47.0}
