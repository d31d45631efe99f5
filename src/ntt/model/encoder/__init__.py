"""Scene encoders: sensor input -> BEV tokens (see :class:`SceneEncoder`)."""

from ntt.model.encoder.base import SceneEncoder
from ntt.model.encoder.bev_raster import BEVRasterEncoder

__all__ = ["SceneEncoder", "BEVRasterEncoder"]
