"""SVEA: SAC whose critic also learns from strongly augmented views (Hansen et al. 2021).

Two things differ from `SACAgent`:
- the weak augmentation: centre crop to `crop_size`, then a random shift (pad 4). It is all the
  actor and the target ever see;
- the strong augmentation of the critic's loss (`dcct.agents.strong_augment`), SVEA's random conv
  unless `SVEAConfig.strong` names another: clean_weight * L(shifted) + aug_weight *
  L(strong view, shifted at the same place), both against the target computed from the shifted
  next observation. (SVEA's paper and code call the weights alpha and beta; dcct renames them, as
  SAC's temperature is also alpha.)

The same scheme serves any other pixel method as an option (`SACAgent(strong=...)`), with these
weights.
"""

from __future__ import annotations

import torch
from torch import Tensor

from dcct.agents.curl import CurlConfig
from dcct.agents.ibrl import ImitationProposer
from dcct.agents.sac import Obs, SACAgent, Window
from dcct.agents.sac_config import SACConfig
from dcct.agents.strong_augment import StrongAugmentation, SVEAConfig
from dcct.data.augment import center_crop, shift_at, shift_offsets
from dcct.models.base import Encoder

__all__ = ["SVEAAgent", "SVEAConfig"]


class SVEAAgent(SACAgent):
    """`SACAgent` with SVEA's weak augmentation and a strong one in its critic loss (default: random
    conv with SVEA's weights); everything else is shared."""

    def __init__(
        self,
        encoder: Encoder,
        action_dim: int,
        crop_size: int,
        device: torch.device | str = "cpu",
        config: SACConfig | None = None,
        svea: SVEAConfig | None = None,
        curl: CurlConfig | None = None,
        actor_own_head: bool = False,
        augment_generator: torch.Generator | None = None,
        strong: StrongAugmentation | None = None,
        ibrl: ImitationProposer | None = None,
    ):
        svea = svea if svea is not None else SVEAConfig()
        if strong is None:
            strong = StrongAugmentation(("conv",), crop_size, device, generator=augment_generator)
        super().__init__(
            encoder, action_dim, crop_size, device, config, curl, actor_own_head, augment_generator, strong, svea, ibrl
        )

    def draw_window(self, obs: Obs) -> Window:
        """SVEA's weak augmentation's random part: a shift of the centre crop."""
        first = next(iter(obs.values()))
        return shift_offsets(first.shape[0], self.svea.shift_pad, first.device, self.augment_generator)

    def cut_window(self, obs: Obs, window: Window) -> dict[str, Tensor]:
        """Centre crop, then the shift `window`; uint8 stays uint8."""
        shift_y, shift_x = window
        return shift_at(center_crop(obs, self.crop_size), shift_y, shift_x, self.svea.shift_pad)
