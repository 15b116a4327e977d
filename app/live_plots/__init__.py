"""Live plots of a recording page, joint by joint (10-s window), and the calibration curves forming.

`JointPlots(columns)` shows, for each joint the page's movement exercises (`vocabulary.MOVEMENT_ANGLES`),
one small plot with the joint's angle from the markers (left axis, degrees, the digit's colour) and, on a
second axis, the raw counts of the glove sensor that measures it (`vocabulary.ANGLE_SENSOR`, dark grey).
Beside them, for each of those sensors, its raw counts against its joint's angle over the take so far:
the calibration curve forming as the subject moves, with the range covered written in the corner.

Cost (a GUI QTimer calls `poll()` at ~30 Hz): each call reads the glove's new samples
(`RingBuffer.read_since`) into a preallocated rolling array (`Rolling`, one slice shift); every
`angle_every`-th call (15 Hz) the tracker's new frames go through the live angle estimator in one block
and the joint plots are redrawn: one `PathCurve` (a QGraphicsPathItem, painted in C++) per line, hairline
pens only (a wide line = shifted hairline copies), the 10-s window subsampled to `max_points`, NaN gaps
broken, the y range moved only when the data leaves it, the axes cached as pixmaps until their range
moves, the lines kept clear of the views' edges so that a repaint touches no axis; that redraw comes in
the call after the estimator's, not in the same one. Every `scatter_every`-th call (5 Hz) each scatter
takes its new points, half of the scatters at a time in the estimator's calls: 3x3-px dots added to an
image per sensor (`_Dots`), at most `SCATTER_POINTS` per sensor (thinned evenly when the take is
longer). The part behind the compact tab bar is not drawn until shown. No per-sample Python loop.
`benchmarks/live_plot.py` measures it.

The modules, bottom to top: `style` (the digits' colours, the smallest ranges, the title font), `rolling`
(`Rolling`, the data), `items` (`PathCurve` and the ViewBox helpers), `small_plot` (`SmallPlot`: axes,
title, `SteadyRange`), `joint` (`JointPlot`), `scatter` (`SensorScatter`), `page` (`JointPlots`, both
grids and `poll()`). Importing any of them sets pyqtgraph's options for the whole app (below).
"""
from __future__ import annotations

import pyqtgraph as pg

pg.setConfigOptions(antialias=False, background="w", foreground="k")
