"""dcct: robust RL for robotic manipulation from pixels with lite ViT encoders and saliency maps."""

from typing import Any

from dcct.version import __version__


def load_policy(path: Any, device: str = "cpu") -> Any:
    """The policy in a `dcct export` file, as a callable from an observation dict to an action
    (see `dcct.policy_file`). Imported lazily, so that ``import dcct`` stays light."""
    from dcct.policy_file import load_policy as load

    return load(path, device)


__all__ = ["__version__", "load_policy"]
