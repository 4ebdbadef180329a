"""dcct: robust RL for robotic manipulation from pixels with lite ViT encoders and saliency maps."""

__version__ = "0.1.0"
