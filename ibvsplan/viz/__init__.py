"""Pictures of plans and simulations (PNG, drawn with OpenCV; deterministic).

See :mod:`ibvsplan.viz.figures`.  Importing this package imports cv2: keep it out of fast CLI paths.
"""

from .figures import (
    COLOURS,
    CameraPath,
    camera_overlay_figure,
    comparison_figure,
    demo_pictures,
    draw_camera_paths,
    draw_fig8,
    draw_image_paths,
    encode_png,
    plan_camera_path,
    plan_figure,
    save_png,
)

__all__ = ["COLOURS", "CameraPath", "camera_overlay_figure", "comparison_figure", "demo_pictures", "draw_camera_paths", "draw_fig8", "draw_image_paths", "encode_png",
           "plan_camera_path", "plan_figure", "save_png"]
