"""Typed configs of the detectors (loadable with :func:`cornerpoint3d.config_schema.from_dict`).

Every section has defaults shaped like the paper-scale models (OpenPCDet's
CenterPoint with VoxelResBackBone8x and BaseBEVBackbone); CPU-scale values are
chosen by the YAML files in ``configs/`` (fewer channels, coarser voxels).
Value checks live in ``__post_init__`` and raise ``ValueError``, which
``config_schema`` reports with the dotted key of the section.

A detector variant is a config: ``DetectorConfig(name="cornerpoint3d", msgm=MSGMConfig())``
differs from CenterPoint only in the values here, not in code.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import List, Literal, Optional, Tuple, Union

from cornerpoint3d.config_schema import section
from cornerpoint3d.geometry.grid import grid_size

Keypoint = Literal["centre", "corner"]
HeatmapHeadType = Literal["centre_heatmap", "corner_heatmap"]

#: the point of a box a heatmap head's heatmap marks, by head type
KEYPOINT_OF_TYPE = {"centre_heatmap": "centre", "corner_heatmap": "corner"}
#: regression channels per keypoint (offset 2, z 1, log size 3, cos/sin 2; the corner adds
#: the corner-to-centre vector 2); ``dense_heads.keypoint_coding`` checks its coders against these.
CODE_SIZES = {"centre": 8, "corner": 10}


def _positive(name: str, values) -> None:
    for v in values if isinstance(values, (list, tuple)) else [values]:
        if not v > 0:
            raise ValueError(f"{name} must be > 0, got {values!r}")


@dataclass
class GridConfig:
    """The voxel grid the points are quantised on (LiDAR frame after the data-integration shifts).

    Attributes:
        point_range: ``(xmin, ymin, zmin, xmax, ymax, zmax)`` in metres.
        voxel_size: ``(dx, dy, dz)`` in metres.

    A grid of more than ``geometry.grid.MAX_DENSE_VOXELS`` voxels is refused (``ValueError``).
    """

    point_range: Tuple[float, float, float, float, float, float] = (0.0, -40.0, -3.0, 70.4, 40.0, 1.0)
    voxel_size: Tuple[float, float, float] = (0.05, 0.05, 0.1)

    def __post_init__(self) -> None:
        self.point_range = tuple(float(v) for v in self.point_range)  # type: ignore[assignment]
        self.voxel_size = tuple(float(v) for v in self.voxel_size)  # type: ignore[assignment]
        grid_size(self.point_range, self.voxel_size)  # the checks, the bound on the dense size included

    @property
    def grid_size(self) -> Tuple[int, int, int]:
        """Voxels per axis ``(nx, ny, nz)`` (``geometry.grid.grid_size``, as ``data.voxelize``)."""
        return grid_size(self.point_range, self.voxel_size)


@dataclass
class VFEConfig:
    """Voxel feature encoder. ``mean``: the mean of the points of each voxel.

    Attributes:
        num_point_features: F, features per point (x, y, z, intensity = 4).
    """

    name: Literal["mean"] = "mean"
    num_point_features: int = 4

    def __post_init__(self) -> None:
        _positive("num_point_features", self.num_point_features)


@dataclass
class BackboneConfig:
    """Sparse 3D backbone shaped like OpenPCDet's VoxelResBackBone8x (four stages, stride 8).

    Attributes:
        channels: output channels of the input layer+stage 1, and stages 2, 3, 4.
        blocks_per_stage: residual blocks (or plain SubM layers) after each stage's first layer.
        out_channels: channels of the final (3,1,1)-kernel, z-stride-2 sparse conv.
        residual: True: residual SparseBasicBlocks (VoxelResBackBone8x); False: plain
            SubM+BN+ReLU layers (VoxelBackBone8x).
        stage4_padding_z: z padding of the stride-2 conv of stage 4 (0 in OpenPCDet). Use 1 when
            the grid has few z voxels, so that the final conv still has depth >= 3 to work on.
        stage4_stride_xy: x/y stride of stage 4's first conv: 2 (OpenPCDet, total stride 8) or 1
            (total stride 4, z still strided by 2). With coarse CPU-scale voxels, stride 1 keeps
            the BEV features at the resolution that paper-scale voxels reach with stride 8.
        bn_eps, bn_momentum: BatchNorm settings (OpenPCDet: 1e-3, 0.01).
    """

    channels: Tuple[int, int, int, int] = (16, 32, 64, 128)
    blocks_per_stage: Tuple[int, int, int, int] = (2, 2, 2, 2)
    out_channels: int = 128
    residual: bool = True
    stage4_padding_z: int = 0
    stage4_stride_xy: int = 2
    bn_eps: float = 1e-3
    bn_momentum: float = 0.01

    def __post_init__(self) -> None:
        self.channels = tuple(self.channels)  # type: ignore[assignment]
        self.blocks_per_stage = tuple(self.blocks_per_stage)  # type: ignore[assignment]
        if len(self.channels) != 4 or len(self.blocks_per_stage) != 4:
            raise ValueError("channels and blocks_per_stage need 4 values (one per stage)")
        _positive("channels", list(self.channels))
        _positive("out_channels", self.out_channels)
        if any(b < 0 for b in self.blocks_per_stage):
            raise ValueError(f"blocks_per_stage must be >= 0, got {self.blocks_per_stage}")
        if self.stage4_padding_z not in (0, 1):
            raise ValueError(f"stage4_padding_z must be 0 or 1, got {self.stage4_padding_z}")
        if self.stage4_stride_xy not in (1, 2):
            raise ValueError(f"stage4_stride_xy must be 1 or 2, got {self.stage4_stride_xy}")

    @property
    def stride(self) -> int:
        """x/y stride of the backbone's output in voxels (8 or 4)."""
        return 4 * self.stage4_stride_xy


@dataclass
class BEVBackboneConfig:
    """2D BEV backbone shaped like OpenPCDet's BaseBEVBackbone (levels, deconv upsampling, concat).

    Level ``i`` downsamples by ``layer_strides[i]`` (a 3x3 conv), adds ``layer_nums[i]`` 3x3
    conv layers with ``num_filters[i]`` channels, then is upsampled by ``upsample_strides[i]``
    (transposed conv) to ``num_upsample_filters[i]`` channels; the levels are concatenated, so
    all must end at the same resolution. Defaults: the Waymo CenterPoint values.
    """

    layer_nums: List[int] = field(default_factory=lambda: [5, 5])
    layer_strides: List[int] = field(default_factory=lambda: [1, 2])
    num_filters: List[int] = field(default_factory=lambda: [128, 256])
    upsample_strides: List[int] = field(default_factory=lambda: [1, 2])
    num_upsample_filters: List[int] = field(default_factory=lambda: [256, 256])

    def __post_init__(self) -> None:
        n = len(self.layer_nums)
        lists = (self.layer_strides, self.num_filters, self.upsample_strides, self.num_upsample_filters)
        if n == 0 or any(len(v) != n for v in lists):
            raise ValueError("layer_nums, layer_strides, num_filters, upsample_strides and "
                             "num_upsample_filters must be non-empty lists of the same length")
        if any(v < 0 for v in self.layer_nums):
            raise ValueError(f"layer_nums must be >= 0, got {self.layer_nums}")
        for name, v in zip(("layer_strides", "num_filters", "upsample_strides", "num_upsample_filters"), lists):
            _positive(name, list(v))
        # every level must land on the same resolution to be concatenated
        scales = []
        down = 1
        for s, u in zip(self.layer_strides, self.upsample_strides):
            down *= s
            scales.append(down / u)
        if any(not math.isclose(s, scales[0]) for s in scales):
            raise ValueError(f"levels end at different strides {scales}; adjust upsample_strides")

    @property
    def downsample(self) -> float:
        """Output stride relative to the input map (e.g. 1.0, or 0.5 when it upsamples)."""
        return self.layer_strides[0] / self.upsample_strides[0]

    @property
    def out_channels(self) -> int:
        return int(sum(self.num_upsample_filters))


@dataclass
class MSGMConfig:
    """Multi-scale gated module of CornerPoint3D (paper section "Multi-scale gated module").

    Attributes:
        kernel_sizes: the parallel convolutions' kernels (the paper: 1, 3, 5).
        out_channels: channels of each convolution and of the output; None: as the input.
        gate_reduction: hidden width of the gate's first FC layer = in_channels // gate_reduction.
    """

    kernel_sizes: Tuple[int, ...] = (1, 3, 5)
    out_channels: Optional[int] = None
    gate_reduction: int = 4

    def __post_init__(self) -> None:
        self.kernel_sizes = tuple(self.kernel_sizes)
        if len(self.kernel_sizes) < 2 or any(k < 1 or k % 2 == 0 for k in self.kernel_sizes):
            raise ValueError(f"kernel_sizes must be >= 2 odd positive sizes, got {self.kernel_sizes}")
        if self.out_channels is not None:
            _positive("out_channels", self.out_channels)
        _positive("gate_reduction", self.gate_reduction)


@dataclass(frozen=True)
class PostProcessConfig:
    """Which decoded boxes a head keeps (``models.ops.postprocess.select``, the one path every head
    takes): the boxes scoring above ``score_threshold`` -> the ``pre_max`` best -> greedy rotated
    BEV NMS at ``iou_threshold`` -> the ``post_max`` best.

    Every head holds one under ``postprocess``; EdgeHead holds a second under ``proposals`` (the
    first-stage boxes that become its RoIs, with a budget of its own while training). The type's
    defaults are the heatmap heads'; each head passes its own (``AnchorHeadConfig.postprocess`` and
    ``EdgeHeadConfig.postprocess``: NMS at 0.01), and a section given in part keeps the head's
    defaults for the rest (``config_schema.section``).

    Attributes:
        score_threshold: boxes scoring at or below it are dropped first, in [0, 1).
        iou_threshold: rotated BEV IoU above which a lower-scored box is suppressed, in [0, 1].
        pre_max: best-scored boxes entering NMS (>= 1).
        post_max: boxes leaving it (>= 1).
        per_class: NMS within each class separately, then the best ``post_max`` over all
            (False: class-agnostic, as every shipped head).
        train: the values while training, where a head's training post-processes boxes (EdgeHead's
            proposals: OpenPCDet's 9000 -> 512 at 0.8); None: these values. Its own ``train`` is None.
            (In a YAML file ``train: ~`` restores the head's default, as every ``~``; to train with
            the test values, write them out.)
    """

    score_threshold: float = 0.1
    iou_threshold: float = 0.7
    pre_max: int = 4096
    post_max: int = 500
    per_class: bool = False
    train: Optional["PostProcessConfig"] = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.score_threshold < 1.0:
            raise ValueError(f"score_threshold must be in [0, 1), got {self.score_threshold}")
        if not 0.0 <= self.iou_threshold <= 1.0:
            raise ValueError(f"iou_threshold must be in [0, 1], got {self.iou_threshold}")
        _positive("pre_max", self.pre_max)
        _positive("post_max", self.post_max)
        if self.train is not None and self.train.train is not None:
            raise ValueError("train: its own train must be unset (one budget while training)")

    def budget(self, training: bool) -> "PostProcessConfig":
        """The values in use while training (``train``, if set) or at test (these; ``train`` None)."""
        if training and self.train is not None:
            return self.train
        return self if self.train is None else dataclasses.replace(self, train=None)


@dataclass
class HeatmapHeadConfig:
    """Dense heatmap head: centre (CenterPoint) or nearest BEV corner (CornerPoint3D).

    ``None`` values are the type's own defaults, filled in on construction (so the resolved
    config shows them).

    Attributes:
        type: ``centre_heatmap`` (the heatmap marks the box centre, CenterPoint) or
            ``corner_heatmap`` (the BEV corner nearest to the sensor, CornerPoint3D). Required:
            the same keys fit both types.
        stride: feature-map stride in voxels; None: derived from the backbones (checked if given).
        head_channels: channels of the shared 3x3 conv.
        num_conv: convs per regression branch (the last one is the output conv).
        gaussian_overlap: CornerNet radius overlap (0.1).
        min_radius: smallest Gaussian radius in cells (2).
        max_objects: at most this many targets per frame (500).
        top_k: candidates taken from the heatmap per frame at decoding (500).
        peak_kernel: at decoding, keep only heatmap cells that are the maximum of their
            ``peak_kernel x peak_kernel`` neighbourhood (CenterNet's peak extraction); 1 = off.
            None: chosen by the type. The centre head keeps OpenPCDet's behaviour (1, no
            peak extraction: neighbouring cells decode to nearly the same box, which NMS
            removes). The corner head uses 3: a cell next to a corner peak decodes, through
            its untrained corner-to-centre vector, into a box on another side of the corner
            that barely overlaps the right one, so NMS cannot remove it and every corner
            would yield several confident false positives.
        regression_radius: the regression codes are trained at every cell within this Chebyshev
            distance of the keypoint cell (offsets re-measured from each cell); 0 = the keypoint cell
            only. None: chosen by the type. The centre head keeps OpenPCDet's 0. The corner
            head uses 1: on sim-waymo val the trained radius-0 CornerPoint3D put its 3x3 heatmap
            maximum on the ground-truth corner cell for only 37 % of the cars (CenterPoint: 72 %
            for the centre cell), and the codes of the neighbouring cells decoded to boxes of
            median BEV IoU 0.28-0.43 with the car (0.63 at the corner cell itself).
        yaw_from_vector: corner decoding only: after the corner-to-centre vector has chosen the
            candidate box, the heading moves this fraction of the way to the heading that vector
            implies (``corner_geometry.place_from_corner``; 0 = the paper's decoding, yaw head
            only). None: 0.75 for the corner type. A box built from its corner turns a heading
            error into a centre error; on 40 sim-waymo *training* frames, decoding a trained
            CornerPoint3D at the true corner cells, the vector's heading erred by a median 3.6
            degrees and the yaw head's by 6.9, and the share of boxes with BEV IoU >= 0.7 went
            0.36 / 0.45 / 0.57 / 0.63 / 0.63 for 0 / 0.25 / 0.5 / 0.75 / 1 (0.75 is close to
            the inverse-variance weight of the two errors, 0.79).
        candidates: corner decoding only: which of the four boxes that have the predicted corner
            as a corner the corner-to-centre vector may choose from. ``nearest_only`` (the paper's
            Figure 5): those for which that corner is the nearest to the sensor; ``all``: all four.
            None: ``all`` for the corner type. The nearest-corner test is made with the
            predicted heading, and near the end-on and abreast views a few degrees of heading
            error flip its answer: decoding the 4,000-iteration CornerPoint3D at the true corner
            cells of 60 sim-waymo *training* frames, the right box had been ruled out for 15 % of
            the cars within 30 m, and the share of boxes with BEV IoU >= 0.3 / 0.7 went from
            0.83 / 0.65 (``nearest_only``) to 0.97 / 0.73 (``all``). The vector's centre erred by a median
            0.2-0.3 m, far less than the 1.5-2 m between candidates, so it is the safer judge.
        vote_radius: at decoding, the regression codes of a heatmap peak are the heatmap-weighted
            mean of the codes of the cells within this Chebyshev distance (each cell's sub-cell
            offset turned into an absolute keypoint position first; a neighbour whose keypoint lies
            more than ``vote_gate`` cells from the peak's own is left out: it belongs to another
            object). 0 = the peak cell's codes only. None: ``regression_radius`` (cells outside it
            are not trained to predict the object). On 200 sim-waymo training frames the
            4,000-iteration CornerPoint3D gained 2.2 AP_3D (38.3 -> 40.5, R40) with radius 1 and
            gate 0.6.
        vote_gate: see ``vote_radius`` (feature cells, 0.6).
        sensor_direction: feed the head two more input channels, the unit BEV direction from
            ``corner_origin`` to each cell (off by default; see ``dense_head.sensor_direction_map``).
        postprocess: the decoded boxes kept per frame (score above 0.1, 4096 -> rotated NMS at
            0.7 -> 500), after the range filter.
        cls_weight, loc_weight: heatmap and regression loss weights (1, 2).
        code_weights: per regression channel weights; None: all 1.
        corner_origin: BEV point the nearest corner is measured from (the sensor, frame origin).
        post_centre_margin: decoded boxes whose centre lies more than this outside the point
            range (metres, on every axis) are dropped.
        hm_bias_init: initial bias of the heatmap output conv (-2.19: prior 0.1).
        heading_coding: how the heading is regressed (``dense_heads.heading_coding``).
            ``cos_sin`` (the default, CenterPoint's): ``(cos t, sin t)``. ``pi_periodic``:
            ``(cos 2t, sin 2t)``, blind to a turn by pi, plus a 2-logit front/back classifier
            (the ``dir`` branch, cross entropy at the regression cells, SECOND's direction bins)
            that picks ``t`` or ``t + pi`` at decoding. The decoded rectangle does not depend on the
            classifier, so a front/back mix-up no longer pulls the regressed heading towards a
            sideways compromise.
        direction_weight: weight of the front/back classifier's loss (``pi_periodic`` only; 0.2,
            OpenPCDet's ``dir_weight``).
        corner_loss_weight: weight of a loss on the decoded boxes' 4 BEV corners at the regression
            cells (``losses.bev_corner_loss``: smooth L1 of the corner distances, the nearer of the
            ground truth and its turn by pi); 0 = off (the default). It trains offset, size,
            heading (and the corner head's vector) together through the box they build, where
            the L1 on the codes weighs a heading error the same whatever it does to the box.
        iou_score: add a 1-channel IoU branch (the ``iou`` branch, AFDetV2 / CIA-SSD): trained at
            the regression cells by L1 towards ``2 IoU - 1``, IoU the rotated BEV IoU of the box
            the cell's codes decode to with its ground truth; at decoding the score becomes
            ``heatmap^(1 - iou_score_beta) * iou^iou_score_beta``. Off by default.
        iou_score_beta: see ``iou_score``; None: 0.5 when it is on (only with ``iou_score``).
        iou_weight: weight of the IoU branch's loss (1).
    """

    type: HeatmapHeadType
    stride: Optional[int] = None
    head_channels: int = 64
    num_conv: int = 2
    gaussian_overlap: float = 0.1
    min_radius: int = 2
    max_objects: int = 500
    top_k: int = 500
    peak_kernel: Optional[int] = None
    regression_radius: Optional[int] = None
    yaw_from_vector: Optional[float] = None
    candidates: Optional[Literal["nearest_only", "all"]] = None
    vote_radius: Optional[int] = None
    vote_gate: float = 0.6
    sensor_direction: bool = False
    postprocess: PostProcessConfig = section(PostProcessConfig)
    cls_weight: float = 1.0
    loc_weight: float = 2.0
    code_weights: Optional[List[float]] = None
    corner_origin: Tuple[float, float] = (0.0, 0.0)
    post_centre_margin: float = 0.0
    hm_bias_init: float = -2.19
    heading_coding: Literal["cos_sin", "pi_periodic"] = "cos_sin"
    direction_weight: float = 0.2
    corner_loss_weight: float = 0.0
    iou_score: bool = False
    iou_score_beta: Optional[float] = None
    iou_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.type not in KEYPOINT_OF_TYPE:
            raise ValueError(f"type must be one of {sorted(KEYPOINT_OF_TYPE)}, got {self.type!r}")
        self.corner_origin = tuple(float(v) for v in self.corner_origin)  # type: ignore[assignment]
        for name in ("head_channels", "num_conv", "max_objects", "top_k"):
            _positive(name, getattr(self, name))
        if self.stride is not None:
            _positive("stride", self.stride)
        if self.peak_kernel is not None and (self.peak_kernel < 1 or self.peak_kernel % 2 == 0):
            raise ValueError(f"peak_kernel must be an odd integer >= 1, got {self.peak_kernel}")
        if not 0.0 < self.gaussian_overlap < 1.0:
            raise ValueError(f"gaussian_overlap must be in (0, 1), got {self.gaussian_overlap}")
        if self.yaw_from_vector is not None and not 0.0 <= self.yaw_from_vector <= 1.0:
            raise ValueError(f"yaw_from_vector must be in [0, 1], got {self.yaw_from_vector}")
        if self.regression_radius is not None and self.regression_radius < 0:
            raise ValueError(f"regression_radius must be >= 0, got {self.regression_radius}")
        if self.candidates is not None and self.candidates not in ("nearest_only", "all"):
            raise ValueError(f"candidates must be 'nearest_only' or 'all', got {self.candidates!r}")
        if self.vote_radius is not None and self.vote_radius < 0:
            raise ValueError(f"vote_radius must be >= 0, got {self.vote_radius}")
        if not self.vote_gate > 0:
            raise ValueError(f"vote_gate must be > 0, got {self.vote_gate}")
        if self.min_radius < 0:
            raise ValueError(f"min_radius must be >= 0, got {self.min_radius}")
        if self.cls_weight < 0 or self.loc_weight < 0:
            raise ValueError("cls_weight and loc_weight must be >= 0")
        if self.code_weights is not None and any(w < 0 for w in self.code_weights):
            raise ValueError(f"code_weights must be >= 0, got {self.code_weights}")
        self._check_heading_and_score()
        keypoint = self.keypoint
        if self.peak_kernel is None:
            self.peak_kernel = DEFAULT_PEAK_KERNEL[keypoint]
        if self.regression_radius is None:
            self.regression_radius = DEFAULT_REGRESSION_RADIUS[keypoint]
        if self.yaw_from_vector is None:
            self.yaw_from_vector = DEFAULT_YAW_FROM_VECTOR[keypoint]
        if self.candidates is None:
            self.candidates = DEFAULT_CANDIDATES  # type: ignore[assignment]
        if self.vote_radius is None:
            self.vote_radius = self.regression_radius
        if keypoint == "centre" and self.yaw_from_vector:
            raise ValueError("yaw_from_vector needs type corner_heatmap (a centre has no vector)")
        if self.vote_radius > self.regression_radius:
            raise ValueError(f"vote_radius ({self.vote_radius}) exceeds regression_radius "
                             f"({self.regression_radius}): cells outside it are not trained to "
                             "predict the object")
        n_code = CODE_SIZES[keypoint]
        if self.code_weights is not None and len(self.code_weights) != n_code:
            raise ValueError(f"code_weights needs {n_code} values for type {self.type!r}, "
                             f"got {len(self.code_weights)}")

    def _check_heading_and_score(self) -> None:
        """Validate (and fill in) the heading coding, corner loss and IoU score keys."""
        if self.heading_coding not in ("cos_sin", "pi_periodic"):
            raise ValueError(f"heading_coding must be 'cos_sin' or 'pi_periodic', got {self.heading_coding!r}")
        for name in ("direction_weight", "corner_loss_weight", "iou_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not isinstance(self.iou_score, bool):
            raise ValueError(f"iou_score must be true or false, got {self.iou_score!r}")
        if self.iou_score_beta is not None:
            if not self.iou_score:
                raise ValueError("iou_score_beta needs iou_score: true")
            if not 0.0 <= self.iou_score_beta <= 1.0:
                raise ValueError(f"iou_score_beta must be in [0, 1], got {self.iou_score_beta}")
        elif self.iou_score:
            self.iou_score_beta = DEFAULT_IOU_SCORE_BETA

    @property
    def keypoint(self) -> Keypoint:
        """The point of a box the heatmap marks: ``centre`` or ``corner``."""
        return KEYPOINT_OF_TYPE[self.type]  # type: ignore[return-value]


#: heatmap peak extraction kernel by keypoint (see HeatmapHeadConfig.peak_kernel)
DEFAULT_PEAK_KERNEL = {"centre": 1, "corner": 3}
#: cells around the keypoint cell that get regression targets (see HeatmapHeadConfig.regression_radius)
DEFAULT_REGRESSION_RADIUS = {"centre": 0, "corner": 1}
#: share of the vector-implied heading in the decoded yaw (see HeatmapHeadConfig.yaw_from_vector)
DEFAULT_YAW_FROM_VECTOR = {"centre": 0.0, "corner": 0.75}
#: candidate boxes the corner-to-centre vector chooses from (see HeatmapHeadConfig.candidates)
DEFAULT_CANDIDATES = "all"
#: share of the predicted IoU in the score (see HeatmapHeadConfig.iou_score; OpenPCDet's IOU_RECTIFIER 0.5)
DEFAULT_IOU_SCORE_BETA = 0.5

@dataclass
class AnchorClassConfig:
    """SECOND's anchors of one class (``models.ops.anchors.AnchorClass``), at yaw 0 and pi/2.

    Attributes:
        name: the class (one of ``data.class_names``, in the same order).
        size: ``(l, w, h)`` metres: the source dataset's mean size of the class.
        bottom: height of the anchors' bottom face (metres, after the data-integration z-shift).
        matched_threshold, unmatched_threshold: IoU at or above which an anchor is positive, below
            which it is background (in between: ignored).
    """

    name: str
    size: Tuple[float, float, float]
    bottom: float
    matched_threshold: float = 0.6
    unmatched_threshold: float = 0.45

    def __post_init__(self) -> None:
        self.size = tuple(float(v) for v in self.size)  # type: ignore[assignment]
        _positive("size", list(self.size))
        if not 0.0 <= self.unmatched_threshold <= self.matched_threshold <= 1.0:
            raise ValueError(f"need 0 <= unmatched_threshold ({self.unmatched_threshold}) <= matched_threshold "
                             f"({self.matched_threshold}) <= 1")


@dataclass
class AnchorHeadConfig:
    """SECOND's anchor head (OpenPCDet's ``AnchorHeadSingle``): per cell and anchor, 1x1 convs give
    class logits, residual box codes and direction-bin logits.

    Attributes:
        type: ``anchor``.
        anchors: one entry per class of ``data.class_names``, in that order.
        stride: feature-map stride in voxels; None: derived from the backbones (checked if given).
        iou: the assignment's IoU: ``nearest`` (axis-aligned after turning each box to its nearest
            axis, OpenPCDet's default) or ``rotated``.
        num_dir_bins, dir_offset, dir_limit_offset: the direction classifier (OpenPCDet: 2 bins,
            pi/4, 0): the bin of a heading ``r`` is ``floor(((r - dir_offset) mod 2 pi) / (2 pi / bins))``.
        focal_alpha, focal_gamma: sigmoid focal classification loss (0.25, 2).
        smooth_l1_beta: of the box regression (1/9), the heading through sin(p - t).
        cls_weight, loc_weight, dir_weight: loss weights (1, 2, 0.2).
        code_weights: per box-code channel (7); None: all 1.
        cls_bias_prior: initial probability of the class logits (0.01).
        postprocess: the decoded boxes kept per frame (score above 0.1, 4096 -> class-agnostic
            rotated NMS at 0.01 -> 500), after the range filter.
        post_centre_margin: decoded boxes whose centre lies more than this outside the point range are dropped.
    """

    type: Literal["anchor"]
    anchors: List[AnchorClassConfig] = field(default_factory=list)
    stride: Optional[int] = None
    iou: Literal["nearest", "rotated"] = "nearest"
    num_dir_bins: int = 2
    dir_offset: float = 0.78539
    dir_limit_offset: float = 0.0
    focal_alpha: float = 0.25
    focal_gamma: float = 2.0
    smooth_l1_beta: float = 1.0 / 9.0
    cls_weight: float = 1.0
    loc_weight: float = 2.0
    dir_weight: float = 0.2
    code_weights: Optional[List[float]] = None
    cls_bias_prior: float = 0.01
    postprocess: PostProcessConfig = section(lambda: PostProcessConfig(iou_threshold=0.01))
    post_centre_margin: float = 0.0

    def __post_init__(self) -> None:
        if self.type != "anchor":
            raise ValueError(f"type must be 'anchor', got {self.type!r}")
        if not self.anchors:
            raise ValueError("anchors needs one entry per class (name, size, bottom)")
        _positive("num_dir_bins", self.num_dir_bins)
        if self.stride is not None:
            _positive("stride", self.stride)
        if not 0.0 < self.cls_bias_prior < 1.0:
            raise ValueError(f"cls_bias_prior must be in (0, 1), got {self.cls_bias_prior}")
        if min(self.cls_weight, self.loc_weight, self.dir_weight) < 0 or not self.smooth_l1_beta > 0:
            raise ValueError("cls_weight, loc_weight and dir_weight must be >= 0 and smooth_l1_beta > 0")
        if self.code_weights is not None and (len(self.code_weights) != 7 or any(w < 0 for w in self.code_weights)):
            raise ValueError(f"code_weights needs 7 values >= 0, got {self.code_weights}")


#: the head configs, told apart by ``type:`` (``config_schema`` picks the class from the value)
HeadConfig = Union[HeatmapHeadConfig, AnchorHeadConfig]


#: what EdgeHead regresses: the rotated closest vertex (the paper) or the centre (its control group)
EdgeTarget = Literal["closest_vertex", "centre"]


@dataclass
class EdgeHeadConfig:
    """EdgeHead, the RoI stage of EdgeHead / CornerPoint3D-Edge (``models.roi_heads.edge_head``).

    Defaults are the authors' released head at paper scale: ``SECONDEdgeHead_corner_102`` of
    the authors' public repository (github.com/Galaxy-ZRX/EdgeHead at commit c2c9bb8,
    ``pcdet/models/roi_heads/second_edge_head_corner_102.py`` and its ``tools/cfgs/``).

    Attributes:
        type: ``edgehead``.
        target: ``closest_vertex`` regresses (dx, dy) of the RoI's closest BEV vertex to the ground
            truth's, in the RoI frame over its BEV diagonal, plus dyaw; ``centre`` regresses the centre
            the same way (the control group, "Refine", of the paper's ablation). z, l, w, h stay the
            first stage's either way.
        grid_size: RoI grid points per axis (6: 216 points in each rotated RoI).
        pool_stages: sparse backbone stages pooled from (1-based; the released code: 2, 3, 4).
        pool_channels: channels of each stage's pooled grid features.
        fc_channels: width of the shared, classification and regression layers.
        dropout: after the first shared layer (0.3).
        proposals: the first-stage boxes kept as RoIs (SECOND's proposal layer: 1024 -> 100 at 0.7
            at test; ``train``: 9000 -> 512 at 0.8 while training; no score threshold).
        rois_per_frame: sampled RoIs per training frame (128), at most ``fg_fraction`` foreground.
        fg_iou: 3D IoU with a ground-truth box from which a RoI is foreground (0.55); it also gates
            the regression loss.
        hard_bg_iou: background RoIs at or above it are "hard" (0.1); ``hard_bg_fraction`` of the
            background is drawn from them (0.8).
        cls_iou_low, cls_iou_high: the IoU-guided classification target is 0 below ``low``, 1 above
            ``high`` and linear between (0.25, 0.75).
        cls_weight, reg_weight: loss weights (1, 10); smooth_l1_beta: of the regression (1/9).
        postprocess: the refined boxes kept per frame (score above 0.1, 4096 -> class-agnostic
            rotated NMS at 0.01 -> 500).
        corner_origin: the BEV point the closest vertex is measured from (the sensor).
        first_stage_precision: the number format of the frozen first stage while this head
            trains: ``float32`` (the released code); ``bfloat16`` (the 2D part, BEV backbone, necks
            and dense head, under autocast; the sparse convolutions as bfloat16 products summed in
            float32 where the CPU has AMX tiles; the proposals decoded and the sparse features
            pooled in float32); ``auto``: bfloat16 where the device computes it natively (a CPU
            with AVX-512 BF16 or AMX, a CUDA GPU with bfloat16), else float32. Test time is always
            float32 (``models.detectors.two_stage``; docs/performance.md measures it).
    """

    type: Literal["edgehead"]
    target: EdgeTarget = "closest_vertex"
    grid_size: int = 6
    pool_stages: List[int] = field(default_factory=lambda: [2, 3, 4])
    pool_channels: int = 32
    fc_channels: int = 256
    dropout: float = 0.3
    proposals: PostProcessConfig = section(lambda: PostProcessConfig(
        score_threshold=0.0, iou_threshold=0.7, pre_max=1024, post_max=100,
        train=PostProcessConfig(score_threshold=0.0, iou_threshold=0.8, pre_max=9000, post_max=512)))
    rois_per_frame: int = 128
    fg_fraction: float = 0.5
    fg_iou: float = 0.55
    hard_bg_iou: float = 0.1
    hard_bg_fraction: float = 0.8
    cls_iou_low: float = 0.25
    cls_iou_high: float = 0.75
    cls_weight: float = 1.0
    reg_weight: float = 10.0
    smooth_l1_beta: float = 1.0 / 9.0
    postprocess: PostProcessConfig = section(lambda: PostProcessConfig(iou_threshold=0.01))
    corner_origin: Tuple[float, float] = (0.0, 0.0)
    first_stage_precision: Literal["float32", "bfloat16", "auto"] = "float32"

    def __post_init__(self) -> None:
        if self.type != "edgehead":
            raise ValueError(f"type must be 'edgehead', got {self.type!r}")
        self.corner_origin = tuple(float(v) for v in self.corner_origin)  # type: ignore[assignment]
        for name in ("grid_size", "pool_channels", "fc_channels", "rois_per_frame"):
            _positive(name, getattr(self, name))
        if not self.pool_stages or any(s not in (1, 2, 3, 4) for s in self.pool_stages) \
                or len(set(self.pool_stages)) != len(self.pool_stages):
            raise ValueError(f"pool_stages must be distinct stages among 1-4, got {self.pool_stages}")
        for name in ("dropout", "fg_fraction", "hard_bg_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.hard_bg_iou <= self.fg_iou <= 1.0:
            raise ValueError(f"need 0 <= hard_bg_iou ({self.hard_bg_iou}) <= fg_iou ({self.fg_iou}) <= 1")
        if not 0.0 <= self.cls_iou_low < self.cls_iou_high <= 1.0:
            raise ValueError(f"need 0 <= cls_iou_low ({self.cls_iou_low}) < cls_iou_high ({self.cls_iou_high}) <= 1")
        if min(self.cls_weight, self.reg_weight) < 0 or not self.smooth_l1_beta > 0:
            raise ValueError("cls_weight and reg_weight must be >= 0 and smooth_l1_beta > 0")


@dataclass
class DetectorConfig:
    """A one-stage detector: VFE -> sparse 3D backbone -> height compression -> BEV backbone
    -> [MSGM] -> [sensor-direction channels] -> dense head (``models.build`` maps it to parts):
    CenterPoint (``centre_heatmap``), CornerPoint3D (``corner_heatmap``), SECOND (``anchor``;
    its sparse backbone is ``backbone_3d.residual: false``, OpenPCDet's VoxelBackBone8x).

    ``name`` labels the detector (it chooses nothing: the head's ``type`` does), so the paper's
    ablations are configs (e.g. CenterPoint + MSGM, or a CenterPoint with the corner heatmap).
    ``head`` is required: its ``type`` decides the head and its defaults. With ``roi_head`` the
    detector is two-stage: this one-stage detector (frozen) proposes RoIs that EdgeHead refines
    (SECOND + EdgeHead, CenterPoint + EdgeHead, CornerPoint3D-Edge).
    """

    head: HeadConfig
    name: Literal["centerpoint", "cornerpoint3d", "second", "second-edgehead", "centerpoint-edgehead",
                  "cornerpoint3d-edge"] = "centerpoint"
    vfe: VFEConfig = field(default_factory=VFEConfig)
    backbone_3d: BackboneConfig = field(default_factory=BackboneConfig)
    bev_backbone: BEVBackboneConfig = field(default_factory=BEVBackboneConfig)
    msgm: Optional[MSGMConfig] = None
    roi_head: Optional[EdgeHeadConfig] = None

    def first_stage(self) -> "DetectorConfig":
        """This config without its RoI stage (the one-stage detector that proposes the RoIs)."""
        return dataclasses.replace(self, roi_head=None)
