"""SVEA: SAC whose critic also learns from strongly augmented views (Hansen et al. 2021).

Only two things differ from `SACAgent`:
- the weak augmentation: centre crop to `crop_size`, then a random shift (pad 4). It is all the
  actor and the target ever see;
- the critic loss: clean_weight * L(shifted) + aug_weight * L(random conv of the shifted obs),
  both against the target computed from the shifted next observation. (SVEA's paper and code call
  the weights alpha and beta; dcct renames them, as SAC's temperature is also alpha.)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from dcct.agents.curl import CurlConfig
from dcct.agents.sac import CriticLoss, Obs, SACAgent
from dcct.agents.sac_config import SACConfig
from dcct.data.augment import center_crop, random_conv, random_shift
from dcct.data.pixels import to_unit_float
from dcct.errors import DcctError
from dcct.models.base import Encoder


@dataclass(frozen=True)
class SVEAConfig:
    """SVEA's loss weights and weak augmentation (SVEA's defaults)."""

    clean_weight: float = 0.5
    """Weight of the critic loss on the weakly augmented (shifted) observations (SVEA's alpha)."""
    aug_weight: float = 0.5
    """Weight of the critic loss on the strongly augmented (shift + random conv) observations (SVEA's beta)."""
    shift_pad: int = 4
    """Padding of the random shift, i.e. the largest shift in pixels."""

    def __post_init__(self) -> None:
        if self.clean_weight < 0 or self.aug_weight < 0 or self.clean_weight + self.aug_weight == 0:
            raise DcctError(
                f"SVEA clean_weight {self.clean_weight} and aug_weight {self.aug_weight} must be >= 0 and not both 0"
            )
        if not isinstance(self.shift_pad, int) or self.shift_pad < 0:
            raise DcctError(f"SVEA shift_pad must be a non-negative integer, got {self.shift_pad!r}")


class SVEAAgent(SACAgent):
    """`SACAgent` with SVEA's augmentation and critic loss; everything else is shared."""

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
    ):
        super().__init__(encoder, action_dim, crop_size, device, config, curl, actor_own_head, augment_generator)
        self.svea = svea if svea is not None else SVEAConfig()

    def augment(self, obs: Obs) -> dict[str, Tensor]:
        """Weak augmentation: centre crop, then random shift; uint8 stays uint8."""
        return random_shift(center_crop(obs, self.crop_size), self.svea.shift_pad, self.augment_generator)

    def _critic_loss(self, obs: Obs, action: Tensor, target_q: Tensor) -> CriticLoss:
        batch = action.shape[0]
        strong = random_conv(obs, self.augment_generator)
        # One encoder pass over [clean; augmented]: the encoders are per-sample (no batch norm).
        both = {v: torch.cat([to_unit_float(obs[v]), strong[v]]) for v in obs}
        features = self.encode(self.critic.encoder, both)
        q1, q2 = self.critic.q(features, action.repeat(2, 1))
        targets = target_q.repeat(2, 1)

        def branch_loss(part: slice) -> Tensor:
            return F.mse_loss(q1[part], targets[part]) + F.mse_loss(q2[part], targets[part])

        clean, augmented = slice(0, batch), slice(batch, 2 * batch)
        loss = self.svea.clean_weight * branch_loss(clean) + self.svea.aug_weight * branch_loss(augmented)
        return CriticLoss(loss, features[clean], q1[clean], q2[clean])
