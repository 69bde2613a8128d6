"""Auto-rig: find and measure the wheels and body of a car model and write a rig.

``fit_model(path) -> FitResult`` loads any model trimesh reads, finds the four wheels (by
node names when they say wheel/tire/rim and where, otherwise geometrically), detects the
model's up axis, forward direction and units, and returns a rig with its geometry binding.
"""

from realtime.fit.fitter import FitResult, FittedWheel, fit_geometry, fit_model

__all__ = ["FitResult", "FittedWheel", "fit_geometry", "fit_model"]
