"""The plan in the pixels it is written in: a geometry in undistorted pixels gives plans in raw pixels.

The planner works in the geometry's pixels (undistorted with lens distortion: the pinhole model of the
paper); a controller measures raw pixels.  :func:`plan_to_output_pixels` re-distorts a plan with the
geometry's camera (numpy lens model, :mod:`.lens`; no cv2) unless the geometry asks for undistorted output.
"""

from __future__ import annotations

import dataclasses

from ..types import Geometry, Plan
from .kinematics import remap_pixels
from .lens import raw_output_camera
from .planner import raw_fovs

__all__ = ["plan_to_output_pixels"]


def plan_to_output_pixels(plan: Plan, geometry: Geometry) -> Plan:
    """The plan in the pixels it is to be written in (``geometry.output_pixels``).

    A geometry in raw pixels: ``plan`` unchanged.  Undistorted pixels with ``output_pixels: undistorted``:
    unchanged but for ``info['pixels']``.  Undistorted with raw output (the default with lens distortion):
    ``p_px`` re-distorted with ``geometry.camera`` (what the controller measures), ``fov_full`` the raw sensor
    and ``fov`` the raw sensor after the margins (relaxed to the end points as the planner does), so that
    ``visible`` and ``min_clearance_px`` are raw-pixel numbers; the undistorted planning rectangles are kept
    in ``info['fov_undistorted']`` / ``info['fov_full_undistorted']``.  ``info['pixels']`` says which pixels
    the result holds.  Its velocities (and accelerations) are those of the written pixels
    (:func:`ibvsplan.core.kinematics.remap_pixels`, chain rule through the distortion); normalised coordinates
    stay those of the undistorted pixels.  Needs no cv2 (numpy lens model, :mod:`ibvsplan.core.lens`)."""
    if geometry.pixels != "undistorted" or plan.info.get("pixels") is not None:
        return plan
    info = dict(plan.info)
    lens = raw_output_camera(geometry)
    if lens is None:  # undistorted output asked for (or no distortion): the planning pixels are written
        info["pixels"] = info["fov_pixels"] = "undistorted"
        return dataclasses.replace(plan, info=info)
    full, fov = raw_fovs(lens, plan.margins, plan.fov)
    info["pixels"] = info["fov_pixels"] = "raw"
    # (this wording is in every raw-pixel plan file: same bytes)
    info["pixels_note"] = ("u, v re-distorted with meta camera K and dist (what the camera measures); fov, visible and "
                           "clearance in the same raw pixels; G, g and the planning in undistorted pixels")
    info["fov_undistorted"] = plan.fov.as_dict()
    info["fov_full_undistorted"] = plan.fov_full.as_dict()
    info["margins_effective"] = {"left": fov.u_min - full.u_min, "right": full.u_max - fov.u_max,
                                 "top": fov.v_min - full.v_min, "bottom": full.v_max - fov.v_max}
    # the rates follow the written (raw) pixels by the chain rule through the distortion
    out = remap_pixels(plan, lens.distort_px, fov=fov, fov_full=full, info=info)
    if plan.visible and not out.visible:  # only where end points forced the planning rectangle past the sensor
        out = dataclasses.replace(out, warnings=tuple(out.warnings) + (
            f"plan is not visible in raw pixels: it comes {-out.min_clearance_px:.2f} px too close to the border "
            "(the undistorted planning rectangle was enlarged past the sensor to contain the end points)",))
    return out
