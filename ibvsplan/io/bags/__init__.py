"""Reading image pairs (and camera calibration) from ROS bags with rosbags, no ROS installation.

One module per concern, each importing only those above it:

=================  ==========================================================================
``inputs``         what is a bag: :func:`is_bag` (the one rule), :func:`bags_in` (a folder of bags)
``opening``        path -> open ``AnyReader`` (:func:`open_bag`), storage files, readability,
                   and what a bag library's exception means (corrupt -> BagError, exit 6)
``decoding``       Image / CompressedImage messages -> gray uint8 (encodings, Bayer, padding)
``selection``      which topic and which messages (:class:`FrameSelection`, indices, times,
                   seek by the ROS1 index or one lazy pass over a ROS2 topic)
``calibration``    the topic's CameraInfo -> ``CameraModel``
``frames``         :func:`read_image_pair` and :func:`iter_frames`: the composition of the above
=================  ==========================================================================

The names below are the package's API (``from ibvsplan.io.bags import read_image_pair``); the modules
say the details (supported containers in ``opening``, encodings in ``decoding``, the selection rules and
the memory bound in ``selection``).  Importing the package imports numpy only (rosbags and cv2 are
imported when a bag is opened or a frame decoded).
"""

from __future__ import annotations

from .calibration import CAMERA_INFO_MSGTYPE, camera_info_topic, read_camera_info
from .decoding import (
    COMPRESSED_MSGTYPE,
    ENCODINGS,
    IMAGE_MSGTYPE,
    IMAGE_MSGTYPES,
    SUPPORTED_ENCODINGS,
    compressed_msg_to_gray,
    decode_image,
    encoding_of,
    header_ns,
    image_msg_to_gray,
)
from .frames import Frame, ImagePair, iter_frames, read_image_pair
from .inputs import BAG_SUFFIXES, bags_in, is_bag
from .opening import corrupt_error, open_bag, reading, storage_paths
from .selection import (
    ABSOLUTE_TIME_S,
    Chosen,
    FrameSelection,
    count_frames,
    frames_text,
    image_topics,
    index_times,
    parse_frame_range,
    select_seek,
    select_stream,
    select_topic,
    stream_base,
    topic_conns,
)

__all__ = [
    # reading frames
    "ImagePair", "Frame", "FrameSelection", "read_image_pair", "iter_frames", "parse_frame_range", "frames_text",
    # what is a bag, opening
    "BAG_SUFFIXES", "is_bag", "bags_in", "open_bag", "reading", "storage_paths", "corrupt_error",
    # topics and messages (ibvsplan.io.info lists a bag with these, the way `plan` reads it)
    "IMAGE_MSGTYPE", "COMPRESSED_MSGTYPE", "IMAGE_MSGTYPES", "CAMERA_INFO_MSGTYPE", "ABSOLUTE_TIME_S",
    "image_topics", "stream_base", "select_topic", "topic_conns", "count_frames", "index_times", "Chosen",
    "select_seek", "select_stream",
    # decoding, calibration
    "ENCODINGS", "SUPPORTED_ENCODINGS", "decode_image", "image_msg_to_gray", "compressed_msg_to_gray", "encoding_of",
    "header_ns", "camera_info_topic", "read_camera_info",
]
