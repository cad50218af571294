"""The exact catalogue problems the accuracy tests share: (label, scene builder, the pressure's
name, its exact value), for ``pytest.mark.parametrize("label,scene,name,exact", CASES)``."""

import math

from lisfem import reference, scenes

CASES = [
    ("circle", lambda: scenes.free_bubble("string", volume=math.pi, resolution=16),
     "pressure_bubble", reference.circle_exact(math.pi).pressure),
    ("cap_2d", lambda: scenes.sessile_drop("string", volume=1.0, theta_young=1.0,
                                           resolution=16),
     "pressure_drop", reference.cap_2d_exact(1.0, 1.0).pressure),
    ("sphere", lambda: scenes.free_bubble("axisymmetric", volume=1.0, resolution=16),
     "pressure_bubble", reference.sphere_exact(1.0).pressure),
    ("cap_3d", lambda: scenes.sessile_drop("axisymmetric", volume=1.0, theta_young=1.0,
                                           resolution=16),
     "pressure_drop", reference.cap_3d_exact(1.0, 1.0).pressure),
]
