"""Centre-of-rotation estimators (the paper's section 2.3, Fig. 3), fit/predict, in the hand frame (mm, rad).
One module per estimator family, each with its own tests (`tests/test_cor_*.py`):

- `cor.planar.PlanarJointFit`: PIP+DIP of a finger / MCP+IP of the thumb, planar, (L_mid, L_dist, D_1, D_2)
  bounded (Eq. 2). `cor.planar.solve_angles` gives any frame's chain angles (vectorised Gauss-Newton,
  analytic Jacobian, optional prior).
- `cor.invariant_point.InvariantPointFit`: finger MCP, a point fixed in the dorsum and in the extended
  finger (Eq. 3, SCoRE-like); `refine_along` places it on its flexion axis from an ab-ad movement.
- `cor.sphere.SphereFit`: thumb CMC, Chang & Pollard constrained least squares (Eq. 4), Gamage & Lasenby
  as fallback (also the invariant point's sphere solver).
- `cor.weights`: every fit is weighted by inverse relative frequencies of its movement angle, so pauses do
  not bias it; `cor.fit_quality.FitQuality` is what each fit reports (and `judge` how it is decided).
See docs/reference-method.md.
"""
