"""Photo in, speech in, video out: the warp renderer on one photo of a person, driven by a take.

The photo's keypoints come from ``--source-keypoints`` (an npz as ``sdt prepare-video`` writes, or one frame's
``pose``) or from MediaPipe Holistic on the photo (the same extractor as ``sdt prepare-video``; it lives in
``.venv-pose``). The take's neck-relative points are placed on the photo's person: scaled by the ratio of the
photo's shoulder width to the take's (median over its frames) and moved to the photo's neck.

Without ``--weights`` the coarse warp renders at the photo's resolution (at most 720 px high); with a renderer
trained on this person it renders on the renderer's canvas, the photo framed around the neck as in training.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from .. import keypoints as kp
from ..errors import KeypointError, SdtError
from ..formats.take_file import Take
from .coarse_warp import inpaint_background, limb_layers
from .networks import WarpGenerator
from .person_frames import Framing
from .pose_inputs import PoseMaps, pair_inputs, pose_maps, to_bgr, to_tensor
from .pose_layout import L_SHOULDER, NECK, R_SHOULDER, from_openpose137, from_take, person_scale
from .renderer_file import RendererInfo, load_renderer

log = logging.getLogger(__name__)

MAX_HEIGHT = 720  # the coarse warp's output at most this high (the photo is shrunk to it)
MIN_OUTPUT_HEIGHT = 480  # a trained renderer's small canvas is enlarged to at least this for the video
FACE_POINTS = tuple(range(10, 80))


class PhotoError(SdtError):
    """A photo that cannot be used: unreadable, no person, only a face, keypoints that do not fit it."""


def read_photo(path: str | Path) -> np.ndarray:
    """The photo as BGR uint8, or a clear error."""
    path = Path(path)
    if not path.is_file():
        raise PhotoError(f"{path}: photo not found")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None or image.size == 0:
        raise PhotoError(f"{path}: not a readable image (jpg, png, bmp, tiff, webp)")
    return image


def photo_keypoints(image: np.ndarray, path: Path) -> np.ndarray:
    """OpenPose-137 ``(3, 137)`` of the photo's person by MediaPipe Holistic (static image mode)."""
    from ..video.holistic import HolisticEstimator, MediaPipeUnavailable
    from ..video.mapping import to_openpose137

    try:
        estimator = HolisticEstimator(static_image_mode=True)
    except MediaPipeUnavailable as exc:
        raise PhotoError(f"{path}: the photo's keypoints need MediaPipe, which this Python does not have: run "
                         "scripts/pose_env.sh and use .venv-pose/bin/sdt, or pass --source-keypoints FILE "
                         f"({exc})") from exc
    with estimator:
        landmarks = estimator.process(np.ascontiguousarray(image[..., ::-1]))
    return to_openpose137(landmarks, image.shape[1], image.shape[0])


def read_keypoints(path: str | Path) -> np.ndarray:
    """OpenPose-137 points of one image from an npz: ``pose`` ``(3, 137)``, ``(137, 3)`` or ``(N, 3, 137)``
    (``sdt prepare-video``'s; the first frame is used)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            pose = np.asarray(z["pose"], np.float64)
    except (OSError, ValueError, KeyError) as exc:
        raise PhotoError(f"{path}: not a keypoint file (an npz with 'pose' of shape (3, 137), (137, 3) or "
                         f"(N, 3, 137)): {exc}") from exc
    if pose.ndim == 3:
        if len(pose) > 1:
            log.info("%s holds %d frames: the first one's keypoints are used", path, len(pose))
        pose = pose[0]
    if pose.shape not in ((3, kp.NUM_OPENPOSE_POINTS), (kp.NUM_OPENPOSE_POINTS, 3)):
        raise PhotoError(f"{path}: 'pose' has shape {pose.shape}; expected (3, 137), (137, 3) or (N, 3, 137)")
    return pose


def check_person(points: np.ndarray, valid: np.ndarray, size: tuple[int, int], where: str) -> None:
    """The renderer needs a person with a face and both shoulders inside the photo."""
    if not valid[[R_SHOULDER, L_SHOULDER]].all():
        if valid[list(FACE_POINTS)].any() or valid[0]:
            raise PhotoError(f"{where}: shows a face but not both shoulders; the renderer needs the upper body "
                             "(head and both shoulders) in the picture")
        raise PhotoError(f"{where}: no person found (no head and shoulders)")
    inside = (points[valid] >= -1).all() and (points[valid, 0] <= size[1] + 1).all() and \
        (points[valid, 1] <= size[0] + 1).all()
    if not inside:
        raise PhotoError(f"{where}: the keypoints lie outside the {size[1]} x {size[0]} photo (another image's?)")


def take_scale(take: Take) -> float:
    """The take's shoulder width, median over its frames (in the take's units)."""
    width = float(np.median(kp.shoulder_width(take.keypoints)))
    if not width > 0:
        raise KeypointError("the take's shoulders coincide: it cannot be placed on a photo")
    return width


@dataclass
class PhotoRenderer:
    """The photo prepared once: canvas image, source maps, the coarse warp's background, the generator if any."""

    image: torch.Tensor  # (1, 3, H, W) canvas, [-1, 1]
    source: PoseMaps  # the photo's pose maps on the canvas
    scale: float  # the person's size relative to the reference's
    background: torch.Tensor  # (1, 3, H, W) the coarse warp's inpainted background
    layers: torch.Tensor  # (1, 8, 4, H, W) the coarse warp's limb layers (colour, alpha)
    generator: WarpGenerator | None
    output_size: tuple[int, int]  # (H, W) of each video panel

    @property
    def canvas(self) -> tuple[int, int]:
        return self.image.shape[-2], self.image.shape[-1]

    def panel_size(self, count: int) -> tuple[int, int]:
        """The size of each of ``count`` panels: the output size, shrunk so that the row fits 1920 px."""
        h, w = self.output_size
        shrink = min(1.0, 1920 / (w * count))
        return 2 * round(h * shrink / 2), 2 * round(w * shrink / 2)

    def target_points(self, take: Take) -> np.ndarray:
        """The take's frames on the canvas ``(F, 122, 2)``.

        The take is scaled by the ratio of the shoulder widths and placed at the photo's neck; each point the photo
        shows then moves by the take's displacement from its own mean pose, so the person keeps the photo's
        proportions (head height, shoulder line) and makes the take's movements. Points the photo does not show
        (their limbs are not drawn) sit where the placed take puts them.
        """
        points = self.source.points[0].numpy().astype(np.float64)
        valid = self.source.valid[0].numpy()
        scale = float(np.linalg.norm(points[R_SHOULDER] - points[L_SHOULDER]) / take_scale(take))
        placed = from_take(take.keypoints, points[NECK], scale)  # (F, 122, 2)
        moved = points + (placed - placed.mean(axis=0))
        return np.where(valid[:, None], moved, placed)

    @torch.no_grad()
    def frames(self, take: Take, size: tuple[int, int]) -> Iterator[np.ndarray]:
        """BGR frames ``size`` of the photo's person in every pose of ``take``."""
        from .coarse_warp import paint_layers
        from .heatmaps import joint_heatmaps

        targets = torch.from_numpy(self.target_points(take)).float()
        valid = torch.ones(targets.shape[:2], dtype=torch.bool)
        for f in range(len(targets)):
            t, v = targets[f : f + 1], valid[f : f + 1]
            if self.generator is None:
                inputs = pair_inputs(self.source, t, v, torch.zeros(1, 13, 1, 1))
                image = paint_layers(self.layers, inputs.transforms, inputs.usable, self.background)
            else:
                inputs = pair_inputs(self.source, t, v, joint_heatmaps(t, v, self.canvas, self.scale))
                image = self.generator(self.image, inputs.source_maps, inputs.target_maps, inputs.log_prior,
                                       inputs.transforms).image
            bgr = to_bgr(image[0])
            if bgr.shape[:2] != tuple(size):
                bgr = cv2.resize(bgr, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
            yield bgr


def _canvas(image: np.ndarray, points: np.ndarray, info: RendererInfo | None) -> tuple[Framing, tuple[int, int]]:
    """The framing of the photo on the canvas, and the video's panel size."""
    ph, pw = image.shape[:2]
    if info is None:
        zoom = min(1.0, MAX_HEIGHT / ph)
        size = (2 * round(ph * zoom / 2), 2 * round(pw * zoom / 2))
        return Framing(0.0, 0.0, size[0] / ph, size), size
    framing = Framing.around((ph, pw), points[NECK], info.size)
    grow = max(1, -(-MIN_OUTPUT_HEIGHT // info.size[0]))
    return framing, (info.size[0] * grow, info.size[1] * grow)


def load_photo_renderer(photo: str | Path, keypoints: str | Path | None = None,
                        weights: str | Path | None = None) -> PhotoRenderer:
    """Read and check the photo, its keypoints and the renderer; prepare everything that does not change."""
    photo = Path(photo)
    image = read_photo(photo)
    generator, info = load_renderer(weights) if weights is not None else (None, None)
    pose = read_keypoints(keypoints) if keypoints is not None else photo_keypoints(image, photo)
    points, valid = from_openpose137(pose)
    where = f"{photo}" + (f" (keypoints {keypoints})" if keypoints is not None else "")
    check_person(points, valid, (image.shape[0], image.shape[1]), where)
    framing, output = _canvas(image, points, info)
    canvas_points = framing.points(points)
    scale = person_scale(canvas_points, valid)
    spread = info.coarse_spread if info is not None else None
    maps = pose_maps(torch.from_numpy(canvas_points[None]).float(), torch.from_numpy(valid[None]), framing.size,
                     scale, **({"coarse_spread": spread} if spread is not None else {}))
    canvas_image = framing.image(image)
    background = inpaint_background(canvas_image, maps.hard[0, 1:].sum(0).numpy() > 0)
    log.info("%s: person %.0f px between the shoulders, rendered on %d x %d%s", photo,
             float(np.linalg.norm(points[R_SHOULDER] - points[L_SHOULDER])), framing.size[1], framing.size[0],
             f" by the trained renderer {weights}" if weights else " by the coarse warp")
    image_tensor = to_tensor(canvas_image)
    return PhotoRenderer(image_tensor, maps, scale, to_tensor(background), limb_layers(image_tensor, maps.hard),
                         generator, output)
