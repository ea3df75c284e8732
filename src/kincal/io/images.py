"""Photographs of a calibration board → the camera instrument's data file and the board's markers.

One photograph per robot pose; a joints file gives each photograph's joint values. OpenCV
(``opencv-python-headless``, the ``images`` extra: ``pip install 'kincal[images]'``) finds the
board's corners; this module is the only one that imports it, and only when it is called.

Boards (``COLS × ROWS`` counts squares, or markers for an ArUco grid):

* ``checkerboard``: ``COLS × ROWS`` squares, the top-left one black; its ``(COLS−1)·(ROWS−1)``
  inner corners are found with ``findChessboardCornersSB`` (``findChessboardCorners`` +
  ``cornerSubPix`` where that fails). Corner ``r·(COLS−1) + c`` (row ``r``, column ``c`` from the
  top left) is at ``((c+1)·s, (r+1)·s, 0)`` mm, ``s`` the square's side. ``COLS, ROWS`` are 4
  or more, one odd and the other even: only then does the pattern tell its top left from its bottom
  right, so that an id is the same corner in every photograph.
* ``charuco``: OpenCV's ChArUco board (``cv2.aruco.CharucoBoard``: ``COLS × ROWS`` squares of
  side ``s``, markers of side ``m`` in the white ones, a dictionary); corner ids and positions are
  OpenCV's (``getChessboardCorners``: the same as the checkerboard's).
* ``aruco``: OpenCV's ArUco grid (``cv2.aruco.GridBoard``: ``COLS × ROWS`` markers of side ``m``
  at a pitch ``s``, the gap ``s − m``); the four corners of marker ``i`` (top left, top right,
  bottom right, bottom left as the marker is printed) get the ids ``4i … 4i+3``, at OpenCV's
  ``getObjPoints``.

The board frame (MARKERS.csv): the origin at the board's top-left corner, x along a row (to the
right as printed), y down the columns, z into the board, mm.

The joints file has ``q1 … qN`` (the controller's joints, as every kincal data file; the values
are copied as they are, so its units are the output's) and, optionally, an ``image`` column: the
photograph's file name. With it, each row names its photograph (relative to the joints file's
folder, or matched by file name among the images given); without it, the rows are the photographs
in the order given (a folder's images sorted by name).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import KincalInputError
from ..fileio import read_input
from .columns import joint_columns, require_data_rows, simple_columns
from .measurements import format_value
from .table import parse_groups, read_table

__all__ = ["BOARDS", "DICTIONARIES", "IMAGE_SUFFIXES", "Board", "Detection", "ImageImport", "calibrate_intrinsics",
           "detect_board", "import_images", "opencv", "parse_squares", "write_image_observations", "write_markers"]

#: The board kinds.
BOARDS = ("checkerboard", "charuco", "aruco")
#: OpenCV's predefined marker dictionaries (``cv2.aruco.DICT_*``).
DICTIONARIES = tuple(f"DICT_{b}X{b}_{n}" for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)) + (
    "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11",
    "DICT_ARUCO_MIP_36h12")
#: File name endings taken as images when a folder is given.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm", ".jp2")
#: Largest image file read, bytes.
MAX_IMAGE_BYTES = 256 * 1024 * 1024
#: Fewest corners for a board to count as found in a photograph.
MIN_CORNERS = 4

_INSTALL = "pip install 'kincal[images]'"


def opencv():
    """The ``cv2`` module, or a one-line error telling how to install it.

    Raises
    ------
    KincalInputError
        OpenCV is not installed, or older than 4.8 (without ``cv2.aruco.CharucoDetector``).
    """
    try:
        import cv2
    except ImportError:
        raise KincalInputError("reading images needs OpenCV, which is not installed",
                               hint=f"install it with: {_INSTALL}") from None
    if not hasattr(getattr(cv2, "aruco", None), "CharucoDetector"):
        raise KincalInputError(f"OpenCV {getattr(cv2, '__version__', '?')} is too old: 4.8 or newer is needed",
                               hint=f"upgrade it with: {_INSTALL} --upgrade")
    return cv2


def parse_squares(text: str) -> tuple[int, int]:
    """``'7x5'`` → ``(7, 5)``: columns × rows (``x``, ``X`` or ``×``)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", str(text))
    if m is None:
        raise KincalInputError(f"--squares {text!r} is not COLSxROWS", hint="e.g. --squares 9x6")
    return int(m[1]), int(m[2])


@dataclass(frozen=True)
class Board:
    """A calibration board's layout (module docstring).

    Parameters
    ----------
    kind : {'checkerboard', 'charuco', 'aruco'}
    cols, rows : int
        Squares (markers for ``aruco``) across and down.
    square_mm : float
        Side of a square; for ``aruco`` the pitch from one marker to the next.
    marker_mm : float, optional
        Side of a marker (``charuco``, ``aruco``).
    dictionary : str, optional
        The markers' dictionary, a name of :data:`DICTIONARIES` (``charuco``, ``aruco``).
    legacy : bool
        A ChArUco board made by OpenCV before 4.6 (its pattern differs when ``ROWS`` is even).
    """

    kind: str
    cols: int
    rows: int
    square_mm: float
    marker_mm: float | None = None
    dictionary: str | None = None
    legacy: bool = False

    def __post_init__(self):
        if self.kind not in BOARDS:
            raise KincalInputError(f"board {self.kind!r} is not one of {', '.join(BOARDS)}")
        least = {"checkerboard": 4, "charuco": 3, "aruco": 1}[self.kind]  # OpenCV: more than 2 inner corners
        if self.cols < least or self.rows < least:
            raise KincalInputError(f"--squares {self.cols}x{self.rows} is too small for a {self.kind} board",
                                   hint=f"count the squares (markers for an ArUco grid) across and down, {least} or "
                                        "more, e.g. 9x6")
        if self.kind == "checkerboard" and (self.cols + self.rows) % 2 == 0:
            raise KincalInputError(f"a {self.cols}x{self.rows} checkerboard looks the same turned half a turn, so its "
                                   "corners cannot be numbered alike in every photograph",
                                   hint="use a board with one odd and one even count of squares (e.g. 9x6), "
                                        "or a ChArUco board")
        if not (np.isfinite(self.square_mm) and self.square_mm > 0):
            raise KincalInputError(f"--square-mm {self.square_mm!r} must be a positive length in mm")
        if self.kind == "checkerboard":
            return
        if self.marker_mm is None:
            raise KincalInputError(f"a {self.kind} board needs --marker-mm, the side of a marker in mm")
        if not (np.isfinite(self.marker_mm) and 0 < self.marker_mm < self.square_mm):
            raise KincalInputError(f"--marker-mm {self.marker_mm!r} must be positive and less than --square-mm "
                                   f"{self.square_mm:g}",
                                   hint="a marker sits inside its square" if self.kind == "charuco"
                                   else "--square-mm is the pitch from one marker to the next, marker plus gap")
        if self.dictionary not in DICTIONARIES:
            raise KincalInputError(f"--dictionary {self.dictionary!r} is not an OpenCV marker dictionary",
                                   hint=f"e.g. DICT_4X4_50; one of {', '.join(DICTIONARIES)}")

    @property
    def n_corners(self) -> int:
        """How many corners (marker ids) the board has."""
        return 4 * self.cols * self.rows if self.kind == "aruco" else (self.cols - 1) * (self.rows - 1)

    def opencv_board(self, cv2):
        """The ``cv2.aruco`` board (None for a checkerboard)."""
        if self.kind == "checkerboard":
            return None
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        if self.kind == "charuco":
            board = cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_mm, self.marker_mm, dictionary)
            board.setLegacyPattern(bool(self.legacy))
            return board
        return cv2.aruco.GridBoard((self.cols, self.rows), self.marker_mm, self.square_mm - self.marker_mm,
                                   dictionary)

    def corner_positions(self) -> np.ndarray:
        """Board-frame positions of the corners by id, mm, shape (:attr:`n_corners`, 3)."""
        if self.kind == "aruco":
            i = np.arange(self.n_corners)
            marker, k = i // 4, i % 4
            x0 = (marker % self.cols) * self.square_mm
            y0 = (marker // self.cols) * self.square_mm
            dx, dy = np.array([0, 1, 1, 0])[k], np.array([0, 0, 1, 1])[k]
            return np.column_stack([x0 + dx * self.marker_mm, y0 + dy * self.marker_mm, np.zeros(i.size)])
        c, r = np.meshgrid(np.arange(1, self.cols), np.arange(1, self.rows))
        return np.column_stack([c.ravel() * self.square_mm, r.ravel() * self.square_mm,
                                np.zeros(c.size)]).astype(float)

    def markers(self) -> dict[str, np.ndarray]:
        """The markers file's content: ``{id: (x, y, z) mm}``."""
        return {str(i): p for i, p in enumerate(self.corner_positions())}


@dataclass(frozen=True)
class Detection:
    """The corners found in one photograph.

    Attributes
    ----------
    image : str
        The photograph, as named.
    ids : ndarray of int, shape (k,)
        Corner ids (ascending).
    uv : ndarray, shape (k, 2)
        Their pixels (OpenCV's: origin at the centre of the top-left pixel).
    """

    image: str
    ids: np.ndarray
    uv: np.ndarray


def _brightness(gray: np.ndarray, quad: np.ndarray) -> float:
    """Mean intensity near the centre of the quadrilateral of 4 pixel points."""
    centre = quad.mean(axis=0)
    pts = np.vstack([centre, centre + 0.3 * (quad - centre)])
    h, w = gray.shape
    u = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    return float(gray[v, u].astype(float).mean())


def _orient_checkerboard(gray: np.ndarray, corners: np.ndarray, cols: int, rows: int) -> np.ndarray:
    """OpenCV's corners (row-major over the ``(cols−1) × (rows−1)`` grid, from any corner) in the
    board's own order: x to the right and y down as the board faces the camera (the image's
    handedness), the square after the first corner black (which side is the top left)."""
    g = corners.reshape(rows - 1, cols - 1, 2)
    d1, d2 = g[0, 1] - g[0, 0], g[1, 0] - g[0, 0]
    if d1[0] * d2[1] - d1[1] * d2[0] < 0:  # a mirrored numbering: the rows are counted upwards
        g = g[::-1]
    first = _brightness(gray, np.array([g[0, 0], g[0, 1], g[1, 1], g[1, 0]]))
    beside = _brightness(gray, np.array([g[0, 1], g[0, 2], g[1, 2], g[1, 1]]))  # a white square
    if first > beside:  # the first square is white: the numbering started at the bottom right
        g = g[::-1, ::-1]
    return g.reshape(-1, 2)


def _find_checkerboard(cv2, gray, board: Board):
    size = (board.cols - 1, board.rows - 1)
    found, corners = cv2.findChessboardCornersSB(gray, size, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if not found:
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, size, flags=flags)
        if not found:
            return np.zeros(0, dtype=int), np.zeros((0, 2))
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
        corners = cv2.cornerSubPix(gray, corners.astype(np.float32), (5, 5), (-1, -1), criteria)
    uv = _orient_checkerboard(gray, np.asarray(corners, dtype=float).reshape(-1, 2), board.cols, board.rows)
    return np.arange(len(uv)), uv


def _refine_charuco(cv2, gray: np.ndarray, uv: np.ndarray, board: Board) -> np.ndarray:
    """ChArUco corners refined again by ``cornerSubPix`` in the widest window that stays clear of
    the markers: 0.7 of the white margin around a marker, scaled by each corner's distance to its
    nearest neighbour (a square's side in px, or more where neighbours are missing); only where
    that window is 7 × 7 px or wider. A corner the refinement moves by more than a pixel keeps
    OpenCV's value. On the synthetic photographs of tests/io/test_images.py this takes the RMS
    error from 0.11–0.21 px to 0.05–0.07 px where the squares are 45 px or wider, and changes
    nothing below that."""
    if len(uv) < 2:
        return uv
    d = np.linalg.norm(uv[:, None, :] - uv[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    margin = (board.square_mm - board.marker_mm) / (2.0 * board.square_mm)
    half = np.clip(np.floor(0.7 * margin * d.min(axis=1)), 0, 15).astype(int)
    out = uv.copy()
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    for w in np.unique(half[half >= 3]):
        pick = half == w
        refined = cv2.cornerSubPix(gray, uv[pick].astype(np.float32).reshape(-1, 1, 2), (int(w), int(w)), (-1, -1),
                                   criteria).reshape(-1, 2)
        moved = np.linalg.norm(refined - uv[pick], axis=1) < 1.0
        out[np.flatnonzero(pick)[moved]] = refined[moved]
    return out


def _aruco_parameters(cv2):
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return params


def detect_board(cv2, gray: np.ndarray, board: Board, cv_board=None) -> tuple[np.ndarray, np.ndarray]:
    """The board's corners in a grey image: (ids ascending, shape (k,); pixels, shape (k, 2)).

    ``cv_board`` is :meth:`Board.opencv_board` (made once for many images). Nothing found gives
    empty arrays.
    """
    if board.kind == "checkerboard":
        return _find_checkerboard(cv2, gray, board)
    cv_board = cv_board if cv_board is not None else board.opencv_board(cv2)
    if board.kind == "charuco":
        detector = cv2.aruco.CharucoDetector(cv_board, cv2.aruco.CharucoParameters(), _aruco_parameters(cv2))
        corners, ids, _, _ = detector.detectBoard(gray)
        if ids is None or len(ids) == 0:
            return np.zeros(0, dtype=int), np.zeros((0, 2))
        ids, uv = np.asarray(ids, dtype=int).reshape(-1), np.asarray(corners, dtype=float).reshape(-1, 2)
        uv = _refine_charuco(cv2, gray, uv, board)
    else:
        detector = cv2.aruco.ArucoDetector(cv_board.getDictionary(), _aruco_parameters(cv2))
        corners, ids, rejected = detector.detectMarkers(gray)
        if ids is not None and len(ids):
            corners, ids, _, _ = detector.refineDetectedMarkers(gray, cv_board, corners, ids, rejected)
        if ids is None or len(ids) == 0:
            return np.zeros(0, dtype=int), np.zeros((0, 2))
        on_board = {int(i): k for k, i in enumerate(np.asarray(cv_board.getIds()).reshape(-1))}
        picked = [(on_board[int(i)], np.asarray(c, dtype=float).reshape(4, 2))
                  for i, c in zip(np.asarray(ids).reshape(-1), corners) if int(i) in on_board]
        if not picked:
            return np.zeros(0, dtype=int), np.zeros((0, 2))
        ids = np.concatenate([4 * k + np.arange(4) for k, _ in picked])
        uv = np.vstack([c for _, c in picked])
    order = np.argsort(ids, kind="stable")
    ids, uv = ids[order], uv[order]
    keep = np.concatenate([[True], ids[1:] != ids[:-1]])  # a marker seen twice: its first sighting
    return ids[keep], uv[keep]


# --- the photographs and the joints file ------------------------------------------------------------------------
def _expand(images) -> list[Path]:
    out: list[Path] = []
    for name in images:
        p = Path(name)
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES and f.is_file())
            if not found:
                raise KincalInputError("the folder holds no image", file=str(p),
                                       hint=f"images end in {', '.join(IMAGE_SUFFIXES)}")
            out += found
        else:
            out.append(p)
    return out


def _read_gray(cv2, path: Path, label: str) -> np.ndarray:
    data = read_input(path, MAX_IMAGE_BYTES, "an image", text=False, label=label)
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_GRAYSCALE) if data else None
    if img is None:
        raise KincalInputError("not an image OpenCV can read", file=label,
                               hint="give PNG, JPEG, TIFF or BMP photographs, or remove the file")
    return img


@dataclass
class ImageImport:
    """What :func:`import_images` found.

    Attributes
    ----------
    q : ndarray, shape (P, n)
        The joint values of each photograph the board was found in, as the joints file gives them.
    detections : list of Detection
        The corners found in each of those photographs (same order as ``q``).
    skipped : list of str
        The photographs the board was not found in.
    image_size : (int, int)
        Width, height, px.
    board : Board
    joined_by : str
        ``'image name'`` or ``'row order'``.
    rows : list of int
        The joints file's line of each photograph in ``detections``.
    """

    q: np.ndarray
    detections: list[Detection]
    skipped: list[str]
    image_size: tuple[int, int]
    board: Board
    joined_by: str
    rows: list[int] = field(default_factory=list)

    @property
    def n_sightings(self) -> int:
        """How many corners were seen, over all photographs (the data file's rows)."""
        return sum(len(d.ids) for d in self.detections)

    def warnings(self) -> list[str]:
        """The lines to warn with: the photographs skipped, by name."""
        if not self.skipped:
            return []
        names = ", ".join(self.skipped[:10]) + (f" and {len(self.skipped) - 10} more" if len(self.skipped) > 10 else "")
        return [f"the {self.board.kind} board was not found in {len(self.skipped)} of "
                f"{len(self.skipped) + len(self.detections)} images, which are skipped: {names}"]


def _pair_images(table, image_col, images: list[Path]) -> tuple[list[tuple[int, Path, str]], str]:
    """(row index, path, label) of each joints row, and how they were joined."""
    records = table.records
    if image_col is None:
        if not images:
            raise KincalInputError("no images given and no 'image' column to name them", file=table.file,
                                   row=table.header_line,
                                   hint="list the images (or their folder) after the joints file, or add an 'image' "
                                        "column with each row's file name")
        if len(images) != len(records):
            raise KincalInputError(f"{len(images)} images but {len(records)} joint rows; without an 'image' column "
                                   "they are joined by order", file=table.file,
                                   hint="give one row per image in the images' order, or add an 'image' column")
        return [(k, p, str(p)) for k, p in enumerate(images)], "row order"
    by_name: dict[str, list[Path]] = {}
    for p in images:
        by_name.setdefault(p.name, []).append(p)
    twice = next((n for n, ps in by_name.items() if len(ps) > 1), None)
    if twice is not None:
        raise KincalInputError(f"two images are named {twice!r}; the 'image' column cannot tell them apart",
                               hint="give images with distinct file names")
    base = Path(table.file).parent
    pairs, seen = [], {}
    for k, (line, fields) in enumerate(records):
        name = fields[image_col.index].strip()
        if not name:
            raise KincalInputError("empty image name", file=table.file, row=line, column=image_col.name,
                                   hint="give every row its image's file name")
        key = Path(name).name if images else name  # matched by file name among the images given
        if key in seen:
            raise KincalInputError(f"image {name!r} is named twice (also line {seen[key]})", file=table.file,
                                   row=line, column=image_col.name, hint="one row per image")
        seen[key] = line
        if images:
            found = by_name.get(Path(name).name)
            if found is None:
                raise KincalInputError(f"image {name!r} is not among the images given", file=table.file, row=line,
                                       column=image_col.name, hint="give that image too, or remove the row")
            path = found[0]
        else:
            path = Path(name) if Path(name).is_absolute() else base / name
            if not path.is_file():
                raise KincalInputError(f"image {name!r} is not found (looked for {path})", file=table.file, row=line,
                                       column=image_col.name,
                                       hint="names are relative to the joints file's folder; or list the images "
                                            "after the joints file")
        pairs.append((k, path, str(path)))
    if images:
        named = {Path(fields[image_col.index].strip()).name for _, fields in records}
        extra = [p for p in images if p.name not in named]
        if extra:
            raise KincalInputError(f"image {extra[0]} has no row in the joints file"
                                   + (f" ({len(extra)} such images)" if len(extra) > 1 else ""), file=table.file,
                                   hint="add its joint values with its file name in the 'image' column, or leave "
                                        "the image out")
    return pairs, "image name"


def import_images(joints_path, images=(), board: Board | None = None, n_joints: int | None = None,
                  joint_names=None) -> ImageImport:
    """Find the board in each photograph and pair the corners with the joints file's values.

    Parameters
    ----------
    joints_path : str or path-like
        CSV (or .xlsx) with ``q1 … qN`` and, optionally, ``image`` (module docstring).
    images : sequence of str or path-like
        The photographs, or folders of them; may be empty when the joints file names them.
    board : Board
    n_joints : int, optional
        The robot's joint count, checked against the joints file.
    joint_names : JointNames or sequence of str, optional
        The robot's joint names: ``q_<joint name>`` columns are then read instead of ``q1 … qN``
        (:func:`kincal.io.columns.joint_columns`, as tracker measurement files take them).

    Raises
    ------
    KincalInputError
        A joints file that does not fit the images, an image that cannot be read, images of
        different sizes, or the board found in none of them.
    """
    if board is None:
        raise ValueError("board is required")
    cv2 = opencv()
    table = read_table(joints_path)
    columns = simple_columns(table)
    joint_cols = joint_columns(table, columns, n_joints, None, joint_names)
    require_data_rows(table)
    (q,) = parse_groups(table, table.records, joint_cols)
    pairs, joined_by = _pair_images(table, columns.get("image"), _expand(images))
    cv_board = board.opencv_board(cv2)
    size = None
    detections, skipped, kept = [], [], []
    for k, path, label in pairs:
        gray = _read_gray(cv2, path, label)
        shape = (gray.shape[1], gray.shape[0])
        if size is None:
            size, first = shape, label
        elif shape != size:
            raise KincalInputError(f"the image is {shape[0]} × {shape[1]} px, {first} is {size[0]} × {size[1]}",
                                   file=label, hint="all photographs must come from one camera at one resolution")
        ids, uv = detect_board(cv2, gray, board, cv_board)
        if len(ids) < MIN_CORNERS:
            skipped.append(label)
        else:
            detections.append(Detection(label, ids, uv))
            kept.append(k)
    if not detections:
        raise KincalInputError(f"the {board.kind} board ({board.cols}x{board.rows}) was not found in any of the "
                               f"{len(pairs)} images", file=table.file,
                               hint="check --board, --squares (squares across x down, not inner corners) and "
                                    "--dictionary")
    return ImageImport(q[kept], detections, skipped, size, board, joined_by,
                       [table.records[k][0] for k in kept])


# --- intrinsics and outputs -------------------------------------------------------------------------------------
def calibrate_intrinsics(result: ImageImport) -> tuple[np.ndarray, float]:
    """OpenCV's ``calibrateCamera`` (5 distortion coefficients) on the photographs' corners.

    Returns
    -------
    intrinsics : ndarray, shape (9,)
        ``fx, fy, cx, cy, k1, k2, p1, p2, k3``.
    rms : float
        OpenCV's RMS reprojection error, px.

    Raises
    ------
    KincalInputError
        Fewer than 3 photographs with 6 corners or more, or corners that do not determine the camera.
    """
    cv2 = opencv()
    positions = result.board.corner_positions()
    views = [d for d in result.detections if len(d.ids) >= 6]
    if len(views) < 3:
        raise KincalInputError(f"--camera-out: {len(views)} photographs show 6 corners or more; calibrating the "
                               "camera needs 3 or more, from different angles",
                               hint="take more photographs, or give the camera file yourself")
    obj = [positions[d.ids].astype(np.float32) for d in views]
    img = [d.uv.astype(np.float32).reshape(-1, 1, 2) for d in views]
    try:
        rms, A, dist, _, _ = cv2.calibrateCamera(obj, img, result.image_size, None, None)
    except cv2.error as exc:
        raise KincalInputError(f"--camera-out: OpenCV could not calibrate the camera ({str(exc).strip()[-120:]})",
                               hint="take photographs with the board tilted in different directions") from None
    A, dist = np.asarray(A, dtype=float), np.asarray(dist, dtype=float).reshape(-1)
    k = np.array([A[0, 0], A[1, 1], A[0, 2], A[1, 2], *np.pad(dist, (0, 5))[:5]])
    if not (np.all(np.isfinite(k)) and k[0] > 0 and k[1] > 0 and np.isfinite(rms)):
        raise KincalInputError("--camera-out: the camera calibration failed (no finite intrinsics)",
                               hint="take photographs with the board tilted in different directions")
    return k, float(rms)


def write_image_observations(path: str | os.PathLike, result: ImageImport, sigma_px: float | None = None) -> str:
    """Write the camera instrument's data file: ``q1..qN, u_px, v_px, marker[, sigma_px]``, one
    row per corner seen (a plain CSV: decimals without exponents, pixels to 1e-4 px, the joint values
    to 1e-9 as the other kincal files); returns the header."""
    n = result.q.shape[1]
    header = [f"q{j + 1}" for j in range(n)] + ["u_px", "v_px", "marker"] + (["sigma_px"] if sigma_px else [])
    lines = [",".join(header)]
    tail = [] if not sigma_px else [format_value(sigma_px, "uncertainty")]
    for q, d in zip(result.q, result.detections):
        joints = [format_value(v, "degree") for v in q]
        for i, (u, v) in zip(d.ids, d.uv):
            pixel = [format_value(round(float(x), 4), "length") for x in (u, v)]
            lines.append(",".join(joints + pixel + [str(int(i))] + tail))
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write("\n".join(lines) + "\n")
    return ", ".join(header)


def write_markers(path: str | os.PathLike, board: Board) -> None:
    """Write the board's markers file: ``id, x, y, z`` (mm, board frame), one corner a line (a plain
    CSV: the header first, no comment lines)."""
    lines = ["id,x,y,z"]
    lines += [",".join([str(i)] + [format_value(c, "length") for c in p])
              for i, p in enumerate(board.corner_positions())]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write("\n".join(lines) + "\n")
