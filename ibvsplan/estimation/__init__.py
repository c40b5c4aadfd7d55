"""Image front end: arrays in, arrays out (no file I/O).

Modules: ``camera`` (CameraModel), ``features`` (SIFT/ORB matching), ``targets``
(chessboard, ArUco, AprilTag correspondences), ``calibration`` (focal
self-calibration), ``twoview`` (G, g, depths), ``selection`` (well-spread
subset), ``report`` (EstimationReport).  Heavy modules import cv2/pycolmap, so
import them explicitly (this package's ``__init__`` imports nothing).
"""
