"""Image front end: arrays in, arrays out (no file I/O), one module per stage.

Stages, in the order ``ibvsplan.pipeline.estimate_geometry`` runs them (contracts in docs/estimation.md):

1. ``correspondences``  ``find_correspondences`` -> ``features.Correspondences`` (SIFT/ORB in ``features``,
   chessboard / ArUco / AprilTag in ``targets``, or the user's matches)
2. ``calibration``      ``prior_camera`` (file, bag, options; ``camera.CameraModel``) and ``calibrate`` ->
   ``Calibration`` (self-calibration, focal check)
3. ``motion``           ``segment_motions`` -> ``MotionSegmentation`` (static / moving sets, ``--motion``)
4. ``routes``           ``two_view_model`` -> ``TwoViewModel`` (contract and registry ``TWO_VIEW_ROUTES`` in
   ``registry``; the routes ``twoview`` (essential), ``probe``, ``infinity`` register themselves there, and
   ``routes`` imports the one an estimate asks for)
5. ``verification``     ``verify`` -> ``Verification`` (evidence, neighbour support; ``evidence`` has the NFA)
6. ``selection``        ``select`` -> ``Selection``

``report`` holds ``EstimationReport``; ``geometry`` the leaf helpers every stage may import (rotation angle,
homogeneous points, skew, Sampson distance, hull spread: they import nothing of ibvsplan, so no circle).  Heavy modules import cv2/pycolmap, so import them explicitly (this
package's ``__init__`` imports nothing).
"""
