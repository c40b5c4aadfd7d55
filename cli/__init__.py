"""Command-line interface (installed as ``ibvsplan.cli``; console script ``ibvsplan``).

Thin layer: parse options, call the library, map ``IbvsplanError`` to one stderr
line and an exit code.  Sub-commands are imported lazily so ``ibvsplan --help``
and planning from a geometry file never import cv2, pycolmap or rosbags.
"""
