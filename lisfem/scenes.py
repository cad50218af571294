"""Scene builders, one import away: the classic exact problems (:mod:`lisfem.catalogue`) and the
LIS droplet (:func:`lisfem.lis.lis_droplet`). Kept for ``lisfem.scenes.<builder>``."""

from lisfem.catalogue import (AXIS, SUBSTRATE, WALL, free_bubble, polygon_content,
                              sessile_drop, triple_junction)
from lisfem.lis.droplet import lis_droplet

__all__ = ["lis_droplet", "free_bubble", "sessile_drop", "triple_junction", "polygon_content",
           "AXIS", "SUBSTRATE", "WALL"]
