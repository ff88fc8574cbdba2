"""How a release checkpoint stores its floating-point weights: float32, float16 or float16 for the largest tensors.

Kept free of a torch import at module level, so the command line can list the choices
without loading torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Dict, Optional

if TYPE_CHECKING:
    import torch

#: how a release checkpoint may store its floating-point weights (:func:`stored_weights`)
STORAGES = ("float32", "float16", "float16-large")
#: ``float16-large`` halves only the tensors of at least this many elements. In a two-stage
#: model that is the RoI head's first fully connected layer (1.33M of its 1.42M weights), while
#: the first stage, whose scores pick the proposals, stays float32: its rounding is what
#: moves a float16 model's APs (SECOND + EdgeHead W->K: AP_BEV +1.67 in float16, +0.00 so).
LARGE_TENSOR_ELEMENTS = 1 << 20


#: the state-dict prefix of a two-stage model's first stage (``TwoStageDetector.first_stage``)
FIRST_STAGE_PREFIX = "first_stage."


def stored_weights(state: Dict[str, "torch.Tensor"], storage: str,
                   first_stage_storage: Optional[str] = None) -> Dict[str, "torch.Tensor"]:
    """Detached copies of a state dict's tensors as ``storage`` keeps them (:data:`STORAGES`);
    with ``first_stage_storage``, a two-stage model's first-stage tensors (:data:`FIRST_STAGE_PREFIX`)
    as that one keeps them instead (so that they equal its published first stage's).

    Integer buffers stay as they are; a float16 tensor is widened back to the model's float32
    when loaded (``load_state_dict`` copies across dtypes).
    """
    import torch

    for s in (storage, first_stage_storage or storage):
        if s not in STORAGES:
            raise ValueError(f"storage {s!r}: expected one of {', '.join(STORAGES)}")

    def halved(k: str, v: torch.Tensor) -> bool:
        s = first_stage_storage if first_stage_storage and k.startswith(FIRST_STAGE_PREFIX) else storage
        return v.is_floating_point() and (s == "float16"
                                          or (s == "float16-large" and v.numel() >= LARGE_TENSOR_ELEMENTS))

    return {k: (v.detach().to(torch.float16) if halved(k, v) else v.detach()).clone() for k, v in state.items()}


def has_large_tensors(state: Dict[str, "torch.Tensor"]) -> bool:
    """Whether ``float16-large`` stores ``state`` differently from float32."""
    return any(v.is_floating_point() and v.numel() >= LARGE_TENSOR_ELEMENTS for v in state.values())
